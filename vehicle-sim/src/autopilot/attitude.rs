//! Attitude P on the quaternion error, then a rate PID, as PX4's `AttitudeControl` and
//! `RateControl` do. Outputs body torques (N m, FLU) for a thrust (N).
//!
//! The rate loop is scaled by the inertia, so its gains are angular accelerations per rate
//! error and do not depend on the airframe: `tau = I (Kp e + Ki int e - Kd Omega') + Omega x I
//! Omega`.

use nalgebra::{UnitQuaternion, Vector3};

/// Gains of the attitude and rate loops (PX4 names in the parameter table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeGains {
    /// Attitude P per axis (roll, pitch, yaw), 1/s: rate setpoint per rad of error.
    /// PX4 MC_ROLL_P, MC_PITCH_P, MC_YAW_P.
    pub attitude_p: Vector3<f64>,
    /// Rate P per axis, 1/s: angular acceleration per rad/s of rate error.
    pub rate_p: Vector3<f64>,
    /// Rate I per axis, 1/s^2.
    pub rate_i: Vector3<f64>,
    /// Rate D per axis (on the measured rate), dimensionless.
    pub rate_d: Vector3<f64>,
    /// Largest rate setpoint per axis, rad/s (PX4 MC_ROLLRATE_MAX ...).
    pub rate_max: Vector3<f64>,
    /// Largest integrator contribution per axis, rad/s^2.
    pub integrator_limit: Vector3<f64>,
}

impl Default for AttitudeGains {
    fn default() -> Self {
        Self {
            attitude_p: Vector3::new(4.0, 4.0, 2.8),
            rate_p: Vector3::new(25.0, 25.0, 10.0),
            rate_i: Vector3::new(10.0, 10.0, 2.0),
            rate_d: Vector3::new(0.0, 0.0, 0.0),
            rate_max: Vector3::new(
                220f64.to_radians(),
                220f64.to_radians(),
                200f64.to_radians(),
            ),
            integrator_limit: Vector3::new(5.0, 5.0, 2.0),
        }
    }
}

/// What the attitude loop is asked to fly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeTarget {
    /// Desired attitude, FLU -> ENU (`None`: fly the rates alone).
    pub attitude: Option<UnitQuaternion<f64>>,
    /// Body-rate command per axis, FLU, rad/s, when there is no attitude. With an attitude only
    /// the yaw rate counts, as a feed-forward (PX4's `yaw_sp_move_rate`): PX4 publishes the roll
    /// and pitch rates of a SET_ATTITUDE_TARGET that also carries an attitude, but its attitude
    /// loop's own rate setpoint replaces them.
    pub body_rates: [Option<f64>; 3],
    /// Collective thrust, N.
    pub thrust: f64,
}

/// The attitude + rate controller with its memory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeController {
    /// Gains.
    pub gains: AttitudeGains,
    integral: Vector3<f64>,
    last_rates: Option<Vector3<f64>>,
}

impl AttitudeController {
    /// A controller at rest.
    pub fn new(gains: AttitudeGains) -> Self {
        Self {
            gains,
            integral: Vector3::zeros(),
            last_rates: None,
        }
    }

    /// Clears the integrators (on the ground, on disarm).
    pub fn reset(&mut self) {
        self.integral = Vector3::zeros();
        self.last_rates = None;
    }

    /// The rate setpoint, FLU rad/s, for a target at the current attitude.
    pub fn rate_setpoint(&self, q: &UnitQuaternion<f64>, t: &AttitudeTarget) -> Vector3<f64> {
        let mut rate_sp = Vector3::zeros();
        if let Some(q_sp) = &t.attitude {
            // Error rotation in the body frame, shortest way.
            let e = q.inverse() * q_sp;
            let e = if e.w < 0.0 {
                -e.into_inner()
            } else {
                e.into_inner()
            };
            rate_sp = (e.imag() * 2.0).component_mul(&self.gains.attitude_p);
        }
        if t.attitude.is_some() {
            rate_sp.z += t.body_rates[2].unwrap_or(0.0);
        } else {
            for i in 0..3 {
                if let Some(r) = t.body_rates[i] {
                    rate_sp[i] = r;
                }
            }
        }
        rate_sp.zip_map(&self.gains.rate_max, |r, m| r.clamp(-m, m))
    }

