//! Scenario files: one experiment in TOML (`scenarios/*.toml`), checked before anything runs.
//!
//! A scenario names the airframe (a file or inline), the controller (law, gains, `f`, `h`,
//! saturation), the trajectory, the disturbances, the duration, the physics rate and the seed.
//! Every key is optional; what is missing is the paper's Section 5 (Table 1 airframe, law (22)
//! with the TD, `K1 = K3 = 2`, `K2 = K4 = 1`, `f = 10`, `h = 0.01 s`, the rectangle, no
//! disturbance, 60 s, 1 kHz, seed 0), except `controller.saturation`, `guarded` unless given.
//!
//! ```toml
//! name = "windy-rectangle"
//! duration = 60.0            # s
//! physics_hz = 1000.0        # Hz, a whole multiple of 1 / controller.h
//! seed = 1
//! airframe = "../protocol/airframes/zuo-table1.toml"   # or an inline [airframe] table
//!
//! [controller]
//! law = "td"                 # td (law 22 + TD) | timescale (law 20, algorithm A)
//! k1 = 2.0                   # 1/s: one value or [x, y, z]
//! k3 = [2.0, 2.0, 2.0]
//! f = 10.0
//! saturation = "paper"       # paper | guarded
//!
//! [trajectory]
//! kind = "rectangle"         # hover | rectangle | circle | figure-eight | waypoints | csv
//!
//! [disturbance]
//! wind = [3.0, 0.0, 0.0]     # m/s ENU, steady (acts through drag)
//! drag = 0.1                 # N s/m
//! ```
//!
//! Unknown keys, wrong types and out-of-range values are refused naming the file, the line and
//! the key ([`ScenarioError`]). Keys can be overridden from the command line ([`Override`],
//! `--set controller.f=3`); an override that breaks the scenario is named instead of a line.

use crate::controller::{ControllerConfig, ControllerKind, Saturation};
use crate::trajectory::{Trajectory, TrajectorySpec};
use protocol::{Airframe, SensorNoise};
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The paper's Section 5 as a scenario file (`scenarios/paper-section5.toml`).
pub const PAPER_SECTION5: &str = include_str!("../../scenarios/paper-section5.toml");

/// A scenario file that cannot be used: where, which key, why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}{}: {key}: {reason}{}", line.map(|l| format!(":{l}")).unwrap_or_default(), via.as_deref().map(|v| format!(" (set by {v})")).unwrap_or_default())]
pub struct ScenarioError {
    /// The file (or `<builtin>`).
    pub file: String,
    /// 1-based line of the key, where the file has it.
    pub line: Option<usize>,
    /// The key, dotted (`controller.f`), or `(file)` for a syntax error.
    pub key: String,
    /// Why.
    pub reason: String,
    /// The command-line override that set the key, if one did.
    pub via: Option<String>,
}

/// A key set from the command line: `KEY=VALUE`, the value in TOML syntax (a bare word is a
/// string: `controller.law=timescale`).
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// Dotted key, e.g. `controller.f`.
    pub key: String,
    /// The value.
    pub value: toml::Value,
}

impl Override {
    /// An override of `key` with `value`.
    pub fn new(key: impl Into<String>, value: impl Into<toml::Value>) -> Self {
        Self {
            key: key.into(),
            value: value.into(),
        }
    }

    /// The value as a TOML literal (`3`, `"td"`, `[1, 2, 3]`).
    pub fn value_text(&self) -> String {
        self.value.to_string()
    }
}

impl std::str::FromStr for Override {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (key, raw) = s
            .split_once('=')
            .ok_or_else(|| format!("expected KEY=VALUE, got {s:?}"))?;
        let key = key.trim();
        if key.is_empty() || key.split('.').any(|part| part.trim().is_empty()) {
            return Err(format!("bad key {key:?} in {s:?}"));
        }
        Ok(Self {
            key: key.to_string(),
            value: parse_value(raw.trim()),
        })
    }
}

