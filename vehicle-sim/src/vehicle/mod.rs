//! The simulated vehicle without I/O: the plant, the onboard loops, and the mode state machine
//! (arming, OFFBOARD entry and loss failsafe, TAKEOFF, LOITER, MISSION, RTL, LAND, touchdown,
//! impact).
//!
//! The server feeds it setpoints and commands and steps it; it never reads a clock (time is
//! the plant's simulated time), so the same inputs give bit-identical results.
//!
//! Split as PX4 splits its flight stack: this module holds the state, the physics step and the
//! choice of control loop; [`commander`] arms, disarms and changes modes; [`navigator`] gives
//! the autonomous modes their targets; [`failsafe`] reacts to a lost setpoint stream, the battery
//! and the ground.

mod commander;
mod failsafe;
pub mod follow;
pub mod manual;
mod navigator;
pub mod orbit;

pub use navigator::{OrbitRequest, Reposition};

use crate::autopilot::{allocate, AttitudeController, AttitudeTarget, PositionController};
use crate::battery::{Battery, Charge};
use crate::failure::{Failures, Injection, Reading};
use crate::mission::runner::{Progress, Rtl, Runner};
use crate::mission::Mission;
use crate::params::Settings;
use crate::plant::{Ground, Plant, Sensors, State};
use mavlink::dialects::common::{MavLandedState, MavSeverity};
use nalgebra::{Vector3, Vector4};
use protocol::mode::FlightMode;
use protocol::model::Wrench;
use protocol::setpoint::Setpoint;
use protocol::VehicleState;

/// Something the server should tell the world about.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A STATUSTEXT.
    Text(MavSeverity, String),
    /// Mode or arming state changed: send a HEARTBEAT now.
    StateChanged,
    /// Mission item `seq` reached: MISSION_ITEM_REACHED.
    MissionItemReached(u16),
    /// The current mission item changed (or the mission did): MISSION_CURRENT now.
    MissionCurrent,
}

/// Why a request was refused, in words for a STATUSTEXT and a COMMAND_ACK.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// Refused for good in this state (COMMAND_ACK DENIED).
    #[error("{0}")]
    Denied(String),
    /// Refused for now; may work later (COMMAND_ACK TEMPORARILY_REJECTED).
    #[error("{0}")]
    NotNow(String),
}

/// The vehicle: plant, loops, modes.
#[derive(Debug, Clone)]
pub struct Vehicle {
    /// All settings (the parameter table reads and writes these).
    pub settings: Settings,
    /// The plant.
    pub plant: Plant,
    mode: FlightMode,
    armed: bool,
    landed: bool,
    setpoint: Option<Setpoint>,
    setpoint_time: f64,
    attitude: AttitudeController,
    position: PositionController,
    hold: Vector3<f64>,
    hold_yaw: f64,
    /// Horizontal speed limit while holding, m/s (`None`: the position loop's own; DO_REPOSITION
    /// sets MPC_XY_CRUISE or its speed).
    hold_speed: Option<f64>,
    /// The geofence enforced (the fence list, placed from home).
    pub geofence: crate::geofence::Geofence,
    /// The breach acted on (cleared when the vehicle is back inside).
    fence_breached: bool,
    /// Rally points, (east, north) m from home: where a return may land (RTL_TYPE).
    pub rally: Vec<[f64; 2]>,
    /// The orbit in force in ORBIT.
    orbit: Option<orbit::Orbit>,
    /// The target followed in FOLLOW_TARGET (FOLLOW_TARGET reports, heard in any mode).
    follow: follow::Follow,
    /// The last MANUAL_CONTROL sticks and when they came (s).
    sticks: Option<(manual::Sticks, f64)>,
    /// POSCTL's horizontal stick (PX4's acceleration-based mode).
    stick_acceleration: manual::StickAcceleration,
    takeoff_altitude: f64,
    touchdown_time: Option<f64>,
    /// Airborne at some time since arming (PX4 disarms on landing only after a flight).
    flown_since_arming: bool,
    rotor_command: Vector4<f64>,
    attitude_target: Option<AttitudeTarget>,
    /// What the position loop flew at the last step (`None`: it did not run).
    position_target: Option<crate::autopilot::PositionTarget>,
    events: Vec<Event>,
    mission: Mission,
    runner: Runner,
    rtl: Rtl,
    progress: Vec<Progress>,
    battery: Battery,
    battery_reported: Charge,
    sensors: Sensors,
    measured: VehicleState,
    /// What is failed (MAV_CMD_INJECT_FAILURE): the step stops motors and empties the
    /// battery; the message builders report the sensors.
    pub failures: Failures,
}

