//! Position P -> velocity PID -> thrust vector -> attitude and thrust, as PX4's
//! `PositionControl` does, in the paper's world frame (ENU).

use super::attitude::AttitudeTarget;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Gains and limits of the position loop (PX4 MPC_* names in the parameter table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionGains {
    /// Position P (x, y, z), 1/s. PX4 MPC_XY_P 0.95, MPC_Z_P 1.0.
    pub position_p: Vector3<f64>,
    /// Velocity P, 1/s (m/s^2 per m/s). PX4 MPC_XY_VEL_P_ACC 1.8, MPC_Z_VEL_P_ACC 4.
    pub velocity_p: Vector3<f64>,
    /// Velocity I, 1/s^2. PX4 MPC_XY_VEL_I_ACC 0.4, MPC_Z_VEL_I_ACC 2.
    pub velocity_i: Vector3<f64>,
    /// Velocity D, dimensionless. PX4 MPC_XY_VEL_D_ACC 0.2, MPC_Z_VEL_D_ACC 0.
    pub velocity_d: Vector3<f64>,
    /// Largest horizontal speed, m/s (MPC_XY_VEL_MAX).
    pub xy_vel_max: f64,
    /// Largest climb rate, m/s (MPC_Z_VEL_MAX_UP).
    pub z_vel_max_up: f64,
    /// Largest descent rate, m/s (MPC_Z_VEL_MAX_DN).
    pub z_vel_max_down: f64,
    /// Largest tilt, rad (MPC_TILTMAX_AIR).
    pub tilt_max: f64,
}

impl Default for PositionGains {
    fn default() -> Self {
        Self {
            position_p: Vector3::new(0.95, 0.95, 1.0),
            velocity_p: Vector3::new(1.8, 1.8, 4.0),
            velocity_i: Vector3::new(0.4, 0.4, 2.0),
            velocity_d: Vector3::new(0.2, 0.2, 0.0),
            xy_vel_max: 5.0,
            z_vel_max_up: 3.0,
            z_vel_max_down: 1.5,
            tilt_max: 45f64.to_radians(),
        }
    }
}

/// What the position loop is asked to fly, ENU; `None` per free axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionTarget {
    /// m.
    pub position: [Option<f64>; 3],
    /// m/s (feed-forward where a position is set, command where not).
    pub velocity: [Option<f64>; 3],
    /// m/s^2 feed-forward.
    pub acceleration: [Option<f64>; 3],
    /// rad, ENU.
    pub yaw: f64,
    /// rad/s about up, feed-forward.
    pub yaw_rate: Option<f64>,
    /// Climb-rate limit for this target, m/s (takeoff speed), if tighter than the gains'.
    pub climb_rate_max: Option<f64>,
    /// Horizontal speed limit for this target, m/s (mission cruise), if tighter than the gains'.
    pub xy_speed_max: Option<f64>,
}

/// The position controller with its memory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionController {
    /// Gains and limits.
    pub gains: PositionGains,
    integral: Vector3<f64>,
    last_velocity: Option<Vector3<f64>>,
}

impl PositionController {
    /// A controller at rest.
    pub fn new(gains: PositionGains) -> Self {
        Self {
            gains,
            integral: Vector3::zeros(),
            last_velocity: None,
        }
    }

    /// Clears the integrators.
    pub fn reset(&mut self) {
        self.integral = Vector3::zeros();
        self.last_velocity = None;
    }

    /// Position P -> the velocity setpoint (m/s, ENU) for the position `p`: the target's
    /// feed-forward added, limited horizontally to MPC_XY_VEL_MAX (or the target's cap) and
    /// vertically to MPC_Z_VEL_MAX_UP / _DN (or the target's climb cap).
    fn velocity_setpoint(&self, p: &Vector3<f64>, t: &PositionTarget) -> Vector3<f64> {
        let gains = &self.gains;
        let mut vel_sp = Vector3::zeros();
        for i in 0..3 {
            vel_sp[i] = match (t.position[i], t.velocity[i]) {
                (Some(ps), vff) => (ps - p[i]) * gains.position_p[i] + vff.unwrap_or(0.0),
                (None, Some(vs)) => vs,
                (None, None) => 0.0,
            };
        }
        let xy = vel_sp.xy().norm();
        let xy_max = t
            .xy_speed_max
            .map_or(gains.xy_vel_max, |c| c.min(gains.xy_vel_max));
        if xy > xy_max {
            let k = xy_max / xy;
            vel_sp.x *= k;
            vel_sp.y *= k;
        }
        let up = t
            .climb_rate_max
            .map_or(gains.z_vel_max_up, |c| c.min(gains.z_vel_max_up));
        vel_sp.z = vel_sp.z.clamp(-gains.z_vel_max_down, up);
        vel_sp
    }

