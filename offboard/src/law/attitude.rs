//! Attitude stabilisation (paper, Section 3.2): the torque law (22) and "algorithm A", law (20).
//!
//! Closing (4) and (2) with the error dynamics (18),
//! `theta_e'' + K3 theta_e' + K4 theta_e = 0`, `theta_e = theta_c - theta`, gives (19):
//! ```text
//! tau_a = Omega x I Omega + G_a - I W^-1 W' Omega - I K3 Omega
//!         + I W^-1 K4 (theta_c - theta) + I W^-1 (theta_c'' + K3 theta_c')          (19)
//! ```
//! Law (22) replaces `theta_c'` and `theta_c''` by the TD's `X2` and `X3`; law (20) ("algorithm
//! A", reading note 7) drops them (`theta_c' = theta_c'' = 0`), relying on timescale separation.
//! The term `- I K3 Omega` is exact for `K3 = k I` (the paper's choice), where
//! `W^-1 K3 W = K3`.

use nalgebra::{Matrix3, Vector3, Vector4};
use protocol::frames::wrap_pi;
use protocol::model::{
    euler_rate_matrix, euler_rate_matrix_dot, euler_rate_matrix_inverse, gyroscopic_torque,
};

/// Which feed-forward of the commanded attitude's derivatives the law uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FeedForward {
    /// Law (22): `theta_c' ~ X2`, `theta_c'' ~ X3` from the TD (21).
    TrackingDifferentiator,
    /// Law (20), algorithm A: `theta_c' = theta_c'' = 0`.
    None,
}

/// The inputs of the torque law at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeInput {
    /// Measured Z-Y-X Euler angles `(phi, theta, psi)`, rad.
    pub euler: Vector3<f64>,
    /// Measured body rates `Omega`, FLU, rad/s.
    pub body_rates: Vector3<f64>,
    /// Rotor speeds `w_i` for the gyroscopic term (6), rad/s (the last command).
    pub rotor_speeds: Vector4<f64>,
    /// Commanded Euler angles `theta_c`, rad.
    pub command: Vector3<f64>,
    /// `theta_c'` estimate (the TD's `X2`), rad/s.
    pub command_rate: Vector3<f64>,
    /// `theta_c''` estimate (the TD's `X3`), rad/s^2.
    pub command_accel: Vector3<f64>,
}

/// Torque law (22), or (20) with [`FeedForward::None`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeLaw {
    /// `K3 = diag(k3)`, 1/s. Paper: `diag(2, 2, 2)`; algorithm A: `diag(20, 20, 20)`.
    pub k3: Vector3<f64>,
    /// `K4 = diag(k4)`, 1/s^2. Paper: `diag(1, 1, 1)`; algorithm A: `diag(100, 100, 100)`.
    pub k4: Vector3<f64>,
    /// (22) or (20).
    pub feed_forward: FeedForward,
    /// `I_f = diag(I_x, I_y, I_z)`, kg m^2.
    pub inertia: Vector3<f64>,
    /// `I_r`, kg m^2.
    pub rotor_inertia: f64,
    /// Each rotor's spin sign (+1 counter-clockwise seen from above), for (6).
    pub spins: [f64; 4],
}

