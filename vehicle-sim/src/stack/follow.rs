//! Follow target (PX4's AUTO.FOLLOW_TARGET and its `FlightTaskAutoFollowTarget`): the vehicle
//! keeps `FLW_TGT_DST` from the target, at `FLW_TGT_FA` from the target's course (180: behind
//! it), `FLW_TGT_HT` above home (or above the target, `FLW_TGT_ALT_M` 2), faces it, and is fed
//! the target's velocity forward. The angle around the target moves at most
//! `FLW_TGT_MAX_VEL / FLW_TGT_DST` rad/s, as PX4's orbit-angle trajectory does. A target not
//! heard for 3 s is lost, and the vehicle holds where it is. No I/O, no clock: the target's
//! reports (FOLLOW_TARGET, in metres from home) and the time come in as arguments.
//!
//! Angles here are PX4's: from north, clockwise (NED); positions are ENU like the rest.

use crate::autopilot::PositionTarget;
use crate::params::FollowSettings;
use nalgebra::Vector3;
use std::f64::consts::PI;

/// A target not heard for this long is lost, s (PX4's `GPS_MESSAGE_STALE_TIMEOUT_MS`).
pub const STALE_AFTER: f64 = 3.0;
/// Below this speed the target's course is kept (PX4's orientation deadzone), m/s.
const COURSE_DEADZONE: f64 = 0.3;
/// Closer than this the heading is kept (PX4's minimum distance for yaw control), m.
const YAW_MIN_DISTANCE: f64 = 1.0;

/// One report of the target: where it is (ENU, m from home) and how it moves (ENU, m/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Report {
    /// ENU, m from home.
    pub position: Vector3<f64>,
    /// ENU, m/s (zero when the report has none).
    pub velocity: Vector3<f64>,
}

/// Following: the target as estimated, its course, and the angle the vehicle holds around it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Follow {
    /// Estimated position and velocity (ENU) and when it was last reported, s.
    target: Option<(Vector3<f64>, Vector3<f64>, f64)>,
    /// The target's course, rad from north clockwise.
    course: f64,
    /// The angle around the target the vehicle is at, rad from north clockwise.
    angle: Option<f64>,
    /// When the target was last flown, s.
    flown_at: Option<f64>,
    /// Whether the last call had a target to fly.
    following: bool,
}

/// The compass angle (from north, clockwise) of an ENU direction.
fn compass(east: f64, north: f64) -> f64 {
    east.atan2(north)
}

