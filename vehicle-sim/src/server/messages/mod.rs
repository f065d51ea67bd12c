//! What the vehicle sends: one small builder per message, chosen by id from [`BUILDERS`]
//! (streamed by [`super::streams`] or sent on REQUEST_MESSAGE). Frames are converted by
//! `protocol::frames`, units by `protocol::units`; times are simulated time.
//!
//! (What the offboard makes of them is `protocol::state`.)

mod mission;
mod position;
mod sensors;
mod status;

pub use mission::statustext;
pub use status::heartbeat;

use crate::home::Home;
use crate::vehicle::Vehicle;
use mavlink::dialects::common::*;
use mavlink::MessageData;
use mission::*;
use nalgebra::{UnitQuaternion, Vector3};
use position::*;
use protocol::frames;
use protocol::link::LinkStats;
use sensors::*;
use status::*;

/// What the builders need besides the vehicle.
pub struct Context<'a> {
    /// The vehicle.
    pub vehicle: &'a Vehicle,
    /// Home.
    pub home: Home,
    /// System id (for AUTOPILOT_VERSION's uid).
    pub system_id: u8,
    /// Link counters (SYS_STATUS errors_comm).
    pub link: LinkStats,
}

impl Context<'_> {
    /// Simulated time, ms (`time_boot_ms`).
    fn time_ms(&self) -> u32 {
        (self.vehicle.time() * 1e3).round() as u32
    }
    /// Simulated time, µs (`time_usec`).
    fn time_us(&self) -> u64 {
        (self.vehicle.time() * 1e6).round() as u64
    }
    /// Position, m, NED.
    fn position_ned(&self) -> Vector3<f64> {
        frames::enu_to_ned(&self.vehicle.measured().position)
    }
    /// Velocity, m/s, NED.
    fn velocity_ned(&self) -> Vector3<f64> {
        frames::enu_to_ned(&self.vehicle.measured().velocity)
    }
    /// Body rates, rad/s, FRD.
    fn rates_frd(&self) -> Vector3<f64> {
        frames::flu_to_frd(&self.vehicle.measured().body_rates)
    }
    /// Remaining battery, % (0..100).
    fn battery_percent(&self) -> i8 {
        let b = self.vehicle.battery();
        (b.remaining(&self.vehicle.settings.battery) * 100.0).round() as i8
    }
    /// Latitude, longitude (degE7) and altitude above mean sea level (mm) of the vehicle.
    fn global_int(&self) -> (i32, i32, i32) {
        self.global_int_at(&self.position_ned())
    }
    /// The same of a position, m NED from home.
    fn global_int_at(&self, p: &Vector3<f64>) -> (i32, i32, i32) {
        self.home.global_int(p)
    }
    /// Attitude, FRD -> NED.
    fn attitude_ned(&self) -> UnitQuaternion<f64> {
        frames::attitude_enu_flu_to_ned_frd(&self.vehicle.measured().attitude)
    }
}

/// A message builder.
type Builder = fn(&Context) -> MavMessage;

/// Every message this vehicle can send, by id (streamed or on request).
pub const BUILDERS: &[(u32, Builder)] = &[
    (HEARTBEAT_DATA::ID, |c| heartbeat(c.vehicle)),
    (SYS_STATUS_DATA::ID, sys_status),
    (ATTITUDE_DATA::ID, attitude),
    (ATTITUDE_QUATERNION_DATA::ID, attitude_quaternion),
    (LOCAL_POSITION_NED_DATA::ID, local_position_ned),
    (GLOBAL_POSITION_INT_DATA::ID, global_position_int),
    (ATTITUDE_TARGET_DATA::ID, attitude_target),
    (HIGHRES_IMU_DATA::ID, highres_imu),
    (AUTOPILOT_VERSION_DATA::ID, autopilot_version),
    (HOME_POSITION_DATA::ID, home_position),
    (EXTENDED_SYS_STATE_DATA::ID, extended_sys_state),
    (ESC_STATUS_DATA::ID, esc_status),
    (ODOMETRY_DATA::ID, odometry),
    (MISSION_CURRENT_DATA::ID, mission_current),
    (GPS_RAW_INT_DATA::ID, gps_raw_int),
    (BATTERY_STATUS_DATA::ID, battery_status),
];

/// A builder of a message that exists only in some states.
type WhenBuilder = fn(&Context) -> Option<MavMessage>;

/// The messages sent only in some states (streamed at their rate while they exist).
pub const WHEN_BUILDERS: &[(u32, WhenBuilder)] =
    &[(ORBIT_EXECUTION_STATUS_DATA::ID, orbit_execution_status)];

/// Builds message `id`, if this vehicle produces it (and, for [`WHEN_BUILDERS`], now).
pub fn build(id: u32, c: &Context) -> Option<MavMessage> {
    match BUILDERS.iter().find(|(i, _)| *i == id) {
        Some((_, builder)) => Some(builder(c)),
        None => WHEN_BUILDERS
            .iter()
            .find(|(i, _)| *i == id)
            .and_then(|(_, builder)| builder(c)),
    }
}

/// The ids of every message this vehicle can send.
pub fn producible() -> impl Iterator<Item = u32> {
    BUILDERS
        .iter()
        .map(|(id, _)| *id)
        .chain(WHEN_BUILDERS.iter().map(|(id, _)| *id))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Settings;
    use mavlink::Message;

    #[test]
    fn every_producible_id_builds_that_message() {
        let v = Vehicle::new(Settings::default());
        let c = Context {
            vehicle: &v,
            home: Home::default(),
            system_id: 1,
            link: LinkStats::default(),
        };
        for (id, _) in BUILDERS {
            let id = *id;
            let m = build(id, &c).unwrap_or_else(|| panic!("{id} not built"));
            assert_eq!(m.message_id(), id, "{}", m.message_name());
        }
        assert!(
            build(ORBIT_EXECUTION_STATUS_DATA::ID, &c).is_none(),
            "only while orbiting"
        );
        for (id, _) in super::super::streams::DEFAULT_RATES {
            assert!(
                producible().any(|p| p == *id),
                "{id} streamed but not producible"
            );
        }
        assert!(build(9999, &c).is_none());
    }
}
