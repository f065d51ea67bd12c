//! The quadrotor model both sides share (paper, Section 2): the Euler-rate matrix `W` of eq. (2)
//! with its inverse and time derivative, the gyroscopic torque (6), and the mixer of eqs. (5)
//! and (7) with its inverse. Pure functions: no I/O, no clock.
//!
//! `vehicle-sim` integrates the plant with them; `offboard`'s laws (19)-(22) invert them. Flying
//! a real autopilot therefore links this module and nothing of the simulator.
//!
//! World frame ENU, body frame FLU. The paper's "+" layout (reading note 3): rotor 1 front,
//! 2 right, 3 back, 4 left; 1 and 3 spin counter-clockwise seen from above. PX4's X layout and a
//! thrust linear in the command (SIH's plant) are the airframe's `layout` and `thrust_curve`.

use crate::airframe::{Layout, ThrustCurve};
use crate::Airframe;
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};
use std::f64::consts::FRAC_1_SQRT_2;

/// Eq. (2): `W(phi, theta)`, mapping body rates (rad/s) to Z-Y-X Euler-angle rates (rad/s).
///
/// ```text
///     [1  sin(phi) tan(theta)  cos(phi) tan(theta)]
/// W = [0  cos(phi)            -sin(phi)           ]
///     [0  sin(phi) sec(theta)  cos(phi) sec(theta)]
/// ```
/// Singular at `theta = +-90 deg`.
#[inline]
pub fn euler_rate_matrix(phi: f64, theta: f64) -> Matrix3<f64> {
    let (sp, cp) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let tt = st / ct;
    Matrix3::new(1.0, sp * tt, cp * tt, 0.0, cp, -sp, 0.0, sp / ct, cp / ct)
}

/// The inverse of `W` (eq. 2): Euler-angle rates to body rates.
///
/// ```text
///          [1   0        -sin(theta)         ]
/// W^-1  =  [0   cos(phi)  sin(phi) cos(theta)]
///          [0  -sin(phi)  cos(phi) cos(theta)]
/// ```
/// Defined everywhere (it is singular at `theta = +-90 deg`, where `W` does not exist).
#[inline]
pub fn euler_rate_matrix_inverse(phi: f64, theta: f64) -> Matrix3<f64> {
    let (sp, cp) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    Matrix3::new(1.0, 0.0, -st, 0.0, cp, sp * ct, 0.0, -sp, cp * ct)
}

/// The time derivative `W'` of eq. (2)'s matrix for Euler rates `(phi', theta')` (rad/s), 1/s.
#[inline]
pub fn euler_rate_matrix_dot(phi: f64, theta: f64, phi_dot: f64, theta_dot: f64) -> Matrix3<f64> {
    let (sp, cp) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let tt = st / ct;
    let sec = 1.0 / ct;
    let sec2 = sec * sec;
    Matrix3::new(
        0.0,
        cp * phi_dot * tt + sp * sec2 * theta_dot,
        -sp * phi_dot * tt + cp * sec2 * theta_dot,
        0.0,
        -sp * phi_dot,
        -cp * phi_dot,
        0.0,
        cp * phi_dot * sec + sp * sec * tt * theta_dot,
        -sp * phi_dot * sec + cp * sec * tt * theta_dot,
    )
}

/// Eq. (6): gyroscopic torque of the spinning rotors on the body, N m (FLU), for body rates
/// `Omega` (rad/s), rotor speeds `w_i` (rad/s), rotor inertia `I_r` (kg m^2) and each rotor's
/// spin sign `s_i` ([`Airframe::spins`]: +1 counter-clockwise seen from above).
///
/// `G_a = I_r (Omega x e_z) sum(s_i w_i)`: `w1 - w2 + w3 - w4` in the paper's "+" (1 and 3
/// counter-clockwise), `w1 + w2 - w3 - w4` in PX4's X.
#[inline]
pub fn gyroscopic_torque(
    body_rates: &Vector3<f64>,
    rotor_speeds: &Vector4<f64>,
    rotor_inertia: f64,
    spins: &[f64; 4],
) -> Vector3<f64> {
    let (w, s) = (rotor_speeds, spins);
    let imbalance = s[0] * w[0] + s[1] * w[1] + s[2] * w[2] + s[3] * w[3];
    body_rates.cross(&Vector3::z()) * (rotor_inertia * imbalance)
}

