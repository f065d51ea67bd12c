//! `offboard reproduce`: the paper's Section 5 (its three cases, or those `--case` names) or one
//! scenario file, in one process on the plant crate's body; the table or JSON, Fig. 3 and CSV.

use super::args::{Gains, ScenarioArgs};
use anyhow::{bail, Context, Result};
use clap::Args;
use offboard::reproduce::{paper_cases_named, simulate, PAPER_CASES};
use offboard::scenario::{Override, Scenario, Source};
use offboard::{plot, report};
use std::path::PathBuf;
use std::process::ExitCode;

/// `offboard reproduce`'s arguments.
#[derive(Args, Debug)]
pub struct ReproduceArgs {
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Without --scenario: the paper's cases to run (default: all three).
    #[arg(long = "case", value_parser = PAPER_CASES)]
    cases: Vec<String>,
    #[command(flatten)]
    gains: Gains,
    /// Simulated time, s (the paper: 60; longer flies the final 20 m step back to the origin).
    #[arg(long)]
    duration: Option<f64>,
    /// Plant integration rate, Hz (a whole multiple of the control rate).
    #[arg(long)]
    physics_hz: Option<f64>,
    /// Airframe: an embedded one by name (`zuo-table1`, the default; `px4-sih-quadx`,
    /// `px4-none-iris`) or a TOML file.
    #[arg(long)]
    airframe: Option<String>,
    /// Print exactly one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// Directory for Fig. 3 plots (PNG, SVG) and CSV time series.
    #[arg(long, default_value = "target/reproduce")]
    plots: PathBuf,
    /// Do not write plots or CSV.
    #[arg(long)]
    no_plots: bool,
}

/// One case of `reproduce --json`: the figures and the saturation mode.
#[derive(serde::Serialize)]
struct CaseLine {
    #[serde(flatten)]
    figures: report::Figures,
    saturation: &'static str,
}

/// Runs the cases in turn and prints them.
pub fn run(args: ReproduceArgs) -> Result<ExitCode> {
    let mut lines = Vec::new();
    for case in &scenarios(&args)? {
        let run = simulate(case)?;
        if let Some((t, why)) = run.divergence {
            let from = run
                .figures
                .diverging_from_s
                .map(|f| format!(", position error > 10 m from t = {f:.2} s"))
                .unwrap_or_default();
            eprintln!("{}: diverged at t = {t:.2} s ({why}){from}", case.name);
        }
        if !args.no_plots {
            let title = format!("{} — {}", case.name, case.controller.describe());
            let (png, svg) = plot::fig3(&args.plots, &case.name, &title, &run.samples)?;
            let csv = args.plots.join(format!("{}.csv", case.name));
            report::write_csv(&csv, &run.samples).with_context(|| csv.display().to_string())?;
            eprintln!(
                "{}: wrote {}, {}, {}",
                case.name,
                png.display(),
                svg.display(),
                csv.display()
            );
        }
        lines.push(CaseLine {
            figures: run.figures,
            saturation: run.saturation.name(),
        });
    }
    if args.json {
        let all = serde_json::json!({ "cases": lines });
        println!("{}", report::to_json(&all)?);
    } else {
        let figures: Vec<_> = lines.iter().map(|l| l.figures.clone()).collect();
        print!("{}", report::table(&figures));
        let modes: Vec<_> = lines
            .iter()
            .map(|l| format!("{} {}", l.figures.name, l.saturation))
            .collect();
        println!("saturation: {}", modes.join(", "));
    }
    Ok(ExitCode::SUCCESS)
}

/// The scenarios to run: the file's one, or the paper's cases (all in paper mode unless
/// `--saturation` says otherwise), with the flags as overrides.
fn scenarios(args: &ReproduceArgs) -> Result<Vec<Scenario>> {
    let mut overrides = args.gains.overrides()?;
    if let Some(d) = args.duration {
        overrides.push(Override::new("duration", d));
    }
    if let Some(hz) = args.physics_hz {
        overrides.push(Override::new("physics_hz", hz));
    }
    if let Some(p) = &args.airframe {
        if protocol::Airframe::is_named(p) {
            overrides.push(Override::new("airframe", p.clone()));
        } else {
            // Relative to where the command runs, not to the scenario file.
            let abs = std::path::absolute(p).with_context(|| p.clone())?;
            overrides.push(Override::new("airframe", abs.display().to_string()));
        }
    }
    overrides.extend(args.scenario.set.iter().cloned());
    if args.scenario.scenario.is_none() {
        return Ok(paper_cases_named(&args.cases, &overrides)?);
    }
    if !args.cases.is_empty() {
        bail!("--case picks among the paper's cases; with --scenario the file is the case");
    }
    let source = args.scenario.source(Source::paper())?;
    Ok(vec![source.scenario(&overrides)?])
}
