//! The failsafes (PX4's failsafe): offboard setpoints lost (-> LOITER), the battery low,
//! critical and emergency (COM_LOW_BAT_ACT), the geofence (GF_ACTION). Each check takes what
//! it needs as arguments, says what it saw as a STATUSTEXT, and returns the [`Action`] for the
//! stack to take; it changes no mode itself.

use super::{text, Event};
use crate::battery::Charge;
use crate::geofence::Geofence;
use crate::params::Settings;
use mavlink::dialects::common::MavSeverity;
use nalgebra::Vector3;
use protocol::mode::FlightMode;

/// What a failsafe asks of the stack.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Enter this mode (RTL: return as RTL_TYPE says).
    Switch(FlightMode),
    /// Flight termination: disarm at once, saying why.
    Terminate(&'static str),
}

/// The failsafes' memory: what was already acted on.
#[derive(Debug, Clone, Default)]
pub struct Failsafe {
    /// The geofence enforced (the fence list, placed from home).
    geofence: Geofence,
    /// The breach acted on (cleared when the vehicle is back inside).
    fence_breached: bool,
    /// The worst battery level already reported.
    battery_reported: Option<Charge>,
}

impl Failsafe {
    /// The geofence enforced from now on.
    pub fn set_geofence(&mut self, g: Geofence) {
        self.geofence = g;
    }
    /// The geofence enforced.
    pub fn geofence(&self) -> &Geofence {
        &self.geofence
    }

    /// Offboard loss (also when disarmed, as PX4 does): in OFFBOARD with setpoints older than
    /// COM_OF_LOSS_T, LOITER.
    pub fn offboard_loss(
        &self,
        mode: FlightMode,
        setpoints_live: bool,
        settings: &Settings,
        events: &mut Vec<Event>,
    ) -> Option<Action> {
        if mode != FlightMode::Offboard || setpoints_live {
            return None;
        }
        text(
            events,
            MavSeverity::MAV_SEVERITY_WARNING,
            format!(
                "Offboard setpoints lost for {:.2} s: switching to LOITER",
                settings.navigation.offboard_loss_timeout
            ),
        );
        Some(Action::Switch(FlightMode::Loiter))
    }

    /// The geofence (PX4's GF_ACTION), flying only, for a vehicle at `position` (ENU, m): on
    /// entering a breach, a CRITICAL STATUSTEXT in PX4's words and the action, once; back
    /// inside, the next breach acts again.
    pub fn geofence_check(
        &mut self,
        flying: bool,
        position: &Vector3<f64>,
        settings: &Settings,
        events: &mut Vec<Event>,
    ) -> Option<Action> {
        let safety = settings.safety;
        let action = safety.geofence_action.round() as i64;
        if !flying || action == 0 {
            self.fence_breached = false;
            return None;
        }
        let Some(breach) = self
            .geofence
            .breach(position, safety.max_distance, safety.max_height)
        else {
            self.fence_breached = false;
            return None;
        };
        if self.fence_breached {
            return None;
        }
        self.fence_breached = true;
        text(events, MavSeverity::MAV_SEVERITY_CRITICAL, breach.text());
        match action {
            2 => Some(Action::Switch(FlightMode::Loiter)),
            3 => Some(Action::Switch(FlightMode::ReturnToLaunch)),
            4 => Some(Action::Terminate("Flight termination: geofence")),
            5 => Some(Action::Switch(FlightMode::Land)),
            _ => None,
        }
    }

