//! A flight session: the vehicle set up once ([`super::vehicle`]), the control loop
//! ([`super::control`]) and the recorder ([`super::recorder`]), with one method per phase of a
//! flight. Each returns a typed outcome; [`super::fly`] lists them.

use super::console::Speaker;
use super::control::ControlLoop;
use super::recorder::Recorder;
use super::setpoints;
use super::vehicle::Vehicle;
use super::{FlightReport, FlyConfig};
use crate::controller::{divergence, Divergence};
use crate::trajectory::{Climb, Reference, Shifted, Trajectory};
use crate::FlyError;
use mavlink::dialects::common::{MavCmd, MavMessage};
use nalgebra::Vector3;
use protocol::mode::FlightMode;
use protocol::VehicleState;
use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use std::time::Duration;
use tokio::time::Instant;

/// Idle setpoints streamed before arming, so the stream is live when OFFBOARD is asked for.
const PRIMING_PERIODS: usize = 10;
/// After LAND, the vehicle must disarm within this much simulated time, s.
const LAND_TIMEOUT_SIM: f64 = 60.0;
/// ... and this much wall time.
const LAND_TIMEOUT_WALL: Duration = Duration::from_secs(120);

/// Whether a segment of the flight is scored (recorded, checked for divergence) or only flown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scoring {
    /// Flown only (the climb).
    Unscored,
    /// Recorded and checked against the divergence rule (the trajectory).
    Scored,
}

/// How a segment of the flight ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// Flown to its end.
    Completed,
    /// Ctrl-C (`shutdown`) arrived.
    Interrupted,
    /// The divergence rule tripped (or the controller refused the state) at `t` s.
    Diverged(f64, Divergence),
}

impl Outcome {
    /// When and why the flight diverged, if it did.
    pub fn divergence(&self) -> Option<(f64, Divergence)> {
        match *self {
            Outcome::Diverged(t, why) => Some((t, why)),
            Outcome::Completed | Outcome::Interrupted => None,
        }
    }

    /// The flight's result once it is over: Ctrl-C and a landing that never ended are errors.
    pub fn result(self, report: FlightReport) -> Result<FlightReport, FlyError> {
        match self {
            Outcome::Interrupted => Err(FlyError::Interrupted {
                landed: report.landed,
            }),
            Outcome::Completed if !report.landed => Err(FlyError::Refused {
                what: "landing".into(),
                reason: format!("not disarmed within {LAND_TIMEOUT_SIM} s of LAND"),
            }),
            _ => Ok(report),
        }
    }
}

/// What one control period decided.
// Lives on the stack for one period; boxing the message would allocate every period.
#[allow(clippy::large_enum_variant)]
enum Step {
    /// Send this setpoint.
    Send(MavMessage),
    /// Stop the flight here.
    Stop(Divergence),
}

/// A vehicle being flown.
pub struct Session {
    /// The flight as configured.
    config: FlyConfig,
    /// The vehicle, set up once: the link, its ids, its airframe, its speed.
    vehicle: Vehicle,
    /// The controller, the control delay, the stepper and the last setpoint.
    control: ControlLoop,
    /// The scored segment's samples.
    recorder: Recorder,
    /// The vehicle's last state (set by [`Self::prime_stream`] before any phase reads it).
    state: Option<VehicleState>,
    /// When the vehicle accepted OFFBOARD: heartbeats after it say whether it is still ours.
    offboard_since: Option<Instant>,
    /// Phase lines and progress, for people.
    speaker: Speaker,
    /// When the session began, wall time.
    wall0: Instant,
}

impl Session {
    /// Connects, reads the airframe (or takes the configured one) and asks for the streams the
    /// flight needs.
    pub async fn open(config: &FlyConfig) -> Result<Self, FlyError> {
        let wall0 = Instant::now();
        config.controller.validate()?;
        let mut speaker = Speaker::new(config.console);
        let vehicle = Vehicle::open(config, &mut speaker).await?;
        let model = vehicle.model(config);
        Ok(Self {
            control: ControlLoop::new(config, &model, vehicle.target, vehicle.speed)?,
            recorder: Recorder::new(&vehicle.airframe, config.setpoint, sample_capacity(config)),
            config: config.clone(),
            vehicle,
            state: None,
            offboard_since: None,
            speaker,
            wall0,
        })
    }