impl fmt::Display for Override {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}={}", self.key, self.value)
    }
}

/// A TOML literal, or the text as a string if it is not one.
pub fn parse_value(raw: &str) -> toml::Value {
    toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()))
}

/// A gain diagonal: one value for all three axes, or `[x, y, z]`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Gain([f64; 3]);

impl<'de> Deserialize<'de> for Gain {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Gain;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number or an array of three numbers")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Gain, E> {
                Ok(Gain([v; 3]))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Gain, E> {
                Ok(Gain([v as f64; 3]))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Gain, E> {
                Ok(Gain([v as f64; 3]))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Gain, A::Error> {
                let mut g = [0.0; 3];
                for (i, slot) in g.iter_mut().enumerate() {
                    *slot = seq
                        .next_element()?
                        .ok_or_else(|| de::Error::invalid_length(i, &self))?;
                }
                if seq.next_element::<f64>()?.is_some() {
                    return Err(de::Error::invalid_length(4, &self));
                }
                Ok(Gain(g))
            }
        }
        d.deserialize_any(V)
    }
}

/// Where the plant's airframe comes from: a file (relative to the scenario) or inline.
#[derive(Debug, Clone, PartialEq, Default)]
enum AirframeSource {
    #[default]
    Table1,
    File(PathBuf),
    Inline(Box<Airframe>),
}

impl<'de> Deserialize<'de> for AirframeSource {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = AirframeSource;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an airframe file name or an inline airframe table")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<AirframeSource, E> {
                Ok(AirframeSource::File(PathBuf::from(v)))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<AirframeSource, A::Error> {
                let a = Airframe::deserialize(de::value::MapAccessDeserializer::new(map))?;
                Ok(AirframeSource::Inline(Box::new(a)))
            }
        }
        d.deserialize_any(V)
    }
}

/// `[controller]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct ControllerKeys {
    law: Option<ControllerKind>,
    k1: Option<Gain>,
    k2: Option<Gain>,
    k3: Option<Gain>,
    k4: Option<Gain>,
    f: Option<f64>,
    h: Option<f64>,
    saturation: Option<Saturation>,
}

/// `[disturbance]`: each key, when given, replaces the airframe's value.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct DisturbanceKeys {
    wind: Option<[f64; 3]>,
    gust_std: Option<f64>,
    gust_time_constant: Option<f64>,
    drag: Option<f64>,
    motor_time_constant: Option<f64>,
    mass_error: Option<f64>,
    inertia_error: Option<f64>,
    control_delay: Option<u32>,
    sensor_noise: Option<SensorNoise>,
}

/// The file as written.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Keys {
    name: Option<String>,
    duration: Option<f64>,
    physics_hz: Option<f64>,
    seed: Option<u64>,
    #[serde(default)]
    airframe: AirframeSource,
    #[serde(default)]
    controller: ControllerKeys,
    #[serde(default)]
    trajectory: TrajectorySpec,
    #[serde(default)]
    disturbance: DisturbanceKeys,
}

/// One experiment, checked and ready to run.
#[derive(Clone)]
pub struct Scenario {
    /// Its name (the file's `name`, or the file's stem).
    pub name: String,
    /// The plant's airframe, disturbances applied (wind, gusts, drag, motor lag, sensor noise).
    pub plant: Airframe,
    /// The airframe the controller believes in: the plant's with `mass_error` and
    /// `inertia_error` applied (`m_model = m (1 + mass_error)`).
    pub model: Airframe,
    /// The controller.
    pub controller: ControllerConfig,
    /// The trajectory as written.
    pub trajectory_spec: TrajectorySpec,
    /// The trajectory.
    pub trajectory: Arc<dyn Trajectory>,
    /// Simulated time, s.
    pub duration: f64,
    /// Plant integration rate, Hz.
    pub physics_hz: f64,
    /// Seed of the gusts and the sensor noise.
    pub seed: u64,
    /// Control periods between a measurement and the command computed from it reaching the
    /// rotors (0: the paper's zero-order hold of the current sample).
    pub control_delay: usize,
}

