//! The failsafes: offboard setpoints lost (-> LOITER), the battery low and critical
//! (COM_LOW_BAT_ACT), the ground (touchdown, landed disarm, hard impact).

use super::Vehicle;
use crate::battery::{rotor_power, Charge};
use crate::mission::runner::Rtl;
use crate::plant::Contact;
use mavlink::dialects::common::MavSeverity;
use protocol::mode::FlightMode;

impl Vehicle {
    /// Offboard loss failsafe (also when disarmed, as PX4 does): setpoints older than
    /// COM_OF_LOSS_T leave OFFBOARD for LOITER.
    pub(super) fn offboard_loss(&mut self) {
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
    }

    /// The rotors' power drains the battery; a low one is reported, a critical one triggers the
    /// COM_LOW_BAT_ACT failsafe once (as PX4 does: return or land).
    pub(super) fn drain_battery(&mut self, dt: f64) {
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

    pub(super) fn on_contact(&mut self, contact: Contact) {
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
