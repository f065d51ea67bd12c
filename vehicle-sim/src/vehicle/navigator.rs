//! The navigator (PX4's split): the position target of each autonomous mode (LOITER,
//! TAKEOFF, LAND, MISSION, RTL), the mission in force and its progress as events.

use super::{Event, Refusal, Vehicle};
use crate::autopilot::PositionTarget;
use crate::mission::runner::{Progress, Runner, Situation, Target};
use crate::mission::Mission;
use mavlink::dialects::common::MavSeverity;
use protocol::mode::FlightMode;
use protocol::setpoint::PositionSetpoint;

impl Vehicle {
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
            xy_speed_max: None,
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
