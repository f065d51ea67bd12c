//! `offboard fly`: the paper's controller flying a vehicle it reaches only through MAVLink.
//!
//! Stream setpoints, arm, enter OFFBOARD, climb to the flight altitude, fly the trajectory
//! (recorded and scored), land through the vehicle's LAND mode and wait for it to disarm. In
//! lockstep every setpoint is answered with the state one control period later; in real time the
//! loop runs on a timer and uses the newest ODOMETRY.
//!
//! - [`session`]: the flight session, one method per phase, over three parts:
//!   - `vehicle`: the vehicle set up once (link, airframe, disturbances, speed, streams);
//!   - `control`: the control loop (controller, control delay, setpoint, stepper);
//!   - `recorder`: the scored segment's samples and their report.
//! - [`stepper`]: the loop's clock (lockstep or real time) and its jitter.
//! - [`setpoints`]: controller output -> validated setpoint message.
//! - [`console`]: phase lines and real-time progress on stderr, for people.

pub mod console;
mod control;
mod recorder;
pub mod session;
pub mod setpoints;
mod stepper;
mod vehicle;
pub use stepper::LOCKSTEP_SPIN;

use crate::controller::{ControllerConfig, Divergence};
use crate::report::{Figures, Sample};
use crate::scenario::Scenario;
use crate::trajectory::{Rectangle, Trajectory};
use crate::FlyError;
use protocol::connection::Address;
use protocol::{sim_params, Airframe};
use session::{Outcome, Scoring, Session};
use std::future::Future;
use std::sync::Arc;
use std::time::Duration;

/// How the offboard commands the vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum SetpointKind {
    /// The whole paper in the offboard; HIL_ACTUATOR_CONTROLS rotor speeds.
    RotorSpeed,
    /// Position law, attitude commands and thrust here; SET_ATTITUDE_TARGET to the vehicle's
    /// attitude loop (what a real autopilot accepts).
    Attitude,
}

impl SetpointKind {
    /// `rotor-speed` or `attitude`, as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            SetpointKind::RotorSpeed => "rotor-speed",
            SetpointKind::Attitude => "attitude",
        }
    }
}

/// Everything `fly` needs.
#[derive(Debug, Clone)]
pub struct FlyConfig {
    /// The vehicle.
    pub address: Address,
    /// Setpoint kind.
    pub setpoint: SetpointKind,
    /// Controller and gains (`h` is the control period).
    pub controller: ControllerConfig,
    /// Trajectory time, s (default: the trajectory's own, 60 s).
    pub duration: Option<f64>,
    /// Step the vehicle in lockstep.
    pub lockstep: bool,
    /// Real time at N times the wall clock: the control period is `h` of the vehicle's
    /// simulated time. `None`: the vehicle's SIM_SPEED when it publishes its airframe (vehicle-sim
    /// `--speed`), else 1.
    pub speed: Option<f64>,
    /// Flight altitude above the start point, m (the paper's z_c = 0 is flown here).
    pub altitude: f64,
    /// Airframe for a vehicle that does not publish one.
    pub airframe: Option<Airframe>,
    /// Wait this long for the first HEARTBEAT.
    pub heartbeat_timeout: Duration,
    /// Telemetry older than this in flight is lost.
    pub telemetry_timeout: Duration,
    /// Climb rate to the flight altitude, m/s.
    pub climb_rate: f64,
    /// Hover after the climb before the trajectory starts, s.
    pub settle: f64,
    /// Record every frame received and sent to this `.tlog`.
    pub tlog: Option<std::path::PathBuf>,
    /// Phase lines and progress on stderr (the binary), or nothing (the default).
    pub console: console::Console,
    /// The trajectory, flown from the top of the climb (default: the paper's rectangle).
    pub trajectory: Arc<dyn Trajectory>,
    /// The controller's model is the vehicle's airframe with its mass and inertia scaled by
    /// these (1: exact; from a scenario's `mass_error` and `inertia_error`).
    pub model_scale: (f64, f64),
    /// Control periods between a state and the setpoint computed from it being sent.
    pub control_delay: usize,
    /// Failures sent to the vehicle (MAV_CMD_INJECT_FAILURE) at their time into the
    /// trajectory (a scenario's `[[failure]]`), in time order.
    pub failures: Vec<crate::scenario::ScheduledFailure>,
    /// MAVLink 2 signing with this key (sign everything, accept only signed frames).
    pub signing_key: Option<protocol::signing::SigningKey>,
    /// Parameters written to the vehicle before arming (a scenario's plant disturbances as
    /// vehicle-sim's `SIM_*`), each confirmed by its PARAM_VALUE.
    pub vehicle_params: Vec<(String, f32)>,
    /// Which vehicle of several this flight is (`v3`): appended to the flight's name.
    pub label: Option<String>,
    /// Lockstep: how long to poll awake for each answer before sleeping on the socket. Zero by
    /// default (a flight sharing a runtime must not hold its thread); `offboard fly` of one
    /// vehicle, alone on its thread, uses [`LOCKSTEP_SPIN`].
    pub lockstep_spin: Duration,
}

