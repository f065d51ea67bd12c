//! The simulated vehicle without I/O: the plant, the onboard loops, and the mode state machine
//! (arming, OFFBOARD entry and loss failsafe, TAKEOFF, LOITER, MISSION, RTL, LAND, touchdown,
//! impact).
//!
//! The server feeds it setpoints and commands and steps it; it never reads a clock (time is
//! the plant's simulated time), so the same inputs give bit-identical results.

use crate::autopilot::{
    allocate, AttitudeController, AttitudeTarget, PositionController, PositionTarget,
};
use crate::battery::{rotor_power, Battery, Charge};
use crate::mission::runner::{Progress, Rtl, Runner, Situation, Target};
use crate::mission::Mission;
use crate::params::Settings;
use crate::plant::{Contact, Ground, Plant, Sensors};
use mavlink::dialects::common::{MavLandedState, MavSeverity};
use nalgebra::{Vector3, Vector4};
use protocol::mode::FlightMode;
use protocol::model::Wrench;
use protocol::setpoint::{PositionSetpoint, Setpoint};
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
    takeoff_altitude: f64,
    touchdown_time: Option<f64>,
    /// Airborne at some time since arming (PX4 disarms on landing only after a flight).
    flown_since_arming: bool,
    rotor_command: Vector4<f64>,
    attitude_target: Option<AttitudeTarget>,
    events: Vec<Event>,
    mission: Mission,
    runner: Runner,
    rtl: Rtl,
    progress: Vec<Progress>,
    battery: Battery,
    battery_reported: Charge,
    sensors: Sensors,
    measured: VehicleState,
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
            takeoff_altitude: 0.0,
            touchdown_time: None,
            flown_since_arming: false,
            rotor_command: Vector4::zeros(),
            attitude_target: None,
            events: Vec::new(),
            mission: Mission::default(),
            runner: Runner::new(settings.navigation.cruise_speed),
            rtl: Rtl::default(),
            progress: Vec::new(),
            battery: Battery::full(&settings.battery),
            battery_reported: Charge::Ok,
            sensors: Sensors::new(settings.simulation.seed),
            measured: VehicleState::default(),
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

    /// Replaces the mission (an upload, or MISSION_CLEAR_ALL with an empty one); a mission
    /// being flown is left for LOITER.
    pub fn set_mission(&mut self, mission: Mission) {
        self.mission = mission;
        self.runner = Runner::new(self.settings.navigation.cruise_speed);
        if self.mode == FlightMode::Mission {
            self.text(MavSeverity::MAV_SEVERITY_INFO, "Mission changed: holding");
            self.switch(FlightMode::Loiter);
        }
        self.events.push(Event::MissionCurrent);
    }

    /// MISSION_SET_CURRENT: fly item `seq` next.
    pub fn set_mission_current(&mut self, seq: usize) -> Result<(), Refusal> {
        if seq >= self.mission.len() {
            return Err(Refusal::Denied(format!(
                "Mission item {seq} does not exist ({} items)",
                self.mission.len()
            )));
        }
        self.runner.set_current(seq);
        self.events.push(Event::MissionCurrent);
        Ok(())
    }

    /// Descending to land: in LAND, or in the landing part of a mission or return to launch.
    fn landing(&self) -> bool {
        match self.mode {
            FlightMode::Land => true,
            FlightMode::Mission => self.runner.landing(),
            FlightMode::ReturnToLaunch => self.rtl.landing(),
            _ => false,
        }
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

    fn setpoints_live(&self) -> bool {
        self.setpoint.is_some()
            && self.time() - self.setpoint_time < self.settings.navigation.offboard_loss_timeout
    }

    fn capture_hold(&mut self) {
        self.hold = self.plant.state.position;
        self.hold_yaw = self.plant.state.euler().z;
    }

    fn switch(&mut self, mode: FlightMode) {
        if mode != self.mode {
            tracing::info!("mode {} -> {}", self.mode, mode);
            self.mode = mode;
            self.events.push(Event::StateChanged);
        }
        if matches!(
            mode,
            FlightMode::Loiter | FlightMode::Position | FlightMode::Land | FlightMode::Takeoff
        ) {
            self.capture_hold();
        }
        if mode == FlightMode::Land {
            self.touchdown_time = None;
        }
    }

    /// Accepts a validated setpoint (the caller checked the target system).
    pub fn accept_setpoint(&mut self, s: Setpoint) {
        self.setpoint = Some(s);
        self.setpoint_time = self.time();
    }

    /// COMPONENT_ARM_DISARM with param1 = 1.
    pub fn arm(&mut self) -> Result<(), Refusal> {
        if self.armed {
            return Ok(());
        }
        if self.mode == FlightMode::Offboard && !self.setpoints_live() {
            return Err(Refusal::NotNow(
                "Arming denied: no offboard setpoints".into(),
            ));
        }
        self.armed = true;
        self.flown_since_arming = false;
        self.touchdown_time = None;
        self.attitude.reset();
        self.position.reset();
        self.capture_hold();
        self.text(MavSeverity::MAV_SEVERITY_INFO, "Armed");
        self.events.push(Event::StateChanged);
        Ok(())
    }

    /// COMPONENT_ARM_DISARM with param1 = 0; `force` (param2 = 21196) disarms in the air.
    pub fn disarm(&mut self, force: bool) -> Result<(), Refusal> {
        if !self.armed {
            return Ok(());
        }
        if !self.landed && !force {
            return Err(Refusal::Denied(
                "Disarming denied: not landed (force with param2 = 21196)".into(),
            ));
        }
        self.do_disarm("Disarmed");
        Ok(())
    }

    fn do_disarm(&mut self, why: &str) {
        self.armed = false;
        self.rotor_command = Vector4::zeros();
        self.text(MavSeverity::MAV_SEVERITY_INFO, why.to_string());
        self.events.push(Event::StateChanged);
    }

    /// DO_SET_MODE / SET_MODE.
    pub fn set_mode(&mut self, mode: FlightMode) -> Result<(), Refusal> {
        match mode {
            FlightMode::Offboard if !self.setpoints_live() => {
                return Err(Refusal::NotNow(
                    "Switching to OFFBOARD denied: no live offboard setpoints".into(),
                ))
            }
            FlightMode::Takeoff => return self.takeoff(None),
            FlightMode::Mission if self.mission.is_empty() => {
                return Err(Refusal::Denied(
                    "Mission denied: no mission uploaded".into(),
                ))
            }
            FlightMode::Mission if self.runner.is_complete() => {
                // A finished mission flies again from the start.
                self.runner = Runner::new(self.settings.navigation.cruise_speed);
                self.events.push(Event::MissionCurrent);
            }
            FlightMode::ReturnToLaunch if !self.armed || self.landed => {
                return Err(Refusal::NotNow(
                    "Return to launch denied: not flying".into(),
                ))
            }
            FlightMode::ReturnToLaunch => self.rtl = Rtl::default(),
            _ => {}
        }
        self.switch(mode);
        Ok(())
    }

    /// NAV_TAKEOFF (or TAKEOFF mode): climb to `altitude` m above the ground (default
    /// MIS_TAKEOFF_ALT), then LOITER.
    pub fn takeoff(&mut self, altitude: Option<f64>) -> Result<(), Refusal> {
        if !self.armed {
            return Err(Refusal::NotNow("Takeoff denied: arm first".into()));
        }
        let alt = altitude.unwrap_or(self.settings.navigation.takeoff_altitude);
        if !(alt.is_finite() && alt > 0.2 && alt <= 1000.0) {
            return Err(Refusal::Denied(format!(
                "Takeoff denied: altitude {alt:.1} m above home is not in (0.2, 1000]"
            )));
        }
        self.takeoff_altitude = alt;
        self.switch(FlightMode::Takeoff);
        Ok(())
    }

    fn hold_target(&self) -> PositionTarget {
        PositionTarget {
            position: [Some(self.hold.x), Some(self.hold.y), Some(self.hold.z)],
            velocity: [None; 3],
            acceleration: [None; 3],
            yaw: self.hold_yaw,
            yaw_rate: None,
            climb_rate_max: None,
            xy_speed_max: None,
        }
    }

    fn position_target(&self, s: &PositionSetpoint) -> PositionTarget {
        // A free axis holds where the vehicle was when the setpoint stream began.
        let mut position = s.position;
        for i in 0..3 {
            if position[i].is_none() && s.velocity[i].is_none() {
                position[i] = Some(self.hold[i]);
            }
        }
        PositionTarget {
            position,
            velocity: s.velocity,
            acceleration: s.acceleration,
            yaw: s.yaw.unwrap_or(self.hold_yaw),
            yaw_rate: s.yaw_rate,
            climb_rate_max: None,
            xy_speed_max: None,
        }
    }

    /// One physics step of `dt` seconds: mode logic, onboard loops, plant, ground events.
    pub fn step(&mut self, dt: f64) {
        // Offboard loss failsafe (also when disarmed, as PX4 does).
        if self.mode == FlightMode::Offboard && !self.setpoints_live() {
            self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                format!(
                    "Offboard setpoints lost for {:.2} s: switching to LOITER",
                    self.settings.navigation.offboard_loss_timeout
                ),
            );
            self.switch(FlightMode::Loiter);
        }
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
        self.rotor_command = cmd;
        let contact = self.plant.step(&cmd, dt);
        self.on_contact(contact);
        let noise = self.plant.airframe.sensor_noise;
        if !noise.is_zero() {
            let truth = self.plant.state.observed(self.plant.time);
            self.measured = self.sensors.measure(&truth, &noise);
        }
        self.drain_battery(dt);
    }

    /// The rotors' power drains the battery; a low one is reported, a critical one triggers the
    /// COM_LOW_BAT_ACT failsafe once (as PX4 does: return or land).
    fn drain_battery(&mut self, dt: f64) {
        let power = rotor_power(
            self.plant.airframe.drag_torque_coefficient,
            &self.plant.state.rotor_speeds,
        );
        let settings = self.settings.battery;
        self.battery.step(&settings, power, dt);
        let charge = self.battery.charge(&settings);
        if charge <= self.battery_reported {
            return;
        }
        self.battery_reported = charge;
        let percent = self.battery.remaining(&settings) * 100.0;
        if charge == Charge::Low {
            self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                format!("Low battery: {percent:.0}% remaining"),
            );
            return;
        }
        let flying = self.armed && !self.landed;
        let action = self.settings.low_battery_action.round() as i64;
        let (mode, words) = match action {
            1 | 3 => (FlightMode::ReturnToLaunch, "returning"),
            2 => (FlightMode::Land, "landing"),
            _ => (self.mode, "land now"),
        };
        self.text(
            MavSeverity::MAV_SEVERITY_CRITICAL,
            format!("Critical battery: {percent:.0}% remaining, {words}"),
        );
        if flying && mode != self.mode {
            if mode == FlightMode::ReturnToLaunch {
                self.rtl = Rtl::default();
            }
            self.switch(mode);
        }
    }

    fn idle(&self) -> Vector4<f64> {
        Vector4::repeat(
            self.settings.navigation.idle_fraction * self.plant.airframe.rotor_speed_max,
        )
    }

    fn control(&mut self, dt: f64) -> Vector4<f64> {
        let a = &self.plant.airframe;
        let (m, g, t_max) = (a.mass, a.gravity, a.max_thrust());
        let s = self.plant.state;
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
                    self.position
                        .update(&s.position, &s.velocity, &pt, m, g, t_max, dt)
                }
                None => return self.idle(),
            }
        } else {
            match self.navigation_target() {
                Some(t) => self
                    .position
                    .update(&s.position, &s.velocity, &t, m, g, t_max, dt),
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

    /// The position target of the autonomous modes (`None`: idle on the ground).
    fn navigation_target(&mut self) -> Option<PositionTarget> {
        let z = self.plant.state.position.z;
        match self.mode {
            FlightMode::Loiter | FlightMode::Position => (!self.landed).then(|| self.hold_target()),
            FlightMode::Takeoff => {
                let mut t = self.hold_target();
                t.position[2] = Some(self.takeoff_altitude);
                t.climb_rate_max = Some(self.settings.navigation.takeoff_speed);
                if (z - self.takeoff_altitude).abs() < 0.1 && !self.landed {
                    self.text(
                        MavSeverity::MAV_SEVERITY_INFO,
                        format!("Takeoff to {:.1} m complete", self.takeoff_altitude),
                    );
                    self.switch(FlightMode::Loiter);
                    // Hold the takeoff point itself, not where the climb was when it got close.
                    self.hold.z = self.takeoff_altitude;
                }
                Some(t)
            }
            FlightMode::Mission | FlightMode::ReturnToLaunch => self.guidance(),
            FlightMode::Land => {
                if self.landed {
                    return None;
                }
                let mut t = self.hold_target();
                t.position[2] = None;
                t.velocity[2] = Some(-self.settings.navigation.land_speed);
                Some(t)
            }
            FlightMode::Offboard => None,
        }
    }

    /// The position target of a mission or return to launch (`None`: idle on the ground), and
    /// the mission's progress as events.
    fn guidance(&mut self) -> Option<PositionTarget> {
        let nav = self.settings.navigation;
        let situation = Situation {
            time: self.time(),
            position: self.plant.state.position,
            landed: self.landed,
            takeoff_altitude: nav.takeoff_altitude,
            takeoff_speed: nav.takeoff_speed,
            rtl_altitude: nav.rtl_return_altitude,
        };
        let target = if self.mode == FlightMode::Mission {
            let was_complete = self.runner.is_complete();
            let t = self
                .runner
                .update(&self.mission.steps, &situation, &mut self.progress);
            self.report_progress();
            if !was_complete && self.runner.is_complete() && !self.landed {
                self.text(MavSeverity::MAV_SEVERITY_INFO, "Mission finished: holding");
                self.switch(FlightMode::Loiter);
            }
            t
        } else {
            self.rtl.update(&situation, self.runner.cruise).0
        };
        let done_on_ground = self.mode == FlightMode::Mission && self.runner.is_complete();
        if self.landed && (done_on_ground || matches!(target, Target::Descend { .. })) {
            return None;
        }
        Some(self.position_target_of(target))
    }

    fn report_progress(&mut self) {
        for p in self.progress.drain(..) {
            match p {
                Progress::Reached(seq) => {
                    self.events.push(Event::MissionItemReached(seq));
                    self.events.push(Event::MissionCurrent);
                }
                Progress::Current(_) | Progress::Complete => {
                    self.events.push(Event::MissionCurrent)
                }
            }
        }
    }

    fn position_target_of(&self, target: Target) -> PositionTarget {
        match target {
            Target::Position {
                position,
                xy_speed,
                climb_rate,
                yaw,
            } => PositionTarget {
                position: [Some(position.x), Some(position.y), Some(position.z)],
                velocity: [None; 3],
                acceleration: [None; 3],
                yaw: yaw.unwrap_or(self.hold_yaw),
                yaw_rate: None,
                climb_rate_max: climb_rate,
                xy_speed_max: Some(xy_speed),
            },
            Target::Descend { x, y } => PositionTarget {
                position: [Some(x), Some(y), None],
                velocity: [None, None, Some(-self.settings.navigation.land_speed)],
                acceleration: [None; 3],
                yaw: self.hold_yaw,
                yaw_rate: None,
                climb_rate_max: None,
                xy_speed_max: None,
            },
        }
    }

    fn ground_idle(&mut self) -> Vector4<f64> {
        self.attitude.reset();
        self.position.reset();
        self.attitude_target = None;
        self.idle()
    }

    fn on_contact(&mut self, contact: Contact) {
        match contact {
            Contact::Airborne => {
                if self.landed {
                    tracing::debug!("lift-off at t = {:.3} s", self.time());
                }
                self.landed = false;
                if self.armed {
                    self.flown_since_arming = true;
                }
            }
            Contact::Resting => self.landed = true,
            Contact::Touchdown { speed } => {
                self.landed = true;
                tracing::info!("touchdown at {speed:.2} m/s");
            }
            Contact::Impact { speed } => {
                self.landed = true;
                self.text(
                    MavSeverity::MAV_SEVERITY_CRITICAL,
                    format!("Hard impact at {speed:.1} m/s"),
                );
                if self.armed {
                    self.do_disarm("Disarmed after impact");
                }
            }
        }
        if self.landed && self.armed && self.flown_since_arming && self.landing() {
            let t = self.time();
            let since = *self.touchdown_time.get_or_insert(t);
            if t - since >= self.settings.navigation.disarm_after_land {
                self.do_disarm("Landed: disarmed");
            }
        }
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
