//! `vehicle-sim`: parse arguments, start logging, run the vehicle (or a swarm) until Ctrl-C;
//! the library knows nothing of the command line.

use anyhow::{Context, Result};
use clap::Parser;
use protocol::Airframe;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;
use vehicle_sim::swarm::Plan;
use vehicle_sim::Config;
use vehicle_sim::Home;

mod cli_view;

#[derive(Parser, Debug)]
#[command(
    name = "vehicle-sim",
    version = protocol::cli::VERSION,
    about = "A simulated quadrotor speaking MAVLink 2 over UDP like a PX4 SITL vehicle",
    args_conflicts_with_subcommands = true
)]
struct Args {
    #[command(subcommand)]
    command: Option<Sub>,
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
    /// Airframe: an embedded one by name (`zuo-table1`, the paper's Table 1, the default;
    /// `px4-sih-quadx`, PX4's SIH plant; `px4-none-iris`, PX4 SITL's Iris) or a TOML file.
    #[arg(long)]
    airframe: Option<String>,
    /// Plant integration rate, Hz.
    #[arg(long, default_value_t = 1000.0)]
    physics_hz: f64,
    /// Lockstep: simulated time advances only as setpoints arrive (SIM_LOCKSTEP_DT each).
    #[arg(long)]
    lockstep: bool,
    /// Real time N times faster (or slower) than the wall clock, as PX4's PX4_SIM_SPEED_FACTOR:
    /// physics, streams, HEARTBEAT, failsafes, missions and the protocol timeouts all run on
    /// simulated time (SIM_SPEED). A client's own timeouts do not: see the README. With
    /// --flight-stack px4, the pace PX4's lockstep is held to.
    #[arg(long, default_value_t = 1.0, value_name = "N")]
    speed: f64,
    /// Lockstep, one vehicle: poll awake for the next setpoint at most US microseconds after an
    /// answer, less when polling wins nothing (a busy machine); 0: plain blocking reads.
    #[arg(long, value_name = "US", default_value_t = 100)]
    lockstep_spin_us: u64,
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
    /// Send every frame in its own datagram (default: what one wake-up sends to an address goes
    /// in one datagram, as PX4 does; for a tool that reads only a datagram's first frame).
    #[arg(long)]
    one_frame_per_datagram: bool,
    /// Real time: wake the plant at most every MS milliseconds of simulated time (wall time at
    /// --speed 1); what falls due in between goes out together, each stamped with its own time.
    #[arg(long, value_name = "MS", default_value_t = 40.0)]
    tick_ms: f64,
    /// Vehicles in this process: instances i .. i+N-1, each its own socket (bind port + j),
    /// system id and streams (see --remote-base-port), one clock.
    #[arg(long, default_value_t = 1)]
    count: u16,
    /// Instance k streams to 127.0.0.1:(this + k) (default 14540, PX4's; given, it applies even
    /// with --no-default-remotes). PX4's rule meets the bind ports from instance 40 on; past
    /// that, move it (e.g. 24540). A clash is refused.
    #[arg(long)]
    remote_base_port: Option<u16>,
    /// A swarm's vehicles start this far apart, east, m (each its own home and local frame).
    #[arg(long, default_value_t = 2.0)]
    spacing: f64,
    /// What the vehicle keeps across restarts (parameters, mission, geofence, rally points,
    /// signing timestamp), as PX4 SITL keeps its working directory: instance i in DIR/i.
    /// `none` keeps nothing.
    #[arg(long, value_name = "DIR", default_value = "vehicle-sim-data")]
    data_dir: String,
    /// A file of the data folder that does not load is moved aside (NAME.bad) and its defaults
    /// used (without this, the vehicle refuses to start and names the file and line).
    #[arg(long)]
    reset_bad_data: bool,
    /// Every write to the data folder waits MS first, as a slow disk would (for tests of what
    /// is acknowledged when; 0 by default).
    #[arg(long, value_name = "MS", default_value_t = 0)]
    data_write_delay_ms: u64,
    /// Serve a live view of every vehicle of the process in the browser at ADDR (e.g.
    /// 127.0.0.1:8080; port 0: the system chooses). The URL is printed on stdout. Read-only.
    #[arg(long, value_name = "ADDR")]
    view: Option<SocketAddr>,
    /// Start afresh: remove each instance's stored parameters, mission, geofence and rally
    /// points from its data folder first (not its flight logs, nor its signing timestamp), and
    /// say what was removed.
    #[arg(long)]
    reset: bool,
    /// With --reset: remove the flight logs (log/) too.
    #[arg(long, requires = "reset")]
    reset_logs: bool,
    /// Say more: in a swarm, each vehicle's own lines at start and stop.
    #[arg(long, short = 'v')]
    verbose: bool,
    /// Who flies the plant: `builtin`, the flight stack that imitates PX4 with its own MAVLink
    /// endpoint (UDP 14580 + i); or `px4`, real PX4 SITL firmware over its simulator interface
    /// (`PX4_SIM_MODEL=none_iris`): instance i listens on TCP --sim-port-base + i for PX4's
    /// simulator_mavlink, and PX4 serves MAVLink on its own ports.
    #[arg(long, value_enum, default_value_t = FlightStack::Builtin)]
    flight_stack: FlightStack,
    /// With --flight-stack px4: PX4's instance i connects to TCP port BASE + i (PX4's 4560).
    #[arg(long, value_name = "BASE", default_value_t = vehicle_sim::hil::SIM_PORT_BASE)]
    sim_port_base: u16,
}

