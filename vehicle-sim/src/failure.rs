//! Failure injection (MAV_CMD_INJECT_FAILURE) as PX4 SITL takes it: which failures exist, which
//! a unit accepts, and what is failed now. No I/O, no clock: the vehicle applies the effects
//! (a stopped motor, a battery forced empty) and the message builders report them (ESC
//! telemetry blocked or wrong; GPS, baro, magnetometer, accelerometer, gyro off or stuck; GPS
//! wrong).
//!
//! PX4 (main 02e73e3, measured in SITL with SIH): the MAVLink receiver answers DENIED while
//! `SYS_FAILURE_EN` is 0 (SITL's default is 1); the commander's failure injector takes motors
//! (OK, OFF, STUCK: ESC telemetry blocked, WRONG: ESC telemetry scaled) and the battery simulator
//! the battery (OK, OFF: forced empty, instance 0 only); a stopped motor stops only when
//! `CA_FAILURE_MODE` > 0. The sensors follow PX4's SITL simulator bridge (`SimulatorMavlink`):
//! GPS OK, OFF, STUCK, WRONG (+1 deg latitude and longitude, +100 m, velocity off by
//! (+5, -8, +2) m/s NED); accelerometer, gyro, magnetometer and baro OK, OFF, STUCK. Anything
//! else of a known unit is UNSUPPORTED.

use nalgebra::Vector3;
use protocol::VehicleState;

/// MAVLink FAILURE_UNIT.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// SENSOR_GYRO (0).
    Gyro,
    /// SENSOR_ACCEL (1).
    Accel,
    /// SENSOR_MAG (2).
    Mag,
    /// SENSOR_BARO (3).
    Baro,
    /// SENSOR_GPS (4).
    Gps,
    /// SYSTEM_BATTERY (100).
    Battery,
    /// SYSTEM_MOTOR (101).
    Motor,
    /// Any other known unit (optical flow, VIO, distance sensor, airspeed, servo, avoidance,
    /// RC signal, MAVLink signal): nothing of it to fail here.
    Other(u8),
}

impl Unit {
    /// FAILURE_UNIT's value, `None` for one MAVLink does not define.
    pub fn from_mavlink(v: f32) -> Option<Unit> {
        let u = protocol::failure::unit_from_param(v)?;
        let known = [
            Unit::Gyro,
            Unit::Accel,
            Unit::Mag,
            Unit::Baro,
            Unit::Gps,
            Unit::Battery,
            Unit::Motor,
        ];
        Some(
            known
                .into_iter()
                .find(|k| k.mavlink() == Some(u))
                .unwrap_or(Unit::Other(u as u8)),
        )
    }

    /// Its FAILURE_UNIT (`None` for [`Unit::Other`]).
    pub fn mavlink(self) -> Option<mavlink::dialects::common::FailureUnit> {
        use mavlink::dialects::common::FailureUnit as U;
        Some(match self {
            Unit::Gyro => U::FAILURE_UNIT_SENSOR_GYRO,
            Unit::Accel => U::FAILURE_UNIT_SENSOR_ACCEL,
            Unit::Mag => U::FAILURE_UNIT_SENSOR_MAG,
            Unit::Baro => U::FAILURE_UNIT_SENSOR_BARO,
            Unit::Gps => U::FAILURE_UNIT_SENSOR_GPS,
            Unit::Battery => U::FAILURE_UNIT_SYSTEM_BATTERY,
            Unit::Motor => U::FAILURE_UNIT_SYSTEM_MOTOR,
            Unit::Other(_) => return None,
        })
    }

    /// The name a scenario and the STATUSTEXT use (`failure` of PX4's shell; the one table is
    /// `protocol::failure`).
    pub fn name(self) -> &'static str {
        self.mavlink().map_or("unit", protocol::failure::unit_name)
    }
}

/// MAVLink FAILURE_TYPE.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// OK (0): the failure ends.
    Ok,
    /// OFF (1).
    Off,
    /// STUCK (2).
    Stuck,
    /// GARBAGE (3).
    Garbage,
    /// WRONG (4).
    Wrong,
    /// SLOW (5).
    Slow,
    /// DELAYED (6).
    Delayed,
    /// INTERMITTENT (7).
    Intermittent,
}

impl Kind {
    /// FAILURE_TYPE's value, `None` for one MAVLink does not define.
    pub fn from_mavlink(v: f32) -> Option<Kind> {
        use mavlink::dialects::common::FailureType as T;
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
}

/// One MAV_CMD_INJECT_FAILURE, checked: param1 unit, param2 type, param3 instance (0 = all,
/// else 1-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Injection {
    /// What fails.
    pub unit: Unit,
    /// How.
    pub kind: Kind,
    /// 0: every instance; `n`: the n-th (motor n).
    pub instance: u8,
}