    /// The battery at `charge` with `percent` remaining: a low one is reported, a critical one
    /// triggers COM_LOW_BAT_ACT once (as PX4 does: return or land), each level once.
    pub fn battery(
        &mut self,
        charge: Charge,
        percent: f64,
        flying: bool,
        mode: FlightMode,
        settings: &Settings,
        events: &mut Vec<Event>,
    ) -> Option<Action> {
        if charge <= self.battery_reported.unwrap_or(Charge::Ok) {
            return None;
        }
        self.battery_reported = Some(charge);
        if charge == Charge::Low {
            text(
                events,
                MavSeverity::MAV_SEVERITY_WARNING,
                format!("Low battery: {percent:.0}% remaining"),
            );
            return None;
        }
        let action = settings.low_battery_action.round() as i64;
        let emergency = charge == Charge::Emergency;
        // PX4's fromBatteryWarningActParam: 3 returns when critical and lands in an emergency.
        let (to, words) = match (action, emergency) {
            (1, _) | (3, false) => (FlightMode::ReturnToLaunch, "returning"),
            (2, _) | (3, true) => (FlightMode::Land, "landing"),
            _ => (mode, "land now"),
        };
        let level = if emergency { "Emergency" } else { "Critical" };
        text(
            events,
            MavSeverity::MAV_SEVERITY_CRITICAL,
            format!("{level} battery: {percent:.0}% remaining, {words}"),
        );
        (flying && to != mode).then_some(Action::Switch(to))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offboard_loss_asks_for_loiter_only_in_offboard_without_setpoints() {
        let s = Settings::default();
        let f = Failsafe::default();
        let mut ev = Vec::new();
        assert_eq!(
            f.offboard_loss(FlightMode::Offboard, true, &s, &mut ev),
            None
        );
        assert_eq!(
            f.offboard_loss(FlightMode::Loiter, false, &s, &mut ev),
            None
        );
        assert!(ev.is_empty());
        assert_eq!(
            f.offboard_loss(FlightMode::Offboard, false, &s, &mut ev),
            Some(Action::Switch(FlightMode::Loiter))
        );
        assert_eq!(ev.len(), 1);
    }

    #[test]
    fn a_breach_acts_once_until_back_inside_and_follows_gf_action() {
        let mut s = Settings::default();
        let mut f = Failsafe::default();
        f.set_geofence(Geofence::square(8.0));
        let mut ev = Vec::new();
        let out = Vector3::new(9.0, 0.0, 2.0);
        let inside = Vector3::new(1.0, 0.0, 2.0);
        assert_eq!(
            f.geofence_check(false, &out, &s, &mut ev),
            None,
            "not flying"
        );
        let hold = Some(Action::Switch(FlightMode::Loiter));
        assert_eq!(
            f.geofence_check(true, &out, &s, &mut ev),
            hold,
            "GF_ACTION 2"
        );
        assert_eq!(f.geofence_check(true, &out, &s, &mut ev), None, "once");
        assert_eq!(f.geofence_check(true, &inside, &s, &mut ev), None);
        assert_eq!(f.geofence_check(true, &out, &s, &mut ev), hold, "again");
        let texts = ev
            .iter()
            .filter(|e| matches!(e, Event::Text(_, t) if t.starts_with("Geofence")))
            .count();
        assert_eq!(texts, 2);
        for (action, want) in [
            (3.0, Some(Action::Switch(FlightMode::ReturnToLaunch))),
            (4.0, Some(Action::Terminate("Flight termination: geofence"))),
            (5.0, Some(Action::Switch(FlightMode::Land))),
            (0.0, None),
        ] {
            s.safety.geofence_action = action;
            let mut f = Failsafe::default();
            f.set_geofence(Geofence::square(8.0));
            assert_eq!(f.geofence_check(true, &out, &s, &mut ev), want, "{action}");
        }
    }

    #[test]
    fn each_battery_level_is_said_once_and_com_low_bat_act_3_returns_then_lands() {
        let s = Settings::default();
        let mut f = Failsafe::default();
        let mut ev = Vec::new();
        let loiter = FlightMode::Loiter;
        assert_eq!(f.battery(Charge::Ok, 90.0, true, loiter, &s, &mut ev), None);
        assert!(ev.is_empty());
        assert_eq!(
            f.battery(Charge::Low, 14.0, true, loiter, &s, &mut ev),
            None
        );
        assert_eq!(
            f.battery(Charge::Low, 13.0, true, loiter, &s, &mut ev),
            None
        );
        assert_eq!(ev.len(), 1, "low said once");
        let rtl = f.battery(Charge::Critical, 7.0, true, loiter, &s, &mut ev);
        assert_eq!(rtl, Some(Action::Switch(FlightMode::ReturnToLaunch)));
        let rtl_mode = FlightMode::ReturnToLaunch;
        let land = f.battery(Charge::Emergency, 4.0, true, rtl_mode, &s, &mut ev);
        assert_eq!(land, Some(Action::Switch(FlightMode::Land)));
        assert!(matches!(&ev[2], Event::Text(_, t) if t.starts_with("Emergency battery")));
        // On the ground it is said, and nothing is done.
        let mut f = Failsafe::default();
        assert_eq!(
            f.battery(Charge::Critical, 7.0, false, loiter, &s, &mut ev),
            None
        );
    }
}
