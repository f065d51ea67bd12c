//! What PX4's `simulator_mavlink` reads from a simulator, built from the simulator's state
//! with the airframe's sensor noise (`[px4_sensors]`), without I/O:
//! - HIL_SENSOR: accelerometer and gyro (FRD, m/s^2 and rad/s), magnetometer (FRD, gauss),
//!   barometer (hPa) and temperature (degC), with PX4's `fields_updated` bits;
//! - HIL_GPS: a 3D fix (lat/lon degE7, altitude mm, NED velocity cm/s);
//! - HIL_STATE_QUATERNION: the truth (what PX4 logs as ground truth).
//!
//! The magnetometer reads the Earth's field at PX4 SITL's default home (Zurich:
//! [`plant::sensors::EARTH_FIELD_NED`], declination 4.1 deg east, inclination 63.4 deg down,
//! 0.47 gauss), the barometer the standard atmosphere at the home's altitude plus the height.

use crate::simulator::Simulator;
use crate::Home;
use mavlink::dialects::common::*;
use nalgebra::Vector3;
use plant::sensors::{pressure_hpa, GpsFix};
use plant::Rng;
use protocol::airframe::Axes;
use protocol::frames;
use protocol::Px4Sensors;

/// HIL_SENSOR's `fields_updated` bits as PX4's `SensorSource` reads them.
pub mod bits {
    /// x, y, z acceleration.
    pub const ACCEL: u32 = 0b111;
    /// x, y, z angular rate.
    pub const GYRO: u32 = 0b11_1000;
    /// x, y, z magnetic field.
    pub const MAG: u32 = 0b1_1100_0000;
    /// Absolute pressure, pressure altitude and temperature.
    pub const BARO: u32 = 0b1_1010_0000_0000;
}

/// Air temperature the barometer reports, degC (ISA at sea level).
const TEMPERATURE_C: f32 = 15.0;

/// The noise drawn for the sensors, seeded (its own stream: the plant's gusts and noise are
/// untouched by it).
#[derive(Debug, Clone)]
pub struct SensorNoise {
    rng: Rng,
}

impl SensorNoise {
    /// A generator for `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: Rng::new(seed, 7),
        }
    }

    fn vec(&mut self, std: Axes) -> Vector3<f64> {
        match std {
            Axes::Same(0.0) => Vector3::zeros(),
            Axes::Same(s) => self.rng.normal3() * s,
            Axes::Each(s) => self.rng.normal3().component_mul(&Vector3::from(s)),
        }
    }

    fn scalar(&mut self, std: f64) -> f64 {
        if std == 0.0 {
            0.0
        } else {
            self.rng.normal() * std
        }
    }
}

/// HIL_SENSOR at simulated time `time_us` with the fields in `fields` (of [`bits`]) fresh; a
/// sensor failed off in the simulator is left out of `fields_updated`. `at_rest` (every motor
/// command zero) picks the IMU's noise at rest.
pub fn hil_sensor(
    sim: &Simulator,
    home: &Home,
    p: &Px4Sensors,
    noise: &mut SensorNoise,
    time_us: u64,
    fields: u32,
    at_rest: bool,
) -> HIL_SENSOR_DATA {
    let imu = sim.imu();
    let mut updated = fields;
    let mut take = |v: Option<Vector3<f64>>, bit: u32, std: Axes, n: &mut SensorNoise| match v {
        Some(v) if fields & bit != 0 => v + n.vec(std),
        _ => {
            updated &= !bit;
            Vector3::zeros()
        }
    };
    let (accel_noise, gyro_noise) = p.imu_noise(at_rest);
    let acc = take(imu.accel, bits::ACCEL, accel_noise, noise);
    let gyro = take(imu.gyro, bits::GYRO, gyro_noise, noise);
    let mag = take(imu.mag, bits::MAG, p.mag_noise, noise);
    let (pressure, alt) = match imu.baro_height {
        Some(h) if fields & bits::BARO != 0 => {
            let alt = home.altitude + h;
            (pressure_hpa(alt) + noise.scalar(p.baro_noise) / 100.0, alt)
        }
        _ => {
            updated &= !bits::BARO;
            (0.0, 0.0)
        }
    };
    HIL_SENSOR_DATA {
        time_usec: time_us,
        xacc: acc.x as f32,
        yacc: acc.y as f32,
        zacc: acc.z as f32,
        xgyro: gyro.x as f32,
        ygyro: gyro.y as f32,
        zgyro: gyro.z as f32,
        xmag: mag.x as f32,
        ymag: mag.y as f32,
        zmag: mag.z as f32,
        abs_pressure: pressure as f32,
        diff_pressure: 0.0,
        pressure_alt: alt as f32,
        temperature: TEMPERATURE_C,
        fields_updated: HilSensorUpdatedFlags::from_bits_truncate(updated),
        id: 0,
    }
}

