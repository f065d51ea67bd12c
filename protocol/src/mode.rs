//! PX4 flight modes and their `custom_mode` encoding: `main << 16 | sub << 24`.
//!
//! Main modes: MANUAL 1, ALTCTL 2, POSCTL 3, AUTO 4, ACRO 5, OFFBOARD 6, STABILIZED 7.
//! AUTO sub-modes: READY 1, TAKEOFF 2, LOITER 3, MISSION 4, RTL 5, LAND 6, FOLLOW_TARGET 8.
//! POSCTL sub-modes: POSCTL 0, ORBIT 1.
//! vehicle-sim flies OFFBOARD, POSCTL, POSCTL.ORBIT and AUTO TAKEOFF, LOITER, MISSION, RTL, LAND,
//! FOLLOW_TARGET.

use std::fmt;

/// PX4 main mode AUTO.
pub const PX4_MAIN_AUTO: u8 = 4;
/// PX4 main mode OFFBOARD.
pub const PX4_MAIN_OFFBOARD: u8 = 6;
/// PX4 main mode POSCTL.
pub const PX4_MAIN_POSCTL: u8 = 3;
/// AUTO sub-mode TAKEOFF.
pub const PX4_SUB_TAKEOFF: u8 = 2;
/// AUTO sub-mode LOITER ("Hold").
pub const PX4_SUB_LOITER: u8 = 3;
/// AUTO sub-mode MISSION.
pub const PX4_SUB_MISSION: u8 = 4;
/// AUTO sub-mode RTL (return to launch).
pub const PX4_SUB_RTL: u8 = 5;
/// AUTO sub-mode LAND.
pub const PX4_SUB_LAND: u8 = 6;
/// AUTO sub-mode FOLLOW_TARGET (MAVSDK's follow_me).
pub const PX4_SUB_FOLLOW_TARGET: u8 = 8;
/// POSCTL sub-mode ORBIT (MAV_CMD_DO_ORBIT).
pub const PX4_SUB_ORBIT: u8 = 1;

/// The flight modes vehicle-sim flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FlightMode {
    /// OFFBOARD: follow the offboard setpoint stream.
    Offboard,
    /// AUTO.TAKEOFF: climb to the takeoff altitude, then LOITER.
    Takeoff,
    /// AUTO.LOITER ("Hold"): hold position.
    Loiter,
    /// AUTO.LAND: descend, touch down, disarm.
    Land,
    /// POSCTL: hold position (no sticks here, so it flies like LOITER).
    Position,
    /// AUTO.MISSION: fly the uploaded mission.
    Mission,
    /// AUTO.RTL: climb to RTL_RETURN_ALT, fly home, land, disarm.
    ReturnToLaunch,
    /// POSCTL.ORBIT: circle a centre (MAV_CMD_DO_ORBIT).
    Orbit,
    /// AUTO.FOLLOW_TARGET: keep at a distance, angle and height from the target that
    /// FOLLOW_TARGET reports.
    FollowTarget,
}

impl FlightMode {
    /// Every mode, in a stable order.
    pub const ALL: [FlightMode; 9] = [
        FlightMode::Offboard,
        FlightMode::Takeoff,
        FlightMode::Loiter,
        FlightMode::Land,
        FlightMode::Position,
        FlightMode::Mission,
        FlightMode::ReturnToLaunch,
        FlightMode::Orbit,
        FlightMode::FollowTarget,
    ];

    /// `(main, sub)` in PX4's numbering.
    pub fn px4(self) -> (u8, u8) {
        match self {
            FlightMode::Offboard => (PX4_MAIN_OFFBOARD, 0),
            FlightMode::Takeoff => (PX4_MAIN_AUTO, PX4_SUB_TAKEOFF),
            FlightMode::Loiter => (PX4_MAIN_AUTO, PX4_SUB_LOITER),
            FlightMode::Land => (PX4_MAIN_AUTO, PX4_SUB_LAND),
            FlightMode::Position => (PX4_MAIN_POSCTL, 0),
            FlightMode::Mission => (PX4_MAIN_AUTO, PX4_SUB_MISSION),
            FlightMode::ReturnToLaunch => (PX4_MAIN_AUTO, PX4_SUB_RTL),
            FlightMode::Orbit => (PX4_MAIN_POSCTL, PX4_SUB_ORBIT),
            FlightMode::FollowTarget => (PX4_MAIN_AUTO, PX4_SUB_FOLLOW_TARGET),
        }
    }

    /// HEARTBEAT `custom_mode`: `main << 16 | sub << 24`.
    pub fn custom_mode(self) -> u32 {
        let (main, sub) = self.px4();
        ((main as u32) << 16) | ((sub as u32) << 24)
    }

    /// The mode a `custom_mode` names, if we fly it.
    pub fn from_custom_mode(custom_mode: u32) -> Option<Self> {
        let main = ((custom_mode >> 16) & 0xff) as u8;
        let sub = ((custom_mode >> 24) & 0xff) as u8;
        Self::from_px4(main, sub)
    }