impl FlyConfig {
    /// The paper's flight at `address` with default options.
    pub fn new(address: Address) -> Self {
        Self {
            address,
            setpoint: SetpointKind::RotorSpeed,
            controller: ControllerConfig::proposed(),
            duration: None,
            lockstep: false,
            speed: None,
            altitude: 2.0,
            airframe: None,
            heartbeat_timeout: Duration::from_secs(10),
            telemetry_timeout: Duration::from_millis(500),
            climb_rate: 1.0,
            settle: 6.0,
            tlog: None,
            console: console::Console::Quiet,
            trajectory: Arc::new(Rectangle { altitude: 0.0 }),
            model_scale: (1.0, 1.0),
            control_delay: 0,
            failures: Vec::new(),
            signing_key: None,
            vehicle_params: Vec::new(),
            label: None,
            lockstep_spin: Duration::ZERO,
        }
    }

    /// Takes a scenario's controller, trajectory, model error, control delay and (when it has
    /// any) its plant disturbances as vehicle parameters; its duration when `duration` is set.
    /// The vehicle's own airframe stays the plant's: the scenario's airframe is not sent.
    pub fn apply_scenario(&mut self, s: &Scenario, duration: bool) {
        self.controller = s.controller;
        self.trajectory = s.trajectory.clone();
        if duration {
            self.duration = Some(s.duration);
        }
        self.model_scale = (
            s.model.mass / s.plant.mass,
            s.model.inertia[0] / s.plant.inertia[0],
        );
        self.control_delay = s.control_delay;
        self.failures = s.failures.clone();
        let p = &s.plant;
        let n = &p.sensor_noise;
        let disturbed = p.wind != [0.0; 3]
            || p.gust_std > 0.0
            || p.linear_drag > 0.0
            || p.angular_drag > 0.0
            || p.motor_time_constant > 0.0
            || !n.is_zero();
        self.vehicle_params = if disturbed {
            sim_params::with_role(sim_params::Role::Disturbance)
                .map(|q| (q.name.to_string(), (q.get)(p) as f32))
                .collect()
        } else {
            Vec::new()
        };
    }
}

/// How a flight went.
#[derive(Debug, Clone)]
pub struct FlightReport {
    /// Figures over the trajectory alone.
    pub figures: Figures,
    /// The trajectory's samples (t from its start at hover).
    pub samples: Vec<Sample>,
    /// Divergence (the flight was handed to the vehicle's failsafe).
    pub divergence: Option<(f64, Divergence)>,
    /// Control-period deviation from `h` in real time, p50 and p99, ms.
    pub jitter_ms: Option<(f64, f64)>,
    /// Wall time of the whole flight, s.
    pub wall_s: f64,
    /// Landed and disarmed at the end.
    pub landed: bool,
    /// With signing: what the offboard rejected of what it received (`None`: signing off).
    pub signing_rejected: Option<protocol::signing::SigningStats>,
    /// Lockstep setpoints sent again for want of an answer (0 in real time).
    pub resends: u64,
    /// States received that were not newer than the one held: second answers to resends, and
    /// datagrams the link duplicated or reordered.
    pub duplicates: u64,
}