impl Vehicle {
    /// A disarmed vehicle standing on the ground at the origin, in LOITER.
    pub fn new(settings: Settings) -> Self {
        let mut plant = Plant::new(settings.airframe.clone())
            .with_ground()
            .with_seed(settings.simulation.seed);
        plant.ground = Some(Ground {
            hard_impact_speed: settings.simulation.hard_impact_speed,
            ..Ground::default()
        });
        Self {
            attitude: AttitudeController::new(settings.attitude),
            position: PositionController::new(settings.position),
            plant,
            mode: FlightMode::Loiter,
            armed: false,
            landed: true,
            setpoint: None,
            setpoint_time: f64::NEG_INFINITY,
            hold: Vector3::zeros(),
            hold_yaw: 0.0,
            hold_speed: None,
            geofence: Default::default(),
            fence_breached: false,
            rally: Vec::new(),
            orbit: None,
            follow: Default::default(),
            sticks: None,
            stick_acceleration: manual::StickAcceleration::default(),
            takeoff_altitude: 0.0,
            touchdown_time: None,
            flown_since_arming: false,
            rotor_command: Vector4::zeros(),
            attitude_target: None,
            position_target: None,
            events: Vec::new(),
            mission: Mission::default(),
            runner: Runner::new(settings.navigation.cruise_speed),
            rtl: Rtl::default(),
            progress: Vec::new(),
            battery: Battery::full(&settings.battery),
            battery_reported: Charge::Ok,
            sensors: Sensors::new(settings.simulation.seed),
            measured: VehicleState::default(),
            failures: Failures::default(),
            settings,
        }
    }

    /// Applies changed settings to the plant and loops (after a parameter write).
    pub fn apply_settings(&mut self) {
        self.plant.set_airframe(self.settings.airframe.clone());
        if let Some(g) = &mut self.plant.ground {
            g.hard_impact_speed = self.settings.simulation.hard_impact_speed;
        }
        self.attitude.gains = self.settings.attitude;
        self.position.gains = self.settings.position;
    }

    /// The state as the vehicle's sensors measure it (the truth plus the airframe's
    /// `sensor_noise`, drawn once per physics step): what every telemetry message reports.
    pub fn measured(&self) -> VehicleState {
        if self.plant.airframe.sensor_noise.is_zero() {
            self.plant.state.observed(self.time())
        } else {
            self.measured
        }
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.plant.time
    }
    /// Current flight mode.
    pub fn mode(&self) -> FlightMode {
        self.mode
    }
    /// Armed?
    pub fn armed(&self) -> bool {
        self.armed
    }
    /// On the ground?
    pub fn landed(&self) -> bool {
        self.landed
    }
    /// Rotor speeds commanded at the last step, rad/s.
    pub fn rotor_command(&self) -> Vector4<f64> {
        self.rotor_command
    }
    /// What the attitude loop flew at the last step.
    pub fn attitude_target(&self) -> Option<AttitudeTarget> {
        self.attitude_target
    }
    /// What the position loop flew at the last step, ENU (`None`: it did not run).
    pub fn flown_position_target(&self) -> Option<crate::autopilot::PositionTarget> {
        self.position_target
    }
    /// The body-rate setpoint of the attitude loop at the last step, FLU, rad/s.
    pub fn rate_setpoint(&self) -> Option<Vector3<f64>> {
        let t = self.attitude_target?;
        Some(self.attitude.rate_setpoint(&self.sensed().attitude, &t))
    }
    /// The orbit being flown (ORBIT mode).
    pub fn orbiting(&self) -> Option<&orbit::Orbit> {
        self.orbit
            .as_ref()
            .filter(|_| self.mode == FlightMode::Orbit)
    }
    /// The setpoint in force and its age, s.
    pub fn setpoint(&self) -> Option<(Setpoint, f64)> {
        self.setpoint.map(|s| (s, self.time() - self.setpoint_time))
    }
    /// Takes the events since the last call.
    pub fn drain_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// The battery's state.
    pub fn battery(&self) -> &Battery {
        &self.battery
    }

