//! A flight session: the client, the clock, the controller, the target and the last state, with
//! one method per phase of a flight. Each returns a typed outcome; [`super::fly`] lists them.

use super::console::Speaker;
use super::setpoints::{self, Target};
use super::stepper::Stepper;
use super::{FlightReport, FlyConfig, SetpointKind};
use crate::client::Client;
use crate::controller::Output;
use crate::controller::{divergence, Controller, Divergence};
use crate::report::{Figures, Sample};
use crate::trajectory::{Climb, Reference, Shifted, Trajectory};
use crate::FlyError;
use mavlink::dialects::common::{MavCmd, MavMessage, ESC_STATUS_DATA, ODOMETRY_DATA};
use mavlink::MessageData;
use nalgebra::Vector3;
use protocol::mode::FlightMode;
use protocol::model::Mixer;
use protocol::{Airframe, VehicleState};
use std::collections::VecDeque;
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
    config: FlyConfig,
    client: Client,
    stepper: Stepper,
    controller: Controller,
    airframe: Airframe,
    mixer: Mixer,
    target: Target,
    state: Option<VehicleState>,
    last_setpoint: MavMessage,
    offboard_since: Option<Instant>,
    phase_start: f64,
    samples: Vec<Sample>,
    wall0: Instant,
    speaker: Speaker,
    /// Outputs waiting out the control delay (the oldest is sent).
    pipeline: VecDeque<Output>,
}

impl Session {
    /// Connects, reads the airframe (or takes the configured one) and asks for the streams the
    /// flight needs.
    pub async fn open(config: &FlyConfig) -> Result<Self, FlyError> {
        let wall0 = Instant::now();
        config.controller.validate()?;
        let tlog = config
            .tlog
            .as_deref()
            .map(protocol::tlog::Tlog::create)
            .transpose()?;
        let mut speaker = Speaker::new(config.console);
        let key = config.signing_key.as_ref();
        let mut client =
            Client::connect(&config.address, config.heartbeat_timeout, tlog, key).await?;
        let target = (client.system_id, client.component_id);
        speaker.phase(&format!(
            "vehicle: system {} at {}",
            target.0, config.address
        ));
        let (airframe, source) = match &config.airframe {
            Some(a) => (a.clone(), "given"),
            None => (client.read_airframe().await?, "read from the vehicle"),
        };
        write_vehicle_params(&mut client, config, &mut speaker).await?;
        let speed = speed_of(&mut client, config).await?;
        if speed != 1.0 {
            speaker.phase(&format!(
                "the vehicle runs at {speed} x real time (SIM_SPEED)"
            ));
        }
        let mut model = airframe.clone();
        model.mass *= config.model_scale.0;
        model.inertia = model.inertia.map(|i| i * config.model_scale.1);
        // Parameters travel as f32: shown with the precision they carry.
        let a = &airframe;
        speaker.phase(&format!(
            "airframe ({source}): m {} kg, b {:e}, k {:e}, w_max {} rad/s",
            a.mass as f32,
            a.thrust_coefficient as f32,
            a.drag_torque_coefficient as f32,
            a.rotor_speed_max as f32
        ));
        let h = Duration::from_secs_f64(config.controller.h);
        if !config.lockstep {
            client.request_interval(ODOMETRY_DATA::ID, h).await?;
        }
        if config.setpoint == SetpointKind::Attitude {
            // The torques are the vehicle's then: read its rotor speeds every control period.
            client.request_interval(ESC_STATUS_DATA::ID, h).await?;
        }
        let mut ours = config.clone();
        ours.speed = Some(speed);
        Ok(Self {
            config: ours,
            stepper: Stepper::new(
                config.lockstep,
                config.controller.h,
                config.telemetry_timeout,
                speed,
            )
            .with_spin(config.lockstep_spin),
            controller: Controller::new(config.controller, &model)?,
            mixer: Mixer::new(&airframe),
            airframe,
            last_setpoint: setpoints::idle(config.setpoint, target, 0.0, config.lockstep),
            client,
            target,
            state: None,
            offboard_since: None,
            phase_start: 0.0,
            // Every control period's sample, reserved up front (no reallocation in flight).
            samples: Vec::with_capacity(sample_capacity(config)),
            wall0,
            speaker,
            pipeline: VecDeque::with_capacity(config.control_delay + 1),
        })
    }

