//! `offboard sweep`: one scenario run over a grid of key values, in parallel, deterministically.
//!
//! Each `--vary KEY=VALUES` is an axis (`1,2,3`, or `start:stop:step` with the stop included);
//! several axes make a grid, the first varying slowest. Case `i` of the grid is the scenario with
//! that combination as [`Override`]s, run by [`crate::reproduce::simulate`]. Cases share nothing,
//! so the results do not depend on the thread count; they are collected in grid order.
//!
//! A sweep too big for one machine runs in parts: `--shard K/N` runs the cases `i` with
//! `i mod N = K` (K from 0; interleaved so every part gets a share of the slow corners), and
//! [`merge`] joins the parts' JSON back into the one-run result.

use crate::report::Figures;
use crate::reproduce::simulate;
use crate::scenario::{parse_value, Override, ScenarioError, Source};
use crate::Error;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One varied key and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Dotted scenario key.
    pub key: String,
    /// Its values, in order.
    pub values: Vec<toml::Value>,
}

impl Axis {
    /// The values as numbers, if they all are.
    pub fn numbers(&self) -> Option<Vec<f64>> {
        self.values.iter().map(as_number).collect()
    }
}

/// A TOML number as `f64`.
pub fn as_number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Float(x) => Some(*x),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// At most this many values on one axis (a range with a tiny step is a mistake).
pub const MAX_AXIS: usize = 10_000;

impl std::str::FromStr for Axis {
    type Err = String;
    /// `KEY=v1,v2,...` or `KEY=start:stop:step` (numbers; `stop` included when the steps land
    /// on it to within 1e-9 of a step).
    fn from_str(s: &str) -> Result<Self, String> {
        let (key, raw) = s
            .split_once('=')
            .ok_or_else(|| format!("expected KEY=VALUES, got {s:?}"))?;
        let key = key.trim().to_string();
        if key.is_empty() || key.split('.').any(|p| p.trim().is_empty()) {
            return Err(format!("bad key in {s:?}"));
        }
        let raw = raw.trim();
        let values = if let [a, b, c] = raw.split(':').collect::<Vec<_>>().as_slice() {
            let num = |x: &str| {
                x.trim()
                    .parse::<f64>()
                    .map_err(|e| format!("{x:?} in {s:?}: {e}"))
            };
            let (start, stop, step) = (num(a)?, num(b)?, num(c)?);
            if !(start.is_finite() && stop.is_finite() && step.is_finite() && step > 0.0) {
                return Err(format!(
                    "{s:?}: start:stop:step needs finite values and step > 0"
                ));
            }
            let n = ((stop - start) / step + 1e-9).floor();
            if !(0.0..MAX_AXIS as f64).contains(&n) {
                return Err(format!("{s:?}: gives {} values (1 to {MAX_AXIS})", n + 1.0));
            }
            // Rounded to the decimals written, so 0.1 steps give 0.3 (not 0.30000000000000004)
            // and -0.3:0.3:0.1 passes through 0 (not 5.6e-17).
            let decimals = [a, c]
                .iter()
                .map(|x| match x.trim().split_once('.') {
                    Some((_, frac)) if frac.chars().all(|ch| ch.is_ascii_digit()) => frac.len(),
                    Some(_) => 12,
                    None if x.contains(['e', 'E']) => 12,
                    None => 0,
                })
                .max()
                .unwrap_or(0);
            (0..=n as usize)
                .map(|i| {
                    let x = start + i as f64 * step;
                    let rounded: f64 = format!("{x:.decimals$}").parse().unwrap_or(x);
                    toml::Value::Float(rounded + 0.0)
                })
                .collect()
        } else {
            raw.split(',')
                .map(|v| parse_value(v.trim()))
                .collect::<Vec<_>>()
        };
        if values.is_empty() || values.len() > MAX_AXIS {
            return Err(format!("{s:?}: 1 to {MAX_AXIS} values"));
        }
        Ok(Axis { key, values })
    }
}

