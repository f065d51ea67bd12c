//! When a lockstep peer sends its setpoint again for want of an answer: a retransmission timer
//! that adapts to the measured round trip, as TCP's does (RFC 6298: a smoothed round trip and
//! its mean deviation, the timeout their sum with four deviations, doubled on each loss in a
//! row). No socket, no clock: the caller reports round trips and expiries.
//!
//! A lost datagram (the setpoint, so the vehicle never stepped; or its answer, so it stepped and
//! must not step again) costs one timeout. A fixed 5 ms timer made each loss cost about 10 ms on
//! loopback, where a round trip takes tens of microseconds; this one waits a few round trips, at
//! least [`FLOOR`]. A resend is always safe (the vehicle names each step by the setpoint's
//! timestamp and answers a repeat without stepping again); a resend sent too early only wastes
//! two datagrams, so the timeout also tracks a slow link's jitter and does not fire early on it.
//!
//! Karn's rule: a step answered after a resend gives no sample, since the answer may be to
//! either copy.
//!
//! The request protocols (a COMMAND_LONG until its COMMAND_ACK, a PARAM_REQUEST_READ or
//! PARAM_SET until its PARAM_VALUE) use the same timer with their own bounds ([`REQUESTS`]): a
//! fixed second a try made each lost command cost a second, and fit only four tries in a
//! parameter's patience.

use std::time::Duration;

/// The bounds of a retransmission timer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bounds {
    /// The timeout never falls below this.
    pub floor: Duration,
    /// Nor rises above it.
    pub ceiling: Duration,
    /// The timeout before the first round trip is measured.
    pub initial: Duration,
}

/// Lockstep setpoints: a loopback round trip takes 20-60 µs; a scheduler's hiccup on a busy core
/// takes longer, and a resend then wastes two datagrams, nothing more. The link's loss timeout
/// is seconds: resends keep probing meanwhile.
pub const LOCKSTEP: Bounds = Bounds {
    floor: Duration::from_micros(250),
    ceiling: Duration::from_millis(200),
    initial: Duration::from_millis(5),
};

/// Requests (commands, parameters): an autopilot answers from its own loops, tens of
/// milliseconds at worst. Until a round trip is measured a try waits half a second, as
/// MAVSDK's fixed timer does, and no try waits longer: a request's patience then holds at
/// least seven tries, so a link that loses one datagram in ten each way fails a request about
/// once in 10^5, where 1 s tries (four in 3.5 s) failed about once in 800.
pub const REQUESTS: Bounds = Bounds {
    floor: Duration::from_millis(20),
    ceiling: Duration::from_millis(500),
    initial: Duration::from_millis(500),
};

/// The retransmission timer of one peer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResendTimer {
    bounds: Bounds,
    /// Smoothed round trip, s (None before the first sample).
    srtt: Option<f64>,
    /// Its mean deviation, s.
    rttvar: f64,
    /// Timeouts in a row on the current step (each doubles the wait).
    backoff: u32,
}

impl ResendTimer {
    /// No round trip measured yet: the wait is `bounds.initial`.
    pub const fn new(bounds: Bounds) -> Self {
        Self {
            bounds,
            srtt: None,
            rttvar: 0.0,
            backoff: 0,
        }
    }

    /// How long to wait for the answer before sending again: `srtt + 4 rttvar`, at least the
    /// floor, doubled for each timeout in a row, at most the ceiling.
    pub fn timeout(&self) -> Duration {
        let Bounds {
            floor,
            ceiling,
            initial,
        } = self.bounds;
        let base = match self.srtt {
            None => initial.as_secs_f64(),
            Some(srtt) => (srtt + 4.0 * self.rttvar).max(floor.as_secs_f64()),
        };
        let backed = base * f64::from(1u32 << self.backoff.min(16));
        Duration::from_secs_f64(backed.min(ceiling.as_secs_f64()))
    }

    /// A step answered `rtt` after its only send (a step that needed a resend gives no sample:
    /// call [`Self::answered`] alone). Ends any backoff.
    pub fn sample(&mut self, rtt: Duration) {
        let r = rtt.as_secs_f64();
        match self.srtt {
            None => {
                self.srtt = Some(r);
                self.rttvar = r / 2.0;
            }
            Some(srtt) => {
                self.rttvar = 0.75 * self.rttvar + 0.25 * (srtt - r).abs();
                self.srtt = Some(0.875 * srtt + 0.125 * r);
            }
        }
        self.backoff = 0;
    }

