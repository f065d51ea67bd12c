//! `offboard`: the paper's controller. The binary parses arguments, starts tracing and calls the
//! library.

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use offboard::controller::{Law, Saturation};
use offboard::fly::{FlightReport, FlightSummary, Flights, FlyConfig, SetpointKind};
use offboard::scenario::{Override, Source};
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
    /// Reproduce Section 5 in one process (proposed, algorithm-a, algorithm-a-proposed-gains),
    /// or run one scenario file.
    #[cfg(feature = "sim")]
    Reproduce(ReproduceArgs),
    /// Run a scenario over a grid of key values (--vary) across all cores; tables, JSON, CSV,
    /// plots. `sweep merge FILES...` joins the JSON of --shard parts.
    #[cfg(feature = "sim")]
    Sweep(SweepArgs),
}

/// The scenario and the keys the command line changes in it.
#[derive(Args, Debug, Clone, Default)]
struct ScenarioArgs {
    /// Scenario TOML (see scenarios/); its keys are overridden by the flags below.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Set any scenario key: --set controller.f=3 --set trajectory.radius=4 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<Override>,
}

#[derive(Args, Debug, Clone)]
struct Gains {
    /// Controller: td (law 22 with the TD; the default) or timescale (algorithm A, law 20).
    #[arg(long, value_enum)]
    controller: Option<Law>,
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
    #[arg(long)]
    rate: Option<f64>,
    /// paper: the formulas as written (no floor on U3 + g or T, no rotor limit); guarded:
    /// U3 + g >= 0.1 g, T >= 0, w <= w_max.
    #[arg(long, value_enum)]
    saturation: Option<Saturation>,
}

