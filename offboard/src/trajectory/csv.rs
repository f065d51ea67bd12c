//! A trajectory given as a time series in a CSV file: `t, x, y, z[, yaw]` (s, m ENU, rad).
//!
//! The numerical derivatives, documented because they are not the analytic ones:
//! - position and yaw are interpolated linearly between samples and held outside them;
//! - velocity at each sample is the central difference of the positions around it,
//!   `(p[i+1] - p[i-1]) / (t[i+1] - t[i-1])` (one-sided at the two ends), acceleration the same
//!   difference of those velocities and jerk of those accelerations; each is interpolated
//!   linearly between samples and is zero outside the series.
//!
//! On a uniform grid the central difference is second-order accurate, so sample at least ten
//! times faster than the fastest motion in the file.

use super::{Reference, Trajectory};
use nalgebra::Vector3;
use std::path::Path;

/// A sampled trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvTrajectory {
    t: Vec<f64>,
    p: Vec<Vector3<f64>>,
    v: Vec<Vector3<f64>>,
    a: Vec<Vector3<f64>>,
    j: Vec<Vector3<f64>>,
    yaw: Vec<f64>,
}

/// `(p[i+1] - p[i-1]) / (t[i+1] - t[i-1])`, one-sided at the ends.
fn differentiate(t: &[f64], p: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    let n = t.len();
    (0..n)
        .map(|i| {
            let (lo, hi) = (i.saturating_sub(1), (i + 1).min(n - 1));
            (p[hi] - p[lo]) / (t[hi] - t[lo])
        })
        .collect()
}

impl CsvTrajectory {
    /// Parses CSV text: an optional header line (`t,x,y,z[,yaw]`; any line whose first field is
    /// not a number), then rows of 4 or 5 numbers with strictly increasing `t >= 0`, at least 2.
    /// Errors name the line.
    pub fn parse(text: &str) -> Result<Self, String> {
        let (mut t, mut p, mut yaw) = (Vec::new(), Vec::new(), Vec::new());
        for (n, line) in text.lines().enumerate() {
            let line_no = n + 1;
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            let numbers: Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
            let numbers = match numbers {
                Ok(v) => v,
                Err(_) if t.is_empty() && fields[0].parse::<f64>().is_err() => continue, // header
                Err(e) => return Err(format!("line {line_no}: {e}: {line:?}")),
            };
            if !(numbers.len() == 4 || numbers.len() == 5) {
                return Err(format!(
                    "line {line_no}: expected t,x,y,z[,yaw], got {} fields",
                    numbers.len()
                ));
            }
            if numbers.iter().any(|x| !x.is_finite()) {
                return Err(format!("line {line_no}: non-finite value"));
            }
            if numbers[0] < 0.0 || t.last().is_some_and(|last| numbers[0] <= *last) {
                return Err(format!(
                    "line {line_no}: t = {} must be >= 0 and increase strictly",
                    numbers[0]
                ));
            }
            t.push(numbers[0]);
            p.push(Vector3::new(numbers[1], numbers[2], numbers[3]));
            yaw.push(numbers.get(4).copied().unwrap_or(0.0));
        }
        if t.len() < 2 {
            return Err(format!("needs at least 2 rows, found {}", t.len()));
        }
        let v = differentiate(&t, &p);
        let a = differentiate(&t, &v);
        let j = differentiate(&t, &a);
        Ok(Self { t, p, v, a, j, yaw })
    }

    /// Reads and parses a CSV file.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::parse(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// The sample interval holding `t` and the fraction of the way through it.
    fn locate(&self, t: f64) -> (usize, f64) {
        let i = self
            .t
            .partition_point(|s| *s <= t)
            .clamp(1, self.t.len() - 1)
            - 1;
        let f = (t - self.t[i]) / (self.t[i + 1] - self.t[i]);
        (i, f)
    }
}

fn lerp(x: &[Vector3<f64>], i: usize, f: f64) -> Vector3<f64> {
    x[i] * (1.0 - f) + x[i + 1] * f
}

impl Trajectory for CsvTrajectory {
    fn sample(&self, t: f64) -> Reference {
        let (first, last) = (self.t[0], *self.t.last().unwrap());
        if t <= first || t >= last {
            let k = if t <= first { 0 } else { self.t.len() - 1 };
            return Reference::hold(self.p[k], self.yaw[k]);
        }
        let (i, f) = self.locate(t);
        Reference {
            position: lerp(&self.p, i, f),
            velocity: lerp(&self.v, i, f),
            acceleration: lerp(&self.a, i, f),
            jerk: lerp(&self.j, i, f),
            yaw: self.yaw[i] * (1.0 - f) + self.yaw[i + 1] * f,
        }
    }
    fn duration(&self) -> f64 {
        *self.t.last().unwrap()
    }
    fn name(&self) -> &str {
        "csv"
    }
}

#[cfg(test)]
mod tests {
    use super::super::Circle;
    use super::*;

    fn circle() -> Circle {
        Circle {
            radius: 5.0,
            period: 20.0,
            centre: [0.0, 0.0],
            altitude: 2.0,
            laps: 1.0,
            yaw: 0.0,
        }
    }

    fn sampled(c: &Circle, dt: f64) -> String {
        let mut s = String::from("t,x,y,z,yaw\n");
        for k in 0..=(c.duration() / dt).round() as usize {
            let t = k as f64 * dt;
            let p = c.sample(t).position;
            s.push_str(&format!("{t},{},{},{},0.0\n", p.x, p.y, p.z));
        }
        s
    }

    #[test]
    fn a_sampled_circle_gives_the_circles_derivatives() {
        let c = circle();
        let csv = CsvTrajectory::parse(&sampled(&c, 0.01)).unwrap();
        assert_eq!(csv.duration(), 20.0);
        for t in [1.005, 5.0, 9.333, 17.2] {
            let (r, e) = (csv.sample(t), c.sample(t));
            assert!((r.position - e.position).norm() < 1e-4, "position at {t}");
            assert!(
                (r.velocity - e.velocity).norm() < 1e-3 * e.velocity.norm(),
                "velocity at {t}"
            );
            assert!(
                (r.acceleration - e.acceleration).norm() < 1e-3 * e.acceleration.norm(),
                "acceleration at {t}"
            );
            assert!(
                (r.jerk - e.jerk).norm() < 1e-2 * e.jerk.norm(),
                "jerk at {t}"
            );
        }
        assert_eq!(
            csv.sample(30.0).velocity,
            Vector3::zeros(),
            "held after the end"
        );
    }

    #[test]
    fn bad_rows_are_refused_with_their_line() {
        let e = CsvTrajectory::parse("t,x,y,z\n0,0,0,0\n1,1,1\n").unwrap_err();
        assert!(e.contains("line 3"), "{e}");
        let e = CsvTrajectory::parse("0,0,0,0\n0,1,1,1\n").unwrap_err();
        assert!(e.contains("line 2") && e.contains("increase"), "{e}");
        let e = CsvTrajectory::parse("0,0,0,0\n1,1,x,1\n").unwrap_err();
        assert!(e.contains("line 2"), "{e}");
        let e = CsvTrajectory::parse("0,0,0,0\n1,1,inf,1\n").unwrap_err();
        assert!(e.contains("non-finite"), "{e}");
        assert!(CsvTrajectory::parse("t,x,y,z\n0,0,0,0\n").is_err());
    }
}
