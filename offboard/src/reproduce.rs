//! An experiment in one process: the controller at `h` with zero-order hold on the plant crate's
//! [`Body`] (the plant and its sensors) at `physics_hz`, from rest at the origin — the paper's Section 5, or any
//! [`Scenario`].
//!
//! Each control sample: the true state is checked against the divergence rule, measured (with
//! the scenario's sensor noise), fed to the controller with the reference; the command reaches
//! the rotors `control_delay` periods later and is held over the substeps. The figures are of
//! the true state. With [`Saturation::Paper`] the plant has no rotor-speed limit either.

use crate::controller::{divergence, Controller, Divergence, Saturation};
use crate::report::{Figures, Sample};
use crate::scenario::{Override, Scenario, ScenarioError, Source};
use crate::Error;
use nalgebra::Vector4;
use plant::Body;
use std::collections::VecDeque;

/// The names of the paper's three comparisons, in order.
pub const PAPER_CASES: [&str; 3] = ["proposed", "algorithm-a", "algorithm-a-proposed-gains"];

/// The overrides that turn the Section 5 scenario into one of its three cases: law (22) with the
/// paper's gains; algorithm A (law (20), K3 = 20 I, K4 = 100 I); law (20) with the proposal's
/// gains.
pub fn paper_case_overrides(name: &str) -> Option<Vec<Override>> {
    let mut o = vec![Override::new("name", name)];
    match name {
        "proposed" => {}
        "algorithm-a" => o.extend([
            Override::new("controller.law", "timescale"),
            Override::new("controller.k3", 20.0),
            Override::new("controller.k4", 100.0),
        ]),
        "algorithm-a-proposed-gains" => o.push(Override::new("controller.law", "timescale")),
        _ => return None,
    }
    Some(o)
}

/// The paper's three cases, each with `extra` overrides after its own (e.g. the saturation).
pub fn paper_cases(extra: &[Override]) -> Result<Vec<Scenario>, ScenarioError> {
    paper_cases_named(&[], extra)
}

/// The paper's cases named in `names` (all three when empty), in the paper's order whatever
/// the order of `names`, each with `extra` overrides after its own: what `reproduce --case`
/// runs. A name that is not one of [`PAPER_CASES`] is refused.
pub fn paper_cases_named(
    names: &[String],
    extra: &[Override],
) -> Result<Vec<Scenario>, ScenarioError> {
    let src = Source::paper();
    if let Some(bad) = names.iter().find(|n| !PAPER_CASES.contains(&n.as_str())) {
        return Err(ScenarioError {
            file: src.file.clone(),
            line: None,
            key: "name".into(),
            reason: format!(
                "{bad:?} is not one of the paper's cases ({})",
                PAPER_CASES.join(", ")
            ),
            via: None,
        });
    }
    PAPER_CASES
        .iter()
        .filter(|n| names.is_empty() || names.iter().any(|c| c == *n))
        .map(|name| {
            let mut o = paper_case_overrides(name).expect("a paper case");
            o.extend_from_slice(extra);
            src.scenario(&o)
        })
        .collect()
}

/// A finished (or diverged) run.
#[derive(Debug, Clone)]
pub struct Run {
    /// The scenario's name.
    pub name: String,
    /// One sample per control period, up to divergence.
    pub samples: Vec<Sample>,
    /// When and why it diverged.
    pub divergence: Option<(f64, Divergence)>,
    /// Its figures.
    pub figures: Figures,
    /// The saturation mode it ran in.
    pub saturation: Saturation,
}