impl Gains {
    /// The flags given, as scenario overrides (`controller.*`).
    fn overrides(&self) -> Result<Vec<Override>> {
        let mut o = Vec::new();
        if let Some(k) = self.controller {
            o.push(Override::new("controller.law", kind_name(k)));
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

fn kind_name(k: Law) -> &'static str {
    match k {
        Law::Td => "td",
        Law::Timescale => "timescale",
    }
}

/// The scenario file (or `default`), and the overrides: `set` after `flags`.
fn scenario_source(args: &ScenarioArgs, default: Source) -> Result<Source> {
    Ok(match &args.scenario {
        Some(p) => Source::read(p)?,
        None => default,
    })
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
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Setpoints: rotor-speed (HIL_ACTUATOR_CONTROLS) or attitude (SET_ATTITUDE_TARGET).
    #[arg(long, value_enum, default_value_t = SetpointKind::RotorSpeed)]
    setpoint: SetpointKind,
    #[command(flatten)]
    gains: Gains,
    /// Trajectory time, s (default: the scenario's, 60 for the rectangle).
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
    /// MAVLink 2 signing: FILE holds the 32-byte key as 64 hexadecimal characters.
    #[arg(long, value_name = "FILE")]
    signing_key: Option<PathBuf>,
}

#[derive(Args, Debug)]
struct FlyArgs {
    /// The vehicle: udpin:HOST:PORT, udpout:HOST:PORT, tcpout:HOST:PORT or serial:DEV:BAUD.
    /// Repeat it to fly several vehicles at once, each its own flight from where it stands.
    #[arg(long, default_value = "udpout:127.0.0.1:14580")]
    connect: Vec<String>,
    /// Fly N vehicles at once: the first --connect address and the N - 1 ports after it
    /// (vehicle-sim --count N's instances: udpout:127.0.0.1:14580 .. 14580 + N - 1).
    #[arg(long, value_name = "N")]
    swarm: Option<u16>,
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
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// Without --scenario: the paper's cases to run (default: all three).
    #[arg(long = "case", value_parser = offboard::reproduce::PAPER_CASES)]
    cases: Vec<String>,
    #[command(flatten)]
    gains: Gains,
    /// Simulated time, s (the paper: 60; longer flies the final 20 m step back to the origin).
    #[arg(long)]
    duration: Option<f64>,
    /// Plant integration rate, Hz (a whole multiple of the control rate).
    #[arg(long)]
    physics_hz: Option<f64>,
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

#[cfg(feature = "sim")]
#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
struct SweepArgs {
    #[command(subcommand)]
    merge: Option<SweepCommand>,
    #[command(flatten)]
    scenario: ScenarioArgs,
    /// A varied key: KEY=v1,v2,... or KEY=start:stop:step (repeat for a grid).
    #[arg(long, value_name = "KEY=VALUES")]
    vary: Vec<offboard::sweep::Axis>,
    #[command(flatten)]
    gains: Gains,
    /// Simulated time of each case, s.
    #[arg(long)]
    duration: Option<f64>,
    /// Worker threads (default: one per core).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Run only part K of N (K from 0): the cases i with i mod N = K.
    #[arg(long, value_name = "K/N")]
    shard: Option<offboard::sweep::Shard>,
    #[command(flatten)]
    output: SweepOutput,
}

#[cfg(feature = "sim")]
#[derive(Args, Debug)]
struct SweepOutput {
    /// Print exactly one JSON object {"cases":[...]} instead of the table.
    #[arg(long)]
    json: bool,
    /// Directory for sweep.csv, sweep.json and the plots (default target/sweep/<scenario>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Do not write CSV, JSON or plots.
    #[arg(long)]
    no_plots: bool,
}

#[cfg(feature = "sim")]
#[derive(Subcommand, Debug)]
enum SweepCommand {
    /// Join the --json output of a sweep's shards into the result of one run.
    Merge {
        /// The shards' JSON files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        #[command(flatten)]
        output: SweepOutput,
    },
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
        #[cfg(feature = "sim")]
        Job::Sweep(args) => run_sweep(args).map(|_| ExitCode::SUCCESS),
        // One flight: one thread, so a datagram wakes the task that reads it directly (no
        // hand-over between an I/O thread and a worker: half the lockstep round trip).
        Job::Fly(args) => {
            let threads = if args.connect.len() > 1 || args.swarm.is_some_and(|n| n > 1) {
                2
            } else {
                1
            };
            runtime(threads).and_then(|rt| rt.block_on(run_fly(args)))
        }
        #[cfg(feature = "sim")]
        Job::Demo(args) => runtime(2).and_then(|rt| rt.block_on(run_demo(args))),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("offboard: {e:#}");
            ExitCode::from(exit_code(&e))
        }
    }
}

/// A current-thread runtime for one thread, else a multi-thread one with `threads` workers.
fn runtime(threads: usize) -> Result<tokio::runtime::Runtime> {
    let mut b = if threads <= 1 {
        tokio::runtime::Builder::new_current_thread()
    } else {
        let mut b = tokio::runtime::Builder::new_multi_thread();
        b.worker_threads(threads);
        b
    };
    Ok(b.enable_all().build()?)
}

/// Exit codes: a flight error's own ([`FlyError::exit_code`]: 2 no heartbeat, 3 refused,
/// 4 telemetry lost or non-finite, 130 interrupted), 5 for a diverged flight (from `finish`),
/// 1 anything else.
fn exit_code(e: &anyhow::Error) -> u8 {
    e.downcast_ref::<FlyError>().map_or(1, FlyError::exit_code)
}

fn fly_config(address: Address, a: &FlightArgs) -> Result<FlyConfig> {
    // Without a file, the paper's flight with the guards a real vehicle needs.
    let source = scenario_source(
        &a.scenario,
        Source::from_text("<defaults>", "", Path::new(".")),
    )?;
    let mut overrides = a.gains.overrides()?;
    if let Some(d) = a.duration {
        overrides.push(Override::new("duration", d));
    }
    overrides.extend(a.scenario.set.iter().cloned());
    let scenario = source.scenario(&overrides)?;
    let mut c = FlyConfig::new(address);
    c.setpoint = a.setpoint;
    c.apply_scenario(
        &scenario,
        a.scenario.scenario.is_some() || a.duration.is_some(),
    );
    c.lockstep = a.lockstep;
    if !(a.altitude.is_finite() && a.altitude > 0.5 && a.altitude <= 500.0) {
        bail!("--altitude must be in (0.5, 500] m, got {}", a.altitude);
    }
    c.altitude = a.altitude;
    c.airframe = a.airframe.as_deref().map(Airframe::load).transpose()?;
    c.tlog = a.tlog.clone();
    c.signing_key = a
        .signing_key
        .as_deref()
        .map(protocol::signing::SigningKey::load)
        .transpose()?;
    c.console = offboard::fly::console::Console::Phases;
    Ok(c)
}

async fn ctrl_c() {
    let _ = tokio::signal::ctrl_c().await;
    tracing::warn!("Ctrl-C: landing");
}

/// The vehicles `fly` is to fly: every `--connect`, or `--swarm N` consecutive ports.
fn fly_addresses(args: &FlyArgs) -> Result<Vec<Address>> {
    let first: Vec<Address> = args
        .connect
        .iter()
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let Some(n) = args.swarm else {
        return Ok(first);
    };
    anyhow::ensure!(n >= 1, "--swarm needs at least one vehicle");
    anyhow::ensure!(
        first.len() == 1,
        "--swarm counts from one --connect address, not {}",
        first.len()
    );
    (0..n)
        .map(|j| first[0].with_port_offset(j))
        .collect::<Result<_, _>>()
        .map_err(Into::into)
}

async fn run_fly(args: FlyArgs) -> Result<ExitCode> {
    let addresses = fly_addresses(&args)?;
    let many = addresses.len() > 1;
    let mut configs = Vec::with_capacity(addresses.len());
    for (j, address) in addresses.into_iter().enumerate() {
        let mut config = fly_config(address, &args.flight)?;
        config.heartbeat_timeout = Duration::from_secs_f64(args.heartbeat_timeout.max(0.1));
        if many {
            config.label = Some(format!("v{j}"));
            config.console = offboard::fly::console::Console::Quiet;
            if let Some(t) = &config.tlog {
                let name = t
                    .file_name()
                    .map_or("fly.tlog".into(), |n| n.to_string_lossy());
                config.tlog = Some(t.with_file_name(format!("v{j}-{name}")));
            }
        } else {
            // Alone on its thread: poll awake for each lockstep answer.
            config.lockstep_spin = offboard::fly::LOCKSTEP_SPIN;
        }
        configs.push(config);
    }
    if !many {
        let config = configs.remove(0);
        let report = offboard::fly::fly(config.clone(), ctrl_c()).await?;
        return finish(
            &[(config, report)],
            args.flight.json,
            args.flight.report.as_deref(),
        );
    }
    let results = offboard::fly::fly_many(configs.clone(), ctrl_c()).await;
    let mut flights = Vec::new();
    let mut first_error = None;
    for (config, result) in configs.into_iter().zip(results) {
        match result {
            Ok(report) => flights.push((config, report)),
            Err(e) => {
                eprintln!("offboard: {}: {e}", config.address);
                first_error.get_or_insert(e);
            }
        }
    }
    let code = finish(&flights, args.flight.json, args.flight.report.as_deref())?;
    if !args.flight.json {
        let figures: Vec<_> = flights.iter().map(|(_, r)| r.figures.clone()).collect();
        print!("{}", report::table(&figures));
        let worst = flights
            .iter()
            .filter_map(|(_, r)| r.jitter_ms.map(|(_, p99)| p99))
            .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))));
        if let Some(p99) = worst {
            eprintln!(
                "{} flights; worst control-period jitter p99 {p99:.3} ms",
                flights.len()
            );
        }
    }
    match first_error {
        Some(e) => Err(e.into()),
        None => Ok(code),
    }
}