    /// Streams idle setpoints so that the vehicle sees a live stream, and takes its state.
    pub async fn prime_stream(&mut self) -> Result<(), FlyError> {
        let h = self.config.controller.h;
        for k in 0..PRIMING_PERIODS {
            let idle = self.idle(k as f64 * h);
            if let Ok(s) = self
                .control
                .stepper
                .step(&mut self.vehicle.client, &idle)
                .await
            {
                self.state = Some(s);
            }
        }
        let state =
            self.state
                .or(self.vehicle.client.telemetry.state)
                .ok_or(FlyError::TelemetryLost {
                    seconds: PRIMING_PERIODS as f64 * h,
                })?;
        if !state.is_finite() {
            return Err(FlyError::NonFiniteTelemetry);
        }
        self.state = Some(state);
        // Keep the stream live while commands wait for their answers, in real time. In lockstep
        // the vehicle's time stands still between steps, so its stream never goes stale; and an
        // idle setpoint sent while waiting would step it once per period of the wait, which
        // would make the flight depend on how long the answers took.
        if !self.config.lockstep {
            self.vehicle.client.stream = Some((self.idle(0.0), self.wall_period()));
        }
        Ok(())
    }

    /// Arms, keeps the stream alive across the command round trip, and enters OFFBOARD.
    pub async fn arm_and_enter_offboard(&mut self) -> Result<(), FlyError> {
        self.vehicle.client.arm().await?;
        let idle = self.idle(0.0);
        self.state = Some(
            self.control
                .stepper
                .step(&mut self.vehicle.client, &idle)
                .await?,
        );
        self.vehicle.client.set_mode(FlightMode::Offboard).await?;
        self.speaker.phase(&format!(
            "armed, OFFBOARD ({} setpoints, {})",
            self.config.setpoint.name(),
            if self.config.lockstep {
                "lockstep"
            } else {
                "real time"
            }
        ));
        self.offboard_since = Some(Instant::now());
        self.control.phase_start = self.state().time;
        Ok(())
    }

    /// The climb from where the vehicle stands to the flight altitude, then the settle.
    pub fn climb(&self) -> Climb {
        Climb {
            from: self.state().position,
            altitude: self.config.altitude,
            rate: self.config.climb_rate,
            settle: self.config.settle,
        }
    }

    /// The configured trajectory, its origin at the top of the climb.
    pub fn trajectory(&self, climb: &Climb) -> Shifted<Arc<dyn Trajectory>> {
        Shifted {
            inner: self.config.trajectory.clone(),
            offset: climb.from + Vector3::new(0.0, 0.0, climb.altitude),
        }
    }

    /// Flies `trajectory` for `duration` s, one control period a step, until it ends, Ctrl-C,
    /// or (when scored) divergence. Telemetry loss hands the vehicle to LOITER and fails.
    pub async fn follow(
        &mut self,
        trajectory: &dyn Trajectory,
        duration: f64,
        scoring: Scoring,
        mut shutdown: Pin<&mut impl Future>,
    ) -> Result<Outcome, FlyError> {
        let h = self.config.controller.h;
        self.speaker
            .phase(&format!("{}: {duration} s", trajectory.name()));
        let mut failures = self.config.failures.clone().into_iter().peekable();
        for k in 0..(duration / h).round() as usize {
            let t = k as f64 * h;
            if !self.config.lockstep {
                self.speaker.progress(trajectory.name(), t, duration);
            }
            while let Some(f) = failures.next_if(|f| f.at <= t + 1e-9) {
                self.inject(&f, t).await;
            }
            let r = trajectory.sample(t);
            self.report_reference(k, &r).await;
            let msg = match self.control(t, r, scoring)? {
                Step::Send(msg) => msg,
                Step::Stop(why) => return Ok(Outcome::Diverged(t, why)),
            };
            tokio::select! {
                biased;
                _ = &mut shutdown => return Ok(Outcome::Interrupted),
                s = self.control.stepper.step(&mut self.vehicle.client, &msg) => match s {
                    Ok(s) => self.state = Some(s),
                    Err(e) => {
                        // Telemetry lost: stop sending and hand the vehicle to its failsafe.
                        self.vehicle.client.request_mode(FlightMode::Loiter).await;
                        return Err(e);
                    }
                },
            }
            self.control.last_setpoint = msg;
        }
        Ok(Outcome::Completed)
    }

