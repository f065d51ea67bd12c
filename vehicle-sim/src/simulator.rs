//! The simulator: the plant of eqs. (1)-(7) with its environment (the ground, wind and gusts),
//! the sensors, the battery and the failures injected into them. It takes rotor commands and
//! time, and gives the true state and what the sensors measure. It has no modes, no loops and
//! no MAVLink: a flight stack (ours in [`crate::stack`], or PX4 over its simulator interface)
//! reads its measurements and gives it rotor commands.
//!
//! Frames: the truth and the estimate are in the paper's frames (ENU world, FLU body); the IMU
//! and magnetometer read in the body frame FRD, as a real sensor (and MAVLink) does, converted
//! by `protocol::frames`.

use crate::battery::{rotor_power, Battery};
use crate::failure::{Failures, Fault, Reading};
use crate::params::Settings;
use crate::plant::{Contact, Ground, Plant, Sensors, State};
use nalgebra::{Vector3, Vector4};
use protocol::frames;
use protocol::VehicleState;

/// The Earth's magnetic field near Zurich, gauss, NED (what the magnetometer reads, turned into
/// the body frame).
pub const EARTH_FIELD_NED: [f64; 3] = [0.21, 0.015, 0.42];

/// The standard atmosphere's pressure at `altitude` m above mean sea level, hPa (what the
/// barometer reads at the home's altitude plus its height).
pub fn pressure_hpa(altitude: f64) -> f64 {
    1013.25 * (1.0f64 - 2.25577e-5 * altitude).powf(5.25588)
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
    /// Height above home the barometer reads, m (its pressure is the standard atmosphere's at
    /// the home altitude plus this).
    pub baro_height: Option<f64>,
}

/// The simulated world of one vehicle.
#[derive(Debug, Clone)]
pub struct Simulator {
    /// The plant (state, airframe, ground, gusts, time).
    pub plant: Plant,
    /// What is failed (MAV_CMD_INJECT_FAILURE): an empty battery here, the sensors' faults in
    /// what they read.
    pub failures: Failures,
    sensors: Sensors,
    measured: VehicleState,
    battery: Battery,
    /// On the ground after the last step (the ground's contact).
    landed: bool,
}

impl Simulator {
    /// The plant standing on the ground at the origin with a full battery, as `settings` say
    /// (airframe, seed, the ground's hard-impact speed, the battery).
    pub fn new(settings: &Settings) -> Self {
        let mut plant = Plant::new(settings.airframe.clone())
            .with_ground()
            .with_seed(settings.simulation.seed);
        plant.ground = Some(Ground {
            hard_impact_speed: settings.simulation.hard_impact_speed,
            ..Ground::default()
        });
        Self {
            plant,
            failures: Failures::default(),
            sensors: Sensors::new(settings.simulation.seed),
            measured: VehicleState::default(),
            battery: Battery::full(&settings.battery),
            landed: true,
        }
    }

    /// Applies changed settings (after a parameter write), keeping the state.
    pub fn apply(&mut self, settings: &Settings) {
        self.plant.set_airframe(settings.airframe.clone());
        if let Some(g) = &mut self.plant.ground {
            g.hard_impact_speed = settings.simulation.hard_impact_speed;
        }
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.plant.time
    }

    /// The true state.
    pub fn truth(&self) -> &State {
        &self.plant.state
    }

    /// On the ground (resting on it, or touched down at the last step)?
    pub fn landed(&self) -> bool {
        self.landed
    }

    /// The battery.
    pub fn battery(&self) -> &Battery {
        &self.battery
    }

    /// The state as the sensors measure it: the truth plus the airframe's `sensor_noise`
    /// (drawn once per step). Exactly the truth when the airframe has none.
    pub fn measured(&self) -> VehicleState {
        if self.plant.airframe.sensor_noise.is_zero() {
            self.plant.state.observed(self.time())
        } else {
            self.measured
        }
    }

    /// Specific force (what an accelerometer reads), body FLU, m/s^2: on the ground the ground
    /// carries the weight; in the air, the acceleration of eqs. (3) (with drag) less gravity,
    /// seen in the body frame.
    pub fn specific_force(&self) -> Vector3<f64> {
        let a = &self.plant.airframe;
        let s = &self.plant.state;
        let accel = if self.landed {
            Vector3::zeros()
        } else {
            crate::plant::derivative(s, &s.rotor_speeds, a, &self.plant.wind()).velocity
        };
        s.attitude.inverse() * (accel + Vector3::z() * a.gravity)
    }

    /// What the failure injection reads as "now" (a sensor that sticks keeps it).
    pub fn reading(&self) -> Reading {
        Reading {
            state: self.measured(),
            specific_force: self.specific_force(),
        }
    }

