//! A controller output as the setpoint the vehicle gets, validated by `protocol::setpoint`
//! before it is encoded, so nothing non-finite or out of range is ever sent.

use super::SetpointKind;
use crate::controller::Output;
use mavlink::dialects::common::MavMessage;
use protocol::setpoint::{self, AttitudeSetpoint, RotorSetpoint, SetpointError, MAX_BODY_RATE};
use protocol::Airframe;

/// Where the setpoints go: the vehicle's system and component id.
pub type Target = (u8, u8);

/// The setpoint for `out` at `t` s: rotor speeds `w_i / w_max`, or the attitude commands
/// (14)/(17) with the TD's rate feed-forward and the thrust (13) as a fraction of `T_max`.
pub fn encode(
    kind: SetpointKind,
    out: &Output,
    airframe: &Airframe,
    target: Target,
    t: f64,
    lockstep: bool,
) -> Result<MavMessage, SetpointError> {
    match kind {
        SetpointKind::RotorSpeed => {
            let n = out
                .rotor_speeds
                .map(|w| (w / airframe.rotor_speed_max).clamp(0.0, 1.0));
            rotors(&[n[0], n[1], n[2], n[3]], t, lockstep)
        }
        SetpointKind::Attitude => {
            let ff = out
                .body_rate_feed_forward()
                .map(|r| r.clamp(-MAX_BODY_RATE, MAX_BODY_RATE));
            let s = AttitudeSetpoint {
                attitude: Some(out.attitude()),
                body_rates: [Some(ff.x), Some(ff.y), Some(ff.z)],
                thrust: (out.thrust / airframe.max_thrust()).clamp(0.0, 1.0),
            };
            setpoint::attitude_to_mavlink(&s, target.0, target.1, (t * 1e3) as u32)
                .map(MavMessage::SET_ATTITUDE_TARGET)
        }
    }
}

/// Every how many seconds the reference is reported ([`reference`]), s (10 Hz).
pub const REFERENCE_PERIOD: f64 = 0.1;

/// The reference the law tracks at flight time `t` s, as POSITION_TARGET_LOCAL_NED (the
/// message PX4 reports its own position setpoint in, `MAV_FRAME_LOCAL_NED`), so that a ground
/// station, a `.tlog` and `vehicle-sim`'s view can draw it beside the flown path. It commands
/// nothing: a vehicle takes no setpoint from it. `None` if any of it is non-finite.
pub fn reference(r: &crate::trajectory::Reference, t: f64) -> Option<MavMessage> {
    use mavlink::dialects::common::*;
    use protocol::frames;
    let (p, v, a) = (
        frames::enu_to_ned(&r.position),
        frames::enu_to_ned(&r.velocity),
        frames::enu_to_ned(&r.acceleration),
    );
    let yaw = frames::yaw_enu_to_ned(r.yaw);
    let all = p.iter().chain(v.iter()).chain(a.iter()).chain([&yaw, &t]);
    if !all.into_iter().all(|x| x.is_finite()) {
        return None;
    }
    Some(MavMessage::POSITION_TARGET_LOCAL_NED(
        POSITION_TARGET_LOCAL_NED_DATA {
            time_boot_ms: (t.max(0.0) * 1e3) as u32,
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            // Position, velocity, acceleration and yaw given; yaw rate not.
            type_mask: PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE,
            x: p.x as f32,
            y: p.y as f32,
            z: p.z as f32,
            vx: v.x as f32,
            vy: v.y as f32,
            vz: v.z as f32,
            afx: a.x as f32,
            afy: a.y as f32,
            afz: a.z as f32,
            yaw: yaw as f32,
            yaw_rate: 0.0,
        },
    ))
}

/// A setpoint that asks nothing of a vehicle on the ground (streamed before arming): rotors
/// stopped, or level attitude at zero thrust.
pub fn idle(kind: SetpointKind, target: Target, t: f64, lockstep: bool) -> MavMessage {
    let encoded = match kind {
        SetpointKind::RotorSpeed => rotors(&[0.0; 4], t, lockstep),
        SetpointKind::Attitude => setpoint::attitude_to_mavlink(
            &AttitudeSetpoint {
                attitude: Some(nalgebra::UnitQuaternion::identity()),
                body_rates: [None; 3],
                thrust: 0.0,
            },
            target.0,
            target.1,
            (t * 1e3) as u32,
        )
        .map(MavMessage::SET_ATTITUDE_TARGET),
    };
    encoded.expect("stopped rotors and level zero thrust are valid setpoints")
}

/// The same setpoint stamped `t` s (a new one in lockstep's eyes: it advances time again).
pub fn restamp(m: &mut MavMessage, t: f64) {
    match m {
        MavMessage::HIL_ACTUATOR_CONTROLS(c) => c.time_usec = (t * 1e6) as u64,
        MavMessage::SET_ATTITUDE_TARGET(a) => a.time_boot_ms = (t * 1e3) as u32,
        _ => {}
    }
}

fn rotors(normalized: &[f64; 4], t: f64, lockstep: bool) -> Result<MavMessage, SetpointError> {
    setpoint::rotors_to_mavlink(
        &RotorSetpoint {
            normalized: *normalized,
        },
        (t * 1e6) as u64,
        lockstep,
    )
    .map(MavMessage::HIL_ACTUATOR_CONTROLS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector3, Vector4};

    fn output(rotor_speeds: Vector4<f64>, thrust: f64) -> Output {
        Output {
            acceleration: Vector3::zeros(),
            euler_command: Vector3::new(0.1, -0.05, 0.3),
            command_rate: Vector3::zeros(),
            command_accel: Vector3::zeros(),
            thrust,
            torque: Vector3::zeros(),
            rotor_speeds,
        }
    }

    #[test]
    fn rotor_speeds_are_sent_as_fractions_of_w_max() {
        let a = Airframe::table1();
        let out = output(Vector4::new(500.0, 250.0, 1000.0, 0.0), 4.6);
        match encode(SetpointKind::RotorSpeed, &out, &a, (1, 1), 0.5, true).unwrap() {
            MavMessage::HIL_ACTUATOR_CONTROLS(m) => {
                assert_eq!(&m.controls[..4], &[0.5, 0.25, 1.0, 0.0]);
                assert_eq!(m.time_usec, 500_000);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_reference_is_reported_in_ned_and_never_non_finite() {
        use crate::trajectory::Reference;
        use mavlink::dialects::common::MavMessage::POSITION_TARGET_LOCAL_NED;
        // 1 m east, 2 m north, 3 m up, climbing at 0.5 m/s.
        let mut r = Reference::hold(Vector3::new(1.0, 2.0, 3.0), 0.0);
        r.velocity.z = 0.5;
        let Some(POSITION_TARGET_LOCAL_NED(m)) = reference(&r, 1.25) else {
            panic!()
        };
        assert_eq!((m.x, m.y, m.z), (2.0, 1.0, -3.0));
        assert_eq!(m.vz, -0.5);
        assert_eq!(m.time_boot_ms, 1250);
        r.position.x = f64::NAN;
        assert!(reference(&r, 1.0).is_none());
    }

    #[test]
    fn a_non_finite_output_is_refused_not_sent() {
        let a = Airframe::table1();
        let out = output(Vector4::repeat(600.0), f64::NAN);
        assert!(encode(SetpointKind::Attitude, &out, &a, (1, 1), 0.0, false).is_err());
    }
}
