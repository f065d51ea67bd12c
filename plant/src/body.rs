//! [`Body`]: a plant with its sensors, the one pairing every user of the plant shares (the
//! simulator behind vehicle-sim, the offboard's in-process reproduction and sweeps, the Python
//! package). Rotor commands and time in; the truth, the measured state and each sensor's
//! reading out.

use crate::disturbance::StateNoise;
use crate::ground::{Contact, Ground};
use crate::sensors::{self, Fault, Faults, GpsFix, Imu, Reading, Sensor};
use crate::state::State;
use crate::{Airframe, Plant, VehicleState};
use nalgebra::{Vector3, Vector4};

/// A plant and its sensors: the noise on the measured state (the airframe's `sensor_noise`) and
/// what is failed of each sensor.
#[derive(Debug, Clone)]
pub struct Body {
    /// The plant (state, airframe, ground, gusts, time).
    pub plant: Plant,
    noise: StateNoise,
    /// The last measurement (while the airframe has noise).
    measured: VehicleState,
    faults: Faults,
}

impl Body {
    /// At rest at the origin in free space, rotors stopped, gusts and noise drawn from `seed`.
    pub fn new(airframe: Airframe, seed: u64) -> Self {
        Self {
            plant: Plant::new(airframe).with_seed(seed),
            noise: StateNoise::new(seed),
            measured: VehicleState::default(),
            faults: Faults::default(),
        }
    }

    /// The same body standing on `ground` at `z = 0`.
    pub fn with_ground(mut self, ground: Ground) -> Self {
        self.plant.ground = Some(ground);
        self
    }

    /// Restarts the gust and noise streams from `seed`.
    pub fn reseed(&mut self, seed: u64) {
        self.plant.gusts = crate::Gusts::new(seed);
        self.noise = StateNoise::new(seed);
    }

    /// Puts the plant in `state` at time 0.
    pub fn reset(&mut self, state: State) {
        self.plant.state = state;
        self.plant.time = 0.0;
    }

    /// One RK4 step of `dt` s under the held rotor-speed commands `w` (rad/s); the sensors are
    /// not read. Returns the ground contact of the step.
    #[inline]
    pub fn step(&mut self, w: &Vector4<f64>, dt: f64) -> Contact {
        self.plant.step(w, dt)
    }

    /// Measures the state, `dt` s after the last measurement: the truth plus the airframe's
    /// `sensor_noise` (exactly the truth, with no draws, when it has none). What
    /// [`Body::measured`] gives until the next call.
    pub fn measure(&mut self, dt: f64) -> VehicleState {
        let truth = self.plant.state.observed(self.plant.time);
        self.measured = self
            .noise
            .measure(&truth, &self.plant.airframe.sensor_noise, dt);
        self.measured
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.plant.time
    }

    /// The true state.
    pub fn truth(&self) -> &State {
        &self.plant.state
    }

    /// The state as last measured; the truth now when the airframe has no noise.
    pub fn measured(&self) -> VehicleState {
        if self.plant.airframe.sensor_noise.is_zero() {
            self.plant.state.observed(self.plant.time)
        } else {
            self.measured
        }
    }

    /// Specific force (what an accelerometer reads), body FLU, m/s^2: resting on the ground,
    /// the ground carries the weight; otherwise the acceleration of eq. (3) (with drag) less
    /// gravity, seen in the body frame.
    pub fn specific_force(&self, on_ground: bool) -> Vector3<f64> {
        let a = &self.plant.airframe;
        let s = &self.plant.state;
        let accel = if on_ground {
            Vector3::zeros()
        } else {
            crate::dynamics::derivative(s, &s.rotor_speeds, a, &self.plant.wind()).velocity
        };
        s.attitude.inverse() * (accel + Vector3::z() * a.gravity)
    }

    /// What a sensor that sticks now keeps reading.
    pub fn reading(&self, on_ground: bool) -> Reading {
        Reading {
            state: self.measured(),
            specific_force: self.specific_force(on_ground),
        }
    }

    /// The IMU, magnetometer and barometer now, body FRD, under the failures in force.
    pub fn imu(&self, on_ground: bool) -> Imu {
        sensors::imu(&self.reading(on_ground), &self.faults)
    }

