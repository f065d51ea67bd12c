//! The sensors: accelerometer, gyroscope, magnetometer, barometer and GPS, read from the state
//! the plant is in, each with the failure effects PX4's SITL simulator bridge gives it: working,
//! off (it reads nothing), stuck (it repeats what it read when it stuck) or, for the GPS, wrong.
//! No I/O and no clock: the caller says what is failed, and reads.
//!
//! Frames: the IMU and the magnetometer read in the body frame FRD, as a real sensor does
//! (converted by [`crate::frames`]); the GPS fix is in the paper's world frame (ENU, m from the
//! local origin), and the endpoint that reports it turns it into degrees.

use crate::frames;
use crate::VehicleState;
use nalgebra::Vector3;

/// The Earth's magnetic field near Zurich, gauss, NED (what the magnetometer reads, turned into
/// the body frame): PX4 SITL's default home, declination 4.1 deg east, inclination 63.4 deg down,
/// 0.47 gauss.
pub const EARTH_FIELD_NED: [f64; 3] = [0.21, 0.015, 0.42];

/// What a wrong GPS adds, as PX4's SITL bridge (`SimulatorMavlink`) does: 1 deg to the latitude
/// and the longitude, deg.
pub const WRONG_GPS_DEGREES: f64 = 1.0;
/// What a wrong GPS adds to the altitude, m.
pub const WRONG_GPS_ALTITUDE: f64 = 100.0;
/// What a wrong GPS adds to the velocity, m/s, NED.
pub const WRONG_GPS_VELOCITY_NED: [f64; 3] = [5.0, -8.0, 2.0];

/// The standard atmosphere's pressure at `altitude` m above mean sea level, hPa (what the
/// barometer reads at the home's altitude plus its height).
pub fn pressure_hpa(altitude: f64) -> f64 {
    1013.25 * (1.0f64 - 2.25577e-5 * altitude).powf(5.25588)
}

/// One of the sensors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sensor {
    /// Gyroscope.
    Gyro,
    /// Accelerometer.
    Accel,
    /// Magnetometer.
    Mag,
    /// Barometer.
    Baro,
    /// GPS receiver.
    Gps,
}

impl Sensor {
    /// Every sensor, in the order PX4's preflight checks name them.
    pub const ALL: [Sensor; 5] = [
        Sensor::Gyro,
        Sensor::Accel,
        Sensor::Mag,
        Sensor::Baro,
        Sensor::Gps,
    ];

    /// Its name, as PX4's `failure` command spells it.
    pub fn name(self) -> &'static str {
        match self {
            Sensor::Gyro => "gyro",
            Sensor::Accel => "accel",
            Sensor::Mag => "mag",
            Sensor::Baro => "baro",
            Sensor::Gps => "gps",
        }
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

/// A sensor's failure.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Fault {
    /// Working.
    #[default]
    Ok,
    /// Sends nothing: reported missing and unhealthy.
    Off,
    /// Repeats the reading it had when it stuck.
    Stuck(Reading),
    /// Reports a wrong value (the GPS only: [`WRONG_GPS_DEGREES`] and the rest).
    Wrong,
}

impl Fault {
    /// Off or stuck: what PX4's sensor checks mark unhealthy (a wrong GPS looks healthy).
    pub fn unhealthy(&self) -> bool {
        matches!(self, Fault::Off | Fault::Stuck(_))
    }
}

/// What each sensor's failure is now.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Faults {
    /// Gyroscope.
    pub gyro: Fault,
    /// Accelerometer.
    pub accel: Fault,
    /// Magnetometer.
    pub mag: Fault,
    /// Barometer.
    pub baro: Fault,
    /// GPS.
    pub gps: Fault,
}

impl Faults {
    /// The failure of `sensor`.
    pub fn of(&self, sensor: Sensor) -> Fault {
        match sensor {
            Sensor::Gyro => self.gyro,
            Sensor::Accel => self.accel,
            Sensor::Mag => self.mag,
            Sensor::Baro => self.baro,
            Sensor::Gps => self.gps,
        }
    }

    /// Sets the failure of `sensor`; only the GPS can be wrong (`false`, and nothing changes,
    /// for another).
    pub fn set(&mut self, sensor: Sensor, fault: Fault) -> bool {
        if fault == Fault::Wrong && sensor != Sensor::Gps {
            return false;
        }
        *match sensor {
            Sensor::Gyro => &mut self.gyro,
            Sensor::Accel => &mut self.accel,
            Sensor::Mag => &mut self.mag,
            Sensor::Baro => &mut self.baro,
            Sensor::Gps => &mut self.gps,
        } = fault;
        true
    }

    /// The first sensor that is off or stuck (what PX4's preflight checks refuse arming for).
    pub fn unhealthy(&self) -> Option<Sensor> {
        Sensor::ALL.into_iter().find(|&s| self.of(s).unhealthy())
    }
}