impl Injection {
    /// Reads the command's parameters; a unit, type or instance that is no value of MAVLink's
    /// enums is an error naming it.
    pub fn from_params(p: [f32; 3]) -> Result<Injection, String> {
        let unit = Unit::from_mavlink(p[0]).ok_or(format!("failure unit {} unknown", p[0]))?;
        let kind = Kind::from_mavlink(p[1]).ok_or(format!("failure type {} unknown", p[1]))?;
        if !(p[2].is_finite() && (0.0..=255.0).contains(&p[2]) && p[2].fract() == 0.0) {
            return Err(format!("failure instance {} invalid", p[2]));
        }
        Ok(Injection {
            unit,
            kind,
            instance: p[2] as u8,
        })
    }
}

/// A sensor's failure.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Fault {
    /// Working.
    #[default]
    Ok,
    /// Sends nothing: reported missing and unhealthy.
    Off,
    /// Repeats the reading it had when it stuck (the measured state and specific force then).
    Stuck(Reading),
    /// Reports a wrong value (GPS only).
    Wrong,
}

impl Fault {
    /// Off or stuck: what PX4's sensor checks mark unhealthy.
    pub fn unhealthy(&self) -> bool {
        matches!(self, Fault::Off | Fault::Stuck(_))
    }
}

/// What a sensor read at one moment: the measured state and the specific force (FLU, m/s^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// The measured state.
    pub state: VehicleState,
    /// Specific force, FLU, m/s^2.
    pub specific_force: Vector3<f64>,
}

/// Rotors 1 to 4 as a bit mask.
const MOTORS: u8 = 0b1111;

/// What is failed now.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Failures {
    /// Motors told to stop (bit i: motor i + 1); they stop when `CA_FAILURE_MODE` > 0.
    pub motors_off: u8,
    /// Motors whose ESC telemetry is blocked (all zero).
    pub esc_blocked: u8,
    /// Motors whose ESC telemetry is wrong (rpm x 10, voltage and current x 0.1).
    pub esc_wrong: u8,
    /// GPS.
    pub gps: Fault,
    /// Barometer.
    pub baro: Fault,
    /// Magnetometer.
    pub mag: Fault,
    /// Accelerometer.
    pub accel: Fault,
    /// Gyroscope.
    pub gyro: Fault,
    /// The battery forced empty.
    pub battery_empty: bool,
}

/// Why an injection was not carried out: UNSUPPORTED.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Unsupported(pub String);

impl Failures {
    /// Applies an injection with `now` the reading a stuck sensor keeps; what PX4 does not
    /// support is refused and changes nothing. Returns what to say (PX4's log words).
    pub fn inject(&mut self, i: Injection, now: Reading) -> Result<String, Unsupported> {
        let unsupported = || {
            Unsupported(format!(
                "CMD_INJECT_FAILURE: {} failure {:?} unsupported",
                i.unit.name(),
                i.kind
            ))
        };
        let which = match i.instance {
            0 => "all".to_string(),
            n => n.to_string(),
        };
        match i.unit {
            Unit::Motor => {
                let mask = match i.instance {
                    0 => MOTORS,
                    n @ 1..=4 => 1 << (n - 1),
                    _ => return Err(unsupported()),
                };
                match i.kind {
                    Kind::Ok => {
                        self.motors_off &= !mask;
                        self.esc_blocked &= !mask;
                        self.esc_wrong &= !mask;
                    }
                    Kind::Off => self.motors_off |= mask,
                    Kind::Stuck => self.esc_blocked |= mask,
                    Kind::Wrong => self.esc_wrong |= mask,
                    _ => return Err(unsupported()),
                }
                Ok(format!(
                    "CMD_INJECT_FAILURE, motor {which} {}",
                    words(i.kind)
                ))
            }
            Unit::Battery => {
                if i.instance != 0 {
                    return Err(unsupported());
                }
                match i.kind {
                    Kind::Ok => self.battery_empty = false,
                    Kind::Off => self.battery_empty = true,
                    _ => return Err(unsupported()),
                }
                Ok(format!(
                    "CMD_INJECT_FAILURE, battery {}",
                    if self.battery_empty { "empty" } else { "ok" }
                ))
            }
            Unit::Gps | Unit::Baro | Unit::Mag | Unit::Accel | Unit::Gyro => {
                let fault = match (i.kind, i.unit) {
                    (Kind::Ok, _) => Fault::Ok,
                    (Kind::Off, _) => Fault::Off,
                    (Kind::Stuck, _) => Fault::Stuck(now),
                    (Kind::Wrong, Unit::Gps) => Fault::Wrong,
                    _ => return Err(unsupported()),
                };
                *self.sensor(i.unit) = fault;
                Ok(format!(
                    "CMD_INJECT_FAILURE, {} {}",
                    i.unit.name(),
                    words(i.kind)
                ))
            }
            Unit::Other(_) => Err(unsupported()),
        }
    }

    fn sensor(&mut self, unit: Unit) -> &mut Fault {
        match unit {
            Unit::Gps => &mut self.gps,
            Unit::Baro => &mut self.baro,
            Unit::Mag => &mut self.mag,
            Unit::Accel => &mut self.accel,
            _ => &mut self.gyro,
        }
    }

