//! Flying a mission, and return to launch, without I/O: each physics step the vehicle asks for
//! a [`Target`] for its position loop and learns which items were reached.
//!
//! As PX4 does it: a mission started on the ground first climbs to `MIS_TAKEOFF_ALT`; a
//! waypoint is reached within its acceptance radius (MISSION_ITEM_REACHED then), held for its
//! hold time, and left; DO_CHANGE_SPEED changes the cruise speed (`MPC_XY_CRUISE` to begin
//! with) and is reached at once; NAV_LAND and NAV_RETURN_TO_LAUNCH end on the ground (the
//! vehicle disarms after `COM_DISARM_LAND`). Return to launch climbs to `RTL_RETURN_ALT` (or
//! stays higher), flies home at the cruise speed, and lands.

use super::{Step, DEFAULT_ACCEPTANCE};
use nalgebra::Vector3;

/// Within this of a target altitude a climb is done, m.
const ALTITUDE_TOLERANCE: f64 = 0.3;

/// What the position loop flies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    /// Go to `position` (ENU, m), horizontal speed at most `xy_speed` (m/s), climbing at most
    /// `climb_rate` (m/s) if given, facing `yaw` (ENU rad) if given.
    Position {
        /// m.
        position: Vector3<f64>,
        /// m/s.
        xy_speed: f64,
        /// m/s.
        climb_rate: Option<f64>,
        /// rad.
        yaw: Option<f64>,
    },
    /// Descend at the landing speed over `x`, `y` (ENU, m).
    Descend {
        /// m.
        x: f64,
        /// m.
        y: f64,
    },
}

/// What the runner knows of the vehicle and its settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Situation {
    /// Simulated time, s.
    pub time: f64,
    /// m, ENU (z above home).
    pub position: Vector3<f64>,
    /// On the ground.
    pub landed: bool,
    /// MIS_TAKEOFF_ALT, m.
    pub takeoff_altitude: f64,
    /// MPC_TKO_SPEED, m/s.
    pub takeoff_speed: f64,
    /// RTL_RETURN_ALT, m.
    pub rtl_altitude: f64,
}

/// What happened in an update.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// Item `seq` was reached (MISSION_ITEM_REACHED).
    Reached(u16),
    /// The current item is now `seq` (MISSION_CURRENT).
    Current(u16),
    /// The last item is done.
    Complete,
}

/// Return to launch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rtl {
    phase: RtlPhase,
    /// Where it lands: (east, north) m from home (home itself, or a rally point).
    destination: [f64; 2],
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum RtlPhase {
    Start,
    Climb { from: Vector3<f64>, altitude: f64 },
    Return { altitude: f64 },
    Land,
}

impl Default for Rtl {
    fn default() -> Self {
        Self {
            phase: RtlPhase::Start,
            destination: [0.0, 0.0],
        }
    }
}

impl Rtl {
    /// A return to `destination` ((east, north) m from home: a rally point) instead of home.
    pub fn to(destination: [f64; 2]) -> Self {
        Self {
            destination,
            ..Self::default()
        }
    }

    /// Descending to land.
    pub fn landing(&self) -> bool {
        self.phase == RtlPhase::Land
    }

    /// The target now, and whether the vehicle is home on the ground.
    pub fn update(&mut self, s: &Situation, cruise: f64) -> (Target, bool) {
        let p = s.position;
        if let RtlPhase::Start = self.phase {
            let altitude = p.z.max(s.rtl_altitude);
            self.phase = RtlPhase::Climb { from: p, altitude };
        }
        if let RtlPhase::Climb { altitude, .. } = self.phase {
            if p.z >= altitude - ALTITUDE_TOLERANCE {
                self.phase = RtlPhase::Return { altitude };
            }
        }
        if let RtlPhase::Return { .. } = self.phase {
            let [e, n] = self.destination;
            if (p.x - e).hypot(p.y - n) < DEFAULT_ACCEPTANCE {
                self.phase = RtlPhase::Land;
            }
        }
        match self.phase {
            RtlPhase::Climb { from, altitude } => (
                Target::Position {
                    position: Vector3::new(from.x, from.y, altitude),
                    xy_speed: cruise,
                    climb_rate: None,
                    yaw: None,
                },
                false,
            ),
            RtlPhase::Return { altitude } => (
                Target::Position {
                    position: Vector3::new(self.destination[0], self.destination[1], altitude),
                    xy_speed: cruise,
                    climb_rate: None,
                    yaw: None,
                },
                false,
            ),
            RtlPhase::Land | RtlPhase::Start => {
                let [x, y] = self.destination;
                (Target::Descend { x, y }, s.landed)
            }
        }
    }
}

