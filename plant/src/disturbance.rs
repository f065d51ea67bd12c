//! Disturbances beyond the paper's model, all off by default: wind gusts and sensor noise, drawn
//! from a seeded generator so a run is reproducible bit for bit.
//!
//! - [`Rng`]: xoshiro256++ seeded through SplitMix64 (Vigna), standard normals by Box-Muller.
//!   Our own 40 lines rather than a crate, so the numbers a seed gives never change with a
//!   dependency's version.
//! - [`Gusts`]: per ENU axis a first-order Gauss-Markov process, the first-order form of the
//!   Dryden gust filter `H(s) = sigma sqrt(2 tau) / (1 + tau s)`, discretised exactly:
//!   `g[k+1] = a g[k] + sigma sqrt(1 - a^2) n[k]`, `a = exp(-dt / tau)`, `n ~ N(0, 1)`. Its
//!   stationary standard deviation is `sigma` and its autocorrelation `exp(-|t| / tau)`. It starts
//!   from a draw of the stationary distribution. Gusts add to the steady wind, which acts through
//!   the linear drag of eq. (3).
//! - [`StateNoise`]: additive (optionally correlated) noise on the measured state ([`SensorNoise`]).

use crate::{Airframe, SensorNoise, VehicleState};
use nalgebra::{UnitQuaternion, Vector3};

/// A small, fast, seeded pseudo-random generator (xoshiro256++).
#[derive(Debug, Clone, PartialEq)]
pub struct Rng {
    s: [u64; 4],
    spare: Option<f64>,
}

impl Rng {
    /// A generator for `seed` on stream `stream` (independent sequences from one seed).
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut x = seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03);
        let mut next = || {
            // SplitMix64.
            x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = x;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        Self {
            s: [next(), next(), next(), next()],
            spare: None,
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let out = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        out
    }

    /// Uniform in `(0, 1]`.
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal draw (Box-Muller; the second value of each pair is kept for the next).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let r = (-2.0 * self.uniform().ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * self.uniform()).sin_cos();
        self.spare = Some(r * s);
        r * c
    }

    /// Three independent standard normals.
    pub fn normal3(&mut self) -> Vector3<f64> {
        Vector3::new(self.normal(), self.normal(), self.normal())
    }
}

/// Streams of one seed, so adding one disturbance never changes another's draws.
const GUST_STREAM: u64 = 1;
const SENSOR_STREAM: u64 = 2;

/// Wind gusts: a first-order Gauss-Markov process per ENU axis (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Gusts {
    rng: Rng,
    /// The current gust velocity, ENU, m/s.
    pub velocity: Vector3<f64>,
    started: bool,
}

impl Gusts {
    /// Gusts drawn from `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: Rng::new(seed, GUST_STREAM),
            velocity: Vector3::zeros(),
            started: false,
        }
    }

    /// Advances the gusts by `dt` s with the airframe's `gust_std` (m/s) and
    /// `gust_time_constant` (s); returns the gust velocity, m/s, ENU. No draws when `gust_std = 0`.
    #[inline]
    pub fn step(&mut self, a: &Airframe, dt: f64) -> Vector3<f64> {
        let sigma = a.gust_std;
        if sigma <= 0.0 {
            self.velocity = Vector3::zeros();
            return self.velocity;
        }
        if !self.started {
            self.started = true;
            self.velocity = self.rng.normal3() * sigma;
            return self.velocity;
        }
        let decay = (-dt / a.gust_time_constant).exp();
        let drive = sigma * (1.0 - decay * decay).sqrt();
        self.velocity = self.velocity * decay + self.rng.normal3() * drive;
        self.velocity
    }
}

/// The measurement of the state: the truth plus [`SensorNoise`], seeded.
#[derive(Debug, Clone, PartialEq)]
pub struct StateNoise {
    rng: Rng,
    /// The correlated errors of position (m), velocity (m/s) and attitude (rad, a body
    /// rotation vector) in force, once drawn.
    errors: Option<[Vector3<f64>; 3]>,
}

