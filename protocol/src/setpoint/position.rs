//! SET_POSITION_TARGET_LOCAL_NED in the two frames PX4 takes (LOCAL_NED, BODY_NED), NED on
//! the wire, ENU here.

use super::*;
use crate::frames;
use mavlink::dialects::common::{
    MavFrame, PositionTargetTypemask, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use nalgebra::{UnitQuaternion, Vector3};

use PositionTargetTypemask as PT;
/// The `type_mask` bits that ignore x, y, z of the position, velocity, acceleration.
const POSITION_IGNORE: [PT; 3] = [
    PT::POSITION_TARGET_TYPEMASK_X_IGNORE,
    PT::POSITION_TARGET_TYPEMASK_Y_IGNORE,
    PT::POSITION_TARGET_TYPEMASK_Z_IGNORE,
];
const VELOCITY_IGNORE: [PT; 3] = [
    PT::POSITION_TARGET_TYPEMASK_VX_IGNORE,
    PT::POSITION_TARGET_TYPEMASK_VY_IGNORE,
    PT::POSITION_TARGET_TYPEMASK_VZ_IGNORE,
];
const ACCELERATION_IGNORE: [PT; 3] = [
    PT::POSITION_TARGET_TYPEMASK_AX_IGNORE,
    PT::POSITION_TARGET_TYPEMASK_AY_IGNORE,
    PT::POSITION_TARGET_TYPEMASK_AZ_IGNORE,
];

/// SET_POSITION_TARGET_LOCAL_NED in either frame PX4 takes it in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PositionTarget {
    /// MAV_FRAME_LOCAL_NED: a world setpoint, as is.
    Local(PositionSetpoint),
    /// MAV_FRAME_BODY_NED: relative to the vehicle's heading and attitude when it arrives.
    Body(BodySetpoint),
}

/// SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_BODY_NED, validated, as PX4's receiver reads it:
/// the velocity in the heading frame (turned by the yaw alone), the acceleration in the body
/// frame (turned by the whole attitude), no position, the yaw and yaw rate as in LOCAL_NED (yaw
/// absolute). An axis ignored ignores its vector whole (PX4 tests the three bits together).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodySetpoint {
    /// m/s: forward along the heading, right, down (MAVLink's x, y, z).
    pub velocity: Option<[f64; 3]>,
    /// m/s^2, body FRD.
    pub acceleration: Option<[f64; 3]>,
    /// rad, NED (0 = north).
    pub yaw_ned: Option<f64>,
    /// rad/s, about down (NED).
    pub yaw_rate_ned: Option<f64>,
}

impl BodySetpoint {
    /// The world setpoint (ENU) for a vehicle whose attitude (body FLU -> world ENU) is
    /// `attitude` when the message arrives.
    pub fn in_world(&self, attitude: &UnitQuaternion<f64>) -> PositionSetpoint {
        let yaw_enu = frames::euler_zyx(attitude).z;
        let velocity = self
            .velocity
            .map(|v| frames::heading_frd_to_enu(&Vector3::from(v), yaw_enu));
        let acceleration = self
            .acceleration
            .map(|a| frames::body_frd_to_enu(attitude, &Vector3::from(a)));
        let axes =
            |v: Option<Vector3<f64>>| v.map_or([None; 3], |v| [Some(v.x), Some(v.y), Some(v.z)]);
        PositionSetpoint {
            position: [None; 3],
            velocity: axes(velocity),
            acceleration: axes(acceleration),
            yaw: self.yaw_ned.map(frames::yaw_ned_to_enu),
            yaw_rate: self.yaw_rate_ned.map(frames::yaw_rate_ned_to_enu),
        }
    }
}

/// Decodes and validates SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED or
/// MAV_FRAME_BODY_NED, the two frames PX4 takes; any other frame is refused with PX4's words.
pub fn position_target_from_mavlink(
    m: &SET_POSITION_TARGET_LOCAL_NED_DATA,
) -> Result<PositionTarget, SetpointError> {
    match m.coordinate_frame {
        MavFrame::MAV_FRAME_LOCAL_NED => position_from_mavlink(m).map(PositionTarget::Local),
        #[allow(deprecated)] // superseded in the XML, and still the one body frame PX4 takes here
        MavFrame::MAV_FRAME_BODY_NED => body_from_mavlink(m).map(PositionTarget::Body),
        other => Err(SetpointError::Frame(other as u8)),
    }
}

