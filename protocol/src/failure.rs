//! MAV_CMD_INJECT_FAILURE's units and types by the names PX4's `failure` shell command gives
//! them: the one table both sides read (the offboard's `[[failure]]` keys, the vehicle's
//! STATUSTEXTs). The numbers are the mavlink crate's `FailureUnit` and `FailureType`.

use mavlink::dialects::common::{FailureType, FailureUnit};

/// FAILURE_UNIT by PX4's names.
pub const UNITS: [(&str, FailureUnit); 15] = [
    ("gyro", FailureUnit::FAILURE_UNIT_SENSOR_GYRO),
    ("accel", FailureUnit::FAILURE_UNIT_SENSOR_ACCEL),
    ("mag", FailureUnit::FAILURE_UNIT_SENSOR_MAG),
    ("baro", FailureUnit::FAILURE_UNIT_SENSOR_BARO),
    ("gps", FailureUnit::FAILURE_UNIT_SENSOR_GPS),
    (
        "optical_flow",
        FailureUnit::FAILURE_UNIT_SENSOR_OPTICAL_FLOW,
    ),
    ("vio", FailureUnit::FAILURE_UNIT_SENSOR_VIO),
    (
        "distance_sensor",
        FailureUnit::FAILURE_UNIT_SENSOR_DISTANCE_SENSOR,
    ),
    ("airspeed", FailureUnit::FAILURE_UNIT_SENSOR_AIRSPEED),
    ("battery", FailureUnit::FAILURE_UNIT_SYSTEM_BATTERY),
    ("motor", FailureUnit::FAILURE_UNIT_SYSTEM_MOTOR),
    ("servo", FailureUnit::FAILURE_UNIT_SYSTEM_SERVO),
    ("avoidance", FailureUnit::FAILURE_UNIT_SYSTEM_AVOIDANCE),
    ("rc_signal", FailureUnit::FAILURE_UNIT_SYSTEM_RC_SIGNAL),
    (
        "mavlink_signal",
        FailureUnit::FAILURE_UNIT_SYSTEM_MAVLINK_SIGNAL,
    ),
];

/// FAILURE_TYPE by PX4's names.
pub const TYPES: [(&str, FailureType); 8] = [
    ("ok", FailureType::FAILURE_TYPE_OK),
    ("off", FailureType::FAILURE_TYPE_OFF),
    ("stuck", FailureType::FAILURE_TYPE_STUCK),
    ("garbage", FailureType::FAILURE_TYPE_GARBAGE),
    ("wrong", FailureType::FAILURE_TYPE_WRONG),
    ("slow", FailureType::FAILURE_TYPE_SLOW),
    ("delayed", FailureType::FAILURE_TYPE_DELAYED),
    ("intermittent", FailureType::FAILURE_TYPE_INTERMITTENT),
];

/// The unit named `name`.
pub fn unit_named(name: &str) -> Option<FailureUnit> {
    UNITS.iter().find(|(n, _)| *n == name).map(|(_, u)| *u)
}

/// The type named `name`.
pub fn type_named(name: &str) -> Option<FailureType> {
    TYPES.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// PX4's name of `unit`.
pub fn unit_name(unit: FailureUnit) -> &'static str {
    UNITS
        .iter()
        .find(|(_, u)| *u == unit)
        .map_or("unit", |(n, _)| n)
}

/// The unit a command parameter carries (a whole number MAVLink defines).
pub fn unit_from_param(p: f32) -> Option<FailureUnit> {
    UNITS
        .iter()
        .find(|(_, u)| *u as u32 as f32 == p)
        .map(|(_, u)| *u)
}

/// The type a command parameter carries.
pub fn type_from_param(p: f32) -> Option<FailureType> {
    TYPES
        .iter()
        .find(|(_, t)| *t as u32 as f32 == p)
        .map(|(_, t)| *t)
}

/// The names of a table, for an error message.
pub fn names<T>(table: &[(&str, T)]) -> String {
    table.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_numbers_are_mavlinks_and_px4s() {
        assert_eq!(unit_named("gps").map(|u| u as u32), Some(4));
        assert_eq!(unit_named("motor").map(|u| u as u32), Some(101));
        assert_eq!(type_named("wrong").map(|t| t as u32), Some(4));
        assert_eq!(
            unit_from_param(100.0),
            Some(FailureUnit::FAILURE_UNIT_SYSTEM_BATTERY)
        );
        assert_eq!(unit_name(FailureUnit::FAILURE_UNIT_SENSOR_BARO), "baro");
        assert_eq!(
            type_from_param(7.0),
            Some(FailureType::FAILURE_TYPE_INTERMITTENT)
        );
    }

    #[test]
    fn what_mavlink_does_not_define_is_none() {
        for p in [9.0, 99.0, 106.0, 4.5, -1.0, f32::NAN] {
            assert_eq!(unit_from_param(p), None, "{p}");
        }
        assert_eq!(type_from_param(8.0), None);
        assert_eq!(unit_named("lidar"), None);
    }
}
