//! `offboard`: the paper's controller. The binary parses arguments, starts tracing and calls the
//! library.

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use offboard::controller::{ControllerConfig, ControllerKind};
use offboard::fly::{FlightReport, FlightSummary, Flights, FlyConfig, SetpointKind};
use offboard::{plot, report, FlyError, EXIT_DIVERGED};
use protocol::connection::Address;
use protocol::Airframe;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

#[derive(Parser, Debug)]
#[command(
    name = "offboard",
    version,
    about = "Zuo's PD + TD quadrotor controller over MAVLink, and the paper's Section 5"
)]
struct Cli {
    /// More log lines on stderr: -v info, -vv debug (RUST_LOG overrides; default: warnings).
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    verbose: u8,
    #[command(subcommand)]
    job: Job,
}

#[derive(Subcommand, Debug)]
enum Job {
    /// The main job: vehicle-sim and the offboard side by side over loopback UDP, flying the
    /// paper's rectangle with rotor-speed and attitude setpoints; prints the figures.
    #[cfg(feature = "sim")]
    Demo(DemoArgs),
    /// Fly a vehicle over MAVLink (vehicle-sim, or a real autopilot link).
    Fly(FlyArgs),
    /// Reproduce Section 5 in one process: proposed (law 22), algorithm-a, algorithm-a-proposed-gains.
    #[cfg(feature = "sim")]
    Reproduce(ReproduceArgs),
}

#[derive(Args, Debug, Clone)]
struct Gains {
    /// Controller: td (law 22 with the TD) or timescale (algorithm A, law 20).
    #[arg(long, value_enum, default_value_t = ControllerKind::Td)]
    controller: ControllerKind,
    /// K1 diagonal: one value or three comma-separated (default 2).
    #[arg(long, value_parser = parse_gain)]
    k1: Option<[f64; 3]>,
    /// K2 diagonal (default 1).
    #[arg(long, value_parser = parse_gain)]
    k2: Option<[f64; 3]>,
    /// K3 diagonal (default 2 for td, 20 for timescale).
    #[arg(long, value_parser = parse_gain)]
    k3: Option<[f64; 3]>,
    /// K4 diagonal (default 1 for td, 100 for timescale).
    #[arg(long, value_parser = parse_gain)]
    k4: Option<[f64; 3]>,
    /// TD filtering factor f (default 10).
    #[arg(long)]
    f: Option<f64>,
    /// Control rate, Hz (default 100: h = 0.01 s).
    #[arg(long, default_value_t = 100.0)]
    rate: f64,
}

impl Gains {
    fn config(&self) -> Result<ControllerConfig> {
        let mut c = ControllerConfig::for_kind(self.controller);
        if let Some(k) = self.k1 {
            c.k1 = k;
        }
        if let Some(k) = self.k2 {
            c.k2 = k;
        }
        if let Some(k) = self.k3 {
            c.k3 = k;
        }
        if let Some(k) = self.k4 {
            c.k4 = k;
        }
        if let Some(f) = self.f {
            c.f = f;
        }
        if !(self.rate.is_finite() && self.rate >= 10.0 && self.rate <= 1000.0) {
            bail!("--rate must be in [10, 1000] Hz, got {}", self.rate);
        }
        c.h = 1.0 / self.rate;
        c.validate()?;
        Ok(c)
    }
}

fn parse_gain(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|e| format!("{x:?}: {e}")))
        .collect::<Result<_, _>>()?;
    match v.as_slice() {
        [k] => Ok([*k; 3]),
        [a, b, c] => Ok([*a, *b, *c]),
        _ => Err("give one value or three comma-separated values".into()),
    }
}

#[derive(Args, Debug, Clone)]
struct FlightArgs {
    /// Setpoints: rotor-speed (HIL_ACTUATOR_CONTROLS) or attitude (SET_ATTITUDE_TARGET).
    #[arg(long, value_enum, default_value_t = SetpointKind::RotorSpeed)]
    setpoint: SetpointKind,
    #[command(flatten)]
    gains: Gains,
    /// Trajectory time, s (default 60; longer flies the final 20 m step).
    #[arg(long)]
    duration: Option<f64>,
    /// Lockstep: each setpoint advances the vehicle one control period.
    #[arg(long)]
    lockstep: bool,
    /// Flight altitude, m (the paper's z_c = 0 is flown at this height).
    #[arg(long, default_value_t = 2.0)]
    altitude: f64,
    /// Airframe TOML, for a vehicle that does not publish its airframe parameters.
    #[arg(long)]
    airframe: Option<PathBuf>,
    /// Print exactly one JSON object with the figures.
    #[arg(long)]
    json: bool,
    /// Write CSV time series, Fig. 3 plots and the figures here.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Record every MAVLink frame received and sent to this .tlog.
    #[arg(long)]
    tlog: Option<PathBuf>,
}