    /// The IMU, magnetometer and barometer now, in the body frame FRD: each reads now, what it
    /// read when it stuck, or nothing when it is off.
    pub fn imu(&self) -> Imu {
        let now = self.reading();
        let read = |fault: Fault| match fault {
            Fault::Stuck(r) => Some(r),
            Fault::Off => None,
            _ => Some(now),
        };
        let f = &self.failures;
        Imu {
            accel: read(f.accel).map(|r| frames::flu_to_frd(&r.specific_force)),
            gyro: read(f.gyro).map(|r| frames::flu_to_frd(&r.state.body_rates)),
            mag: read(f.mag).map(|r| {
                frames::attitude_enu_flu_to_ned_frd(&r.state.attitude).inverse()
                    * Vector3::from(EARTH_FIELD_NED)
            }),
            baro_height: read(f.baro).map(|r| r.state.position.z),
        }
    }

    /// One step of `dt` seconds under the rotor-speed commands `w_cmd` (rad/s, held over the
    /// step): the plant (RK4, gusts, the ground), the sensors' next measurement, the battery
    /// drained by the rotors' power. Returns the ground contact of the step.
    pub fn step(&mut self, w_cmd: &Vector4<f64>, dt: f64, settings: &Settings) -> Contact {
        let contact = self.plant.step(w_cmd, dt);
        self.landed = !matches!(contact, Contact::Airborne);
        let noise = self.plant.airframe.sensor_noise;
        if !noise.is_zero() {
            let truth = self.plant.state.observed(self.plant.time);
            self.measured = self.sensors.measure(&truth, &noise, dt);
        }
        let power = rotor_power(
            self.plant.airframe.drag_torque_coefficient,
            &self.plant.state.rotor_speeds,
        );
        self.battery.step(&settings.battery, power, dt);
        if self.failures.battery_empty {
            self.battery.empty(&settings.battery);
        }
        contact
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::{derivative, integrator};

    #[test]
    fn the_imu_at_rest_reads_minus_g_on_z_in_frd() {
        let s = Settings::default();
        let mut sim = Simulator::new(&s);
        for _ in 0..100 {
            sim.step(&Vector4::zeros(), 1e-3, &s);
        }
        let imu = sim.imu();
        let g = s.airframe.gravity;
        let a = imu.accel.unwrap();
        assert!((a - Vector3::new(0.0, 0.0, -g)).norm() < 1e-12, "{a}");
        assert_eq!(imu.gyro.unwrap(), Vector3::zeros());
        // Level and facing east (ENU yaw 0): the field's north component lies along the body's
        // -y (FRD right points south), its down component along +z.
        let m = imu.mag.unwrap();
        assert!((m - Vector3::new(0.015, -0.21, 0.42)).norm() < 1e-12, "{m}");
        assert_eq!(imu.baro_height, Some(0.0));
        assert!(sim.landed());
    }

    #[test]
    fn a_hover_with_constant_rotor_commands_matches_the_papers_plant() {
        // The simulator in free air (no ground under it) against eqs. (1)-(7) integrated
        // directly by RK4: the same state to the last bit, and at the hover speed it stays.
        let s = Settings::default();
        let mut sim = Simulator::new(&s);
        sim.plant.ground = None;
        sim.plant.state.position = Vector3::new(0.0, 0.0, 10.0);
        let w = Vector4::repeat(s.airframe.hover_rotor_speed());
        let mut reference = sim.plant.state;
        let wind = Vector3::from(s.airframe.wind);
        for _ in 0..2000 {
            sim.step(&w, 1e-3, &s);
            if s.airframe.motor_time_constant == 0.0 {
                reference.rotor_speeds = w;
            }
            reference =
                integrator::rk4(&reference, 1e-3, |x| derivative(x, &w, &s.airframe, &wind));
        }
        assert_eq!(*sim.truth(), reference);
        let p = sim.truth().position;
        assert!((p - Vector3::new(0.0, 0.0, 10.0)).norm() < 1e-6, "{p}");
        assert!(!sim.landed());
        assert!(
            sim.battery().remaining(&s.battery) < 1.0,
            "the rotors drained it"
        );
        // In the air at hover the accelerometer reads the thrust: g up the body axis.
        let a = sim.imu().accel.unwrap();
        assert!((a.z + s.airframe.gravity).abs() < 1e-6, "{a}");
    }

    #[test]
    fn an_injected_sensor_failure_silences_only_that_sensor() {
        let s = Settings::default();
        let mut sim = Simulator::new(&s);
        sim.failures.baro = Fault::Off;
        let imu = sim.imu();
        assert_eq!(imu.baro_height, None);
        assert!(imu.accel.is_some() && imu.gyro.is_some() && imu.mag.is_some());
    }

    #[test]
    fn noise_is_measured_and_the_truth_is_untouched() {
        let mut s = Settings::default();
        s.airframe.sensor_noise.position = 0.5;
        let mut sim = Simulator::new(&s);
        sim.step(&Vector4::zeros(), 1e-3, &s);
        assert_eq!(sim.truth().position, Vector3::zeros());
        assert!(sim.measured().position.norm() > 0.0);
    }
}