impl fmt::Debug for Scenario {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Scenario")
            .field("name", &self.name)
            .field("plant", &self.plant)
            .field("model", &self.model)
            .field("controller", &self.controller)
            .field("trajectory", &self.trajectory_spec)
            .field("duration", &self.duration)
            .field("physics_hz", &self.physics_hz)
            .field("seed", &self.seed)
            .field("control_delay", &self.control_delay)
            .finish()
    }
}

/// A key that cannot be used, before it is placed in the file.
type Invalid = (String, String);

fn check(ok: bool, key: &str, reason: impl FnOnce() -> String) -> Result<(), Invalid> {
    if ok {
        Ok(())
    } else {
        Err((key.to_string(), reason()))
    }
}

impl Keys {
    fn resolve(self, base: &Path, default_name: &str) -> Result<Scenario, Invalid> {
        let mut plant = self.airframe.load(base)?;
        let d = self.disturbance;
        d.apply_to(&mut plant)?;
        let model = d.model_of(&plant)?;
        let control_delay = d.control_delay.unwrap_or(0);
        check(control_delay <= 100, "disturbance.control_delay", || {
            format!("must be at most 100 control periods, got {control_delay}")
        })?;
        let controller = self.controller.config()?;
        let (duration, physics_hz) = run_lengths(self.duration, self.physics_hz, controller.h)?;
        let trajectory = self
            .trajectory
            .build(base)
            .map_err(|(key, why)| (format!("trajectory.{key}"), why))?;
        Ok(Scenario {
            name: self.name.unwrap_or_else(|| default_name.to_string()),
            plant,
            model,
            controller,
            trajectory_spec: self.trajectory,
            trajectory,
            duration,
            physics_hz,
            seed: self.seed.unwrap_or(0),
            control_delay: control_delay as usize,
        })
    }
}

/// `value`, if given, must be finite and in `[lo, hi]` (in `unit`).
fn ranged(
    value: Option<f64>,
    key: &str,
    lo: f64,
    hi: f64,
    unit: &str,
) -> Result<Option<f64>, Invalid> {
    if let Some(v) = value {
        check(v.is_finite() && (lo..=hi).contains(&v), key, || {
            format!("must be in [{lo}, {hi}]{unit}, got {v}")
        })?;
    }
    Ok(value)
}

/// The run's duration (s) and physics rate (Hz), checked against the control period `h`.
fn run_lengths(
    duration: Option<f64>,
    physics_hz: Option<f64>,
    h: f64,
) -> Result<(f64, f64), Invalid> {
    let duration = duration.unwrap_or(60.0);
    check(
        duration.is_finite() && duration > 0.0 && duration <= 3600.0,
        "duration",
        || format!("must be in (0, 3600] s, got {duration}"),
    )?;
    let physics_hz = physics_hz.unwrap_or(1000.0);
    let substeps = (h * physics_hz).round();
    check(
        physics_hz.is_finite()
            && (100.0..=100_000.0).contains(&physics_hz)
            && substeps >= 1.0
            && (substeps / h - physics_hz).abs() < 1e-6 * physics_hz,
        "physics_hz",
        || {
            format!(
                "must be in [100, 1e5] Hz and a whole multiple of the control rate {} Hz, got {physics_hz}",
                1.0 / h
            )
        },
    )?;
    Ok((duration, physics_hz))
}

impl AirframeSource {
    /// The airframe: Table 1, inline, or read from a file relative to `base`.
    fn load(self, base: &Path) -> Result<Airframe, Invalid> {
        Ok(match self {
            AirframeSource::Table1 => Airframe::table1(),
            AirframeSource::Inline(a) => *a,
            AirframeSource::File(p) => Airframe::load(&base.join(&p)).map_err(|e| {
                let mut why = e.to_string();
                let mut source = std::error::Error::source(&e);
                while let Some(s) = source {
                    why = format!("{why}: {s}");
                    source = s.source();
                }
                ("airframe".to_string(), why)
            })?,
        })
    }
}

