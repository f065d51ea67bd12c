//! Failure injection as PX4 SITL takes it: which failures exist, which a unit accepts, and the
//! words PX4 says for each. No I/O, no clock and no wire format: the endpoint's command parser
//! reads MAV_CMD_INJECT_FAILURE into an [`Injection`], and the vehicle hands it to the part that
//! owns the failed thing, as PX4 splits it:
//! - the sensors (GPS, baro, magnetometer, accelerometer, gyro: OK, OFF, STUCK; GPS WRONG too, as
//!   PX4's SITL simulator bridge `SimulatorMavlink` takes them) and the battery (OK, OFF: forced
//!   empty, instance 0 only, PX4's battery simulator) are the simulator's
//!   ([`crate::simulator::Simulator::inject`]);
//! - the motors (OK, OFF, STUCK: ESC telemetry blocked, WRONG: ESC telemetry scaled) are the
//!   flight stack's, as they are PX4's commander's failure injector ([`MotorFailures`]); an OFF
//!   motor stops only when `CA_FAILURE_MODE` > 0, the allocator's rule.
//!
//! PX4 (main 02e73e3, measured in SITL with SIH) answers DENIED while `SYS_FAILURE_EN` is 0
//! (SITL's default is 1). Anything else of a known unit is UNSUPPORTED.

use plant::sensors::Sensor;

/// What fails (MAVLink's FAILURE_UNIT, by PX4's names).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// A sensor.
    Sensor(Sensor),
    /// SYSTEM_BATTERY.
    Battery,
    /// SYSTEM_MOTOR.
    Motor,
    /// Any other known unit, by its number (optical flow, VIO, distance sensor, airspeed, servo,
    /// avoidance, RC signal, MAVLink signal): nothing of it to fail here.
    Other(u8),
}

impl Unit {
    /// The name a scenario and the STATUSTEXT use (`failure` of PX4's shell).
    pub fn name(self) -> &'static str {
        match self {
            Unit::Sensor(s) => s.name(),
            Unit::Battery => "battery",
            Unit::Motor => "motor",
            Unit::Other(_) => "unit",
        }
    }
}

/// How it fails (MAVLink's FAILURE_TYPE).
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
    /// PX4's word for the failure in its log line.
    pub fn words(self) -> &'static str {
        match self {
            Kind::Ok => "ok",
            Kind::Off => "off",
            Kind::Stuck => "stuck",
            Kind::Wrong => "wrong",
            _ => "failed",
        }
    }
}

/// One failure injection, checked: unit, type, and instance (0 = all, else 1-based).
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
    /// Why this injection is not carried out (PX4's words).
    pub fn unsupported(&self) -> Unsupported {
        Unsupported(format!(
            "CMD_INJECT_FAILURE: {} failure {:?} unsupported",
            self.unit.name(),
            self.kind
        ))
    }
}

/// Why an injection was not carried out: UNSUPPORTED.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Unsupported(pub String);

/// Rotors 1 to 4 as a bit mask.
const MOTORS: u8 = 0b1111;

/// The motors' failures, which PX4's commander injects (bit i: motor i + 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MotorFailures {
    /// Motors told to stop; they stop when `CA_FAILURE_MODE` > 0 ([`MotorFailures::stopped`]).
    pub off: u8,
    /// Motors whose ESC telemetry is blocked (all zero).
    pub esc_blocked: u8,
    /// Motors whose ESC telemetry is wrong (rpm x 10, voltage and current x 0.1).
    pub esc_wrong: u8,
}

impl MotorFailures {
    /// Applies a motor injection; what PX4 does not support is refused and changes nothing.
    /// Returns what to say (PX4's log words).
    pub fn inject(&mut self, i: Injection) -> Result<String, Unsupported> {
        let mask = match (i.unit, i.instance) {
            (Unit::Motor, 0) => MOTORS,
            (Unit::Motor, n @ 1..=4) => 1 << (n - 1),
            _ => return Err(i.unsupported()),
        };
        match i.kind {
            Kind::Ok => {
                self.off &= !mask;
                self.esc_blocked &= !mask;
                self.esc_wrong &= !mask;
            }
            Kind::Off => self.off |= mask,
            Kind::Stuck => self.esc_blocked |= mask,
            Kind::Wrong => self.esc_wrong |= mask,
            _ => return Err(i.unsupported()),
        }
        let which = match i.instance {
            0 => "all".to_string(),
            n => n.to_string(),
        };
        Ok(format!(
            "CMD_INJECT_FAILURE, motor {which} {}",
            i.kind.words()
        ))
    }

    /// The motors the allocator stops under `CA_FAILURE_MODE` (bit i: motor i + 1): none while
    /// it is 0.
    pub fn stopped(&self, ca_failure_mode: f64) -> u8 {
        if ca_failure_mode >= 0.5 {
            self.off
        } else {
            0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn motor(kind: Kind, instance: u8) -> Injection {
        Injection {
            unit: Unit::Motor,
            kind,
            instance,
        }
    }

    #[test]
    fn motors_take_px4s_four_types_one_or_all() {
        let mut f = MotorFailures::default();
        assert!(f
            .inject(motor(Kind::Off, 2))
            .unwrap()
            .contains("motor 2 off"));
        assert_eq!(f.off, 0b0010);
        // PX4 stops it only when the allocator handles failures (CA_FAILURE_MODE > 0).
        assert_eq!(f.stopped(0.0), 0);
        assert_eq!(f.stopped(1.0), 0b0010);
        f.inject(motor(Kind::Stuck, 0)).unwrap();
        assert_eq!(f.esc_blocked, 0b1111);
        f.inject(motor(Kind::Wrong, 4)).unwrap();
        assert_eq!(f.esc_wrong, 0b1000);
        f.inject(motor(Kind::Ok, 0)).unwrap();
        assert_eq!(f, MotorFailures::default());
        let before = f;
        assert!(
            f.inject(motor(Kind::Garbage, 1)).is_err(),
            "GARBAGE: unsupported"
        );
        assert!(f.inject(motor(Kind::Off, 9)).is_err(), "no motor 9");
        let battery = Injection {
            unit: Unit::Battery,
            ..motor(Kind::Off, 0)
        };
        assert!(f.inject(battery).is_err(), "not a motor");
        assert_eq!(f, before, "a refusal changes nothing");
    }

    #[test]
    fn names_are_px4s() {
        assert_eq!(Unit::Sensor(Sensor::Gps).name(), "gps");
        assert_eq!(Unit::Other(8).name(), "unit");
        let i = Injection {
            unit: Unit::Sensor(Sensor::Baro),
            kind: Kind::Wrong,
            instance: 0,
        };
        assert_eq!(
            i.unsupported().0,
            "CMD_INJECT_FAILURE: baro failure Wrong unsupported"
        );
    }
}
