//! Missions as PX4 flies them, without I/O: the items as they were uploaded (returned on
//! download exactly as received), validated and turned into local [`Step`]s the vehicle flies.
//!
//! - the MAVLink mission protocol's upload and download state machine is wire code and lives
//!   with the server (`server/mission/transfer.rs`).
//! - [`runner`]: flying the steps (and return to launch) with the onboard position loop.
//!
//! Supported: NAV_WAYPOINT (hold time, acceptance radius, yaw), NAV_TAKEOFF, NAV_LAND,
//! NAV_RETURN_TO_LAUNCH, NAV_LOITER_TIME, DO_CHANGE_SPEED; frames GLOBAL_RELATIVE_ALT(_INT),
//! GLOBAL(_INT) (altitude above mean sea level) and, for DO items, MISSION. Plain missions
//! only: fence and rally uploads are refused with MAV_MISSION_UNSUPPORTED.

pub mod runner;

use crate::home::Home;
use mavlink::dialects::common::{MavCmd, MavFrame, MavMissionResult, MISSION_ITEM_INT_DATA};
use nalgebra::Vector3;

/// Most items a mission may hold (MISSION_COUNT beyond it: MAV_MISSION_NO_SPACE).
pub const CAPACITY: usize = 500;
/// Farthest a mission item may be from home, m (PX4 checks MIS_DIST_1WP and the geofence).
pub const MAX_DISTANCE: f64 = 10_000.0;
/// Acceptance radius of a waypoint that gives none (param2 <= 0), m.
pub const DEFAULT_ACCEPTANCE: f64 = 1.0;

/// One step of a mission in the local frame (ENU, m, `z` above home).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// Climb to `altitude` above home where the vehicle is.
    Takeoff {
        /// m above home.
        altitude: f64,
    },
    /// Fly to `position`, then hold there `hold` s.
    Waypoint {
        /// m, ENU.
        position: Vector3<f64>,
        /// s.
        hold: f64,
        /// Reached within this distance, m.
        acceptance: f64,
        /// Heading to hold, ENU rad (`None`: keep the current one).
        yaw: Option<f64>,
    },
    /// Hold at `position` (or where the vehicle is) for `seconds`.
    LoiterTime {
        /// m, ENU (`None`: here).
        position: Option<Vector3<f64>>,
        /// s.
        seconds: f64,
    },
    /// Land at `position`'s x, y (or straight down) and disarm.
    Land {
        /// m, ENU (`None`: here).
        position: Option<Vector3<f64>>,
    },
    /// Return to launch: climb to `RTL_RETURN_ALT`, fly home, land, disarm.
    ReturnToLaunch,
    /// Cruise speed from here on, m/s (`None`: unchanged).
    ChangeSpeed {
        /// m/s.
        speed: Option<f64>,
    },
}

/// A validated mission: the items as received and the steps they mean.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mission {
    /// As uploaded (seq 0..n), for download.
    pub items: Vec<MISSION_ITEM_INT_DATA>,
    /// One per item, same index.
    pub steps: Vec<Step>,
}

impl Mission {
    /// Validates every item against `home`; the first bad one names the error.
    pub fn from_items(
        items: Vec<MISSION_ITEM_INT_DATA>,
        home: &Home,
    ) -> Result<Self, MavMissionResult> {
        let steps = items
            .iter()
            .map(|i| step_of(i, home))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self { items, steps })
    }

    /// No items.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Number of items.
    pub fn len(&self) -> usize {
        self.items.len()
    }
}

