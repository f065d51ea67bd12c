//! The commander (PX4's commander): the mode and arming state, the preconditions of each, the
//! landed state the land detector reports with the landed disarm, and the offboard setpoint in
//! force. It knows no other part: what it needs of them (a mission uploaded, descending to
//! land) comes in as arguments, and what it refuses comes back as a [`Refusal`] for the
//! COMMAND_ACK and a STATUSTEXT.

use super::land_detector::Change;
use super::{text, Event, Refusal};
use crate::params::Settings;
use mavlink::dialects::common::MavSeverity;
use protocol::mode::FlightMode;
use protocol::setpoint::Setpoint;

/// What the mode preconditions need to know of the rest of the stack.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModeInputs {
    /// A mission is uploaded (the navigator's).
    pub has_mission: bool,
}

/// The mode, arming and landed state, and the offboard setpoint in force.
#[derive(Debug, Clone)]
pub struct Commander {
    mode: FlightMode,
    armed: bool,
    landed: bool,
    /// Airborne at some time since arming (PX4 disarms on landing only after a flight).
    flown_since_arming: bool,
    touchdown_time: Option<f64>,
    setpoint: Option<Setpoint>,
    /// When the setpoint came, s.
    setpoint_time: f64,
    /// The height TAKEOFF climbs to, m above home.
    takeoff_altitude: f64,
}

impl Default for Commander {
    /// Disarmed on the ground, in LOITER, with no setpoint.
    fn default() -> Self {
        Self {
            mode: FlightMode::Loiter,
            armed: false,
            landed: true,
            flown_since_arming: false,
            touchdown_time: None,
            setpoint: None,
            setpoint_time: f64::NEG_INFINITY,
            takeoff_altitude: 0.0,
        }
    }
}

impl Commander {
    /// The flight mode.
    pub fn mode(&self) -> FlightMode {
        self.mode
    }
    /// Armed?
    pub fn armed(&self) -> bool {
        self.armed
    }
    /// On the ground (the land detector)?
    pub fn landed(&self) -> bool {
        self.landed
    }
    /// Armed and in the air.
    pub fn flying(&self) -> bool {
        self.armed && !self.landed
    }
    /// The offboard setpoint in force and when it came (s).
    pub fn setpoint(&self) -> Option<(Setpoint, f64)> {
        self.setpoint.map(|s| (s, self.setpoint_time))
    }
    /// TAKEOFF's height, m above home.
    pub fn takeoff_altitude(&self) -> f64 {
        self.takeoff_altitude
    }

    /// Offboard setpoints newer than COM_OF_LOSS_T at `now` (s).
    pub fn setpoints_live(&self, now: f64, settings: &Settings) -> bool {
        self.setpoint.is_some()
            && now - self.setpoint_time < settings.navigation.offboard_loss_timeout
    }

    /// Accepts a validated setpoint at `now` (s).
    pub fn accept_setpoint(&mut self, s: Setpoint, now: f64) {
        self.setpoint = Some(s);
        self.setpoint_time = now;
    }

    /// Enters `mode`; `false` when it is the mode already in force, which changes nothing (as
    /// in PX4: HOLD selected again keeps the point it holds).
    pub fn switch(&mut self, mode: FlightMode, events: &mut Vec<Event>) -> bool {
        if mode == self.mode {
            return false;
        }
        tracing::info!("mode {} -> {}", self.mode, mode);
        self.mode = mode;
        events.push(Event::StateChanged);
        if mode == FlightMode::Land {
            self.touchdown_time = None;
        }
        true
    }

    /// Whether `mode` may be entered now (DO_SET_MODE's preconditions).
    pub fn check_mode(
        &self,
        mode: FlightMode,
        now: f64,
        inputs: ModeInputs,
        settings: &Settings,
    ) -> Result<(), Refusal> {
        match mode {
            FlightMode::Offboard if !self.setpoints_live(now, settings) => Err(Refusal::NotNow(
                "Switching to OFFBOARD denied: no live offboard setpoints".into(),
            )),
            FlightMode::FollowTarget if !self.flying() => {
                Err(Refusal::NotNow("Follow target denied: not flying".into()))
            }
            FlightMode::Mission if !inputs.has_mission => Err(Refusal::Denied(
                "Mission denied: no mission uploaded".into(),
            )),
            FlightMode::ReturnToLaunch if !self.flying() => Err(Refusal::NotNow(
                "Return to launch denied: not flying".into(),
            )),
            _ => Ok(()),
        }
    }

