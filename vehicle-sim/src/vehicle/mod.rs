//! The simulated vehicle without I/O: the [`Simulator`] (plant, sensors, battery) flown by the
//! PX4-like [`FlightStack`] (commander, navigator, failsafes, loops), with the settings both
//! read. The endpoint feeds it setpoints and commands and steps it; it never reads a clock
//! (time is the plant's simulated time), so the same inputs give bit-identical results.
//!
//! Each step the stack reads only the simulator's measurements and gives it rotor commands;
//! the simulator steps the physics, and the stack reads its measurements and the battery back.

use crate::battery::Battery;
use crate::failure::{Injection, MotorFailures, Unit};
use crate::mission::Mission;
use crate::params::Settings;
use crate::simulator::Simulator;
use crate::stack::{FlightStack, Measurements};
use mavlink::dialects::common::{MavLandedState, MavSeverity};
use nalgebra::{Vector3, Vector4};
use plant::sensors::Faults;
use protocol::mode::FlightMode;
use protocol::setpoint::Setpoint;
use protocol::VehicleState;

pub use crate::stack::{follow, manual, orbit, Event, OrbitRequest, Refusal, Reposition};

/// The vehicle: the simulator, the flight stack, and their settings.
#[derive(Debug, Clone)]
pub struct Vehicle {
    /// All settings (the parameter table reads and writes these; [`Vehicle::apply_settings`]
    /// hands them on).
    pub settings: Settings,
    /// The simulated world: plant, sensors, battery, injected failures.
    pub sim: Simulator,
    /// The PX4-like flight stack.
    pub stack: FlightStack,
}

impl Vehicle {
    /// A disarmed vehicle standing on the ground at the origin, in LOITER.
    pub fn new(settings: Settings) -> Self {
        Self {
            sim: Simulator::new(&settings),
            stack: FlightStack::new(&settings),
            settings,
        }
    }

    /// Applies changed settings to the simulator and the stack (after a parameter write).
    pub fn apply_settings(&mut self) {
        self.sim.apply(&self.settings);
        self.stack.apply(&self.settings);
    }

    /// What the stack reads now.
    fn measurements(&self) -> Measurements {
        Measurements {
            now: self.sim.time(),
            state: self.sim.measured(),
            failed_sensor: self.sim.faults().unhealthy().map(|s| s.name()),
        }
    }

    /// One physics step of `dt` seconds: the stack's failsafes and loops on the measurements,
    /// the simulator under its commands, then the land detector and the battery failsafe on the
    /// measurements after it.
    pub fn step(&mut self, dt: f64) {
        let m = self.measurements();
        let cmd = self.stack.update(&m, &self.settings, dt);
        self.sim.step(&cmd, dt, &self.settings.battery);
        let b = self.sim.battery();
        let battery = (
            b.charge(&self.settings.battery),
            b.remaining(&self.settings.battery) * 100.0,
        );
        let after = self.measurements();
        self.stack.after_step(&after, battery, &self.settings);
    }

    /// A failure injection (PX4 SITL's, [`crate::failure`]): DENIED while SYS_FAILURE_EN is 0;
    /// the motors go to the stack's failure injector, the sensors and the battery to the
    /// simulator; what PX4 does not support is UNSUPPORTED (the `Err(None)`). Returns PX4's
    /// words for it.
    pub fn inject_failure(&mut self, i: Injection) -> Result<String, Option<Refusal>> {
        if self.settings.safety.failure_injection < 0.5 {
            return Err(Some(Refusal::Denied(
                "Failure injection disabled: SYS_FAILURE_EN 0".into(),
            )));
        }
        let said = match i.unit {
            Unit::Motor => self.stack.inject_motor_failure(i),
            _ => self.sim.inject(i),
        }
        .map_err(|_| None)?;
        self.stack
            .say(MavSeverity::MAV_SEVERITY_WARNING, said.clone());
        Ok(said)
    }