/// What an item means, or why it is refused (the MISSION_ACK result).
pub fn step_of(item: &MISSION_ITEM_INT_DATA, home: &Home) -> Result<Step, MavMissionResult> {
    use MavCmd::*;
    use MavMissionResult::*;
    let finite_or = |v: f32, err| {
        if v.is_finite() {
            Ok(v as f64)
        } else {
            Err(err)
        }
    };
    Ok(match item.command {
        MAV_CMD_DO_CHANGE_SPEED => {
            // param2: speed, m/s (-1 or NaN: no change).
            let s = item.param2;
            Step::ChangeSpeed {
                speed: (s.is_finite() && s > 0.0).then_some(s as f64),
            }
        }
        MAV_CMD_NAV_RETURN_TO_LAUNCH => Step::ReturnToLaunch,
        MAV_CMD_NAV_TAKEOFF => Step::Takeoff {
            altitude: position_of(item, home)?.z,
        },
        MAV_CMD_NAV_WAYPOINT => {
            let hold = finite_or(item.param1, MAV_MISSION_INVALID_PARAM1)?;
            if hold < 0.0 {
                return Err(MAV_MISSION_INVALID_PARAM1);
            }
            let r = item.param2;
            Step::Waypoint {
                position: position_of(item, home)?,
                hold,
                acceptance: if r.is_finite() && r > 0.0 {
                    r as f64
                } else {
                    DEFAULT_ACCEPTANCE
                },
                yaw: item
                    .param4
                    .is_finite()
                    .then(|| protocol::frames::yaw_ned_to_enu((item.param4 as f64).to_radians())),
            }
        }
        MAV_CMD_NAV_LOITER_TIME => {
            let seconds = finite_or(item.param1, MAV_MISSION_INVALID_PARAM1)?;
            if seconds < 0.0 {
                return Err(MAV_MISSION_INVALID_PARAM1);
            }
            Step::LoiterTime {
                position: optional_position(item, home)?,
                seconds,
            }
        }
        MAV_CMD_NAV_LAND => Step::Land {
            position: optional_position(item, home)?,
        },
        _ => return Err(MAV_MISSION_UNSUPPORTED),
    })
}

/// An item's position, or `None` where it gives none (latitude and longitude both 0).
fn optional_position(
    item: &MISSION_ITEM_INT_DATA,
    home: &Home,
) -> Result<Option<Vector3<f64>>, MavMissionResult> {
    if item.x == 0 && item.y == 0 {
        frame_kind(item.frame)?;
        return Ok(None);
    }
    position_of(item, home).map(Some)
}

/// How an item's frame reads its altitude.
enum Altitude {
    AboveHome,
    AboveSeaLevel,
}

// The *_INT frames are "superseded" but they are what MAVSDK, QGroundControl and PX4 send.
#[allow(deprecated)]
fn frame_kind(frame: MavFrame) -> Result<Altitude, MavMissionResult> {
    use MavFrame::*;
    match frame {
        MAV_FRAME_GLOBAL_RELATIVE_ALT_INT | MAV_FRAME_GLOBAL_RELATIVE_ALT => {
            Ok(Altitude::AboveHome)
        }
        MAV_FRAME_GLOBAL_INT | MAV_FRAME_GLOBAL => Ok(Altitude::AboveSeaLevel),
        _ => Err(MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME),
    }
}