    /// COMPONENT_ARM_DISARM with param1 = 1; `failed_sensor` names an injected sensor failure
    /// (arming is refused, as PX4's preflight checks refuse it). `Ok(true)` when it armed now.
    pub fn arm(
        &mut self,
        now: f64,
        failed_sensor: Option<&str>,
        settings: &Settings,
        events: &mut Vec<Event>,
    ) -> Result<bool, Refusal> {
        if self.armed {
            return Ok(false);
        }
        if self.mode == FlightMode::Offboard && !self.setpoints_live(now, settings) {
            return Err(Refusal::NotNow(
                "Arming denied: no offboard setpoints".into(),
            ));
        }
        if let Some(sensor) = failed_sensor {
            return Err(Refusal::NotNow(format!(
                "Arming denied: {sensor} failure injected"
            )));
        }
        self.armed = true;
        self.flown_since_arming = false;
        self.touchdown_time = None;
        text(events, MavSeverity::MAV_SEVERITY_INFO, "Armed");
        events.push(Event::StateChanged);
        Ok(true)
    }

    /// COMPONENT_ARM_DISARM with param1 = 0; `force` (param2 = 21196) disarms in the air.
    /// `Ok(true)` when it disarmed now.
    pub fn disarm(&mut self, force: bool, events: &mut Vec<Event>) -> Result<bool, Refusal> {
        if !self.armed {
            return Ok(false);
        }
        if !self.landed && !force {
            return Err(Refusal::Denied(
                "Disarming denied: not landed (force with param2 = 21196)".into(),
            ));
        }
        self.disarm_now("Disarmed", events);
        Ok(true)
    }

    /// Disarms at once, saying `why`.
    pub fn disarm_now(&mut self, why: &str, events: &mut Vec<Event>) {
        self.armed = false;
        text(events, MavSeverity::MAV_SEVERITY_INFO, why.to_string());
        events.push(Event::StateChanged);
    }

    /// NAV_TAKEOFF's preconditions and height (default MIS_TAKEOFF_ALT): the height to climb
    /// to, m above home, kept for TAKEOFF.
    pub fn takeoff(&mut self, altitude: Option<f64>, settings: &Settings) -> Result<f64, Refusal> {
        if !self.armed {
            return Err(Refusal::NotNow("Takeoff denied: arm first".into()));
        }
        let alt = altitude.unwrap_or(settings.navigation.takeoff_altitude);
        if !(alt.is_finite() && alt > 0.2 && alt <= 1000.0) {
            return Err(Refusal::Denied(format!(
                "Takeoff denied: altitude {alt:.1} m above home is not in (0.2, 1000]"
            )));
        }
        self.takeoff_altitude = alt;
        Ok(alt)
    }

