//! The telemetry scheduler: default rates from the contract, changeable with
//! SET_MESSAGE_INTERVAL, paced by simulated time.

use super::messages::{build, heartbeat, producible, Context};
use crate::vehicle::Vehicle;
use mavlink::dialects::common::*;
use mavlink::MessageData;
use protocol::link::Link;
use std::net::SocketAddr;

/// Default rates (Hz) of the contract's streams (DESIGN.md, "Messages").
pub const DEFAULT_RATES: &[(u32, f64)] = &[
    (HEARTBEAT_DATA::ID, 1.0),
    (SYS_STATUS_DATA::ID, 5.0),
    (EXTENDED_SYS_STATE_DATA::ID, 5.0),
    (ATTITUDE_DATA::ID, 100.0),
    (ATTITUDE_QUATERNION_DATA::ID, 50.0),
    (LOCAL_POSITION_NED_DATA::ID, 50.0),
    (ODOMETRY_DATA::ID, 100.0),
    (HIGHRES_IMU_DATA::ID, 50.0),
    (ESC_STATUS_DATA::ID, 10.0),
    (ATTITUDE_TARGET_DATA::ID, 10.0),
    (GLOBAL_POSITION_INT_DATA::ID, 10.0),
    (HOME_POSITION_DATA::ID, 0.5),
    (MISSION_CURRENT_DATA::ID, 1.0),
    (GPS_RAW_INT_DATA::ID, 5.0),
    (BATTERY_STATUS_DATA::ID, 1.0),
    // Sent only while orbiting (PX4's onboard-link rate).
    (ORBIT_EXECUTION_STATUS_DATA::ID, 5.0),
];

#[derive(Debug, Clone, Copy, PartialEq)]
struct Stream {
    id: u32,
    default_interval: Option<f64>,
    interval: Option<f64>,
    next_due: f64,
}

/// Why an interval request was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntervalError {
    /// We never produce that message.
    Unsupported,
    /// Interval negative (other than -1) or absurd.
    Invalid,
}

/// Per-message intervals and due times, s.
#[derive(Debug, Clone, PartialEq)]
pub struct Streams {
    streams: Vec<Stream>,
}

impl Default for Streams {
    fn default() -> Self {
        let streams = producible()
            .map(|id| {
                let default_interval = DEFAULT_RATES
                    .iter()
                    .find(|(i, _)| *i == id)
                    .map(|(_, hz)| 1.0 / hz);
                Stream {
                    id,
                    default_interval,
                    interval: default_interval,
                    next_due: 0.0,
                }
            })
            .collect();
        Self { streams }
    }
}

impl Streams {
    /// SET_MESSAGE_INTERVAL: `interval_us` > 0 sets it, 0 restores the default, -1 disables.
    pub fn set_interval(
        &mut self,
        id: u32,
        interval_us: f64,
        now: f64,
    ) -> Result<(), IntervalError> {
        let s = self
            .streams
            .iter_mut()
            .find(|s| s.id == id)
            .ok_or(IntervalError::Unsupported)?;
        if !interval_us.is_finite() {
            return Err(IntervalError::Invalid);
        }
        s.interval = if interval_us == -1.0 {
            None
        } else if interval_us == 0.0 {
            s.default_interval
        } else if interval_us > 0.0 && interval_us <= 1e9 {
            // Fastest: 1 kHz (one physics step).
            Some((interval_us * 1e-6).max(1e-3))
        } else {
            return Err(IntervalError::Invalid);
        };
        s.next_due = now;
        Ok(())
    }

    /// The interval in force, µs (-1 when disabled), for MESSAGE_INTERVAL.
    pub fn interval_us(&self, id: u32) -> Option<i32> {
        self.streams
            .iter()
            .find(|s| s.id == id)
            .map(|s| match s.interval {
                Some(i) => (i * 1e6).round() as i32,
                None => -1,
            })
    }

    /// When the next message falls due, s of simulated time (`None`: every stream is off).
    pub fn next_due(&self) -> Option<f64> {
        self.streams
            .iter()
            .filter(|s| s.interval.is_some())
            .map(|s| s.next_due)
            .reduce(f64::min)
    }