impl DisturbanceKeys {
    /// Puts the plant's disturbances into `plant` and checks the result.
    fn apply_to(&self, plant: &mut Airframe) -> Result<(), Invalid> {
        if let Some(w) = self.wind {
            check(
                w.iter().all(|x| x.is_finite() && x.abs() <= 50.0),
                "disturbance.wind",
                || format!("each component must be within 50 m/s, got {w:?}"),
            )?;
            plant.wind = w;
        }
        let d = self;
        let set = |v: Option<f64>, slot: &mut f64| {
            if let Some(v) = v {
                *slot = v;
            }
        };
        set(
            ranged(d.gust_std, "disturbance.gust_std", 0.0, 20.0, " m/s")?,
            &mut plant.gust_std,
        );
        set(
            ranged(
                d.gust_time_constant,
                "disturbance.gust_time_constant",
                0.01,
                100.0,
                " s",
            )?,
            &mut plant.gust_time_constant,
        );
        set(
            ranged(d.drag, "disturbance.drag", 0.0, 100.0, " N s/m")?,
            &mut plant.linear_drag,
        );
        set(
            ranged(
                d.motor_time_constant,
                "disturbance.motor_time_constant",
                0.0,
                1.0,
                " s",
            )?,
            &mut plant.motor_time_constant,
        );
        if let Some(n) = d.sensor_noise {
            plant.sensor_noise = n;
        }
        plant.validate().map_err(|e| {
            let why = e.to_string();
            let field = why
                .trim_start_matches("airframe: ")
                .split_whitespace()
                .next()
                .unwrap_or("")
                .to_string();
            (format!("airframe.{field}"), why)
        })?;
        let moving_air = plant.wind.iter().any(|w| *w != 0.0) || plant.gust_std > 0.0;
        check(
            !moving_air || plant.linear_drag > 0.0,
            "disturbance.drag",
            || "wind and gusts act only through linear drag: give disturbance.drag > 0".into(),
        )
    }

    /// The airframe the controller believes in: the plant's with the mass and inertia errors.
    fn model_of(&self, plant: &Airframe) -> Result<Airframe, Invalid> {
        let fraction = " (a fraction)";
        let mass_error = ranged(
            self.mass_error,
            "disturbance.mass_error",
            -0.9,
            10.0,
            fraction,
        )?;
        let inertia_error = ranged(
            self.inertia_error,
            "disturbance.inertia_error",
            -0.9,
            10.0,
            fraction,
        )?;
        let mut model = plant.clone();
        model.mass *= 1.0 + mass_error.unwrap_or(0.0);
        model.inertia = model
            .inertia
            .map(|i| i * (1.0 + inertia_error.unwrap_or(0.0)));
        Ok(model)
    }
}

impl ControllerKeys {
    /// The controller: the law's defaults, then the keys given.
    fn config(self) -> Result<ControllerConfig, Invalid> {
        let mut controller = ControllerConfig::for_kind(self.law.unwrap_or(ControllerKind::Td));
        for (slot, gain) in [
            (&mut controller.k1, self.k1),
            (&mut controller.k2, self.k2),
            (&mut controller.k3, self.k3),
            (&mut controller.k4, self.k4),
        ] {
            if let Some(Gain(g)) = gain {
                *slot = g;
            }
        }
        controller.f = self.f.unwrap_or(controller.f);
        controller.h = self.h.unwrap_or(controller.h);
        controller.saturation = self.saturation.unwrap_or(Saturation::Guarded);
        controller.validate().map_err(|e| match e {
            crate::Error::Invalid { key, reason } => (format!("controller.{key}"), reason),
            other => ("controller".into(), other.to_string()),
        })?;
        Ok(controller)
    }
}