#[cfg(feature = "sim")]
async fn run_demo(args: DemoArgs) -> Result<ExitCode> {
    use offboard::reproduce::{self, paper_cases};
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
        let duration = Override::new("duration", args.duration.unwrap_or(60.0));
        let run = reproduce::simulate(&paper_cases(&[duration])?[0])?;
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
        config.controller.law.title(),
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
        "{}: pos RMS {:.4} m, max {:.4} m, overshoot {}, wall {:.1} s{}",
        r.figures.name,
        r.figures.pos_rms_m,
        r.figures.pos_max_m,
        r.figures
            .overshoot_m
            .map_or_else(|| "-".to_string(), |o| format!("{o:.4} m")),
        r.wall_s,
        r.jitter_ms
            .map(|(a, b)| format!(", control period jitter p50 {a:.3} ms p99 {b:.3} ms"))
            .unwrap_or_default()
    )
}

/// The scenarios `reproduce` runs: the file's one, or the paper's cases (all in paper mode
/// unless `--saturation` says otherwise).
#[cfg(feature = "sim")]
fn reproduce_scenarios(args: &ReproduceArgs) -> Result<Vec<offboard::scenario::Scenario>> {
    use offboard::reproduce::{paper_case_overrides, PAPER_CASES};
    let mut overrides = args.gains.overrides()?;
    if let Some(d) = args.duration {
        overrides.push(Override::new("duration", d));
    }
    if let Some(hz) = args.physics_hz {
        overrides.push(Override::new("physics_hz", hz));
    }
    if let Some(p) = &args.airframe {
        // Relative to where the command runs, not to the scenario file.
        let abs = std::path::absolute(p).with_context(|| p.display().to_string())?;
        overrides.push(Override::new("airframe", abs.display().to_string()));
    }
    overrides.extend(args.scenario.set.iter().cloned());
    if args.scenario.scenario.is_some() {
        if !args.cases.is_empty() {
            bail!("--case picks among the paper's cases; with --scenario the file is the case");
        }
        let source = scenario_source(&args.scenario, Source::paper())?;
        return Ok(vec![source.scenario(&overrides)?]);
    }
    let source = Source::paper();
    PAPER_CASES
        .iter()
        .filter(|n| args.cases.is_empty() || args.cases.iter().any(|c| c == *n))
        .map(|name| {
            let mut o = paper_case_overrides(name).expect("a paper case");
            o.extend(overrides.iter().cloned());
            Ok(source.scenario(&o)?)
        })
        .collect()
}

