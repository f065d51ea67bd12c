//! `vehicle-sim`: parse arguments, start tracing, run the vehicle until Ctrl-C.

use anyhow::{Context, Result};
use clap::Parser;
use protocol::Airframe;
use std::net::SocketAddr;
use std::path::PathBuf;
use vehicle_sim::server::Home;
use vehicle_sim::Config;

#[derive(Parser, Debug)]
#[command(
    name = "vehicle-sim",
    version,
    about = "A simulated quadrotor speaking MAVLink 2 over UDP like a PX4 SITL vehicle"
)]
struct Args {
    /// Instance i: system id 1+i, binds 0.0.0.0:14580+i, streams to 127.0.0.1:14540+i and :14550.
    #[arg(long, short = 'i', default_value_t = 0)]
    instance: u8,
    /// Local UDP address (default 0.0.0.0:14580+i).
    #[arg(long)]
    bind: Option<SocketAddr>,
    /// Address to stream to, repeatable (default 127.0.0.1:14540+i and 127.0.0.1:14550).
    #[arg(long = "remote")]
    remotes: Vec<SocketAddr>,
    /// Do not stream to the default remotes; answer only peers that send to us.
    #[arg(long)]
    no_default_remotes: bool,
    /// MAVLink system id (default 1+i).
    #[arg(long)]
    sysid: Option<u8>,
    /// Airframe TOML (default: the paper's Table 1).
    #[arg(long)]
    airframe: Option<PathBuf>,
    /// Plant integration rate, Hz.
    #[arg(long, default_value_t = 1000.0)]
    physics_hz: f64,
    /// Lockstep: simulated time advances only as setpoints arrive (SIM_LOCKSTEP_DT each).
    #[arg(long)]
    lockstep: bool,
    /// Simulated time each lockstep setpoint advances, s.
    #[arg(long, default_value_t = 0.01)]
    lockstep_dt: f64,
    /// Home position: LAT,LON,ALT (deg, deg, m AMSL).
    #[arg(long, value_parser = parse_home)]
    home: Option<Home>,
    /// Record every frame received and sent to this .tlog (pymavlink, MAVExplorer, QGC replay).
    #[arg(long)]
    tlog: Option<PathBuf>,
    /// Seed of the wind gusts and the sensor noise (SIM_GUST_*, SIM_NOISE_*; both off by default).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// MAVLink 2 signing: FILE holds the 32-byte key as 64 hexadecimal characters; everything
    /// sent is signed, only signed frames are accepted (and unsigned RADIO_STATUS).
    #[arg(long, value_name = "FILE")]
    signing_key: Option<PathBuf>,
}

fn parse_home(s: &str) -> Result<Home, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|e| format!("{x:?}: {e}")))
        .collect::<Result<_, _>>()?;
    match v.as_slice() {
        [lat, lon, alt] => Ok(Home {
            latitude: *lat,
            longitude: *lon,
            altitude: *alt,
        }),
        _ => Err("expected LAT,LON,ALT".into()),
    }
}

#[tokio::main]
async fn main() -> Result<()> {
    use std::io::IsTerminal;
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr)
        .init();
    let args = Args::parse();
    let mut config = Config::for_instance(args.instance);
    if let Some(b) = args.bind {
        config.bind = b;
    }
    if args.no_default_remotes {
        config.remotes.clear();
    }
    config.remotes.extend(args.remotes);
    if let Some(s) = args.sysid {
        config.system_id = s;
    }
    if let Some(p) = &args.airframe {
        config.settings.airframe = Airframe::load(p)?;
    }
    if let Some(h) = args.home {
        config.home = h;
    }
    config.settings.simulation.physics_hz = args.physics_hz;
    config.settings.simulation.lockstep_dt = args.lockstep_dt;
    config.settings.simulation.seed = args.seed;
    config.signing_key = args
        .signing_key
        .as_deref()
        .map(protocol::signing::SigningKey::load)
        .transpose()?;
    config.lockstep = args.lockstep;
    config.tlog = args.tlog;
    let summary = vehicle_sim::run(config, async {
        let _ = tokio::signal::ctrl_c().await;
    })
    .await
    .context("vehicle-sim")?;
    tracing::info!(
        "stopped at t = {:.2} s: {} frames in, {} bad datagrams, {} setpoints rejected",
        summary.sim_time,
        summary.link.frames_in,
        summary.link.bad_datagrams,
        summary.counters.setpoints_rejected
    );
    Ok(())
}
