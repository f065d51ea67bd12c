//! How long a lockstep peer polls awake for its answer, adapted to what polling wins. No
//! socket, no clock: the caller reports each spin's outcome.
//!
//! Polling awake saves the tens of microseconds of a wake-up from sleep, but only while both
//! sides have a core: on a busy machine the spinner holds the slice its peer needs, and a
//! lockstep flight ran 22x slower than blocking reads. So a spin that ends without an
//! answer halves the next one; below [`MIN_SPIN`] the peer sleeps on its socket outright, and
//! tries a full spin again (a probe) every [`PROBE_EVERY`] rounds; one that wins restores it.

use std::time::Duration;

/// Below this a spin is not worth starting.
pub const MIN_SPIN: Duration = Duration::from_micros(10);
/// Rounds without spinning between two probes.
pub const PROBE_EVERY: u32 = 64;

/// The spin budget of one lockstep peer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AdaptiveSpin {
    max: Duration,
    budget: Duration,
    /// Rounds since the budget fell to zero.
    idle: u32,
    /// Spins that won and lost (for reports and tests).
    pub won: u64,
    /// See [`Self::won`].
    pub lost: u64,
}

impl AdaptiveSpin {
    /// At most `max` a round (zero: never spin).
    pub fn new(max: Duration) -> Self {
        Self {
            max,
            budget: max,
            idle: 0,
            won: 0,
            lost: 0,
        }
    }

    /// Never spins (made with a zero `max`).
    pub fn is_off(&self) -> bool {
        self.max.is_zero()
    }

    /// How long to poll awake this round (zero: sleep on the socket at once).
    pub fn budget(&mut self) -> Duration {
        if self.budget.is_zero() && !self.max.is_zero() {
            self.idle += 1;
            if self.idle >= PROBE_EVERY {
                self.idle = 0;
                return self.max;
            }
        }
        self.budget
    }

    /// The answer came within the spin.
    pub fn won(&mut self) {
        self.won += 1;
        self.budget = self.max;
        self.idle = 0;
    }

    /// The spin ended without an answer.
    pub fn lost(&mut self) {
        self.lost += 1;
        let half = self.budget / 2;
        self.budget = if half < MIN_SPIN {
            Duration::ZERO
        } else {
            half
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MAX: Duration = Duration::from_micros(100);

    #[test]
    fn winning_keeps_the_full_spin() {
        let mut s = AdaptiveSpin::new(MAX);
        for _ in 0..1000 {
            assert_eq!(s.budget(), MAX);
            s.won();
        }
    }

    #[test]
    fn losing_backs_off_to_sleeping_and_probes_now_and_then() {
        let mut s = AdaptiveSpin::new(MAX);
        let mut spent = Vec::new();
        for _ in 0..8 {
            spent.push(s.budget().as_micros());
            s.lost();
        }
        assert_eq!(spent, vec![100, 50, 25, 12, 0, 0, 0, 0]);
        // Sleeping: a probe of the full spin every PROBE_EVERY rounds.
        let mut s = AdaptiveSpin::new(MAX);
        for _ in 0..4 {
            s.budget();
            s.lost();
        }
        let mut probes = 0;
        for _ in 0..PROBE_EVERY * 10 {
            let b = s.budget();
            if !b.is_zero() {
                probes += 1;
                s.lost();
            }
        }
        assert_eq!(probes, 10);
        // A probe that wins restores spinning.
        for _ in 0..PROBE_EVERY {
            if !s.budget().is_zero() {
                s.won();
            }
        }
        assert_eq!(s.budget(), MAX);
    }

    #[test]
    fn zero_never_spins() {
        let mut s = AdaptiveSpin::new(Duration::ZERO);
        for _ in 0..1000 {
            assert!(s.budget().is_zero());
        }
    }
}
