//! Reference trajectories: `p_c(t)` and its first three derivatives, and the commanded yaw
//! `psi_c(t)`.
//!
//! All in the paper's world frame (ENU, z up), SI units. Every trajectory gives its derivatives
//! analytically except [`csv::CsvTrajectory`] (documented numerical derivatives); the tests
//! check each against numerical differentiation of the one below it.
//!
//! - here: the trait, the paper's rectangle (`fsg`), hover, the climb, a shifted trajectory;
//! - [`curves`]: circle and figure-eight (lemniscate of Gerono);
//! - [`waypoints`]: waypoints joined by rest-to-rest minimum-jerk segments;
//! - [`csv`]: a time series from a CSV file;
//! - [`spec`]: a trajectory as a scenario file names it.

pub mod csv;
pub mod curves;
pub mod spec;
pub mod waypoints;

pub use curves::{Circle, FigureEight};
pub use spec::TrajectorySpec;
pub use waypoints::MinimumJerk;

use nalgebra::Vector3;

/// A commanded point of a trajectory at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// `p_c`, m.
    pub position: Vector3<f64>,
    /// `p_c'`, m/s.
    pub velocity: Vector3<f64>,
    /// `p_c''`, m/s^2.
    pub acceleration: Vector3<f64>,
    /// `p_c'''`, m/s^3 (no law of the paper uses it; reported for smoothness).
    pub jerk: Vector3<f64>,
    /// `psi_c`, rad (ENU yaw: 0 = facing east, counter-clockwise positive).
    pub yaw: f64,
}

impl Reference {
    /// Holding `position` (m) at `yaw` (rad): every derivative zero.
    pub fn hold(position: Vector3<f64>, yaw: f64) -> Self {
        Self {
            position,
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
            jerk: Vector3::zeros(),
            yaw,
        }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position
            .iter()
            .chain(self.velocity.iter())
            .chain(self.acceleration.iter())
            .chain(self.jerk.iter())
            .all(|x| x.is_finite())
            && self.yaw.is_finite()
    }
}

/// A reference trajectory, a pure function of time.
pub trait Trajectory: Send + Sync {
    /// The reference at `t` seconds from the trajectory's start.
    fn sample(&self, t: f64) -> Reference;
    /// Its natural length, s (the flight may run longer with `--duration`).
    fn duration(&self) -> f64;
    /// A short name for reports.
    fn name(&self) -> &str;
    /// How far `position` (m, ENU) at `t` s is past a corner the trajectory has just turned
    /// (the overshoot figure), m; `None` where the trajectory has no corners to overshoot.
    fn overshoot(&self, t: f64, position: &Vector3<f64>) -> Option<f64> {
        let _ = (t, position);
        None
    }
}

/// `sign(x)` with `sign(0) = 0`, as the paper's `fsg` needs (Rust's `signum(0.0)` is 1).
#[inline]
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The paper's interval function `fsg(x, a, b) = [sign(x - a) - sign(x - b)] / 2`, `0 <= a < b`:
/// 1 inside `(a, b)`, 1/2 at either end, 0 outside.
#[inline]
pub fn fsg(x: f64, a: f64, b: f64) -> f64 {
    0.5 * (sign(x - a) - sign(x - b))
}

/// The horizontal rectangle of Section 5, exactly as the paper writes it:
/// ```text
/// x_c = t fsg(t,0,20) + 20 fsg(t,20,40) + (60 - t) fsg(t,40,60)
/// y_c = (t - 20) fsg(t,20,40) + 20 fsg(t,40,60)
/// z_c = 0   (here: `altitude`)
/// ```
/// Velocities (reading note 8): `x_c' = fsg(t,0,20) - fsg(t,40,60)`, `y_c' = fsg(t,20,40)`,
/// `p_c'' = 0` between corners, `psi_c = 0`. After t = 60 s it commands `(0, 0, altitude)`: the
/// last side is a 20 m step, not a ramp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rectangle {
    /// `z_c`, m: 0 in the paper; the flight flies it at its flight altitude.
    pub altitude: f64,
}

