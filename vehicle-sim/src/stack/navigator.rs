//! The navigator (PX4's navigator and flight tasks): the position target of each autonomous
//! mode (LOITER, POSCTL, TAKEOFF, LAND, MISSION, RTL, ORBIT, FOLLOW_TARGET), the point held,
//! the mission in force and its progress as events, where a return goes. It reads the
//! estimate, the mode and the land detector as arguments; a mode change it wants (a takeoff
//! or a mission complete) comes back as a [`Transition`] for the stack to make.

use super::follow::{Follow, Report};
use super::manual::{StickAcceleration, Sticks, STICKS_LOST_AFTER};
use super::orbit::{radius_allowed, Orbit, YAW_UNCHANGED};
use super::{text, Event, Inputs, Refusal};
use crate::autopilot::PositionTarget;
use crate::mission::runner::{Progress, Rtl, Runner, Situation, Target};
use crate::mission::Mission;
use crate::params::Settings;
use mavlink::dialects::common::MavSeverity;
use nalgebra::Vector3;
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

/// A mode change the navigator asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// The mode to enter.
    pub to: FlightMode,
    /// The height to hold once there, m above home (`None`: where the vehicle is).
    pub hold_height: Option<f64>,
}

/// The point held (LOITER, POSCTL's centred axes, a free offboard axis), ENU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hold {
    /// m, from home.
    pub position: Vector3<f64>,
    /// rad ENU.
    pub yaw: f64,
    /// Horizontal speed limit, m/s (`None`: the position loop's own; DO_REPOSITION sets
    /// MPC_XY_CRUISE or its speed).
    pub speed: Option<f64>,
}

/// The navigator's state.
#[derive(Debug, Clone)]
pub struct Navigator {
    hold: Hold,
    /// The orbit in force in ORBIT.
    orbit: Option<Orbit>,
    /// The target followed in FOLLOW_TARGET (reports heard in any mode).
    follow: Follow,
    /// The last MANUAL_CONTROL sticks and when they came (s).
    sticks: Option<(Sticks, f64)>,
    /// POSCTL's horizontal stick (PX4's acceleration-based mode).
    stick_acceleration: StickAcceleration,
    mission: Mission,
    runner: Runner,
    rtl: Rtl,
    progress: Vec<Progress>,
    /// Rally points, (east, north) m from home: where a return may land (RTL_TYPE).
    rally: Vec<[f64; 2]>,
}

impl Navigator {
    /// No mission, holding the origin.
    pub fn new(settings: &Settings) -> Self {
        Self {
            hold: Hold {
                position: Vector3::zeros(),
                yaw: 0.0,
                speed: None,
            },
            orbit: None,
            follow: Follow::default(),
            sticks: None,
            stick_acceleration: StickAcceleration::default(),
            mission: Mission::default(),
            runner: Runner::new(settings.navigation.cruise_speed),
            rtl: Rtl::default(),
            progress: Vec::new(),
            rally: Vec::new(),
        }
    }

    /// The point held.
    pub fn hold(&self) -> Hold {
        self.hold
    }
    /// The orbit last flown or in force.
    pub fn orbit_in_force(&self) -> Option<&Orbit> {
        self.orbit.as_ref()
    }
    /// The mission.
    pub fn mission(&self) -> &Mission {
        &self.mission
    }
    /// The current mission item, and whether the mission is complete.
    pub fn mission_progress(&self) -> (usize, bool) {
        (self.runner.current, self.runner.is_complete())
    }
    /// Sets the rally points, (east, north) m from home.
    pub fn set_rally(&mut self, rally: Vec<[f64; 2]>) {
        self.rally = rally;
    }

    /// Holds where the vehicle is (its estimate), at its heading.
    pub fn capture_hold(&mut self, inp: &Inputs) {
        self.hold = Hold {
            position: inp.state.position,
            yaw: inp.state.euler().z,
            speed: None,
        };
    }