/// Who flies the plant.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum FlightStack {
    /// vehicle-sim's own flight stack and MAVLink endpoint.
    Builtin,
    /// PX4 SITL over its simulator interface (TCP, HIL_SENSOR / HIL_ACTUATOR_CONTROLS).
    Px4,
}

#[derive(clap::Subcommand, Debug)]
enum Sub {
    /// Replay a .tlog in the browser (ours, the offboard's --tlog, MAVProxy's, QGC's).
    View(cli_view::ViewArgs),
    /// Print a shell's completion script (e.g. `vehicle-sim completions bash >
    /// /etc/bash_completion.d/vehicle-sim`).
    Completions {
        /// bash, zsh, fish, elvish or powershell.
        shell: clap_complete::Shell,
    },
    /// Print the manual page (roff; `vehicle-sim man | man -l -`).
    Man,
    /// Print the PX4 parameters that make PX4's mixer match an airframe, as the
    /// PX4_PARAM_<NAME>=<value> variables PX4's SITL start script reads (`env $(vehicle-sim
    /// px4-params --airframe zuo-table1) bin/px4 ...`).
    Px4Params {
        /// An embedded airframe's name or a TOML file.
        #[arg(long, default_value = "zuo-table1")]
        airframe: String,
    },
}

fn parse_home(s: &str) -> Result<Home, String> {
    let v = protocol::cli::parse_numbers(s, &[3]).map_err(|e| format!("LAT,LON,ALT: {e}"))?;
    match v.as_slice() {
        [lat, lon, alt] => Ok(Home {
            latitude: *lat,
            longitude: *lon,
            altitude: *alt,
        }),
        _ => Err("expected LAT,LON,ALT".into()),
    }
}

fn main() -> Result<()> {
    protocol::cli::init_tracing("info");
    let mut args = Args::parse();
    match args.command.take() {
        Some(Sub::View(v)) => return protocol::cli::runtime(1, 0)?.block_on(cli_view::run(v)),
        Some(Sub::Completions { shell }) => {
            // Into a buffer first: the generator panics on a write error (a closed pipe).
            let (mut command, mut script) = (<Args as clap::CommandFactory>::command(), vec![]);
            clap_complete::generate(shell, &mut command, "vehicle-sim", &mut script);
            return Ok(std::io::Write::write_all(&mut std::io::stdout(), &script)?);
        }
        Some(Sub::Man) => {
            let man = clap_mangen::Man::new(<Args as clap::CommandFactory>::command());
            return Ok(man.render(&mut std::io::stdout())?);
        }
        Some(Sub::Px4Params { airframe }) => {
            let a = Airframe::named_or_load(&airframe).context("vehicle-sim px4-params")?;
            let lines: Vec<String> = protocol::px4_params::mixer_params(&a)
                .iter()
                .map(|p| p.env())
                .collect();
            let text = format!("{}\n", lines.join("\n"));
            return Ok(std::io::Write::write_all(
                &mut std::io::stdout(),
                text.as_bytes(),
            )?);
        }
        None => {}
    }
    let (view, verbose) = (args.view, args.verbose);
    let (stack, sim_port_base) = (args.flight_stack, args.sim_port_base);
    if stack == FlightStack::Px4 {
        anyhow::ensure!(
            !args.lockstep,
            "--flight-stack px4: PX4 answers each step itself (lockstep when its build has \
             it), so --lockstep does not apply; --speed sets the pace"
        );
    }
    let reset = args.reset.then_some(args.reset_logs);
    let plan = plan(args)?;
    let mut configs = plan.configs().context("vehicle-sim")?;
    if let Some(logs) = reset {
        for dir in configs.iter().filter_map(|c| c.data_dir.as_deref()) {
            let removed = vehicle_sim::store::reset(dir, logs).context("vehicle-sim --reset")?;
            tracing::info!("reset {}: {}", dir.display(), removed_words(&removed));
        }
    }
    if stack == FlightStack::Px4 {
        return protocol::cli::runtime(configs.len(), 0)?.block_on(run_px4(
            configs,
            sim_port_base,
            view,
        ));
    }
    if configs.len() > 1 {
        tracing::info!("{}", vehicle_sim::swarm::describe(&configs));
        for c in &mut configs {
            c.announce = verbose;
        }
    }
    // One vehicle: one thread (a datagram wakes the task that reads it directly). A swarm:
    // every core.
    protocol::cli::runtime(configs.len(), 0)?.block_on(run(configs, view, verbose))
}

