//! The rigid-body and rotor model of the paper, Section 2, eqs. (1)-(7).
//!
//! ```text
//! p'       = v                                             (1)
//! theta'   = W(phi, theta) Omega                           (2)  (integrated as q' = q (0,Omega)/2)
//! m v'     = -m g e_z + T R e_z  [- c (v - wind)]           (3)  (wind: steady + gusts)
//! I Omega' = -Omega x I Omega - G_a + tau_a  [- c_w Omega]  (4)
//! T        = b sum w_i^2                                   (5)
//! G_a      = sum I_r (Omega x e_z) (-1)^(i+1) w_i          (6)
//! tau_a    = (b l (w4^2 - w2^2), b l (w3^2 - w1^2),
//!             k (w2^2 + w4^2 - w1^2 - w3^2))               (7)
//! ```
//! World frame ENU, body frame FLU, "+" layout (reading note 3); the airframe may instead put
//! the rotors in PX4's X and make thrust linear in the command (SIH's plant: `b w_max w` for
//! `b w^2` in (5) and (7); see [`crate::model::Mixer`]), and add SIH's angular drag
//! `-c_w Omega`. The attitude is integrated as a
//! unit quaternion so the model has no singularity at theta = +-90 deg. The pieces the control
//! laws share — `W` of (2), the gyroscopic torque (6), the mixer (5)/(7) — live in
//! [`crate::model`].

use crate::model::{gyroscopic_torque, wrench, Wrench};
use crate::state::{Derivative, State};
use crate::Airframe;
use nalgebra::{Quaternion, Vector3, Vector4};

/// Eqs. (1)-(7): the state derivative under rotor-speed commands `w_cmd` (rad/s, already
/// clamped to `[0, w_max]`) in the air velocity `wind` (m/s, ENU: the steady wind plus gusts;
/// it acts only through the linear drag). Pure: no I/O, no clock.
///
/// The forces and torques come from the current rotor speeds `state.rotor_speeds`; with a motor
/// time constant `tau_m > 0` they follow the command as `w' = (w_cmd - w) / tau_m`, otherwise
/// they are held (the caller sets them to the command).
#[inline]
pub fn derivative(
    state: &State,
    w_cmd: &Vector4<f64>,
    a: &Airframe,
    wind: &Vector3<f64>,
) -> Derivative {
    let wrench = wrench(a, &state.rotor_speeds);
    let inertia = Vector3::from(a.inertia);
    let held = Held {
        wrench: &wrench,
        spins: &a.spins(),
        inverse_inertia: &inertia.map(|i| 1.0 / i),
    };
    derivative_from(state, w_cmd, a, wind, &held)
}

/// What [`derivative_from`] is handed already computed: a plant keeps its mixer, spins and
/// inverse inertia, and without motor lag computes the rotors' wrench once a step (the rotor
/// speeds do not change within it).
pub(crate) struct Held<'a> {
    /// The wrench (5)/(7) of the state's rotor speeds.
    pub wrench: &'a Wrench,
    /// The rotors' spin signs (6).
    pub spins: &'a [f64; 4],
    /// `I^-1` per body axis, 1/(kg m^2).
    pub inverse_inertia: &'a Vector3<f64>,
}