fn wrap(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

impl Follow {
    /// Takes a report at time `now` (s): the estimate moves to it by `1 - FLW_TGT_RS` of the
    /// way from where the last one predicts, and the course follows a target that moves.
    pub fn observe(&mut self, r: Report, now: f64, s: &FollowSettings) {
        let gain = 1.0 - s.responsiveness.clamp(0.1, 1.0);
        let (position, velocity) = match self.target {
            Some((p, v, at)) if now - at < STALE_AFTER => {
                let predicted = p + v * (now - at).max(0.0);
                (
                    predicted + (r.position - predicted) * gain,
                    v + (r.velocity - v) * gain,
                )
            }
            _ => (r.position, r.velocity),
        };
        if velocity.xy().norm() >= COURSE_DEADZONE && r.velocity.xy().norm() >= COURSE_DEADZONE {
            self.course = compass(velocity.x, velocity.y);
        }
        self.target = Some((position, velocity, now));
    }

    /// Whether a target was heard within [`STALE_AFTER`] of `now`.
    pub fn has_target(&self, now: f64) -> bool {
        matches!(self.target, Some((_, _, at)) if now - at < STALE_AFTER)
    }

    /// The target to fly at `now` (s) for a vehicle at `position` (ENU) heading `yaw` (rad
    /// ENU): `None` when the target is lost (hold where it is).
    pub fn target(
        &mut self,
        s: &FollowSettings,
        position: &Vector3<f64>,
        yaw: f64,
        now: f64,
    ) -> Option<PositionTarget> {
        let dt = self.flown_at.map_or(0.0, |t| now - t);
        self.flown_at = Some(now);
        let heard = self.target.filter(|(_, _, at)| now - at < STALE_AFTER);
        self.following = heard.is_some();
        let (p, v, at) = heard?;
        let target = p + v * (now - at);
        let to_target = target - position;
        // Where the vehicle is around the target now, and where it should be.
        let measured = compass(-to_target.x, -to_target.y);
        let wanted = wrap(self.course + s.angle_deg.to_radians());
        let d = s.distance.max(1.0);
        let step = s.max_velocity.max(0.0) / d * dt.max(0.0);
        let angle = self.angle.unwrap_or(measured);
        let angle = wrap(angle + wrap(wanted - angle).clamp(-step, step));
        self.angle = Some(angle);
        let up = match s.altitude_mode.round() as i64 {
            2 => target.z + s.height,
            _ => s.height,
        };
        let yaw = if to_target.xy().norm() > YAW_MIN_DISTANCE {
            to_target.y.atan2(to_target.x)
        } else {
            yaw
        };
        Some(PositionTarget {
            position: [
                Some(target.x + d * angle.sin()),
                Some(target.y + d * angle.cos()),
                Some(up),
            ],
            velocity: [Some(v.x), Some(v.y), None],
            acceleration: [None; 3],
            yaw,
            yaw_rate: None,
            climb_rate_max: None,
            xy_speed_max: None,
        })
    }

    /// Starts following afresh: the angle is taken again from where the vehicle is.
    pub fn restart(&mut self) {
        self.angle = None;
        self.flown_at = None;
        self.following = false;
    }

    /// Whether the last [`Follow::target`] had a target to fly (so a `None` after it is the
    /// moment the target was lost).
    pub fn following(&self) -> bool {
        self.following
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(east: f64, north: f64, ve: f64, vn: f64) -> Report {
        Report {
            position: Vector3::new(east, north, 0.0),
            velocity: Vector3::new(ve, vn, 0.0),
        }
    }

    #[test]
    fn behind_a_target_going_north_is_south_of_it_at_the_height_facing_it() {
        let s = FollowSettings::default();
        let mut f = Follow::default();
        f.observe(report(0.0, 20.0, 0.0, 2.0), 0.0, &s);
        // From due south already: the angle is 180 deg (south of the target).
        let t = f
            .target(&s, &Vector3::new(0.0, 12.0, 8.0), 0.0, 0.0)
            .unwrap();
        let [e, n, up] = t.position.map(Option::unwrap);
        assert!(
            e.abs() < 1e-9 && (n - 12.0).abs() < 1e-9 && up == 8.0,
            "{e} {n} {up}"
        );
        assert_eq!(
            t.velocity[1],
            Some(2.0),
            "the target's velocity fed forward"
        );
        assert!(
            (t.yaw - std::f64::consts::FRAC_PI_2).abs() < 1e-9,
            "facing north, at it"
        );
        // FLW_TGT_FA 90: to its right, east of a target going north.
        let right = FollowSettings {
            angle_deg: 90.0,
            ..s
        };
        let mut f2 = f;
        // The angle turns at 5 / 8 rad/s: 90 deg within 2.6 s (the target stands still in the
        // test: it is reported again at each step).
        for k in 1..=300 {
            let t = k as f64 * 0.01;
            f2.observe(report(0.0, 20.0, 0.0, 0.0), t, &right);
            f2.target(&right, &Vector3::new(0.0, 12.0, 8.0), 0.0, t);
        }
        f2.observe(report(0.0, 20.0, 0.0, 0.0), 3.0, &right);
        let t = f2
            .target(&right, &Vector3::new(0.0, 12.0, 8.0), 0.0, 3.0)
            .unwrap();
        assert!(
            (t.position[0].unwrap() - 8.0).abs() < 1e-6,
            "{:?}",
            t.position
        );
        assert!(
            (t.position[1].unwrap() - 20.0).abs() < 1e-6,
            "{:?}",
            t.position
        );
    }

    #[test]
    fn the_angle_around_the_target_moves_at_most_max_vel_over_distance() {
        let s = FollowSettings::default();
        let mut f = Follow::default();
        f.observe(report(0.0, 0.0, 0.0, 2.0), 0.0, &s);
        // The vehicle is north of the target (in front of it): it must go round to behind.
        f.target(&s, &Vector3::new(0.0, 8.0, 8.0), 0.0, 0.0)
            .unwrap();
        let first = f
            .target(&s, &Vector3::new(0.0, 8.0, 8.0), 0.0, 0.1)
            .unwrap();
        // 5 m/s over 8 m: 0.0625 rad in 0.1 s.
        // The target moved 0.2 m north in the 0.1 s; the angle 0.0625 rad round from north.
        let e = first.position[0].unwrap();
        assert!((e.abs() - 8.0 * 0.0625f64.sin()).abs() < 1e-9, "{e}");
        assert!((first.position[1].unwrap() - (0.2 + 8.0 * 0.0625f64.cos())).abs() < 1e-9);
    }

    #[test]
    fn a_silent_target_is_lost_after_3_s_and_reports_are_smoothed() {
        let s = FollowSettings::default();
        let mut f = Follow::default();
        f.observe(report(0.0, 0.0, 0.0, 0.0), 0.0, &s);
        assert!(f.has_target(2.9) && !f.has_target(3.0));
        assert!(f.target(&s, &Vector3::zeros(), 0.0, 3.5).is_none());
        // A jump of 10 m moves the estimate by 1 - FLW_TGT_RS of it.
        f.observe(report(0.0, 0.0, 0.0, 0.0), 4.0, &s);
        f.observe(report(10.0, 0.0, 0.0, 0.0), 4.1, &s);
        let (p, _, _) = f.target.unwrap();
        assert!((p.x - 9.0).abs() < 1e-9, "{p}");
        // Altitude mode 2: above the target.
        let s2 = FollowSettings {
            altitude_mode: 2.0,
            ..s
        };
        let mut g = Follow::default();
        g.observe(
            Report {
                position: Vector3::new(0.0, 0.0, 3.0),
                velocity: Vector3::zeros(),
            },
            0.0,
            &s2,
        );
        let t = g
            .target(&s2, &Vector3::new(0.0, -8.0, 5.0), 0.0, 0.0)
            .unwrap();
        assert_eq!(t.position[2], Some(11.0));
    }
}