impl Trajectory for Rectangle {
    fn sample(&self, t: f64) -> Reference {
        let x = t * fsg(t, 0.0, 20.0) + 20.0 * fsg(t, 20.0, 40.0) + (60.0 - t) * fsg(t, 40.0, 60.0);
        let y = (t - 20.0) * fsg(t, 20.0, 40.0) + 20.0 * fsg(t, 40.0, 60.0);
        let vx = fsg(t, 0.0, 20.0) - fsg(t, 40.0, 60.0);
        let vy = fsg(t, 20.0, 40.0);
        Reference {
            velocity: Vector3::new(vx, vy, 0.0),
            ..Reference::hold(Vector3::new(x, y, self.altitude), 0.0)
        }
    }
    fn duration(&self) -> f64 {
        60.0
    }
    fn name(&self) -> &str {
        "rectangle"
    }
    /// Past the corner at (20, 0) after t = 20 s: `x - 20`; past (20, 20) after t = 40 s:
    /// `y - 20`; the larger (0 before the first corner and when short of it).
    fn overshoot(&self, t: f64, position: &Vector3<f64>) -> Option<f64> {
        let mut o: f64 = 0.0;
        if t >= 20.0 {
            o = o.max(position.x - 20.0);
        }
        if t >= 40.0 {
            o = o.max(position.y - 20.0);
        }
        Some(o)
    }
}

/// Hold a point and a heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hover {
    /// m, ENU.
    pub position: Vector3<f64>,
    /// rad, ENU.
    pub yaw: f64,
    /// s.
    pub duration: f64,
}

impl Trajectory for Hover {
    fn sample(&self, _t: f64) -> Reference {
        Reference::hold(self.position, self.yaw)
    }
    fn duration(&self) -> f64 {
        self.duration
    }
    fn name(&self) -> &str {
        "hover"
    }
}

/// The climb before a flight: straight up from `from` at `rate` until `altitude` above it, then
/// hold there until `settle` seconds have passed at the top.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Climb {
    /// Where the climb starts, m, ENU.
    pub from: Vector3<f64>,
    /// Height gained, m.
    pub altitude: f64,
    /// Climb rate, m/s.
    pub rate: f64,
    /// Hover at the top, s.
    pub settle: f64,
}

impl Trajectory for Climb {
    fn sample(&self, t: f64) -> Reference {
        let dz = (self.rate * t).min(self.altitude);
        let climbing = self.rate * t < self.altitude;
        Reference {
            velocity: Vector3::new(0.0, 0.0, if climbing { self.rate } else { 0.0 }),
            ..Reference::hold(self.from + Vector3::new(0.0, 0.0, dz), 0.0)
        }
    }
    fn duration(&self) -> f64 {
        self.altitude / self.rate + self.settle
    }
    fn name(&self) -> &str {
        "climb"
    }
}

impl std::fmt::Debug for dyn Trajectory {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({} s)", self.name(), self.duration())
    }
}

impl<T: Trajectory + ?Sized> Trajectory for std::sync::Arc<T> {
    fn sample(&self, t: f64) -> Reference {
        (**self).sample(t)
    }
    fn duration(&self) -> f64 {
        (**self).duration()
    }
    fn name(&self) -> &str {
        (**self).name()
    }
    fn overshoot(&self, t: f64, position: &Vector3<f64>) -> Option<f64> {
        (**self).overshoot(t, position)
    }
}

/// A trajectory moved by a fixed offset (e.g. the paper's rectangle flown from the point the
/// climb ended at).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shifted<T> {
    /// The trajectory.
    pub inner: T,
    /// Added to its positions, m, ENU.
    pub offset: Vector3<f64>,
}

impl<T: Trajectory> Trajectory for Shifted<T> {
    fn sample(&self, t: f64) -> Reference {
        let mut r = self.inner.sample(t);
        r.position += self.offset;
        r
    }
    fn duration(&self) -> f64 {
        self.inner.duration()
    }
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn overshoot(&self, t: f64, position: &Vector3<f64>) -> Option<f64> {
        self.inner.overshoot(t, &(position - self.offset))
    }
}