    /// The GPS fix now (`None`: the receiver is off), under its failure.
    pub fn gps(&self) -> Option<GpsFix> {
        sensors::gps(&self.measured(), self.faults.gps)
    }

    /// What is failed of each sensor.
    pub fn faults(&self) -> &Faults {
        &self.faults
    }

    /// Fails `sensor` (or ends its failure with [`Fault::Ok`]): a stuck one keeps the reading
    /// it carries ([`Body::reading`] now, usually). `false`, and nothing changes, for a failure
    /// the sensor cannot have.
    pub fn fail(&mut self, sensor: Sensor, fault: Fault) -> bool {
        self.faults.set(sensor, fault)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{derivative, integrator};

    #[test]
    fn at_rest_on_the_ground_the_imu_reads_minus_g_on_z_in_frd() {
        let mut b = Body::new(Airframe::table1(), 0).with_ground(Ground::default());
        for _ in 0..100 {
            b.step(&Vector4::zeros(), 1e-3);
        }
        let imu = b.imu(true);
        let g = b.plant.airframe.gravity;
        let a = imu.accel.unwrap();
        assert!((a - Vector3::new(0.0, 0.0, -g)).norm() < 1e-12, "{a}");
        assert_eq!(imu.gyro.unwrap(), Vector3::zeros());
        // Level and facing east (ENU yaw 0): the field's north component lies along the body's
        // -y (FRD right points south), its down component along +z.
        let m = imu.mag.unwrap();
        assert!((m - Vector3::new(0.015, -0.21, 0.42)).norm() < 1e-12, "{m}");
        assert_eq!(imu.baro_height, Some(0.0));
        assert_eq!(b.gps().unwrap().position, Vector3::zeros());
    }

    #[test]
    fn in_free_air_a_body_is_the_papers_plant_to_the_last_bit() {
        let a = Airframe::table1();
        let mut b = Body::new(a.clone(), 0);
        b.plant.state.position = Vector3::new(0.0, 0.0, 10.0);
        let w = Vector4::repeat(a.hover_rotor_speed());
        let mut reference = b.plant.state;
        let wind = Vector3::from(a.wind);
        for _ in 0..2000 {
            b.step(&w, 1e-3);
            if a.motor_time_constant == 0.0 {
                reference.rotor_speeds = w;
            }
            reference = integrator::rk4(&reference, 1e-3, |x| derivative(x, &w, &a, &wind));
        }
        assert_eq!(*b.truth(), reference);
        // In the air at hover the accelerometer reads the thrust: g up the body axis.
        let acc = b.imu(false).accel.unwrap();
        assert!((acc.z + a.gravity).abs() < 1e-6, "{acc}");
    }

    #[test]
    fn a_failed_sensor_reads_as_failed_and_the_rest_as_before() {
        let mut b = Body::new(Airframe::table1(), 0);
        assert!(b.fail(Sensor::Baro, Fault::Off));
        assert!(b.fail(Sensor::Gps, Fault::Stuck(b.reading(false))));
        b.plant.state.position = Vector3::new(5.0, 0.0, 0.0);
        let imu = b.imu(false);
        assert_eq!(imu.baro_height, None);
        assert!(imu.accel.is_some() && imu.gyro.is_some() && imu.mag.is_some());
        assert_eq!(b.gps().unwrap().position, Vector3::zeros(), "stuck");
        assert!(!b.fail(Sensor::Mag, Fault::Wrong));
        assert_eq!(b.faults().mag, Fault::Ok);
    }

    #[test]
    fn noise_is_measured_and_the_truth_is_untouched() {
        let mut a = Airframe::table1();
        a.sensor_noise.position = 0.5;
        let mut b = Body::new(a, 3);
        let mut quiet = Body::new(Airframe::table1(), 3);
        b.step(&Vector4::zeros(), 1e-3);
        quiet.step(&Vector4::zeros(), 1e-3);
        let m = b.measure(1e-3);
        assert_eq!(
            b.truth(),
            quiet.truth(),
            "the noise is the measurement's alone"
        );
        assert!(m.position != b.truth().position, "{m:?}");
        assert_eq!(b.measured(), m);
    }
}
