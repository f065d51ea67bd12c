//! What the live view shows of a vehicle that PX4 flies: the simulator's truth, as the
//! messages the view's track folds (the same it folds from vehicle-sim's own telemetry), since
//! PX4's telemetry goes to PX4's own ports. No I/O.

use crate::battery::BatterySettings;
use crate::simulator::Simulator;
use mavlink::dialects::common::*;
use protocol::frames;

/// The frame's messages at simulated time `time_us` (us): HEARTBEAT (armed as PX4's motor
/// commands say), LOCAL_POSITION_NED and ATTITUDE of the truth, and with `slow` the battery's
/// SYS_STATUS.
pub fn frame(
    sim: &Simulator,
    armed: bool,
    battery: &BatterySettings,
    time_us: u64,
    slow: bool,
) -> Vec<MavMessage> {
    let s = sim.truth();
    let time_boot_ms = (time_us / 1000) as u32;
    let pos = frames::enu_to_ned(&s.position).cast::<f32>();
    let vel = frames::enu_to_ned(&s.velocity).cast::<f32>();
    let (roll, pitch, yaw) = frames::attitude_enu_flu_to_ned_frd(&s.attitude).euler_angles();
    let rates = frames::flu_to_frd(&s.body_rates).cast::<f32>();
    let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if armed {
        base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    let mut out = vec![
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
            base_mode,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        }),
        MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms,
            x: pos.x,
            y: pos.y,
            z: pos.z,
            vx: vel.x,
            vy: vel.y,
            vz: vel.z,
        }),
        MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms,
            roll: roll as f32,
            pitch: pitch as f32,
            yaw: yaw as f32,
            rollspeed: rates.x,
            pitchspeed: rates.y,
            yawspeed: rates.z,
        }),
    ];
    if slow {
        let b = sim.battery();
        out.push(MavMessage::SYS_STATUS(SYS_STATUS_DATA {
            voltage_battery: (b.open_circuit_voltage(battery) * 1e3).clamp(0.0, 65_534.0) as u16,
            current_battery: -1,
            battery_remaining: (b.remaining(battery) * 100.0).round().clamp(0.0, 100.0) as i8,
            ..Default::default()
        }));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Settings;
    use nalgebra::{UnitQuaternion, Vector3};

    #[test]
    fn the_view_sees_the_truth_in_ned_and_frd() {
        // Sign test: 2 m north-east and 3 m up (ENU), nose 30 deg left of east (ENU yaw
        // +30 deg), read as 2 m north, 1 m east, 3 m up in NED and a NED yaw of 60 deg.
        let s = Settings::default();
        let mut sim = Simulator::new(&s);
        sim.plant_mut().state.position = Vector3::new(1.0, 2.0, 3.0);
        sim.plant_mut().state.attitude =
            UnitQuaternion::from_euler_angles(0.0, 0.0, 30f64.to_radians());
        let m = frame(&sim, true, &s.battery, 2_500_000, true);
        let MavMessage::LOCAL_POSITION_NED(p) = &m[1] else {
            panic!("{m:?}")
        };
        assert_eq!((p.x, p.y, p.z, p.time_boot_ms), (2.0, 1.0, -3.0, 2500));
        let MavMessage::ATTITUDE(a) = &m[2] else {
            panic!("{m:?}")
        };
        assert!((a.yaw - 60f32.to_radians()).abs() < 1e-6, "{}", a.yaw);
        let MavMessage::HEARTBEAT(h) = &m[0] else {
            panic!("{m:?}")
        };
        assert!(h
            .base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
        let MavMessage::SYS_STATUS(b) = &m[3] else {
            panic!("{m:?}")
        };
        assert_eq!(b.battery_remaining, 100);
        assert_eq!(frame(&sim, false, &s.battery, 0, false).len(), 3);
    }
}
