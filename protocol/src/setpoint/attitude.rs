//! SET_ATTITUDE_TARGET: an attitude and/or body rates and a normalised thrust, NED/FRD on the
//! wire, ENU/FLU here.

use super::*;
use crate::frames;
use mavlink::dialects::common::{AttitudeTargetTypemask, SET_ATTITUDE_TARGET_DATA};

/// Decodes and validates SET_ATTITUDE_TARGET (NED/FRD on the wire).
pub fn attitude_from_mavlink(
    m: &SET_ATTITUDE_TARGET_DATA,
) -> Result<AttitudeSetpoint, SetpointError> {
    let mask = m.type_mask;
    if mask.contains(AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_THRUST_BODY_SET) {
        return Err(SetpointError::Unsupported("thrust_body (type_mask bit 5)"));
    }
    if mask.contains(AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE) {
        return Err(SetpointError::Unsupported(
            "throttle ignored (type_mask bit 6)",
        ));
    }
    let attitude =
        if mask.contains(AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE) {
            None
        } else {
            let q = m.q;
            if q.iter().any(|x| !x.is_finite()) {
                return Err(SetpointError::NonFinite("q"));
            }
            let q_ned = frames::quat_from_wire(q, QUATERNION_TOLERANCE).ok_or_else(|| {
                let n = q.iter().map(|x| (*x as f64).powi(2)).sum::<f64>().sqrt();
                SetpointError::NonUnitQuaternion(n)
            })?;
            Some(frames::attitude_ned_frd_to_enu_flu(&q_ned))
        };
    let ignore = [
        AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE,
        AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE,
        AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE,
    ];
    let raw = [m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate];
    let names = ["body_roll_rate", "body_pitch_rate", "body_yaw_rate"];
    let mut frd = [None; 3];
    for i in 0..3 {
        if !mask.contains(ignore[i]) {
            frd[i] = Some(in_range(
                raw[i] as f64,
                names[i],
                -MAX_BODY_RATE,
                MAX_BODY_RATE,
            )?);
        }
    }
    if attitude.is_none() && frd.iter().all(Option::is_none) {
        return Err(SetpointError::Unsupported("attitude and all rates ignored"));
    }
    let body_rates = frames::frd_to_flu_axes(frd);
    let thrust = in_range(m.thrust as f64, "thrust", 0.0, 1.0)?;
    Ok(AttitudeSetpoint {
        attitude,
        body_rates,
        thrust,
    })
}

/// Encodes an attitude setpoint as SET_ATTITUDE_TARGET, validating it first.
pub fn attitude_to_mavlink(
    s: &AttitudeSetpoint,
    target_system: u8,
    target_component: u8,
    time_boot_ms: u32,
) -> Result<SET_ATTITUDE_TARGET_DATA, SetpointError> {
    let mut mask = AttitudeTargetTypemask::empty();
    let q = match &s.attitude {
        Some(q) => {
            if q.coords.iter().any(|x| !x.is_finite()) {
                return Err(SetpointError::NonFinite("q"));
            }
            frames::quat_to_wire(&frames::attitude_enu_flu_to_ned_frd(q))
        }
        None => {
            mask |= AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE;
            [1.0, 0.0, 0.0, 0.0]
        }
    };
    let frd = frames::flu_to_frd_axes(s.body_rates);
    let ignore = [
        AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE,
        AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE,
        AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE,
    ];
    let mut rates = [0.0f32; 3];
    for i in 0..3 {
        match frd[i] {
            Some(v) => rates[i] = in_range(v, "body rate", -MAX_BODY_RATE, MAX_BODY_RATE)? as f32,
            None => mask |= ignore[i],
        }
    }
    let thrust = in_range(s.thrust, "thrust", 0.0, 1.0)? as f32;
    let msg = SET_ATTITUDE_TARGET_DATA {
        time_boot_ms,
        q,
        body_roll_rate: rates[0],
        body_pitch_rate: rates[1],
        body_yaw_rate: rates[2],
        thrust,
        target_system,
        target_component,
        type_mask: mask,
        thrust_body: [0.0; 3],
    };
    // What we send must be what the vehicle accepts.
    attitude_from_mavlink(&msg)?;
    Ok(msg)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level_hover_msg() -> SET_ATTITUDE_TARGET_DATA {
        SET_ATTITUDE_TARGET_DATA {
            time_boot_ms: 0,
            q: [1.0, 0.0, 0.0, 0.0],
            body_roll_rate: 0.0,
            body_pitch_rate: 0.0,
            body_yaw_rate: 0.0,
            thrust: 0.4,
            target_system: 1,
            target_component: 1,
            type_mask: AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                | AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                | AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE,
            thrust_body: [0.0; 3],
        }
    }

    #[test]
    fn attitude_north_facing_level_is_enu_yaw_90() {
        let s = attitude_from_mavlink(&level_hover_msg()).unwrap();
        let e = frames::euler_zyx(&s.attitude.unwrap());
        assert!(
            (e.z - std::f64::consts::FRAC_PI_2).abs() < 1e-9,
            "NED yaw 0 (north) is ENU yaw 90 deg"
        );
        assert_eq!(s.body_rates, [None; 3]);
        assert!((s.thrust - 0.4).abs() < 1e-7);
    }

    #[test]
    fn attitude_rejects_nan_zero_quaternion_and_thrust_5() {
        let mut m = level_hover_msg();
        m.q = [f32::NAN, 0.0, 0.0, 0.0];
        assert!(matches!(
            attitude_from_mavlink(&m),
            Err(SetpointError::NonFinite("q"))
        ));
        m.q = [0.0; 4];
        assert!(matches!(
            attitude_from_mavlink(&m),
            Err(SetpointError::NonUnitQuaternion(_))
        ));
        let mut m = level_hover_msg();
        m.thrust = 5.0;
        assert!(matches!(
            attitude_from_mavlink(&m),
            Err(SetpointError::OutOfRange {
                field: "thrust",
                ..
            })
        ));
        let mut m = level_hover_msg();
        m.thrust = f32::NAN;
        assert!(attitude_from_mavlink(&m).is_err());
        // An ignored rate may hold anything; a used one may not.
        let mut m = level_hover_msg();
        m.body_roll_rate = f32::NAN;
        assert!(attitude_from_mavlink(&m).is_ok());
        m.type_mask = AttitudeTargetTypemask::empty();
        assert!(attitude_from_mavlink(&m).is_err());
    }

    #[test]
    fn attitude_round_trip_with_rates() {
        let s = AttitudeSetpoint {
            attitude: Some(UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3)),
            body_rates: [Some(0.5), Some(-0.25), None],
            thrust: 0.55,
        };
        let m = attitude_to_mavlink(&s, 1, 1, 0).unwrap();
        // FLU pitch rate -0.25 is FRD +0.25.
        assert_eq!(m.body_pitch_rate, 0.25);
        let back = attitude_from_mavlink(&m).unwrap();
        assert!(back.attitude.unwrap().angle_to(&s.attitude.unwrap()) < 1e-6);
        assert_eq!(back.body_rates[0], Some(0.5));
        assert_eq!(back.body_rates[1], Some(-0.25));
        assert_eq!(back.body_rates[2], None);
        let bad = AttitudeSetpoint {
            thrust: f64::NAN,
            ..s
        };
        assert!(
            attitude_to_mavlink(&bad, 1, 1, 0).is_err(),
            "the offboard never sends NaN"
        );
    }
}