/// Where a mission stands.
#[derive(Debug, Clone, PartialEq)]
pub struct Runner {
    /// The current item.
    pub current: usize,
    /// Cruise speed, m/s.
    pub cruise: f64,
    phase: Phase,
    complete: bool,
    /// MISSION_ITEM_REACHED already sent for the current item (on arrival, before its hold).
    reported: bool,
    /// A NAV_LAND or NAV_RETURN_TO_LAUNCH item has put the vehicle on the ground.
    touched_down: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Not begun (or a new item): decide.
    Start,
    /// Climbing from the ground before the first item.
    AutoTakeoff { from: Vector3<f64>, altitude: f64 },
    /// Flying the current item; `anchor` is where it holds when it has no position.
    Go { anchor: Vector3<f64> },
    /// At the current item, until `until` (s).
    Hold { position: Vector3<f64>, until: f64 },
    /// Landing (NAV_LAND at its position).
    Landing { x: f64, y: f64 },
    /// Returning to launch (NAV_RETURN_TO_LAUNCH).
    Returning(Rtl),
}

impl Runner {
    /// A runner at item 0 with cruise speed `cruise` (m/s).
    pub fn new(cruise: f64) -> Self {
        Self {
            current: 0,
            cruise,
            phase: Phase::Start,
            complete: false,
            reported: false,
            touched_down: false,
        }
    }

    /// The mission is done.
    pub fn is_complete(&self) -> bool {
        self.complete
    }

    /// Descending to land (NAV_LAND, or the last part of NAV_RETURN_TO_LAUNCH), or landed by
    /// one: the vehicle disarms after `COM_DISARM_LAND` on the ground.
    pub fn landing(&self) -> bool {
        self.touched_down
            || match &self.phase {
                Phase::Landing { .. } => true,
                Phase::Returning(rtl) => rtl.landing(),
                _ => false,
            }
    }

    /// Goes to item `seq` (MISSION_SET_CURRENT).
    pub fn set_current(&mut self, seq: usize) {
        self.current = seq;
        self.phase = Phase::Start;
        self.complete = false;
        self.reported = false;
        self.touched_down = false;
    }

    /// The target now; what was reached goes to `progress`.
    pub fn update(
        &mut self,
        steps: &[Step],
        s: &Situation,
        progress: &mut Vec<Progress>,
    ) -> Target {
        let hold_here = Target::Position {
            position: s.position,
            xy_speed: self.cruise,
            climb_rate: None,
            yaw: None,
        };
        let on_ground_at_start = self.phase == Phase::Start && self.current == 0 && s.landed;
        if on_ground_at_start
            && steps
                .first()
                .is_some_and(|f| !matches!(f, Step::Takeoff { .. }))
        {
            self.phase = Phase::AutoTakeoff {
                from: s.position,
                altitude: s.takeoff_altitude,
            };
        }
        if let Phase::AutoTakeoff { from, altitude } = self.phase {
            if s.position.z < altitude - ALTITUDE_TOLERANCE {
                return climb(from, altitude, s.takeoff_speed);
            }
            self.phase = Phase::Start;
        }
        // Items that are done at once (speed changes, reached waypoints) pass in one update.
        for _ in 0..=steps.len() {
            if self.complete || self.current >= steps.len() {
                self.finish(steps, progress);
                return hold_here;
            }
            match self.fly(steps[self.current], s, progress) {
                Some(target) => return target,
                None => self.advance(progress),
            }
            if self.current < steps.len() {
                progress.push(Progress::Current(self.current as u16));
            }
        }
        hold_here
    }

    /// The target for the current item, or `None` when it is done.
    fn fly(&mut self, step: Step, s: &Situation, progress: &mut Vec<Progress>) -> Option<Target> {
        if self.phase == Phase::Start {
            self.phase = Phase::Go { anchor: s.position };
        }
        match step {
            Step::ChangeSpeed { speed } => {
                if let Some(v) = speed {
                    self.cruise = v;
                }
                None
            }
            Step::Takeoff { altitude } => {
                let Phase::Go { anchor } = self.phase else {
                    return self.restart(s);
                };
                (s.position.z < altitude - ALTITUDE_TOLERANCE)
                    .then(|| climb(anchor, altitude, s.takeoff_speed))
            }
            Step::Waypoint {
                position,
                hold,
                acceptance,
                yaw,
            } => self.go_and_hold(Some(position), acceptance, hold, yaw, s, progress),
            Step::LoiterTime { position, seconds } => {
                self.go_and_hold(position, DEFAULT_ACCEPTANCE, seconds, None, s, progress)
            }
            Step::Land { position } => self.land(position, s),
            Step::ReturnToLaunch => {
                if let Phase::Go { .. } = self.phase {
                    self.phase = Phase::Returning(Rtl::default());
                }
                let Phase::Returning(mut rtl) = self.phase else {
                    return self.restart(s);
                };
                let (target, home) = rtl.update(s, self.cruise);
                self.phase = Phase::Returning(rtl);
                (!home).then_some(target)
            }
        }
    }

