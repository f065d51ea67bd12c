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
//! airframe = "../plant/airframes/zuo-table1.toml"   # or an inline [airframe] table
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

//!
//! | file | concern |
//! |---|---|
//! | `mod.rs` | [`Source`] (text, file, base folder) -> [`Scenario`]; [`ScenarioError`] |
//! | `keys.rs` | the file as written and its resolution: airframe source, controller, lengths |
//! | `disturbances.rs` | `[disturbance]`: what acts on the plant, and the model's errors |
//! | `overrides.rs` | [`Override`]: `--set KEY=VALUE` and setting it in the table |
//! | `spans.rs` | where each key is in the text, for the line of an error |

mod disturbances;
mod failures;
mod keys;
mod overrides;
mod spans;

pub use failures::ScheduledFailure;
pub use overrides::{parse_value, Override};

use crate::controller::ControllerConfig;
use crate::trajectory::{Trajectory, TrajectorySpec};
use keys::Keys;
use overrides::set;
use protocol::Airframe;
use serde::Deserialize;

use spans::{key_at, locate};
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The paper's Section 5 as a scenario file (`scenarios/paper-section5.toml`).
pub const PAPER_SECTION5: &str = include_str!("../../../scenarios/paper-section5.toml");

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
    /// `[[failure]]`: failures to inject, by time into the trajectory (`fly` only: they need a
    /// vehicle).
    pub failures: Vec<ScheduledFailure>,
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
            .field("failures", &self.failures)
            .finish()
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

#[cfg(test)]
mod tests;
