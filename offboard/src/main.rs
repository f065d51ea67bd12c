//! `offboard`: the paper's controller. The binary parses arguments, starts tracing and calls the
//! library.

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use offboard::controller::ControllerConfig;
use offboard::reproduce::{self, paper_cases, Options};
use offboard::{plot, report};
use protocol::Airframe;
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "offboard",
    version,
    about = "Zuo's PD + TD quadrotor controller over MAVLink, and the paper's Section 5"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Reproduce Section 5 in one process: proposed (law 22), algorithm-a, algorithm-a-proposed-gains.
    Reproduce(ReproduceArgs),
}

#[derive(Args, Debug)]
struct ReproduceArgs {
    /// Cases to run (default: all three).
    #[arg(long = "case", value_parser = ["proposed", "algorithm-a", "algorithm-a-proposed-gains"])]
    cases: Vec<String>,
    /// Simulated time, s (the paper: 60; longer flies the final 20 m step back to the origin).
    #[arg(long, default_value_t = 60.0)]
    duration: f64,
    /// Plant integration rate, Hz (a whole multiple of the 100 Hz control rate).
    #[arg(long, default_value_t = 1000.0)]
    physics_hz: f64,
    /// Airframe TOML (default: the paper's Table 1).
    #[arg(long)]
    airframe: Option<PathBuf>,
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

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().command {
        Command::Reproduce(args) => run_reproduce(args),
    }
}

fn run_reproduce(args: ReproduceArgs) -> Result<()> {
    let airframe = match &args.airframe {
        Some(p) => Airframe::load(p)?,
        None => Airframe::table1(),
    };
    let opts = Options {
        duration: args.duration,
        physics_hz: args.physics_hz,
        airframe,
    };
    let cases: Vec<_> = paper_cases()
        .into_iter()
        .filter(|c| args.cases.is_empty() || args.cases.iter().any(|n| n == c.name))
        .collect();
    if cases.is_empty() {
        bail!("no case selected");
    }
    let mut figures = Vec::new();
    for case in &cases {
        let run = reproduce::simulate(case, &opts)?;
        if let Some((t, why)) = run.divergence {
            eprintln!("{}: diverged at t = {t:.2} s ({why})", case.name);
        }
        if !args.no_plots {
            let title = format!("{} — {}", case.name, describe(&case.config));
            let (png, svg) = plot::fig3(&args.plots, case.name, &title, &run.samples)?;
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
        figures.push(run.figures);
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&serde_json::json!({ "cases": figures }))?
        );
    } else {
        print!("{}", report::table(&figures));
    }
    Ok(())
}

fn describe(c: &ControllerConfig) -> String {
    match c.kind {
        offboard::ControllerKind::Td => format!(
            "law (22) + TD, K3 = {}, K4 = {}, f = {}",
            c.k3[0], c.k4[0], c.f
        ),
        offboard::ControllerKind::Timescale => {
            format!("law (20), K3 = {}, K4 = {}", c.k3[0], c.k4[0])
        }
    }
}