    /// The step was answered (after resends, or not): the next one starts without backoff.
    pub fn answered(&mut self) {
        self.backoff = 0;
    }

    /// The wait ran out and the setpoint goes again: the next wait is twice as long.
    pub fn expired(&mut self) {
        self.backoff = (self.backoff + 1).min(16);
    }

    /// The smoothed round trip, if measured.
    pub fn srtt(&self) -> Option<Duration> {
        self.srtt.map(Duration::from_secs_f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const US: Duration = Duration::from_micros(1);
    const FLOOR: Duration = LOCKSTEP.floor;
    const CEILING: Duration = LOCKSTEP.ceiling;

    #[test]
    fn before_any_round_trip_it_waits_the_initial_time() {
        assert_eq!(ResendTimer::new(LOCKSTEP).timeout(), LOCKSTEP.initial);
        assert_eq!(ResendTimer::new(REQUESTS).timeout(), REQUESTS.initial);
    }

    #[test]
    fn a_steady_loopback_round_trip_gives_the_floor() {
        let mut t = ResendTimer::new(LOCKSTEP);
        for _ in 0..100 {
            t.sample(30 * US);
        }
        assert_eq!(t.timeout(), FLOOR);
        assert!((t.srtt().unwrap().as_secs_f64() - 30e-6).abs() < 1e-9);
    }

    #[test]
    fn a_slow_jittery_link_waits_past_its_slowest_round_trips() {
        // Round trips spread evenly over 0-10 ms (0-5 ms of delay each way).
        let mut t = ResendTimer::new(LOCKSTEP);
        let mut worst_early = 0;
        for k in 0..10_000u64 {
            let rtt = Duration::from_micros((k * 7919) % 10_000);
            if rtt > t.timeout() {
                worst_early += 1;
            }
            t.sample(rtt);
        }
        // RFC 6298's timeout fires early on a few per cent of such round trips at most.
        assert!(worst_early < 500, "{worst_early} early of 10,000");
        assert!(t.timeout() > Duration::from_millis(8), "{:?}", t.timeout());
    }

    #[test]
    fn each_loss_in_a_row_doubles_the_wait_up_to_the_ceiling() {
        let mut t = ResendTimer::new(LOCKSTEP);
        for _ in 0..50 {
            t.sample(Duration::from_millis(1));
        }
        let base = t.timeout().as_secs_f64();
        let near = |a: Duration, b: f64| (a.as_secs_f64() - b).abs() < 1e-8;
        t.expired();
        assert!(near(t.timeout(), base * 2.0));
        t.expired();
        assert!(near(t.timeout(), base * 4.0), "{:?} {base}", t.timeout());
        for _ in 0..40 {
            t.expired();
        }
        assert_eq!(t.timeout(), CEILING);
        t.answered();
        assert!(near(t.timeout(), base));
    }

    #[test]
    fn a_backed_off_wait_starts_from_the_floor() {
        let mut t = ResendTimer::new(REQUESTS);
        t.sample(100 * US);
        let waits: Vec<u128> = (0..8)
            .map(|_| {
                let w = t.timeout().as_millis();
                t.expired();
                w
            })
            .collect();
        assert_eq!(waits, vec![20, 40, 80, 160, 320, 500, 500, 500]);
    }

    #[test]
    fn a_sample_ends_the_backoff_and_moves_the_estimate_an_eighth() {
        let mut t = ResendTimer::new(LOCKSTEP);
        t.sample(Duration::from_millis(8));
        t.expired();
        t.sample(Duration::from_millis(16));
        let srtt = t.srtt().unwrap().as_secs_f64();
        assert!((srtt - 0.009).abs() < 1e-12, "{srtt}");
        // rttvar = 0.75 * 4 ms + 0.25 * 8 ms = 5 ms: 9 + 20 ms.
        assert!((t.timeout().as_secs_f64() - 0.029).abs() < 1e-9);
    }
}