    /// The motors stopped under `CA_FAILURE_MODE` (bit i: motor i + 1): none while it is 0.
    pub fn stopped_motors(&self, ca_failure_mode: f64) -> u8 {
        if ca_failure_mode >= 0.5 {
            self.motors_off
        } else {
            0
        }
    }

    /// Whether any sensor is off or stuck (arming is refused, as PX4's preflight checks do).
    pub fn failed_sensor(&self) -> Option<&'static str> {
        [
            (self.gyro, "gyro"),
            (self.accel, "accel"),
            (self.mag, "mag"),
            (self.baro, "baro"),
            (self.gps, "gps"),
        ]
        .into_iter()
        .find(|(f, _)| f.unhealthy())
        .map(|(_, n)| n)
    }
}

fn words(kind: Kind) -> &'static str {
    match kind {
        Kind::Ok => "ok",
        Kind::Off => "off",
        Kind::Stuck => "stuck",
        Kind::Wrong => "wrong",
        _ => "failed",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn now() -> Reading {
        Reading {
            state: VehicleState::default(),
            specific_force: Vector3::new(0.0, 0.0, 9.81),
        }
    }

    fn inject(f: &mut Failures, unit: f32, kind: f32, instance: f32) -> Result<String, String> {
        let i = Injection::from_params([unit, kind, instance])?;
        f.inject(i, now()).map_err(|u| u.0)
    }

    #[test]
    fn motors_take_px4s_four_types_one_or_all() {
        let mut f = Failures::default();
        assert!(inject(&mut f, 101.0, 1.0, 2.0)
            .unwrap()
            .contains("motor 2 off"));
        assert_eq!(f.motors_off, 0b0010);
        // PX4 stops it only when the allocator handles failures (CA_FAILURE_MODE > 0).
        assert_eq!(f.stopped_motors(0.0), 0);
        assert_eq!(f.stopped_motors(1.0), 0b0010);
        inject(&mut f, 101.0, 2.0, 0.0).unwrap();
        assert_eq!(f.esc_blocked, 0b1111);
        inject(&mut f, 101.0, 4.0, 4.0).unwrap();
        assert_eq!(f.esc_wrong, 0b1000);
        inject(&mut f, 101.0, 0.0, 0.0).unwrap();
        assert_eq!(f, Failures::default());
        let before = f;
        assert!(
            inject(&mut f, 101.0, 3.0, 1.0).is_err(),
            "GARBAGE: unsupported"
        );
        assert!(inject(&mut f, 101.0, 1.0, 9.0).is_err(), "no motor 9");
        assert_eq!(f, before, "a refusal changes nothing");
    }

    #[test]
    fn sensors_go_off_stick_and_come_back() {
        let mut f = Failures::default();
        inject(&mut f, 4.0, 2.0, 0.0).unwrap();
        assert_eq!(f.gps, Fault::Stuck(now()));
        assert_eq!(f.failed_sensor(), Some("gps"));
        inject(&mut f, 4.0, 4.0, 0.0).unwrap();
        assert_eq!(f.gps, Fault::Wrong);
        assert_eq!(f.failed_sensor(), None, "a wrong GPS looks healthy");
        inject(&mut f, 0.0, 1.0, 0.0).unwrap();
        assert_eq!((f.gyro, f.failed_sensor()), (Fault::Off, Some("gyro")));
        assert!(
            inject(&mut f, 3.0, 4.0, 0.0).is_err(),
            "a wrong baro: unsupported"
        );
        inject(&mut f, 0.0, 0.0, 0.0).unwrap();
        inject(&mut f, 4.0, 0.0, 0.0).unwrap();
        assert_eq!(f, Failures::default());
    }

    #[test]
    fn the_battery_empties_for_instance_0_only() {
        let mut f = Failures::default();
        assert!(inject(&mut f, 100.0, 1.0, 1.0).is_err());
        assert!(!f.battery_empty);
        assert!(inject(&mut f, 100.0, 1.0, 0.0)
            .unwrap()
            .contains("battery empty"));
        assert!(f.battery_empty);
        assert!(inject(&mut f, 100.0, 2.0, 0.0).is_err());
        inject(&mut f, 100.0, 0.0, 0.0).unwrap();
        assert!(!f.battery_empty);
    }

    #[test]
    fn unknown_values_are_errors_and_other_units_unsupported() {
        assert!(Injection::from_params([42.0, 1.0, 0.0])
            .unwrap_err()
            .contains("unit 42"));
        assert!(Injection::from_params([4.0, 9.0, 0.0])
            .unwrap_err()
            .contains("type 9"));
        assert!(Injection::from_params([4.0, 1.0, f32::NAN]).is_err());
        assert!(Injection::from_params([4.0, 1.0, 1.5]).is_err());
        let mut f = Failures::default();
        assert!(
            inject(&mut f, 8.0, 1.0, 0.0).is_err(),
            "airspeed: nothing to fail"
        );
    }
}