    /// Streams idle setpoints so that the vehicle sees a live stream, and takes its state.
    pub async fn prime_stream(&mut self) -> Result<(), FlyError> {
        let h = self.config.controller.h;
        for k in 0..PRIMING_PERIODS {
            let idle = self.idle(k as f64 * h);
            if let Ok(s) = self.stepper.step(&mut self.client, &idle).await {
                self.state = Some(s);
            }
        }
        let state = self
            .state
            .or(self.client.telemetry.state)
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
            self.client.stream = Some((self.idle(0.0), self.wall_period()));
        }
        Ok(())
    }

    /// Arms, keeps the stream alive across the command round trip, and enters OFFBOARD.
    pub async fn arm_and_enter_offboard(&mut self) -> Result<(), FlyError> {
        self.client.arm().await?;
        let idle = self.idle(0.0);
        self.state = Some(self.stepper.step(&mut self.client, &idle).await?);
        self.client.set_mode(FlightMode::Offboard).await?;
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
        self.phase_start = self.state().time;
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
                s = self.stepper.step(&mut self.client, &msg) => match s {
                    Ok(s) => self.state = Some(s),
                    Err(e) => {
                        // Telemetry lost: stop sending and hand the vehicle to its failsafe.
                        self.client.request_mode(FlightMode::Loiter).await;
                        return Err(e);
                    }
                },
            }
            self.last_setpoint = msg;
        }
        Ok(Outcome::Completed)
    }

    /// Sends a scheduled failure (its ACK is not waited for: the setpoint stream goes on; the
    /// vehicle's words for it show in the log).
    async fn inject(&mut self, f: &crate::scenario::ScheduledFailure, t: f64) {
        let m = protocol::peer::command_long(
            (self.client.system_id, self.client.component_id),
            MavCmd::MAV_CMD_INJECT_FAILURE,
            f.params(),
            0,
        );
        match self.client.send(&m).await {
            Ok(()) => self
                .speaker
                .phase(&format!("failure injected at {t:.2} s: {}", f.what)),
            Err(e) => tracing::warn!("failure {} not sent: {e}", f.what),
        }
    }

    /// One control period in wall time (`h` of simulated time at the vehicle's speed).
    fn wall_period(&self) -> Duration {
        let speed = self.config.speed.unwrap_or(1.0);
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
            if let Err(e) = self.client.send(&m).await {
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
        let Ok(out) = self.controller.update(&state, &r) else {
            return Ok(Step::Stop(Divergence::NonFinite));
        };
        if scoring == Scoring::Scored {
            // Rotor-speed flights: the law's torques are what the vehicle gets. Attitude
            // flights: the vehicle's own loop makes the torques; measure them from its rotors.
            let mut sample = Sample::of(t, &state, &r, &out);
            if let (SetpointKind::Attitude, Some(w)) =
                (self.config.setpoint, self.client.telemetry.rotor_speeds)
            {
                sample.torque = self.mixer.forward(&w).torque;
                sample.rotor_speeds = w;
            }
            self.samples.push(sample);
            self.stepper.record_jitter = true;
        }
        self.check_still_ours()?;
        // The control delay: send the output of `control_delay` periods ago (the first output
        // until there is one that old).
        self.pipeline.push_back(out);
        if self.pipeline.len() > self.config.control_delay + 1 {
            self.pipeline.pop_front();
        }
        let out = *self.pipeline.front().expect("one output was just queued");
        let msg = setpoints::encode(
            self.config.setpoint,
            &out,
            &self.airframe,
            self.target,
            state.time - self.phase_start,
            self.config.lockstep,
        )?;
        Ok(Step::Send(msg))
    }

    /// The vehicle must still be ours: armed and in OFFBOARD (judged on heartbeats sent after
    /// it accepted OFFBOARD).
    fn check_still_ours(&self) -> Result<(), FlyError> {
        let c = &self.client;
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
        self.client.request_mode(FlightMode::Loiter).await;
    }

    /// Lands through the vehicle's LAND mode and waits for it to disarm; keeps the last setpoint
    /// streaming so lockstep time advances (the vehicle ignores it outside OFFBOARD). Returns
    /// whether it disarmed in time.
    pub async fn land_and_wait_for_disarm(&mut self) -> Result<bool, FlyError> {
        self.speaker.phase("landing");
        self.client.stream = Some((self.last_setpoint.clone(), self.wall_period()));
        self.client
            .require("landing", MavCmd::MAV_CMD_NAV_LAND, [0.0; 7])
            .await?;
        let land_deadline = self.state().time + LAND_TIMEOUT_SIM;
        let wall_deadline = Instant::now() + LAND_TIMEOUT_WALL;
        while self.state().time < land_deadline && Instant::now() < wall_deadline {
            if !self.client.armed() {
                self.speaker.phase("landed and disarmed");
                return Ok(true);
            }
            // In lockstep the stepper stamps it anew each period (a repeated stamp is a resend).
            let setpoint = self.last_setpoint.clone();
            match self.stepper.step(&mut self.client, &setpoint).await {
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
        FlightReport {
            figures: Figures::compute(
                &name,
                &self.samples,
                self.config.controller.h,
                divergence.map(|d| d.0),
                trajectory,
            ),
            samples: std::mem::take(&mut self.samples),
            divergence,
            jitter_ms: self.stepper.jitter(),
            wall_s: 0.0,
            landed: false,
            signing_rejected: None,
            resends: 0,
            duplicates: 0,
        }
    }

    /// The end of the flight: its wall time into `report`, the `.tlog` written and closed.
    pub fn finish(&mut self, report: &mut FlightReport) -> Result<(), FlyError> {
        report.wall_s = self.wall0.elapsed().as_secs_f64();
        report.signing_rejected = self.client.signing_stats();
        report.resends = self.stepper.resends;
        report.duplicates = self.client.telemetry.stale_states;
        self.client.close_tlog()?;
        Ok(())
    }

    fn idle(&self, t: f64) -> MavMessage {
        setpoints::idle(self.config.setpoint, self.target, t, self.config.lockstep)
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

/// The speed to fly at: 1 in lockstep; else `config.speed`, checked against the vehicle's
/// SIM_SPEED when it publishes its airframe (vehicle-sim), or SIM_SPEED itself when none is
/// given. A vehicle with no airframe parameters (PX4) is not asked: its speed is `config.speed`
/// or 1.
async fn speed_of(client: &mut Client, config: &FlyConfig) -> Result<f64, FlyError> {
    if config.lockstep {
        return match config.speed {
            Some(s) if s != 1.0 => Err(FlyError::Refused {
                what: "--speed".into(),
                reason: "lockstep already runs as fast as the vehicle answers".into(),
            }),
            _ => Ok(1.0),
        };
    }
    let vehicle = if config.airframe.is_none() {
        client.read_param("SIM_SPEED").await.ok().map(f64::from)
    } else {
        None
    };
    match (config.speed, vehicle) {
        (Some(s), Some(v)) if (s - v).abs() > 1e-3 * v => Err(FlyError::Refused {
            what: "--speed".into(),
            reason: format!("the vehicle runs at SIM_SPEED {v}, not {s}"),
        }),
        (s, v) => Ok(s.or(v).unwrap_or(1.0)),
    }
}

/// A scenario's plant disturbances written to the vehicle (each confirmed), and said.
async fn write_vehicle_params(
    client: &mut Client,
    config: &FlyConfig,
    speaker: &mut Speaker,
) -> Result<(), FlyError> {
    for (name, value) in &config.vehicle_params {
        client.write_param(name, *value).await?;
    }
    if !config.vehicle_params.is_empty() {
        speaker.phase(&format!(
            "scenario disturbances set on the vehicle: {}",
            config
                .vehicle_params
                .iter()
                .map(|(k, v)| format!("{k} = {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    Ok(())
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