    /// Fly to `position` (or hold where the item began), reached within `acceptance` m, then
    /// hold `seconds` there.
    fn go_and_hold(
        &mut self,
        position: Option<Vector3<f64>>,
        acceptance: f64,
        seconds: f64,
        yaw: Option<f64>,
        s: &Situation,
        progress: &mut Vec<Progress>,
    ) -> Option<Target> {
        if let Phase::Go { anchor } = self.phase {
            let at = position.unwrap_or(anchor);
            if (at - s.position).norm() > acceptance {
                return Some(self.go(at, yaw));
            }
            self.phase = Phase::Hold {
                position: at,
                until: s.time + seconds,
            };
            self.report(progress);
        }
        match self.phase {
            Phase::Hold { position, until } => (s.time < until).then(|| self.go(position, yaw)),
            _ => self.restart(s),
        }
    }

    /// Fly over the landing point at the present altitude, then descend until on the ground.
    fn land(&mut self, position: Option<Vector3<f64>>, s: &Situation) -> Option<Target> {
        if let Phase::Go { anchor } = self.phase {
            let xy = position.unwrap_or(anchor);
            let above = Vector3::new(xy.x, xy.y, s.position.z);
            if (above - s.position).norm() > DEFAULT_ACCEPTANCE {
                return Some(self.go(above, None));
            }
            self.phase = Phase::Landing { x: xy.x, y: xy.y };
        }
        match self.phase {
            Phase::Landing { x, y } => (!s.landed).then_some(Target::Descend { x, y }),
            _ => self.restart(s),
        }
    }

    /// Go to `position` at the cruise speed.
    fn go(&self, position: Vector3<f64>, yaw: Option<f64>) -> Target {
        Target::Position {
            position,
            xy_speed: self.cruise,
            climb_rate: None,
            yaw,
        }
    }

    /// A phase that does not belong to the item (cannot happen): start it afresh, holding.
    fn restart(&mut self, s: &Situation) -> Option<Target> {
        self.phase = Phase::Start;
        Some(self.go(s.position, None))
    }

    /// MISSION_ITEM_REACHED for the current item, once.
    fn report(&mut self, progress: &mut Vec<Progress>) {
        if !self.reported {
            self.reported = true;
            progress.push(Progress::Reached(self.current as u16));
        }
    }

    fn advance(&mut self, progress: &mut Vec<Progress>) {
        if matches!(self.phase, Phase::Landing { .. } | Phase::Returning(_)) {
            self.touched_down = true;
        }
        self.report(progress);
        self.current += 1;
        self.phase = Phase::Start;
        self.reported = false;
    }

    fn finish(&mut self, steps: &[Step], progress: &mut Vec<Progress>) {
        if !self.complete {
            self.complete = true;
            self.current = steps.len().saturating_sub(1);
            progress.push(Progress::Complete);
        }
    }
}

