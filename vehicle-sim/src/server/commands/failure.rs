//! MAV_CMD_INJECT_FAILURE's parameters read into the vehicle's [`Injection`]: param1 the
//! FAILURE_UNIT, param2 the FAILURE_TYPE, param3 the instance (0 = all, else 1-based). The
//! numbers are MAVLink's (through `protocol::failure`, the one table both sides read); the
//! vehicle's failure model knows none of them.

use crate::failure::{Injection, Kind, Unit};
use mavlink::dialects::common::{FailureType, FailureUnit};
use plant::sensors::Sensor;

/// FAILURE_UNIT's value as a [`Unit`], `None` for one MAVLink does not define.
fn unit(v: f32) -> Option<Unit> {
    use FailureUnit as U;
    Some(match protocol::failure::unit_from_param(v)? {
        U::FAILURE_UNIT_SENSOR_GYRO => Unit::Sensor(Sensor::Gyro),
        U::FAILURE_UNIT_SENSOR_ACCEL => Unit::Sensor(Sensor::Accel),
        U::FAILURE_UNIT_SENSOR_MAG => Unit::Sensor(Sensor::Mag),
        U::FAILURE_UNIT_SENSOR_BARO => Unit::Sensor(Sensor::Baro),
        U::FAILURE_UNIT_SENSOR_GPS => Unit::Sensor(Sensor::Gps),
        U::FAILURE_UNIT_SYSTEM_BATTERY => Unit::Battery,
        U::FAILURE_UNIT_SYSTEM_MOTOR => Unit::Motor,
        other => Unit::Other(other as u8),
    })
}

/// FAILURE_TYPE's value as a [`Kind`], `None` for one MAVLink does not define.
fn kind(v: f32) -> Option<Kind> {
    use FailureType as T;
    Some(match protocol::failure::type_from_param(v)? {
        T::FAILURE_TYPE_OK => Kind::Ok,
        T::FAILURE_TYPE_OFF => Kind::Off,
        T::FAILURE_TYPE_STUCK => Kind::Stuck,
        T::FAILURE_TYPE_GARBAGE => Kind::Garbage,
        T::FAILURE_TYPE_WRONG => Kind::Wrong,
        T::FAILURE_TYPE_SLOW => Kind::Slow,
        T::FAILURE_TYPE_DELAYED => Kind::Delayed,
        T::FAILURE_TYPE_INTERMITTENT => Kind::Intermittent,
        // Newer than PX4's failure injection (DRIFT): not in the table, never here.
        _ => return None,
    })
}

/// Reads the command's param1..param3; a unit, type or instance that is no value of MAVLink's
/// enums is an error naming it.
pub fn injection(p: [f32; 3]) -> Result<Injection, String> {
    let unit = unit(p[0]).ok_or(format!("failure unit {} unknown", p[0]))?;
    let kind = kind(p[1]).ok_or(format!("failure type {} unknown", p[1]))?;
    if !(p[2].is_finite() && (0.0..=255.0).contains(&p[2]) && p[2].fract() == 0.0) {
        return Err(format!("failure instance {} invalid", p[2]));
    }
    Ok(Injection {
        unit,
        kind,
        instance: p[2] as u8,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_types_and_instances_are_mavlinks() {
        let i = injection([4.0, 2.0, 0.0]).unwrap();
        assert_eq!(
            (i.unit, i.kind, i.instance),
            (Unit::Sensor(Sensor::Gps), Kind::Stuck, 0)
        );
        assert_eq!(injection([101.0, 1.0, 3.0]).unwrap().unit, Unit::Motor);
        assert_eq!(injection([100.0, 0.0, 0.0]).unwrap().unit, Unit::Battery);
        assert_eq!(injection([8.0, 1.0, 0.0]).unwrap().unit, Unit::Other(8));
        // Every unit's name is the one PX4's table gives it.
        for (name, u) in protocol::failure::UNITS {
            let ours = unit(u as u8 as f32).unwrap();
            if !matches!(ours, Unit::Other(_)) {
                assert_eq!(ours.name(), name);
            }
        }
    }

    #[test]
    fn unknown_values_are_errors() {
        assert!(injection([42.0, 1.0, 0.0]).unwrap_err().contains("unit 42"));
        assert!(injection([4.0, 9.0, 0.0]).unwrap_err().contains("type 9"));
        assert!(injection([4.0, 1.0, f32::NAN]).is_err());
        assert!(injection([4.0, 1.0, 1.5]).is_err());
        assert!(injection([4.0, 1.0, 256.0]).is_err());
    }
}
