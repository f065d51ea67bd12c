//! The mixer of eqs. (5) and (7): rotor speeds <-> total thrust and body torques.
//!
//! With `s_i = w_i^2` ("+" layout, rotor 1 front, 2 right, 3 back, 4 left, reading note 3):
//! ```text
//! T      = b (s1 + s2 + s3 + s4)          (5)
//! tau_1  = b l (s4 - s2)                  (7) roll
//! tau_2  = b l (s3 - s1)                  (7) pitch
//! tau_3  = k (s2 + s4 - s1 - s3)          (7) yaw
//! ```
//! The inverse solves this linear system for `s`, then `w_i = sqrt(max(s_i, 0))` (reading note
//! 9), clamped to `[0, w_max]`.

use nalgebra::{Vector3, Vector4};
use protocol::Airframe;

/// Total thrust along body +z (N) and body torques (FLU, N m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wrench {
    /// `T`, N.
    pub thrust: f64,
    /// `tau_a = (roll, pitch, yaw)`, N m, body frame FLU.
    pub torque: Vector3<f64>,
}

/// Eqs. (5) and (7) for one airframe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mixer {
    /// `b`, N s^2/rad^2.
    pub b: f64,
    /// `k`, N m s^2/rad^2.
    pub k: f64,
    /// `l`, m.
    pub l: f64,
    /// `w_max`, rad/s.
    pub w_max: f64,
}

impl Mixer {
    /// The mixer of an airframe.
    pub fn new(a: &Airframe) -> Self {
        Self {
            b: a.thrust_coefficient,
            k: a.drag_torque_coefficient,
            l: a.arm_length,
            w_max: a.rotor_speed_max,
        }
    }

    /// Eqs. (5), (7): the wrench produced by rotor speeds `w` (rad/s).
    #[inline]
    pub fn forward(&self, w: &Vector4<f64>) -> Wrench {
        let s = w.component_mul(w);
        let bl = self.b * self.l;
        Wrench {
            thrust: self.b * (s[0] + s[1] + s[2] + s[3]),
            torque: Vector3::new(
                bl * (s[3] - s[1]),
                bl * (s[2] - s[0]),
                self.k * (s[1] + s[3] - s[0] - s[2]),
            ),
        }
    }

    /// The exact inverse of eqs. (5), (7): squared rotor speeds `s_i = w_i^2` (rad^2/s^2) for a
    /// thrust `T` (N) and torques `tau` (N m). Entries may be negative where the wrench is not
    /// achievable.
    #[inline]
    pub fn inverse_squared(&self, thrust: f64, torque: &Vector3<f64>) -> Vector4<f64> {
        let bl = self.b * self.l;
        // s1 + s3 = a13, s2 + s4 = a24.
        let a24 = 0.5 * (thrust / self.b + torque.z / self.k);
        let a13 = 0.5 * (thrust / self.b - torque.z / self.k);
        Vector4::new(
            0.5 * (a13 - torque.y / bl),
            0.5 * (a24 - torque.x / bl),
            0.5 * (a13 + torque.y / bl),
            0.5 * (a24 + torque.x / bl),
        )
    }

    /// Rotor speeds (rad/s) for a wrench: the inverse, `sqrt(max(s, 0))` (reading note 9), and
    /// the `[0, w_max]` limit. Non-finite input gives zero speeds for the non-finite entries.
    #[inline]
    pub fn rotor_speeds(&self, wrench: &Wrench) -> Vector4<f64> {
        let s = self.inverse_squared(wrench.thrust, &wrench.torque);
        clamp_rotor_speeds(&s.map(|si| si.max(0.0).sqrt()), self.w_max)
    }
}

impl Mixer {
    /// Control allocation with priorities, as an autopilot does it: roll and pitch torque first,
    /// then thrust, then yaw torque. Returns rotor speeds in `[0, w_max]` (rad/s) whose wrench
    /// equals the request whenever it is achievable.
    pub fn allocate(&self, wrench: &Wrench) -> Vector4<f64> {
        let s_max = self.w_max * self.w_max;
        let fits = |s: &Vector4<f64>| s.iter().all(|x| *x >= -1e-9 && *x <= s_max * (1.0 + 1e-12));
        let thrust = wrench.thrust.clamp(0.0, 4.0 * self.b * s_max);
        let full = self.inverse_squared(thrust, &wrench.torque);
        if !fits(&full) {
            let no_yaw_torque = Vector3::new(wrench.torque.x, wrench.torque.y, 0.0);
            let mut base = self.inverse_squared(thrust, &no_yaw_torque);
            // Roll/pitch spread alone too wide: scale it down to fit the rotor range.
            let spread = base.max() - base.min();
            if spread > s_max {
                let k = s_max / spread;
                base = self.inverse_squared(thrust, &(no_yaw_torque * k));
            }
            // Shift the collective (thrust) so the roll/pitch allocation fits.
            let shift = if base.min() < 0.0 {
                -base.min()
            } else if base.max() > s_max {
                s_max - base.max()
            } else {
                0.0
            };
            base.add_scalar_mut(shift);
            // Largest share of the yaw torque that still fits.
            let delta = self.inverse_squared(0.0, &Vector3::new(0.0, 0.0, wrench.torque.z));
            let mut alpha: f64 = 1.0;
            for i in 0..4 {
                if delta[i] > 0.0 {
                    alpha = alpha.min((s_max - base[i]) / delta[i]);
                } else if delta[i] < 0.0 {
                    alpha = alpha.min(-base[i] / delta[i]);
                }
            }
            let s = base + delta * alpha.clamp(0.0, 1.0);
            return clamp_rotor_speeds(&s.map(|x| x.max(0.0).sqrt()), self.w_max);
        }
        clamp_rotor_speeds(&full.map(|x| x.max(0.0).sqrt()), self.w_max)
    }
}

