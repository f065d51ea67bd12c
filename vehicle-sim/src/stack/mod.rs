//! The flight stack that imitates PX4: it reads the simulator's measurements and gives rotor
//! commands, so another stack (real PX4 over its simulator interface) can take its place and
//! keep the simulator. Split as PX4 splits its own, each part owning its state and taking
//! explicit inputs:
//!
//! | part | PX4's | owns |
//! |---|---|---|
//! | [`commander::Commander`] | commander | mode, arming, landed, the offboard setpoint |
//! | [`land_detector::LandDetector`] | land detector | landed or flying, from the measurements |
//! | [`navigator::Navigator`] | navigator, flight tasks | the point held, mission, RTL, orbit, follow, sticks |
//! | [`failsafe::Failsafe`] | failsafe | what was acted on: geofence breach, battery level |
//! | [`loops::Loops`] | mc_pos_control, mc_att_control, allocator | the controllers' integrators, what they flew |
//! | [`MotorFailures`] | commander's failure injector | the motors failed, and their ESC telemetry |
//!
//! [`FlightStack`] composes them: it asks each part, and makes the mode changes they ask for.
//! No I/O and no clock: time is the measurements' (simulated time).

pub mod commander;
pub mod failsafe;
pub mod follow;
pub mod land_detector;
pub mod loops;
pub mod manual;
pub mod navigator;
pub mod orbit;

pub use navigator::{OrbitRequest, Reposition};

use crate::autopilot::{AttitudeTarget, PositionTarget};
use crate::battery::Charge;
use crate::failure::{Injection, MotorFailures, Unsupported};
use crate::mission::Mission;
use crate::params::Settings;
use commander::{Commander, ModeInputs};
use failsafe::{Action, Failsafe};
use land_detector::{LandDetector, Sample};
use loops::{Demand, Loops};
use mavlink::dialects::common::{MavLandedState, MavSeverity};
use nalgebra::{Vector3, Vector4};
use navigator::{Navigator, Transition};
use protocol::mode::FlightMode;
use protocol::setpoint::Setpoint;
use protocol::VehicleState;

/// Something the endpoint should tell the world about.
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

/// A STATUSTEXT, logged too.
pub(crate) fn text(events: &mut Vec<Event>, severity: MavSeverity, text: impl Into<String>) {
    let text = text.into();
    tracing::info!("{text}");
    events.push(Event::Text(severity, text));
}

/// What the stack reads of the vehicle each time: the simulator's measurements.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurements {
    /// Time of the measurement, s.
    pub now: f64,
    /// The estimate of the state (ENU, FLU).
    pub state: VehicleState,
    /// A sensor the simulator reports failed (off or stuck), which the preflight checks see.
    pub failed_sensor: Option<&'static str>,
}

/// What every part may read: the measurements, the commander's state, the settings.
#[derive(Debug, Clone, Copy)]
pub struct Inputs<'a> {
    /// s.
    pub now: f64,
    /// The estimate.
    pub state: VehicleState,
    /// The flight mode in force.
    pub mode: FlightMode,
    /// Armed?
    pub armed: bool,
    /// On the ground (the land detector)?
    pub landed: bool,
    /// Every setting.
    pub settings: &'a Settings,
}

/// The PX4-like flight stack.
#[derive(Debug, Clone)]
pub struct FlightStack {
    commander: Commander,
    navigator: Navigator,
    failsafe: Failsafe,
    loops: Loops,
    land: LandDetector,
    motors: MotorFailures,
    events: Vec<Event>,
}

impl FlightStack {
    /// Disarmed on the ground, in LOITER.
    pub fn new(settings: &Settings) -> Self {
        Self {
            commander: Commander::default(),
            navigator: Navigator::new(settings),
            failsafe: Failsafe::default(),
            loops: Loops::new(settings),
            land: LandDetector::default(),
            motors: MotorFailures::default(),
            events: Vec::new(),
        }
    }

    /// Takes changed settings (after a parameter write).
    pub fn apply(&mut self, settings: &Settings) {
        self.loops.apply(settings);
    }