/// Test support: checks that each derivative of `traj` is the central difference of the one
/// below it at the times `ts`, to `tol` (relative to 1 + the derivative's size).
#[cfg(test)]
pub(crate) fn assert_derivatives(traj: &dyn Trajectory, ts: &[f64], tol: f64) {
    let h = 1e-5;
    for &t in ts {
        let (a, b, r) = (traj.sample(t - h), traj.sample(t + h), traj.sample(t));
        let checks = [
            (
                "velocity",
                (b.position - a.position) / (2.0 * h),
                r.velocity,
            ),
            (
                "acceleration",
                (b.velocity - a.velocity) / (2.0 * h),
                r.acceleration,
            ),
            (
                "jerk",
                (b.acceleration - a.acceleration) / (2.0 * h),
                r.jerk,
            ),
        ];
        for (what, numerical, analytic) in checks {
            let err = (numerical - analytic).norm();
            assert!(
                err <= tol * (1.0 + analytic.norm()),
                "{}: {what} at t = {t}: analytic {analytic:?}, numerical {numerical:?}",
                traj.name()
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn climb_rises_at_its_rate_then_holds() {
        let c = Climb {
            from: Vector3::new(1.0, 2.0, 0.0),
            altitude: 2.0,
            rate: 1.0,
            settle: 6.0,
        };
        assert_eq!(c.duration(), 8.0);
        assert_eq!(c.sample(0.5).position, Vector3::new(1.0, 2.0, 0.5));
        assert_eq!(c.sample(0.5).velocity, Vector3::new(0.0, 0.0, 1.0));
        assert_eq!(c.sample(5.0).position, Vector3::new(1.0, 2.0, 2.0));
        assert_eq!(c.sample(5.0).velocity, Vector3::zeros());
    }

    #[test]
    fn shifted_moves_positions_only() {
        let r = Rectangle { altitude: 0.0 };
        let s = Shifted {
            inner: r,
            offset: Vector3::new(0.0, 0.0, 2.0),
        };
        assert_eq!(s.sample(10.0).position, Vector3::new(10.0, 0.0, 2.0));
        assert_eq!(s.sample(10.0).velocity, r.sample(10.0).velocity);
        assert_eq!(s.duration(), 60.0);
    }

    #[test]
    fn fsg_is_an_interval_indicator() {
        assert_eq!(fsg(10.0, 0.0, 20.0), 1.0);
        assert_eq!(fsg(20.0, 0.0, 20.0), 0.5);
        assert_eq!(fsg(0.0, 0.0, 20.0), 0.5);
        assert_eq!(fsg(25.0, 0.0, 20.0), 0.0);
        assert_eq!(fsg(-1.0, 0.0, 20.0), 0.0);
    }

    #[test]
    fn rectangle_corners_and_sides() {
        let r = Rectangle { altitude: 0.0 };
        let at = |t: f64| r.sample(t).position;
        assert_eq!(at(0.0), Vector3::zeros());
        assert_eq!(at(10.0), Vector3::new(10.0, 0.0, 0.0));
        assert_eq!(at(20.0), Vector3::new(20.0, 0.0, 0.0));
        assert_eq!(at(30.0), Vector3::new(20.0, 10.0, 0.0));
        assert_eq!(at(40.0), Vector3::new(20.0, 20.0, 0.0));
        assert_eq!(at(50.0), Vector3::new(10.0, 20.0, 0.0));
        assert_eq!(at(59.0), Vector3::new(1.0, 20.0, 0.0));
        // After 60 s the formulas command the origin: the last side is a step.
        assert_eq!(at(61.0), Vector3::zeros());
        assert_eq!(r.sample(45.0).velocity, Vector3::new(-1.0, 0.0, 0.0));
        assert_eq!(r.sample(25.0).velocity, Vector3::new(0.0, 1.0, 0.0));
        assert_eq!(r.sample(65.0).velocity, Vector3::zeros());
    }

    #[test]
    fn rectangle_and_climb_derivatives_between_corners() {
        let r = Rectangle { altitude: 2.0 };
        assert_derivatives(&r, &[1.0, 13.3, 27.0, 44.4, 59.0, 70.0], 1e-6);
        let c = Climb {
            from: Vector3::zeros(),
            altitude: 2.0,
            rate: 1.0,
            settle: 6.0,
        };
        assert_derivatives(&c, &[0.5, 1.5, 4.0], 1e-6);
    }
}
