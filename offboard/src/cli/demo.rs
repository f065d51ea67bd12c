//! `offboard demo`: vehicle-sim and the offboard side by side over loopback UDP, flying the
//! paper's rectangle with rotor-speed and then attitude setpoints, beside the in-process run.

use super::output::{clock_name, ctrl_c, finish};
use anyhow::{Context, Result};
use clap::Args;
use offboard::fly::{console::Console, FlyConfig, SetpointKind};
use offboard::report;
use offboard::reproduce::{paper_cases, simulate};
use offboard::scenario::Override;
use protocol::connection::Address;
use std::path::PathBuf;
use std::process::ExitCode;

/// `offboard demo`'s arguments.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Fly in real time (about 75 s per flight) instead of lockstep.
    #[arg(long)]
    realtime: bool,
    /// Only this setpoint kind (default: rotor-speed, then attitude).
    #[arg(long, value_enum)]
    setpoint: Option<SetpointKind>,
    /// Trajectory time, s (default 60).
    #[arg(long)]
    duration: Option<f64>,
    /// Where to write the reports (CSV, plots, figures).
    #[arg(long, default_value = "target/demo")]
    report: PathBuf,
    /// Print exactly one JSON object.
    #[arg(long)]
    json: bool,
}

/// Flies the demo on two threads (the vehicle's task and the offboard's).
pub fn run(args: DemoArgs) -> Result<ExitCode> {
    protocol::cli::runtime(2, 2)?.block_on(demo(args))
}

async fn demo(args: DemoArgs) -> Result<ExitCode> {
    let kinds = match args.setpoint {
        Some(k) => vec![k],
        None => vec![SetpointKind::RotorSpeed, SetpointKind::Attitude],
    };
    let mut flights = Vec::new();
    for kind in kinds {
        let mut config = FlyConfig::new(Address::UdpOut("127.0.0.1:9".parse()?));
        config.console = Console::Phases;
        config.setpoint = kind;
        config.lockstep = !args.realtime;
        config.duration = args.duration;
        // One .tlog per flight, beside its report.
        std::fs::create_dir_all(&args.report).with_context(|| args.report.display().to_string())?;
        let clock = clock_name(&config);
        config.tlog = Some(
            args.report
                .join(format!("fly-{}-{clock}.tlog", kind.name())),
        );
        eprintln!(
            "demo: vehicle-sim + offboard over loopback UDP, {} setpoints, {clock}",
            kind.name()
        );
        let report = offboard::demo::fly_against_sim(config.clone(), ctrl_c()).await?;
        flights.push((config, report));
    }
    if !args.json {
        // The in-process reference for comparison.
        let duration = Override::new("duration", args.duration.unwrap_or(60.0));
        let run = simulate(&paper_cases(&[duration])?[0])?;
        let mut all = vec![run.figures];
        all.extend(flights.iter().map(|(_, r)| r.figures.clone()));
        println!("{}", report::table(&all));
    }
    finish(&flights, args.json, Some(&args.report))
}
