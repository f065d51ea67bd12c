//! The server's side of the live view: its vehicle's frame published to the board from the
//! very messages the streams send (so the page shows what a ground station is told), at most
//! every [`crate::view::PUBLISH_PERIOD`] of simulated time; its lists whenever they change.

use super::messages::{build, Context};
use super::mission::Missions;
use crate::vehicle::Vehicle;
use crate::view::track::SetpointView;
use crate::view::Publisher;
use mavlink::dialects::common::*;
use mavlink::MessageData;
use std::time::Instant;

/// What a published frame is folded from: every frame ...
const SHOWN: [u32; 3] = [
    HEARTBEAT_DATA::ID,
    LOCAL_POSITION_NED_DATA::ID,
    ATTITUDE_DATA::ID,
];
/// ... and every [`crate::view::SLOW_PERIOD`] (battery, GPS).
const SHOWN_SLOWLY: [u32; 2] = [SYS_STATUS_DATA::ID, GPS_RAW_INT_DATA::ID];

/// A setpoint older than this is no longer shown as in force, s (PX4's offboard timeout).
const SETPOINT_SHOWN_FOR: f64 = 1.0;

/// This vehicle's publisher to the view's board (`--view`), if any.
#[derive(Debug, Default)]
pub struct ViewLink {
    publisher: Option<Publisher>,
}

impl ViewLink {
    /// Publishes to `publisher` from now on.
    pub fn attach(&mut self, publisher: Publisher) {
        self.publisher = Some(publisher);
    }

    /// The frame of the vehicle in `c`, if one is due.
    pub fn publish(&mut self, c: &Context) {
        // Every wake-up of the run loop passes here: without a view, nothing is read.
        let Some(view) = &self.publisher else { return };
        if view.due(c.vehicle.time(), Instant::now()) {
            self.publish_now(c);
        }
    }

    /// Publishes the frame of the vehicle in `c` now, due or not.
    pub fn publish_now(&mut self, c: &Context) {
        let Some(view) = &mut self.publisher else {
            return;
        };
        let (t, now) = (c.vehicle.time(), Instant::now());
        let slow = view.slow_due(t);
        let messages: [Option<MavMessage>; SHOWN.len()] = SHOWN.map(|id| build(id, c));
        let slowly: [Option<MavMessage>; SHOWN_SLOWLY.len()] =
            SHOWN_SLOWLY.map(|id| slow.then(|| build(id, c)).flatten());
        let setpoint = c
            .vehicle
            .setpoint()
            .filter(|(_, age)| *age <= SETPOINT_SHOWN_FOR)
            .map(|(s, _)| SetpointView::of(&s));
        let all = messages.iter().chain(slowly.iter()).flatten();
        view.publish(t, now, all, setpoint);
    }

    /// Every list (mission, fence, rally) to the view.
    pub fn lists(&mut self, missions: &Missions, vehicle: &Vehicle) {
        let Some(view) = &mut self.publisher else {
            return;
        };
        for kind in [
            MavMissionType::MAV_MISSION_TYPE_MISSION,
            MavMissionType::MAV_MISSION_TYPE_FENCE,
            MavMissionType::MAV_MISSION_TYPE_RALLY,
        ] {
            view.set_list(kind, missions.list(vehicle, kind));
        }
    }
}