    /// Holds at `up` m above home (TAKEOFF done: its own height, not where the climb was).
    pub fn hold_height(&mut self, up: f64) {
        self.hold.position.z = up;
    }

    /// The stack entered `mode`: the hovering modes hold where the vehicle is.
    pub fn entered(&mut self, mode: FlightMode, inp: &Inputs) {
        if matches!(
            mode,
            FlightMode::Loiter | FlightMode::Position | FlightMode::Land | FlightMode::Takeoff
        ) {
            self.capture_hold(inp);
        }
    }

    /// FOLLOW_TARGET entered: the target's angle is taken again, and the vehicle holds until
    /// it has one.
    pub fn start_following(&mut self, inp: &Inputs) {
        self.follow.restart();
        self.capture_hold(inp);
    }

    /// MISSION entered: a finished mission flies again from the start (MISSION_CURRENT).
    pub fn start_mission(&mut self, settings: &Settings, events: &mut Vec<Event>) {
        if self.runner.is_complete() {
            self.runner = Runner::new(settings.navigation.cruise_speed);
            events.push(Event::MissionCurrent);
        }
    }

    /// RTL entered: where the return goes, as RTL_TYPE says (home, or the closest rally
    /// point), from where the vehicle is.
    pub fn start_return(&mut self, inp: &Inputs) {
        let p = inp.state.position;
        let home = [0.0, 0.0];
        let candidates: &[[f64; 2]] = match inp.settings.safety.rtl_type.round() as i64 {
            0 | 3 => &[&self.rally[..], &[home]].concat(),
            1 | 5 => &self.rally,
            _ => &[],
        };
        let away = |d: &&[f64; 2]| (p.x - d[0]).hypot(p.y - d[1]);
        let closest = candidates.iter().min_by(|a, b| away(a).total_cmp(&away(b)));
        self.rtl = Rtl::to(closest.copied().unwrap_or(home));
    }

    /// DO_ORBIT (PX4's orbit flight task): flying only; an orbit already in force keeps what is
    /// not given. Too fast for the radius is slowed to `sqrt(2 r)` m/s, as PX4 does. On `Ok`
    /// the stack enters ORBIT.
    pub fn orbit(&mut self, r: OrbitRequest, inp: &Inputs) -> Result<(), Refusal> {
        if !inp.armed || inp.landed {
            return Err(Refusal::NotNow("Orbit denied: not flying".into()));
        }
        let p = inp.state.position;
        let yaw = inp.state.euler().z;
        let mut o = match (inp.mode, self.orbit) {
            (FlightMode::Orbit, Some(o)) => o,
            _ => Orbit::around(&p, yaw, 0),
        };
        // PX4's orbit task: the radius's sign is the direction, and the velocity multiplies it
        // as sent (a negative velocity turns the other way).
        let (mut clockwise, mut speed) = (o.velocity > 0.0, o.velocity.abs());
        if let Some(radius) = r.radius {
            if !radius_allowed(radius) {
                return Err(Refusal::Denied("Orbit radius limit exceeded".into()));
            }
            o.radius = radius.abs();
            clockwise = radius > 0.0;
        }
        if let Some(v) = r.velocity {
            speed = v;
        }
        let signed = if clockwise { speed } else { -speed };
        let speed_max = inp.settings.position.xy_vel_max;
        o.velocity = Orbit::sanitized_velocity(signed, o.radius, speed_max);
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
        Ok(())
    }

    /// MANUAL_CONTROL's sticks at `now` (s), flown in POSCTL.
    pub fn manual_control(&mut self, sticks: Sticks, now: f64) {
        self.sticks = Some((sticks, now));
    }

    /// A FOLLOW_TARGET report of the target (ENU, from home) at `now` (s), heard in any mode as
    /// PX4 hears it.
    pub fn follow_target(&mut self, r: Report, now: f64, settings: &Settings) {
        self.follow.observe(r, now, &settings.follow);
    }

