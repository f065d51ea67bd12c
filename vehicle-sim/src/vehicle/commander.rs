//! The commander (PX4's split): arming and disarming, mode changes and their preconditions,
//! TAKEOFF, the offboard setpoint in force. Refusals come back as [`Refusal`] for the
//! COMMAND_ACK and a STATUSTEXT.

use super::{Event, Refusal, Vehicle};
use crate::mission::runner::Runner;
use mavlink::dialects::common::MavSeverity;
use nalgebra::Vector4;
use protocol::mode::FlightMode;
use protocol::setpoint::Setpoint;

impl Vehicle {
    pub(super) fn setpoints_live(&self) -> bool {
        self.setpoint.is_some()
            && self.time() - self.setpoint_time < self.settings.navigation.offboard_loss_timeout
    }

    pub(super) fn capture_hold(&mut self) {
        self.hold = self.plant.state.position;
        self.hold_yaw = self.plant.state.euler().z;
        self.hold_speed = None;
    }

    /// Enters `mode`. Selecting the mode already in force changes nothing, as in PX4: HOLD
    /// selected again keeps the point it holds (MAVSDK's `goto_location` selects HOLD before
    /// each DO_REPOSITION).
    pub(super) fn switch(&mut self, mode: FlightMode) {
        if mode == self.mode {
            return;
        }
        tracing::info!("mode {} -> {}", self.mode, mode);
        self.mode = mode;
        self.events.push(Event::StateChanged);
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
        if let Some(sensor) = self.failures.failed_sensor() {
            return Err(Refusal::NotNow(format!(
                "Arming denied: {sensor} failure injected"
            )));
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

    pub(super) fn do_disarm(&mut self, why: &str) {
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
            FlightMode::Orbit => return self.start_orbit(),
            FlightMode::FollowTarget if !self.armed || self.landed => {
                return Err(Refusal::NotNow("Follow target denied: not flying".into()))
            }
            FlightMode::FollowTarget => {
                self.follow.restart();
                self.capture_hold();
            }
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
            FlightMode::ReturnToLaunch => self.rtl = self.new_return(),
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
}