/// One case of `reproduce --json`: the figures and the saturation mode.
#[cfg(feature = "sim")]
#[derive(serde::Serialize)]
struct CaseLine {
    #[serde(flatten)]
    figures: report::Figures,
    saturation: &'static str,
}

#[cfg(feature = "sim")]
fn run_reproduce(args: ReproduceArgs) -> Result<()> {
    use offboard::reproduce;
    let scenarios = reproduce_scenarios(&args)?;
    let mut lines = Vec::new();
    for case in &scenarios {
        let run = reproduce::simulate(case)?;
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
        println!(
            "{}",
            report::to_json(&serde_json::json!({ "cases": lines }))?
        );
    } else {
        let figures: Vec<_> = lines.iter().map(|l| l.figures.clone()).collect();
        print!("{}", report::table(&figures));
        let modes: Vec<_> = lines
            .iter()
            .map(|l| format!("{} {}", l.figures.name, l.saturation))
            .collect();
        println!("saturation: {}", modes.join(", "));
    }
    Ok(())
}

#[cfg(feature = "sim")]
fn run_sweep(args: SweepArgs) -> Result<()> {
    use offboard::sweep::{self, Sweep};
    use std::io::IsTerminal;
    if let Some(SweepCommand::Merge { files, output }) = args.merge {
        let parts = files
            .iter()
            .map(|f| {
                let text = std::fs::read_to_string(f).with_context(|| f.display().to_string())?;
                serde_json::from_str::<sweep::SweepResult>(&text)
                    .with_context(|| format!("{}: not the JSON of `sweep --json`", f.display()))
            })
            .collect::<Result<Vec<_>>>()?;
        let merged = sweep::merge(&parts)?;
        return sweep_output(&merged, None, &output, "merged");
    }
    if args.vary.is_empty() {
        bail!("give at least one --vary KEY=VALUES");
    }
    let source = scenario_source(&args.scenario, Source::paper())?;
    let mut fixed = args.gains.overrides()?;
    if let Some(d) = args.duration {
        fixed.push(Override::new("duration", d));
    }
    fixed.extend(args.scenario.set.iter().cloned());
    let name = source.scenario(&fixed)?.name;
    let sweep = Sweep {
        source,
        fixed,
        axes: args.vary.clone(),
    };
    sweep.check()?;
    let indices = sweep.indices(args.shard);
    let bar = if std::io::stderr().is_terminal() {
        indicatif::ProgressBar::new(indices.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} cases, {elapsed} (eta {eta})",
        )
        .expect("a valid template"),
    );
    let wall = std::time::Instant::now();
    let result = sweep.run(&indices, args.threads, &|| bar.inc(1))?;
    bar.finish_and_clear();
    eprintln!(
        "sweep: {} cases in {:.2} s on {} threads",
        result.cases.len(),
        wall.elapsed().as_secs_f64(),
        if args.threads == 0 {
            rayon::current_num_threads()
        } else {
            args.threads
        }
    );
    sweep_output(&result, Some(&sweep.axes), &args.output, &name)
}