    /// The mission (as uploaded, and its steps).
    pub fn mission(&self) -> &Mission {
        &self.mission
    }

    /// The current mission item, and whether the mission is complete.
    pub fn mission_progress(&self) -> (usize, bool) {
        (self.runner.current, self.runner.is_complete())
    }

    /// MAVLink's landed state.
    pub fn landed_state(&self) -> MavLandedState {
        if self.landed {
            MavLandedState::MAV_LANDED_STATE_ON_GROUND
        } else if self.mode == FlightMode::Takeoff {
            MavLandedState::MAV_LANDED_STATE_TAKEOFF
        } else if self.landing() {
            MavLandedState::MAV_LANDED_STATE_LANDING
        } else {
            MavLandedState::MAV_LANDED_STATE_IN_AIR
        }
    }

    /// Specific force (what an accelerometer reads), body FLU, m/s^2.
    pub fn specific_force(&self) -> Vector3<f64> {
        let a = &self.plant.airframe;
        let s = &self.plant.state;
        // On the ground the ground carries the weight; in the air, the acceleration of eqs.
        // (3) (with drag) less gravity, seen in the body frame.
        let accel = if self.landed {
            Vector3::zeros()
        } else {
            crate::plant::derivative(s, &s.rotor_speeds, a, &self.plant.wind()).velocity
        };
        s.attitude.inverse() * (accel + Vector3::z() * a.gravity)
    }

    fn text(&mut self, severity: MavSeverity, text: impl Into<String>) {
        let text = text.into();
        tracing::info!("{text}");
        self.events.push(Event::Text(severity, text));
    }

    /// One physics step of `dt` seconds: mode logic, onboard loops, plant, ground events.
    pub fn step(&mut self, dt: f64) {
        self.offboard_loss();
        self.geofence_check();
        let cmd = if self.armed {
            self.control(dt)
        } else {
            Vector4::zeros()
        };
        if !self.armed {
            self.attitude.reset();
            self.position.reset();
            self.attitude_target = None;
        }
        let cmd = self.without_stopped_motors(cmd);
        self.rotor_command = cmd;
        let contact = self.plant.step(&cmd, dt);
        self.on_contact(contact);
        let noise = self.plant.airframe.sensor_noise;
        if !noise.is_zero() {
            let truth = self.plant.state.observed(self.plant.time);
            self.measured = self.sensors.measure(&truth, &noise, dt);
        }
        self.drain_battery(dt);
    }

    /// Motors failed OFF stop, when CA_FAILURE_MODE lets the failure act (PX4).
    fn without_stopped_motors(&self, mut cmd: Vector4<f64>) -> Vector4<f64> {
        let stopped = self
            .failures
            .stopped_motors(self.settings.safety.motor_failure_mode);
        for i in 0..4 {
            if stopped & (1 << i) != 0 {
                cmd[i] = 0.0;
            }
        }
        cmd
    }

    /// MAV_CMD_INJECT_FAILURE (PX4 SITL's failure injection, [`crate::failure`]): DENIED while
    /// SYS_FAILURE_EN is 0; what PX4 does not support is UNSUPPORTED (the `Err(None)`). Returns
    /// PX4's words for it.
    pub fn inject_failure(&mut self, i: Injection) -> Result<String, Option<Refusal>> {
        if self.settings.safety.failure_injection < 0.5 {
            return Err(Some(Refusal::Denied(
                "Failure injection disabled: SYS_FAILURE_EN 0".into(),
            )));
        }
        let now = Reading {
            state: self.measured(),
            specific_force: self.specific_force(),
        };
        let said = self.failures.inject(i, now).map_err(|_| None)?;
        self.text(MavSeverity::MAV_SEVERITY_WARNING, said.clone());
        Ok(said)
    }

    fn idle(&self) -> Vector4<f64> {
        Vector4::repeat(
            self.settings.navigation.idle_fraction * self.plant.airframe.rotor_speed_max,
        )
    }