#[derive(Args, Debug)]
struct FlyArgs {
    /// The vehicle: udpin:HOST:PORT, udpout:HOST:PORT, tcpout:HOST:PORT or serial:DEV:BAUD.
    #[arg(long, default_value = "udpout:127.0.0.1:14580")]
    connect: String,
    /// Seconds to wait for the vehicle's first HEARTBEAT.
    #[arg(long, default_value_t = 10.0)]
    heartbeat_timeout: f64,
    #[command(flatten)]
    flight: FlightArgs,
}

#[cfg(feature = "sim")]
#[derive(Args, Debug)]
struct DemoArgs {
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

#[cfg(feature = "sim")]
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

fn main() -> ExitCode {
    use std::io::IsTerminal;
    let cli = Cli::parse();
    let level = match cli.verbose {
        0 => "warn",
        1 => "info",
        _ => "debug",
    };
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| level.into()),
        )
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .init();
    let result = match cli.job {
        #[cfg(feature = "sim")]
        Job::Reproduce(args) => run_reproduce(args).map(|_| ExitCode::SUCCESS),
        Job::Fly(args) => runtime().and_then(|rt| rt.block_on(run_fly(args))),
        #[cfg(feature = "sim")]
        Job::Demo(args) => runtime().and_then(|rt| rt.block_on(run_demo(args))),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("offboard: {e:#}");
            ExitCode::from(exit_code(&e))
        }
    }
}

fn runtime() -> Result<tokio::runtime::Runtime> {
    Ok(tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?)
}

/// Exit codes: a flight error's own ([`FlyError::exit_code`]: 2 no heartbeat, 3 refused,
/// 4 telemetry lost or non-finite, 130 interrupted), 5 for a diverged flight (from `finish`),
/// 1 anything else.
fn exit_code(e: &anyhow::Error) -> u8 {
    e.downcast_ref::<FlyError>().map_or(1, FlyError::exit_code)
}

fn fly_config(address: Address, a: &FlightArgs) -> Result<FlyConfig> {
    let mut c = FlyConfig::new(address);
    c.setpoint = a.setpoint;
    c.controller = a.gains.config()?;
    c.duration = a.duration;
    c.lockstep = a.lockstep;
    if !(a.altitude.is_finite() && a.altitude > 0.5 && a.altitude <= 500.0) {
        bail!("--altitude must be in (0.5, 500] m, got {}", a.altitude);
    }
    c.altitude = a.altitude;
    if let Some(d) = a.duration {
        if !(d.is_finite() && d > 0.0 && d <= 3600.0) {
            bail!("--duration must be in (0, 3600] s, got {d}");
        }
    }
    c.airframe = a.airframe.as_deref().map(Airframe::load).transpose()?;
    c.tlog = a.tlog.clone();
    c.console = offboard::fly::console::Console::Phases;
    Ok(c)
}

async fn ctrl_c() {
    let _ = tokio::signal::ctrl_c().await;
    tracing::warn!("Ctrl-C: landing");
}

async fn run_fly(args: FlyArgs) -> Result<ExitCode> {
    let address: Address = args.connect.parse()?;
    let mut config = fly_config(address, &args.flight)?;
    config.heartbeat_timeout = Duration::from_secs_f64(args.heartbeat_timeout.max(0.1));
    let report = offboard::fly::fly(config.clone(), ctrl_c()).await?;
    finish(
        &[(config, report)],
        args.flight.json,
        args.flight.report.as_deref(),
    )
}