impl StateNoise {
    /// The noise drawn from `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: Rng::new(seed, SENSOR_STREAM),
            errors: None,
        }
    }

    /// The state as measured with `noise`, `dt` seconds after the last measurement: position and
    /// velocity (ENU) plus noise, the attitude turned by a small random body rotation, the body
    /// rates (FLU) plus white noise. With a correlation time `tau`, each error is the
    /// Gauss-Markov step `e = phi e + sigma sqrt(1 - phi^2) n` with `phi = exp(-dt / tau)`
    /// (started from its stationary spread), otherwise `sigma n`. Exactly the truth, with no
    /// draws, when every deviation is 0.
    pub fn measure(&mut self, truth: &VehicleState, noise: &SensorNoise, dt: f64) -> VehicleState {
        if noise.is_zero() {
            return *truth;
        }
        let sigmas = [noise.position, noise.velocity, noise.attitude];
        let tau = noise.correlation_time;
        let errors = match (self.errors, tau > 0.0) {
            (Some(e), true) => {
                let phi = (-dt.max(0.0) / tau).exp();
                let spread = (1.0 - phi * phi).sqrt();
                [0, 1, 2].map(|i| e[i] * phi + self.rng.normal3() * (sigmas[i] * spread))
            }
            _ => sigmas.map(|s| self.rng.normal3() * s),
        };
        self.errors = (tau > 0.0).then_some(errors);
        let mut m = *truth;
        m.position += errors[0];
        m.velocity += errors[1];
        m.attitude = truth.attitude * UnitQuaternion::from_scaled_axis(errors[2]);
        m.body_rates += self.rng.normal3() * noise.body_rates;
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mean_std(xs: &[f64]) -> (f64, f64) {
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var.sqrt())
    }

    #[test]
    fn normal_draws_have_zero_mean_and_unit_variance_and_repeat_per_seed() {
        let mut r = Rng::new(7, 0);
        let xs: Vec<f64> = (0..200_000).map(|_| r.normal()).collect();
        let (m, s) = mean_std(&xs);
        assert!(m.abs() < 0.01, "mean {m}");
        assert!((s - 1.0).abs() < 0.01, "std {s}");
        let mut again = Rng::new(7, 0);
        assert!(xs.iter().take(10).all(|x| *x == again.normal()));
        let mut other = Rng::new(8, 0);
        assert_ne!(other.normal(), xs[0]);
        let mut stream = Rng::new(7, 1);
        assert_ne!(stream.normal(), xs[0], "streams differ");
    }

    #[test]
    fn gusts_have_the_configured_std_and_correlation_time() {
        let a = Airframe {
            gust_std: 2.0,
            gust_time_constant: 0.5,
            ..Airframe::table1()
        };
        let dt = 0.01;
        let mut g = Gusts::new(3);
        let xs: Vec<f64> = (0..400_000).map(|_| g.step(&a, dt).x).collect();
        let (m, s) = mean_std(&xs);
        assert!(m.abs() < 0.1, "mean {m}");
        assert!((s - 2.0).abs() < 0.1, "std {s}");
        // Autocorrelation at one time constant: exp(-1).
        let lag = (0.5 / dt) as usize;
        let c: f64 = xs.windows(lag + 1).map(|w| w[0] * w[lag]).sum::<f64>()
            / (xs.len() - lag) as f64
            / (s * s);
        assert!((c - (-1.0f64).exp()).abs() < 0.05, "autocorrelation {c}");
    }

    #[test]
    fn no_gusts_and_no_noise_by_default() {
        let a = Airframe::table1();
        let mut g = Gusts::new(1);
        assert_eq!(g.step(&a, 0.001), Vector3::zeros());
        let truth = VehicleState {
            position: Vector3::new(1.0, 2.0, 3.0),
            ..Default::default()
        };
        assert_eq!(
            StateNoise::new(1).measure(&truth, &a.sensor_noise, 1e-3),
            truth
        );
    }

    #[test]
    fn sensor_noise_has_the_configured_std_on_each_component() {
        let noise = SensorNoise {
            position: 0.1,
            velocity: 0.2,
            attitude: 0.01,
            body_rates: 0.3,
            correlation_time: 0.0,
        };
        let truth = VehicleState::default();
        let mut s = StateNoise::new(5);
        let ms: Vec<VehicleState> = (0..50_000)
            .map(|_| s.measure(&truth, &noise, 1e-3))
            .collect();
        let (_, sp) = mean_std(&ms.iter().map(|m| m.position.y).collect::<Vec<_>>());
        let (_, sv) = mean_std(&ms.iter().map(|m| m.velocity.z).collect::<Vec<_>>());
        let (_, sr) = mean_std(&ms.iter().map(|m| m.body_rates.x).collect::<Vec<_>>());
        let (_, sa) = mean_std(&ms.iter().map(|m| m.euler().x).collect::<Vec<_>>());
        assert!((sp - 0.1).abs() < 0.003, "{sp}");
        assert!((sv - 0.2).abs() < 0.006, "{sv}");
        assert!((sr - 0.3).abs() < 0.009, "{sr}");
        assert!((sa - 0.01).abs() < 0.0005, "{sa}");
    }

    #[test]
    fn correlated_noise_keeps_its_spread_and_its_correlation_time() {
        let noise = SensorNoise {
            position: 0.2,
            velocity: 0.3,
            attitude: 0.01,
            body_rates: 0.05,
            correlation_time: 0.5,
        };
        let truth = VehicleState::default();
        let mut s = StateNoise::new(9);
        let dt = 0.01;
        let ms: Vec<VehicleState> = (0..200_000)
            .map(|_| s.measure(&truth, &noise, dt))
            .collect();
        let xs: Vec<f64> = ms.iter().map(|m| m.position.x).collect();
        let (mean, sp) = mean_std(&xs);
        assert!((sp - 0.2).abs() < 0.01, "{sp}");
        // Lag-tau autocorrelation of a first-order Gauss-Markov process is 1/e; white noise's 0.
        let lag = (0.5 / dt) as usize;
        let n = xs.len() - lag;
        let c = (0..n)
            .map(|i| (xs[i] - mean) * (xs[i + lag] - mean))
            .sum::<f64>()
            / (n as f64 * sp * sp);
        assert!((c - (-1f64).exp()).abs() < 0.05, "{c}");
        // The gyro stays white: consecutive rates are uncorrelated.
        let rs: Vec<f64> = ms.iter().map(|m| m.body_rates.y).collect();
        let (rm, rsd) = mean_std(&rs);
        let c1 = (0..rs.len() - 1)
            .map(|i| (rs[i] - rm) * (rs[i + 1] - rm))
            .sum::<f64>()
            / ((rs.len() - 1) as f64 * rsd * rsd);
        assert!(c1.abs() < 0.02, "{c1}");
    }
}
