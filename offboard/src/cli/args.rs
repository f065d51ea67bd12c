//! Flags several subcommands share: the scenario file with `--set` keys, and the controller's
//! gains as scenario overrides.

use anyhow::{bail, Result};
use clap::Args;
use offboard::controller::{Law, Saturation};
use offboard::scenario::{Override, Source};
use std::path::PathBuf;

/// The scenario and the keys the command line changes in it.
#[derive(Args, Debug, Clone, Default)]
pub struct ScenarioArgs {
    /// Scenario TOML (see scenarios/); its keys are overridden by the flags below.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Set any scenario key: --set controller.f=3 --set trajectory.radius=4 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<Override>,
}

impl ScenarioArgs {
    /// The scenario file, or `default` without one.
    pub fn source(&self, default: Source) -> Result<Source> {
        Ok(match &self.scenario {
            Some(p) => Source::read(p)?,
            None => default,
        })
    }
}

/// The controller's flags.
#[derive(Args, Debug, Clone)]
pub struct Gains {
    /// Attitude law: td (law 22 with the TD; the default) or timescale (algorithm A, law 20).
    #[arg(long, value_enum, alias = "controller")]
    pub law: Option<Law>,
    /// K1 diagonal: one value or three comma-separated (default 2).
    #[arg(long, value_parser = parse_gain)]
    pub k1: Option<[f64; 3]>,
    /// K2 diagonal (default 1).
    #[arg(long, value_parser = parse_gain)]
    pub k2: Option<[f64; 3]>,
    /// K3 diagonal (default 2 for td, 20 for timescale).
    #[arg(long, value_parser = parse_gain)]
    pub k3: Option<[f64; 3]>,
    /// K4 diagonal (default 1 for td, 100 for timescale).
    #[arg(long, value_parser = parse_gain)]
    pub k4: Option<[f64; 3]>,
    /// TD filtering factor f (default 10).
    #[arg(long)]
    pub f: Option<f64>,
    /// Control rate, Hz (default 100: h = 0.01 s).
    #[arg(long)]
    pub rate: Option<f64>,
    /// paper: the formulas as written (no floor on U3 + g or T, no rotor limit); guarded:
    /// U3 + g >= 0.1 g, T >= 0, w <= w_max.
    #[arg(long, value_enum)]
    pub saturation: Option<Saturation>,
}

impl Gains {
    /// The flags given, as scenario overrides (`controller.*`).
    pub fn overrides(&self) -> Result<Vec<Override>> {
        let mut o = Vec::new();
        if let Some(law) = self.law {
            o.push(Override::new("controller.law", law.name()));
        }
        for (key, gain) in [
            ("k1", self.k1),
            ("k2", self.k2),
            ("k3", self.k3),
            ("k4", self.k4),
        ] {
            if let Some(g) = gain {
                let v = toml::Value::Array(g.iter().map(|x| toml::Value::Float(*x)).collect());
                o.push(Override::new(format!("controller.{key}"), v));
            }
        }
        if let Some(f) = self.f {
            o.push(Override::new("controller.f", f));
        }
        if let Some(rate) = self.rate {
            if !(rate.is_finite() && (10.0..=1000.0).contains(&rate)) {
                bail!("--rate must be in [10, 1000] Hz, got {rate}");
            }
            o.push(Override::new("controller.h", 1.0 / rate));
        }
        if let Some(sat) = self.saturation {
            o.push(Override::new("controller.saturation", sat.name()));
        }
        Ok(o)
    }
}

/// A diagonal gain: one value for all three axes, or three.
fn parse_gain(s: &str) -> Result<[f64; 3], String> {
    match protocol::cli::parse_numbers(s, &[1, 3])?.as_slice() {
        [k] => Ok([*k; 3]),
        [a, b, c] => Ok([*a, *b, *c]),
        _ => Err("give one value or three comma-separated values".into()),
    }
}