    /// DO_REPOSITION's point, once the stack is in LOITER and armed: `held` is the point held
    /// before, when it was already holding (its axes not given stay); from another mode they
    /// keep where the vehicle is.
    pub fn reposition(&mut self, r: Reposition, held: Option<Hold>, settings: &Settings) {
        if let Some(h) = held {
            (self.hold.position, self.hold.yaw) = (h.position, h.yaw);
        }
        if let Some([e, n]) = r.east_north {
            (self.hold.position.x, self.hold.position.y) = (e, n);
        }
        if let Some(up) = r.up {
            self.hold.position.z = up;
        }
        if let Some(yaw) = r.yaw {
            self.hold.yaw = yaw;
        }
        self.hold.speed = Some(r.speed.unwrap_or(settings.navigation.cruise_speed));
    }

    /// Replaces the mission (an upload, or MISSION_CLEAR_ALL with an empty one), from its first
    /// item; MISSION_CURRENT follows. A mission being flown is left for LOITER (the
    /// [`Transition`]).
    pub fn set_mission(
        &mut self,
        mission: Mission,
        mode: FlightMode,
        settings: &Settings,
        events: &mut Vec<Event>,
    ) -> Option<Transition> {
        self.mission = mission;
        self.runner = Runner::new(settings.navigation.cruise_speed);
        let leave = mode == FlightMode::Mission;
        if leave {
            text(
                events,
                MavSeverity::MAV_SEVERITY_INFO,
                "Mission changed: holding",
            );
        }
        leave.then_some(Transition {
            to: FlightMode::Loiter,
            hold_height: None,
        })
    }

    /// MISSION_SET_CURRENT: fly item `seq` next.
    pub fn set_mission_current(
        &mut self,
        seq: usize,
        events: &mut Vec<Event>,
    ) -> Result<(), Refusal> {
        if seq >= self.mission.len() {
            return Err(Refusal::Denied(format!(
                "Mission item {seq} does not exist ({} items)",
                self.mission.len()
            )));
        }
        self.runner.set_current(seq);
        events.push(Event::MissionCurrent);
        Ok(())
    }

    /// Descending to land: in LAND, or in the landing part of a mission or return to launch.
    pub fn landing(&self, mode: FlightMode) -> bool {
        match mode {
            FlightMode::Land => true,
            FlightMode::Mission => self.runner.landing(),
            FlightMode::ReturnToLaunch => self.rtl.landing(),
            _ => false,
        }
    }

    fn hold_target(&self) -> PositionTarget {
        let p = self.hold.position;
        PositionTarget {
            position: [Some(p.x), Some(p.y), Some(p.z)],
            velocity: [None; 3],
            acceleration: [None; 3],
            yaw: self.hold.yaw,
            yaw_rate: None,
            climb_rate_max: None,
            xy_speed_max: self.hold.speed,
        }
    }

    /// An OFFBOARD position setpoint as the position loop flies it: a free axis holds where
    /// the vehicle was when the setpoint stream began, a free heading the one held.
    pub fn offboard_target(&self, s: &PositionSetpoint) -> PositionTarget {
        let mut position = s.position;
        for i in 0..3 {
            if position[i].is_none() && s.velocity[i].is_none() {
                position[i] = Some(self.hold.position[i]);
            }
        }
        PositionTarget {
            position,
            velocity: s.velocity,
            acceleration: s.acceleration,
            yaw: s.yaw.unwrap_or(self.hold.yaw),
            yaw_rate: s.yaw_rate,
            climb_rate_max: None,
            xy_speed_max: None,
        }
    }