    /// The state as the vehicle's sensors measure it: what every telemetry message reports.
    pub fn measured(&self) -> VehicleState {
        self.sim.measured()
    }
    /// Specific force (what an accelerometer reads), body FLU, m/s^2.
    pub fn specific_force(&self) -> Vector3<f64> {
        self.sim.specific_force()
    }
    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.sim.time()
    }
    /// What is failed of the sensors (the simulator's).
    pub fn sensor_faults(&self) -> &Faults {
        self.sim.faults()
    }
    /// What is failed of the motors (the stack's failure injector).
    pub fn motor_failures(&self) -> &MotorFailures {
        self.stack.motor_failures()
    }
    /// The battery's state.
    pub fn battery(&self) -> &Battery {
        self.sim.battery()
    }

    /// Current flight mode.
    pub fn mode(&self) -> FlightMode {
        self.stack.commander().mode()
    }
    /// Armed?
    pub fn armed(&self) -> bool {
        self.stack.commander().armed()
    }
    /// On the ground?
    pub fn landed(&self) -> bool {
        self.stack.commander().landed()
    }
    /// MAVLink's landed state.
    pub fn landed_state(&self) -> MavLandedState {
        self.stack.landed_state()
    }
    /// Rotor speeds commanded at the last step, rad/s.
    pub fn rotor_command(&self) -> Vector4<f64> {
        self.stack.loops().rotor_command()
    }
    /// What the attitude loop flew at the last step.
    pub fn attitude_target(&self) -> Option<crate::autopilot::AttitudeTarget> {
        self.stack.attitude_target()
    }
    /// What the position loop flew at the last step, ENU (`None`: it did not run).
    pub fn flown_position_target(&self) -> Option<crate::autopilot::PositionTarget> {
        self.stack.position_target()
    }
    /// The body-rate setpoint of the attitude loop at the last step, FLU, rad/s.
    pub fn rate_setpoint(&self) -> Option<Vector3<f64>> {
        self.stack.rate_setpoint(&self.sim.measured())
    }
    /// The orbit being flown (ORBIT mode).
    pub fn orbiting(&self) -> Option<&orbit::Orbit> {
        let o = self.stack.navigator().orbit_in_force();
        o.filter(|_| self.mode() == FlightMode::Orbit)
    }
    /// The setpoint in force and its age, s.
    pub fn setpoint(&self) -> Option<(Setpoint, f64)> {
        let (s, at) = self.stack.commander().setpoint()?;
        Some((s, self.time() - at))
    }
    /// The mission (as uploaded, and its steps).
    pub fn mission(&self) -> &Mission {
        self.stack.navigator().mission()
    }
    /// The current mission item, and whether the mission is complete.
    pub fn mission_progress(&self) -> (usize, bool) {
        self.stack.navigator().mission_progress()
    }
    /// Takes the events since the last call.
    pub fn drain_events(&mut self) -> Vec<Event> {
        self.stack.drain_events()
    }

    /// Accepts a validated setpoint (the caller checked the target system).
    pub fn accept_setpoint(&mut self, s: Setpoint) {
        let now = self.time();
        self.stack.accept_setpoint(s, now);
    }
    /// COMPONENT_ARM_DISARM with param1 = 1.
    pub fn arm(&mut self) -> Result<(), Refusal> {
        let m = self.measurements();
        self.stack.arm(&m, &self.settings)
    }
    /// COMPONENT_ARM_DISARM with param1 = 0; `force` (param2 = 21196) disarms in the air.
    pub fn disarm(&mut self, force: bool) -> Result<(), Refusal> {
        self.stack.disarm(force)
    }
    /// DO_SET_MODE / SET_MODE.
    pub fn set_mode(&mut self, mode: FlightMode) -> Result<(), Refusal> {
        let m = self.measurements();
        self.stack.set_mode(mode, &m, &self.settings)
    }
    /// NAV_TAKEOFF: climb to `altitude` m above home (default MIS_TAKEOFF_ALT), then LOITER.
    pub fn takeoff(&mut self, altitude: Option<f64>) -> Result<(), Refusal> {
        let m = self.measurements();
        self.stack.takeoff(altitude, &m, &self.settings)
    }
    /// DO_ORBIT.
    pub fn orbit(&mut self, r: OrbitRequest) -> Result<(), Refusal> {
        let m = self.measurements();
        self.stack.orbit(r, &m, &self.settings)
    }
    /// DO_REPOSITION.
    pub fn reposition(&mut self, r: Reposition) -> Result<(), Refusal> {
        let m = self.measurements();
        self.stack.reposition(r, &m, &self.settings)
    }
    /// Replaces the mission (an upload, or MISSION_CLEAR_ALL with an empty one).
    pub fn set_mission(&mut self, mission: Mission) {
        let m = self.measurements();
        self.stack.set_mission(mission, &m, &self.settings);
    }
    /// MISSION_SET_CURRENT: fly item `seq` next.
    pub fn set_mission_current(&mut self, seq: usize) -> Result<(), Refusal> {
        self.stack.set_mission_current(seq)
    }
    /// MANUAL_CONTROL's sticks (flown in POSCTL).
    pub fn manual_control(&mut self, sticks: manual::Sticks) {
        let now = self.time();
        self.stack.manual_control(sticks, now);
    }
    /// A FOLLOW_TARGET report of the target (ENU, from home), heard in any mode.
    pub fn follow_target(&mut self, r: follow::Report) {
        let now = self.time();
        self.stack.follow_target(r, now, &self.settings);
    }
    /// The geofence enforced, and the rally points a return may land at ((east, north) m from
    /// home).
    pub fn set_fence_and_rally(&mut self, g: crate::geofence::Geofence, rally: Vec<[f64; 2]>) {
        self.stack.set_geofence(g);
        self.stack.set_rally(rally);
    }
}

#[cfg(test)]
mod tests;
