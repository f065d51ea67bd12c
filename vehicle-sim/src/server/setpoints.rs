//! Setpoint intake: a validated setpoint replaces the one in force (and, in lockstep, advances
//! time one step); a rejected one changes nothing, is counted, and is reported by a STATUSTEXT
//! at most once a second (with how many were rejected since the last report).

use super::Counters;
use crate::vehicle::Vehicle;
use mavlink::dialects::common::MavSeverity;
use protocol::link::Link;
use protocol::setpoint::{Setpoint, SetpointError};
use std::net::SocketAddr;
use std::time::Instant;

/// Who sent a setpoint: its address and its (system, component) id.
pub type Source = (SocketAddr, (u8, u8));

/// The last lockstep setpoint run: its kind, timestamp (µs) and sender.
pub type LastStep = (&'static str, u64, Source);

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

/// A setpoint as parsed: its message's name, its timestamp (µs; 0 none) and the setpoint or why
/// it does not hold.
pub type Incoming = (&'static str, u64, Result<Setpoint, SetpointError>);

/// What became of a setpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Taken {
    /// In force now (in lockstep: time advances one period).
    Accepted,
    /// A lockstep repeat: answered again, time not advanced.
    Repeat,
    /// Refused: nothing changed (counted, and reported at most once a second).
    Rejected,
}

/// The setpoint intake's state: the rejections' rate limit and, in lockstep, the last setpoint
/// run.
#[derive(Debug, Clone, Default)]
pub struct Intake {
    rejects: RejectReports,
    /// The kind, timestamp and sender of the last lockstep setpoint (a repeat is answered, not
    /// run).
    last_step: Option<LastStep>,
    /// Signing rejections reported so far, and when.
    pub signing_reported: protocol::signing::RejectReports,
}

impl Intake {
    /// A setpoint message from `source`, validated by `protocol::setpoint` (`kind` names it in
    /// the logs), into `vehicle`. In lockstep each one advances the vehicle one period and is
    /// answered with the new ODOMETRY (the caller's, on [`Taken::Accepted`]), except a repeat:
    /// a setpoint of the same kind from the same sender whose non-zero timestamp is not newer
    /// than the last one run, by less than [`REPEAT_WINDOW_US`] (a client resending because an
    /// answer was lost, or a resend overtaken by its successor). A repeat does not advance time
    /// again; it only has the answer sent again. Another sender (a new client), a timestamp
    /// further back (a client starting its stamps again) and 0 ("no timestamp") are run.
    pub fn setpoint(
        &mut self,
        (kind, stamp, s): Incoming,
        source: Source,
        lockstep: bool,
        vehicle: &mut Vehicle,
        counters: &mut Counters,
        link: &mut Link,
    ) -> Taken {
        match s {
            Ok(s) => {
                if lockstep {
                    if is_repeat(self.last_step, kind, stamp, source) {
                        counters.lockstep_repeats += 1;
                        return Taken::Repeat;
                    }
                    self.last_step = Some((kind, stamp, source));
                }
                counters.setpoints_accepted += 1;
                vehicle.accept_setpoint(s);
                Taken::Accepted
            }
            Err(e) => {
                self.rejected(kind, &e.to_string(), counters, link);
                Taken::Rejected
            }
        }
    }

    /// A setpoint or input of `kind` that does not hold, and why: nothing changes; counted, and
    /// reported by a STATUSTEXT at most once a second.
    pub fn rejected(
        &mut self,
        kind: &'static str,
        why: &str,
        counters: &mut Counters,
        link: &mut Link,
    ) {
        counters.setpoints_rejected += 1;
        tracing::debug!("{kind} rejected: {why}");
        if let Some(n) = self.rejects.note(Instant::now()) {
            super::say(
                link,
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("{n} setpoint(s) rejected: {why}"),
            );
        }
    }
}

/// How far behind the last lockstep timestamp a setpoint still counts as a repeat, µs (ten
/// periods at 100 Hz: further back it is a new client starting its own stamps).
pub const REPEAT_WINDOW_US: u64 = 100_000;

/// Whether a lockstep setpoint of `kind` stamped `stamp` (µs) from `source` repeats the one
/// run last.
pub fn is_repeat(last: Option<LastStep>, kind: &str, stamp: u64, source: Source) -> bool {
    match last {
        Some((k, last, from)) if k == kind && from == source && stamp != 0 => {
            stamp <= last && last - stamp < REPEAT_WINDOW_US
        }
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    const HIL: &str = "HIL_ACTUATOR_CONTROLS";

    fn client(port: u16, system: u8) -> Source {
        (SocketAddr::from(([127, 0, 0, 1], port)), (system, 190))
    }

    #[test]
    fn repeats_are_the_same_or_older_stamps_of_the_same_kind_and_sender_within_100_ms() {
        let a = client(40_000, 255);
        let last = Some((HIL, 50_000, a));
        assert!(is_repeat(last, HIL, 50_000, a));
        assert!(is_repeat(last, HIL, 40_000, a), "overtaken");
        assert!(!is_repeat(last, HIL, 60_000, a), "newer: run");
        assert!(
            !is_repeat(last, "SET_ATTITUDE_TARGET", 50_000, a),
            "another kind"
        );
        assert!(!is_repeat(last, HIL, 0, a), "no timestamp");
        let late = Some((HIL, 5_000_000, a));
        assert!(!is_repeat(late, HIL, 10_000, a), "stamps started again");
        assert!(!is_repeat(Some((HIL, 150_000, a)), HIL, 10_000, a));
        assert!(!is_repeat(None, HIL, 10_000, a));
    }

    #[test]
    fn a_new_clients_first_steps_are_never_repeats_even_with_the_same_stamps() {
        // The last client flew to 50 ms; a new one (another port, or another system id on the
        // same port) starts its own stamps at 10 ms: each of its steps runs.
        let old = client(40_000, 255);
        let last = Some((HIL, 50_000, old));
        for new in [client(40_001, 255), client(40_000, 254)] {
            for stamp in (10_000..=50_000).step_by(10_000) {
                assert!(!is_repeat(last, HIL, stamp, new), "{new:?} at {stamp}");
            }
        }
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