/// Total thrust along body +z (N) and body torques (FLU, N m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wrench {
    /// `T`, N.
    pub thrust: f64,
    /// `tau_a = (roll, pitch, yaw)`, N m, body frame FLU.
    pub torque: Vector3<f64>,
}

/// The mixer of eqs. (5) and (7) for one airframe, in rotor efforts `e_i` (rad^2/s^2): a rotor
/// gives thrust `b e_i` and reaction torque `k e_i`, with `e_i = w_i^2` on the paper's curve and
/// `w_max w_i` on the linear one ([`ThrustCurve`]).
///
/// The paper's "+" layout:
/// ```text
/// T      = b (e1 + e2 + e3 + e4)          (5)
/// tau_1  = b l (e4 - e2)                  (7) roll
/// tau_2  = b l (e3 - e1)                  (7) pitch
/// tau_3  = k (e2 + e4 - e1 - e3)          (7) yaw
/// ```
/// PX4's X, with `d = l / sqrt 2` along each axis (1 front right, 2 rear left, 3 front left,
/// 4 rear right; 1 and 2 counter-clockwise):
/// ```text
/// T      = b (e1 + e2 + e3 + e4)
/// tau_1  = b d (-e1 + e2 + e3 - e4)       roll
/// tau_2  = b d (-e1 + e2 - e3 + e4)       pitch
/// tau_3  = k (-e1 - e2 + e3 + e4)         yaw
/// ```
/// Rotors placed one by one (`layout = "rotors"`), rotor i at `(x_i, y_i)` (FLU) with spin
/// sign `s_i` (+1 counter-clockwise):
/// ```text
/// T      = b sum(e_i)
/// tau_1  = b sum(y_i e_i)                 roll
/// tau_2  = -b sum(x_i e_i)                pitch
/// tau_3  = -k sum(s_i e_i)                yaw
/// ```
/// The inverse solves this linear system for `e`, then `w_i = sqrt(max(e_i, 0))` (reading
/// note 9) or `max(e_i, 0) / w_max`, clamped to `[0, w_max]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mixer {
    /// `b`, N s^2/rad^2.
    pub b: f64,
    /// `k`, N m s^2/rad^2.
    pub k: f64,
    /// `l`, m.
    pub l: f64,
    /// `w_max`, the limit the rotor speeds are clamped to, rad/s.
    pub w_max: f64,
    /// The airframe's `w_max`, rad/s: the full command, the linear curve's scale (apart from
    /// `w_max` so that a mixer may drop the limit and keep the curve).
    pub full_speed: f64,
    /// Where the rotors sit.
    pub shape: Shape,
    /// Effort against rotor speed.
    pub curve: ThrustCurve,
}

/// The matrix of rotors placed one by one (`layout = "rotors"`): rows thrust, roll, pitch, yaw
/// (N, N m) per rotor effort (rad^2/s^2), `[b; b y_i; -b x_i; -k s_i]` for rotor i.
fn rotor_matrix(a: &Airframe) -> Matrix4<f64> {
    let (b, k) = (a.thrust_coefficient, a.drag_torque_coefficient);
    let spins = a.spins();
    let mut m = Matrix4::zeros();
    for (i, [x, y]) in a.rotor_positions().into_iter().enumerate() {
        m[(0, i)] = b;
        m[(1, i)] = b * y;
        m[(2, i)] = -b * x;
        m[(3, i)] = -k * spins[i];
    }
    m
}

/// Eqs. (5), (7): the wrench of rotor speeds `w` (rad/s) on airframe `a`, as
/// [`Mixer::forward`] without building the inverse (the plant's derivative needs only this).
#[inline]
pub fn wrench(a: &Airframe, w: &Vector4<f64>) -> Wrench {
    match a.layout {
        Layout::Rotors => {
            let e = w.map(|wi| a.thrust_curve.effort(wi, a.rotor_speed_max));
            let m = rotor_matrix(a) * e;
            Wrench {
                thrust: m[0],
                torque: Vector3::new(m[1], m[2], m[3]),
            }
        }
        Layout::Plus | Layout::X => Mixer::new(a).forward(w),
    }
}

/// A mixer's rotor geometry: one of the symmetric layouts, written out as the equations above,
/// or the matrix of rotors placed one by one with its inverse.
// The placed rotors' matrices (256 bytes) stay inline: a mixer is built once per airframe and
// held by value in the loops that use it every step, where a box would cost a pointer chase.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// The paper's "+".
    Plus,
    /// PX4's quad X.
    X,
    /// Rotors placed one by one.
    Rotors {
        /// Rows thrust, roll, pitch, yaw (N, N m) per rotor effort (rad^2/s^2).
        forward: Matrix4<f64>,
        /// Its inverse (NaN where the forward matrix is singular).
        inverse: Matrix4<f64>,
    },
}

