//! Position tracking (paper, Section 3.1): law (9), attitude commands (14)/(17), thrust (13).

use crate::trajectory::Reference;
use nalgebra::{UnitQuaternion, Vector3};

/// Position law (9), as corrected by reading note 1:
/// `U = p_c'' + K1 (p_c' - p') + K2 (p_c - p)`, the commanded acceleration (m/s^2, ENU), which
/// makes the error obey (8): `p_e'' + K1 p_e' + K2 p_e = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionLaw {
    /// `K1 = diag(k1)`, 1/s (velocity gain). Paper: `diag(2, 2, 2)`.
    pub k1: Vector3<f64>,
    /// `K2 = diag(k2)`, 1/s^2 (position gain). Paper: `diag(1, 1, 1)`.
    pub k2: Vector3<f64>,
}

impl Default for PositionLaw {
    fn default() -> Self {
        Self {
            k1: Vector3::repeat(2.0),
            k2: Vector3::repeat(1.0),
        }
    }
}

impl PositionLaw {
    /// `U`, m/s^2, from the reference and the measured position (m) and velocity (m/s).
    #[inline]
    pub fn acceleration(&self, r: &Reference, p: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        r.acceleration
            + self.k1.component_mul(&(r.velocity - v))
            + self.k2.component_mul(&(r.position - p))
    }
}

/// Commanded roll and pitch from the virtual control, eqs. (14) and (17), rad:
/// ```text
/// theta_c = atan[(U1 cos psi + U2 sin psi) / (U3 + g)]                                (14)
/// phi_c   = asin[(U1 sin psi - U2 cos psi) / sqrt(U1^2 + U2^2 + (U3 + g)^2)]           (17)
/// ```
/// with `psi = psi_c` (reading note 4). `U3 + g` must be positive (the thrust points up); the
/// caller keeps it so.
#[inline]
pub fn attitude_command(u: &Vector3<f64>, psi_c: f64, g: f64) -> (f64, f64) {
    let (s, c) = psi_c.sin_cos();
    let uz = u.z + g;
    let theta = ((u.x * c + u.y * s) / uz).atan();
    let norm = (u.x * u.x + u.y * u.y + uz * uz).sqrt();
    let phi = ((u.x * s - u.y * c) / norm).clamp(-1.0, 1.0).asin();
    (phi, theta)
}

/// Total thrust (13), N: `T = m (U + g e_z) . R e_z`, the desired specific force projected on the
/// current body z axis (reading note 4).
#[inline]
pub fn thrust(u: &Vector3<f64>, attitude: &UnitQuaternion<f64>, mass: f64, g: f64) -> f64 {
    let body_z = attitude * Vector3::z();
    mass * (u + Vector3::z() * g).dot(&body_z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn zero_error_at_hover_is_zero_acceleration_and_weight() {
        let r = Reference::hold(Vector3::new(1.0, 2.0, 3.0), 0.0);
        let u = PositionLaw::default().acceleration(&r, &r.position, &Vector3::zeros());
        assert_eq!(u, Vector3::zeros());
        let (phi, theta) = attitude_command(&u, 0.0, 9.81);
        assert_eq!((phi, theta), (0.0, 0.0));
        let t = thrust(&u, &UnitQuaternion::identity(), 0.468, 9.81);
        assert!((t - 0.468 * 9.81).abs() < 1e-12);
    }

    #[test]
    fn accelerating_east_pitches_nose_down() {
        // Facing east (psi = 0), accelerating east needs body z tilted east: positive theta
        // (FLU pitch is positive nose down).
        let (phi, theta) = attitude_command(&Vector3::new(1.0, 0.0, 0.0), 0.0, 9.81);
        assert!(theta > 0.0 && phi.abs() < 1e-15);
        let (phi, _) = attitude_command(&Vector3::new(0.0, 1.0, 0.0), 0.0, 9.81);
        assert!(
            phi < 0.0,
            "north is to the left when facing east: roll left"
        );
    }

    proptest! {
        /// (14) and (17) satisfy (11) and (12) to 1e-9, and (16) holds with T from (13).
        #[test]
        fn closed_forms_satisfy_11_and_12(
            u1 in -8.0f64..8.0, u2 in -8.0f64..8.0, u3 in -8.0f64..8.0, psi in -3.1f64..3.1,
        ) {
            let g = 9.81;
            let u = Vector3::new(u1, u2, u3);
            let (phi, theta) = attitude_command(&u, psi, g);
            let (sf, cf) = phi.sin_cos();
            let (st, ct) = theta.sin_cos();
            let (sp, cp) = psi.sin_cos();
            let uz = u3 + g;
            let eq11 = u1 * ct * cp + u2 * ct * sp - uz * st;
            let eq12 = u1 * (st * cp * sf - sp * cf) + u2 * (st * sp * sf + cp * cf) + uz * ct * sf;
            prop_assert!(eq11.abs() < 1e-9, "(11): {}", eq11);
            prop_assert!(eq12.abs() < 1e-9, "(12): {}", eq12);
            // With the commanded attitude, (13) gives T = m |U + g e_z| (16).
            let q = UnitQuaternion::from_euler_angles(phi, theta, psi);
            let t = thrust(&u, &q, 1.0, g);
            prop_assert!((t - (u + Vector3::z() * g).norm()).abs() < 1e-9);
        }
    }
}
