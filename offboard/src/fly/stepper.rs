//! The flight loop's clock: lockstep (send, then wait for the state one control period later)
//! or real time (a timer; act on the newest state).

use crate::client::Client;
use crate::FlyError;
use mavlink::dialects::common::MavMessage;
use protocol::VehicleState;
use std::time::Duration;
use tokio::time::{Instant, MissedTickBehavior};

/// In lockstep, an answer may take this long at least before telemetry counts as lost.
const LOCKSTEP_MIN_TIMEOUT: Duration = Duration::from_secs(2);
/// In lockstep, a wait for the answer shorter than this (under the runtime timer's resolution of
/// a millisecond) is spent polling awake, so a resend goes out when its timer says, not a
/// millisecond late.
const FINE_WAIT: Duration = Duration::from_millis(1);
/// In lockstep, how long we poll awake for the answer before sleeping on the socket: a round
/// trip awake costs a few µs, one through sleep and wake-up tens (vehicle-sim does the same).
pub const LOCKSTEP_SPIN: Duration = Duration::from_micros(100);

/// Paces the control loop and measures its period.
pub(super) struct Stepper {
    lockstep: bool,
    h: f64,
    timeout: Duration,
    interval: tokio::time::Interval,
    last_tick: Option<Instant>,
    periods_ms: Vec<f64>,
    /// Record control periods (from the first scored sample on).
    pub record_jitter: bool,
    /// Lockstep setpoints sent again for want of an answer.
    pub resends: u64,
    /// Lockstep: when to send a setpoint again, adapted to the measured round trip
    /// (`protocol::link::resend`).
    resend: protocol::link::resend::ResendTimer,
    /// The timestamp of the last lockstep setpoint, µs: strictly increasing, so the vehicle
    /// tells a resend (or one overtaken by its successor) from a new step.
    stamp_us: u64,
    /// Lockstep: polling awake for an answer at most this long before sleeping, adapted to what
    /// it wins (nothing on a busy machine: `protocol::link::spin`).
    spin: protocol::link::spin::AdaptiveSpin,
    /// The vehicle's time runs this many times the wall clock (periods are reported in its
    /// time).
    speed: f64,
}

impl Stepper {
    /// A clock for control period `h` (s of the vehicle's time, which runs `speed` times the
    /// wall clock); telemetry older than `timeout` (wall) is lost.
    pub fn new(lockstep: bool, h: f64, timeout: Duration, speed: f64) -> Self {
        let mut interval = tokio::time::interval(Duration::from_secs_f64(h / speed));
        interval.set_missed_tick_behavior(MissedTickBehavior::Skip);
        Self {
            lockstep,
            h,
            timeout,
            interval,
            last_tick: None,
            periods_ms: Vec::new(),
            record_jitter: false,
            resends: 0,
            resend: protocol::link::resend::ResendTimer::new(protocol::link::resend::LOCKSTEP),
            stamp_us: 0,
            spin: protocol::link::spin::AdaptiveSpin::new(LOCKSTEP_SPIN),
            speed,
        }
    }

    /// Polls awake for a lockstep answer for `spin` before sleeping (zero: never).
    pub fn with_spin(mut self, spin: Duration) -> Self {
        self.spin = protocol::link::spin::AdaptiveSpin::new(spin);
        self
    }

    /// Sends `msg` and returns the state to act on next.
    pub async fn step(
        &mut self,
        c: &mut Client,
        msg: &MavMessage,
    ) -> Result<VehicleState, FlyError> {
        if self.lockstep {
            self.stamp_us += ((self.h * 1e6).round() as u64).max(1000);
            let mut m = msg.clone();
            super::setpoints::restamp(&mut m, self.stamp_us as f64 * 1e-6);
            c.send(&m).await?;
            c.keepalive().await?;
            self.answer(c, &m).await
        } else {
            c.send(msg).await?;
            c.keepalive().await?;
            self.tick(c).await
        }
    }

    /// Lockstep: the first state stamped at least half a period after the one we had. `msg` is
    /// sent again each time the resend timer runs out (a lost setpoint, or a lost answer: the
    /// vehicle answers a repeat without stepping again); the timer learns the round trip from
    /// steps answered without a resend, and doubles on each loss in a row.
    async fn answer(&mut self, c: &mut Client, msg: &MavMessage) -> Result<VehicleState, FlyError> {
        let before = c.telemetry.state.map_or(-1.0, |s| s.time);
        let wait = self.timeout.max(LOCKSTEP_MIN_TIMEOUT);
        let sent_at = Instant::now();
        let deadline = sent_at + wait;
        let mut resent = false;
        let mut resend_at = sent_at + self.resend.timeout();
        loop {
            if let Some(s) = c.telemetry.state {
                if s.time > before + 0.5 * self.h {
                    if resent {
                        self.resend.answered();
                    } else {
                        self.resend.sample(sent_at.elapsed());
                    }
                    return Ok(s);
                }
            }
            let now = Instant::now();
            let left = deadline.saturating_duration_since(now);
            if left.is_zero() {
                return Err(FlyError::TelemetryLost {
                    seconds: wait.as_secs_f64(),
                });
            }
            if now >= resend_at {
                self.resends += 1;
                resent = true;
                c.send(msg).await?;
                self.resend.expired();
                resend_at = now + self.resend.timeout();
            }
            let until_resend = resend_at.saturating_duration_since(Instant::now());
            if !self.spin.is_off() && until_resend < FINE_WAIT {
                c.spin_pump(until_resend);
                continue;
            }
            let budget = self.spin.budget();
            if !budget.is_zero() {
                if c.spin_pump(budget) {
                    self.spin.won();
                    continue;
                }
                self.spin.lost();
            }
            c.pump(left.min(resend_at.saturating_duration_since(Instant::now())))
                .await?;
        }
    }

    /// Real time: take in telemetry until the next tick, then the newest state if fresh.
    async fn tick(&mut self, c: &mut Client) -> Result<VehicleState, FlyError> {
        loop {
            tokio::select! {
                _ = self.interval.tick() => {
                    // The actual wake-up time (tick() returns the scheduled one).
                    let now = Instant::now();
                    if let Some(prev) = self.last_tick.replace(now) {
                        if self.record_jitter {
                            self.periods_ms
                                .push((now - prev).as_secs_f64() * 1e3 * self.speed);
                        }
                    }
                    break;
                }
                r = c.recv_batch() => r?,
            }
        }
        let fresh = c
            .telemetry
            .state_at
            .is_some_and(|t| t.elapsed() < self.timeout);
        match c.telemetry.state {
            Some(s) if fresh => Ok(s),
            _ => Err(FlyError::TelemetryLost {
                seconds: self.timeout.as_secs_f64(),
            }),
        }
    }

    /// Control-period deviation from `h`, p50 and p99, ms (real time, once recorded).
    pub fn jitter(&self) -> Option<(f64, f64)> {
        if self.periods_ms.is_empty() {
            return None;
        }
        let mut dev: Vec<f64> = self
            .periods_ms
            .iter()
            .map(|p| (p - self.h * 1e3).abs())
            .collect();
        dev.sort_by(f64::total_cmp);
        let pct = |p: f64| dev[((dev.len() - 1) as f64 * p).round() as usize];
        Some((pct(0.5), pct(0.99)))
    }
}