impl AttitudeLaw {
    /// `tau_a`, N m, body frame FLU: law (22), or (20) with [`FeedForward::None`].
    ///
    /// ```text
    /// tau_a = Omega x I_f Omega  +  G_a  -  I_f W^-1 W' Omega  -  I_f K3 Omega
    ///       + I_f W^-1 K4 (theta_c - theta)  +  I_f W^-1 (X3 + K3 X2)                  (22)
    /// ```
    /// Computed regrouped, with the three `I_f W^-1 (...)` terms under one `W^-1`:
    /// ```text
    /// tau_a = [Omega x I_f Omega] + [G_a] - [I_f K3 Omega]
    ///       + I_f W^-1 [K4 theta_e - W' Omega + X3 + K3 X2]
    /// ```
    /// `theta_e = theta_c - theta` with its yaw component wrapped to (-pi, pi]; law (20) drops
    /// `X3 + K3 X2`. `G_a` (6) uses the rotor speeds of the input (the last command).
    #[inline]
    pub fn torque(&self, x: &AttitudeInput) -> Vector3<f64> {
        let (phi, theta) = (x.euler.x, x.euler.y);
        let omega = &x.body_rates;
        let i_f = Matrix3::from_diagonal(&self.inertia);
        let w = euler_rate_matrix(phi, theta);
        let w_inv = euler_rate_matrix_inverse(phi, theta);
        let euler_rates = w * omega;
        let w_dot = euler_rate_matrix_dot(phi, theta, euler_rates.x, euler_rates.y);

        // theta_e = theta_c - theta, the yaw error the short way round.
        let mut theta_e = x.command - x.euler;
        theta_e.z = wrap_pi(theta_e.z);

        // The bracket under I_f W^-1: K4 theta_e - W' Omega (+ X3 + K3 X2 for law (22)).
        let mut shaped = self.k4.component_mul(&theta_e) - w_dot * omega;
        if self.feed_forward == FeedForward::TrackingDifferentiator {
            shaped += x.command_accel + self.k3.component_mul(&x.command_rate);
        }
        let coriolis = omega.cross(&(i_f * omega)); // Omega x I_f Omega
        let gyroscopic = gyroscopic_torque(omega, &x.rotor_speeds, self.rotor_inertia, &self.spins); // G_a (6)
        let rate_damping = i_f * self.k3.component_mul(omega); // I_f K3 Omega
        coriolis + gyroscopic - rate_damping + i_f * (w_inv * shaped)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plant::{dynamics::derivative, State};
    use protocol::Airframe;

    fn law(ff: FeedForward) -> AttitudeLaw {
        let a = Airframe::table1();
        AttitudeLaw {
            k3: Vector3::repeat(2.0),
            k4: Vector3::repeat(1.0),
            feed_forward: ff,
            inertia: Vector3::from(a.inertia),
            rotor_inertia: a.rotor_inertia,
            spins: a.spins(),
        }
    }

    fn at_rest() -> AttitudeInput {
        AttitudeInput {
            euler: Vector3::zeros(),
            body_rates: Vector3::zeros(),
            rotor_speeds: Vector4::repeat(620.0),
            command: Vector3::zeros(),
            command_rate: Vector3::zeros(),
            command_accel: Vector3::zeros(),
        }
    }

    #[test]
    fn zero_error_at_hover_is_zero_torque() {
        for ff in [FeedForward::TrackingDifferentiator, FeedForward::None] {
            assert_eq!(law(ff).torque(&at_rest()), Vector3::zeros());
        }
    }

    #[test]
    fn positive_roll_error_gives_positive_roll_torque() {
        let x = AttitudeInput {
            command: Vector3::new(0.1, 0.0, 0.0),
            ..at_rest()
        };
        let tau = law(FeedForward::None).torque(&x);
        assert!((tau.x - 4.8e-3 * 0.1).abs() < 1e-12, "{tau}");
        assert!(tau.y.abs() < 1e-15 && tau.z.abs() < 1e-15);
    }

    #[test]
    fn yaw_error_takes_the_short_way_round() {
        let x = AttitudeInput {
            euler: Vector3::new(0.0, 0.0, 3.0),
            command: Vector3::new(0.0, 0.0, -3.0),
            ..at_rest()
        };
        let tau = law(FeedForward::None).torque(&x);
        assert!(tau.z > 0.0, "from +3 rad to -3 rad is +0.28 rad through pi");
    }

    #[test]
    fn law_22_makes_the_plant_obey_the_error_dynamics_18() {
        // Any state: the plant's Euler-angle acceleration under (22) equals
        // theta_c'' + K3 (theta_c' - theta') + K4 (theta_c - theta), i.e. (18) holds.
        let a = Airframe::table1();
        let l = law(FeedForward::TrackingDifferentiator);
        let euler = Vector3::new(0.2, -0.3, 0.5);
        let omega = Vector3::new(0.4, -0.2, 0.3);
        let w_rotors = Vector4::new(640.0, 600.0, 650.0, 610.0);
        let x = AttitudeInput {
            euler,
            body_rates: omega,
            rotor_speeds: w_rotors,
            command: Vector3::new(0.1, 0.1, 0.4),
            command_rate: Vector3::new(0.05, -0.02, 0.01),
            command_accel: Vector3::new(0.3, 0.2, -0.1),
        };
        // Rotor speeds producing exactly tau (at some thrust) through the mixer inverse; the gyro
        // term of the law depends on them, so iterate to the fixed point.
        let mixer = protocol::model::Mixer::new(&a);
        let mut w = w_rotors;
        for _ in 0..20 {
            let tau = l.torque(&AttitudeInput {
                rotor_speeds: w,
                ..x
            });
            let e = mixer.inverse_effort(5.0, &tau);
            assert!(e.iter().all(|v| *v > 0.0));
            w = mixer.speeds(&e);
        }
        let s = State {
            attitude: protocol::frames::from_euler_zyx(&euler),
            body_rates: omega,
            rotor_speeds: w,
            ..State::default()
        };
        let d = derivative(&s, &w, &a, &Vector3::zeros());
        let wm = euler_rate_matrix(euler.x, euler.y);
        let euler_rates = wm * omega;
        let wd = euler_rate_matrix_dot(euler.x, euler.y, euler_rates.x, euler_rates.y);
        let euler_acc = wd * omega + wm * d.body_rates;
        let expect = x.command_accel
            + l.k3.component_mul(&(x.command_rate - euler_rates))
            + l.k4.component_mul(&(x.command - euler));
        assert!(
            (euler_acc - expect).norm() < 1e-6,
            "{euler_acc} vs {expect}"
        );
    }
}