/// What `--reset` removed, in words.
fn removed_words(removed: &[String]) -> String {
    if removed.is_empty() {
        "nothing was stored".into()
    } else {
        format!("removed {}", removed.join(", "))
    }
}

/// The swarm (of one, by default) the arguments describe.
fn plan(args: Args) -> Result<Plan> {
    let mut config = Config::for_instance(args.instance);
    if let Some(b) = args.bind {
        config.bind = b;
    }
    if let Some(s) = args.sysid {
        if args.count > 1 {
            anyhow::bail!("--sysid names one vehicle; a swarm's ids follow the instance (1 + i)");
        }
        config.system_id = s;
    }
    if let Some(p) = &args.airframe {
        config.settings.airframe = Airframe::named_or_load(p)?;
    }
    if let Some(h) = args.home {
        config.home = h;
    }
    config.settings.simulation.physics_hz = args.physics_hz;
    config.settings.simulation.lockstep_dt = args.lockstep_dt;
    config.settings.simulation.seed = args.seed;
    config.settings.simulation.speed = args.speed;
    config.signing_key = args
        .signing_key
        .as_deref()
        .map(protocol::signing::SigningKey::load)
        .transpose()?;
    config.lockstep = args.lockstep;
    anyhow::ensure!(
        args.tick_ms.is_finite() && (0.0..=100.0).contains(&args.tick_ms),
        "--tick-ms {}: expected 0..100",
        args.tick_ms
    );
    config.tick = Duration::from_secs_f64(args.tick_ms * 1e-3);
    if args.count == 1 {
        // Alone on its thread: poll awake for the next lockstep setpoint.
        config.lockstep_spin = Duration::from_micros(args.lockstep_spin_us)
            .min(vehicle_sim::server::LOCKSTEP_SPIN * 10);
    }
    config.batch = !args.one_frame_per_datagram;
    config.tlog = args.tlog;
    config.data_dir = (args.data_dir != "none").then(|| PathBuf::from(&args.data_dir));
    config.reset_bad_data = args.reset_bad_data;
    config.data_write_delay = Duration::from_millis(args.data_write_delay_ms);
    let mut shared_remotes = Vec::new();
    if !args.no_default_remotes {
        shared_remotes.push(SocketAddr::from(([127, 0, 0, 1], protocol::ports::GCS)));
    }
    shared_remotes.extend(args.remotes);
    Ok(Plan {
        first: config,
        count: args.count,
        remote_base: args
            .remote_base_port
            .or((!args.no_default_remotes).then_some(protocol::ports::OFFBOARD_BASE)),
        shared_remotes,
        spacing: args.spacing,
    })
}

/// `--flight-stack px4`: the simulators, each waiting for its PX4 instance.
async fn run_px4(configs: Vec<Config>, port_base: u16, view: Option<SocketAddr>) -> Result<()> {
    let hil = configs
        .into_iter()
        .map(|c| {
            vehicle_sim::hil::HilConfig::for_instance(c.instance, port_base, c.settings, c.home)
        })
        .collect();
    let mut hil = vehicle_sim::hil::Hil::bind(hil)
        .await
        .context("vehicle-sim --flight-stack px4")?;
    if let Some(addr) = view {
        serve_view(addr, hil.attach_view()).await?;
    }
    let summaries = hil
        .run(ctrl_c())
        .await
        .context("vehicle-sim --flight-stack px4")?;
    for s in &summaries {
        tracing::info!(
            "instance {} stopped: {} connections, {} motor commands, {} refused",
            s.instance,
            s.connections,
            s.actuator_messages,
            s.refused
        );
    }
    Ok(())
}

/// Serves the live view of `board` at `addr` (the URL goes to stdout).
async fn serve_view(
    addr: SocketAddr,
    board: std::sync::Arc<vehicle_sim::view::Board>,
) -> Result<()> {
    let feed = vehicle_sim::view::live::Feed::new(board);
    cli_view::serve(addr, vehicle_sim::view::http::Source::Live(feed)).await
}

/// Completes on Ctrl-C (SIGINT).
async fn ctrl_c() {
    let _ = tokio::signal::ctrl_c().await;
}

async fn run(configs: Vec<Config>, view: Option<SocketAddr>, verbose: bool) -> Result<()> {
    let mut swarm = vehicle_sim::swarm::Swarm::bind(configs)
        .await
        .context("vehicle-sim")?;
    if let Some(addr) = view {
        serve_view(addr, swarm.attach_view()).await?;
    }
    let summaries = swarm.run(ctrl_c()).await.context("vehicle-sim")?;
    if summaries.len() == 1 || verbose {
        for summary in &summaries {
            tracing::info!(
                "stopped at t = {:.2} s: {} frames in, {} bad datagrams, {} setpoints rejected",
                summary.sim_time,
                summary.link.frames_in,
                summary.link.bad_datagrams,
                summary.counters.setpoints_rejected
            );
        }
    } else {
        tracing::info!("{}", vehicle_sim::swarm::stopped(&summaries));
    }
    Ok(())
}