/// An item's position in the local frame: latitude and longitude (degE7) near home, altitude
/// per its frame. Refuses coordinates off the Earth or beyond [`MAX_DISTANCE`].
fn position_of(
    item: &MISSION_ITEM_INT_DATA,
    home: &Home,
) -> Result<Vector3<f64>, MavMissionResult> {
    use MavMissionResult::*;
    let altitude = frame_kind(item.frame)?;
    let lat = protocol::frames::e7_to_degrees(item.x);
    let lon = protocol::frames::e7_to_degrees(item.y);
    if !(-90.0..=90.0).contains(&lat) {
        return Err(MAV_MISSION_INVALID_PARAM5_X);
    }
    if !(-180.0..=180.0).contains(&lon) {
        return Err(MAV_MISSION_INVALID_PARAM6_Y);
    }
    if !item.z.is_finite() {
        return Err(MAV_MISSION_INVALID_PARAM7);
    }
    let (north, east) = home.local(lat, lon);
    if north.hypot(east) > MAX_DISTANCE {
        return Err(MAV_MISSION_INVALID_PARAM5_X);
    }
    let up = match altitude {
        Altitude::AboveHome => item.z as f64,
        Altitude::AboveSeaLevel => item.z as f64 - home.altitude,
    };
    if !(-100.0..=MAX_DISTANCE).contains(&up) {
        return Err(MAV_MISSION_INVALID_PARAM7);
    }
    Ok(protocol::frames::ned_to_enu(&Vector3::new(
        north, east, -up,
    )))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A mission item as MAVSDK uploads a waypoint: frame 6, yaw NaN.
    #[allow(deprecated)]
    pub fn waypoint(seq: u16, north: f64, east: f64, up: f32) -> MISSION_ITEM_INT_DATA {
        let home = Home::default();
        let (lat, lon) = home.geodetic(north, east);
        MISSION_ITEM_INT_DATA {
            param1: 0.0,
            param2: 0.5,
            param3: 0.0,
            param4: f32::NAN,
            x: protocol::frames::degrees_to_e7(lat),
            y: protocol::frames::degrees_to_e7(lon),
            z: up,
            seq,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            target_system: 1,
            target_component: 1,
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            current: 0,
            autocontinue: 1,
            mission_type: mavlink::dialects::common::MavMissionType::MAV_MISSION_TYPE_MISSION,
        }
    }

    #[test]
    fn a_waypoint_north_east_is_local_enu() {
        let s = step_of(&waypoint(0, 30.0, 40.0, 5.0), &Home::default()).unwrap();
        let Step::Waypoint {
            position,
            acceptance,
            yaw,
            ..
        } = s
        else {
            panic!("{s:?}")
        };
        assert!(
            (position - Vector3::new(40.0, 30.0, 5.0)).norm() < 0.02,
            "{position}"
        );
        assert_eq!(acceptance, 0.5);
        assert_eq!(yaw, None, "NaN yaw keeps the heading");
    }

    #[test]
    fn bad_items_are_refused_with_the_right_result() {
        use MavMissionResult::*;
        let home = Home::default();
        let mut i = waypoint(0, 0.0, 0.0, 5.0);
        i.x = protocol::frames::degrees_to_e7(95.0);
        assert_eq!(step_of(&i, &home), Err(MAV_MISSION_INVALID_PARAM5_X));
        let mut i = waypoint(0, 0.0, 0.0, 5.0);
        i.z = f32::NAN;
        assert_eq!(step_of(&i, &home), Err(MAV_MISSION_INVALID_PARAM7));
        let mut i = waypoint(0, 50_000.0, 0.0, 5.0);
        i.z = 5.0;
        assert_eq!(
            step_of(&i, &home),
            Err(MAV_MISSION_INVALID_PARAM5_X),
            "50 km away"
        );
        let mut i = waypoint(0, 0.0, 0.0, 5.0);
        i.frame = MavFrame::MAV_FRAME_LOCAL_NED;
        assert_eq!(step_of(&i, &home), Err(MAV_MISSION_UNSUPPORTED_FRAME));
        let mut i = waypoint(0, 0.0, 0.0, 5.0);
        i.command = MavCmd::MAV_CMD_DO_SET_SERVO;
        assert_eq!(step_of(&i, &home), Err(MAV_MISSION_UNSUPPORTED));
        let mut i = waypoint(0, 0.0, 0.0, 5.0);
        i.param1 = f32::NAN;
        assert_eq!(step_of(&i, &home), Err(MAV_MISSION_INVALID_PARAM1));
    }

    #[test]
    #[allow(deprecated)]
    fn amsl_frames_subtract_the_home_altitude() {
        let home = Home::default();
        let mut i = waypoint(0, 0.0, 0.0, (home.altitude + 7.0) as f32);
        i.frame = MavFrame::MAV_FRAME_GLOBAL_INT;
        let Step::Waypoint { position, .. } = step_of(&i, &home).unwrap() else {
            panic!()
        };
        assert!((position.z - 7.0).abs() < 1e-3);
    }

    #[test]
    fn mavsdk_change_speed_items_with_nan_are_accepted() {
        let mut i = waypoint(1, 0.0, 0.0, f32::NAN);
        i.command = MavCmd::MAV_CMD_DO_CHANGE_SPEED;
        i.frame = MavFrame::MAV_FRAME_MISSION;
        (i.param1, i.param2, i.param3, i.param4) = (1.0, 3.0, -1.0, 0.0);
        assert_eq!(
            step_of(&i, &Home::default()),
            Ok(Step::ChangeSpeed { speed: Some(3.0) })
        );
    }
}