/// A scenario file's text, where it came from, and where its keys are.
#[derive(Debug, Clone)]
pub struct Source {
    /// The file name as given (for errors), or `<builtin>`.
    pub file: String,
    /// The folder relative paths in it start from.
    pub base: PathBuf,
    text: String,
    name: String,
}

impl Source {
    /// The paper's Section 5 (no file).
    pub fn paper() -> Self {
        Self::from_text(
            "<builtin: scenarios/paper-section5.toml>",
            PAPER_SECTION5,
            Path::new("."),
        )
    }

    /// Scenario text named `file`, relative paths from `base`.
    pub fn from_text(file: &str, text: &str, base: &Path) -> Self {
        let name = Path::new(file)
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("scenario")
            .to_string();
        Self {
            file: file.to_string(),
            base: base.to_path_buf(),
            text: text.to_string(),
            name,
        }
    }

    /// Reads a scenario file.
    pub fn read(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
            file: path.display().to_string(),
            line: None,
            key: "(file)".into(),
            reason: e.to_string(),
            via: None,
        })?;
        let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        Ok(Self::from_text(&path.display().to_string(), &text, &base))
    }

    fn error(
        &self,
        key: &str,
        span: Option<Range<usize>>,
        reason: String,
        via: Option<String>,
    ) -> ScenarioError {
        let key = if key.is_empty() { "(file)" } else { key };
        let line = span.or_else(|| locate(&self.text, key)).map(|s| {
            self.text[..s.start.min(self.text.len())]
                .matches('\n')
                .count()
                + 1
        });
        ScenarioError {
            file: self.file.clone(),
            line: if via.is_some() { None } else { line },
            key: key.to_string(),
            reason,
            via,
        }
    }

    /// The scenario with `overrides` applied. The file alone is checked first, so an error in it
    /// names its line; an error only the overrides cause names the override.
    pub fn scenario(&self, overrides: &[Override]) -> Result<Scenario, ScenarioError> {
        let keys: Keys = toml::from_str(&self.text).map_err(|e| {
            let span = e.span();
            let key = span
                .clone()
                .and_then(|s| key_at(&self.text, s.start))
                .unwrap_or_else(|| "(file)".into());
            self.error(&key, span, e.message().trim().to_string(), None)
        })?;
        let keys = if overrides.is_empty() {
            keys
        } else {
            // One override at a time, so a failure names the override that caused it.
            let mut table: toml::Table = toml::from_str(&self.text).expect("parsed above");
            let mut keys = None;
            for o in overrides {
                let named = |why: String| self.error(&o.key, None, why, Some(format!("--set {o}")));
                set(&mut table, &o.key, o.value.clone()).map_err(named)?;
                keys = Some(
                    Keys::deserialize(toml::Value::Table(table.clone()))
                        .map_err(|e| named(e.message().trim().to_string()))?,
                );
            }
            keys.expect("at least one override")
        };
        keys.resolve(&self.base, &self.name).map_err(|(key, why)| {
            let via = overrides
                .iter()
                .find(|o| {
                    key == o.key
                        || key.starts_with(&format!("{}.", o.key))
                        || o.key.starts_with(&format!("{key}."))
                })
                .map(|o| format!("--set {o}"));
            self.error(&key, None, why, via)
        })
    }
}

/// Sets the dotted `key` in `table`, creating tables on the way.
fn set(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().expect("split gives one part");
    let mut t = table;
    for p in parts {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| format!("`{p}` is not a table, so `{key}` cannot be set"))?;
    }
    t.insert(last.to_string(), value);
    Ok(())
}

