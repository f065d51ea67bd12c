//! Property tests (proptest) over every field of the three setpoint messages through the real
//! dispatch (`Server::handle`, a server bound on an OS-chosen loopback port): a setpoint is
//! accepted exactly when each of its used fields is finite and within its documented limit;
//! a rejected one is rejected whole, counted, and leaves the previous setpoint in force.

use super::Server;
use crate::Config;
use mavlink::dialects::common::*;
use mavlink::{MavHeader, MavlinkVersion};
use proptest::prelude::*;
use protocol::link::Received;
use protocol::setpoint::{
    MAX_ACCELERATION, MAX_BODY_RATE, MAX_POSITION, MAX_VELOCITY, MAX_YAW, QUATERNION_TOLERANCE,
};

/// A server on its own runtime (kept alive, and entered, while the server is used).
fn server() -> (tokio::runtime::Runtime, Server) {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let mut config = Config::for_instance(0);
    config.bind = "127.0.0.1:0".parse().unwrap();
    config.remotes.clear();
    let server = rt.block_on(Server::bind(config)).unwrap();
    (rt, server)
}

fn received(message: MavMessage) -> Received {
    Received {
        header: MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 0,
        },
        version: MavlinkVersion::V2,
        message,
        from: "127.0.0.1:9".parse().unwrap(),
    }
}

fn attitude(field: usize, v: f32) -> MavMessage {
    let mut m = SET_ATTITUDE_TARGET_DATA {
        time_boot_ms: 0,
        q: [1.0, 0.0, 0.0, 0.0],
        body_roll_rate: 0.1,
        body_pitch_rate: -0.1,
        body_yaw_rate: 0.0,
        thrust: 0.4,
        target_system: 1,
        target_component: 1,
        type_mask: AttitudeTargetTypemask::empty(),
        thrust_body: [0.0; 3],
    };
    match field {
        0..=3 => m.q[field] = v,
        4 => m.body_roll_rate = v,
        5 => m.body_pitch_rate = v,
        6 => m.body_yaw_rate = v,
        _ => m.thrust = v,
    }
    MavMessage::SET_ATTITUDE_TARGET(m)
}

/// Whether SET_ATTITUDE_TARGET with `v` in `field` is valid (the baseline is).
fn attitude_ok(field: usize, v: f32) -> Option<bool> {
    let v64 = v as f64;
    Some(match field {
        0..=3 => {
            if !v.is_finite() {
                false
            } else {
                let mut q = [1.0f64, 0.0, 0.0, 0.0];
                q[field] = v64;
                let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
                // Close to the tolerance the f32 rounding decides: no claim there.
                if ((n - 1.0).abs() - QUATERNION_TOLERANCE).abs() < 1e-6 {
                    return None;
                }
                (n - 1.0).abs() <= QUATERNION_TOLERANCE
            }
        }
        4..=6 => v.is_finite() && v64.abs() <= MAX_BODY_RATE,
        _ => v.is_finite() && (0.0..=1.0).contains(&v64),
    })
}

fn rotors(field: usize, v: f32) -> MavMessage {
    let mut controls = [0.0f32; 16];
    controls[..4].copy_from_slice(&[0.5; 4]);
    controls[field] = v;
    MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
        time_usec: 0,
        controls,
        mode: MavModeFlag::empty(),
        flags: HilActuatorControlsFlags::empty(),
    })
}

fn position(field: usize, v: f32) -> MavMessage {
    let mut f = [1.0f32, 2.0, -3.0, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 0.5, 0.1];
    f[field] = v;
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: 0,
        x: f[0],
        y: f[1],
        z: f[2],
        vx: f[3],
        vy: f[4],
        vz: f[5],
        afx: f[6],
        afy: f[7],
        afz: f[8],
        yaw: f[9],
        yaw_rate: f[10],
        type_mask: PositionTargetTypemask::empty(),
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
    })
}

fn position_ok(field: usize, v: f32) -> bool {
    v.is_finite() && (v as f64).abs() <= position_limit(field)
}

/// Values that probe every class: NaN, infinities, huge, around the field's `limit` (half of
/// them within 50 % of it, either side, either sign), anything.
fn value(limit: f64) -> impl Strategy<Value = f32> {
    let l = limit as f32;
    prop_oneof![
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => Just(f32::MAX),
        1 => Just(-0.0f32),
        1 => any::<f32>(),
        6 => (-1.5 * l)..(1.5 * l),
    ]
}

/// The limit each field is checked against (1 for quaternion components and normalised values).
fn attitude_limit(field: usize) -> f64 {
    if (4..=6).contains(&field) {
        MAX_BODY_RATE
    } else {
        1.0
    }
}

fn position_limit(field: usize) -> f64 {
    match field {
        0..=2 => MAX_POSITION,
        3..=5 => MAX_VELOCITY,
        6..=8 => MAX_ACCELERATION,
        9 => MAX_YAW,
        _ => MAX_BODY_RATE,
    }
}

/// Applies a good setpoint, then `bad_or_good`; checks the outcome against `ok`.
fn check(
    server: &mut Server,
    good: MavMessage,
    probe: MavMessage,
    ok: bool,
) -> Result<(), TestCaseError> {
    server.handle(received(good));
    let before = server.vehicle.setpoint().map(|s| s.0);
    let rejected = server.counters.setpoints_rejected;
    server.handle(received(probe));
    let after = server.vehicle.setpoint().map(|s| s.0);
    if ok {
        prop_assert_eq!(
            server.counters.setpoints_rejected,
            rejected,
            "a valid setpoint was rejected"
        );
    } else {
        prop_assert_eq!(
            server.counters.setpoints_rejected,
            rejected + 1,
            "counted once"
        );
        prop_assert_eq!(after, before, "the previous setpoint stays in force");
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn set_attitude_target_fields((field, v) in (0usize..8).prop_flat_map(|f| (Just(f), value(attitude_limit(f))))) {
        let (rt, mut s) = server();
        let _in = rt.enter();
        if let Some(ok) = attitude_ok(field, v) {
            check(&mut s, attitude(7, 0.3), attitude(field, v), ok)?;
        }
    }

    #[test]
    fn hil_actuator_controls_fields(field in 0usize..4, v in value(1.0)) {
        let (rt, mut s) = server();
        let _in = rt.enter();
        let ok = v.is_finite() && (0.0..=1.0).contains(&v);
        check(&mut s, rotors(0, 0.3), rotors(field, v), ok)?;
    }

    #[test]
    fn set_position_target_local_ned_fields((field, v) in (0usize..11).prop_flat_map(|f| (Just(f), value(position_limit(f))))) {
        let (rt, mut s) = server();
        let _in = rt.enter();
        check(&mut s, position(0, 0.5), position(field, v), position_ok(field, v))?;
    }
}