/// Centimetres (or cm/s) of a value in metres, as MAVLink's 16-bit fields hold them.
fn cm(x: f64) -> i16 {
    (x * 100.0).round().clamp(-32_767.0, 32_767.0) as i16
}

/// HIL_GPS: a 3D fix with 10 satellites from the simulator's receiver (the same fix GPS_RAW_INT
/// reports: stuck or wrong as it is failed) plus the GPS noise.
pub fn hil_gps(
    fix: &GpsFix,
    home: &Home,
    p: &Px4Sensors,
    noise: &mut SensorNoise,
    time_us: u64,
) -> HIL_GPS_DATA {
    let pos = frames::enu_to_ned(&fix.position) + noise.vec(p.gps_position_noise);
    let v = frames::enu_to_ned(&fix.velocity) + noise.vec(p.gps_velocity_noise);
    let (lat, lon, alt) = home.global_int(&pos);
    let shift = frames::degrees_to_e7(fix.offset_degrees);
    let course = v.y.atan2(v.x).to_degrees().rem_euclid(360.0);
    let moving = v.xy().norm() > 0.05;
    HIL_GPS_DATA {
        time_usec: time_us,
        lat: lat.saturating_add(shift),
        lon: lon.saturating_add(shift),
        alt,
        eph: (p.gps_eph * 100.0).round().min(65_534.0) as u16,
        epv: (p.gps_epv * 100.0).round().min(65_534.0) as u16,
        vel: (v.xy().norm() * 100.0).round().min(65_534.0) as u16,
        vn: cm(v.x),
        ve: cm(v.y),
        vd: cm(v.z),
        cog: if moving {
            (course * 100.0).round().min(35_999.0) as u16
        } else {
            u16::MAX
        },
        fix_type: 3,
        satellites_visible: 10,
        id: 0,
        yaw: 0,
    }
}

