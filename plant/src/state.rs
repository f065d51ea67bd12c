//! The plant's state and its time derivative, and [`VehicleState`]: the state as it is measured
//! (what a controller reads, and what ODOMETRY carries on the wire).

use nalgebra::{Quaternion, UnitQuaternion, Vector3, Vector4};

/// The quadrotor's state in the paper's frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// `p`, centre of mass in the world frame (ENU), m.
    pub position: Vector3<f64>,
    /// `v = p'`, world frame (ENU), m/s.
    pub velocity: Vector3<f64>,
    /// Attitude `R` as a unit quaternion rotating body (FLU) into world (ENU).
    pub attitude: UnitQuaternion<f64>,
    /// `Omega = (p, q, r)`, body rates in the body frame (FLU), rad/s.
    pub body_rates: Vector3<f64>,
    /// `w_i`, rotor speeds (magnitudes), rotors 1..4, rad/s.
    pub rotor_speeds: Vector4<f64>,
}

impl Default for State {
    /// At rest at the origin, level, facing east (yaw 0 in ENU), rotors stopped.
    fn default() -> Self {
        Self {
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            body_rates: Vector3::zeros(),
            rotor_speeds: Vector4::zeros(),
        }
    }
}

impl State {
    /// The state as a controller sees it at time `t` (s), perfectly measured.
    pub fn observed(&self, t: f64) -> VehicleState {
        VehicleState {
            time: t,
            position: self.position,
            velocity: self.velocity,
            attitude: self.attitude,
            body_rates: self.body_rates,
        }
    }

    /// Z-Y-X Euler angles `(phi, theta, psi)` with `R = Rz(psi) Ry(theta) Rx(phi)`, rad.
    pub fn euler(&self) -> Vector3<f64> {
        crate::frames::euler_zyx(&self.attitude)
    }

    /// Angle between the body z axis and the world z axis, rad.
    pub fn tilt(&self) -> f64 {
        let bz = self.attitude * Vector3::z();
        bz.z.clamp(-1.0, 1.0).acos()
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position.iter().all(|x| x.is_finite())
            && self.velocity.iter().all(|x| x.is_finite())
            && self.attitude.coords.iter().all(|x| x.is_finite())
            && self.body_rates.iter().all(|x| x.is_finite())
            && self.rotor_speeds.iter().all(|x| x.is_finite())
    }

    /// `self + h d` without renormalising the quaternion: an RK4 stage, within `O(h)` of the
    /// unit sphere (the step's end renormalises).
    #[inline(always)]
    pub fn stage(&self, d: &Derivative, h: f64) -> State {
        let q = self.attitude.into_inner() + d.attitude * h;
        State {
            position: self.position + d.position * h,
            velocity: self.velocity + d.velocity * h,
            attitude: UnitQuaternion::new_unchecked(q),
            body_rates: self.body_rates + d.body_rates * h,
            rotor_speeds: self.rotor_speeds + d.rotor_speeds * h,
        }
    }

    /// `self + h d`, with the quaternion renormalised.
    #[inline(always)]
    pub fn offset(&self, d: &Derivative, h: f64) -> State {
        let mut s = self.stage(d, h);
        s.attitude = UnitQuaternion::new_normalize(s.attitude.into_inner());
        s
    }
}

/// Time derivative of a [`State`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Derivative {
    /// `p'`, m/s.
    pub position: Vector3<f64>,
    /// `v'`, m/s^2.
    pub velocity: Vector3<f64>,
    /// `q' = q (0, Omega) / 2`, 1/s.
    pub attitude: Quaternion<f64>,
    /// `Omega'`, rad/s^2.
    pub body_rates: Vector3<f64>,
    /// `w_i'`, rad/s^2.
    pub rotor_speeds: Vector4<f64>,
}

impl Derivative {
    /// `a + b`.
    #[inline]
    pub fn add(&self, o: &Derivative) -> Derivative {
        Derivative {
            position: self.position + o.position,
            velocity: self.velocity + o.velocity,
            attitude: self.attitude + o.attitude,
            body_rates: self.body_rates + o.body_rates,
            rotor_speeds: self.rotor_speeds + o.rotor_speeds,
        }
    }

    /// `s a`.
    #[inline]
    pub fn scale(&self, s: f64) -> Derivative {
        Derivative {
            position: self.position * s,
            velocity: self.velocity * s,
            attitude: self.attitude * s,
            body_rates: self.body_rates * s,
            rotor_speeds: self.rotor_speeds * s,
        }
    }
}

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