    /// The position target of the autonomous mode `inp.mode` (`None`: idle on the ground), and
    /// the mode change it asks for. `takeoff_altitude` is TAKEOFF's height, m above home.
    pub fn target(
        &mut self,
        inp: &Inputs,
        takeoff_altitude: f64,
        events: &mut Vec<Event>,
    ) -> (Option<PositionTarget>, Option<Transition>) {
        let landed = inp.landed;
        let nav = inp.settings.navigation;
        let target = match inp.mode {
            FlightMode::Loiter => (!landed).then(|| self.hold_target()),
            FlightMode::Position => (!landed).then(|| self.stick_target(inp)),
            FlightMode::Takeoff => {
                let mut t = self.hold_target();
                t.position[2] = Some(takeoff_altitude);
                t.climb_rate_max = Some(nav.takeoff_speed);
                if (inp.state.position.z - takeoff_altitude).abs() < 0.1 && !landed {
                    text(
                        events,
                        MavSeverity::MAV_SEVERITY_INFO,
                        format!("Takeoff to {takeoff_altitude:.1} m complete"),
                    );
                    // Hold the takeoff point itself, not where the climb was when it got close.
                    let done = Transition {
                        to: FlightMode::Loiter,
                        hold_height: Some(takeoff_altitude),
                    };
                    return (Some(t), Some(done));
                }
                Some(t)
            }
            FlightMode::Mission | FlightMode::ReturnToLaunch => return self.guidance(inp, events),
            FlightMode::Land if landed => None,
            FlightMode::Land => {
                let mut t = self.hold_target();
                t.position[2] = None;
                t.velocity[2] = Some(-nav.land_speed);
                Some(t)
            }
            FlightMode::Orbit => match self.orbit {
                Some(o) if !landed => Some(o.target(&inp.state.position)),
                _ => (!landed).then(|| self.hold_target()),
            },
            FlightMode::FollowTarget if landed => None,
            FlightMode::FollowTarget => Some(self.follow_target_now(inp, events)),
            FlightMode::Offboard => None,
        };
        (target, None)
    }

    /// FOLLOW_TARGET's target; a target lost is said once, and the vehicle holds where it is
    /// (PX4 holds position).
    fn follow_target_now(&mut self, inp: &Inputs, events: &mut Vec<Event>) -> PositionTarget {
        let p = inp.state.position;
        let yaw = inp.state.euler().z;
        let was_following = self.follow.following();
        match self.follow.target(&inp.settings.follow, &p, yaw, inp.now) {
            Some(t) => t,
            None => {
                if was_following {
                    text(
                        events,
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "Follow target lost",
                    );
                    self.capture_hold(inp);
                }
                self.hold_target()
            }
        }
    }