fn body_from_mavlink(
    m: &SET_POSITION_TARGET_LOCAL_NED_DATA,
) -> Result<BodySetpoint, SetpointError> {
    use PositionTargetTypemask as M;
    let mask = m.type_mask;
    let whole = |ignore: [PT; 3], fields, limit| -> Result<Option<[f64; 3]>, SetpointError> {
        if ignore.iter().any(|&b| mask.contains(b)) {
            return Ok(None);
        }
        let [x, y, z] = axes(PT::empty(), ignore, fields, limit)?;
        Ok(Some([x.unwrap_or(0.0), y.unwrap_or(0.0), z.unwrap_or(0.0)]))
    };
    let velocity = whole(
        VELOCITY_IGNORE,
        [(m.vx, "vx"), (m.vy, "vy"), (m.vz, "vz")],
        MAX_VELOCITY,
    )?;
    if mask.contains(M::POSITION_TARGET_TYPEMASK_FORCE_SET) {
        return Err(SetpointError::Unsupported(
            "force setpoint (type_mask bit 9)",
        ));
    }
    let acceleration = whole(
        ACCELERATION_IGNORE,
        [(m.afx, "afx"), (m.afy, "afy"), (m.afz, "afz")],
        MAX_ACCELERATION,
    )?;
    if velocity.is_none() {
        return Err(SetpointError::Unsupported(
            "body frame without a velocity (all three axes)",
        ));
    }
    let (yaw_ned, yaw_rate_ned) = yaw_fields(m)?;
    Ok(BodySetpoint {
        velocity,
        acceleration,
        yaw_ned,
        yaw_rate_ned,
    })
}

/// Decodes and validates SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED.
pub fn position_from_mavlink(
    m: &SET_POSITION_TARGET_LOCAL_NED_DATA,
) -> Result<PositionSetpoint, SetpointError> {
    if m.coordinate_frame != MavFrame::MAV_FRAME_LOCAL_NED {
        return Err(SetpointError::Frame(m.coordinate_frame as u8));
    }
    let mask = m.type_mask;
    if mask.contains(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_FORCE_SET) {
        return Err(SetpointError::Unsupported(
            "force setpoint (type_mask bit 9)",
        ));
    }
    let pos_ned = axes(
        mask,
        POSITION_IGNORE,
        [(m.x, "x"), (m.y, "y"), (m.z, "z")],
        MAX_POSITION,
    )?;
    let vel_ned = axes(
        mask,
        VELOCITY_IGNORE,
        [(m.vx, "vx"), (m.vy, "vy"), (m.vz, "vz")],
        MAX_VELOCITY,
    )?;
    let acc = [(m.afx, "afx"), (m.afy, "afy"), (m.afz, "afz")];
    let acc_ned = axes(mask, ACCELERATION_IGNORE, acc, MAX_ACCELERATION)?;
    if pos_ned.iter().chain(vel_ned.iter()).all(Option::is_none) {
        return Err(SetpointError::Unsupported(
            "position and velocity all ignored",
        ));
    }
    let (yaw, yaw_rate) = yaw_fields(m)?;
    Ok(PositionSetpoint {
        position: frames::ned_to_enu_axes(pos_ned),
        velocity: frames::ned_to_enu_axes(vel_ned),
        acceleration: frames::ned_to_enu_axes(acc_ned),
        yaw: yaw.map(frames::yaw_ned_to_enu),
        yaw_rate: yaw_rate.map(frames::yaw_rate_ned_to_enu),
    })
}

