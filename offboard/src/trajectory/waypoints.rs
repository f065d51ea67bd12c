//! Waypoints joined by rest-to-rest minimum-jerk segments (Flash and Hogan, 1985).

use super::{Reference, Trajectory};
use nalgebra::Vector3;

/// Straight segments between waypoints, each the minimum-jerk motion from rest to rest:
/// ```text
/// s = (t - t_i) / T_i,   sigma(s) = 10 s^3 - 15 s^4 + 6 s^5
/// p_c    = p_i + d sigma(s),                 d = p_{i+1} - p_i
/// p_c'   = d / T   (30 s^2 - 60 s^3 + 30 s^4)
/// p_c''  = d / T^2 (60 s - 180 s^2 + 120 s^3)
/// p_c''' = d / T^3 (60 - 360 s + 360 s^2)
/// ```
/// The vehicle stops at every waypoint (velocity and acceleration zero there; the jerk steps).
/// Before the start it holds the first waypoint, after the end the last.
#[derive(Debug, Clone, PartialEq)]
pub struct MinimumJerk {
    points: Vec<Vector3<f64>>,
    /// Start time of each segment, s (one more than segments: the last is the end).
    starts: Vec<f64>,
    yaw: f64,
}

impl MinimumJerk {
    /// Segments through `points` (m, ENU) lasting `durations` (s, one per segment, each > 0).
    /// `None` if there are fewer than two points, the lengths disagree, or a value is unusable.
    pub fn new(points: Vec<Vector3<f64>>, durations: &[f64], yaw: f64) -> Option<Self> {
        let usable = points.len() >= 2
            && durations.len() + 1 == points.len()
            && durations.iter().all(|d| d.is_finite() && *d > 0.0)
            && points.iter().all(|p| p.iter().all(|x| x.is_finite()))
            && yaw.is_finite();
        if !usable {
            return None;
        }
        let mut starts = vec![0.0];
        for d in durations {
            starts.push(starts.last().unwrap() + d);
        }
        Some(Self {
            points,
            starts,
            yaw,
        })
    }

    /// Segment durations from a mean speed (m/s): `T_i = |d_i| / speed`, at least 0.1 s. The peak
    /// speed of a minimum-jerk segment is 1.875 times its mean.
    pub fn durations_at(points: &[Vector3<f64>], speed: f64) -> Vec<f64> {
        points
            .windows(2)
            .map(|w| ((w[1] - w[0]).norm() / speed).max(0.1))
            .collect()
    }
}

impl Trajectory for MinimumJerk {
    fn sample(&self, t: f64) -> Reference {
        let end = *self.starts.last().unwrap();
        if t <= 0.0 {
            return Reference::hold(self.points[0], self.yaw);
        }
        if t >= end {
            return Reference::hold(*self.points.last().unwrap(), self.yaw);
        }
        let i = self.starts.partition_point(|s| *s <= t) - 1;
        let duration = self.starts[i + 1] - self.starts[i];
        let s = (t - self.starts[i]) / duration;
        let d = self.points[i + 1] - self.points[i];
        let (s2, s3) = (s * s, s * s * s);
        Reference {
            position: self.points[i] + d * (10.0 * s3 - 15.0 * s2 * s2 + 6.0 * s3 * s2),
            velocity: d * ((30.0 * s2 - 60.0 * s3 + 30.0 * s2 * s2) / duration),
            acceleration: d * ((60.0 * s - 180.0 * s2 + 120.0 * s3) / (duration * duration)),
            jerk: d * ((60.0 - 360.0 * s + 360.0 * s2) / duration.powi(3)),
            yaw: self.yaw,
        }
    }
    fn duration(&self) -> f64 {
        *self.starts.last().unwrap()
    }
    fn name(&self) -> &str {
        "waypoints"
    }
}

#[cfg(test)]
mod tests {
    use super::super::assert_derivatives;
    use super::*;

    fn square() -> MinimumJerk {
        let p = vec![
            Vector3::zeros(),
            Vector3::new(10.0, 0.0, 0.0),
            Vector3::new(10.0, 10.0, 2.0),
            Vector3::new(0.0, 10.0, 2.0),
        ];
        MinimumJerk::new(p, &[5.0, 8.0, 5.0], 0.3).unwrap()
    }

    #[test]
    fn passes_through_each_waypoint_at_rest() {
        let m = square();
        assert_eq!(m.duration(), 18.0);
        for (t, p) in [
            (0.0, [0.0, 0.0, 0.0]),
            (5.0, [10.0, 0.0, 0.0]),
            (13.0, [10.0, 10.0, 2.0]),
        ] {
            let r = m.sample(t);
            assert!((r.position - Vector3::from(p)).norm() < 1e-12, "t = {t}");
            assert!(r.velocity.norm() < 1e-12 && r.acceleration.norm() < 1e-12);
        }
        assert_eq!(m.sample(30.0).position, Vector3::new(0.0, 10.0, 2.0));
        // Half-way through a segment: half the distance at the peak speed 1.875 d / T.
        let r = m.sample(2.5);
        assert!((r.position.x - 5.0).abs() < 1e-12);
        assert!((r.velocity.x - 1.875 * 10.0 / 5.0).abs() < 1e-12);
        assert_eq!(r.yaw, 0.3);
    }

    #[test]
    fn derivatives_inside_segments() {
        assert_derivatives(
            &square(),
            &[0.7, 2.5, 4.1, 6.0, 9.9, 12.5, 14.0, 17.3],
            1e-6,
        );
    }

    #[test]
    fn unusable_waypoints_are_refused() {
        let p = vec![Vector3::zeros(), Vector3::x()];
        assert!(MinimumJerk::new(p.clone(), &[0.0], 0.0).is_none());
        assert!(MinimumJerk::new(p.clone(), &[1.0, 1.0], 0.0).is_none());
        assert!(MinimumJerk::new(vec![Vector3::zeros()], &[], 0.0).is_none());
        assert!(MinimumJerk::new(p.clone(), &[f64::NAN], 0.0).is_none());
        assert_eq!(MinimumJerk::durations_at(&p, 0.5), vec![2.0]);
    }
}