/// Clamps rotor speeds to `[0, w_max]` rad/s; NaN becomes 0.
#[inline]
pub fn clamp_rotor_speeds(w: &Vector4<f64>, w_max: f64) -> Vector4<f64> {
    w.map(|wi| {
        if wi.is_nan() {
            0.0
        } else {
            wi.clamp(0.0, w_max)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn mixer() -> Mixer {
        Mixer::new(&Airframe::table1())
    }

    #[test]
    fn hover_thrust_gives_equal_speeds() {
        let a = Airframe::table1();
        let w = mixer().rotor_speeds(&Wrench {
            thrust: a.weight(),
            torque: Vector3::zeros(),
        });
        for wi in w.iter() {
            assert!((wi - a.hover_rotor_speed()).abs() < 1e-9);
        }
    }

    #[test]
    fn torque_signs_follow_the_layout() {
        let m = mixer();
        let base = Vector4::repeat(600.0);
        let mut w = base;
        w[3] += 10.0; // left rotor faster
        assert!(
            m.forward(&w).torque.x > 0.0,
            "left up => roll right (+x FLU)"
        );
        let mut w = base;
        w[2] += 10.0; // back rotor faster
        assert!(
            m.forward(&w).torque.y > 0.0,
            "back up => nose down (+y FLU)"
        );
        let mut w = base;
        w[0] += 10.0; // front rotor (CCW) faster => reaction torque clockwise (-z)
        assert!(m.forward(&w).torque.z < 0.0);
    }

    #[test]
    fn unreachable_wrench_saturates_without_nan() {
        let m = mixer();
        let w = m.rotor_speeds(&Wrench {
            thrust: 1.0,
            torque: Vector3::new(5.0, 0.0, 0.0),
        });
        assert!(w.iter().all(|x| x.is_finite() && *x >= 0.0 && *x <= 1000.0));
        assert_eq!(w[1], 0.0, "right rotor would need negative w^2");
        let w = m.rotor_speeds(&Wrench {
            thrust: f64::NAN,
            torque: Vector3::zeros(),
        });
        assert_eq!(w, Vector4::zeros());
        let w = m.rotor_speeds(&Wrench {
            thrust: 1e6,
            torque: Vector3::zeros(),
        });
        assert_eq!(w, Vector4::repeat(1000.0));
    }

    #[test]
    fn allocation_keeps_roll_over_yaw_when_saturated() {
        let m = mixer();
        let a = Airframe::table1();
        // Achievable: exact.
        let w = Wrench {
            thrust: a.weight(),
            torque: Vector3::new(0.01, -0.01, 0.001),
        };
        let got = m.forward(&m.allocate(&w));
        assert!((got.thrust - w.thrust).abs() < 1e-9 && (got.torque - w.torque).norm() < 1e-9);
        // Huge yaw demand with a roll demand: roll kept exactly, yaw reduced, speeds in range.
        let w = Wrench {
            thrust: a.weight(),
            torque: Vector3::new(0.05, 0.0, 1.0),
        };
        let speeds = m.allocate(&w);
        assert!(speeds.iter().all(|x| (0.0..=1000.0).contains(x)));
        let got = m.forward(&speeds);
        assert!((got.torque.x - 0.05).abs() < 1e-9, "{}", got.torque);
        assert!(got.torque.z > 0.0 && got.torque.z < 1.0);
        // Zero thrust with a roll demand: the collective rises to make the roll possible.
        let w = Wrench {
            thrust: 0.0,
            torque: Vector3::new(0.05, 0.0, 0.0),
        };
        let got = m.forward(&m.allocate(&w));
        assert!((got.torque.x - 0.05).abs() < 1e-9);
    }

    proptest! {
        #[test]
        fn inverse_round_trips(w in proptest::array::uniform4(0.0f64..1000.0)) {
            let m = mixer();
            let w = Vector4::from(w);
            let wrench = m.forward(&w);
            let back = m.rotor_speeds(&wrench);
            prop_assert!((back - w).norm() < 1e-6, "{} vs {}", back, w);
            let again = m.forward(&back);
            prop_assert!((again.thrust - wrench.thrust).abs() < 1e-9);
            prop_assert!((again.torque - wrench.torque).norm() < 1e-9);
        }
    }
}