/// One flight as `fly --json` prints it: the `reproduce` keys over the trajectory, plus how it
/// was flown and how it ended.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FlightSummary {
    /// The figures (flattened: their keys at the top level).
    #[serde(flatten)]
    pub figures: Figures,
    /// `rotor-speed` or `attitude`.
    pub setpoint: SetpointKind,
    /// `td` or `timescale`.
    pub controller: crate::controller::Law,
    /// `paper` or `guarded`.
    pub saturation: &'static str,
    /// The trajectory's kind.
    pub trajectory: String,
    /// Flown in lockstep.
    pub lockstep: bool,
    /// Landed and disarmed at the end.
    pub landed: bool,
    /// Wall time of the whole flight, s.
    pub wall_s: f64,
    /// Control-period deviation from `h`, median, ms (real time only).
    pub jitter_p50_ms: Option<f64>,
    /// ... and 99th percentile, ms.
    pub jitter_p99_ms: Option<f64>,
    /// Lockstep setpoints sent again for want of an answer (a lost setpoint or a lost answer).
    pub resends: u64,
    /// States received not newer than the one held (answers to resends, duplicated or
    /// reordered datagrams).
    pub duplicates: u64,
}

impl FlightSummary {
    /// The summary of `report`, flown as `config` says.
    pub fn new(config: &FlyConfig, report: &FlightReport) -> Self {
        Self {
            figures: report.figures.clone(),
            setpoint: config.setpoint,
            controller: config.controller.law,
            saturation: config.controller.saturation.name(),
            trajectory: config.trajectory.name().to_string(),
            lockstep: config.lockstep,
            landed: report.landed,
            wall_s: report.wall_s,
            jitter_p50_ms: report.jitter_ms.map(|j| j.0),
            jitter_p99_ms: report.jitter_ms.map(|j| j.1),
            resends: report.resends,
            duplicates: report.duplicates,
        }
    }
}

/// `demo --json` with several flights: `{"flights": [summary, ...]}`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Flights<'a> {
    /// One per flight, in the order flown.
    pub flights: &'a [FlightSummary],
}

/// Flies the paper's rectangle (or `duration` of it) and lands. On Ctrl-C (`shutdown`) in
/// flight it commands LAND, waits for touchdown or a timeout, and returns `Interrupted`; on
/// divergence it hands the vehicle to LOITER and returns the report with `divergence` set.
/// Flies several vehicles at once, one [`fly`] each as its own task (so a multi-thread runtime
/// spreads them over the cores), each from where its vehicle stands; `shutdown` lands them all.
/// The results come in the order of `configs`.
pub async fn fly_many(
    configs: Vec<FlyConfig>,
    shutdown: impl Future,
) -> Vec<Result<FlightReport, FlyError>> {
    let (stop, stopped) = tokio::sync::watch::channel(false);
    let tasks: Vec<_> = configs
        .into_iter()
        .map(|c| {
            let mut stopped = stopped.clone();
            tokio::spawn(fly(c, async move {
                let _ = stopped.wait_for(|s| *s).await;
            }))
        })
        .collect();
    let all = futures_join(tasks);
    tokio::pin!(all);
    let results = tokio::select! {
        r = &mut all => r,
        _ = shutdown => {
            let _ = stop.send(true);
            all.await
        }
    };
    results
        .into_iter()
        .map(|r| r.unwrap_or_else(|e| Err(FlyError::Task(e.to_string()))))
        .collect()
}

/// Awaits every task in order.
async fn futures_join<T>(
    tasks: Vec<tokio::task::JoinHandle<T>>,
) -> Vec<Result<T, tokio::task::JoinError>> {
    let mut out = Vec::with_capacity(tasks.len());
    for t in tasks {
        out.push(t.await);
    }
    out
}

pub async fn fly(config: FlyConfig, shutdown: impl Future) -> Result<FlightReport, FlyError> {
    tokio::pin!(shutdown);
    let mut session = Session::open(&config).await?;
    session.prime_stream().await?;
    session.arm_and_enter_offboard().await?;
    let climb = session.climb();
    let trajectory = session.trajectory(&climb);
    let mut outcome = session
        .follow(
            &climb,
            climb.duration(),
            Scoring::Unscored,
            shutdown.as_mut(),
        )
        .await?;
    if outcome == Outcome::Completed {
        let duration = config.duration.unwrap_or(trajectory.duration());
        outcome = session
            .follow(&trajectory, duration, Scoring::Scored, shutdown.as_mut())
            .await?;
    }
    let mut report = session.score(outcome.divergence(), &trajectory);
    report.landed = match outcome.divergence() {
        Some((t, why)) => {
            session.hand_over_to_loiter(t, why).await;
            false
        }
        None => session.land_and_wait_for_disarm().await?,
    };
    session.finish(&mut report)?;
    outcome.result(report)
}
