//! Orbit (PX4's POSCTL.ORBIT flight task, MAV_CMD_DO_ORBIT): circle a centre at a radius and a
//! tangential speed, the heading as `ORBIT_YAW_BEHAVIOUR` says. The target is the closest point
//! of the circle, with the tangential velocity and the centripetal acceleration fed forward, so
//! the position loop that flies everything else flies the circle too. No I/O, no clock.

use crate::autopilot::PositionTarget;
use nalgebra::Vector3;

/// PX4's smallest orbit radius, m (`FlightTaskOrbit::_radius_min`).
pub const RADIUS_MIN: f64 = 1.0;
/// PX4's largest orbit radius, m (`FlightTaskOrbit::_radius_max`).
pub const RADIUS_MAX: f64 = 1000.0;
/// PX4's largest centripetal acceleration of an orbit, m/s^2 (`_acceleration_max`): a faster
/// request is slowed to `sqrt(a r)`.
pub const ACCELERATION_MAX: f64 = 2.0;
/// ORBIT_YAW_BEHAVIOUR_UNCHANGED: keep the behaviour in force.
pub const YAW_UNCHANGED: u8 = 5;

/// An orbit in force, ENU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Orbit {
    /// Centre (east, north), m from home.
    pub center: [f64; 2],
    /// Height above home, m.
    pub up: f64,
    /// Radius, m (at least [`RADIUS_MIN`]).
    pub radius: f64,
    /// Tangential speed, m/s: positive clockwise seen from above (MAVLink's sign).
    pub velocity: f64,
    /// ORBIT_YAW_BEHAVIOUR: 0 front to the centre, 1 the initial heading, 2 uncontrolled (held
    /// here), 3 front along the tangent, 4 RC controlled (held here).
    pub yaw_behaviour: u8,
    /// The heading when the orbit began, rad ENU.
    pub initial_yaw: f64,
}

/// Whether PX4 flies an orbit of this radius (m, signed: its sign is the direction); outside
/// it is PX4's "Orbit radius limit exceeded".
pub fn radius_allowed(radius: f64) -> bool {
    (RADIUS_MIN..=RADIUS_MAX).contains(&radius.abs())
}

impl Orbit {
    /// PX4's orbit on activation: around where the vehicle is, radius 1 m, 1 m/s clockwise.
    pub fn around(position: &Vector3<f64>, yaw: f64, yaw_behaviour: u8) -> Self {
        Self {
            center: [position.x, position.y],
            up: position.z,
            radius: RADIUS_MIN,
            velocity: 1.0,
            yaw_behaviour,
            initial_yaw: yaw,
        }
    }

    /// `velocity` (m/s, signed) within `speed_max` and the centripetal limit for the radius.
    pub fn sanitized_velocity(velocity: f64, radius: f64, speed_max: f64) -> f64 {
        let limit = speed_max.min((ACCELERATION_MAX * radius).sqrt());
        velocity.clamp(-limit, limit)
    }

    /// What the position loop flies now, for a vehicle at `position` (ENU, m).
    pub fn target(&self, position: &Vector3<f64>) -> PositionTarget {
        let [cx, cy] = self.center;
        let (dx, dy) = (position.x - cx, position.y - cy);
        let d = dx.hypot(dy);
        // Radial unit vector (from the centre outwards); east when on the centre itself.
        let (ux, uy) = if d > 1e-6 {
            (dx / d, dy / d)
        } else {
            (1.0, 0.0)
        };
        // Clockwise seen from above (z up) turns the radial vector by -90 deg.
        let cw = if self.velocity >= 0.0 { 1.0 } else { -1.0 };
        let (tx, ty) = (cw * uy, -cw * ux);
        let v = self.velocity.abs();
        let a = v * v / self.radius;
        let yaw = match self.yaw_behaviour {
            0 => (-uy).atan2(-ux),
            3 => ty.atan2(tx),
            _ => self.initial_yaw,
        };
        PositionTarget {
            position: [
                Some(cx + ux * self.radius),
                Some(cy + uy * self.radius),
                Some(self.up),
            ],
            velocity: [Some(tx * v), Some(ty * v), None],
            acceleration: [Some(-ux * a), Some(-uy * a), None],
            yaw,
            yaw_rate: None,
            climb_rate_max: None,
            xy_speed_max: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn orbit(velocity: f64, yaw_behaviour: u8) -> Orbit {
        Orbit {
            center: [0.0, 0.0],
            up: 5.0,
            radius: 10.0,
            velocity,
            yaw_behaviour,
            initial_yaw: 0.3,
        }
    }

    #[test]
    fn clockwise_seen_from_above_is_south_when_east_of_the_centre() {
        // East of the centre, clockwise (positive) is southwards, counter-clockwise northwards.
        let east = Vector3::new(10.0, 0.0, 5.0);
        let t = orbit(2.0, 0).target(&east);
        assert_eq!(t.velocity[0], Some(0.0));
        assert_eq!(t.velocity[1], Some(-2.0), "clockwise: south");
        let t = orbit(-2.0, 0).target(&east);
        assert_eq!(t.velocity[1], Some(2.0), "counter-clockwise: north");
        // Centripetal: towards the centre, v^2 / r.
        assert_eq!(t.acceleration[0], Some(-0.4));
    }

    #[test]
    fn the_target_is_the_closest_point_of_the_circle_and_the_yaw_behaviours() {
        let inside = Vector3::new(0.0, 3.0, 2.0);
        let t = orbit(2.0, 0).target(&inside);
        assert_eq!(
            t.position,
            [Some(0.0), Some(10.0), Some(5.0)],
            "straight out, at the orbit's height"
        );
        assert!(
            (t.yaw - -FRAC_PI_2).abs() < 1e-12,
            "north of the centre, facing it is south"
        );
        let t = orbit(2.0, 3).target(&inside);
        assert!(
            t.yaw.abs() < 1e-12,
            "north of the centre, clockwise (12 -> 3 o'clock) is east"
        );
        let t = orbit(-2.0, 3).target(&inside);
        assert!(
            (t.yaw.abs() - PI).abs() < 1e-12,
            "and counter-clockwise west"
        );
        assert_eq!(
            orbit(2.0, 1).target(&inside).yaw,
            0.3,
            "the initial heading"
        );
    }

    #[test]
    fn too_fast_for_the_radius_is_slowed_as_px4_does() {
        assert_eq!(
            Orbit::sanitized_velocity(10.0, 2.0, 12.0),
            2.0,
            "sqrt(2 m/s^2 * 2 m)"
        );
        assert_eq!(Orbit::sanitized_velocity(-3.0, 50.0, 12.0), -3.0);
        assert_eq!(
            Orbit::sanitized_velocity(20.0, 1000.0, 12.0),
            12.0,
            "MPC_XY_VEL_MAX"
        );
    }
}