    /// POSCTL: the horizontal sticks as PX4's acceleration-based position mode flies them
    /// ([`StickAcceleration`]), the position locked where the vehicle comes to rest; the
    /// throttle and yaw sticks as rates, their axes held while centred. Sticks silent for
    /// [`STICKS_LOST_AFTER`] are centred.
    fn stick_target(&mut self, inp: &Inputs) -> PositionTarget {
        let now = inp.now;
        let centred = Sticks {
            x: 0.0,
            y: 0.0,
            z: 0.5,
            r: 0.0,
        };
        let s = self
            .sticks
            .filter(|(_, at)| now - at < STICKS_LOST_AFTER)
            .map_or(centred, |(s, _)| s);
        let st = inp.state;
        let (yaw, velocity) = (st.euler().z, [st.velocity.x, st.velocity.y]);
        let g = inp.settings.position;
        let (v, a) = self
            .stick_acceleration
            .update(&s, yaw, velocity, now, g.tilt_max);
        let moving = self.stick_acceleration.moving();
        // Each axis is held where it was when its stick last moved it: the horizontal position
        // where the vehicle comes to rest, the height where the throttle centred, the heading
        // where the yaw stick did.
        let p = st.position;
        if moving {
            (self.hold.position.x, self.hold.position.y) = (p.x, p.y);
        }
        if s.climbing() {
            self.hold.position.z = p.z;
        }
        if s.turning() {
            self.hold.yaw = yaw;
        }
        self.hold.speed = None;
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

    /// The position target of a mission or return to launch (`None`: idle on the ground), the
    /// mission's progress as events, and LOITER once a mission is finished in the air.
    fn guidance(
        &mut self,
        inp: &Inputs,
        events: &mut Vec<Event>,
    ) -> (Option<PositionTarget>, Option<Transition>) {
        let nav = inp.settings.navigation;
        let situation = Situation {
            time: inp.now,
            position: inp.state.position,
            landed: inp.landed,
            takeoff_altitude: nav.takeoff_altitude,
            takeoff_speed: nav.takeoff_speed,
            rtl_altitude: nav.rtl_return_altitude,
        };
        let mut transition = None;
        let target = if inp.mode == FlightMode::Mission {
            let was_complete = self.runner.is_complete();
            let t = self
                .runner
                .update(&self.mission.steps, &situation, &mut self.progress);
            self.report_progress(events);
            if !was_complete && self.runner.is_complete() && !inp.landed {
                text(
                    events,
                    MavSeverity::MAV_SEVERITY_INFO,
                    "Mission finished: holding",
                );
                transition = Some(Transition {
                    to: FlightMode::Loiter,
                    hold_height: None,
                });
            }
            t
        } else {
            self.rtl.update(&situation, self.runner.cruise).0
        };
        let done_on_ground = inp.mode == FlightMode::Mission && self.runner.is_complete();
        if inp.landed && (done_on_ground || matches!(target, Target::Descend { .. })) {
            return (None, transition);
        }
        (
            Some(self.position_target_of(target, inp.settings)),
            transition,
        )
    }

    fn report_progress(&mut self, events: &mut Vec<Event>) {
        for p in self.progress.drain(..) {
            match p {
                Progress::Reached(seq) => {
                    events.push(Event::MissionItemReached(seq));
                    events.push(Event::MissionCurrent);
                }
                Progress::Current(_) | Progress::Complete => events.push(Event::MissionCurrent),
            }
        }
    }

    fn position_target_of(&self, target: Target, settings: &Settings) -> PositionTarget {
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
                yaw: yaw.unwrap_or(self.hold.yaw),
                yaw_rate: None,
                climb_rate_max: climb_rate,
                xy_speed_max: Some(xy_speed),
            },
            Target::Descend { x, y } => PositionTarget {
                position: [Some(x), Some(y), None],
                velocity: [None, None, Some(-settings.navigation.land_speed)],
                acceleration: [None; 3],
                yaw: self.hold.yaw,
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
    use protocol::VehicleState;

    fn at(p: [f64; 3], mode: FlightMode, settings: &Settings) -> Inputs<'_> {
        Inputs {
            now: 10.0,
            state: VehicleState {
                position: Vector3::from(p),
                ..VehicleState::default()
            },
            mode,
            armed: true,
            landed: p[2] == 0.0,
            settings,
        }
    }

    #[test]
    fn loiter_holds_the_point_captured_and_nothing_on_the_ground() {
        let s = Settings::default();
        let mut n = Navigator::new(&s);
        let mut ev = Vec::new();
        n.entered(
            FlightMode::Loiter,
            &at([3.0, 4.0, 5.0], FlightMode::Loiter, &s),
        );
        let (t, change) = n.target(&at([9.0, 9.0, 9.0], FlightMode::Loiter, &s), 2.5, &mut ev);
        let t = t.unwrap();
        assert_eq!(t.position, [Some(3.0), Some(4.0), Some(5.0)]);
        assert_eq!(change, None);
        let landed = at([0.0, 0.0, 0.0], FlightMode::Loiter, &s);
        assert_eq!(n.target(&landed, 2.5, &mut ev).0, None);
        assert!(ev.is_empty());
    }

    #[test]
    fn takeoff_asks_for_loiter_at_the_takeoff_height_once_close() {
        let s = Settings::default();
        let mut n = Navigator::new(&s);
        let mut ev = Vec::new();
        let climbing = at([0.0, 0.0, 1.0], FlightMode::Takeoff, &s);
        let (t, change) = n.target(&climbing, 2.5, &mut ev);
        assert_eq!(t.unwrap().position[2], Some(2.5));
        assert_eq!(change, None);
        let close = at([0.0, 0.0, 2.45], FlightMode::Takeoff, &s);
        let (_, change) = n.target(&close, 2.5, &mut ev);
        assert_eq!(
            change,
            Some(Transition {
                to: FlightMode::Loiter,
                hold_height: Some(2.5)
            })
        );
        assert!(matches!(&ev[..], [Event::Text(_, t)] if t.contains("Takeoff to 2.5 m")));
    }

    #[test]
    fn reposition_keeps_the_axes_not_given_and_sets_the_speed() {
        let s = Settings::default();
        let mut n = Navigator::new(&s);
        let inp = at([1.0, 2.0, 3.0], FlightMode::Loiter, &s);
        n.capture_hold(&inp);
        let held = n.hold();
        n.capture_hold(&at([7.0, 7.0, 7.0], FlightMode::Loiter, &s));
        let only_up = Reposition {
            east_north: None,
            up: Some(9.0),
            yaw: None,
            speed: None,
        };
        n.reposition(only_up, Some(held), &s);
        assert_eq!(n.hold().position, Vector3::new(1.0, 2.0, 9.0));
        assert_eq!(n.hold().speed, Some(s.navigation.cruise_speed));
    }

    #[test]
    fn an_orbit_needs_flight_and_px4s_radius() {
        let s = Settings::default();
        let mut n = Navigator::new(&s);
        let mut inp = at([0.0, 0.0, 5.0], FlightMode::Loiter, &s);
        inp.armed = false;
        assert!(matches!(
            n.orbit(OrbitRequest::default(), &inp),
            Err(Refusal::NotNow(_))
        ));
        inp.armed = true;
        let far = OrbitRequest {
            radius: Some(2000.0),
            ..OrbitRequest::default()
        };
        assert!(matches!(n.orbit(far, &inp), Err(Refusal::Denied(_))));
        let ccw = OrbitRequest {
            radius: Some(-10.0),
            velocity: Some(3.0),
            ..OrbitRequest::default()
        };
        n.orbit(ccw, &inp).unwrap();
        let o = n.orbit_in_force().unwrap();
        assert_eq!(o.radius, 10.0);
        assert_eq!(o.velocity, -3.0, "counter-clockwise: a negative radius");
    }

    #[test]
    fn a_return_goes_to_the_closest_of_home_and_the_rally_points() {
        let mut s = Settings::default();
        let mut n = Navigator::new(&s);
        n.set_rally(vec![[12.0, 3.0], [-40.0, 0.0]]);
        s.safety.rtl_type = 3.0;
        n.start_return(&at([10.0, 0.0, 5.0], FlightMode::Loiter, &s));
        assert_eq!(n.rtl, Rtl::to([12.0, 3.0]));
        n.start_return(&at([1.0, 0.0, 5.0], FlightMode::Loiter, &s));
        assert_eq!(n.rtl, Rtl::to([0.0, 0.0]));
    }

    #[test]
    fn a_new_mission_leaves_a_mission_in_flight_for_loiter() {
        let s = Settings::default();
        let mut n = Navigator::new(&s);
        let mut ev = Vec::new();
        assert_eq!(
            n.set_mission(Mission::default(), FlightMode::Loiter, &s, &mut ev),
            None
        );
        let left = n.set_mission(Mission::default(), FlightMode::Mission, &s, &mut ev);
        assert_eq!(left.map(|t| t.to), Some(FlightMode::Loiter));
        assert!(n.set_mission_current(0, &mut ev).is_err(), "no item 0");
    }
}
