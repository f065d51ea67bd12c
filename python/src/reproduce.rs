//! `zuo_quad.reproduce`: the paper's Section 5 (or a scenario file) in one process, the same
//! run and the same figures as `offboard reproduce --json`.

use crate::args::invalid;
use crate::scenario::{airframe_key, Keys};
use numpy::{PyArray1, PyArrayMethods};
use offboard::report::Sample;
use offboard::reproduce::{paper_case_overrides, simulate, Run, PAPER_CASES};
use offboard::scenario::{Override, Source};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// `(name, one value a sample)` columns of a run, as arrays.
fn samples<'py>(py: Python<'py>, s: &[Sample]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let n = s.len();
    let scalar = |f: fn(&Sample) -> f64| PyArray1::from_vec(py, s.iter().map(f).collect());
    let rows = |f: fn(&Sample) -> Vec<f64>, m: usize| {
        PyArray1::from_vec(py, s.iter().flat_map(f).collect()).reshape([n, m])
    };
    d.set_item("t", scalar(|x| x.t))?;
    d.set_item("position", rows(|x| x.position.as_slice().to_vec(), 3)?)?;
    d.set_item(
        "position_command",
        rows(|x| x.position_command.as_slice().to_vec(), 3)?,
    )?;
    d.set_item("euler", rows(|x| x.euler.as_slice().to_vec(), 3)?)?;
    d.set_item(
        "euler_command",
        rows(|x| x.euler_command.as_slice().to_vec(), 3)?,
    )?;
    d.set_item("thrust", scalar(|x| x.thrust))?;
    d.set_item("torque", rows(|x| x.torque.as_slice().to_vec(), 3)?)?;
    d.set_item(
        "rotor_speeds",
        rows(|x| x.rotor_speeds.as_slice().to_vec(), 4)?,
    )?;
    d.set_item("tilt", scalar(|x| x.tilt))?;
    Ok(d)
}

/// Runs one of the paper's cases (`"proposed"`, `"algorithm-a"`, `"algorithm-a-proposed-gains"`)
/// or, with `scenario`, a scenario file, and returns its figures as `offboard reproduce
/// --json` prints them (`name`, `stable`, `pos_rms_m`, ... and `saturation`), with
/// `"divergence"` (`None` or `{"t", "reason"}`) and `"samples"`: one row a control period, as
/// numpy arrays (`t` s, `position` and `position_command` m, `euler` and `euler_command` rad,
/// `thrust` N, `torque` N m, `rotor_speeds` rad/s, `tilt` rad).
///
/// `saturation`: `"paper"` (the paper read literally, the default for its cases) or
/// `"guarded"`. `f`: the TD's filtering factor (the case's, 10, when None). `duration` (s),
/// `physics_hz`, `airframe`, `seed` and `gains` (`{"k1": ..}`) as the command line's flags;
/// `set`: any other scenario keys, `{"disturbance.wind": [3, 0, 0]}`.
#[pyfunction]
#[pyo3(signature = (case = "proposed", saturation = None, f = None, duration = None,
                    physics_hz = None, airframe = None, scenario = None, seed = None,
                    gains = None, set = None))]
#[allow(clippy::too_many_arguments)]
pub fn reproduce<'py>(
    py: Python<'py>,
    case: &str,
    saturation: Option<&str>,
    f: Option<f64>,
    duration: Option<f64>,
    physics_hz: Option<f64>,
    airframe: Option<&str>,
    scenario: Option<&str>,
    seed: Option<u64>,
    gains: Option<&Bound<'py, PyDict>>,
    set: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let (source, mut o) = source_of(case, scenario)?;
    // The paper's cases run as the paper reads (no limits) unless told otherwise, as the
    // command line does; a scenario file keeps its own.
    match (saturation, scenario) {
        (Some(s), _) => o.push(Override::new("controller.saturation", s)),
        (None, None) => o.push(Override::new("controller.saturation", "paper")),
        (None, Some(_)) => {}
    }
    if let Some(f) = f {
        o.push(Override::new("controller.f", f));
    }
    if let Some(d) = duration {
        o.push(Override::new("duration", d));
    }
    if let Some(hz) = physics_hz {
        o.push(Override::new("physics_hz", hz));
    }
    if let Some(a) = airframe {
        o.push(Override::new("airframe", airframe_key(a)?));
    }
    let keys = Keys { overrides: o }
        .table("controller", gains)?
        .table("", set)?;
    let mut s = keys.scenario_of(&source)?;
    if let Some(seed) = seed {
        s.seed = seed;
    }
    let run = py
        .detach(|| simulate(&s))
        .map_err(|e| invalid("scenario", e))?;
    run_dict(py, &run)
}

/// The scenario a call runs: a scenario file, or one of the paper's cases with its overrides.
fn source_of(case: &str, scenario: Option<&str>) -> PyResult<(Source, Vec<Override>)> {
    Ok(match scenario {
        Some(path) => (
            Source::read(std::path::Path::new(path)).map_err(|e| invalid("scenario", e))?,
            Vec::new(),
        ),
        None => {
            let o = paper_case_overrides(case).ok_or_else(|| {
                invalid(
                    "case",
                    format!(
                        "{case:?} is not one of the paper's cases ({})",
                        PAPER_CASES.join(", ")
                    ),
                )
            })?;
            (Source::paper(), o)
        }
    })
}

/// A run as the dict `reproduce()` returns: `offboard reproduce --json`'s figures, the
/// divergence (`None`, or its time and reason) and the samples as arrays.
fn run_dict<'py>(py: Python<'py>, run: &Run) -> PyResult<Bound<'py, PyDict>> {
    let mut figures = serde_json::to_value(&run.figures).map_err(|e| invalid("figures", e))?;
    figures["saturation"] = run.saturation.name().into();
    let text = serde_json::to_string(&figures).map_err(|e| invalid("figures", e))?;
    let d: Bound<'py, PyDict> = py
        .import("json")?
        .call_method1("loads", (text,))?
        .cast_into()?;
    match run.divergence {
        None => d.set_item("divergence", py.None())?,
        Some((t, why)) => {
            let x = PyDict::new(py);
            x.set_item("t", t)?;
            x.set_item("reason", why.to_string())?;
            d.set_item("divergence", x)?;
        }
    }
    d.set_item("samples", samples(py, &run.samples)?)?;
    Ok(d)
}
