//! The failsafes: offboard setpoints lost (-> LOITER), the battery low, critical and emergency
//! (COM_LOW_BAT_ACT), the geofence (GF_ACTION), the ground (touchdown, landed disarm, hard
//! impact); and where a return goes (RTL_TYPE: home or a rally point).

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
        if self.failures.battery_empty {
            self.battery.empty(&settings);
        }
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
        let emergency = charge == Charge::Emergency;
        // PX4's fromBatteryWarningActParam: 3 returns when critical and lands in an emergency.
        let (mode, words) = match (action, emergency) {
            (1, _) | (3, false) => (FlightMode::ReturnToLaunch, "returning"),
            (2, _) | (3, true) => (FlightMode::Land, "landing"),
            _ => (self.mode, "land now"),
        };
        let level = if emergency { "Emergency" } else { "Critical" };
        self.text(
            MavSeverity::MAV_SEVERITY_CRITICAL,
            format!("{level} battery: {percent:.0}% remaining, {words}"),
        );
        if flying && mode != self.mode {
            if mode == FlightMode::ReturnToLaunch {
                self.rtl = self.new_return();
            }
            self.switch(mode);
        }
    }

    /// A return to launch as RTL_TYPE says: home, or the closest rally point.
    pub(super) fn new_return(&self) -> Rtl {
        let p = self.plant.state.position;
        let home = [0.0, 0.0];
        let candidates: &[[f64; 2]] = match self.settings.safety.rtl_type.round() as i64 {
            0 | 3 => &[&self.rally[..], &[home]].concat(),
            1 | 5 => &self.rally,
            _ => &[],
        };
        let away = |d: &&[f64; 2]| (p.x - d[0]).hypot(p.y - d[1]);
        let closest = candidates.iter().min_by(|a, b| away(a).total_cmp(&away(b)));
        Rtl::to(closest.copied().unwrap_or(home))
    }

    /// The geofence (PX4's GF_ACTION), flying only: on entering a breach, a CRITICAL
    /// STATUSTEXT in PX4's words and the action, once; back inside, the next breach acts again.
    pub(super) fn geofence_check(&mut self) {
        let safety = self.settings.safety;
        let action = safety.geofence_action.round() as i64;
        if !self.armed || self.landed || action == 0 {
            self.fence_breached = false;
            return;
        }
        let breach = self.geofence.breach(
            &self.plant.state.position,
            safety.max_distance,
            safety.max_height,
        );
        let Some(breach) = breach else {
            self.fence_breached = false;
            return;
        };
        if self.fence_breached {
            return;
        }
        self.fence_breached = true;
        self.text(MavSeverity::MAV_SEVERITY_CRITICAL, breach.text());
        match action {
            2 => self.switch(FlightMode::Loiter),
            3 => {
                self.rtl = self.new_return();
                self.switch(FlightMode::ReturnToLaunch);
            }
            4 => self.do_disarm("Flight termination: geofence"),
            5 => self.switch(FlightMode::Land),
            _ => {}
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geofence::{Geofence, Zone};
    use crate::params::Settings;
    use crate::vehicle::{Event, Refusal};
    use protocol::setpoint::{PositionSetpoint, Setpoint};

    fn run(v: &mut Vehicle, seconds: f64) {
        for _ in 0..(seconds * 1000.0).round() as usize {
            v.step(1e-3);
        }
    }

    fn hovering(settings: Settings) -> Vehicle {
        let mut v = Vehicle::new(settings);
        v.arm().unwrap();
        v.takeoff(None).unwrap();
        run(&mut v, 6.0);
        v
    }

    /// Flies east at 2 m/s in OFFBOARD (setpoints kept live) for `seconds`.
    fn fly_east(v: &mut Vehicle, seconds: f64) {
        let east = PositionSetpoint {
            position: [None, None, Some(2.5)],
            velocity: [Some(2.0), Some(0.0), None],
            acceleration: [None; 3],
            yaw: None,
            yaw_rate: None,
        };
        v.accept_setpoint(Setpoint::Position(east));
        v.set_mode(FlightMode::Offboard).unwrap();
        for _ in 0..(seconds * 10.0) as usize {
            if v.mode() == FlightMode::Offboard {
                v.accept_setpoint(Setpoint::Position(east));
            }
            run(v, 0.1);
        }
    }

    fn square(half: f64) -> Geofence {
        Geofence {
            zones: vec![Zone::Polygon {
                inclusion: true,
                points: vec![[-half, -half], [half, -half], [half, half], [-half, half]],
            }],
        }
    }

    #[test]
    fn a_breach_holds_by_default_with_px4s_words_once() {
        let mut v = hovering(Settings::default());
        v.geofence = square(8.0);
        v.events.clear();
        fly_east(&mut v, 8.0);
        assert_eq!(v.mode(), FlightMode::Loiter, "GF_ACTION 2: HOLD");
        let x = v.plant.state.position.x;
        assert!(
            (x - 8.0).abs() < 1.0,
            "holding where it crossed the fence: {x}"
        );
        let texts: Vec<_> = v
            .events
            .iter()
            .filter(|e| matches!(e, super::super::Event::Text(_, t) if t.starts_with("Geofence")))
            .collect();
        assert_eq!(texts.len(), 1, "{texts:?}");
    }

    #[test]
    fn gf_action_return_lands_at_the_closest_rally_point_and_none_ignores_the_fence() {
        let mut s = Settings::default();
        s.safety.geofence_action = 3.0;
        let mut v = hovering(s.clone());
        v.geofence = square(8.0);
        v.rally = vec![[12.0, 3.0], [-40.0, 0.0]];
        fly_east(&mut v, 8.0);
        assert_eq!(v.mode(), FlightMode::ReturnToLaunch);
        run(&mut v, 40.0);
        let p = v.plant.state.position;
        assert!(v.landed(), "landed");
        assert!(
            (p.x - 12.0).hypot(p.y - 3.0) < 1.0,
            "at the rally point closer than home: {p}"
        );

        s.safety.geofence_action = 0.0;
        let mut v = hovering(s);
        v.geofence = square(8.0);
        fly_east(&mut v, 8.0);
        assert_eq!(v.mode(), FlightMode::Offboard, "GF_ACTION 0: nothing");
        assert!(v.plant.state.position.x > 12.0);
    }

    fn injection(unit: f32, kind: f32, instance: f32) -> crate::failure::Injection {
        crate::failure::Injection::from_params([unit, kind, instance]).unwrap()
    }

    #[test]
    fn a_motor_off_stops_only_under_ca_failure_mode_as_px4() {
        // PX4 SITL: CA_FAILURE_MODE 0 (its default) acknowledges the failure and flies on.
        let mut v = hovering(Settings::default());
        v.inject_failure(injection(101.0, 1.0, 1.0)).unwrap();
        run(&mut v, 3.0);
        assert!((v.plant.state.position.z - 2.5).abs() < 0.2 && v.armed());
        // With the allocator acting on failures the motor stops: a quadrotor falls.
        v.settings.safety.motor_failure_mode = 1.0;
        run(&mut v, 0.01);
        assert_eq!(v.rotor_command()[0], 0.0);
        run(&mut v, 3.0);
        assert!(
            v.landed() || v.plant.state.position.z < 1.0,
            "{}",
            v.plant.state.position
        );
        // OK brings it back.
        v.inject_failure(injection(101.0, 0.0, 0.0)).unwrap();
        assert_eq!(v.failures.stopped_motors(1.0), 0);
    }

    #[test]
    fn an_empty_battery_lands_at_the_emergency_level_as_px4_sitl() {
        // COM_LOW_BAT_ACT 3 (SITL's default): emergency => land.
        let mut v = hovering(Settings::default());
        assert_eq!(v.settings.low_battery_action, 3.0);
        v.inject_failure(injection(100.0, 1.0, 0.0)).unwrap();
        run(&mut v, 0.1);
        assert_eq!(v.mode(), FlightMode::Land);
        assert!(v
            .drain_events()
            .iter()
            .any(|e| matches!(e, Event::Text(_, t) if t.starts_with("Emergency battery"))));
    }

    #[test]
    fn failure_injection_is_denied_when_disabled_and_a_failed_sensor_blocks_arming() {
        let mut settings = Settings::default();
        settings.safety.failure_injection = 0.0;
        let mut v = Vehicle::new(settings);
        assert!(matches!(
            v.inject_failure(injection(4.0, 1.0, 0.0)),
            Err(Some(Refusal::Denied(_)))
        ));
        assert_eq!(v.failures, crate::failure::Failures::default());
        v.settings.safety.failure_injection = 1.0;
        assert_eq!(v.inject_failure(injection(3.0, 4.0, 0.0)), Err(None));
        v.inject_failure(injection(0.0, 2.0, 0.0)).unwrap();
        assert!(matches!(v.arm(), Err(Refusal::NotNow(t)) if t.contains("gyro")));
        v.inject_failure(injection(0.0, 0.0, 0.0)).unwrap();
        v.arm().unwrap();
    }
}