/// Which part of a sweep to run: the cases `i` with `i mod count = index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// K, from 0.
    pub index: usize,
    /// N.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| format!("expected K/N, got {s:?}"))?;
        let k: usize = k.trim().parse().map_err(|e| format!("K in {s:?}: {e}"))?;
        let n: usize = n.trim().parse().map_err(|e| format!("N in {s:?}: {e}"))?;
        if n == 0 || k >= n {
            return Err(format!("{s:?}: need 0 <= K < N"));
        }
        Ok(Shard { index: k, count: n })
    }
}

/// One case's result: `{"index", "params", ...the reproduce keys, "saturation"}` in `--json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseResult {
    /// Position in the grid (first axis slowest).
    pub index: usize,
    /// The varied keys and their values in this case.
    pub params: BTreeMap<String, serde_json::Value>,
    /// Its figures (up to divergence for a diverged case).
    #[serde(flatten)]
    pub figures: Figures,
    /// `paper` or `guarded`.
    pub saturation: String,
}

/// `sweep --json`: exactly one object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepResult {
    /// In grid order.
    pub cases: Vec<CaseResult>,
}

/// A sweep: a scenario, fixed overrides, and the axes.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The scenario.
    pub source: Source,
    /// Overrides applied to every case (before the axes).
    pub fixed: Vec<Override>,
    /// The varied keys.
    pub axes: Vec<Axis>,
}

impl Sweep {
    /// How many cases the grid has.
    pub fn len(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product()
    }

    /// Whether the grid is empty (never: an axis has at least one value).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The overrides of case `i` (first axis slowest).
    pub fn case(&self, i: usize) -> Vec<Override> {
        let mut o = self.fixed.clone();
        let mut rest = i;
        let mut picks = vec![0; self.axes.len()];
        for (slot, axis) in picks.iter_mut().zip(&self.axes).rev() {
            *slot = rest % axis.values.len();
            rest /= axis.values.len();
        }
        for (axis, &k) in self.axes.iter().zip(&picks) {
            o.push(Override::new(axis.key.clone(), axis.values[k].clone()));
        }
        o
    }

    /// The case indices of a shard (all of them without one).
    pub fn indices(&self, shard: Option<Shard>) -> Vec<usize> {
        let all = 0..self.len();
        match shard {
            None => all.collect(),
            Some(s) => all.filter(|i| i % s.count == s.index).collect(),
        }
    }

    /// Checks every case loads, before any runs: a bad value is refused with its key.
    pub fn check(&self) -> Result<(), ScenarioError> {
        // Every value of every axis once, with the others at their first value.
        for (a, axis) in self.axes.iter().enumerate() {
            let stride: usize = self.axes[a + 1..].iter().map(|x| x.values.len()).product();
            for k in 0..axis.values.len() {
                self.source.scenario(&self.case(k * stride))?;
            }
        }
        self.source.scenario(&self.fixed).map(|_| ())
    }

    /// Runs case `i`.
    pub fn run_case(&self, i: usize) -> Result<CaseResult, Error> {
        let overrides = self.case(i);
        let scenario = self.source.scenario(&overrides)?;
        let run = simulate(&scenario)?;
        let params = overrides[self.fixed.len()..]
            .iter()
            .map(|o| {
                let v = serde_json::to_value(&o.value).unwrap_or(serde_json::Value::Null);
                (o.key.clone(), v)
            })
            .collect();
        Ok(CaseResult {
            index: i,
            params,
            figures: run.figures,
            saturation: run.saturation.name().to_string(),
        })
    }