    /// The attitude target (thrust in N) for mass `m` (kg), gravity `g`, largest thrust
    /// `t_max` (N), after `dt` s.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        p: &Vector3<f64>,
        v: &Vector3<f64>,
        t: &PositionTarget,
        m: f64,
        g: f64,
        t_max: f64,
        dt: f64,
    ) -> AttitudeTarget {
        let gains = self.gains;
        // Velocity PID -> acceleration setpoint.
        let err = self.velocity_setpoint(p, t) - v;
        let accel_dot = match self.last_velocity {
            Some(prev) if dt > 0.0 => (v - prev) / dt,
            _ => Vector3::zeros(),
        };
        self.last_velocity = Some(*v);
        let mut acc = err.component_mul(&gains.velocity_p) + self.integral
            - accel_dot.component_mul(&gains.velocity_d);
        for i in 0..3 {
            acc[i] += t.acceleration[i].unwrap_or(0.0);
        }

        // Thrust vector with a tilt limit and a floor on the vertical part.
        let mut f = (acc + Vector3::z() * g) * m;
        f.z = f.z.max(0.1 * m * g);
        let horizontal = f.xy().norm();
        let max_h = f.z * gains.tilt_max.tan();
        let saturated_xy = horizontal > max_h;
        if saturated_xy {
            f.x *= max_h / horizontal;
            f.y *= max_h / horizontal;
        }
        let mut thrust = f.norm();
        let saturated_t = thrust > t_max;
        if saturated_t {
            thrust = t_max;
        }
        // Integrate only while unsaturated (anti-windup), and bound the integral.
        let lim = 0.5 * g;
        for i in 0..3 {
            let sat = if i < 2 { saturated_xy } else { saturated_t };
            if !sat {
                self.integral[i] =
                    (self.integral[i] + err[i] * gains.velocity_i[i] * dt).clamp(-lim, lim);
            }
        }

        AttitudeTarget {
            attitude: Some(attitude_from_thrust(&f, t.yaw)),
            body_rates: [None, None, t.yaw_rate],
            thrust,
        }
    }
}

/// The attitude whose body z axis points along `f` and whose heading is `yaw` (ENU).
pub fn attitude_from_thrust(f: &Vector3<f64>, yaw: f64) -> UnitQuaternion<f64> {
    let z = f.normalize();
    let x_c = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    let mut y = z.cross(&x_c);
    if y.norm() < 1e-6 {
        y = Vector3::y();
    }
    let y = y.normalize();
    let x = y.cross(&z);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(
        &[x, y, z],
    )))
}

#[cfg(test)]
mod tests {
    use super::super::attitude::{AttitudeController, AttitudeGains};
    use super::*;
    use crate::autopilot::allocate;
    use plant::Plant;
    use protocol::model::Wrench;
    use protocol::Airframe;

    #[test]
    fn thrust_direction_and_heading() {
        let q = attitude_from_thrust(&Vector3::new(0.0, 0.0, 5.0), 0.7);
        let e = protocol::frames::euler_zyx(&q);
        assert!(e.x.abs() < 1e-12 && e.y.abs() < 1e-12 && (e.z - 0.7).abs() < 1e-12);
        // Thrust leaning east at heading east: nose down (positive FLU pitch).
        let e =
            protocol::frames::euler_zyx(&attitude_from_thrust(&Vector3::new(1.0, 0.0, 5.0), 0.0));
        assert!(e.y > 0.0 && e.x.abs() < 1e-12);
    }

    #[test]
    fn reaches_a_point_and_holds_it() {
        let a = Airframe::table1();
        let mut plant = Plant::new(a.clone()).with_ground();
        let mut pos = PositionController::new(PositionGains::default());
        let mut att = AttitudeController::new(AttitudeGains::default());
        let target = PositionTarget {
            position: [Some(3.0), Some(-2.0), Some(2.0)],
            velocity: [None; 3],
            acceleration: [None; 3],
            yaw: 1.0,
            yaw_rate: None,
            climb_rate_max: None,
            xy_speed_max: None,
        };
        let dt = 1e-3;
        let inertia = Vector3::from(a.inertia);
        let mut tilt_max: f64 = 0.0;
        for _ in 0..15_000 {
            let s = plant.state;
            let at = pos.update(
                &s.position,
                &s.velocity,
                &target,
                a.mass,
                a.gravity,
                a.max_thrust(),
                dt,
            );
            let tau = att.update(&s.attitude, &s.body_rates, &inertia, &at, dt);
            let w = allocate(
                plant.mixer(),
                &Wrench {
                    thrust: at.thrust,
                    torque: tau,
                },
            );
            plant.step(&w, dt);
            tilt_max = tilt_max.max(plant.state.tilt());
        }
        let err = (plant.state.position - Vector3::new(3.0, -2.0, 2.0)).norm();
        assert!(err < 0.05, "{err} m");
        assert!((plant.state.euler().z - 1.0).abs() < 0.02);
        assert!(
            tilt_max < 45f64.to_radians() + 0.05,
            "tilt limit: {}",
            tilt_max.to_degrees()
        );
    }
}
