//! The vehicle's state as a controller reads it ([`VehicleState`], the plant crate's, in the
//! paper's frames: ENU world, FLU body) to and from the ODOMETRY message on the wire.
//!
//! The offboard fills it from the ODOMETRY a vehicle sends ([`from_odometry`], converted by
//! [`crate::frames`]); a vehicle sends its estimate with [`to_odometry`]; an in-process simulation
//! fills it from the plant.

pub use plant::VehicleState;

use nalgebra::Vector3;

/// Why an ODOMETRY message gave no usable state.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum StateError {
    /// A field is NaN or infinite, or the quaternion is not unit.
    #[error("non-finite or invalid {0}")]
    Invalid(&'static str),
    /// A frame we do not interpret.
    #[error("unsupported frame {0}")]
    Frame(&'static str),
}

/// The state from an ODOMETRY message: pose in LOCAL_NED, twist in BODY_FRD (PX4) or
/// LOCAL_NED; converted to ENU/FLU here, through [`crate::frames`].
pub fn from_odometry(
    o: &mavlink::dialects::common::ODOMETRY_DATA,
) -> Result<VehicleState, StateError> {
    use crate::frames;
    use mavlink::dialects::common::MavFrame;
    if o.frame_id != MavFrame::MAV_FRAME_LOCAL_NED && o.frame_id != MavFrame::MAV_FRAME_LOCAL_FRD {
        return Err(StateError::Frame("ODOMETRY frame_id"));
    }
    let f = |x: f32, name: &'static str| {
        if x.is_finite() {
            Ok(x as f64)
        } else {
            Err(StateError::Invalid(name))
        }
    };
    let p_ned = Vector3::new(f(o.x, "x")?, f(o.y, "y")?, f(o.z, "z")?);
    let q_ned = frames::quat_from_wire(o.q, frames::QUATERNION_TOLERANCE)
        .ok_or(StateError::Invalid("q"))?;
    let v = Vector3::new(f(o.vx, "vx")?, f(o.vy, "vy")?, f(o.vz, "vz")?);
    let v_ned = match o.child_frame_id {
        MavFrame::MAV_FRAME_BODY_FRD => q_ned * v,
        MavFrame::MAV_FRAME_LOCAL_NED | MavFrame::MAV_FRAME_LOCAL_FRD => v,
        _ => return Err(StateError::Frame("ODOMETRY child_frame_id")),
    };
    let rates_frd = Vector3::new(
        f(o.rollspeed, "rollspeed")?,
        f(o.pitchspeed, "pitchspeed")?,
        f(o.yawspeed, "yawspeed")?,
    );
    Ok(VehicleState {
        time: o.time_usec as f64 * 1e-6,
        position: frames::ned_to_enu(&p_ned),
        velocity: frames::ned_to_enu(&v_ned),
        attitude: frames::attitude_ned_frd_to_enu_flu(&q_ned),
        body_rates: frames::frd_to_flu(&rates_frd),
    })
}

/// `s` as an ODOMETRY message the way PX4 sends it: pose in LOCAL_NED, twist (velocity, rates)
/// in BODY_FRD, unknown covariances; the inverse of [`from_odometry`]. Converted here, through
/// [`crate::frames`].
pub fn to_odometry(s: &VehicleState) -> mavlink::dialects::common::ODOMETRY_DATA {
    use crate::frames;
    use mavlink::dialects::common::{MavEstimatorType, MavFrame, ODOMETRY_DATA};
    let p = frames::enu_to_ned(&s.position);
    let q = frames::attitude_enu_flu_to_ned_frd(&s.attitude);
    let v_body = q.inverse() * frames::enu_to_ned(&s.velocity);
    let rates = frames::flu_to_frd(&s.body_rates);
    // Unknown covariance, as the spec asks: NaN in the first element.
    let mut covariance = [0.0f32; 21];
    covariance[0] = f32::NAN;
    ODOMETRY_DATA {
        time_usec: (s.time * 1e6).round() as u64,
        x: p.x as f32,
        y: p.y as f32,
        z: p.z as f32,
        q: frames::quat_to_wire(&q),
        vx: v_body.x as f32,
        vy: v_body.y as f32,
        vz: v_body.z as f32,
        rollspeed: rates.x as f32,
        pitchspeed: rates.y as f32,
        yawspeed: rates.z as f32,
        pose_covariance: covariance,
        velocity_covariance: covariance,
        frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
        child_frame_id: MavFrame::MAV_FRAME_BODY_FRD,
        reset_counter: 0,
        estimator_type: MavEstimatorType::MAV_ESTIMATOR_TYPE_UNKNOWN,
        quality: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{MavFrame, ODOMETRY_DATA};
    use nalgebra::UnitQuaternion;

    fn odometry() -> ODOMETRY_DATA {
        // Facing north (NED yaw 0), 1 m north, 2 m east, 3 m up, flying forward at 1 m/s,
        // rolling right at 0.1 rad/s.
        ODOMETRY_DATA {
            time_usec: 1_500_000,
            x: 1.0,
            y: 2.0,
            z: -3.0,
            q: [1.0, 0.0, 0.0, 0.0],
            vx: 1.0,
            vy: 0.0,
            vz: 0.0,
            rollspeed: 0.1,
            pitchspeed: 0.0,
            yawspeed: 0.0,
            pose_covariance: [f32::NAN; 21],
            velocity_covariance: [f32::NAN; 21],
            frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
            child_frame_id: MavFrame::MAV_FRAME_BODY_FRD,
            reset_counter: 0,
            estimator_type: mavlink::dialects::common::MavEstimatorType::MAV_ESTIMATOR_TYPE_UNKNOWN,
            quality: 0,
        }
    }

    #[test]
    fn odometry_to_enu_flu() {
        let s = from_odometry(&odometry()).unwrap();
        assert_eq!(s.time, 1.5);
        assert_eq!(s.position, Vector3::new(2.0, 1.0, 3.0));
        // Forward in the body, facing north: +north = ENU +y.
        assert!(
            (s.velocity - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-6,
            "{}",
            s.velocity
        );
        assert!((s.euler().z - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
        assert!(
            (s.body_rates - Vector3::new(0.1, 0.0, 0.0)).norm() < 1e-7,
            "roll rate keeps its sign"
        );
    }

    #[test]
    fn odometry_round_trips_through_the_wire() {
        let s = VehicleState {
            time: 12.345678,
            position: Vector3::new(3.0, -4.0, 2.5),
            velocity: Vector3::new(1.0, 0.5, -0.2),
            attitude: UnitQuaternion::from_euler_angles(0.1, -0.2, 2.0),
            body_rates: Vector3::new(0.3, -0.1, 0.05),
        };
        let back = from_odometry(&to_odometry(&s)).unwrap();
        assert!((back.time - s.time).abs() < 1e-6);
        assert!((back.position - s.position).norm() < 1e-6);
        assert!((back.velocity - s.velocity).norm() < 1e-6);
        assert!(back.attitude.angle_to(&s.attitude) < 1e-6);
        assert!((back.body_rates - s.body_rates).norm() < 1e-6);
    }

    #[test]
    fn odometry_rejects_garbage() {
        let mut o = odometry();
        o.z = f32::NAN;
        assert!(from_odometry(&o).is_err());
        let mut o = odometry();
        o.q = [0.0; 4];
        assert!(from_odometry(&o).is_err());
        let mut o = odometry();
        o.frame_id = MavFrame::MAV_FRAME_GLOBAL;
        assert!(from_odometry(&o).is_err());
    }
}