    /// Runs `indices` on `threads` threads (0: one per core), calling `progress` after each
    /// case. The result is in the order of `indices` whatever the thread count.
    pub fn run(
        &self,
        indices: &[usize],
        threads: usize,
        progress: &(dyn Fn() + Sync),
    ) -> Result<SweepResult, Error> {
        use rayon::prelude::*;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| Error::Config(format!("thread pool: {e}")))?;
        let cases = pool.install(|| {
            indices
                .par_iter()
                .map(|&i| {
                    let r = self.run_case(i);
                    progress();
                    r
                })
                .collect::<Result<Vec<_>, _>>()
        })?;
        Ok(SweepResult { cases })
    }
}

/// Joins the JSON of a sweep's shards into the result of one run: cases sorted by index; a case
/// in two parts, or a gap in the indices, is an error.
pub fn merge(parts: &[SweepResult]) -> Result<SweepResult, Error> {
    let mut cases: Vec<CaseResult> = parts.iter().flat_map(|p| p.cases.clone()).collect();
    cases.sort_by_key(|c| c.index);
    for (expect, c) in cases.iter().enumerate() {
        if c.index < expect {
            return Err(Error::Config(format!(
                "case {} is in more than one part",
                c.index
            )));
        }
        if c.index > expect {
            return Err(Error::Config(format!(
                "case {expect} is in no part (a shard is missing?)"
            )));
        }
    }
    Ok(SweepResult { cases })
}

/// The result as CSV: index, the varied keys, then the figures (SI units; peaks per axis).
pub fn to_csv(result: &SweepResult) -> String {
    let keys: Vec<String> = result
        .cases
        .first()
        .map(|c| c.params.keys().cloned().collect())
        .unwrap_or_default();
    let mut out = String::from("index,");
    for k in &keys {
        out.push_str(k);
        out.push(',');
    }
    out.push_str(
        "saturation,stable,diverged_at_s,diverging_from_s,pos_rms_m,pos_max_m,overshoot_m,\
         tau_peak_roll_nm,tau_peak_pitch_nm,tau_peak_yaw_nm,tau_energy,thrust_peak_n,tilt_max_deg,rotor_max_rad_s\n",
    );
    let opt = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_default();
    for c in &result.cases {
        let f = &c.figures;
        out.push_str(&format!("{},", c.index));
        for k in &keys {
            let v = c.params.get(k).map(|v| match v {
                serde_json::Value::String(s) => s.clone(),
                other => other.to_string(),
            });
            out.push_str(&v.unwrap_or_default().replace(',', ";"));
            out.push(',');
        }
        out.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            c.saturation,
            f.stable,
            opt(f.diverged_at_s),
            opt(f.diverging_from_s),
            f.pos_rms_m,
            f.pos_max_m,
            opt(f.overshoot_m),
            f.tau_peak_nm[0],
            f.tau_peak_nm[1],
            f.tau_peak_nm[2],
            f.tau_energy,
            f.thrust_peak_n,
            f.tilt_max_deg,
            f.rotor_max_rad_s
        ));
    }
    out
}

/// The result as an aligned table for people.
pub fn table(result: &SweepResult) -> String {
    let keys: Vec<String> = result
        .cases
        .first()
        .map(|c| c.params.keys().cloned().collect())
        .unwrap_or_default();
    let mut out = String::new();
    for k in &keys {
        out.push_str(&format!("{k:>22} "));
    }
    out.push_str(&format!(
        "{:>10} {:>10} {:>10} {:>12} {:>10} {:>9}\n",
        "stable", "rms [m]", "max [m]", "tau pk [Nm]", "tau^2 dt", "tilt [°]"
    ));
    for c in &result.cases {
        for k in &keys {
            let v = c.params.get(k).map(|v| v.to_string()).unwrap_or_default();
            out.push_str(&format!("{:>22} ", v.trim_matches('"')));
        }
        let f = &c.figures;
        let stable = match f.diverged_at_s {
            None => "yes".to_string(),
            Some(t) => format!("no@{t:.1}s"),
        };
        let peak = f.tau_peak_nm.iter().cloned().fold(0.0, f64::max);
        out.push_str(&format!(
            "{:>10} {:>10.4} {:>10.4} {:>12.3e} {:>10.3e} {:>9.2}\n",
            stable, f.pos_rms_m, f.pos_max_m, peak, f.tau_energy, f.tilt_max_deg
        ));
    }
    out
}

