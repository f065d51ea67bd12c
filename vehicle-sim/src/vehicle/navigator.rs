//! The navigator (PX4's split): the position target of each autonomous mode (LOITER,
//! TAKEOFF, LAND, MISSION, RTL), the mission in force and its progress as events.

use super::orbit::{Orbit, RADIUS_MIN, YAW_UNCHANGED};
use super::{Event, Refusal, Vehicle};
use crate::autopilot::PositionTarget;
use crate::mission::runner::{Progress, Runner, Situation, Target};
use crate::mission::Mission;
use mavlink::dialects::common::MavSeverity;
use protocol::mode::FlightMode;
use protocol::setpoint::PositionSetpoint;

/// Where DO_REPOSITION sends the vehicle (PX4's reposition triplet, in the local frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reposition {
    /// East and north of home, m (`None`: where the vehicle holds).
    pub east_north: Option<[f64; 2]>,
    /// Height above home, m (`None`: the height it holds).
    pub up: Option<f64>,
    /// Heading, rad ENU (`None`: the heading it holds).
    pub yaw: Option<f64>,
    /// Horizontal speed, m/s (`None`: MPC_XY_CRUISE).
    pub speed: Option<f64>,
}

/// DO_ORBIT's parameters, in the local frame; `None` keeps what is in force (or PX4's default:
/// radius 1 m, 1 m/s clockwise, around where the vehicle is, at its height).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OrbitRequest {
    /// m, signed: positive clockwise seen from above (MAVLink's sign).
    pub radius: Option<f64>,
    /// Tangential speed, m/s (its sign is the radius's).
    pub velocity: Option<f64>,
    /// ORBIT_YAW_BEHAVIOUR (5: unchanged).
    pub yaw_behaviour: Option<u8>,
    /// (east, north), m from home.
    pub center: Option<[f64; 2]>,
    /// Height above home, m.
    pub up: Option<f64>,
}

impl Vehicle {
    /// DO_ORBIT (PX4's orbit flight task): flying only; an orbit already in force keeps what
    /// is not given. Too fast for the radius is slowed to `sqrt(2 r)` m/s, as PX4 does.
    pub fn orbit(&mut self, r: OrbitRequest) -> Result<(), Refusal> {
        if !self.armed || self.landed {
            return Err(Refusal::NotNow("Orbit denied: not flying".into()));
        }
        let p = self.plant.state.position;
        let yaw = self.plant.state.euler().z;
        let mut o = match (self.mode, self.orbit) {
            (FlightMode::Orbit, Some(o)) => o,
            _ => Orbit::around(&p, yaw, 0),
        };
        // PX4's orbit task: the radius's sign is the direction, and the velocity multiplies it
        // as sent (a negative velocity turns the other way).
        let (mut clockwise, mut speed) = (o.velocity > 0.0, o.velocity.abs());
        if let Some(radius) = r.radius {
            if !(RADIUS_MIN..=1000.0).contains(&radius.abs()) {
                return Err(Refusal::Denied("Orbit radius limit exceeded".into()));
            }
            o.radius = radius.abs();
            clockwise = radius > 0.0;
        }
        if let Some(v) = r.velocity {
            speed = v;
        }
        let signed = if clockwise { speed } else { -speed };
        o.velocity = Orbit::sanitized_velocity(signed, o.radius, self.position.gains.xy_vel_max);
        match r.yaw_behaviour {
            Some(b) if b < YAW_UNCHANGED => (o.yaw_behaviour, o.initial_yaw) = (b, yaw),
            _ => {}
        }
        if let Some(c) = r.center {
            o.center = c;
        }
        if let Some(up) = r.up {
            o.up = up;
        }
        self.orbit = Some(o);
        self.switch(FlightMode::Orbit);
        Ok(())
    }

    /// MANUAL_CONTROL's sticks (flown in POSCTL).
    pub fn manual_control(&mut self, sticks: super::manual::Sticks) {
        self.sticks = Some((sticks, self.time()));
    }