impl Shape {
    /// The geometry of an airframe's layout.
    pub fn of(a: &Airframe) -> Self {
        match a.layout {
            Layout::Plus => Shape::Plus,
            Layout::X => Shape::X,
            Layout::Rotors => {
                let forward = rotor_matrix(a);
                let inverse = forward
                    .try_inverse()
                    .unwrap_or_else(|| Matrix4::repeat(f64::NAN));
                Shape::Rotors { forward, inverse }
            }
        }
    }
}

impl Mixer {
    /// The mixer of an airframe.
    pub fn new(a: &Airframe) -> Self {
        Self {
            b: a.thrust_coefficient,
            k: a.drag_torque_coefficient,
            l: a.arm_length,
            w_max: a.rotor_speed_max,
            full_speed: a.rotor_speed_max,
            shape: Shape::of(a),
            curve: a.thrust_curve,
        }
    }

    /// Whether the rotors cannot give every thrust and torque: the matrix of rotors placed one
    /// by one is singular, or so ill-conditioned that its inverse does not invert it (the
    /// symmetric layouts never are).
    pub fn is_degenerate(&self) -> bool {
        match self.shape {
            Shape::Plus | Shape::X => false,
            Shape::Rotors { forward, inverse } => {
                inverse.iter().any(|v| !v.is_finite())
                    || (forward * inverse - Matrix4::identity()).amax() > 1e-6
            }
        }
    }

    /// The largest effort of a rotor, `e(w_max) = w_max^2` on either curve, rad^2/s^2.
    #[inline]
    pub fn effort_max(&self) -> f64 {
        self.w_max * self.w_max
    }

    /// Eqs. (5), (7): the wrench produced by rotor speeds `w` (rad/s).
    #[inline(always)]
    pub fn forward(&self, w: &Vector4<f64>) -> Wrench {
        let e = w.map(|wi| self.curve.effort(wi, self.full_speed));
        let thrust = self.b * (e[0] + e[1] + e[2] + e[3]);
        let torque = match self.shape {
            Shape::Plus => {
                let bl = self.b * self.l;
                Vector3::new(
                    bl * (e[3] - e[1]),
                    bl * (e[2] - e[0]),
                    self.k * (e[1] + e[3] - e[0] - e[2]),
                )
            }
            Shape::X => {
                let bd = self.b * self.l * FRAC_1_SQRT_2;
                Vector3::new(
                    bd * (-e[0] + e[1] + e[2] - e[3]),
                    bd * (-e[0] + e[1] - e[2] + e[3]),
                    self.k * (-e[0] - e[1] + e[2] + e[3]),
                )
            }
            Shape::Rotors { forward, .. } => {
                let m = forward * e;
                return Wrench {
                    thrust: m[0],
                    torque: Vector3::new(m[1], m[2], m[3]),
                };
            }
        };
        Wrench { thrust, torque }
    }

    /// The exact inverse of eqs. (5), (7): rotor efforts `e_i` (rad^2/s^2) for a thrust `T`
    /// (N) and torques `tau` (N m). Entries may be negative where the wrench is not achievable.
    #[inline]
    pub fn inverse_effort(&self, thrust: f64, torque: &Vector3<f64>) -> Vector4<f64> {
        match self.shape {
            Shape::Plus => {
                let bl = self.b * self.l;
                // e1 + e3 = a13, e2 + e4 = a24.
                let a24 = 0.5 * (thrust / self.b + torque.z / self.k);
                let a13 = 0.5 * (thrust / self.b - torque.z / self.k);
                Vector4::new(
                    0.5 * (a13 - torque.y / bl),
                    0.5 * (a24 - torque.x / bl),
                    0.5 * (a13 + torque.y / bl),
                    0.5 * (a24 + torque.x / bl),
                )
            }
            Shape::X => {
                // The four rows are orthogonal with norm 2: e = M^T (T/b, tau1/bd, tau2/bd,
                // tau3/k) / 4.
                let bd = self.b * self.l * FRAC_1_SQRT_2;
                let (t, r, p, y) = (
                    thrust / self.b,
                    torque.x / bd,
                    torque.y / bd,
                    torque.z / self.k,
                );
                Vector4::new(t - r - p - y, t + r + p - y, t + r - p + y, t - r + p + y) * 0.25
            }
            Shape::Rotors { inverse, .. } => {
                inverse * Vector4::new(thrust, torque.x, torque.y, torque.z)
            }
        }
    }