/// Every key of the document with the span of its key and of its value, dotted.
fn spans(text: &str) -> Vec<(String, Range<usize>, Range<usize>)> {
    fn walk(
        prefix: &str,
        table: &dyn toml_edit::TableLike,
        out: &mut Vec<(String, Range<usize>, Range<usize>)>,
    ) {
        for (k, item) in table.iter() {
            // An empty key (`'' = 1`) is legal TOML: name it so a person can see it.
            let name = if k.is_empty() { "\"\"" } else { k };
            let dotted = if prefix.is_empty() {
                name.to_string()
            } else {
                format!("{prefix}.{name}")
            };
            let key_span = table
                .get_key_value(k)
                .and_then(|(key, _)| key.span())
                .unwrap_or(0..0);
            let value_span = item.span().unwrap_or(0..0);
            out.push((dotted.clone(), key_span, value_span));
            if let Some(t) = item.as_table_like() {
                walk(&dotted, t, out);
            }
        }
    }
    let mut out = Vec::new();
    if let Ok(doc) = text.parse::<toml_edit::ImDocument<String>>() {
        walk("", doc.as_table(), &mut out);
    }
    out
}

/// The span of a dotted key in the text (its value, else the key).
fn locate(text: &str, key: &str) -> Option<Range<usize>> {
    spans(text)
        .into_iter()
        .find(|(k, _, _)| k == key)
        .map(|(_, ks, vs)| if vs.is_empty() { ks } else { vs })
        .filter(|s| !s.is_empty())
}

