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
    pub(super) fn on_setpoint(&mut self, kind: &str, s: Result<Setpoint, SetpointError>) {
        match s {
            Ok(s) => {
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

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
