//! `offboard fly`: one vehicle or several (`--connect` repeated, `--swarm N`) over MAVLink, each
//! its own flight from where it stands.

use super::args::{Gains, ScenarioArgs};
use super::output::{ctrl_c, finish};
use anyhow::{bail, Result};
use clap::Args;
use offboard::fly::{console::Console, FlyConfig, SetpointKind, LOCKSTEP_SPIN};
use offboard::report;
use offboard::scenario::{Override, Source};
use protocol::connection::Address;
use protocol::Airframe;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

/// What one flight flies and where its records go.
#[derive(Args, Debug, Clone)]
pub struct FlightArgs {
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
    /// The vehicle runs N times real time (vehicle-sim --speed N): the control period is in its
    /// time (default: the vehicle's SIM_SPEED, or 1 where it has none).
    #[arg(long, value_name = "N")]
    speed: Option<f64>,
    /// Flight altitude, m (the paper's z_c = 0 is flown at this height).
    #[arg(long, default_value_t = 2.0)]
    altitude: f64,
    /// Airframe, for a vehicle that does not publish its airframe parameters: an embedded one
    /// by name (`px4-sih-quadx` for PX4 SIH, `px4-none-iris`, `zuo-table1`) or a TOML file.
    #[arg(long)]
    airframe: Option<String>,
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

/// `offboard fly`'s arguments.
#[derive(Args, Debug)]
pub struct FlyArgs {
    /// The vehicle: udpin:HOST:PORT, udpout:HOST:PORT, tcpout:HOST:PORT or serial:DEV:BAUD.
    /// Repeat it to fly several vehicles at once, each its own flight from where it stands.
    #[arg(long, default_value = protocol::ports::DEFAULT_VEHICLE_ADDRESS)]
    connect: Vec<String>,
    /// Fly N vehicles at once: the first --connect address and the N - 1 ports after it
    /// (vehicle-sim --count N's instances: udpout:127.0.0.1:14580 .. 14580 + N - 1).
    #[arg(long, value_name = "N")]
    swarm: Option<u16>,
    /// Lockstep, one vehicle: poll awake for each answer at most US microseconds, less when
    /// polling wins nothing (a busy machine); 0: plain blocking reads.
    #[arg(long, value_name = "US", default_value_t = 100)]
    lockstep_spin_us: u64,
    /// Seconds to wait for the vehicle's first HEARTBEAT.
    #[arg(long, default_value_t = 10.0)]
    heartbeat_timeout: f64,
    #[command(flatten)]
    flight: FlightArgs,
}

/// Flies every vehicle the arguments name.
pub fn run(args: FlyArgs) -> Result<ExitCode> {
    let addresses = addresses(&args)?;
    // One flight: one thread, so a datagram wakes the task that reads it directly.
    let rt = protocol::cli::runtime(addresses.len(), 2)?;
    rt.block_on(fly_all(args, addresses))
}

async fn fly_all(args: FlyArgs, addresses: Vec<Address>) -> Result<ExitCode> {
    let many = addresses.len() > 1;
    let mut configs = Vec::with_capacity(addresses.len());
    for (j, address) in addresses.into_iter().enumerate() {
        let mut config = config(address, &args.flight)?;
        config.heartbeat_timeout = Duration::from_secs_f64(args.heartbeat_timeout.max(0.1));
        if many {
            config.label = Some(format!("v{j}"));
            config.console = Console::Quiet;
            if let Some(t) = &config.tlog {
                let name = t
                    .file_name()
                    .map_or("fly.tlog".into(), |n| n.to_string_lossy());
                config.tlog = Some(t.with_file_name(format!("v{j}-{name}")));
            }
        } else {
            // Alone on its thread: poll awake for each lockstep answer.
            config.lockstep_spin =
                Duration::from_micros(args.lockstep_spin_us).min(LOCKSTEP_SPIN * 10);
        }
        configs.push(config);
    }
    let (json, dir) = (args.flight.json, args.flight.report.as_deref());
    if !many {
        let config = configs.remove(0);
        let report = offboard::fly::fly(config.clone(), ctrl_c()).await?;
        return finish(&[(config, report)], json, dir);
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
    let code = finish(&flights, json, dir)?;
    if !json {
        print_swarm_table(&flights);
    }
    match first_error {
        Some(e) => Err(e.into()),
        None => Ok(code),
    }
}

/// The table of several flights and their worst control-period jitter.
fn print_swarm_table(flights: &[(FlyConfig, offboard::fly::FlightReport)]) {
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

/// One flight's configuration from the flags: the scenario (the paper's flight with the guards
/// a real vehicle needs, without a file), its overrides, the flight's own settings.
fn config(address: Address, a: &FlightArgs) -> Result<FlyConfig> {
    let source = a
        .scenario
        .source(Source::from_text("<defaults>", "", Path::new(".")))?;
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
    if let Some(s) = a.speed {
        let range = protocol::sim_params::SPEED_RANGE;
        if !(s.is_finite() && range.contains(&s)) {
            bail!(
                "--speed must be in [{}, {}], got {s}",
                range.start(),
                range.end()
            );
        }
    }
    c.speed = a.speed;
    if !(a.altitude.is_finite() && a.altitude > 0.5 && a.altitude <= 500.0) {
        bail!("--altitude must be in (0.5, 500] m, got {}", a.altitude);
    }
    c.altitude = a.altitude;
    c.airframe = a
        .airframe
        .as_deref()
        .map(Airframe::named_or_load)
        .transpose()?;
    c.tlog = a.tlog.clone();
    c.signing_key = a
        .signing_key
        .as_deref()
        .map(protocol::signing::SigningKey::load)
        .transpose()?;
    c.console = Console::Phases;
    Ok(c)
}

/// The vehicles to fly: every `--connect`, or `--swarm N` consecutive ports.
fn addresses(args: &FlyArgs) -> Result<Vec<Address>> {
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