/// [`derivative`] with what does not change from one evaluation to the next held ([`Held`]).
/// Written out component by component: a plant evaluates it four times a step, and a vector of
/// plants millions of times a second.
#[inline(always)]
pub(crate) fn derivative_from(
    state: &State,
    w_cmd: &Vector4<f64>,
    a: &Airframe,
    wind: &Vector3<f64>,
    held: &Held<'_>,
) -> Derivative {
    let w = &state.rotor_speeds;
    let o = &state.body_rates;
    let q = state.attitude.quaternion();
    let (qw, qx, qy, qz) = (q.w, q.i, q.j, q.k);

    // (3): translational dynamics in the world frame; `R e_z` is the third column of R(q).
    let body_z_world = Vector3::new(
        2.0 * (qx * qz + qw * qy),
        2.0 * (qy * qz - qw * qx),
        qw * qw - qx * qx - qy * qy + qz * qz,
    );
    let mut accel = body_z_world * (held.wrench.thrust / a.mass);
    accel.z -= a.gravity;
    if a.linear_drag > 0.0 {
        accel -= (state.velocity - wind) * (a.linear_drag / a.mass);
    }

    // (4) with (6) and (7): rotational dynamics in the body frame.
    let i = &a.inertia;
    let i_omega = Vector3::new(i[0] * o.x, i[1] * o.y, i[2] * o.z);
    // Omega x (I Omega)
    let coriolis = o.cross(&i_omega);
    let gyro = gyroscopic_torque(o, w, a.rotor_inertia, held.spins);
    let mut torque = held.wrench.torque - coriolis - gyro;
    if a.angular_drag > 0.0 {
        torque -= o * a.angular_drag;
    }
    let omega_dot = torque.component_mul(held.inverse_inertia);

    // Attitude kinematics (the quaternion form of (2)): q' = q (0, Omega) / 2.
    let q_dot = Quaternion::new(
        0.5 * (-qx * o.x - qy * o.y - qz * o.z),
        0.5 * (qw * o.x + qy * o.z - qz * o.y),
        0.5 * (qw * o.y + qz * o.x - qx * o.z),
        0.5 * (qw * o.z + qx * o.y - qy * o.x),
    );

    let rotor_dot = if a.motor_time_constant > 0.0 {
        (w_cmd - w) / a.motor_time_constant
    } else {
        Vector4::zeros()
    };

    Derivative {
        position: state.velocity,
        velocity: accel,
        attitude: q_dot,
        body_rates: omega_dot,
        rotor_speeds: rotor_dot,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Plant;
    use nalgebra::UnitQuaternion;

    fn table1() -> Airframe {
        Airframe::table1()
    }

    #[test]
    fn hover_speeds_hold_the_vehicle_still() {
        let a = table1();
        let w = Vector4::repeat(a.hover_rotor_speed());
        let mut plant = Plant::new(a);
        for _ in 0..10_000 {
            plant.step(&w, 1e-3);
        }
        let drift = plant.state.position.norm();
        assert!(drift < 1e-9, "drift {drift:e} m over 10 s");
        assert!(plant.state.body_rates.norm() < 1e-12);
    }

    fn sih() -> Airframe {
        Airframe::named("px4-sih-quadx").unwrap()
    }

    #[test]
    fn sih_hovers_at_the_linear_command_mg_over_t_max() {
        let a = sih();
        // SIH: T = T_MAX (u1 + u2 + u3 + u4), so hover is u = m g / (4 T_MAX) = 0.490.
        let u = a.mass * a.gravity / (4.0 * 5.0);
        let w = Vector4::repeat(u * a.rotor_speed_max);
        let s = State {
            rotor_speeds: w,
            ..State::default()
        };
        let d = derivative(&s, &w, &a, &Vector3::zeros());
        assert!(d.velocity.norm() < 1e-12, "{}", d.velocity);
        assert!(d.body_rates.norm() < 1e-12, "{}", d.body_rates);
        assert!((a.hover_rotor_speed() - u * a.rotor_speed_max).abs() < 1e-9);
    }

    #[test]
    fn sihs_linear_and_angular_drag_oppose_the_motion() {
        let a = sih();
        let w = Vector4::repeat(a.hover_rotor_speed());
        let s = State {
            velocity: Vector3::new(2.0, 0.0, 0.0),
            body_rates: Vector3::new(0.0, 0.0, 1.0),
            rotor_speeds: w,
            ..State::default()
        };
        let d = derivative(&s, &w, &a, &Vector3::zeros());
        // Fa_E = -SIH_KDV v: -1 N s/m x 2 m/s on 1 kg.
        assert!((d.velocity.x + 2.0).abs() < 1e-12, "{}", d.velocity);
        // Ma_B = -SIH_KDW w: -0.025 N m s/rad x 1 rad/s on I_z 0.030 (no gyro: I_r = 0).
        assert!(
            (d.body_rates.z + 0.025 / 0.030).abs() < 1e-12,
            "{}",
            d.body_rates
        );
    }

    #[test]
    fn sihs_motors_lag_by_t_tau() {
        let a = sih();
        let mut plant = Plant::new(a.clone());
        let cmd = Vector4::repeat(a.rotor_speed_max);
        for _ in 0..50 {
            plant.step(&cmd, 1e-3);
        }
        // After one SIH_T_TAU (0.05 s) a first-order lag has covered 1 - 1/e of the step.
        let frac = plant.state.rotor_speeds[0] / a.rotor_speed_max;
        assert!((frac - (1.0 - (-1f64).exp())).abs() < 1e-3, "{frac}");
    }

    #[test]
    fn free_fall_with_rotors_stopped() {
        let mut plant = Plant::new(table1());
        let t = 2.0;
        for _ in 0..2000 {
            plant.step(&Vector4::zeros(), 1e-3);
        }
        let expect = -0.5 * 9.81 * t * t;
        assert!(
            (plant.state.position.z - expect).abs() < 1e-9,
            "{}",
            plant.state.position.z
        );
        assert!((plant.state.velocity.z + 9.81 * t).abs() < 1e-9);
        assert!(plant.state.position.xy().norm() < 1e-12);
    }

    #[test]
    fn pure_roll_torque_gives_phi_ddot_tau_over_ix() {
        let a = table1();
        // Rotor 4 (left) faster than rotor 2 (right) by the same thrust as 1 and 3 keep: roll.
        let wh = a.hover_rotor_speed();
        let w = Vector4::new(wh, wh - 20.0, wh, wh + 20.0);
        let s = State {
            rotor_speeds: w,
            ..State::default()
        };
        let d = derivative(&s, &w, &a, &Vector3::zeros());
        let tau = a.thrust_coefficient * a.arm_length * (w[3] * w[3] - w[1] * w[1]);
        assert!(tau > 0.0, "left rotor faster rolls right (positive roll)");
        assert!((d.body_rates.x - tau / a.inertia[0]).abs() < 1e-12);
        assert!(d.body_rates.y.abs() < 1e-15);
        // Equal speeds on 2 and 4 changed the (2,4) vs (1,3) balance: yaw torque appears too.
        let yaw = a.drag_torque_coefficient * (w[1] * w[1] + w[3] * w[3] - 2.0 * wh * wh);
        assert!((d.body_rates.z - yaw / a.inertia[2]).abs() < 1e-12);
    }

    #[test]
    fn roll_torque_from_rest_matches_integrated_angle() {
        let a = table1();
        let wh = a.hover_rotor_speed();
        // Rotor 4 up, rotor 2 down so that T and the yaw torque stay as at hover.
        let d = 10.0;
        let w4 = (wh * wh + 2.0 * wh * d).sqrt();
        let w2 = (wh * wh - 2.0 * wh * d).sqrt();
        let w = Vector4::new(wh, w2, wh, w4);
        let tau = a.thrust_coefficient * a.arm_length * (w4 * w4 - w2 * w2);
        let mut plant = Plant::new(a.clone());
        let t = 0.1;
        for _ in 0..100 {
            plant.step(&w, 1e-3);
        }
        let phi = plant.state.euler().x;
        let expect = 0.5 * tau / a.inertia[0] * t * t;
        assert!(
            (phi - expect).abs() / expect < 1e-3,
            "phi {phi} vs {expect}"
        );
    }

    #[test]
    fn gyroscopic_coupling_appears_in_the_rate_dynamics() {
        let a = table1();
        let w = Vector4::new(700.0, 600.0, 700.0, 600.0);
        let s = State {
            body_rates: Vector3::new(1.0, 0.0, 0.0),
            rotor_speeds: w,
            ..State::default()
        };
        let d = derivative(&s, &w, &a, &Vector3::zeros());
        // Omega = (p, 0, 0) with the CCW pair 200 rad/s faster: G_a = I_r (0, -p, 0) 200, so
        // (4) gives q' = +I_r p 200 / I_y.
        let expect_q_dot = a.rotor_inertia * 200.0 * 1.0 / a.inertia[1];
        assert!(
            (d.body_rates.y - expect_q_dot).abs() < 1e-9,
            "{}",
            d.body_rates.y
        );
    }

    #[test]
    fn tilted_thrust_accelerates_sideways() {
        // Rolled right (phi > 0, facing east) the body z axis leans to world -y (south), and
        // so does the thrust.
        let a = table1();
        let w = Vector4::repeat(a.hover_rotor_speed());
        let s = State {
            attitude: UnitQuaternion::from_euler_angles(0.1, 0.0, 0.0),
            rotor_speeds: w,
            ..State::default()
        };
        let d = derivative(&s, &w, &a, &Vector3::zeros());
        assert!(d.velocity.y < 0.0, "{}", d.velocity);
        assert!(d.velocity.x.abs() < 1e-12);
    }

    #[test]
    fn motor_lag_follows_the_command() {
        let mut a = table1();
        a.motor_time_constant = 0.02;
        let mut plant = Plant::new(a);
        let cmd = Vector4::repeat(600.0);
        for _ in 0..20 {
            plant.step(&cmd, 1e-3);
        }
        // After one time constant: 1 - 1/e of the way.
        let w = plant.state.rotor_speeds[0];
        assert!((w - 600.0 * (1.0 - (-1.0f64).exp())).abs() < 0.5, "{w}");
    }

    #[test]
    fn rotor_commands_are_clamped_to_the_limit() {
        let mut plant = Plant::new(table1());
        plant.step(&Vector4::new(5000.0, -10.0, f64::NAN, 100.0), 1e-3);
        assert_eq!(
            plant.state.rotor_speeds,
            Vector4::new(1000.0, 0.0, 0.0, 100.0)
        );
        assert!(plant.state.is_finite());
    }

    #[test]
    fn attitude_integration_passes_through_vertical_without_singularity() {
        // A steady pitch rate carries the vehicle through theta = 90 deg: the quaternion stays
        // unit and finite where Euler angles would be singular.
        let a = table1();
        let mut plant = Plant::new(a);
        plant.state.body_rates = Vector3::new(0.0, 2.0, 0.0);
        for _ in 0..2000 {
            plant.step(&Vector4::zeros(), 1e-3);
        }
        assert!(plant.state.is_finite());
        assert!((plant.state.attitude.into_inner().norm() - 1.0).abs() < 1e-12);
        let angle = plant.state.attitude.angle();
        assert!(
            (angle - 4.0).abs() < 1e-6 || (angle - (2.0 * std::f64::consts::PI - 4.0)).abs() < 1e-6,
            "{angle}"
        );
    }
}