/// One reading of the inertial and air-data sensors, each `None` while it is failed off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Imu {
    /// Specific force, body FRD, m/s^2 (at rest, level: `(0, 0, -g)`).
    pub accel: Option<Vector3<f64>>,
    /// Body rates, FRD, rad/s.
    pub gyro: Option<Vector3<f64>>,
    /// The Earth's field in the body frame FRD, gauss.
    pub mag: Option<Vector3<f64>>,
    /// Height above the local origin the barometer reads, m (its pressure is the standard
    /// atmosphere's at the origin's altitude plus this: [`pressure_hpa`]).
    pub baro_height: Option<f64>,
}

/// A GPS fix, in the paper's world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsFix {
    /// Position, m, ENU, from the local origin (a wrong GPS: [`WRONG_GPS_ALTITUDE`] higher).
    pub position: Vector3<f64>,
    /// Velocity, m/s, ENU.
    pub velocity: Vector3<f64>,
    /// Degrees added to the latitude and the longitude the receiver reports, deg (0, or
    /// [`WRONG_GPS_DEGREES`]).
    pub offset_degrees: f64,
}

/// What each sensor reads given `now` and `faults`: now, what it read when it stuck, or
/// nothing when it is off.
fn read(fault: Fault, now: &Reading) -> Option<Reading> {
    match fault {
        Fault::Stuck(r) => Some(r),
        Fault::Off => None,
        Fault::Ok | Fault::Wrong => Some(*now),
    }
}

/// The IMU, magnetometer and barometer for the reading `now` under `faults`, body FRD.
pub fn imu(now: &Reading, faults: &Faults) -> Imu {
    Imu {
        accel: read(faults.accel, now).map(|r| frames::flu_to_frd(&r.specific_force)),
        gyro: read(faults.gyro, now).map(|r| frames::flu_to_frd(&r.state.body_rates)),
        mag: read(faults.mag, now).map(|r| {
            frames::attitude_enu_flu_to_ned_frd(&r.state.attitude).inverse()
                * Vector3::from(EARTH_FIELD_NED)
        }),
        baro_height: read(faults.baro, now).map(|r| r.state.position.z),
    }
}

/// The GPS fix for the measured state `now` under `fault`: `None` while it is off; the fix it
/// had when it stuck; with a wrong GPS, PX4's offsets.
pub fn gps(now: &VehicleState, fault: Fault) -> Option<GpsFix> {
    let state = match fault {
        Fault::Stuck(r) => r.state,
        Fault::Off => return None,
        Fault::Ok | Fault::Wrong => *now,
    };
    let mut fix = GpsFix {
        position: state.position,
        velocity: state.velocity,
        offset_degrees: 0.0,
    };
    if fault == Fault::Wrong {
        fix.position.z += WRONG_GPS_ALTITUDE;
        fix.velocity += frames::ned_to_enu(&Vector3::from(WRONG_GPS_VELOCITY_NED));
        fix.offset_degrees = WRONG_GPS_DEGREES;
    }
    Some(fix)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn now() -> Reading {
        Reading {
            state: VehicleState {
                position: Vector3::new(1.0, 2.0, 3.0),
                velocity: Vector3::new(0.5, 0.0, 0.0),
                ..VehicleState::default()
            },
            specific_force: Vector3::new(0.0, 0.0, 9.81),
        }
    }

    #[test]
    fn a_stuck_sensor_repeats_and_an_off_one_reads_nothing() {
        let then = now();
        let mut later = now();
        later.state.position.z = 10.0;
        later.specific_force.z = 20.0;
        let mut f = Faults::default();
        f.set(Sensor::Baro, Fault::Stuck(then));
        f.set(Sensor::Accel, Fault::Off);
        let i = imu(&later, &f);
        assert_eq!(i.baro_height, Some(3.0));
        assert_eq!(i.accel, None);
        // FLU's up is FRD's down.
        assert_eq!(i.gyro, Some(Vector3::zeros()));
        assert_eq!(f.unhealthy(), Some(Sensor::Accel));
    }

    #[test]
    fn a_wrong_gps_is_off_by_px4s_offsets_and_looks_healthy() {
        let mut f = Faults::default();
        assert!(f.set(Sensor::Gps, Fault::Wrong));
        assert!(
            !f.set(Sensor::Baro, Fault::Wrong),
            "only the GPS is ever wrong"
        );
        assert_eq!(f.unhealthy(), None);
        let fix = gps(&now().state, f.gps).unwrap();
        assert_eq!(fix.offset_degrees, 1.0);
        assert_eq!(fix.position, Vector3::new(1.0, 2.0, 103.0));
        // (+5 north, -8 east, +2 down) NED is (-8 east, +5 north, -2 up) ENU.
        assert_eq!(fix.velocity, Vector3::new(0.5 - 8.0, 5.0, -2.0));
        assert_eq!(gps(&now().state, Fault::Off), None);
        let mut moved = now();
        moved.state.position.x = 50.0;
        let stuck = gps(&moved.state, Fault::Stuck(now())).unwrap();
        assert_eq!(stuck.position, now().state.position);
    }

    #[test]
    fn the_barometer_reads_the_standard_atmosphere() {
        assert!((pressure_hpa(0.0) - 1013.25).abs() < 1e-9);
        // ISA at 1000 m: 898.7 hPa.
        assert!((pressure_hpa(1000.0) - 898.75).abs() < 0.1);
    }
}