    /// Body torques, N m, FLU, after `dt` seconds at state `(q, Omega)` with inertia `I`.
    pub fn update(
        &mut self,
        q: &UnitQuaternion<f64>,
        omega: &Vector3<f64>,
        inertia: &Vector3<f64>,
        t: &AttitudeTarget,
        dt: f64,
    ) -> Vector3<f64> {
        let rate_sp = self.rate_setpoint(q, t);
        let err = rate_sp - omega;
        self.integral += err.component_mul(&self.gains.rate_i) * dt;
        self.integral = self
            .integral
            .zip_map(&self.gains.integrator_limit, |v, l| v.clamp(-l, l));
        let omega_dot = match self.last_rates {
            Some(prev) if dt > 0.0 => (omega - prev) / dt,
            _ => Vector3::zeros(),
        };
        self.last_rates = Some(*omega);
        let alpha = err.component_mul(&self.gains.rate_p) + self.integral
            - omega_dot.component_mul(&self.gains.rate_d);
        inertia.component_mul(&alpha) + omega.cross(&inertia.component_mul(omega))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::allocate;
    use plant::Plant;
    use protocol::model::Wrench;
    use protocol::Airframe;

    fn fly(target: AttitudeTarget, seconds: f64) -> Plant {
        let a = Airframe::table1();
        let mut plant = Plant::new(a.clone());
        let mut c = AttitudeController::new(AttitudeGains::default());
        let inertia = Vector3::from(a.inertia);
        let dt = 1e-3;
        for _ in 0..(seconds / dt) as usize {
            let tau = c.update(
                &plant.state.attitude,
                &plant.state.body_rates,
                &inertia,
                &target,
                dt,
            );
            let w = allocate(
                plant.mixer(),
                &Wrench {
                    thrust: target.thrust,
                    torque: tau,
                },
            );
            plant.step(&w, dt);
        }
        plant
    }

    #[test]
    fn tracks_an_attitude_step() {
        let q_sp = UnitQuaternion::from_euler_angles(0.2, -0.1, 0.5);
        let plant = fly(
            AttitudeTarget {
                attitude: Some(q_sp),
                body_rates: [None; 3],
                thrust: 4.59,
            },
            2.0,
        );
        let err = plant.state.attitude.angle_to(&q_sp);
        assert!(err < 0.01, "{err} rad");
    }

    #[test]
    fn tracks_a_rate_command() {
        let plant = fly(
            AttitudeTarget {
                attitude: None,
                body_rates: [None, None, Some(1.0)],
                thrust: 4.59,
            },
            1.0,
        );
        assert!(
            (plant.state.body_rates.z - 1.0).abs() < 0.05,
            "{}",
            plant.state.body_rates
        );
    }

    #[test]
    fn rate_setpoints_are_limited() {
        let c = AttitudeController::new(AttitudeGains::default());
        let t = AttitudeTarget {
            attitude: Some(UnitQuaternion::from_euler_angles(3.0, 0.0, 0.0)),
            body_rates: [None; 3],
            thrust: 0.0,
        };
        let r = c.rate_setpoint(&UnitQuaternion::identity(), &t);
        assert!(r.x <= 220f64.to_radians() + 1e-12 && r.x > 3.0);
    }

    #[test]
    fn with_an_attitude_only_the_yaw_rate_is_fed_forward_as_px4_does() {
        let c = AttitudeController::new(AttitudeGains::default());
        let level = UnitQuaternion::identity();
        let with = |rates: [Option<f64>; 3]| {
            c.rate_setpoint(
                &level,
                &AttitudeTarget {
                    attitude: Some(level),
                    body_rates: rates,
                    thrust: 5.0,
                },
            )
        };
        // At the setpoint: PX4's attitude loop replaces roll and pitch rates it was sent...
        assert_eq!(with([Some(1.0), Some(-1.0), None]), Vector3::zeros());
        // ...and adds the yaw rate (yaw_sp_move_rate).
        assert_eq!(
            with([Some(1.0), Some(-1.0), Some(0.5)]),
            Vector3::new(0.0, 0.0, 0.5)
        );
    }
}
