//! The vehicle's state as a controller sees it, in the paper's frames (ENU world, FLU body).
//!
//! The link fills it from ODOMETRY / LOCAL_POSITION_NED / ATTITUDE (converted by [`crate::frames`]);
//! an in-process simulation fills it from the plant.

use nalgebra::{UnitQuaternion, Vector3};

/// Position, velocity, attitude and body rates at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleState {
    /// Time of the measurement, s (vehicle time).
    pub time: f64,
    /// m, ENU.
    pub position: Vector3<f64>,
    /// m/s, ENU.
    pub velocity: Vector3<f64>,
    /// Body (FLU) -> world (ENU).
    pub attitude: UnitQuaternion<f64>,
    /// rad/s, FLU.
    pub body_rates: Vector3<f64>,
}

impl Default for VehicleState {
    fn default() -> Self {
        Self {
            time: 0.0,
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            body_rates: Vector3::zeros(),
        }
    }
}

impl VehicleState {
    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.time.is_finite()
            && self.position.iter().all(|x| x.is_finite())
            && self.velocity.iter().all(|x| x.is_finite())
            && self.attitude.coords.iter().all(|x| x.is_finite())
            && self.body_rates.iter().all(|x| x.is_finite())
    }

    /// Z-Y-X Euler angles `(phi, theta, psi)`, rad.
    pub fn euler(&self) -> Vector3<f64> {
        crate::frames::euler_zyx(&self.attitude)
    }

    /// Angle between body z and world z, rad.
    pub fn tilt(&self) -> f64 {
        (self.attitude * Vector3::z()).z.clamp(-1.0, 1.0).acos()
    }
}
