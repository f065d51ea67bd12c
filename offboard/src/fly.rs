//! `offboard fly`: the paper's controller flying a vehicle it reaches only through MAVLink.
//!
//! Stream setpoints, arm, enter OFFBOARD, climb to the flight altitude, fly the trajectory
//! (recorded and scored), land through the vehicle's LAND mode and wait for it to disarm. In
//! lockstep every setpoint is answered with the state one control period later; in real time the
//! loop runs on a timer and uses the newest ODOMETRY.

use crate::client::Client;
use crate::controller::{divergence, Command, Controller, ControllerConfig, Divergence};
use crate::report::{Figures, Sample};
use crate::trajectory::{Rectangle, Reference, Trajectory};
use crate::{Error, FlyError};
use mavlink::dialects::common::{MavCmd, MavMessage};
use nalgebra::Vector3;
use protocol::connection::Address;
use protocol::setpoint::{self, AttitudeSetpoint, RotorSetpoint, MAX_BODY_RATE};
use protocol::{Airframe, VehicleState};
use std::future::Future;
use std::time::Duration;
use tokio::time::{Instant, MissedTickBehavior};

/// How the offboard commands the vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SetpointKind {
    /// The whole paper in the offboard; HIL_ACTUATOR_CONTROLS rotor speeds.
    RotorSpeed,
    /// Position law, attitude commands and thrust here; SET_ATTITUDE_TARGET to the vehicle's
    /// attitude loop (what a real autopilot accepts).
    Attitude,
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
            altitude: 2.0,
            airframe: None,
            heartbeat_timeout: Duration::from_secs(10),
            telemetry_timeout: Duration::from_millis(500),
            climb_rate: 1.0,
            settle: 6.0,
        }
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
}

/// The climb: straight up from `from` to `altitude` above it at `rate`, then hold.
struct Climb {
    from: Vector3<f64>,
    altitude: f64,
    rate: f64,
}

impl Climb {
    fn sample(&self, t: f64) -> Reference {
        let dz = (self.rate * t).min(self.altitude);
        let climbing = self.rate * t < self.altitude;
        Reference {
            position: self.from + Vector3::new(0.0, 0.0, dz),
            velocity: Vector3::new(0.0, 0.0, if climbing { self.rate } else { 0.0 }),
            acceleration: Vector3::zeros(),
            yaw: 0.0,
        }
    }
}

/// One control period's worth of I/O: encode a command as the chosen setpoint (validated, so
/// nothing non-finite or out of range is ever sent).
fn encode(
    kind: SetpointKind,
    cmd: &Command,
    airframe: &Airframe,
    target: (u8, u8),
    t: f64,
    lockstep: bool,
) -> Result<MavMessage, FlyError> {
    let encoded = match kind {
        SetpointKind::RotorSpeed => {
            let n = cmd
                .rotor_speeds
                .map(|w| (w / airframe.rotor_speed_max).clamp(0.0, 1.0));
            setpoint::rotors_to_mavlink(
                &RotorSetpoint {
                    normalized: [n[0], n[1], n[2], n[3]],
                },
                (t * 1e6) as u64,
                lockstep,
            )
            .map(MavMessage::HIL_ACTUATOR_CONTROLS)
        }
        SetpointKind::Attitude => {
            let ff = cmd
                .body_rate_feed_forward()
                .map(|r| r.clamp(-MAX_BODY_RATE, MAX_BODY_RATE));
            let s = AttitudeSetpoint {
                attitude: Some(cmd.attitude()),
                body_rates: [Some(ff.x), Some(ff.y), Some(ff.z)],
                thrust: (cmd.thrust / airframe.max_thrust()).clamp(0.0, 1.0),
            };
            setpoint::attitude_to_mavlink(&s, target.0, target.1, (t * 1e3) as u32)
                .map(MavMessage::SET_ATTITUDE_TARGET)
        }
    };
    encoded.map_err(|e| {
        FlyError::Controller(Error::Config(format!(
            "refusing to send a bad setpoint: {e}"
        )))
    })
}