    /// POSCTL: the horizontal sticks as PX4's acceleration-based position mode flies them
    /// (`manual::StickAcceleration`), the position locked where the vehicle comes to rest; the
    /// throttle and yaw sticks as rates, their axes held while centred. Sticks silent for
    /// `STICKS_LOST_AFTER` are centred.
    fn stick_target(&mut self) -> PositionTarget {
        let now = self.time();
        let centred = super::manual::Sticks {
            x: 0.0,
            y: 0.0,
            z: 0.5,
            r: 0.0,
        };
        let s = self
            .sticks
            .filter(|(_, at)| now - at < super::manual::STICKS_LOST_AFTER)
            .map_or(centred, |(s, _)| s);
        let st = &self.plant.state;
        let (yaw, velocity) = (st.euler().z, [st.velocity.x, st.velocity.y]);
        let g = self.position.gains;
        let (v, a) = self
            .stick_acceleration
            .update(&s, yaw, velocity, now, g.tilt_max);
        let moving = self.stick_acceleration.moving();
        // Each axis is held where it was when its stick last moved it: the horizontal position
        // where the vehicle comes to rest, the height where the throttle centred, the heading
        // where the yaw stick did.
        let p = st.position;
        if moving {
            (self.hold.x, self.hold.y) = (p.x, p.y);
        }
        if s.climbing() {
            self.hold.z = p.z;
        }
        if s.turning() {
            self.hold_yaw = yaw;
        }
        self.hold_speed = None;
        let mut t = s.target(yaw, self.hold_target(), g.z_vel_max_up, g.z_vel_max_down);
        if moving {
            t.position[0] = None;
            t.position[1] = None;
            t.velocity[0] = Some(v[0]);
            t.velocity[1] = Some(v[1]);
            t.acceleration[0] = Some(a[0]);
            t.acceleration[1] = Some(a[1]);
        }
        t
    }

    /// A FOLLOW_TARGET report of the target (ENU, from home), heard in any mode as PX4 hears
    /// it.
    pub fn follow_target(&mut self, r: super::follow::Report) {
        let (now, s) = (self.time(), self.settings.follow);
        self.follow.observe(r, now, &s);
    }

    /// ORBIT selected as a mode: PX4's default orbit around where the vehicle is.
    pub(super) fn start_orbit(&mut self) -> Result<(), Refusal> {
        if self.mode == FlightMode::Orbit {
            return Ok(());
        }
        self.orbit(OrbitRequest::default())
    }