    /// What the land detector found at a step ending at `now` (s): lift-off, touchdown, a hard
    /// impact (reported, and disarmed), and the disarm after landing (COM_DISARM_LAND) once the
    /// vehicle has flown and is `landing` (descending to land, as the navigator says). `true`
    /// when it disarmed.
    pub fn on_land(
        &mut self,
        change: Change,
        now: f64,
        landing: bool,
        settings: &Settings,
        events: &mut Vec<Event>,
    ) -> bool {
        let mut disarmed = false;
        match change {
            Change::LiftOff => {
                tracing::debug!("lift-off at t = {now:.3} s");
                self.landed = false;
            }
            Change::Touchdown => {
                self.landed = true;
                tracing::info!("landed at t = {now:.3} s");
            }
            Change::Impact { speed } => {
                self.landed = true;
                text(
                    events,
                    MavSeverity::MAV_SEVERITY_CRITICAL,
                    format!("Hard impact at {speed:.1} m/s"),
                );
                if self.armed {
                    self.disarm_now("Disarmed after impact", events);
                    disarmed = true;
                }
            }
            Change::None => {}
        }
        if !self.landed && self.armed {
            self.flown_since_arming = true;
        }
        if self.landed && self.armed && self.flown_since_arming && landing {
            let since = *self.touchdown_time.get_or_insert(now);
            if now - since >= settings.navigation.disarm_after_land {
                self.disarm_now("Landed: disarmed", events);
                disarmed = true;
            }
        }
        disarmed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::setpoint::RotorSetpoint;

    const NO_MISSION: ModeInputs = ModeInputs { has_mission: false };

    fn rotors() -> Setpoint {
        Setpoint::Rotors(RotorSetpoint {
            normalized: [0.5; 4],
        })
    }

    #[test]
    fn offboard_and_arming_in_offboard_need_live_setpoints() {
        let s = Settings::default();
        let mut c = Commander::default();
        let mut ev = Vec::new();
        let loss = s.navigation.offboard_loss_timeout;
        assert!(c
            .check_mode(FlightMode::Offboard, 0.0, NO_MISSION, &s)
            .is_err());
        c.accept_setpoint(rotors(), 1.0);
        assert!(c
            .check_mode(FlightMode::Offboard, 1.0, NO_MISSION, &s)
            .is_ok());
        assert!(c.switch(FlightMode::Offboard, &mut ev));
        assert!(
            !c.switch(FlightMode::Offboard, &mut ev),
            "the same mode: no change"
        );
        assert_eq!(ev, vec![Event::StateChanged]);
        assert!(matches!(
            c.arm(1.0 + loss, None, &s, &mut ev),
            Err(Refusal::NotNow(_))
        ));
        assert_eq!(c.arm(1.0, None, &s, &mut ev), Ok(true));
        assert!(c.armed());
    }

    #[test]
    fn a_failed_sensor_refuses_arming_and_flying_modes_need_flight() {
        let s = Settings::default();
        let mut c = Commander::default();
        let mut ev = Vec::new();
        let refused = c.arm(0.0, Some("gyro"), &s, &mut ev);
        assert!(matches!(refused, Err(Refusal::NotNow(t)) if t.contains("gyro")));
        assert!(ev.is_empty() && !c.armed());
        for m in [FlightMode::ReturnToLaunch, FlightMode::FollowTarget] {
            assert!(c.check_mode(m, 0.0, NO_MISSION, &s).is_err(), "{m}");
        }
        assert!(matches!(
            c.check_mode(FlightMode::Mission, 0.0, NO_MISSION, &s),
            Err(Refusal::Denied(_))
        ));
        let with = ModeInputs { has_mission: true };
        assert!(c.check_mode(FlightMode::Mission, 0.0, with, &s).is_ok());
        assert!(matches!(c.takeoff(None, &s), Err(Refusal::NotNow(_))));
    }

    #[test]
    fn the_land_detector_disarms_after_a_flight_and_an_impact_at_once() {
        let s = Settings::default();
        let mut c = Commander::default();
        let mut ev = Vec::new();
        c.arm(0.0, None, &s, &mut ev).unwrap();
        // Landed before any flight: stays armed.
        assert!(!c.on_land(Change::None, 5.0, true, &s, &mut ev));
        assert!(c.armed());
        assert!(c.disarm(false, &mut ev).is_ok_and(|now| now));
        c.arm(6.0, None, &s, &mut ev).unwrap();
        c.on_land(Change::LiftOff, 7.0, false, &s, &mut ev);
        assert!(c.flying());
        assert!(c.disarm(false, &mut ev).is_err(), "no disarm in the air");
        c.on_land(Change::Touchdown, 8.0, true, &s, &mut ev);
        assert!(c.armed(), "not yet: COM_DISARM_LAND");
        let later = 8.0 + s.navigation.disarm_after_land;
        assert!(c.on_land(Change::None, later, true, &s, &mut ev));
        assert!(!c.armed());
        c.arm(20.0, None, &s, &mut ev).unwrap();
        c.on_land(Change::LiftOff, 21.0, false, &s, &mut ev);
        ev.clear();
        assert!(c.on_land(Change::Impact { speed: 9.0 }, 22.0, false, &s, &mut ev));
        assert!(ev.iter().any(
            |e| matches!(e, Event::Text(MavSeverity::MAV_SEVERITY_CRITICAL, t) if t.contains("impact"))
        ));
    }

    #[test]
    fn takeoff_heights_outside_px4s_range_are_denied() {
        let s = Settings::default();
        let mut c = Commander::default();
        c.arm(0.0, None, &s, &mut Vec::new()).unwrap();
        assert_eq!(c.takeoff(None, &s), Ok(s.navigation.takeoff_altitude));
        for bad in [0.1, f64::NAN, 2000.0] {
            assert!(matches!(c.takeoff(Some(bad), &s), Err(Refusal::Denied(_))));
        }
        assert_eq!(c.takeoff(Some(7.0), &s), Ok(7.0));
        assert_eq!(c.takeoff_altitude(), 7.0);
    }
}