/// The deepest key whose key or value covers byte `at`.
fn key_at(text: &str, at: usize) -> Option<String> {
    spans(text)
        .into_iter()
        .filter(|(_, ks, vs)| ks.contains(&at) || vs.contains(&at) || ks.start == at)
        .max_by_key(|(k, _, _)| k.matches('.').count())
        .map(|(k, _, _)| k)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str) -> Result<Scenario, ScenarioError> {
        Source::from_text("test.toml", text, Path::new(".")).scenario(&[])
    }

    #[test]
    fn the_builtin_is_the_papers_section5() {
        let s = Source::paper().scenario(&[]).unwrap();
        assert_eq!(s.name, "paper-section5");
        assert_eq!(s.plant, Airframe::table1());
        assert_eq!(s.model, Airframe::table1());
        assert_eq!(
            s.controller,
            ControllerConfig {
                saturation: Saturation::Paper,
                ..ControllerConfig::proposed()
            }
        );
        assert_eq!(s.trajectory.name(), "rectangle");
        assert_eq!(
            (s.duration, s.physics_hz, s.seed, s.control_delay),
            (60.0, 1000.0, 0, 0)
        );
    }

    #[test]
    fn an_empty_file_is_the_paper_with_guards() {
        let s = load("").unwrap();
        assert_eq!(s.controller, ControllerConfig::proposed());
        assert_eq!(s.name, "test");
    }

    #[test]
    fn keys_set_the_experiment() {
        let s = load(
            r#"
            name = "x"
            duration = 20
            seed = 9
            [controller]
            law = "timescale"
            k3 = [4, 5, 6]
            f = 30
            saturation = "paper"
            [trajectory]
            kind = "circle"
            radius = 3.0
            period = 10.0
            [disturbance]
            wind = [2.0, 0.0, 0.0]
            drag = 0.2
            mass_error = 0.1
            control_delay = 2
            [disturbance.sensor_noise]
            position = 0.01
            "#,
        )
        .unwrap();
        assert_eq!(s.controller.kind, ControllerKind::Timescale);
        assert_eq!(s.controller.k3, [4.0, 5.0, 6.0]);
        assert_eq!(s.controller.k4, [100.0; 3], "algorithm A's default");
        assert_eq!(s.controller.f, 30.0);
        assert_eq!(s.plant.wind, [2.0, 0.0, 0.0]);
        assert_eq!(s.plant.linear_drag, 0.2);
        assert!((s.model.mass - 1.1 * s.plant.mass).abs() < 1e-15);
        assert_eq!(s.plant.sensor_noise.position, 0.01);
        assert_eq!(s.control_delay, 2);
        assert_eq!((s.duration, s.seed), (20.0, 9));
    }

    #[test]
    fn inline_airframe_and_airframe_file() {
        let inline = format!(
            "[airframe]\n{}",
            protocol::airframe::TABLE1_TOML
                .replace("mass = 0.468", "mass = 0.5")
                .replace("[sensor_noise]", "[airframe.sensor_noise]")
        );
        assert_eq!(load(&inline).unwrap().plant.mass, 0.5);
        let here = Path::new(env!("CARGO_MANIFEST_DIR"));
        let s = Source::from_text(
            "s.toml",
            "airframe = \"../protocol/airframes/zuo-table1.toml\"",
            here,
        )
        .scenario(&[])
        .unwrap();
        assert_eq!(s.plant, Airframe::table1());
        let e = load("airframe = \"/no/such.toml\"").unwrap_err();
        assert_eq!((e.key.as_str(), e.line), ("airframe", Some(1)), "{e}");
    }

    #[test]
    fn bad_files_are_refused_with_file_line_and_key() {
        let cases: [(&str, &str, usize); 9] = [
            ("duration = 60\nbogus = 1\n", "bogus", 2),
            ("[controller]\nf = \"ten\"\n", "controller.f", 2),
            ("[controller]\nk3 = [1, 2]\n", "controller.k3", 2),
            ("\n[controller]\nlaw = \"pid\"\n", "controller.law", 3),
            ("[controller]\n\nf = 0.5\n", "controller.f", 3),
            ("[controller]\nk2 = -1\n", "controller.k2", 2),
            ("physics_hz = 1050\n", "physics_hz", 1),
            (
                "[trajectory]\nkind = \"circle\"\nradius = -2\nperiod = 10\n",
                "trajectory.radius",
                3,
            ),
            ("[disturbance]\nwind = [3, 0, 0]\n", "disturbance.drag", 1),
        ];
        for (text, key, line) in cases {
            let e = load(text).unwrap_err();
            assert_eq!(e.key, key, "{text:?}: {e}");
            assert_eq!(e.file, "test.toml");
            if key != "disturbance.drag" {
                assert_eq!(e.line, Some(line), "{text:?}: {e}");
            }
            assert!(e.to_string().starts_with("test.toml:"), "{e}");
        }
        let e = load("[trajectory]\nkind = \"circle\"\nradius = 1\nperiod = 2\nradiuss = 3\n")
            .unwrap_err();
        assert!(
            e.reason.contains("radiuss") && e.key.starts_with("trajectory"),
            "{e}"
        );
        let e = load("duration = [").unwrap_err();
        assert!(e.line == Some(1), "{e}");
        // Found by fuzzing (config_toml): an empty key was reported with an empty name.
        let e = load("'' = \"hover\"\nduration = 30.0\n").unwrap_err();
        assert_eq!(e.key, "\"\"", "{e}");
        assert_eq!(e.line, Some(1));
    }

    #[test]
    fn overrides_replace_keys_and_are_named_when_they_break_it() {
        let src = Source::paper();
        let o: Override = "controller.f=3".parse().unwrap();
        let s = src.scenario(&[o]).unwrap();
        assert_eq!(s.controller.f, 3.0);
        let s = src
            .scenario(&[
                "controller.law=timescale".parse().unwrap(),
                "controller.k3=4".parse().unwrap(),
            ])
            .unwrap();
        assert_eq!(s.controller.kind, ControllerKind::Timescale);
        assert_eq!(s.controller.k3, [4.0; 3]);
        let e = src
            .scenario(&["controller.f=0.1".parse().unwrap()])
            .unwrap_err();
        assert_eq!(e.key, "controller.f");
        assert_eq!(e.via.as_deref(), Some("--set controller.f=0.1"), "{e}");
        let e = src
            .scenario(&["controller.ff=3".parse().unwrap()])
            .unwrap_err();
        assert!(e.reason.contains("ff") && e.via.is_some(), "{e}");
        assert!("nothing".parse::<Override>().is_err());
        assert!("a..b=1".parse::<Override>().is_err());
    }
}