    /// Sends a scheduled failure (its ACK is not waited for: the setpoint stream goes on; the
    /// vehicle's words for it show in the log).
    async fn inject(&mut self, f: &crate::scenario::ScheduledFailure, t: f64) {
        let m = protocol::peer::command_long(
            self.vehicle.target,
            MavCmd::MAV_CMD_INJECT_FAILURE,
            f.params(),
            0,
        );
        match self.vehicle.client.send(&m).await {
            Ok(()) => self
                .speaker
                .phase(&format!("failure injected at {t:.2} s: {}", f.what)),
            Err(e) => tracing::warn!("failure {} not sent: {e}", f.what),
        }
    }

    /// One control period in wall time (`h` of simulated time at the vehicle's speed).
    fn wall_period(&self) -> Duration {
        let speed = self.vehicle.speed;
        Duration::from_secs_f64(self.config.controller.h / speed)
    }

    /// Every [`setpoints::REFERENCE_PERIOD`], the reference of control period `k` to the vehicle
    /// (reported, not commanded: for ground stations, `.tlog`s and the view). A failed send is
    /// only logged: the setpoint stream is what the flight depends on.
    async fn report_reference(&mut self, k: usize, r: &Reference) {
        let every = (setpoints::REFERENCE_PERIOD / self.config.controller.h)
            .round()
            .max(1.0) as usize;
        if !k.is_multiple_of(every) {
            return;
        }
        let t = self.state.map_or(0.0, |s| s.time);
        if let Some(m) = setpoints::reference(r, t) {
            if let Err(e) = self.vehicle.client.send(&m).await {
                tracing::debug!("reference not sent: {e}");
            }
        }
    }

    /// One control period up to the setpoint: checks, the law, the sample; a stop on
    /// divergence (scored segments) or on a state the controller refuses.
    fn control(&mut self, t: f64, r: Reference, scoring: Scoring) -> Result<Step, FlyError> {
        let state = self.state();
        if !state.is_finite() {
            return Err(FlyError::NonFiniteTelemetry);
        }
        if scoring == Scoring::Scored {
            if let Some(why) = divergence(&state, &r) {
                return Ok(Step::Stop(why));
            }
        }
        let Some(out) = self.control.output(&state, &r) else {
            return Ok(Step::Stop(Divergence::NonFinite));
        };
        if scoring == Scoring::Scored {
            let w = self.vehicle.client.telemetry.rotor_speeds;
            self.recorder.record(t, &state, &r, &out, w);
            self.control.stepper.record_jitter = true;
        }
        self.check_still_ours()?;
        let v = &self.vehicle;
        let msg = self
            .control
            .setpoint(out, &v.airframe, v.target, state.time)?;
        Ok(Step::Send(msg))
    }

    /// The vehicle must still be ours: armed and in OFFBOARD (judged on heartbeats sent after
    /// it accepted OFFBOARD).
    fn check_still_ours(&self) -> Result<(), FlyError> {
        let c = &self.vehicle.client;
        let fresh = c
            .telemetry
            .heartbeat_at
            .zip(self.offboard_since)
            .is_some_and(|(t, since)| t > since);
        if fresh && (c.mode() != Some(FlightMode::Offboard) || !c.armed()) {
            return Err(FlyError::Refused {
                what: "flying".into(),
                reason: left_offboard(
                    c.custom_mode(),
                    c.armed(),
                    c.telemetry.latest_text(WORDS_WITHIN),
                ),
            });
        }
        Ok(())
    }

    /// Stops streaming and hands the vehicle to its failsafe (LOITER: hold position).
    pub async fn hand_over_to_loiter(&mut self, t: f64, why: Divergence) {
        tracing::warn!("diverged at t = {t:.2} s ({why}): stopping the stream, vehicle to LOITER");
        self.vehicle.client.request_mode(FlightMode::Loiter).await;
    }

    /// Lands through the vehicle's LAND mode and waits for it to disarm; keeps the last setpoint
    /// streaming so lockstep time advances (the vehicle ignores it outside OFFBOARD). Returns
    /// whether it disarmed in time.
    pub async fn land_and_wait_for_disarm(&mut self) -> Result<bool, FlyError> {
        self.speaker.phase("landing");
        self.vehicle.client.stream = Some((self.control.last_setpoint.clone(), self.wall_period()));
        self.vehicle
            .client
            .require("landing", MavCmd::MAV_CMD_NAV_LAND, [0.0; 7])
            .await?;
        let land_deadline = self.state().time + LAND_TIMEOUT_SIM;
        let wall_deadline = Instant::now() + LAND_TIMEOUT_WALL;
        while self.state().time < land_deadline && Instant::now() < wall_deadline {
            if !self.vehicle.client.armed() {
                self.speaker.phase("landed and disarmed");
                return Ok(true);
            }
            // In lockstep the stepper stamps it anew each period (a repeated stamp is a resend).
            let setpoint = self.control.last_setpoint.clone();
            match self
                .control
                .stepper
                .step(&mut self.vehicle.client, &setpoint)
                .await
            {
                Ok(s) => self.state = Some(s),
                Err(FlyError::TelemetryLost { .. }) if !self.config.lockstep => {}
                Err(e) => return Err(e),
            }
        }
        Ok(false)
    }