    /// What the onboard loops fly on: the measured state when the airframe has sensor noise (as
    /// PX4's loops fly its estimate), otherwise the truth.
    fn sensed(&self) -> State {
        let mut s = self.plant.state;
        if !self.plant.airframe.sensor_noise.is_zero() {
            s.position = self.measured.position;
            s.velocity = self.measured.velocity;
            s.attitude = self.measured.attitude;
            s.body_rates = self.measured.body_rates;
        }
        s
    }

    fn control(&mut self, dt: f64) -> Vector4<f64> {
        let s = self.sensed();
        let a = &self.plant.airframe;
        let (m, g, t_max) = (a.mass, a.gravity, a.max_thrust());
        self.position_target = None;
        let target = if self.mode == FlightMode::Offboard {
            match self.setpoint {
                Some(Setpoint::Rotors(r)) => {
                    self.attitude_target = None;
                    return Vector4::from(r.normalized) * a.rotor_speed_max;
                }
                Some(Setpoint::Attitude(at)) => AttitudeTarget {
                    attitude: at.attitude,
                    body_rates: at.body_rates,
                    thrust: at.thrust * t_max,
                },
                Some(Setpoint::Position(p)) => {
                    let pt = self.position_target(&p);
                    self.position_target = Some(pt);
                    self.position
                        .update(&s.position, &s.velocity, &pt, m, g, t_max, dt)
                }
                None => return self.idle(),
            }
        } else {
            match self.navigation_target() {
                Some(t) => {
                    self.position_target = Some(t);
                    self.position
                        .update(&s.position, &s.velocity, &t, m, g, t_max, dt)
                }
                None => return self.ground_idle(),
            }
        };
        self.attitude_target = Some(target);
        let inertia = Vector3::from(self.plant.airframe.inertia);
        let torque = self
            .attitude
            .update(&s.attitude, &s.body_rates, &inertia, &target, dt);
        if self.landed && target.thrust < self.plant.airframe.weight() {
            // Still on the ground: keep the integrators from winding up against it.
            self.attitude.reset();
            self.position.reset();
        }
        allocate(
            self.plant.mixer(),
            &Wrench {
                thrust: target.thrust,
                torque,
            },
        )
    }

