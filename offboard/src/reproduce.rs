//! The paper's Section 5 in one process: the controller at `h` with zero-order hold on
//! `vehicle-sim`'s plant at `physics_hz`, flying the rectangle from rest at the origin.

use crate::controller::{divergence, Controller, ControllerConfig, Divergence};
use crate::report::{Figures, Sample};
use crate::trajectory::{Rectangle, Trajectory};
use crate::Error;
use nalgebra::Vector3;
use protocol::Airframe;
use vehicle_sim::plant::Plant;

/// One of the paper's comparisons.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    /// `proposed`, `algorithm-a`, `algorithm-a-proposed-gains`.
    pub name: &'static str,
    /// Its controller.
    pub config: ControllerConfig,
}

/// The three cases of Section 5: law (22) with the paper's gains; algorithm A (law (20),
/// K3 = 20 I, K4 = 100 I); law (20) with the proposal's gains.
pub fn paper_cases() -> [Case; 3] {
    [
        Case {
            name: "proposed",
            config: ControllerConfig::proposed(),
        },
        Case {
            name: "algorithm-a",
            config: ControllerConfig::algorithm_a(),
        },
        Case {
            name: "algorithm-a-proposed-gains",
            config: ControllerConfig::algorithm_a_proposed_gains(),
        },
    ]
}

/// How to run a case.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Simulated time, s (the paper: 60).
    pub duration: f64,
    /// Plant integration rate, Hz (>= 1000).
    pub physics_hz: f64,
    /// The airframe (plant and controller model alike).
    pub airframe: Airframe,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            duration: 60.0,
            physics_hz: 1000.0,
            airframe: Airframe::table1(),
        }
    }
}

/// A finished (or diverged) run.
#[derive(Debug, Clone)]
pub struct Run {
    /// The case's name.
    pub name: String,
    /// One sample per control period, up to divergence.
    pub samples: Vec<Sample>,
    /// When and why it diverged.
    pub divergence: Option<(f64, Divergence)>,
    /// Its figures.
    pub figures: Figures,
}

/// Runs one case of Section 5.
pub fn simulate(case: &Case, opts: &Options) -> Result<Run, Error> {
    let h = case.config.h;
    let substeps = (h * opts.physics_hz).round();
    if !(opts.physics_hz.is_finite()
        && substeps >= 1.0
        && (substeps / h - opts.physics_hz).abs() < 1e-6 * opts.physics_hz)
    {
        return Err(Error::Config(format!(
            "physics rate {} Hz must be a whole multiple of the control rate {} Hz",
            opts.physics_hz,
            1.0 / h
        )));
    }
    if !(opts.duration.is_finite() && opts.duration > 0.0) {
        return Err(Error::Config(format!(
            "duration must be positive, got {}",
            opts.duration
        )));
    }
    let substeps = substeps as usize;
    let dt = h / substeps as f64;
    let mut plant = Plant::new(opts.airframe.clone());
    let mut controller = Controller::new(case.config, &opts.airframe)?;
    let trajectory = Rectangle { altitude: 0.0 };
    let steps = (opts.duration / h).round() as usize;
    let mut samples = Vec::with_capacity(steps);
    let mut diverged = None;
    for k in 0..steps {
        let t = k as f64 * h;
        let state = plant.state.observed(t);
        let r = trajectory.sample(t);
        if let Some(d) = divergence(&state, &r) {
            diverged = Some((t, d));
            break;
        }
        let cmd = match controller.update(&state, &r) {
            Ok(c) => c,
            Err(_) => {
                diverged = Some((t, Divergence::NonFinite));
                break;
            }
        };
        samples.push(Sample::of(t, &state, &r, &cmd));
        for _ in 0..substeps {
            plant.step(&cmd.rotor_speeds, dt);
        }
    }
    let figures = Figures::compute(
        case.name,
        &samples,
        h,
        diverged.map(|d| d.0),
        Vector3::zeros(),
    );
    Ok(Run {
        name: case.name.to_string(),
        samples,
        divergence: diverged,
        figures,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(i: usize) -> Run {
        simulate(&paper_cases()[i], &Options::default()).unwrap()
    }

    #[test]
    fn proposed_is_stable_and_tracks_within_0_3_m_rms() {
        let r = run(0);
        assert!(r.figures.stable, "{:?}", r.divergence);
        assert_eq!(r.samples.len(), 6000);
        assert!(r.figures.pos_rms_m < 0.3, "{}", r.figures.pos_rms_m);
    }

    #[test]
    fn algorithm_a_with_the_proposed_gains_diverges() {
        let r = run(2);
        assert!(!r.figures.stable);
        let (t, _) = r.divergence.unwrap();
        assert!(t < 60.0);
    }

    #[test]
    fn algorithm_a_needs_larger_roll_and_pitch_torques() {
        let p = run(0).figures;
        let a = run(1).figures;
        assert!(a.stable, "algorithm A with K3 = 20, K4 = 100 is stable");
        assert!(
            a.tau_peak_nm[0] > p.tau_peak_nm[0],
            "roll {:?} vs {:?}",
            a.tau_peak_nm,
            p.tau_peak_nm
        );
        assert!(
            a.tau_peak_nm[1] > p.tau_peak_nm[1],
            "pitch {:?} vs {:?}",
            a.tau_peak_nm,
            p.tau_peak_nm
        );
    }

    #[test]
    fn physics_rate_must_be_a_multiple_of_the_control_rate() {
        let opts = Options {
            physics_hz: 1050.0,
            ..Options::default()
        };
        assert!(simulate(&paper_cases()[0], &opts).is_err());
    }
}