    /// Rotor speeds (rad/s) for efforts (rad^2/s^2): the curve's inverse, negative efforts
    /// giving 0, and the `[0, w_max]` limit; NaN gives 0.
    #[inline]
    pub fn speeds(&self, e: &Vector4<f64>) -> Vector4<f64> {
        clamp_rotor_speeds(
            &e.map(|ei| self.curve.speed(ei, self.full_speed)),
            self.w_max,
        )
    }

    /// Rotor speeds (rad/s) for a wrench: the inverse, the curve's inverse (reading note 9 on
    /// the paper's), and the `[0, w_max]` limit. Non-finite input gives zero speeds for the
    /// non-finite entries.
    #[inline]
    pub fn rotor_speeds(&self, wrench: &Wrench) -> Vector4<f64> {
        self.speeds(&self.inverse_effort(wrench.thrust, &wrench.torque))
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
    use crate::airframe::Spin;
    use nalgebra::UnitQuaternion;
    use proptest::prelude::*;

    fn mixer() -> Mixer {
        Mixer::new(&Airframe::table1())
    }

    /// Spin signs of the paper's "+" and of PX4's X.
    const PLUS: [f64; 4] = [1.0, -1.0, 1.0, -1.0];
    const X: [f64; 4] = [1.0, 1.0, -1.0, -1.0];

    /// An airframe of rotors placed one by one at these FLU positions, with these spins.
    fn placed(positions: [[f64; 2]; 4], spins: [Spin; 4]) -> Airframe {
        let mut a = Airframe::named("px4-sih-quadx").unwrap();
        a.layout = Layout::Rotors;
        a.rotors = positions
            .iter()
            .zip(spins)
            .map(|(&position, spin)| crate::airframe::Rotor { position, spin })
            .collect();
        a
    }

    #[test]
    fn rotors_placed_as_px4s_x_mix_as_the_x_layout() {
        let x = Airframe::named("px4-sih-quadx").unwrap();
        let d = x.arm_length * FRAC_1_SQRT_2;
        use crate::airframe::Spin::{Ccw, Cw};
        let a = placed([[d, -d], [-d, d], [d, d], [-d, -d]], [Ccw, Ccw, Cw, Cw]);
        assert_eq!(a.validate().map_err(|e| e.to_string()), Ok(()));
        assert_eq!(a.spins(), X);
        let (mx, ma) = (Mixer::new(&x), Mixer::new(&a));
        for w in [
            Vector4::new(100.0, 900.0, 400.0, 650.0),
            Vector4::new(800.0, 10.0, 999.0, 0.0),
        ] {
            let (fx, fa) = (mx.forward(&w), ma.forward(&w));
            assert!((fx.thrust - fa.thrust).abs() < 1e-9);
            assert!(
                (fx.torque - fa.torque).norm() < 1e-12,
                "{} {}",
                fx.torque,
                fa.torque
            );
            let (ex, ea) = (
                mx.inverse_effort(fx.thrust, &fx.torque),
                ma.inverse_effort(fa.thrust, &fa.torque),
            );
            assert!((ex - ea).norm() < 1e-3 * ex.norm(), "{ex} vs {ea}");
        }
    }

    #[test]
    fn a_rotor_left_of_centre_rolls_right_one_in_front_pitches_nose_up() {
        // Sign test of the placed rotors' rows in FLU: thrust at +y gives +x torque (left
        // side up), thrust at +x gives -y torque (nose up), a counter-clockwise rotor's
        // reaction turns the body clockwise (-z).
        use crate::airframe::Spin::{Ccw, Cw};
        let a = placed(
            [[0.0, 0.2], [0.0, -0.2], [0.25, 0.0], [-0.25, 0.0]],
            [Ccw, Ccw, Cw, Cw],
        );
        let m = Mixer::new(&a);
        let one = |i: usize| {
            let mut w = Vector4::zeros();
            w[i] = 500.0;
            m.forward(&w).torque
        };
        assert!(one(0).x > 0.0 && one(1).x < 0.0);
        assert!(one(2).y < 0.0 && one(3).y > 0.0);
        assert!(one(0).z < 0.0 && one(2).z > 0.0);
    }

    #[test]
    fn an_asymmetric_frame_hovers_and_rolls_by_its_own_arms() {
        // PX4's Iris (10016_none_iris): the rear arms are shorter, the front and rear rotors
        // equally far from the centre along x, so all four carry a quarter of the weight.
        let a = Airframe::named("px4-none-iris").unwrap();
        let m = Mixer::new(&a);
        let e = m.inverse_effort(a.weight(), &Vector3::zeros());
        assert!(e.iter().all(|&ei| ei > 0.0), "{e}");
        let back = m.forward(&m.speeds(&e));
        assert!((back.thrust - a.weight()).abs() < 1e-9 * a.weight());
        assert!(back.torque.norm() < 1e-9, "{}", back.torque);
        for ei in e.iter() {
            assert!((ei - e[0]).abs() < 1e-9 * e[0], "{e}");
        }
        // A roll torque moves each rotor by the same effort, +- tau / (b sum |y_i|): the
        // arms' lateral reach 2 (0.245 + 0.1875) m, not four equal arms'.
        let de = m.inverse_effort(a.weight(), &Vector3::new(0.1, 0.0, 0.0)) - e;
        let c = 0.1 / (a.thrust_coefficient * 2.0 * (0.245 + 0.1875));
        let want = Vector4::new(-c, c, c, -c);
        assert!((de - want).norm() < 1e-6 * c, "{de} vs {want}");
    }

    #[test]
    fn rotors_on_one_line_are_refused() {
        use crate::airframe::Spin::{Ccw, Cw};
        let a = placed(
            [[0.1, 0.0], [0.2, 0.0], [-0.1, 0.0], [-0.2, 0.0]],
            [Ccw, Cw, Ccw, Cw],
        );
        let e = a.validate().unwrap_err().to_string();
        assert!(e.contains("singular"), "{e}");
        let mut b = a.clone();
        b.rotors.pop();
        assert!(b.validate().unwrap_err().to_string().contains("four"));
        let mut c = Airframe::table1();
        c.rotors = a.rotors.clone();
        assert!(c.validate().unwrap_err().to_string().contains("layout"));
    }

    #[test]
    fn w_matrix_maps_body_rates_to_euler_rates() {
        // A constant body rate Omega turns the attitude by exp(Omega h): compare central
        // differences of the Euler angles with W Omega.
        let e0 = Vector3::new(0.3, -0.4, 1.0);
        let q0 = crate::frames::from_euler_zyx(&e0);
        let omega = Vector3::new(0.2, -0.1, 0.3);
        let h = 1e-6;
        let turn = |dt: f64| q0 * UnitQuaternion::from_scaled_axis(omega * dt);
        let euler = |q: UnitQuaternion<f64>| crate::frames::euler_zyx(&q);
        let numeric = (euler(turn(h)) - euler(turn(-h))) / (2.0 * h);
        let analytic = euler_rate_matrix(e0.x, e0.y) * omega;
        assert!(
            (numeric - analytic).norm() < 1e-8,
            "{numeric} vs {analytic}"
        );
        let inv = euler_rate_matrix_inverse(e0.x, e0.y);
        assert!((inv * euler_rate_matrix(e0.x, e0.y) - Matrix3::identity()).norm() < 1e-12);
    }

    #[test]
    fn w_dot_matches_numerical_differentiation() {
        let (phi, theta) = (0.4, -0.7);
        let (pd, td) = (0.9, -1.3);
        let h = 1e-6;
        let numeric = (euler_rate_matrix(phi + pd * h, theta + td * h)
            - euler_rate_matrix(phi - pd * h, theta - td * h))
            / (2.0 * h);
        let analytic = euler_rate_matrix_dot(phi, theta, pd, td);
        assert!(
            (numeric - analytic).norm() < 1e-7,
            "{numeric} vs {analytic}"
        );
    }

    #[test]
    fn gyroscopic_torque_changes_sign_with_rotor_imbalance() {
        let omega = Vector3::new(0.5, -0.2, 0.1);
        let ccw_fast = Vector4::new(700.0, 600.0, 700.0, 600.0);
        let cw_fast = Vector4::new(600.0, 700.0, 600.0, 700.0);
        let g1 = gyroscopic_torque(&omega, &ccw_fast, 3.36e-5, &PLUS);
        let g2 = gyroscopic_torque(&omega, &cw_fast, 3.36e-5, &PLUS);
        assert!(g1.norm() > 0.0);
        assert!((g1 + g2).norm() < 1e-15, "{g1} vs {g2}");
        // (Omega x e_z) = (q, -p, 0): no yaw component, and zero for a pure yaw rate.
        assert_eq!(g1.z, 0.0);
        let balanced = Vector4::repeat(650.0);
        assert_eq!(
            gyroscopic_torque(&omega, &balanced, 3.36e-5, &PLUS),
            Vector3::zeros()
        );
        assert_eq!(
            gyroscopic_torque(&Vector3::z(), &ccw_fast, 3.36e-5, &PLUS),
            Vector3::zeros()
        );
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

    fn sih() -> Mixer {
        Mixer::new(&Airframe::named("px4-sih-quadx").unwrap())
    }

    #[test]
    fn x_torque_signs_follow_px4s_rotor_positions() {
        // PX4 quad X, FLU: 1 front right, 2 rear left (CCW), 3 front left, 4 rear right (CW).
        let m = sih();
        let base = Vector4::repeat(500.0);
        let faster = |i: usize| {
            let mut w = base;
            w[i] += 10.0;
            m.forward(&w).torque
        };
        // Front right faster: roll left (-x), nose up (-y), CCW rotor => clockwise yaw (-z).
        let t = faster(0);
        assert!(t.x < 0.0 && t.y < 0.0 && t.z < 0.0, "{t}");
        // Rear left: roll right, nose down, clockwise yaw.
        let t = faster(1);
        assert!(t.x > 0.0 && t.y > 0.0 && t.z < 0.0, "{t}");
        // Front left: roll right, nose up, counter-clockwise yaw.
        let t = faster(2);
        assert!(t.x > 0.0 && t.y < 0.0 && t.z > 0.0, "{t}");
        // Rear right: roll left, nose down, counter-clockwise yaw.
        let t = faster(3);
        assert!(t.x < 0.0 && t.y > 0.0 && t.z > 0.0, "{t}");
    }

    #[test]
    fn x_matches_sihs_equations_in_frd() {
        // SIH: Mt_B = (L T_MAX (-u1 + u2 + u3 - u4), L T_MAX (u1 - u2 + u3 - u4),
        // Q_MAX (u1 + u2 - u3 - u4)) in FRD with L = 0.2, T_MAX = 5, Q_MAX = 0.1.
        let m = sih();
        let u = Vector4::new(0.7, 0.4, 0.55, 0.3);
        let got = m.forward(&(u * m.w_max));
        let frd = Vector3::new(
            0.2 * 5.0 * (-u[0] + u[1] + u[2] - u[3]),
            0.2 * 5.0 * (u[0] - u[1] + u[2] - u[3]),
            0.1 * (u[0] + u[1] - u[2] - u[3]),
        );
        let flu = crate::frames::frd_to_flu(&frd);
        assert!((got.torque - flu).norm() < 1e-9, "{} vs {flu}", got.torque);
        assert!((got.thrust - 5.0 * u.sum()).abs() < 1e-9);
    }

    #[test]
    fn the_x_gyroscopic_term_counts_rotors_1_and_2_as_counter_clockwise() {
        let omega = Vector3::new(0.5, -0.2, 0.1);
        let w = Vector4::new(700.0, 700.0, 600.0, 600.0);
        assert!(gyroscopic_torque(&omega, &w, 1e-5, &X).norm() > 0.0);
        assert_eq!(gyroscopic_torque(&omega, &w, 1e-5, &PLUS), Vector3::zeros());
    }

    #[test]
    fn unreachable_wrench_saturates_without_nan() {
        let m = mixer();
        let w_max = Airframe::table1().rotor_speed_max;
        let w = m.rotor_speeds(&Wrench {
            thrust: 1.0,
            torque: Vector3::new(5.0, 0.0, 0.0),
        });
        assert!(w.iter().all(|x| x.is_finite() && *x >= 0.0 && *x <= w_max));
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
        assert_eq!(w, Vector4::repeat(w_max));
    }

    #[test]
    fn clamp_maps_nan_to_zero_and_limits_both_ends() {
        let w = clamp_rotor_speeds(&Vector4::new(5000.0, -10.0, f64::NAN, 100.0), 1000.0);
        assert_eq!(w, Vector4::new(1000.0, 0.0, 0.0, 100.0));
    }

    proptest! {
        #[test]
        fn inverse_round_trips(w in proptest::array::uniform4(0.0f64..1000.0), x in any::<bool>()) {
            let m = if x { sih() } else { mixer() };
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