    fn ground_idle(&mut self) -> Vector4<f64> {
        self.attitude.reset();
        self.position.reset();
        self.attitude_target = None;
        self.idle()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::setpoint::{AttitudeSetpoint, RotorSetpoint};

    fn run(v: &mut Vehicle, seconds: f64) {
        for _ in 0..(seconds * 1000.0).round() as usize {
            v.step(1e-3);
        }
    }

    #[test]
    fn disarmed_on_the_ground_stays_put() {
        let mut v = Vehicle::new(Settings::default());
        run(&mut v, 1.0);
        assert!(v.landed() && !v.armed());
        assert_eq!(v.plant.state.position, Vector3::zeros());
        assert_eq!(v.mode(), FlightMode::Loiter);
    }

    #[test]
    fn offboard_needs_live_setpoints_and_falls_back_to_loiter() {
        let mut v = Vehicle::new(Settings::default());
        assert!(matches!(
            v.set_mode(FlightMode::Offboard),
            Err(Refusal::NotNow(_))
        ));
        v.arm().unwrap();
        let hover = Setpoint::Rotors(RotorSetpoint {
            normalized: [v.plant.airframe.hover_rotor_speed() * 1.05 / 1000.0; 4],
        });
        v.accept_setpoint(hover);
        v.set_mode(FlightMode::Offboard).unwrap();
        for _ in 0..100 {
            v.accept_setpoint(hover);
            run(&mut v, 0.01);
        }
        assert!(!v.landed(), "climbing on rotor setpoints");
        v.drain_events();
        // Stop streaming: LOITER after COM_OF_LOSS_T.
        run(&mut v, 0.99);
        assert_eq!(v.mode(), FlightMode::Offboard);
        run(&mut v, 0.02);
        assert_eq!(v.mode(), FlightMode::Loiter);
        let ev = v.drain_events();
        assert!(ev.contains(&Event::StateChanged));
        assert!(ev
            .iter()
            .any(|e| matches!(e, Event::Text(_, t) if t.contains("LOITER"))));
        let z = v.plant.state.position.z;
        run(&mut v, 3.0);
        assert!(
            (v.plant.state.position.z - z).abs() < 0.3,
            "holds, no fall: {} vs {z}",
            v.plant.state.position.z
        );
    }

    #[test]
    fn takeoff_loiter_land_disarm() {
        let mut v = Vehicle::new(Settings::default());
        assert!(v.takeoff(None).is_err(), "arm first");
        v.arm().unwrap();
        v.takeoff(None).unwrap();
        run(&mut v, 6.0);
        assert_eq!(v.mode(), FlightMode::Loiter);
        assert!(
            (v.plant.state.position.z - 2.5).abs() < 0.15,
            "{}",
            v.plant.state.position.z
        );
        assert!(v.disarm(false).is_err(), "no disarm in the air");
        v.set_mode(FlightMode::Land).unwrap();
        run(&mut v, 3.0);
        assert_eq!(v.landed_state(), MavLandedState::MAV_LANDED_STATE_LANDING);
        run(&mut v, 4.0);
        assert!(v.landed());
        assert!(!v.armed(), "disarmed after touchdown");
        assert!(v.plant.state.position.z == 0.0);
    }

    #[test]
    fn sihs_plant_takes_off_and_holds_its_altitude() {
        let settings = Settings {
            airframe: protocol::Airframe::named("px4-sih-quadx").unwrap(),
            ..Settings::default()
        };
        let mut v = Vehicle::new(settings);
        v.arm().unwrap();
        v.takeoff(None).unwrap();
        run(&mut v, 8.0);
        let p = v.plant.state.position;
        assert_eq!(v.mode(), FlightMode::Loiter);
        assert!((p.z - 2.5).abs() < 0.15 && p.xy().norm() < 0.05, "{p}");
        assert!(v.plant.state.body_rates.norm() < 0.01);
    }

    #[test]
    fn attitude_setpoint_at_hover_thrust_hovers() {
        let mut v = Vehicle::new(Settings::default());
        v.arm().unwrap();
        let thrust = v.plant.airframe.weight() / v.plant.airframe.max_thrust();
        let sp = |t: f64| {
            Setpoint::Attitude(AttitudeSetpoint {
                attitude: Some(nalgebra::UnitQuaternion::identity()),
                body_rates: [None; 3],
                thrust: t,
            })
        };
        v.accept_setpoint(sp(thrust * 1.2));
        v.set_mode(FlightMode::Offboard).unwrap();
        for _ in 0..100 {
            v.accept_setpoint(sp(thrust * 1.2));
            run(&mut v, 0.01);
        }
        assert!(!v.landed());
        let vz = v.plant.state.velocity.z;
        assert!(vz > 0.5, "climbing {vz}");
        for _ in 0..100 {
            v.accept_setpoint(sp(thrust));
            run(&mut v, 0.01);
        }
        assert!(
            (v.plant.state.velocity.z - vz).abs() < 0.01,
            "thrust = weight: no more acceleration"
        );
        assert!(v.plant.state.tilt() < 1e-3);
    }

    #[test]
    fn arming_again_after_a_landing_does_not_disarm_at_once() {
        let mut v = Vehicle::new(Settings::default());
        v.arm().unwrap();
        v.takeoff(Some(1.0)).unwrap();
        run(&mut v, 4.0);
        v.set_mode(FlightMode::Land).unwrap();
        run(&mut v, 6.0);
        assert!(!v.armed() && v.landed());
        // Still in LAND, on the ground: arming holds until it has flown again.
        v.arm().unwrap();
        run(&mut v, 3.0);
        assert!(v.armed());
        v.takeoff(None).unwrap();
        run(&mut v, 5.0);
        assert!(!v.landed());
    }

    #[test]
    fn a_drop_is_reported_and_disarms() {
        let mut v = Vehicle::new(Settings::default());
        v.arm().unwrap();
        v.takeoff(Some(5.0)).unwrap();
        run(&mut v, 8.0);
        v.disarm(true).unwrap();
        run(&mut v, 2.0);
        let ev = v.drain_events();
        assert!(ev.iter().any(|e| matches!(e, Event::Text(MavSeverity::MAV_SEVERITY_CRITICAL, t) if t.contains("impact"))), "{ev:?}");
        assert_eq!(v.plant.state.position.z, 0.0);
    }
}
