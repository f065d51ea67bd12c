//! The server's side of the live view: its vehicle's frame published to the board from the
//! very messages the streams send (so the page shows what a ground station is told), at most
//! every [`crate::view::PUBLISH_PERIOD`] of simulated time; its lists whenever they change.

use super::mission::list;
use super::Server;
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

impl Server {
    /// Publishes to the view's board (`--view`): this vehicle's slot, and its lists now.
    pub fn attach_view(&mut self, publisher: Publisher) {
        self.view = Some(publisher);
        self.view_lists();
        self.publish_view();
    }

    /// The frame, if one is due.
    pub(super) fn publish_view(&mut self) {
        // Every wake-up of the run loop passes here: without a view, nothing is read.
        let Some(view) = &self.view else { return };
        if view.due(self.vehicle.time(), Instant::now()) {
            self.publish_view_now();
        }
    }

    /// Publishes this vehicle's frame now, due or not (what the run loop does when one is due;
    /// public for the view's benchmark).
    pub fn publish_view_now(&mut self) {
        let Some(view) = &self.view else { return };
        let (t, now) = (self.vehicle.time(), Instant::now());
        let slow = view.slow_due(t);
        let messages: [Option<MavMessage>; SHOWN.len()] = SHOWN.map(|id| self.build(id));
        let slowly: [Option<MavMessage>; SHOWN_SLOWLY.len()] =
            SHOWN_SLOWLY.map(|id| slow.then(|| self.build(id)).flatten());
        let setpoint = self
            .vehicle
            .setpoint()
            .filter(|(_, age)| *age <= SETPOINT_SHOWN_FOR)
            .map(|(s, _)| SetpointView::of(&s));
        if let Some(view) = &mut self.view {
            let all = messages.iter().chain(slowly.iter()).flatten();
            view.publish(t, now, all, setpoint);
        }
    }

    /// Every list (mission, fence, rally) to the view.
    pub(super) fn view_lists(&mut self) {
        let Some(view) = &mut self.view else { return };
        for kind in [
            MavMissionType::MAV_MISSION_TYPE_MISSION,
            MavMissionType::MAV_MISSION_TYPE_FENCE,
            MavMissionType::MAV_MISSION_TYPE_RALLY,
        ] {
            view.set_list(kind, list(&self.vehicle, &self.fence, &self.rally, kind));
        }
    }
}