    /// The mode of DO_SET_MODE's `param2` (main) and `param3` (sub), if we fly it.
    pub fn from_px4(main: u8, sub: u8) -> Option<Self> {
        match (main, sub) {
            (PX4_MAIN_OFFBOARD, _) => Some(FlightMode::Offboard),
            (PX4_MAIN_AUTO, PX4_SUB_TAKEOFF) => Some(FlightMode::Takeoff),
            (PX4_MAIN_AUTO, PX4_SUB_LOITER) => Some(FlightMode::Loiter),
            (PX4_MAIN_AUTO, PX4_SUB_LAND) => Some(FlightMode::Land),
            (PX4_MAIN_AUTO, PX4_SUB_MISSION) => Some(FlightMode::Mission),
            (PX4_MAIN_AUTO, PX4_SUB_RTL) => Some(FlightMode::ReturnToLaunch),
            (PX4_MAIN_POSCTL, PX4_SUB_ORBIT) => Some(FlightMode::Orbit),
            (PX4_MAIN_AUTO, PX4_SUB_FOLLOW_TARGET) => Some(FlightMode::FollowTarget),
            (PX4_MAIN_POSCTL, _) => Some(FlightMode::Position),
            _ => None,
        }
    }

    /// PX4's name, as QGroundControl and pymavlink show it.
    pub fn name(self) -> &'static str {
        match self {
            FlightMode::Offboard => "OFFBOARD",
            FlightMode::Takeoff => "TAKEOFF",
            FlightMode::Loiter => "LOITER",
            FlightMode::Land => "LAND",
            FlightMode::Position => "POSCTL",
            FlightMode::Mission => "MISSION",
            FlightMode::ReturnToLaunch => "RTL",
            FlightMode::Orbit => "ORBIT",
            FlightMode::FollowTarget => "FOLLOWME",
        }
    }
}

/// The name of a HEARTBEAT's `custom_mode` as PX4 names its navigation states
/// (`AUTO.LOITER`, `OFFBOARD`, `POSCTL.ORBIT`), or the number itself when it is none of ours.
pub fn px4_mode_name(custom_mode: u32) -> String {
    match FlightMode::from_custom_mode(custom_mode) {
        Some(m) => m.px4_name().to_string(),
        None => format!("custom_mode {custom_mode:#x}"),
    }
}

impl FlightMode {
    /// PX4's full name of the mode, main and sub mode as QGroundControl's logs and PX4's
    /// commander say them.
    pub fn px4_name(self) -> &'static str {
        match self {
            FlightMode::Offboard => "OFFBOARD",
            FlightMode::Takeoff => "AUTO.TAKEOFF",
            FlightMode::Loiter => "AUTO.LOITER",
            FlightMode::Land => "AUTO.LAND",
            FlightMode::Position => "POSCTL",
            FlightMode::Mission => "AUTO.MISSION",
            FlightMode::ReturnToLaunch => "AUTO.RTL",
            FlightMode::Orbit => "POSCTL.ORBIT",
            FlightMode::FollowTarget => "AUTO.FOLLOW_TARGET",
        }
    }
}

impl fmt::Display for FlightMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn px4_encoding() {
        assert_eq!(FlightMode::Offboard.custom_mode(), 6 << 16);
        assert_eq!(FlightMode::Loiter.custom_mode(), (4 << 16) | (3 << 24));
        assert_eq!(FlightMode::Land.custom_mode(), 0x0604_0000);
        assert_eq!(FlightMode::Takeoff.custom_mode(), 0x0204_0000);
        for m in FlightMode::ALL {
            assert_eq!(FlightMode::from_custom_mode(m.custom_mode()), Some(m));
        }
        assert_eq!(FlightMode::from_px4(4, 4), Some(FlightMode::Mission));
        assert_eq!(FlightMode::from_px4(4, 5), Some(FlightMode::ReturnToLaunch));
        assert_eq!(FlightMode::from_px4(4, 1), None, "AUTO.READY is not flown");
        assert_eq!(FlightMode::from_px4(1, 0), None, "MANUAL is not flown");
        assert_eq!(FlightMode::Orbit.custom_mode(), (3 << 16) | (1 << 24));
        assert_eq!(FlightMode::from_px4(3, 0), Some(FlightMode::Position));
        assert_eq!(
            FlightMode::FollowTarget.custom_mode(),
            (4 << 16) | (8 << 24)
        );
    }

    #[test]
    fn px4s_full_names_of_a_heartbeats_mode() {
        assert_eq!(px4_mode_name(0x0304_0000), "AUTO.LOITER");
        assert_eq!(
            px4_mode_name(FlightMode::Offboard.custom_mode()),
            "OFFBOARD"
        );
        assert_eq!(
            px4_mode_name(FlightMode::Orbit.custom_mode()),
            "POSCTL.ORBIT"
        );
        assert_eq!(px4_mode_name(0x0909_0000), "custom_mode 0x9090000");
    }
}
