//! The file as written ([`Keys`]) and its resolution into a checked [`Scenario`]: airframe
//! source, controller keys, run lengths.

use super::disturbances::DisturbanceKeys;
use super::Scenario;
use crate::controller::{ControllerConfig, Law, Saturation};
use crate::trajectory::TrajectorySpec;
use protocol::Airframe;
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::Deserialize;
use std::fmt;
use std::path::{Path, PathBuf};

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
                f.write_str("an embedded airframe's name, an airframe file name or an inline airframe table")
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
    law: Option<Law>,
    k1: Option<Gain>,
    k2: Option<Gain>,
    k3: Option<Gain>,
    k4: Option<Gain>,
    f: Option<f64>,
    h: Option<f64>,
    saturation: Option<Saturation>,
}

/// The file as written.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Keys {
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
    #[serde(default)]
    failure: Vec<super::failures::FailureKey>,
}

/// A key that cannot be used, before it is placed in the file.
pub(super) type Invalid = (String, String);

pub(super) fn check(ok: bool, key: &str, reason: impl FnOnce() -> String) -> Result<(), Invalid> {
    if ok {
        Ok(())
    } else {
        Err((key.to_string(), reason()))
    }
}

impl Keys {
    pub(super) fn resolve(self, base: &Path, default_name: &str) -> Result<Scenario, Invalid> {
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
        let mut failures = self
            .failure
            .iter()
            .enumerate()
            .map(|(i, f)| f.resolve(i, duration))
            .collect::<Result<Vec<_>, _>>()?;
        failures.sort_by(|a, b| a.at.total_cmp(&b.at));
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
            failures,
        })
    }
}

/// `value`, if given, must be finite and in `[lo, hi]` (in `unit`).
pub(super) fn ranged(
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
    /// The airframe: Table 1, inline, embedded by name, or read from a file relative to `base`.
    fn load(self, base: &Path) -> Result<Airframe, Invalid> {
        Ok(match self {
            AirframeSource::Table1 => Airframe::table1(),
            AirframeSource::Inline(a) => *a,
            AirframeSource::File(p) => match p.to_str().and_then(Airframe::named) {
                Some(named) => named,
                None => Airframe::load(&base.join(&p)).map_err(|e| {
                    let mut why = e.to_string();
                    let mut source = std::error::Error::source(&e);
                    while let Some(s) = source {
                        why = format!("{why}: {s}");
                        source = s.source();
                    }
                    ("airframe".to_string(), why)
                })?,
            },
        })
    }
}

impl ControllerKeys {
    /// The controller: the law's defaults, then the keys given.
    fn config(self) -> Result<ControllerConfig, Invalid> {
        let mut controller = ControllerConfig::for_law(self.law.unwrap_or(Law::Td));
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