/// The yaw (rad) and yaw rate (rad/s) of a position target, NED, as its `type_mask` says.
fn yaw_fields(
    m: &SET_POSITION_TARGET_LOCAL_NED_DATA,
) -> Result<(Option<f64>, Option<f64>), SetpointError> {
    use PositionTargetTypemask as M;
    let yaw = axis(
        m.type_mask,
        M::POSITION_TARGET_TYPEMASK_YAW_IGNORE,
        m.yaw,
        "yaw",
        MAX_YAW,
    )?;
    let rate = M::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE;
    let yaw_rate = axis(m.type_mask, rate, m.yaw_rate, "yaw_rate", MAX_BODY_RATE)?;
    Ok((yaw, yaw_rate))
}

/// One field of a position target: `None` when its `ignore` bit is set, else within `±limit`.
fn axis(
    mask: PositionTargetTypemask,
    ignore: PositionTargetTypemask,
    value: f32,
    name: &'static str,
    limit: f64,
) -> Result<Option<f64>, SetpointError> {
    if mask.contains(ignore) {
        Ok(None)
    } else {
        in_range(value as f64, name, -limit, limit).map(Some)
    }
}

/// Three fields (x, y, z) of a position target, each as [`axis`] reads it.
fn axes(
    mask: PositionTargetTypemask,
    ignore: [PositionTargetTypemask; 3],
    fields: [(f32, &'static str); 3],
    limit: f64,
) -> Result<[Option<f64>; 3], SetpointError> {
    Ok([
        axis(mask, ignore[0], fields[0].0, fields[0].1, limit)?,
        axis(mask, ignore[1], fields[1].0, fields[1].1, limit)?,
        axis(mask, ignore[2], fields[2].0, fields[2].1, limit)?,
    ])
}

/// Encodes a position setpoint as SET_POSITION_TARGET_LOCAL_NED, validating it first.
pub fn position_to_mavlink(
    s: &PositionSetpoint,
    target_system: u8,
    target_component: u8,
    time_boot_ms: u32,
) -> Result<SET_POSITION_TARGET_LOCAL_NED_DATA, SetpointError> {
    use PositionTargetTypemask as M;
    let mut mask = M::empty();
    let p = frames::enu_to_ned_axes(s.position);
    let v = frames::enu_to_ned_axes(s.velocity);
    let a = frames::enu_to_ned_axes(s.acceleration);
    let mut field = |x: Option<f64>, ignore: M| -> f32 {
        match x {
            Some(x) => x as f32,
            None => {
                mask |= ignore;
                0.0
            }
        }
    };
    let mut three = |v: [Option<f64>; 3], ignore: [M; 3]| {
        [
            field(v[0], ignore[0]),
            field(v[1], ignore[1]),
            field(v[2], ignore[2]),
        ]
    };
    let [x, y, z] = three(p, POSITION_IGNORE);
    let [vx, vy, vz] = three(v, VELOCITY_IGNORE);
    let [afx, afy, afz] = three(a, ACCELERATION_IGNORE);
    let yaw = field(
        s.yaw.map(frames::yaw_enu_to_ned),
        M::POSITION_TARGET_TYPEMASK_YAW_IGNORE,
    );
    let yaw_rate = field(
        s.yaw_rate.map(frames::yaw_rate_enu_to_ned),
        M::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE,
    );
    let msg = SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms,
        x,
        y,
        z,
        vx,
        vy,
        vz,
        afx,
        afy,
        afz,
        yaw,
        yaw_rate,
        type_mask: mask,
        target_system,
        target_component,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
    };
    position_from_mavlink(&msg)?;
    Ok(msg)
}

impl PositionSetpoint {
    /// Hold a point (ENU, m) facing `yaw` (ENU, rad).
    pub fn hold(p: Vector3<f64>, yaw: f64) -> Self {
        Self {
            position: [Some(p.x), Some(p.y), Some(p.z)],
            velocity: [None; 3],
            acceleration: [None; 3],
            yaw: Some(yaw),
            yaw_rate: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn position_ned_to_enu() {
        // 1 m north, 2 m east, 3 m up, facing east.
        let s = PositionSetpoint::hold(Vector3::new(2.0, 1.0, 3.0), 0.0);
        let m = position_to_mavlink(&s, 1, 1, 0).unwrap();
        assert_eq!((m.x, m.y, m.z), (1.0, 2.0, -3.0));
        assert!((m.yaw - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        let back = position_from_mavlink(&m).unwrap();
        assert_eq!(back.position, [Some(2.0), Some(1.0), Some(3.0)]);
        assert_eq!(back.velocity, [None; 3]);
        let mut bad = m.clone();
        bad.z = f32::INFINITY;
        assert!(position_from_mavlink(&bad).is_err());
        let mut bad = m.clone();
        bad.coordinate_frame = MavFrame::MAV_FRAME_BODY_FRD;
        assert!(position_from_mavlink(&bad).is_err());
    }

    /// MAVSDK's `set_velocity_body`: BODY_NED, velocity and yaw rate, the rest ignored.
    #[allow(deprecated)]
    fn body_velocity(
        vx: f32,
        vy: f32,
        vz: f32,
        yaw_rate: f32,
    ) -> SET_POSITION_TARGET_LOCAL_NED_DATA {
        use PositionTargetTypemask as M;
        SET_POSITION_TARGET_LOCAL_NED_DATA {
            vx,
            vy,
            vz,
            yaw_rate,
            type_mask: M::POSITION_TARGET_TYPEMASK_X_IGNORE
                | M::POSITION_TARGET_TYPEMASK_Y_IGNORE
                | M::POSITION_TARGET_TYPEMASK_Z_IGNORE
                | M::POSITION_TARGET_TYPEMASK_AX_IGNORE
                | M::POSITION_TARGET_TYPEMASK_AY_IGNORE
                | M::POSITION_TARGET_TYPEMASK_AZ_IGNORE
                | M::POSITION_TARGET_TYPEMASK_YAW_IGNORE,
            coordinate_frame: MavFrame::MAV_FRAME_BODY_NED,
            ..Default::default()
        }
    }

    #[test]
    fn body_velocity_forward_flies_along_the_heading_and_climbs_with_negative_down() {
        let m = body_velocity(2.0, 1.0, -0.5, 0.3);
        let PositionTarget::Body(b) = position_target_from_mavlink(&m).unwrap() else {
            panic!("a body setpoint")
        };
        // Facing north (ENU yaw 90 deg): forward 2 m/s is north, right 1 m/s is east.
        let north = frames::from_euler_zyx(&Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2));
        let w = b.in_world(&north);
        let v = w.velocity.map(Option::unwrap);
        assert!(
            (v[0] - 1.0).abs() < 1e-6 && (v[1] - 2.0).abs() < 1e-6,
            "{v:?}"
        );
        assert!(
            (v[2] - 0.5).abs() < 1e-6,
            "-0.5 m/s down is 0.5 m/s up: {v:?}"
        );
        assert_eq!(
            w.position, [None; 3],
            "no position: the vehicle flies the velocity"
        );
        assert_eq!(w.yaw, None);
        assert!(
            (w.yaw_rate.unwrap() + 0.3).abs() < 1e-6,
            "clockwise NED rate is -ENU"
        );
    }

    #[test]
    #[allow(deprecated)]
    fn body_setpoints_reject_garbage_and_the_frames_px4_refuses() {
        let mut m = body_velocity(f32::NAN, 0.0, 0.0, 0.0);
        assert!(position_target_from_mavlink(&m).is_err(), "NaN velocity");
        m.vx = 60.0;
        assert!(position_target_from_mavlink(&m).is_err(), "out of range");
        m.vx = 1.0;
        m.type_mask |= PositionTargetTypemask::POSITION_TARGET_TYPEMASK_VX_IGNORE;
        assert!(
            position_target_from_mavlink(&m).is_err(),
            "one velocity axis ignored ignores the vector (PX4), and nothing is left"
        );
        for frame in [
            MavFrame::MAV_FRAME_LOCAL_OFFSET_NED,
            MavFrame::MAV_FRAME_BODY_OFFSET_NED,
            MavFrame::MAV_FRAME_BODY_FRD,
        ] {
            let mut m = body_velocity(1.0, 0.0, 0.0, 0.0);
            m.coordinate_frame = frame;
            let e = position_target_from_mavlink(&m).unwrap_err();
            assert_eq!(e, SetpointError::Frame(frame as u8));
            assert!(e.to_string().contains("unsupported"), "{e}");
        }
    }
}