/// A setpoint that asks nothing of a vehicle on the ground (streamed before arming).
fn idle_setpoint(kind: SetpointKind, target: (u8, u8), t: f64, lockstep: bool) -> MavMessage {
    match kind {
        SetpointKind::RotorSpeed => MavMessage::HIL_ACTUATOR_CONTROLS(
            setpoint::rotors_to_mavlink(
                &RotorSetpoint {
                    normalized: [0.0; 4],
                },
                (t * 1e6) as u64,
                lockstep,
            )
            .expect("zero is valid"),
        ),
        SetpointKind::Attitude => MavMessage::SET_ATTITUDE_TARGET(
            setpoint::attitude_to_mavlink(
                &AttitudeSetpoint {
                    attitude: Some(nalgebra::UnitQuaternion::identity()),
                    body_rates: [None; 3],
                    thrust: 0.0,
                },
                target.0,
                target.1,
                (t * 1e3) as u32,
            )
            .expect("level, zero thrust is valid"),
        ),
    }
}

/// The flight loop's clock: lockstep (send, then wait for the state one period later) or real
/// time (a timer; the newest state).
struct Stepper {
    lockstep: bool,
    h: f64,
    timeout: Duration,
    interval: tokio::time::Interval,
    last_tick: Option<Instant>,
    periods_ms: Vec<f64>,
    record_jitter: bool,
}

impl Stepper {
    fn new(lockstep: bool, h: f64, timeout: Duration) -> Self {
        let mut interval = tokio::time::interval(Duration::from_secs_f64(h));
        interval.set_missed_tick_behavior(MissedTickBehavior::Skip);
        Self {
            lockstep,
            h,
            timeout,
            interval,
            last_tick: None,
            periods_ms: Vec::new(),
            record_jitter: false,
        }
    }