/// HIL_STATE_QUATERNION: the true attitude (NED/FRD, `[w, x, y, z]`), body rates (FRD), the
/// position, the NED velocity (cm/s) and the specific force (FRD, mG).
pub fn hil_state_quaternion(
    sim: &Simulator,
    home: &Home,
    time_us: u64,
) -> HIL_STATE_QUATERNION_DATA {
    let s = sim.truth();
    let (lat, lon, alt) = home.global_int(&frames::enu_to_ned(&s.position));
    let v = frames::enu_to_ned(&s.velocity);
    let rates = frames::flu_to_frd(&s.body_rates);
    let acc = frames::flu_to_frd(&sim.specific_force()) / 9.806_65 * 1000.0;
    let mg = |x: f64| x.round().clamp(-32_767.0, 32_767.0) as i16;
    let airspeed = (v.norm() * 100.0).round().min(65_534.0) as u16;
    HIL_STATE_QUATERNION_DATA {
        time_usec: time_us,
        attitude_quaternion: frames::quat_to_wire(&frames::attitude_enu_flu_to_ned_frd(
            &s.attitude,
        )),
        rollspeed: rates.x as f32,
        pitchspeed: rates.y as f32,
        yawspeed: rates.z as f32,
        lat,
        lon,
        alt,
        vx: cm(v.x),
        vy: cm(v.y),
        vz: cm(v.z),
        ind_airspeed: airspeed,
        true_airspeed: airspeed,
        xacc: mg(acc.x),
        yacc: mg(acc.y),
        zacc: mg(acc.z),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Settings;
    use nalgebra::Vector4;

    fn at_rest() -> (Simulator, Settings) {
        let s = Settings::default();
        let mut sim = Simulator::new(&s);
        for _ in 0..10 {
            sim.step(&Vector4::zeros(), 1e-3, &s.battery);
        }
        (sim, s)
    }

    #[test]
    fn at_rest_the_accelerometer_reads_minus_g_on_z_frd_within_its_noise() {
        let (sim, s) = at_rest();
        let p = Px4Sensors::default();
        let mut noise = SensorNoise::new(1);
        let g = s.airframe.gravity;
        let n = 2000;
        let mut mean = Vector3::zeros();
        for _ in 0..n {
            let m = hil_sensor(&sim, &Home::default(), &p, &mut noise, 4000, u32::MAX, true);
            let a = Vector3::new(m.xacc, m.yacc, m.zacc).cast::<f64>();
            let std = p.accel_noise.each()[0];
            assert!((a - Vector3::new(0.0, 0.0, -g)).norm() < 6.0 * std, "{a}");
            mean += a / n as f64;
        }
        assert!((mean.z + g).abs() < 0.01, "{mean}");
        assert!(mean.xy().norm() < 0.01, "{mean}");
    }

    #[test]
    fn sihs_sensors_have_their_noise_on_each_axis_and_less_at_rest() {
        // px4-sih-quadx carries SIH's sensors: accelerometer noise 0.5, 1.7, 1.4 m/s^2 with
        // thrust, 0.1 at rest; GPS 0.2 m north and east, 0.5 m down.
        let (sim, _) = at_rest();
        let p = protocol::Airframe::named("px4-sih-quadx")
            .unwrap()
            .px4_sensors;
        let (home, mut noise) = (Home::default(), SensorNoise::new(3));
        let n = 4000;
        let std_of = |samples: &[Vector3<f64>]| {
            let mean = samples.iter().sum::<Vector3<f64>>() / samples.len() as f64;
            let var = samples
                .iter()
                .map(|s| (s - mean).component_mul(&(s - mean)))
                .sum::<Vector3<f64>>()
                / samples.len() as f64;
            var.map(f64::sqrt)
        };
        let accel = |rest: bool, noise: &mut SensorNoise| -> Vec<Vector3<f64>> {
            (0..n)
                .map(|_| {
                    let m = hil_sensor(&sim, &home, &p, noise, 0, u32::MAX, rest);
                    Vector3::new(m.xacc, m.yacc, m.zacc).cast::<f64>()
                })
                .collect()
        };
        let flying = std_of(&accel(false, &mut noise));
        let want = Vector3::new(0.5, 1.7, 1.4);
        assert!(
            (flying - want).abs().max() < 0.05 * 1.7,
            "{flying} vs {want}"
        );
        let resting = std_of(&accel(true, &mut noise));
        assert!(
            (resting - Vector3::repeat(0.1)).abs().max() < 0.01,
            "{resting}"
        );
        let gps: Vec<Vector3<f64>> = (0..n)
            .map(|_| {
                let g = hil_gps(&sim.gps().unwrap(), &home, &p, &mut noise, 0);
                let (north, east) =
                    home.local(frames::e7_to_degrees(g.lat), frames::e7_to_degrees(g.lon));
                Vector3::new(north, east, home.altitude - frames::mm_to_metres(g.alt))
            })
            .collect();
        let g = std_of(&gps);
        assert!((g - Vector3::new(0.2, 0.2, 0.5)).abs().max() < 0.03, "{g}");
    }

    #[test]
    fn fields_updated_says_which_sensors_are_fresh_and_drops_a_failed_one() {
        let (mut sim, _) = at_rest();
        let p = Px4Sensors::default();
        let mut noise = SensorNoise::new(1);
        let home = Home::default();
        let m = hil_sensor(
            &sim,
            &home,
            &p,
            &mut noise,
            0,
            bits::ACCEL | bits::GYRO,
            true,
        );
        assert_eq!(m.fields_updated.bits(), 0b11_1111);
        let all = bits::ACCEL | bits::GYRO | bits::MAG | bits::BARO;
        let m = hil_sensor(&sim, &home, &p, &mut noise, 0, all, true);
        assert_eq!(m.fields_updated.bits(), all);
        // At home's altitude the standard atmosphere, within the barometer's noise.
        assert!((m.abs_pressure as f64 - pressure_hpa(488.0)).abs() < 0.1);
        sim.inject(crate::failure::Injection {
            unit: crate::failure::Unit::Sensor(plant::sensors::Sensor::Baro),
            kind: crate::failure::Kind::Off,
            instance: 0,
        })
        .unwrap();
        let m = hil_sensor(&sim, &home, &p, &mut noise, 0, all, true);
        assert_eq!(m.fields_updated.bits(), all & !bits::BARO);
    }

    #[test]
    fn gps_and_truth_agree_with_the_plant_in_ned() {
        let (mut sim, _) = at_rest();
        sim.plant_mut().ground = None;
        // 10 m east, 20 m north, 5 m up, moving north at 2 m/s.
        sim.plant_mut().state.position = Vector3::new(10.0, 20.0, 5.0);
        sim.plant_mut().state.velocity = Vector3::new(0.0, 2.0, 0.0);
        let home = Home::default();
        let p = Px4Sensors::default();
        let gps = hil_gps(&sim.gps().unwrap(), &home, &p, &mut SensorNoise::new(1), 0);
        let (north, east) = home.local(
            frames::e7_to_degrees(gps.lat),
            frames::e7_to_degrees(gps.lon),
        );
        assert!((north - 20.0).abs() < 0.02 && (east - 10.0).abs() < 0.02);
        assert_eq!(gps.alt, 493_000);
        assert_eq!((gps.vn, gps.ve, gps.vd), (200, 0, 0));
        assert_eq!(gps.cog, 0, "north");
        assert_eq!((gps.fix_type, gps.eph), (3, 100));
        let t = hil_state_quaternion(&sim, &home, 0);
        assert_eq!((t.lat, t.lon, t.alt), (gps.lat, gps.lon, gps.alt));
        assert_eq!((t.vx, t.vy, t.vz), (200, 0, 0));
        // Facing east (ENU yaw 0) is NED yaw +90 deg: q = (cos 45, 0, 0, sin 45).
        let q = t.attitude_quaternion;
        assert!((q[0] - q[3]).abs() < 1e-6 && q[0] > 0.7, "{q:?}");
    }

    #[test]
    fn a_stuck_or_wrong_gps_reaches_hil_gps() {
        use crate::failure::{Injection, Kind, Unit};
        use plant::sensors::Sensor;
        let (mut sim, _) = at_rest();
        let home = Home::default();
        let p = Px4Sensors::default();
        let gps =
            |sim: &Simulator| hil_gps(&sim.gps().unwrap(), &home, &p, &mut SensorNoise::new(1), 0);
        let fail = |sim: &mut Simulator, kind| {
            let unit = Unit::Sensor(Sensor::Gps);
            sim.inject(Injection {
                unit,
                kind,
                instance: 0,
            })
            .unwrap();
        };
        let here = gps(&sim);
        fail(&mut sim, Kind::Stuck);
        sim.plant_mut().ground = None;
        sim.plant_mut().state.position = Vector3::new(30.0, 40.0, 10.0);
        assert_eq!(gps(&sim).lat, here.lat, "stuck where it was");
        assert_eq!(gps(&sim).alt, here.alt);
        fail(&mut sim, Kind::Ok);
        let right = gps(&sim);
        assert_ne!(
            right.lat, here.lat,
            "working again, it reads where the vehicle is"
        );
        fail(&mut sim, Kind::Wrong);
        let wrong = gps(&sim);
        // PX4's wrong GPS: 1 deg off in latitude and longitude, 100 m up, (+5, -8, +2) m/s
        // (the same noise drawn for both).
        assert_eq!(wrong.lat - right.lat, frames::degrees_to_e7(1.0));
        assert_eq!(wrong.lon - right.lon, frames::degrees_to_e7(1.0));
        assert_eq!(wrong.alt - right.alt, 100_000);
        let dv = (
            wrong.vn - right.vn,
            wrong.ve - right.ve,
            wrong.vd - right.vd,
        );
        assert_eq!(dv, (500, -800, 200));
        fail(&mut sim, Kind::Off);
        assert_eq!(sim.gps(), None, "off: no HIL_GPS at all");
    }
}