    /// The report of the scored segment: its figures up to `divergence` if it diverged, and the
    /// control-period jitter (landing is not scored; `landed` and `wall_s` are set at the end).
    pub fn score(
        &mut self,
        divergence: Option<(f64, Divergence)>,
        trajectory: &dyn Trajectory,
    ) -> FlightReport {
        let name = match &self.config.label {
            Some(l) => format!("fly-{}-{l}", self.config.setpoint.name()),
            None => format!("fly-{}", self.config.setpoint.name()),
        };
        let jitter = self.control.stepper.jitter();
        let h = self.config.controller.h;
        self.recorder
            .score(&name, h, divergence, trajectory, jitter)
    }

    /// The end of the flight: its wall time into `report`, the `.tlog` written and closed.
    pub fn finish(&mut self, report: &mut FlightReport) -> Result<(), FlyError> {
        report.wall_s = self.wall0.elapsed().as_secs_f64();
        report.signing_rejected = self.vehicle.client.signing_stats();
        report.resends = self.control.stepper.resends;
        report.duplicates = self.vehicle.client.telemetry.stale_states;
        self.vehicle.client.close_tlog()?;
        Ok(())
    }

    fn idle(&self, t: f64) -> MavMessage {
        let target = self.vehicle.target;
        setpoints::idle(self.config.setpoint, target, t, self.config.lockstep)
    }

    /// The last state (set by [`Self::prime_stream`] before any phase that reads it).
    fn state(&self) -> VehicleState {
        self.state.unwrap_or_default()
    }
}

/// Control periods of the trajectory and a margin: the samples a flight records (at most
/// 200,000 reserved; a longer flight grows its buffer as it goes).
fn sample_capacity(config: &FlyConfig) -> usize {
    let seconds = config.duration.unwrap_or(config.trajectory.duration()) + 30.0;
    (seconds / config.controller.h.max(1e-3)).clamp(0.0, 200_000.0) as usize
}

/// How recent the vehicle's STATUSTEXT must be to be given as its reason, wall time.
const WORDS_WITHIN: Duration = Duration::from_secs(5);

/// Why the flight stopped when the vehicle left OFFBOARD (in `custom_mode`, armed or not): the
/// mode by PX4's name, the vehicle's own latest words, and where a surprise usually comes from.
fn left_offboard(custom_mode: u32, armed: bool, said: Option<String>) -> String {
    let mode = protocol::mode::px4_mode_name(custom_mode);
    let how = if armed { "still armed" } else { "disarmed" };
    let mut why = if custom_mode == FlightMode::Offboard.custom_mode() {
        "the vehicle disarmed in OFFBOARD".to_string()
    } else {
        format!("the vehicle left OFFBOARD for {mode}, {how}")
    };
    if let Some(words) = said {
        why.push_str(&format!("; it said: \"{words}\""));
    }
    why.push_str(
        ". A geofence, mission or parameter kept from an earlier run is the usual surprise: \
         vehicle-sim says at start what it restored, and `vehicle-sim --reset` starts afresh",
    );
    why
}

#[cfg(test)]
mod left_offboard_tests {
    use super::*;

    #[test]
    fn the_refusal_names_the_mode_the_vehicles_words_and_the_usual_cause() {
        let loiter = FlightMode::Loiter.custom_mode();
        let words = Some("Geofence: approaching or outside geofence".to_string());
        let why = left_offboard(loiter, true, words);
        assert!(
            why.contains("AUTO.LOITER") && why.contains("still armed"),
            "{why}"
        );
        assert!(why.contains("Geofence: approaching"), "{why}");
        assert!(why.contains("vehicle-sim --reset"), "{why}");
        assert!(!why.contains("0x"), "no hex mode: {why}");
        let disarmed = left_offboard(FlightMode::Offboard.custom_mode(), false, None);
        assert!(
            disarmed.starts_with("the vehicle disarmed in OFFBOARD"),
            "{disarmed}"
        );
    }
}
