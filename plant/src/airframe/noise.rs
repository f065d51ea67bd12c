//! The airframe's noise: the measured state's ([`SensorNoise`], what the offboard's
//! reproduction and vehicle-sim's own stack read) and that of the sensors an external flight
//! stack reads ([`Px4Sensors`]: PX4 over its simulator interface), each validated.

use crate::Error;
use serde::{Deserialize, Serialize};

/// The rates and noise of the sensors sent to an external flight stack (HIL_SENSOR, HIL_GPS),
/// by default those of PX4's SITL with Gazebo Classic's Iris: the IMU at PX4's SITL
/// `IMU_INTEG_RATE` (250 Hz), the magnetometer at 100 Hz, the barometer at 50 Hz, the GPS at
/// 5 Hz; white Gaussian noise of the standard deviation each sensor's noise density gives at its
/// rate (the IMU plugin's 0.00637 m/s^2/sqrt(Hz) and 0.000873 rad/s/sqrt(Hz), the
/// magnetometer's 0.0004 gauss/sqrt(Hz)), the barometer's 1 Pa. Their slow bias walks are not
/// modelled.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Px4Sensors {
    /// HIL_SENSOR's accelerometer and gyro, Hz; also the lockstep step (`1 / imu_hz`).
    pub imu_hz: f64,
    /// Magnetometer, Hz.
    pub mag_hz: f64,
    /// Barometer (and temperature), Hz.
    pub baro_hz: f64,
    /// HIL_GPS, Hz.
    pub gps_hz: f64,
    /// Accelerometer noise, FRD, m/s^2: one value for every axis or `[x, y, z]`.
    pub accel_noise: Axes,
    /// Gyro noise, FRD, rad/s.
    pub gyro_noise: Axes,
    /// The accelerometer's noise while every motor command is zero (SIH's lower noise at
    /// rest); `accel_noise` if not given.
    pub accel_noise_at_rest: Option<Axes>,
    /// The gyro's noise while every motor command is zero; `gyro_noise` if not given.
    pub gyro_noise_at_rest: Option<Axes>,
    /// Magnetometer noise, FRD, gauss.
    pub mag_noise: Axes,
    /// Barometer noise, Pa.
    pub baro_noise: f64,
    /// GPS position noise, NED, m (the fix reports `gps_eph` all the same).
    pub gps_position_noise: Axes,
    /// GPS velocity noise, NED, m/s.
    pub gps_velocity_noise: Axes,
    /// The horizontal accuracy HIL_GPS reports, m (Gazebo's 1 m).
    pub gps_eph: f64,
    /// The vertical accuracy HIL_GPS reports, m.
    pub gps_epv: f64,
}

impl Default for Px4Sensors {
    fn default() -> Self {
        Self {
            imu_hz: 250.0,
            mag_hz: 100.0,
            baro_hz: 50.0,
            gps_hz: 5.0,
            accel_noise: Axes::Same(0.00637 * 250f64.sqrt()),
            gyro_noise: Axes::Same(0.000_872_664_6 * 250f64.sqrt()),
            accel_noise_at_rest: None,
            gyro_noise_at_rest: None,
            mag_noise: Axes::Same(0.0004 * 100f64.sqrt()),
            baro_noise: 1.0,
            gps_position_noise: Axes::Same(0.0),
            gps_velocity_noise: Axes::Same(0.0),
            gps_eph: 1.0,
            gps_epv: 1.0,
        }
    }
}

/// A noise level on three axes: one standard deviation for every axis (`0.1`), or one each
/// (`[0.5, 1.7, 1.4]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Axes {
    /// The same on every axis.
    Same(f64),
    /// x, y, z.
    Each([f64; 3]),
}

impl Axes {
    /// The three axes' values.
    pub fn each(self) -> [f64; 3] {
        match self {
            Axes::Same(v) => [v; 3],
            Axes::Each(v) => v,
        }
    }
}

impl Px4Sensors {
    /// The accelerometer's and the gyro's noise, at rest (every motor command zero) or not.
    pub fn imu_noise(&self, at_rest: bool) -> (Axes, Axes) {
        if at_rest {
            (
                self.accel_noise_at_rest.unwrap_or(self.accel_noise),
                self.gyro_noise_at_rest.unwrap_or(self.gyro_noise),
            )
        } else {
            (self.accel_noise, self.gyro_noise)
        }
    }

    /// Checks the rates are within [1, 10000] Hz and the noise finite and not negative.
    pub fn validate(&self) -> Result<(), Error> {
        let p = self;
        for (name, v) in [
            ("px4_sensors.imu_hz", p.imu_hz),
            ("px4_sensors.mag_hz", p.mag_hz),
            ("px4_sensors.baro_hz", p.baro_hz),
            ("px4_sensors.gps_hz", p.gps_hz),
        ] {
            if !(v.is_finite() && (1.0..=10_000.0).contains(&v)) {
                return Err(Error::Airframe(format!(
                    "{name} must be within [1, 10000] Hz, got {v}"
                )));
            }
        }
        let rest = |a: Option<Axes>, or: Axes| a.unwrap_or(or).each();
        let axes = [
            ("px4_sensors.accel_noise", p.accel_noise.each()),
            ("px4_sensors.gyro_noise", p.gyro_noise.each()),
            (
                "px4_sensors.accel_noise_at_rest",
                rest(p.accel_noise_at_rest, p.accel_noise),
            ),
            (
                "px4_sensors.gyro_noise_at_rest",
                rest(p.gyro_noise_at_rest, p.gyro_noise),
            ),
            ("px4_sensors.mag_noise", p.mag_noise.each()),
            (
                "px4_sensors.gps_position_noise",
                p.gps_position_noise.each(),
            ),
            (
                "px4_sensors.gps_velocity_noise",
                p.gps_velocity_noise.each(),
            ),
        ];
        for (name, v) in axes {
            if v.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(Error::Airframe(format!(
                    "{name} must be finite and >= 0 on every axis, got {v:?}"
                )));
            }
        }
        for (name, v) in [
            ("px4_sensors.baro_noise", p.baro_noise),
            ("px4_sensors.gps_eph", p.gps_eph),
            ("px4_sensors.gps_epv", p.gps_epv),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::Airframe(format!(
                    "{name} must be finite and >= 0, got {v}"
                )));
            }
        }
        Ok(())
    }
}

/// Standard deviations of additive Gaussian noise on each measured state component, drawn once
/// per measurement (per physics step in vehicle-sim, per control sample in `reproduce`): white
/// by default, or with `correlation_time > 0` a first-order Gauss-Markov process of that time
/// constant (what an estimator's error looks like: PX4 EKF2's on SIH has a few seconds). All 0
/// (perfect measurement, the paper) by default.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorNoise {
    /// Position, each ENU axis, m.
    pub position: f64,
    /// Velocity, each ENU axis, m/s.
    pub velocity: f64,
    /// Attitude, each axis of a small body-frame rotation applied to the true attitude, rad.
    pub attitude: f64,
    /// Body rates, each FLU axis, rad/s.
    pub body_rates: f64,
    /// Correlation time of the position, velocity and attitude errors, s; 0 = white noise. Body
    /// rates stay white (a gyro's noise is).
    pub correlation_time: f64,
}

impl SensorNoise {
    /// No noise at all.
    pub fn is_zero(&self) -> bool {
        self.position == 0.0
            && self.velocity == 0.0
            && self.attitude == 0.0
            && self.body_rates == 0.0
    }
}
