//! The third-order time-optimal tracking differentiator, eq. (21).
//!
//! ```text
//! U(k)    = -[6 (X1(k) - theta_c) + 12 f h X2(k) + 11 f^2 h^2 X3(k)] / (6 f^3 h^3)
//! X1(k+1) = X1(k) + h X2(k) + h^2 X3(k) / 2 + h^3 U(k) / 6
//! X2(k+1) = X2(k) + h X3(k) + h^2 U(k) / 2
//! X3(k+1) = X3(k) + h U(k)
//! ```
//! It drives a sampled triple integrator `(X1, X2, X3)` onto the input: `X1 ~ theta_c`,
//! `X2 ~ theta_c'`, `X3 ~ theta_c''` (reading note 5). With `f = 1` it is dead-beat (`X1`
//! reaches a constant input in three steps); a larger `f` slows it by `f`, trading lag for
//! smoothness. One instance runs the three Euler channels side by side.

use nalgebra::Vector3;

/// Eq. (21) on three channels (the commanded `phi_c, theta_c, psi_c`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingDifferentiator {
    /// Filtering factor `f` (dimensionless, >= 1). Paper: 10.
    pub f: f64,
    /// Sampling time `h`, s. Paper: 0.01.
    pub h: f64,
    /// `X1`, the tracked signal (rad).
    pub x1: Vector3<f64>,
    /// `X2`, its first derivative (rad/s).
    pub x2: Vector3<f64>,
    /// `X3`, its second derivative (rad/s^2).
    pub x3: Vector3<f64>,
}

impl TrackingDifferentiator {
    /// A TD at rest at zero.
    pub fn new(f: f64, h: f64) -> Self {
        Self {
            f,
            h,
            x1: Vector3::zeros(),
            x2: Vector3::zeros(),
            x3: Vector3::zeros(),
        }
    }

    /// Puts the TD at rest on `x1` (no transient when a flight starts at a non-zero command).
    pub fn reset(&mut self, x1: Vector3<f64>) {
        self.x1 = x1;
        self.x2 = Vector3::zeros();
        self.x3 = Vector3::zeros();
    }

    /// One step of (21) with input `theta_c` (rad); returns the new `(X1, X2, X3)`, i.e.
    /// `X(k+1)`.
    #[inline]
    pub fn update(&mut self, theta_c: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let (f, h) = (self.f, self.h);
        let fh = f * h;
        let u = -((self.x1 - theta_c) * 6.0 + self.x2 * (12.0 * fh) + self.x3 * (11.0 * fh * fh))
            / (6.0 * fh * fh * fh);
        let h2 = h * h;
        let x1 = self.x1 + self.x2 * h + self.x3 * (h2 / 2.0) + u * (h2 * h / 6.0);
        let x2 = self.x2 + self.x3 * h + u * (h2 / 2.0);
        let x3 = self.x3 + u * h;
        self.x1 = x1;
        self.x2 = x2;
        self.x3 = x3;
        (x1, x2, x3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f1_reaches_a_constant_in_exactly_three_steps() {
        let mut td = TrackingDifferentiator::new(1.0, 0.01);
        let c = Vector3::new(0.3, -0.2, 1.0);
        td.update(&c);
        td.update(&c);
        assert!((td.x1 - c).norm() > 1e-3, "not yet after two steps");
        td.update(&c);
        assert!((td.x1 - c).norm() < 1e-12, "{}", td.x1 - c);
        assert!(
            td.x2.norm() < 1e-9 && td.x3.norm() < 1e-7,
            "at rest: {} {}",
            td.x2,
            td.x3
        );
        for _ in 0..10 {
            td.update(&c);
            assert!((td.x1 - c).norm() < 1e-12);
        }
    }

    #[test]
    fn f10_on_a_ramp_x2_converges_to_the_slope() {
        let h = 0.01;
        let mut td = TrackingDifferentiator::new(10.0, h);
        let slope = 0.5;
        for k in 0..500 {
            td.update(&Vector3::repeat(slope * (k as f64) * h));
        }
        assert!((td.x2.x - slope).abs() < 1e-3, "X2 {}", td.x2.x);
        assert!(td.x3.x.abs() < 1e-2, "X3 {}", td.x3.x);
    }

    /// Tracks `sin(w t)` and returns, after the transient, `max |X2 - w cos(w t)|`,
    /// `max |X3 + w^2 sin(w t)|` and the phase lag of `X1` behind the input, rad.
    fn sine_errors(f: f64) -> (f64, f64, f64) {
        let h = 0.01;
        let w = 1.0;
        let mut td = TrackingDifferentiator::new(f, h);
        let (mut e2, mut e3) = (0.0f64, 0.0f64);
        let (mut in_phase, mut quadrature) = (0.0, 0.0);
        for k in 0..3000 {
            let t = k as f64 * h;
            let (x1, x2, x3) = td.update(&Vector3::repeat((w * t).sin()));
            if t > 10.0 {
                let tn = t; // compared with the input just fed
                e2 = e2.max((x2.x - w * (w * tn).cos()).abs());
                e3 = e3.max((x3.x + w * w * (w * tn).sin()).abs());
                // X1 = A sin(w t - lag): project on sin and cos.
                in_phase += x1.x * (w * tn).sin();
                quadrature += x1.x * (w * tn).cos();
            }
        }
        (e2, e3, (-quadrature).atan2(in_phase))
    }

    #[test]
    fn on_a_sine_x2_x3_track_the_derivatives_with_lag_growing_with_f() {
        let (e2_1, e3_1, lag_1) = sine_errors(1.0);
        let (e2_10, e3_10, lag_10) = sine_errors(10.0);
        let (e2_20, e3_20, lag_20) = sine_errors(20.0);
        assert!(e2_1 < 0.05 && e3_1 < 0.1, "f = 1: {e2_1} {e3_1}");
        assert!(e2_10 < 0.5 && e3_10 < 0.8, "f = 10: {e2_10} {e3_10}");
        // Dead-beat: within its three-step horizon of the input (3 h w = 0.03 rad).
        assert!(lag_1.abs() < 0.03, "f = 1: {lag_1} rad");
        assert!(
            lag_1 < lag_10 && 0.0 < lag_10 && lag_10 < lag_20,
            "lag grows with f: {lag_10} {lag_20} rad"
        );
        assert!(e2_1 < e2_10 && e2_10 < e2_20);
        assert!(e3_1 < e3_10 && e3_10 < e3_20);
    }
}