#[cfg(feature = "sim")]
async fn run_demo(args: DemoArgs) -> Result<ExitCode> {
    use offboard::reproduce::{self, paper_cases, Options};
    let kinds = match args.setpoint {
        Some(k) => vec![k],
        None => vec![SetpointKind::RotorSpeed, SetpointKind::Attitude],
    };
    let mut flights = Vec::new();
    for kind in kinds {
        let mut config = FlyConfig::new(Address::UdpOut("127.0.0.1:9".parse()?));
        config.console = offboard::fly::console::Console::Phases;
        config.setpoint = kind;
        config.lockstep = !args.realtime;
        config.duration = args.duration;
        // One .tlog per flight, beside its report.
        std::fs::create_dir_all(&args.report).with_context(|| args.report.display().to_string())?;
        let clock = if config.lockstep {
            "lockstep"
        } else {
            "realtime"
        };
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
        let run = reproduce::simulate(
            &paper_cases()[0],
            &Options {
                duration: args.duration.unwrap_or(60.0),
                ..Options::default()
            },
        )?;
        let mut all = vec![run.figures];
        all.extend(flights.iter().map(|(_, r)| r.figures.clone()));
        println!("{}", report::table(&all));
    }
    finish(&flights, args.json, Some(&args.report))
}

/// Reports finished flights (stderr lines, files under `dir`, the table or JSON on stdout) and
/// picks the exit code: [`EXIT_DIVERGED`] if any diverged.
fn finish(
    flights: &[(FlyConfig, FlightReport)],
    json: bool,
    dir: Option<&Path>,
) -> Result<ExitCode> {
    let mut summaries = Vec::new();
    let mut diverged = false;
    for (config, r) in flights {
        let summary = FlightSummary::new(config, r);
        if let Some((t, why)) = r.divergence {
            diverged = true;
            eprintln!("offboard: {} diverged at t = {t:.2} s ({why}): stopped streaming, vehicle handed to LOITER", r.figures.name);
        }
        if let Some(dir) = dir {
            write_flight(dir, config, r, &summary)?;
        }
        if !json {
            eprintln!("{}", flight_line(r));
        }
        summaries.push(summary);
    }
    if json {
        match summaries.as_slice() {
            [one] => println!("{}", report::to_json(one)?),
            all => println!("{}", report::to_json(&Flights { flights: all })?),
        }
    } else if flights.len() == 1 {
        print!("{}", report::table(&[flights[0].1.figures.clone()]));
    }
    Ok(if diverged {
        ExitCode::from(EXIT_DIVERGED)
    } else {
        ExitCode::SUCCESS
    })
}

/// One flight's CSV, Fig. 3 (PNG, SVG) and JSON under `dir`.
fn write_flight(
    dir: &Path,
    config: &FlyConfig,
    r: &FlightReport,
    summary: &FlightSummary,
) -> Result<()> {
    let clock = if config.lockstep {
        "lockstep"
    } else {
        "realtime"
    };
    let stem = format!("{}-{clock}", r.figures.name);
    std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
    report::write_csv(&dir.join(format!("{stem}.csv")), &r.samples)?;
    let title = format!(
        "{stem}: {}, {:?} setpoints over MAVLink",
        config.controller.kind.law(),
        config.setpoint
    );
    plot::fig3(dir, &stem, &title, &r.samples)?;
    let pretty = serde_json::to_string_pretty(&serde_json::to_value(summary)?)?;
    std::fs::write(dir.join(format!("{stem}.json")), pretty)?;
    eprintln!("wrote {}/{stem}.{{csv,png,svg,json}}", dir.display());
    Ok(())
}

/// A flight's figures in one line for people.
fn flight_line(r: &FlightReport) -> String {
    format!(
        "{}: pos RMS {:.4} m, max {:.4} m, overshoot {:.4} m, wall {:.1} s{}",
        r.figures.name,
        r.figures.pos_rms_m,
        r.figures.pos_max_m,
        r.figures.overshoot_m,
        r.wall_s,
        r.jitter_ms
            .map(|(a, b)| format!(", control period jitter p50 {a:.3} ms p99 {b:.3} ms"))
            .unwrap_or_default()
    )
}

#[cfg(feature = "sim")]
fn run_reproduce(args: ReproduceArgs) -> Result<()> {
    use offboard::reproduce::{self, paper_cases, Options};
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
            let title = format!("{} — {}", case.name, case.config.describe());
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
        println!("{}", report::to_json(&report::Cases { cases: &figures })?);
    } else {
        print!("{}", report::table(&figures));
    }
    Ok(())
}