    /// Sends `msg` and returns the state to act on next.
    async fn step(&mut self, c: &mut Client, msg: &MavMessage) -> Result<VehicleState, FlyError> {
        c.send(msg).await?;
        c.keepalive().await?;
        if self.lockstep {
            let before = c.state.map_or(-1.0, |s| s.time);
            let deadline = Instant::now() + self.timeout.max(Duration::from_secs(2));
            loop {
                if let Some(s) = c.state {
                    if s.time > before + 0.5 * self.h {
                        return Ok(s);
                    }
                }
                let left = deadline.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    return Err(FlyError::TelemetryLost {
                        seconds: self.timeout.max(Duration::from_secs(2)).as_secs_f64(),
                    });
                }
                c.pump(left).await?;
            }
        }
        // Real time: take in telemetry until the next tick.
        loop {
            tokio::select! {
                _ = self.interval.tick() => {
                    // The actual wake-up time (tick() returns the scheduled one).
                    let now = Instant::now();
                    if let Some(prev) = self.last_tick.replace(now) {
                        if self.record_jitter {
                            self.periods_ms.push((now - prev).as_secs_f64() * 1e3);
                        }
                    }
                    break;
                }
                r = c.recv_batch() => r?,
            }
        }
        let fresh = c.state_at.is_some_and(|t| t.elapsed() < self.timeout);
        match c.state {
            Some(s) if fresh => Ok(s),
            _ => Err(FlyError::TelemetryLost {
                seconds: self.timeout.as_secs_f64(),
            }),
        }
    }

    fn jitter(&self) -> Option<(f64, f64)> {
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

/// Flies the paper's rectangle (or `duration` of it) and lands. On Ctrl-C (`shutdown`) in
/// flight it commands LAND, waits for touchdown or a timeout, and returns `Interrupted`.
pub async fn fly(config: FlyConfig, shutdown: impl Future) -> Result<FlightReport, FlyError> {
    tokio::pin!(shutdown);
    let wall0 = Instant::now();
    config.controller.validate().map_err(FlyError::Controller)?;
    let mut c = Client::connect(&config.address, config.heartbeat_timeout).await?;
    let target = (c.system_id, c.component_id);
    let airframe = match &config.airframe {
        Some(a) => a.clone(),
        None => c.read_airframe().await?,
    };
    tracing::info!(
        "airframe: m {} kg, b {:e}, k {:e}, w_max {} rad/s",
        airframe.mass,
        airframe.thrust_coefficient,
        airframe.drag_torque_coefficient,
        airframe.rotor_speed_max
    );
    let h = config.controller.h;
    if !config.lockstep {
        c.request_interval(331, Duration::from_secs_f64(h)).await?;
    }
    if config.setpoint == SetpointKind::Attitude {
        // The torques are the vehicle's then: read its rotor speeds every control period.
        c.request_interval(291, Duration::from_secs_f64(h)).await?;
    }
    let mixer = vehicle_sim::plant::Mixer::new(&airframe);
    let mut controller =
        Controller::new(config.controller, &airframe).map_err(FlyError::Controller)?;
    let mut stepper = Stepper::new(config.lockstep, h, config.telemetry_timeout);

    // Stream idle setpoints, then arm and enter OFFBOARD (the stream is live by then).
    let mut state = None;
    for k in 0..10 {
        let s = stepper
            .step(
                &mut c,
                &idle_setpoint(config.setpoint, target, k as f64 * h, config.lockstep),
            )
            .await;
        if let Ok(s) = s {
            state = Some(s);
        }
    }
    let mut state = state
        .or(c.state)
        .ok_or(FlyError::TelemetryLost { seconds: 10.0 * h })?;
    if !state.is_finite() {
        return Err(FlyError::NonFiniteTelemetry);
    }
    c.require(
        "arming",
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
    .await?;
    // Keep the stream alive across the command round trip (real time), then switch.
    state = stepper
        .step(
            &mut c,
            &idle_setpoint(config.setpoint, target, 0.0, config.lockstep),
        )
        .await?;
    c.require(
        "switching to OFFBOARD",
        MavCmd::MAV_CMD_DO_SET_MODE,
        [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
    .await?;
    let offboard_since = Instant::now();

    let start = state.position;
    let climb = Climb {
        from: start,
        altitude: config.altitude,
        rate: config.climb_rate,
    };
    let climb_time = config.altitude / config.climb_rate + config.settle;
    let trajectory = Rectangle { altitude: 0.0 };
    let duration = config.duration.unwrap_or(trajectory.duration());
    let origin = start + Vector3::new(0.0, 0.0, config.altitude);
    let mut samples = Vec::with_capacity((duration / h) as usize + 1);
    let mut diverged = None;
    let mut last_msg = idle_setpoint(config.setpoint, target, 0.0, config.lockstep);

    // The flight: climb, settle, trajectory. Each iteration is one control period.
    let steps_climb = (climb_time / h).round() as usize;
    let steps_traj = (duration / h).round() as usize;
    let t_phase = state.time;
    let mut interrupted = false;
    for k in 0..steps_climb + steps_traj {
        let in_traj = k >= steps_climb;
        let t = if in_traj {
            (k - steps_climb) as f64 * h
        } else {
            k as f64 * h
        };
        let r = if in_traj {
            let mut r = trajectory.sample(t);
            r.position += origin;
            r
        } else {
            climb.sample(t)
        };
        if !state.is_finite() {
            return Err(FlyError::NonFiniteTelemetry);
        }
        if in_traj {
            if let Some(d) = divergence(&state, &r) {
                diverged = Some((t, d));
                break;
            }
        }
        let cmd = match controller.update(&state, &r) {
            Ok(cmd) => cmd,
            Err(_) => {
                diverged = Some((t, Divergence::NonFinite));
                break;
            }
        };
        if in_traj {
            // Rotor-speed flights: the law's torques are what the vehicle gets. Attitude
            // flights: the vehicle's own loop makes the torques; measure them from its rotors.
            let mut sample = Sample::of(t, &state, &r, &cmd);
            if let (SetpointKind::Attitude, Some(w)) = (config.setpoint, c.rotor_speeds) {
                sample.torque = mixer.forward(&w).torque;
                sample.rotor_speeds = w;
            }
            samples.push(sample);
            stepper.record_jitter = true;
        }
        // The vehicle must still be ours: armed and in OFFBOARD (judged on heartbeats sent after
        // it accepted OFFBOARD).
        let fresh_heartbeat = c.heartbeat_at.is_some_and(|t| t > offboard_since);
        if fresh_heartbeat && (c.custom_mode() != 6 << 16 || !c.armed()) {
            return Err(FlyError::Refused {
                what: "flying".into(),
                reason: format!(
                    "the vehicle left OFFBOARD or disarmed (custom_mode {:#x}, armed {})",
                    c.custom_mode(),
                    c.armed()
                ),
            });
        }
        let msg = encode(
            config.setpoint,
            &cmd,
            &airframe,
            target,
            state.time - t_phase,
            config.lockstep,
        )?;
        tokio::select! {
            biased;
            _ = &mut shutdown => { interrupted = true; break; }
            s = stepper.step(&mut c, &msg) => {
                state = match s {
                    Ok(s) => s,
                    Err(e) => {
                        // Telemetry lost: stop sending and hand the vehicle to its failsafe.
                        let _ = c.command(MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 4.0, 3.0, 0.0, 0.0, 0.0, 0.0]).await;
                        return Err(e);
                    }
                };
            }
        }
        last_msg = msg;
    }
    let jitter = stepper.jitter();
    let figures = Figures::compute(
        &format!(
            "fly-{}",
            match config.setpoint {
                SetpointKind::RotorSpeed => "rotor-speed",
                SetpointKind::Attitude => "attitude",
            }
        ),
        &samples,
        h,
        diverged.map(|d| d.0),
        origin,
    );

    if let Some((t, why)) = diverged {
        // Stop streaming and hand the vehicle to its failsafe (LOITER: hold position).
        tracing::warn!("diverged at t = {t:.2} s ({why}): stopping the stream, vehicle to LOITER");
        let _ = c
            .command(
                MavCmd::MAV_CMD_DO_SET_MODE,
                [1.0, 4.0, 3.0, 0.0, 0.0, 0.0, 0.0],
            )
            .await;
        return Ok(FlightReport {
            figures,
            samples,
            divergence: diverged,
            jitter_ms: jitter,
            wall_s: wall0.elapsed().as_secs_f64(),
            landed: false,
        });
    }

    // Land through the vehicle's LAND mode; keep the last setpoint streaming so lockstep time
    // advances (the vehicle ignores it outside OFFBOARD).
    c.require("landing", MavCmd::MAV_CMD_NAV_LAND, [0.0; 7])
        .await?;
    let land_deadline = state.time + 60.0;
    let wall_deadline = Instant::now() + Duration::from_secs(120);
    let mut landed = false;
    while state.time < land_deadline && Instant::now() < wall_deadline {
        if !c.armed() {
            landed = true;
            break;
        }
        match stepper.step(&mut c, &last_msg).await {
            Ok(s) => state = s,
            Err(FlyError::TelemetryLost { .. }) if !config.lockstep => {}
            Err(e) => return Err(e),
        }
    }
    if interrupted {
        return Err(FlyError::Interrupted { landed });
    }
    if !landed {
        return Err(FlyError::Refused {
            what: "landing".into(),
            reason: "not disarmed within 60 s of LAND".into(),
        });
    }
    Ok(FlightReport {
        figures,
        samples,
        divergence: None,
        jitter_ms: jitter,
        wall_s: wall0.elapsed().as_secs_f64(),
        landed,
    })
}