/// The varied keys of a (merged) result, slowest first: the fewer times a key's value changes
/// from one case to the next, the slower it varies in the grid.
#[cfg(feature = "sim")]
fn grid_order(result: &offboard::sweep::SweepResult) -> Vec<String> {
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

/// Prints the sweep (table or JSON) and writes CSV, JSON and the plot under the output folder.
#[cfg(feature = "sim")]
fn sweep_output(
    result: &offboard::sweep::SweepResult,
    axes: Option<&[offboard::sweep::Axis]>,
    output: &SweepOutput,
    name: &str,
) -> Result<()> {
    use offboard::sweep;
    if output.json {
        println!("{}", report::to_json(result)?);
    } else {
        print!("{}", sweep::table(result));
    }
    if output.no_plots {
        return Ok(());
    }
    let dir = output
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("target/sweep").join(name));
    std::fs::create_dir_all(&dir).with_context(|| dir.display().to_string())?;
    std::fs::write(dir.join("sweep.csv"), sweep::to_csv(result))?;
    std::fs::write(dir.join("sweep.json"), report::to_json(result)?)?;
    let keys: Vec<String> = match axes {
        Some(a) => a.iter().map(|a| a.key.clone()).collect(),
        None => grid_order(result),
    };
    let title = format!("sweep of {name} over {}", keys.join(" x "));
    let value = |c: &sweep::CaseResult, k: &str| c.params.get(k).cloned().unwrap_or_default();
    match keys.as_slice() {
        [k] => {
            let points: Vec<_> = result
                .cases
                .iter()
                .filter_map(|c| value(c, k).as_f64().map(|x| (x, &c.figures)))
                .collect();
            if points.len() == result.cases.len() {
                plot::sweep_curves(&dir, "sweep", &title, k, &points)?;
            } else {
                eprintln!("sweep: {k} is not numeric: no plot");
            }
        }
        [kx, ky] => {
            // Grid order: the first key slowest. The heat map puts the first key on y.
            let distinct = |k: &str| {
                let mut v: Vec<String> = Vec::new();
                for c in &result.cases {
                    let s = value(c, k).to_string().trim_matches('"').to_string();
                    if !v.contains(&s) {
                        v.push(s);
                    }
                }
                v
            };
            let (ys, xs) = (distinct(kx), distinct(ky));
            if xs.len() * ys.len() == result.cases.len() {
                let figures: Vec<_> = result.cases.iter().map(|c| &c.figures).collect();
                plot::sweep_heatmap(&dir, "sweep", &title, (ky, &xs), (kx, &ys), &figures)?;
            } else {
                eprintln!("sweep: not a full grid (a shard?): no heat map");
            }
        }
        _ => eprintln!("sweep: {} keys: CSV and JSON only", keys.len()),
    }
    eprintln!("sweep: wrote {}/sweep.{{csv,json,png,svg}}", dir.display());
    Ok(())
}