/// The varied keys of a (merged) result, slowest first: the fewer times a key's value changes
/// from one case to the next, the slower it varies in the grid (what a merge of shards, which
/// does not carry the axes, plots by).
pub fn grid_order(result: &SweepResult) -> Vec<String> {
    let mut keys: Vec<String> = result
        .cases
        .first()
        .map(|c| c.params.keys().cloned().collect())
        .unwrap_or_default();
    let changes = |k: &String| {
        result
            .cases
            .windows(2)
            .filter(|w| w[0].params.get(k) != w[1].params.get(k))
            .count()
    };
    keys.sort_by_key(changes);
    keys
}

/// The distinct values of `key` over the cases, in first-seen order, as text (strings without
/// their quotes): one axis of a heat map.
pub fn distinct_values(result: &SweepResult, key: &str) -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    for c in &result.cases {
        let value = c.params.get(key).cloned().unwrap_or_default();
        let s = value.to_string().trim_matches('"').to_string();
        if !v.contains(&s) {
            v.push(s);
        }
    }
    v
}

/// The heat map of a two-key grid, `slow` the slower key (first in grid order, on y): its
/// axes `(x values, y values)`, or `None` when the cases are not the full grid (a shard).
pub fn heatmap_axes(
    result: &SweepResult,
    slow: &str,
    fast: &str,
) -> Option<(Vec<String>, Vec<String>)> {
    let (ys, xs) = (distinct_values(result, slow), distinct_values(result, fast));
    (xs.len() * ys.len() == result.cases.len()).then_some((xs, ys))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(axes: &[&str]) -> Sweep {
        Sweep {
            source: Source::paper(),
            fixed: vec![Override::new("duration", 8.0)],
            axes: axes.iter().map(|a| a.parse().unwrap()).collect(),
        }
    }

    #[test]
    fn axes_parse_lists_and_ranges() {
        let a: Axis = "controller.k3=1:4:0.5".parse().unwrap();
        assert_eq!(
            a.numbers().unwrap(),
            vec![1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]
        );
        let a: Axis = "controller.f=0.1:0.3:0.1".parse().unwrap();
        assert_eq!(a.numbers().unwrap(), vec![0.1, 0.2, 0.3]);
        let a: Axis = "disturbance.mass_error=-0.3:0.3:0.1".parse().unwrap();
        assert_eq!(
            a.numbers().unwrap()[3].to_bits(),
            0.0f64.to_bits(),
            "exactly +0"
        );
        let a: Axis = "x=1e-3:3e-3:1e-3".parse().unwrap();
        assert_eq!(a.numbers().unwrap(), vec![0.001, 0.002, 0.003]);
        let a: Axis = "controller.law=td,timescale".parse().unwrap();
        assert_eq!(
            a.values,
            vec![toml::Value::from("td"), toml::Value::from("timescale")]
        );
        assert!(a.numbers().is_none());
        assert!("controller.f".parse::<Axis>().is_err());
        assert!("controller.f=1:2:0".parse::<Axis>().is_err());
        assert!("controller.f=1:2:1e-9".parse::<Axis>().is_err());
        assert_eq!(
            "3/4".parse::<Shard>().unwrap(),
            Shard { index: 3, count: 4 }
        );
        assert!("4/4".parse::<Shard>().is_err());
    }

    #[test]
    fn the_grid_varies_the_first_axis_slowest() {
        let s = sweep(&["controller.f=1,2", "controller.k3=1,2,3"]);
        assert_eq!(s.len(), 6);
        let at = |i: usize| {
            let o = s.case(i);
            (o[1].value.to_string(), o[2].value.to_string())
        };
        assert_eq!(at(0), ("1".into(), "1".into()));
        assert_eq!(at(2), ("1".into(), "3".into()));
        assert_eq!(at(3), ("2".into(), "1".into()));
        assert_eq!(s.indices(Some(Shard { index: 1, count: 4 })), vec![1, 5]);
    }

    /// A result of the grid `slow` x `fast` (first key slowest), figures left empty.
    fn grid(slow: &[f64], fast: &[&str]) -> SweepResult {
        let figures = Figures::compute(
            "c",
            &[],
            0.01,
            None,
            &crate::trajectory::Rectangle { altitude: 0.0 },
        );
        let mut cases = Vec::new();
        for a in slow {
            for b in fast {
                let params = BTreeMap::from([
                    ("trajectory.kind".to_string(), serde_json::json!(b)),
                    ("controller.f".to_string(), serde_json::json!(a)),
                ]);
                cases.push(CaseResult {
                    index: cases.len(),
                    params,
                    figures: figures.clone(),
                    saturation: "guarded".into(),
                });
            }
        }
        SweepResult { cases }
    }

    #[test]
    fn a_merged_grid_is_ordered_slowest_key_first_and_gives_its_heat_map_axes() {
        let r = grid(&[3.0, 10.0], &["circle", "hover", "rectangle"]);
        // Alphabetical order would put controller.f first anyway: check a grid where it is not.
        assert_eq!(grid_order(&r), ["controller.f", "trajectory.kind"]);
        let swapped = SweepResult {
            cases: {
                let mut c = r.cases.clone();
                c.sort_by_key(|c| c.params["trajectory.kind"].to_string());
                c
            },
        };
        assert_eq!(grid_order(&swapped), ["trajectory.kind", "controller.f"]);
        let (xs, ys) = heatmap_axes(&r, "controller.f", "trajectory.kind").unwrap();
        assert_eq!(ys, ["3.0", "10.0"]);
        assert_eq!(
            xs,
            ["circle", "hover", "rectangle"],
            "strings lose their quotes"
        );
        let shard = SweepResult {
            cases: r.cases[..4].to_vec(),
        };
        assert!(heatmap_axes(&shard, "controller.f", "trajectory.kind").is_none());
        assert!(grid_order(&SweepResult { cases: vec![] }).is_empty());
    }

    #[test]
    fn a_bad_value_is_refused_before_anything_runs() {
        let s = sweep(&["controller.f=10,0.5"]);
        let e = s.check().unwrap_err();
        assert_eq!(e.key, "controller.f");
        assert!(e.via.is_some(), "{e}");
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count_and_shards_merge_to_one_run() {
        let s = sweep(&["controller.f=3,10,30", "controller.k3=1,2"]);
        let all = s.indices(None);
        let one = s.run(&all, 1, &|| {}).unwrap();
        let four = s.run(&all, 4, &|| {}).unwrap();
        assert_eq!(one, four);
        assert_eq!(one.cases.len(), 6);
        assert_eq!(one.cases[4].params["controller.f"], serde_json::json!(30));
        let parts: Vec<SweepResult> = (0..3)
            .map(|k| {
                s.run(&s.indices(Some(Shard { index: k, count: 3 })), 2, &|| {})
                    .unwrap()
            })
            .collect();
        let text: Vec<String> = parts
            .iter()
            .map(|p| serde_json::to_string(p).unwrap())
            .collect();
        let back: Vec<SweepResult> = text
            .iter()
            .map(|t| serde_json::from_str(t).unwrap())
            .collect();
        assert_eq!(merge(&back).unwrap(), one);
        assert!(merge(&back[..2]).is_err(), "a missing shard is an error");
        assert!(
            merge(&[one.clone(), one.clone()]).is_err(),
            "a duplicated case is an error"
        );
        let csv = to_csv(&one);
        assert_eq!(csv.lines().count(), 7);
        assert!(csv.starts_with("index,controller.f,controller.k3,saturation,stable,"));
    }
}
