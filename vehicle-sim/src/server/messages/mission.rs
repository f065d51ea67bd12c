//! Missions and words: MISSION_CURRENT, ORBIT_EXECUTION_STATUS, STATUSTEXT.

use super::Context;
use mavlink::dialects::common::*;
use nalgebra::Vector3;
use protocol::frames;

/// ORBIT_EXECUTION_STATUS, only while orbiting (PX4 sends it while its orbit task runs): the
/// radius signed as DO_ORBIT's (positive clockwise), the centre in MAV_FRAME_GLOBAL (altitude
/// above mean sea level), as PX4's orbit task reports it.
pub(super) fn orbit_execution_status(c: &Context) -> Option<MavMessage> {
    let o = c.vehicle.orbiting()?;
    let (x, y, z) = c.global_int_at(&frames::enu_to_ned(&Vector3::new(
        o.center[0],
        o.center[1],
        o.up,
    )));
    Some(MavMessage::ORBIT_EXECUTION_STATUS(
        ORBIT_EXECUTION_STATUS_DATA {
            time_usec: c.time_us(),
            radius: (o.radius.copysign(o.velocity)) as f32,
            frame: MavFrame::MAV_FRAME_GLOBAL,
            x,
            y,
            z: frames::mm_to_metres(z) as f32,
        },
    ))
}

/// The current mission item, the mission's length and state.
pub(super) fn mission_current(c: &Context) -> MavMessage {
    let v = c.vehicle;
    let total = v.mission().len();
    let (current, complete) = v.mission_progress();
    MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
        seq: current as u16,
        total: total as u16,
        mission_state: mission_state(v.mode(), total, current, complete),
        mission_mode: u8::from(v.mode() == protocol::mode::FlightMode::Mission),
        mission_id: 0,
        fence_id: 0,
        rally_points_id: 0,
    })
}

/// A STATUSTEXT (text cut to 50 bytes).
pub fn statustext(severity: MavSeverity, text: &str) -> MavMessage {
    let mut t = text.to_string();
    while t.len() > 50 {
        t.pop();
    }
    MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity,
        text: t.as_str().into(),
        id: 0,
        chunk_seq: 0,
    })
}

/// MISSION_CURRENT's state of a mission.
pub(super) fn mission_state(
    mode: protocol::mode::FlightMode,
    len: usize,
    current: usize,
    complete: bool,
) -> MissionState {
    if len == 0 {
        MissionState::MISSION_STATE_NO_MISSION
    } else if complete {
        MissionState::MISSION_STATE_COMPLETE
    } else if mode == protocol::mode::FlightMode::Mission {
        MissionState::MISSION_STATE_ACTIVE
    } else if current == 0 {
        MissionState::MISSION_STATE_NOT_STARTED
    } else {
        MissionState::MISSION_STATE_PAUSED
    }
}
