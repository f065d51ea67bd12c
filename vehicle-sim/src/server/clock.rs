//! The vehicle's clock. Real time: the plant steps at `physics_hz` and catches up with a steady
//! wall clock at every tick, so simulated time does not drift; with a speed factor N
//! (`--speed`, SIM_SPEED) simulated time runs N times the wall clock. A backlog past
//! [`MAX_CATCH_UP`] of wall time (the process was stopped or starved) is dropped rather than
//! replayed. Lockstep: each valid setpoint advances `SIM_LOCKSTEP_DT`. Pure arithmetic on
//! instants the caller reads.

use std::time::Instant;

/// Wall-clock backlog beyond which real time is re-anchored instead of caught up, s.
pub const MAX_CATCH_UP: f64 = 1.0;

/// Real-time pacing: simulated time follows `anchor_sim + speed * (now - anchor)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RealTime {
    anchor: Instant,
    anchor_sim: f64,
    dt: f64,
    speed: f64,
}

/// What a tick of the real-time clock asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Catch {
    /// Physics steps to run now.
    pub steps: u64,
    /// The backlog dropped by re-anchoring, s (`None`: none).
    pub dropped: Option<f64>,
}

impl RealTime {
    /// Starts at simulated time `sim` at wall time `now`, stepping `dt` s, simulated time
    /// running `speed` times the wall clock.
    pub fn new(now: Instant, sim: f64, dt: f64, speed: f64) -> Self {
        Self {
            anchor: now,
            anchor_sim: sim,
            dt,
            speed,
        }
    }

    /// The steps that bring simulated time `sim` up to the wall clock at `now`.
    pub fn catch_up(&mut self, now: Instant, sim: f64) -> Catch {
        let elapsed = now.duration_since(self.anchor).as_secs_f64();
        let mut target = self.anchor_sim + self.speed * elapsed;
        let mut dropped = None;
        if target - sim > MAX_CATCH_UP * self.speed {
            dropped = Some(target - sim);
            self.anchor = now;
            self.anchor_sim = sim;
            target = sim;
        }
        let steps = ((target - sim) / self.dt + 1e-9).floor().max(0.0) as u64;
        Catch { steps, dropped }
    }
}

impl RealTime {
    /// The wall time at which simulated time reaches `sim` (now or past for `sim` behind).
    pub fn wall_at(&self, sim: f64) -> Instant {
        let ahead = (sim - self.anchor_sim).max(0.0) / self.speed;
        self.anchor + std::time::Duration::from_secs_f64(ahead)
    }
}

/// Physics steps of `1 / physics_hz` in one lockstep period `lockstep_dt` (at least one).
pub fn lockstep_steps(lockstep_dt: f64, physics_hz: f64) -> u64 {
    (lockstep_dt * physics_hz).round().max(1.0) as u64
}

/// The endpoint's clocks: simulated time 0 as an instant, when the protocol timers last ran,
/// and how long lockstep polls awake.
#[derive(Debug)]
pub struct Clocks {
    /// Simulated time 0 as an instant: the protocol timers' clock in real time.
    sim_epoch: Instant,
    /// Real time: when the protocol timers last ran (on [`Clocks::protocol_now`]'s clock).
    housekept: Option<Instant>,
    /// Lockstep: how long to poll awake for the next setpoint, adapted.
    pub spin: protocol::link::spin::AdaptiveSpin,
}

impl Clocks {
    /// Clocks starting now, lockstep polling awake at most `spin`.
    pub fn new(spin: std::time::Duration) -> Self {
        Self {
            sim_epoch: Instant::now(),
            housekept: None,
            spin: protocol::link::spin::AdaptiveSpin::new(spin),
        }
    }

    /// The protocol timers' clock (mission-transfer retries and timeouts, housekeeping) at
    /// simulated time `sim` (s): in real time simulated time as an instant, so at `--speed N`
    /// they run N times as fast as everything else simulated; in `lockstep` the wall clock
    /// (simulated time may stand still while a ground station waits for an answer).
    pub fn protocol_now(&self, lockstep: bool, sim: f64) -> Instant {
        if lockstep {
            Instant::now()
        } else {
            self.sim_epoch + std::time::Duration::from_secs_f64(sim)
        }
    }

    /// Real time: whether the protocol timers are due at `at` (every `period`), noting that
    /// they run.
    pub fn housekeeping_due(&mut self, at: Instant, period: std::time::Duration) -> bool {
        let due = self.housekept.is_none_or(|t| at < t || at - t >= period);
        if due {
            self.housekept = Some(at);
        }
        due
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn catches_up_exactly_and_never_drifts() {
        let t0 = Instant::now();
        let dt = 1e-3;
        let mut clock = RealTime::new(t0, 0.0, dt, 1.0);
        let mut sim = 0.0;
        for ms in [1u64, 5, 6, 20, 1000, 1001] {
            let c = clock.catch_up(t0 + Duration::from_millis(ms), sim);
            assert_eq!(c.dropped, None);
            sim += c.steps as f64 * dt;
            assert!((sim - ms as f64 * 1e-3).abs() < 1e-9, "{sim} at {ms} ms");
        }
    }

    #[test]
    fn a_stall_is_dropped_not_replayed() {
        let t0 = Instant::now();
        let mut clock = RealTime::new(t0, 0.0, 1e-3, 1.0);
        let c = clock.catch_up(t0 + Duration::from_secs(3), 0.0);
        assert_eq!(c.steps, 0);
        assert!((c.dropped.unwrap() - 3.0).abs() < 1e-9);
        // From the new anchor on, time runs normally again.
        let c = clock.catch_up(t0 + Duration::from_millis(3010), 0.0);
        assert_eq!(c.steps, 10);
    }

    #[test]
    fn at_speed_ten_simulated_time_runs_ten_times_the_wall_clock() {
        let t0 = Instant::now();
        let mut clock = RealTime::new(t0, 0.0, 1e-3, 10.0);
        let c = clock.catch_up(t0 + Duration::from_millis(50), 0.0);
        assert_eq!((c.steps, c.dropped), (500, None), "0.5 s in 50 ms");
        // When simulated 2 s falls, on the wall: 200 ms in.
        let at = clock.wall_at(2.0).duration_since(t0).as_secs_f64();
        assert!((at - 0.2).abs() < 1e-9, "{at}");
        // A stall of 1.5 s of wall time (15 s simulated) is dropped, not replayed.
        let c = clock.catch_up(t0 + Duration::from_millis(1550), 0.5);
        assert_eq!(c.steps, 0);
        assert!((c.dropped.unwrap() - 15.0).abs() < 1e-6);
    }

    #[test]
    fn lockstep_period_in_physics_steps() {
        assert_eq!(lockstep_steps(0.01, 1000.0), 10);
        assert_eq!(lockstep_steps(0.004, 250.0), 1);
        assert_eq!(lockstep_steps(1e-5, 1000.0), 1, "at least one step");
    }
}
