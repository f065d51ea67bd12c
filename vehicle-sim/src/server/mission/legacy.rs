//! The legacy float mission messages (MISSION_ITEM, MISSION_REQUEST), as PX4 keeps them: an
//! item in MISSION_ITEM becomes the MISSION_ITEM_INT the transfer and the mission know, and
//! back for a partner that downloads with MISSION_REQUEST. No I/O.
//!
//! In a global frame MISSION_ITEM's x and y are latitude and longitude in degrees (f32: about
//! 0.5 m of resolution at 47 deg, the message's own limit); in MISSION_ITEM_INT they are
//! degrees * 1e7. In the other frames both messages carry params 5 and 6 as numbers.
// The whole module is about the two messages MAVLink deprecated (2020-06) and clients still send.
#![allow(deprecated)]

use crate::home::is_global;
use mavlink::dialects::common::{MavMissionResult, MISSION_ITEM_DATA, MISSION_ITEM_INT_DATA};
use protocol::frames;

/// MISSION_ITEM -> MISSION_ITEM_INT, or the MISSION_ACK error that ends the upload at once: a
/// latitude or longitude that is NaN, infinite or off the Earth in a global frame
/// (INVALID_PARAM5_X / INVALID_PARAM6_Y). Elsewhere a NaN param 5 or 6 (unused) becomes 0.
pub fn item_int(m: &MISSION_ITEM_DATA) -> Result<MISSION_ITEM_INT_DATA, MavMissionResult> {
    use MavMissionResult::*;
    let (x, y) = if is_global(m.frame) {
        let degrees = |v: f32, limit: f32, err| {
            if v.is_finite() && v.abs() <= limit {
                Ok(frames::degrees_to_e7(v as f64))
            } else {
                Err(err)
            }
        };
        (
            degrees(m.x, 90.0, MAV_MISSION_INVALID_PARAM5_X)?,
            degrees(m.y, 180.0, MAV_MISSION_INVALID_PARAM6_Y)?,
        )
    } else {
        let number = |v: f32, err| match v {
            v if v.is_nan() => Ok(0),
            v if v.is_finite() && v.abs() < i32::MAX as f32 => Ok(v.round() as i32),
            _ => Err(err),
        };
        (
            number(m.x, MAV_MISSION_INVALID_PARAM5_X)?,
            number(m.y, MAV_MISSION_INVALID_PARAM6_Y)?,
        )
    };
    Ok(MISSION_ITEM_INT_DATA {
        param1: m.param1,
        param2: m.param2,
        param3: m.param3,
        param4: m.param4,
        x,
        y,
        z: m.z,
        seq: m.seq,
        command: m.command,
        target_system: m.target_system,
        target_component: m.target_component,
        frame: m.frame,
        current: m.current,
        autocontinue: m.autocontinue,
        mission_type: m.mission_type,
    })
}

/// MISSION_ITEM_INT -> MISSION_ITEM, for a partner downloading with MISSION_REQUEST.
pub fn item_float(m: &MISSION_ITEM_INT_DATA) -> MISSION_ITEM_DATA {
    let (x, y) = if is_global(m.frame) {
        (
            frames::e7_to_degrees(m.x) as f32,
            frames::e7_to_degrees(m.y) as f32,
        )
    } else {
        (m.x as f32, m.y as f32)
    };
    MISSION_ITEM_DATA {
        param1: m.param1,
        param2: m.param2,
        param3: m.param3,
        param4: m.param4,
        x,
        y,
        z: m.z,
        seq: m.seq,
        command: m.command,
        target_system: m.target_system,
        target_component: m.target_component,
        frame: m.frame,
        current: m.current,
        autocontinue: m.autocontinue,
        mission_type: m.mission_type,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{MavCmd, MavFrame};

    fn waypoint(lat: f32, lon: f32) -> MISSION_ITEM_DATA {
        MISSION_ITEM_DATA {
            x: lat,
            y: lon,
            z: 10.0,
            seq: 3,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            autocontinue: 1,
            ..Default::default()
        }
    }

    #[test]
    fn degrees_become_degrees_e7_and_back() {
        let i = item_int(&waypoint(47.397_742, 8.545_594)).unwrap();
        // The f32's own value, scaled: 47.397742 is 47.39774322509765625 as an f32.
        assert_eq!((i.x, i.y), (473_977_432, 85_455_942));
        assert_eq!(
            (i.seq, i.z, i.command),
            (3, 10.0, MavCmd::MAV_CMD_NAV_WAYPOINT)
        );
        let back = item_float(&i);
        assert_eq!((back.x, back.y), (47.397_742, 8.545_594));
    }

    #[test]
    fn a_position_that_is_not_one_is_refused_by_its_field() {
        use MavMissionResult::*;
        assert_eq!(
            item_int(&waypoint(f32::NAN, 8.5)),
            Err(MAV_MISSION_INVALID_PARAM5_X)
        );
        assert_eq!(
            item_int(&waypoint(91.0, 8.5)),
            Err(MAV_MISSION_INVALID_PARAM5_X)
        );
        assert_eq!(
            item_int(&waypoint(47.0, f32::INFINITY)),
            Err(MAV_MISSION_INVALID_PARAM6_Y)
        );
        // Not a global frame: x and y are plain parameters, NaN (unused) is 0.
        let mut speed = waypoint(f32::NAN, f32::NAN);
        speed.frame = MavFrame::MAV_FRAME_MISSION;
        speed.command = MavCmd::MAV_CMD_DO_CHANGE_SPEED;
        let i = item_int(&speed).unwrap();
        assert_eq!((i.x, i.y), (0, 0));
    }
}