fn climb(from: Vector3<f64>, altitude: f64, rate: f64) -> Target {
    Target::Position {
        position: Vector3::new(from.x, from.y, altitude),
        xy_speed: 1.0,
        climb_rate: Some(rate),
        yaw: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn situation(position: Vector3<f64>, time: f64, landed: bool) -> Situation {
        Situation {
            time,
            position,
            landed,
            takeoff_altitude: 2.5,
            takeoff_speed: 1.5,
            rtl_altitude: 10.0,
        }
    }

    fn wp(x: f64, y: f64, z: f64, hold: f64) -> Step {
        Step::Waypoint {
            position: Vector3::new(x, y, z),
            hold,
            acceptance: 0.5,
            yaw: None,
        }
    }

    #[test]
    fn a_mission_from_the_ground_takes_off_then_flies_each_waypoint_and_holds() {
        let steps = [
            wp(10.0, 0.0, 5.0, 2.0),
            Step::ChangeSpeed { speed: Some(3.0) },
            wp(10.0, 10.0, 5.0, 0.0),
        ];
        let mut r = Runner::new(5.0);
        let mut p = Vec::new();
        let t = r.update(&steps, &situation(Vector3::zeros(), 0.0, true), &mut p);
        assert!(
            matches!(t, Target::Position { climb_rate: Some(_), position, .. } if position.z == 2.5)
        );
        // Up: on to the first waypoint at the cruise speed.
        let t = r.update(
            &steps,
            &situation(Vector3::new(0.0, 0.0, 2.4), 1.0, false),
            &mut p,
        );
        assert!(
            matches!(t, Target::Position { position, xy_speed, .. } if position.x == 10.0 && xy_speed == 5.0)
        );
        assert!(p.is_empty());
        // Arrived: reached, held for 2 s.
        let at = Vector3::new(10.0, 0.2, 5.0);
        r.update(&steps, &situation(at, 5.0, false), &mut p);
        assert_eq!(p, vec![Progress::Reached(0)]);
        r.update(&steps, &situation(at, 6.9, false), &mut p);
        assert_eq!(r.current, 0, "still holding");
        // After the hold: the speed change is reached at once, and the last waypoint is flown
        // at 3 m/s.
        p.clear();
        let t = r.update(&steps, &situation(at, 7.1, false), &mut p);
        assert_eq!(
            p,
            vec![
                Progress::Current(1),
                Progress::Reached(1),
                Progress::Current(2)
            ]
        );
        assert!(matches!(t, Target::Position { xy_speed, .. } if xy_speed == 3.0));
        p.clear();
        r.update(
            &steps,
            &situation(Vector3::new(10.0, 10.0, 5.0), 12.0, false),
            &mut p,
        );
        assert_eq!(p, vec![Progress::Reached(2), Progress::Complete]);
        assert!(r.is_complete());
    }

    #[test]
    fn return_to_launch_climbs_flies_home_and_lands() {
        let mut rtl = Rtl::default();
        let far = Vector3::new(30.0, -20.0, 4.0);
        let (t, done) = rtl.update(&situation(far, 0.0, false), 5.0);
        assert!(!done);
        assert!(
            matches!(t, Target::Position { position, .. } if position == Vector3::new(30.0, -20.0, 10.0))
        );
        let (t, _) = rtl.update(&situation(Vector3::new(30.0, -20.0, 9.8), 1.0, false), 5.0);
        assert!(
            matches!(t, Target::Position { position, xy_speed, .. } if position == Vector3::new(0.0, 0.0, 10.0) && xy_speed == 5.0)
        );
        let (t, done) = rtl.update(&situation(Vector3::new(0.3, 0.1, 10.0), 9.0, false), 5.0);
        assert_eq!(t, Target::Descend { x: 0.0, y: 0.0 });
        assert!(rtl.landing() && !done);
        let (_, done) = rtl.update(&situation(Vector3::new(0.3, 0.1, 0.0), 30.0, true), 5.0);
        assert!(done);
    }

    #[test]
    fn a_higher_vehicle_returns_at_its_own_altitude() {
        let mut rtl = Rtl::default();
        let (t, _) = rtl.update(&situation(Vector3::new(5.0, 5.0, 25.0), 0.0, false), 5.0);
        let (t2, _) = rtl.update(&situation(Vector3::new(5.0, 5.0, 25.0), 0.1, false), 5.0);
        assert!(matches!(t, Target::Position { position, .. } if position.z == 25.0));
        assert!(
            matches!(t2, Target::Position { position, .. } if position.xy().norm() == 0.0 && position.z == 25.0)
        );
    }

    #[test]
    fn land_item_flies_over_its_point_then_descends_until_on_the_ground() {
        let steps = [Step::Land {
            position: Some(Vector3::new(5.0, 0.0, 0.0)),
        }];
        let mut r = Runner::new(5.0);
        let mut p = Vec::new();
        let t = r.update(
            &steps,
            &situation(Vector3::new(0.0, 0.0, 3.0), 0.0, false),
            &mut p,
        );
        assert!(
            matches!(t, Target::Position { position, .. } if position == Vector3::new(5.0, 0.0, 3.0))
        );
        let t = r.update(
            &steps,
            &situation(Vector3::new(5.0, 0.0, 3.0), 5.0, false),
            &mut p,
        );
        assert_eq!(t, Target::Descend { x: 5.0, y: 0.0 });
        assert!(r.landing());
        r.update(
            &steps,
            &situation(Vector3::new(5.0, 0.0, 0.0), 10.0, true),
            &mut p,
        );
        assert_eq!(p, vec![Progress::Reached(0), Progress::Complete]);
    }
}
