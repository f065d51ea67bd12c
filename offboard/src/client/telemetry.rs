//! Telemetry bookkeeping, without a socket: what the vehicle sends (HEARTBEAT, ODOMETRY,
//! ESC_STATUS, STATUSTEXT) kept as its latest state, and the inbox a request waits on. The
//! client's receiving (pumping the socket into it, keeping the setpoint streaming meanwhile) is
//! `Client`'s, in `mod.rs`.

use super::*;

/// STATUSTEXTs kept at most (the oldest go first).
pub const MAX_TEXTS: usize = 32;
/// COMMAND_ACKs and PARAM_VALUEs waiting for a request at most (the oldest go first).
pub const MAX_INBOX: usize = 256;

/// What the vehicle reported, kept as its latest state: no socket, no clock but the arrival
/// stamps (so it is fuzzed on its own, `fuzz/fuzz_targets/client_bookkeeping.rs`).
#[derive(Debug, Default, Clone)]
pub struct Telemetry {
    /// Last valid ODOMETRY, converted.
    pub state: Option<VehicleState>,
    /// When it arrived.
    pub state_at: Option<Instant>,
    /// Last HEARTBEAT of the autopilot.
    pub heartbeat: Option<HEARTBEAT_DATA>,
    /// When it arrived.
    pub heartbeat_at: Option<Instant>,
    /// Rotor speeds from the last ESC_STATUS, rad/s.
    pub rotor_speeds: Option<nalgebra::Vector4<f64>>,
    /// Telemetry that could not be used (non-finite, bad frames).
    pub invalid_telemetry: u64,
    /// ODOMETRY not newer than the state held (a second answer to a resent lockstep setpoint, a
    /// datagram the link duplicated or reordered): counted, and the newer state kept.
    pub stale_states: u64,
    /// The vehicle's STATUSTEXTs (at most [`MAX_TEXTS`]), with their arrival.
    pub texts: VecDeque<(Instant, String)>,
    /// Answers waiting for a request (at most [`MAX_INBOX`]).
    pub inbox: VecDeque<MavMessage>,
}

/// A state older than the one held by more than this, s, is a vehicle started again (its clock
/// from zero), not a late datagram: it replaces the one held.
const RESTART_BEHIND_S: f64 = 1.0;

/// Whether a state stamped `time` (s) is a late or repeated copy beside the one held at `held`.
fn is_stale(time: f64, held: f64) -> bool {
    time <= held && held - time < RESTART_BEHIND_S
}

impl Telemetry {
    /// The vehicle's latest STATUSTEXT, if it came within `within` (wall time).
    pub fn latest_text(&self, within: Duration) -> Option<String> {
        let (at, text) = self.texts.back()?;
        (at.elapsed() <= within).then(|| text.clone())
    }

    /// Takes in one frame; only the vehicle's (`vehicle`: its system and autopilot component,
    /// 0 while unknown) count.
    pub fn absorb(&mut self, vehicle: (u8, u8), r: Received) {
        let from_vehicle = vehicle.0 == 0 || r.sender().0 == vehicle.0;
        if !from_vehicle {
            return;
        }
        match &r.message {
            MavMessage::ODOMETRY(o) => match protocol::state::from_odometry(o) {
                Ok(s) if self.state.is_some_and(|held| is_stale(s.time, held.time)) => {
                    self.stale_states += 1;
                }
                Ok(s) => {
                    self.state = Some(s);
                    self.state_at = Some(Instant::now());
                }
                Err(e) => {
                    self.invalid_telemetry += 1;
                    tracing::warn!("unusable ODOMETRY: {e}");
                }
            },
            MavMessage::ESC_STATUS(e) if e.index == 0 => {
                self.rotor_speeds = Some(nalgebra::Vector4::from(e.rpm.map(rpm_to_rad_s)));
            }
            MavMessage::HEARTBEAT(h) if r.header.component_id == vehicle.1 || vehicle.1 == 0 => {
                self.heartbeat = Some(h.clone());
                self.heartbeat_at = Some(Instant::now());
            }
            MavMessage::STATUSTEXT(t) => {
                let text = t
                    .text
                    .to_str()
                    .unwrap_or("")
                    .trim_end_matches('\0')
                    .to_string();
                tracing::info!("vehicle says: {text}");
                self.texts.push_back((Instant::now(), text));
                while self.texts.len() > MAX_TEXTS {
                    self.texts.pop_front();
                }
            }
            MavMessage::COMMAND_ACK(_) | MavMessage::PARAM_VALUE(_) => {
                self.inbox.push_back(r.message);
                while self.inbox.len() > MAX_INBOX {
                    self.inbox.pop_front();
                }
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn odometry(time_usec: u64) -> Received {
        let o = ODOMETRY_DATA {
            time_usec,
            q: [1.0, 0.0, 0.0, 0.0],
            frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
            child_frame_id: MavFrame::MAV_FRAME_BODY_FRD,
            ..Default::default()
        };
        Received {
            header: mavlink::MavHeader {
                system_id: 1,
                component_id: 1,
                sequence: 0,
            },
            version: mavlink::MavlinkVersion::V2,
            message: MavMessage::ODOMETRY(o),
            from: "127.0.0.1:14580".parse().unwrap(),
        }
    }

    #[test]
    fn a_late_or_repeated_state_is_counted_and_the_newer_one_kept() {
        let mut t = Telemetry::default();
        t.absorb((1, 1), odometry(20_000));
        t.absorb((1, 1), odometry(20_000));
        t.absorb((1, 1), odometry(10_000));
        assert_eq!(t.state.unwrap().time, 0.02);
        assert_eq!(t.stale_states, 2);
        t.absorb((1, 1), odometry(30_000));
        assert_eq!(t.state.unwrap().time, 0.03);
        assert_eq!(t.stale_states, 2);
    }

    #[test]
    fn a_vehicle_started_again_replaces_the_state() {
        let mut t = Telemetry::default();
        t.absorb((1, 1), odometry(90_000_000));
        t.absorb((1, 1), odometry(10_000));
        assert_eq!(t.state.unwrap().time, 0.01);
        assert_eq!(t.stale_states, 0);
    }
}