    /// DO_REPOSITION, as PX4's commander and navigator split it: the commander switches to
    /// LOITER (HOLD); the navigator takes the point only when armed (a disarmed vehicle would
    /// fly it at the next arming, which PX4 rules out). Already holding, the axes not given
    /// keep the point held; from another mode they keep where the vehicle is.
    pub fn reposition(&mut self, r: Reposition) -> Result<(), Refusal> {
        let held = (self.mode == FlightMode::Loiter).then_some((self.hold, self.hold_yaw));
        self.set_mode(FlightMode::Loiter)?;
        if !self.armed {
            return Ok(());
        }
        if let Some((hold, yaw)) = held {
            (self.hold, self.hold_yaw) = (hold, yaw);
        }
        if let Some([e, n]) = r.east_north {
            (self.hold.x, self.hold.y) = (e, n);
        }
        if let Some(up) = r.up {
            self.hold.z = up;
        }
        if let Some(yaw) = r.yaw {
            self.hold_yaw = yaw;
        }
        self.hold_speed = Some(r.speed.unwrap_or(self.settings.navigation.cruise_speed));
        Ok(())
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
    pub(super) fn landing(&self) -> bool {
        match self.mode {
            FlightMode::Land => true,
            FlightMode::Mission => self.runner.landing(),
            FlightMode::ReturnToLaunch => self.rtl.landing(),
            _ => false,
        }
    }

    pub(super) fn hold_target(&self) -> PositionTarget {
        PositionTarget {
            position: [Some(self.hold.x), Some(self.hold.y), Some(self.hold.z)],
            velocity: [None; 3],
            acceleration: [None; 3],
            yaw: self.hold_yaw,
            yaw_rate: None,
            climb_rate_max: None,
            xy_speed_max: self.hold_speed,
        }
    }

    pub(super) fn position_target(&self, s: &PositionSetpoint) -> PositionTarget {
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

    /// The position target of the autonomous modes (`None`: idle on the ground).
    pub(super) fn navigation_target(&mut self) -> Option<PositionTarget> {
        let z = self.plant.state.position.z;
        match self.mode {
            FlightMode::Loiter => (!self.landed).then(|| self.hold_target()),
            FlightMode::Position => (!self.landed).then(|| self.stick_target()),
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
            FlightMode::Orbit => match self.orbit {
                Some(o) if !self.landed => Some(o.target(&self.plant.state.position)),
                _ => (!self.landed).then(|| self.hold_target()),
            },
            FlightMode::FollowTarget if self.landed => None,
            FlightMode::FollowTarget => {
                let s = self.settings.follow;
                let (p, now) = (self.plant.state.position, self.time());
                let yaw = self.plant.state.euler().z;
                let was_following = self.follow.following();
                match self.follow.target(&s, &p, yaw, now) {
                    Some(t) => Some(t),
                    // A lost target: hold where the vehicle is (PX4 holds position).
                    None => {
                        if was_following {
                            self.text(MavSeverity::MAV_SEVERITY_WARNING, "Follow target lost");
                            self.capture_hold();
                        }
                        Some(self.hold_target())
                    }
                }
            }
            FlightMode::Offboard => None,
        }
    }

    /// The position target of a mission or return to launch (`None`: idle on the ground), and
    /// the mission's progress as events.
    pub(super) fn guidance(&mut self) -> Option<PositionTarget> {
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

    pub(super) fn report_progress(&mut self) {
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

    pub(super) fn position_target_of(&self, target: Target) -> PositionTarget {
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Settings;

    fn run(v: &mut Vehicle, seconds: f64) {
        for _ in 0..(seconds * 1000.0).round() as usize {
            v.step(1e-3);
        }
    }

    fn hovering() -> Vehicle {
        let mut v = Vehicle::new(Settings::default());
        v.arm().unwrap();
        v.takeoff(None).unwrap();
        run(&mut v, 6.0);
        assert_eq!(v.mode(), FlightMode::Loiter);
        v
    }

    #[test]
    fn reposition_flies_to_the_point_at_most_at_its_speed_and_turns_to_the_heading() {
        let mut v = hovering();
        v.reposition(Reposition {
            east_north: Some([-6.0, 8.0]),
            up: Some(5.0),
            yaw: Some(std::f64::consts::FRAC_PI_2),
            speed: Some(2.0),
        })
        .unwrap();
        let mut fastest: f64 = 0.0;
        for _ in 0..15 {
            run(&mut v, 1.0);
            fastest = fastest.max(v.plant.state.velocity.xy().norm());
        }
        let p = v.plant.state.position;
        assert!(
            (p - nalgebra::Vector3::new(-6.0, 8.0, 5.0)).norm() < 0.1,
            "{p}"
        );
        // The speed limit is on the velocity setpoint; the velocity loop overshoots it by ~10 %.
        assert!(
            fastest > 1.8 && fastest < 2.3,
            "2 m/s (sampled each second): {fastest}"
        );
        let yaw = v.plant.state.euler().z;
        assert!(
            (yaw - std::f64::consts::FRAC_PI_2).abs() < 0.02,
            "facing north: {yaw}"
        );

        // HOLD selected again (MAVSDK does before each goto) keeps the point.
        v.set_mode(FlightMode::Loiter).unwrap();
        run(&mut v, 1.0);
        assert!((v.plant.state.position - p).norm() < 0.05);
        // Only an altitude: the point held stays, the height changes.
        let only_up = Reposition {
            east_north: None,
            up: Some(3.0),
            yaw: None,
            speed: None,
        };
        v.reposition(only_up).unwrap();
        run(&mut v, 8.0);
        let q = v.plant.state.position;
        assert!(
            (q - nalgebra::Vector3::new(-6.0, 8.0, 3.0)).norm() < 0.1,
            "{q}"
        );
    }

    #[test]
    fn a_disarmed_vehicle_enters_hold_and_keeps_no_reposition_point() {
        let mut v = Vehicle::new(Settings::default());
        v.set_mode(FlightMode::Land).unwrap();
        let r = Reposition {
            east_north: Some([50.0, 50.0]),
            up: Some(10.0),
            yaw: None,
            speed: None,
        };
        v.reposition(r).unwrap();
        assert_eq!(v.mode(), FlightMode::Loiter);
        v.arm().unwrap();
        run(&mut v, 3.0);
        let p = v.plant.state.position;
        assert!(
            p.norm() < 0.01,
            "armed in HOLD on the ground, it stays: {p}"
        );
    }

    #[test]
    fn orbit_circles_the_centre_clockwise_at_its_radius_and_speed_facing_it() {
        let mut v = hovering();
        let none = OrbitRequest {
            radius: None,
            velocity: None,
            yaw_behaviour: None,
            center: None,
            up: None,
        };
        assert!(
            Vehicle::new(Settings::default()).orbit(none).is_err(),
            "not flying"
        );
        let r = OrbitRequest {
            radius: Some(5.0),
            velocity: Some(2.0),
            yaw_behaviour: Some(0),
            center: Some([3.0, 0.0]),
            up: Some(4.0),
        };
        v.orbit(r).unwrap();
        assert_eq!(v.mode(), FlightMode::Orbit);
        run(&mut v, 20.0);
        let mut angle_before = None;
        for _ in 0..20 {
            run(&mut v, 0.25);
            let s = v.plant.state;
            let (dx, dy) = (s.position.x - 3.0, s.position.y);
            let d = dx.hypot(dy);
            assert!((d - 5.0).abs() < 0.3, "on the circle: {d}");
            assert!(
                (s.position.z - 4.0).abs() < 0.1,
                "at its height: {}",
                s.position.z
            );
            let speed = s.velocity.xy().norm();
            assert!((speed - 2.0).abs() < 0.3, "at its speed: {speed}");
            let facing = (-dy).atan2(-dx);
            let yaw_error = protocol::frames::wrap_pi(s.euler().z - facing);
            assert!(yaw_error.abs() < 0.15, "facing the centre: {yaw_error}");
            let angle = dy.atan2(dx);
            if let Some(before) = angle_before {
                assert!(
                    protocol::frames::wrap_pi(angle - before) < 0.0,
                    "clockwise from above"
                );
            }
            angle_before = Some(angle);
        }
        // Radius out of PX4's range: refused, the orbit stays.
        let far = OrbitRequest {
            radius: Some(2000.0),
            ..r
        };
        assert!(v.orbit(far).is_err());
        assert_eq!(v.orbit.unwrap().radius, 5.0);
    }

    #[test]
    fn follow_target_keeps_behind_a_walking_target_at_its_distance_and_height() {
        use crate::vehicle::follow::Report;
        let mut v = hovering();
        assert!(matches!(
            Vehicle::new(Settings::default()).set_mode(FlightMode::FollowTarget),
            Err(Refusal::NotNow(_))
        ));
        v.set_mode(FlightMode::FollowTarget).unwrap();
        // Walking north at 1.5 m/s from 10 m north of home, reported at 1 Hz.
        let mut t = v.time();
        let start = t;
        while t - start < 40.0 {
            let north = 10.0 + 1.5 * (t - start);
            v.follow_target(Report {
                position: nalgebra::Vector3::new(0.0, north, 0.0),
                velocity: nalgebra::Vector3::new(0.0, 1.5, 0.0),
            });
            run(&mut v, 1.0);
            t = v.time();
        }
        let target_north = 10.0 + 1.5 * (t - start);
        let p = v.plant.state.position;
        assert!(
            (target_north - p.y - 8.0).abs() < 0.5,
            "8 m behind: {p} vs {target_north}"
        );
        assert!(p.x.abs() < 0.5 && (p.z - 8.0).abs() < 0.3, "{p}");
        let yaw = v.plant.state.euler().z;
        assert!(
            (yaw - std::f64::consts::FRAC_PI_2).abs() < 0.1,
            "facing it (north): {yaw}"
        );
        // Reports stop: after 3 s the target is lost and the vehicle holds.
        run(&mut v, 5.0);
        let held = v.plant.state.position;
        run(&mut v, 3.0);
        assert!((v.plant.state.position - held).norm() < 0.3);
        assert_eq!(v.mode(), FlightMode::FollowTarget);
    }

    #[test]
    fn posctl_flies_the_sticks_and_holds_where_they_centre() {
        use crate::vehicle::manual::Sticks;
        let mut v = hovering();
        v.set_mode(FlightMode::Position).unwrap();
        let yaw = v.plant.state.euler().z;
        let start = v.plant.state.position;
        let centred = Sticks {
            x: 0.0,
            y: 0.0,
            z: 0.5,
            r: 0.0,
        };
        let sticks = |v: &mut Vehicle, s: Sticks, seconds: f64| {
            for _ in 0..(seconds * 20.0) as usize {
                v.manual_control(s);
                run(v, 0.05);
            }
        };
        // Half forward for 4 s: along the heading towards 2.3 m/s (the deadzone out, (0.5 -
        // 0.1) / 0.9 = 0.444, then the expo: 0.4 x 0.444 + 0.6 x 0.444^3 = 0.230 of 10 m/s),
        // built as an acceleration against the drag (time constant 1.7 s): 2.1 m/s at 4 s.
        sticks(&mut v, Sticks { x: 0.5, ..centred }, 4.0);
        let moved = v.plant.state.position - start;
        let along = moved.x * yaw.cos() + moved.y * yaw.sin();
        let speed = v.plant.state.velocity.xy().norm();
        assert!(
            along > 5.0 && (speed - 2.30).abs() < 0.3,
            "{moved} at {speed} m/s"
        );
        assert!((moved.z).abs() < 0.3, "the height held: {moved}");
        // Centred: it stops and holds.
        sticks(&mut v, centred, 4.0);
        let stopped = v.plant.state.position;
        sticks(&mut v, centred, 2.0);
        assert!((v.plant.state.position - stopped).norm() < 0.2);
        // Full throttle climbs at MPC_Z_VEL_MAX_UP; sticks lost (none for 0.5 s): hold.
        sticks(&mut v, Sticks { z: 1.0, ..centred }, 3.0);
        assert!((v.plant.state.velocity.z - v.position.gains.z_vel_max_up).abs() < 0.3);
        run(&mut v, 4.0);
        assert!(
            v.plant.state.velocity.norm() < 0.2,
            "{}",
            v.plant.state.velocity
        );
    }
}