    fn inputs<'a>(&self, m: &Measurements, settings: &'a Settings) -> Inputs<'a> {
        Inputs {
            now: m.now,
            state: m.state,
            mode: self.commander.mode(),
            armed: self.commander.armed(),
            landed: self.commander.landed(),
            settings,
        }
    }

    /// Enters `mode` (nothing when it is in force), and the navigator holds as the mode wants.
    fn switch(&mut self, mode: FlightMode, m: &Measurements, settings: &Settings) {
        if self.commander.switch(mode, &mut self.events) {
            let inp = self.inputs(m, settings);
            self.navigator.entered(mode, &inp);
        }
    }

    fn transition(&mut self, t: Transition, m: &Measurements, settings: &Settings) {
        self.switch(t.to, m, settings);
        if let Some(h) = t.hold_height {
            self.navigator.hold_height(h);
        }
    }

    fn disarm_now(&mut self, why: &str) {
        self.commander.disarm_now(why, &mut self.events);
        self.loops.set_rotor_command(Vector4::zeros());
    }

    fn act(&mut self, action: Option<Action>, m: &Measurements, settings: &Settings) {
        match action {
            Some(Action::Switch(FlightMode::ReturnToLaunch)) => {
                let inp = self.inputs(m, settings);
                self.navigator.start_return(&inp);
                self.switch(FlightMode::ReturnToLaunch, m, settings);
            }
            Some(Action::Switch(mode)) => self.switch(mode, m, settings),
            Some(Action::Terminate(why)) => self.disarm_now(why),
            None => {}
        }
    }

    /// Before a physics step of `dt` s: the failsafes, then the loops on the estimate. Returns
    /// the rotor-speed commands for the step, rad/s.
    pub fn update(&mut self, m: &Measurements, settings: &Settings, dt: f64) -> Vector4<f64> {
        let c = &self.commander;
        let live = c.setpoints_live(m.now, settings);
        let lost = self
            .failsafe
            .offboard_loss(c.mode(), live, settings, &mut self.events);
        self.act(lost, m, settings);
        let flying = self.commander.flying();
        let fence =
            self.failsafe
                .geofence_check(flying, &m.state.position, settings, &mut self.events);
        self.act(fence, m, settings);
        let armed = self.commander.armed();
        let mut cmd = if armed {
            let demand = self.demand(m, settings);
            let landed = self.commander.landed();
            self.loops.fly(demand, &m.state, landed, settings, dt)
        } else {
            Vector4::zeros()
        };
        if !armed {
            self.loops.disarmed();
        }
        let stopped = self.motors.stopped(settings.safety.motor_failure_mode);
        for i in 0..4 {
            if stopped & (1 << i) != 0 {
                cmd[i] = 0.0;
            }
        }
        self.loops.set_rotor_command(cmd);
        cmd
    }

    /// What the loops fly: OFFBOARD's setpoint, or the navigator's target.
    fn demand(&mut self, m: &Measurements, settings: &Settings) -> Demand {
        if self.commander.mode() == FlightMode::Offboard {
            return match self.commander.setpoint() {
                Some((Setpoint::Rotors(r), _)) => Demand::Rotors(r),
                Some((Setpoint::Attitude(a), _)) => Demand::Attitude(a),
                Some((Setpoint::Position(p), _)) => {
                    Demand::Position(self.navigator.offboard_target(&p))
                }
                None => Demand::Idle,
            };
        }
        let inp = self.inputs(m, settings);
        let takeoff = self.commander.takeoff_altitude();
        let (target, change) = self.navigator.target(&inp, takeoff, &mut self.events);
        if let Some(t) = change {
            self.transition(t, m, settings);
        }
        target.map_or(Demand::GroundIdle, Demand::Position)
    }

    /// After the physics step: the land detector on the measurements `m` (taken after the
    /// step) and the thrust commanded, and the battery failsafe on its `charge` (`percent`
    /// remaining).
    pub fn after_step(
        &mut self,
        m: &Measurements,
        (charge, percent): (Charge, f64),
        settings: &Settings,
    ) {
        let mode = self.commander.mode();
        let down = |t: PositionTarget| t.velocity[2].is_some_and(|v| v < 0.0);
        let sample = Sample {
            state: &m.state,
            lift: self.loops.lift(&m.state.attitude),
            weight: self.loops.weight(),
            descending: self.navigator.landing(mode)
                || self.loops.position_target().is_some_and(down),
        };
        let impact = settings.simulation.hard_impact_speed;
        let change = self.land.update(sample, &settings.land, impact);
        let landing = self.navigator.landing(mode);
        let disarmed = self
            .commander
            .on_land(change, m.now, landing, settings, &mut self.events);
        if disarmed {
            self.loops.set_rotor_command(Vector4::zeros());
        }
        let (flying, mode) = (self.commander.flying(), self.commander.mode());
        let battery =
            self.failsafe
                .battery(charge, percent, flying, mode, settings, &mut self.events);
        self.act(battery, m, settings);
    }

    /// A STATUSTEXT from outside the stack (failure injection).
    pub fn say(&mut self, severity: MavSeverity, words: impl Into<String>) {
        text(&mut self.events, severity, words);
    }

    /// A motor's failure, injected as PX4's commander takes it ([`MotorFailures::inject`]).
    pub fn inject_motor_failure(&mut self, i: Injection) -> Result<String, Unsupported> {
        self.motors.inject(i)
    }

    /// The motors' failures in force.
    pub fn motor_failures(&self) -> &MotorFailures {
        &self.motors
    }

    /// Accepts a validated setpoint at `now` (s); the caller checked the target system.
    pub fn accept_setpoint(&mut self, s: Setpoint, now: f64) {
        self.commander.accept_setpoint(s, now);
    }

    /// COMPONENT_ARM_DISARM with param1 = 1.
    pub fn arm(&mut self, m: &Measurements, settings: &Settings) -> Result<(), Refusal> {
        let armed = self
            .commander
            .arm(m.now, m.failed_sensor, settings, &mut self.events)?;
        if armed {
            self.loops.reset();
            let inp = self.inputs(m, settings);
            self.navigator.capture_hold(&inp);
        }
        Ok(())
    }

    /// COMPONENT_ARM_DISARM with param1 = 0; `force` (param2 = 21196) disarms in the air.
    pub fn disarm(&mut self, force: bool) -> Result<(), Refusal> {
        if self.commander.disarm(force, &mut self.events)? {
            self.loops.set_rotor_command(Vector4::zeros());
        }
        Ok(())
    }

    /// DO_SET_MODE / SET_MODE.
    pub fn set_mode(
        &mut self,
        mode: FlightMode,
        m: &Measurements,
        settings: &Settings,
    ) -> Result<(), Refusal> {
        let has_mission = !self.navigator.mission().is_empty();
        let inputs = ModeInputs { has_mission };
        self.commander.check_mode(mode, m.now, inputs, settings)?;
        let inp = self.inputs(m, settings);
        match mode {
            FlightMode::Takeoff => return self.takeoff(None, m, settings),
            FlightMode::Orbit if self.commander.mode() == FlightMode::Orbit => return Ok(()),
            FlightMode::Orbit => return self.orbit(OrbitRequest::default(), m, settings),
            FlightMode::FollowTarget => self.navigator.start_following(&inp),
            FlightMode::Mission => self.navigator.start_mission(settings, &mut self.events),
            FlightMode::ReturnToLaunch => self.navigator.start_return(&inp),
            _ => {}
        }
        self.switch(mode, m, settings);
        Ok(())
    }

    /// NAV_TAKEOFF (or TAKEOFF mode): climb to `altitude` m above the ground (default
    /// MIS_TAKEOFF_ALT), then LOITER.
    pub fn takeoff(
        &mut self,
        altitude: Option<f64>,
        m: &Measurements,
        settings: &Settings,
    ) -> Result<(), Refusal> {
        self.commander.takeoff(altitude, settings)?;
        self.switch(FlightMode::Takeoff, m, settings);
        Ok(())
    }

    /// DO_ORBIT (PX4's orbit flight task): flying only; an orbit in force keeps what is not
    /// given.
    pub fn orbit(
        &mut self,
        r: OrbitRequest,
        m: &Measurements,
        settings: &Settings,
    ) -> Result<(), Refusal> {
        let inp = self.inputs(m, settings);
        self.navigator.orbit(r, &inp)?;
        self.switch(FlightMode::Orbit, m, settings);
        Ok(())
    }

    /// DO_REPOSITION, as PX4's commander and navigator split it: the commander switches to
    /// LOITER (HOLD); the navigator takes the point only when armed (a disarmed vehicle would
    /// fly it at the next arming, which PX4 rules out).
    pub fn reposition(
        &mut self,
        r: Reposition,
        m: &Measurements,
        settings: &Settings,
    ) -> Result<(), Refusal> {
        let held = (self.commander.mode() == FlightMode::Loiter).then(|| self.navigator.hold());
        self.set_mode(FlightMode::Loiter, m, settings)?;
        if self.commander.armed() {
            self.navigator.reposition(r, held, settings);
        }
        Ok(())
    }

    /// Replaces the mission; a mission being flown is left for LOITER.
    pub fn set_mission(&mut self, mission: Mission, m: &Measurements, settings: &Settings) {
        let mode = self.commander.mode();
        let leave = self
            .navigator
            .set_mission(mission, mode, settings, &mut self.events);
        if let Some(t) = leave {
            self.transition(t, m, settings);
        }
        self.events.push(Event::MissionCurrent);
    }

    /// MISSION_SET_CURRENT: fly item `seq` next.
    pub fn set_mission_current(&mut self, seq: usize) -> Result<(), Refusal> {
        self.navigator.set_mission_current(seq, &mut self.events)
    }

    /// MANUAL_CONTROL's sticks at `now` (s), flown in POSCTL.
    pub fn manual_control(&mut self, sticks: manual::Sticks, now: f64) {
        self.navigator.manual_control(sticks, now);
    }

    /// A FOLLOW_TARGET report at `now` (s).
    pub fn follow_target(&mut self, r: follow::Report, now: f64, settings: &Settings) {
        self.navigator.follow_target(r, now, settings);
    }

    /// The geofence enforced from now on.
    pub fn set_geofence(&mut self, g: crate::geofence::Geofence) {
        self.failsafe.set_geofence(g);
    }
    /// The rally points a return may land at, (east, north) m from home.
    pub fn set_rally(&mut self, rally: Vec<[f64; 2]>) {
        self.navigator.set_rally(rally);
    }

    /// Takes the events since the last call.
    pub fn drain_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// The commander (mode, arming, landed, setpoint).
    pub fn commander(&self) -> &Commander {
        &self.commander
    }
    /// The navigator (point held, mission, orbit).
    pub fn navigator(&self) -> &Navigator {
        &self.navigator
    }
    /// The failsafes (the geofence enforced).
    pub fn failsafe(&self) -> &Failsafe {
        &self.failsafe
    }
    /// The loops (what they flew).
    pub fn loops(&self) -> &Loops {
        &self.loops
    }

    /// MAVLink's landed state.
    pub fn landed_state(&self) -> MavLandedState {
        let c = &self.commander;
        if c.landed() {
            MavLandedState::MAV_LANDED_STATE_ON_GROUND
        } else if c.mode() == FlightMode::Takeoff {
            MavLandedState::MAV_LANDED_STATE_TAKEOFF
        } else if self.navigator.landing(c.mode()) {
            MavLandedState::MAV_LANDED_STATE_LANDING
        } else {
            MavLandedState::MAV_LANDED_STATE_IN_AIR
        }
    }

    /// What the attitude loop flew at the last step.
    pub fn attitude_target(&self) -> Option<AttitudeTarget> {
        self.loops.attitude_target()
    }
    /// What the position loop flew at the last step, ENU.
    pub fn position_target(&self) -> Option<PositionTarget> {
        self.loops.position_target()
    }
    /// The attitude loop's body-rate setpoint for the estimate `state`, FLU, rad/s.
    pub fn rate_setpoint(&self, state: &VehicleState) -> Option<Vector3<f64>> {
        self.loops.rate_setpoint(state)
    }
}
