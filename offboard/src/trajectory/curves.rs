//! Closed curves flown at constant altitude and heading: a circle and a figure-eight.

use super::{Reference, Trajectory};
use nalgebra::Vector3;
use std::f64::consts::TAU;

/// A horizontal circle, counter-clockwise seen from above:
/// ```text
/// p_c    = c + R (cos wt, sin wt, 0) + (0, 0, z),   w = 2 pi / P
/// p_c'   = R w   (-sin wt,  cos wt, 0)
/// p_c''  = R w^2 (-cos wt, -sin wt, 0)
/// p_c''' = R w^3 ( sin wt, -cos wt, 0)
/// ```
/// It starts at `c + (R, 0)` already moving at `R w` (a vehicle starting at rest there sees a
/// velocity step, as the paper's rectangle gives one at t = 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// `R`, m.
    pub radius: f64,
    /// `P`, time for one lap, s.
    pub period: f64,
    /// `c`, ENU (x, y), m.
    pub centre: [f64; 2],
    /// `z`, m.
    pub altitude: f64,
    /// Laps flown (the natural duration is `laps P`).
    pub laps: f64,
    /// `psi_c`, rad.
    pub yaw: f64,
}

impl Trajectory for Circle {
    fn sample(&self, t: f64) -> Reference {
        let w = TAU / self.period;
        let (s, c) = (w * t).sin_cos();
        let r = self.radius;
        Reference {
            position: Vector3::new(
                self.centre[0] + r * c,
                self.centre[1] + r * s,
                self.altitude,
            ),
            velocity: Vector3::new(-s, c, 0.0) * (r * w),
            acceleration: Vector3::new(-c, -s, 0.0) * (r * w * w),
            jerk: Vector3::new(s, -c, 0.0) * (r * w * w * w),
            yaw: self.yaw,
        }
    }
    fn duration(&self) -> f64 {
        self.laps * self.period
    }
    fn name(&self) -> &str {
        "circle"
    }
}

/// A horizontal figure-eight, the lemniscate of Gerono, crossing itself at its centre:
/// ```text
/// x_c = c_x + A sin wt            y_c = c_y + B sin 2wt,     w = 2 pi / P
/// x_c'   =  A w   cos wt          y_c'   =  2 B w   cos 2wt
/// x_c''  = -A w^2 sin wt          y_c''  = -4 B w^2 sin 2wt
/// x_c''' = -A w^3 cos wt          y_c''' = -8 B w^3 cos 2wt
/// ```
/// It starts at the centre moving at `(A w, 2 B w)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FigureEight {
    /// `A`, half the length along x, m.
    pub half_length: f64,
    /// `B`, half the width along y, m.
    pub half_width: f64,
    /// `P`, time for one figure, s.
    pub period: f64,
    /// `(c_x, c_y)`, ENU, m.
    pub centre: [f64; 2],
    /// `z`, m.
    pub altitude: f64,
    /// Figures flown (the natural duration is `laps P`).
    pub laps: f64,
    /// `psi_c`, rad.
    pub yaw: f64,
}

impl Trajectory for FigureEight {
    fn sample(&self, t: f64) -> Reference {
        let w = TAU / self.period;
        let (s1, c1) = (w * t).sin_cos();
        let (s2, c2) = (2.0 * w * t).sin_cos();
        let (a, b) = (self.half_length, self.half_width);
        Reference {
            position: Vector3::new(
                self.centre[0] + a * s1,
                self.centre[1] + b * s2,
                self.altitude,
            ),
            velocity: Vector3::new(a * w * c1, 2.0 * b * w * c2, 0.0),
            acceleration: Vector3::new(-a * w * w * s1, -4.0 * b * w * w * s2, 0.0),
            jerk: Vector3::new(-a * w.powi(3) * c1, -8.0 * b * w.powi(3) * c2, 0.0),
            yaw: self.yaw,
        }
    }
    fn duration(&self) -> f64 {
        self.laps * self.period
    }
    fn name(&self) -> &str {
        "figure-eight"
    }
}

#[cfg(test)]
mod tests {
    use super::super::assert_derivatives;
    use super::*;

    #[test]
    fn circle_has_its_radius_speed_and_derivatives() {
        let c = Circle {
            radius: 5.0,
            period: 20.0,
            centre: [-5.0, 0.0],
            altitude: 1.0,
            laps: 2.0,
            yaw: 0.0,
        };
        assert_eq!(c.duration(), 40.0);
        assert!((c.sample(0.0).position - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-12);
        for t in [0.0, 3.0, 7.7, 15.0] {
            let r = c.sample(t);
            let off = r.position - Vector3::new(-5.0, 0.0, 1.0);
            assert!((off.norm() - 5.0).abs() < 1e-12);
            assert!((r.velocity.norm() - 5.0 * TAU / 20.0).abs() < 1e-12);
        }
        assert_derivatives(&c, &[0.0, 1.0, 4.9, 13.0, 39.0], 1e-6);
    }

    #[test]
    fn figure_eight_crosses_its_centre_and_has_its_derivatives() {
        let f = FigureEight {
            half_length: 6.0,
            half_width: 3.0,
            period: 30.0,
            centre: [0.0, 0.0],
            altitude: 0.0,
            laps: 1.0,
            yaw: 0.0,
        };
        assert!(f.sample(0.0).position.norm() < 1e-12);
        assert!(
            f.sample(15.0).position.norm() < 1e-12,
            "back through the centre"
        );
        let xmax = (0..300)
            .map(|k| f.sample(k as f64 * 0.1).position.x)
            .fold(f64::MIN, f64::max);
        assert!((xmax - 6.0).abs() < 1e-3);
        assert_derivatives(&f, &[0.0, 2.0, 7.5, 14.0, 22.2], 1e-6);
    }
}