    /// The messages due at simulated time `now`; each is rescheduled one interval on (or from
    /// now, if it fell more than an interval behind).
    pub fn due(&mut self, now: f64, out: &mut Vec<u32>) {
        for s in &mut self.streams {
            let Some(interval) = s.interval else { continue };
            // Half a physics step of slack against rounding of the due times.
            if s.next_due <= now + 5e-4 {
                out.push(s.id);
                s.next_due += interval;
                if s.next_due <= now {
                    s.next_due = now + interval;
                }
            }
        }
    }
}

/// What goes out on the clock: the streams, and the greeting of newcomers (buffers reused, so
/// sending allocates nothing).
#[derive(Debug, Default)]
pub struct Telemetry {
    /// The streams' intervals and due times.
    pub streams: Streams,
    due: Vec<u32>,
    greet: Vec<SocketAddr>,
}

impl Telemetry {
    /// Sends every stream message due at the vehicle's simulated time, but `skip` (lockstep
    /// answers each step with its own ODOMETRY).
    pub fn send_due(&mut self, skip: Option<u32>, c: &Context, link: &mut Link) {
        self.due.clear();
        self.streams.due(c.vehicle.time(), &mut self.due);
        for &id in self.due.iter().filter(|id| Some(**id) != skip) {
            if let Some(m) = build(id, c) {
                link.send(&m);
            }
        }
    }

    /// One HEARTBEAT of `vehicle` to each newcomer the peer table says to greet, to it alone (in
    /// lockstep, time and every stream stand still until its first setpoint; and a young peer is
    /// sent no broadcast: `protocol::link::PeerTable`'s policy, no amplifier of spoofed
    /// sources).
    pub fn greet_newcomers(&mut self, vehicle: &Vehicle, link: &mut Link) {
        self.greet.clear();
        link.take_greetings(&mut self.greet);
        if !self.greet.is_empty() {
            let hb = heartbeat(vehicle);
            for &addr in &self.greet {
                link.send_to(addr, &hb);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(streams: &mut Streams, id: u32, seconds: f64) -> usize {
        let mut n = 0;
        let mut out = Vec::new();
        for k in 0..(seconds * 1000.0) as usize {
            out.clear();
            streams.due(k as f64 * 1e-3, &mut out);
            n += out.iter().filter(|i| **i == id).count();
        }
        n
    }

    #[test]
    fn default_rates_over_ten_seconds() {
        let mut s = Streams::default();
        assert_eq!(count(&mut s.clone(), ATTITUDE_DATA::ID, 10.0), 1000);
        assert_eq!(
            count(&mut s.clone(), LOCAL_POSITION_NED_DATA::ID, 10.0),
            500
        );
        assert_eq!(count(&mut s.clone(), HEARTBEAT_DATA::ID, 10.0), 10);
        assert_eq!(count(&mut s, HOME_POSITION_DATA::ID, 10.0), 5);
    }

    #[test]
    fn set_interval_changes_disables_and_restores() {
        let mut s = Streams::default();
        let lpn = LOCAL_POSITION_NED_DATA::ID;
        s.set_interval(lpn, 100_000.0, 0.0).unwrap();
        assert_eq!(count(&mut s.clone(), lpn, 10.0), 100);
        s.set_interval(lpn, -1.0, 0.0).unwrap();
        assert_eq!(count(&mut s.clone(), lpn, 10.0), 0);
        assert_eq!(s.interval_us(lpn), Some(-1));
        s.set_interval(lpn, 0.0, 0.0).unwrap();
        assert_eq!(s.interval_us(lpn), Some(20_000));
        assert_eq!(
            s.set_interval(9999, 1000.0, 0.0),
            Err(IntervalError::Unsupported)
        );
        assert_eq!(s.set_interval(lpn, -5.0, 0.0), Err(IntervalError::Invalid));
        // AUTOPILOT_VERSION is not streamed by default but can be.
        let av = AUTOPILOT_VERSION_DATA::ID;
        assert_eq!(s.interval_us(av), Some(-1));
        s.set_interval(av, 1e6, 0.0).unwrap();
        assert_eq!(count(&mut s, av, 10.0), 10);
    }
}