/// Runs one scenario.
pub fn simulate(s: &Scenario) -> Result<Run, Error> {
    if !s.failures.is_empty() {
        return Err(Error::Config(
            "[[failure]] needs a vehicle to fail: fly the scenario (`offboard fly --scenario`)"
                .into(),
        ));
    }
    if s.controller.saturation == Saturation::Paper
        && s.plant.thrust_curve == protocol::airframe::ThrustCurve::Linear
    {
        return Err(Error::Config(
            "saturation \"paper\" (no rotor limit) has no meaning on a linear thrust curve, \
             whose scale is the limit: use \"guarded\""
                .into(),
        ));
    }
    let h = s.controller.h;
    let substeps = (h * s.physics_hz).round().max(1.0) as usize;
    let dt = h / substeps as f64;
    let mut airframe = s.plant.clone();
    if s.controller.saturation == Saturation::Paper {
        // The paper's rotors have no speed limit.
        airframe.rotor_speed_max = f64::INFINITY;
    }
    let mut body = Body::new(airframe, s.seed);
    let mut controller = Controller::new(s.controller, &s.model)?;
    // Before the first command arrives the rotors run at the model's hover speed.
    let mut pipeline: VecDeque<Vector4<f64>> = std::iter::repeat_n(
        Vector4::repeat(s.model.hover_rotor_speed()),
        s.control_delay,
    )
    .collect();
    let steps = (s.duration / h).round() as usize;
    let mut samples = Vec::with_capacity(steps);
    let mut diverged = None;
    for k in 0..steps {
        let t = k as f64 * h;
        let truth = body.truth().observed(t);
        let r = s.trajectory.sample(t);
        if let Some(d) = divergence(&truth, &r) {
            diverged = Some((t, d));
            break;
        }
        let measured = body.measure(h);
        let cmd = match controller.update(&measured, &r) {
            Ok(c) => c,
            Err(_) => {
                diverged = Some((t, Divergence::NonFinite));
                break;
            }
        };
        samples.push(Sample::of(t, &truth, &r, &cmd));
        pipeline.push_back(cmd.rotor_speeds);
        let w = pipeline.pop_front().expect("one command was just queued");
        for _ in 0..substeps {
            body.step(&w, dt);
        }
    }
    let figures = Figures::compute(&s.name, &samples, h, diverged.map(|d| d.0), &*s.trajectory);
    Ok(Run {
        name: s.name.clone(),
        samples,
        divergence: diverged,
        figures,
        saturation: s.controller.saturation,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::Law;

    fn run(i: usize, saturation: &str) -> Run {
        let cases = paper_cases(&[Override::new("controller.saturation", saturation)]).unwrap();
        simulate(&cases[i]).unwrap()
    }

    #[test]
    fn cases_are_picked_by_name_in_the_papers_order_and_unknown_names_refused() {
        let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let picked =
            paper_cases_named(&names(&["algorithm-a-proposed-gains", "proposed"]), &[]).unwrap();
        assert_eq!(
            picked.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(),
            ["proposed", "algorithm-a-proposed-gains"]
        );
        let guarded = [Override::new("controller.saturation", "guarded")];
        let one = paper_cases_named(&names(&["algorithm-a"]), &guarded).unwrap();
        assert_eq!(one.len(), 1);
        assert_eq!(one[0].controller.saturation, Saturation::Guarded);
        let e = paper_cases_named(&names(&["proposed", "nope"]), &[]).unwrap_err();
        assert!(e.to_string().contains("\"nope\" is not one of"), "{e}");
    }

    #[test]
    fn the_three_cases_are_the_papers() {
        let c = paper_cases(&[]).unwrap();
        assert_eq!(c[0].controller.law, Law::Td);
        assert_eq!(c[1].controller.law, Law::Timescale);
        assert_eq!(
            (c[1].controller.k3, c[1].controller.k4),
            ([20.0; 3], [100.0; 3])
        );
        assert_eq!(
            (c[2].controller.k3, c[2].controller.k4),
            ([2.0; 3], [1.0; 3])
        );
        assert!(c
            .iter()
            .all(|s| s.controller.saturation == Saturation::Paper));
        assert_eq!(
            c.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(),
            PAPER_CASES
        );
    }

    #[test]
    fn proposed_is_stable_and_tracks_within_0_3_m_rms() {
        let r = run(0, "paper");
        assert!(r.figures.stable, "{:?}", r.divergence);
        assert_eq!(r.samples.len(), 6000);
        assert!(r.figures.pos_rms_m < 0.3, "{}", r.figures.pos_rms_m);
    }

    #[test]
    fn the_stable_cases_fly_identically_in_both_modes() {
        for i in [0, 1] {
            let (p, g) = (run(i, "paper"), run(i, "guarded"));
            assert_eq!(p.samples, g.samples, "case {i}");
        }
    }

    #[test]
    fn algorithm_a_with_the_proposed_gains_diverges_in_both_modes_after_leaving_the_track() {
        for mode in ["paper", "guarded"] {
            let r = run(2, mode);
            assert!(!r.figures.stable, "{mode}");
            let (t, _) = r.divergence.unwrap();
            let from = r.figures.diverging_from_s.expect("left the track first");
            assert!(
                from < t && t < 60.0,
                "{mode}: diverging from {from} s, diverged at {t} s"
            );
            assert!(r.figures.pos_rms_m.is_finite() && r.figures.rotor_max_rad_s > 0.0);
        }
        // The guards only postpone the end.
        assert!(run(2, "paper").divergence.unwrap().0 < run(2, "guarded").divergence.unwrap().0);
    }

    #[test]
    fn algorithm_a_needs_larger_roll_and_pitch_torques() {
        let p = run(0, "paper").figures;
        let a = run(1, "paper").figures;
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

    fn hover(extra: &str) -> Scenario {
        let text = format!("duration = 30\n[trajectory]\nkind = \"hover\"\nduration = 30\n{extra}");
        Source::from_text("hover.toml", &text, std::path::Path::new("."))
            .scenario(&[])
            .unwrap()
    }

    #[test]
    fn steady_wind_with_drag_leans_the_vehicle_by_the_predicted_angle() {
        // At rest in a steady wind w the drag c w is carried by the thrust tilt: tan(tilt) = c w / m g.
        let s = hover("[disturbance]\nwind = [4.0, 0.0, 0.0]\ndrag = 0.2\n");
        let r = simulate(&s).unwrap();
        let last = r.samples.last().unwrap();
        let expect = (0.2 * 4.0 / (s.plant.mass * s.plant.gravity)).atan();
        assert!(
            (last.tilt - expect).abs() < 0.002,
            "tilt {} vs {}",
            last.tilt,
            expect
        );
        // Pushed downwind: east, positive pitch (nose down into the wind is negative here).
        assert!(last.position.x > 0.0, "{:?}", last.position);
        // The PD law has no integral: it settles at c w / (m K2) downwind.
        let offset = 0.2 * 4.0 / (s.model.mass * 1.0);
        assert!(
            (last.position.x - offset).abs() < 0.02,
            "{} vs {offset}",
            last.position.x
        );
    }

    #[test]
    fn a_mass_error_leaves_a_steady_altitude_error() {
        // The model 20 % light: thrust m_model (g + U3) balances m g when U3 = g (m / m_model - 1).
        let s = hover("[disturbance]\nmass_error = -0.2\n");
        let r = simulate(&s).unwrap();
        let z = r.samples.last().unwrap().position.z;
        let sag = 9.81 * (1.0 / 0.8 - 1.0) / 1.0; // U3 / K2, m
        assert!((z + sag).abs() < 0.02, "z {z}, expected {}", -sag);
    }

    #[test]
    fn gusts_noise_lag_and_delay_each_worsen_hover_and_repeat_per_seed() {
        let clean = simulate(&hover("")).unwrap().figures.pos_rms_m;
        assert!(clean < 1e-9, "{clean}");
        for extra in [
            "[disturbance]\ngust_std = 1.0\ndrag = 0.2\n",
            "[disturbance.sensor_noise]\nposition = 0.05\nvelocity = 0.05\n",
            "[disturbance]\nmotor_time_constant = 0.05\nsensor_noise = { attitude = 0.01 }\n",
        ] {
            let a = simulate(&hover(extra)).unwrap();
            let b = simulate(&hover(extra)).unwrap();
            assert_eq!(a.samples, b.samples, "{extra}: same seed, same run");
            assert!(
                a.figures.pos_rms_m > 1e-3,
                "{extra}: {}",
                a.figures.pos_rms_m
            );
        }
        let seeded = |seed: u64| {
            let mut s = hover("[disturbance]\ngust_std = 1.0\ndrag = 0.2\n");
            s.seed = seed;
            simulate(&s).unwrap().samples
        };
        assert_ne!(seeded(1), seeded(2), "another seed, other gusts");
    }

    #[test]
    fn a_control_delay_destabilises_the_circle_gradually() {
        let circle = |delay: u32| {
            let text = format!(
                "duration = 30\n[trajectory]\nkind = \"circle\"\nradius = 5\nperiod = 15\ncentre = [-5, 0]\n[disturbance]\ncontrol_delay = {delay}\n"
            );
            let s = Source::from_text("c.toml", &text, std::path::Path::new("."))
                .scenario(&[])
                .unwrap();
            simulate(&s).unwrap().figures
        };
        let (d0, d3) = (circle(0), circle(3));
        assert!(d0.stable && d3.stable);
        assert!(
            d3.pos_rms_m > d0.pos_rms_m,
            "{} vs {}",
            d3.pos_rms_m,
            d0.pos_rms_m
        );
    }

    #[test]
    fn an_inertia_error_scales_the_commanded_torques() {
        // Law (22) computes tau = I (...) + gyroscopic terms: a model with 50 % more inertia
        // commands about 50 % more roll torque for the same manoeuvre (then flies it differently).
        let circle = |err: f64| {
            let text = format!(
                "duration = 2\n[trajectory]\nkind = \"circle\"\nradius = 5\nperiod = 15\ncentre = [-5, 0]\n[disturbance]\ninertia_error = {err}\n"
            );
            let s = Source::from_text("c.toml", &text, std::path::Path::new("."))
                .scenario(&[])
                .unwrap();
            assert!((s.model.inertia[0] - (1.0 + err) * s.plant.inertia[0]).abs() < 1e-15);
            simulate(&s).unwrap().samples
        };
        let (exact, heavy) = (circle(0.0), circle(0.5));
        let ratio = heavy[1].torque.x / exact[1].torque.x;
        assert!(
            (ratio - 1.5).abs() < 0.05,
            "roll torque ratio at the first step {ratio}"
        );
    }
}
