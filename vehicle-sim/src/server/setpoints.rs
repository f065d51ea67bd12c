//! Setpoint intake: a validated setpoint replaces the one in force (and, in lockstep, advances
//! time one step); a rejected one changes nothing, is counted, and is reported by a STATUSTEXT
//! at most once a second (with how many were rejected since the last report).

use super::Server;
use mavlink::dialects::common::MavSeverity;
use protocol::setpoint::{Setpoint, SetpointError};
use std::time::Instant;

/// Rejected-setpoint reports are at most this frequent, s.
pub const REJECT_REPORT_PERIOD: f64 = 1.0;

/// Rate limit of the rejection reports (wall clock: a flood in lockstep is still reported).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RejectReports {
    last: Option<Instant>,
    unreported: u64,
}

impl RejectReports {
    /// Notes one rejection at `now`; `Some(n)` when a report of `n` rejections is due.
    pub fn note(&mut self, now: Instant) -> Option<u64> {
        self.unreported += 1;
        let due = self
            .last
            .is_none_or(|t| now.duration_since(t).as_secs_f64() >= REJECT_REPORT_PERIOD);
        if !due {
            return None;
        }
        self.last = Some(now);
        Some(std::mem::take(&mut self.unreported))
    }
}

impl Server {
    /// A setpoint message, validated by `protocol::setpoint` (`kind` names it in the logs).
    /// A setpoint from a peer. In lockstep each one advances the vehicle one period and is
    /// answered with the new ODOMETRY, except a repeat: a setpoint of the same kind whose
    /// non-zero timestamp is not newer than the last one run, by less than [`REPEAT_WINDOW_US`]
    /// (a client resending because an answer was lost, or a resend overtaken by its successor).
    /// A repeat does not advance time again; it only has the answer sent again. A timestamp
    /// further back starts a new stream (another client), and 0 means "no timestamp": run.
    pub(super) fn on_setpoint(
        &mut self,
        kind: &'static str,
        stamp: u64,
        s: Result<Setpoint, SetpointError>,
    ) {
        match s {
            Ok(s) => {
                if self.config.lockstep {
                    if is_repeat(self.last_lockstep_stamp, kind, stamp) {
                        self.counters.lockstep_repeats += 1;
                        self.lockstep_answer();
                        return;
                    }
                    self.last_lockstep_stamp = Some((kind, stamp));
                }
                self.counters.setpoints_accepted += 1;
                self.vehicle.accept_setpoint(s);
                if self.config.lockstep {
                    self.lockstep_advance();
                }
            }
            Err(e) => {
                self.counters.setpoints_rejected += 1;
                tracing::debug!("{kind} rejected: {e}");
                if let Some(n) = self.rejects.note(Instant::now()) {
                    self.status_text(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        &format!("{n} setpoint(s) rejected: {e}"),
                    );
                }
            }
        }
    }
}

/// How far behind the last lockstep timestamp a setpoint still counts as a repeat, µs (ten
/// periods at 100 Hz: further back it is a new client starting its own stamps).
pub const REPEAT_WINDOW_US: u64 = 100_000;

/// Whether a lockstep setpoint of `kind` stamped `stamp` (µs) repeats one already run.
pub fn is_repeat(last: Option<(&'static str, u64)>, kind: &str, stamp: u64) -> bool {
    match last {
        Some((k, last)) if k == kind && stamp != 0 => {
            stamp <= last && last - stamp < REPEAT_WINDOW_US
        }
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn repeats_are_the_same_or_older_stamps_of_the_same_kind_within_a_second() {
        let last = Some(("HIL_ACTUATOR_CONTROLS", 50_000));
        assert!(is_repeat(last, "HIL_ACTUATOR_CONTROLS", 50_000));
        assert!(
            is_repeat(last, "HIL_ACTUATOR_CONTROLS", 40_000),
            "overtaken"
        );
        assert!(
            !is_repeat(last, "HIL_ACTUATOR_CONTROLS", 60_000),
            "newer: run"
        );
        assert!(
            !is_repeat(last, "SET_ATTITUDE_TARGET", 50_000),
            "another kind"
        );
        assert!(!is_repeat(last, "HIL_ACTUATOR_CONTROLS", 0), "no timestamp");
        let late = Some(("HIL_ACTUATOR_CONTROLS", 5_000_000));
        assert!(
            !is_repeat(late, "HIL_ACTUATOR_CONTROLS", 10_000),
            "a new client"
        );
        assert!(!is_repeat(
            Some(("HIL_ACTUATOR_CONTROLS", 150_000)),
            "HIL_ACTUATOR_CONTROLS",
            10_000
        ));
        assert!(!is_repeat(None, "HIL_ACTUATOR_CONTROLS", 10_000));
    }

    #[test]
    fn reports_at_most_once_a_second_with_the_count() {
        let t0 = Instant::now();
        let mut r = RejectReports::default();
        assert_eq!(
            r.note(t0),
            Some(1),
            "the first rejection is reported at once"
        );
        for k in 1..=9 {
            assert_eq!(r.note(t0 + Duration::from_millis(100 * k)), None);
        }
        assert_eq!(r.note(t0 + Duration::from_millis(1000)), Some(10));
        assert_eq!(r.note(t0 + Duration::from_millis(1500)), None);
    }
}
