//! `vehicle-sim`: a simulated quadrotor (Zuo, Section 2, eqs. 1-7) that speaks MAVLink 2 over
//! UDP like a PX4 SITL vehicle.
//!
//! - [`autopilot`]: PX4-like attitude/rate and position/velocity loops.
//! - [`battery`]: a LiPo battery drained by the rotors' power (for BATTERY_STATUS, SYS_STATUS and
//!   the low-battery failsafe).
//! - [`home`]: the local origin on the Earth (local <-> latitude/longitude).
//! - [`mission`]: missions (items, validation, flying them, RTL); the transfer protocol is the
//!   server's.
//! - [`params`]: every tunable and the PARAM-protocol table.
//! - [`simulator`]: the plant crate's body (plant and sensors) on the ground, the battery, the
//!   sensors' and the battery's injected failures:
//!   rotor commands in, the truth and the measurements out; no modes, no MAVLink.
//! - [`stack`]: the flight stack that imitates PX4 (commander, navigator, failsafe, loops),
//!   each part with its own state: measurements in, rotor commands out.
//! - [`vehicle`]: the simulator flown by the stack, without I/O.
//! - [`server`]: the MAVLink endpoint (link, dispatch, commands, streams, real time / lockstep).
//! - [`swarm`]: several vehicles in one process (`--count`), their ports and one clock.
//! - [`hil`]: the simulator flown by real PX4 SITL over its simulator interface
//!   (`--flight-stack px4`: TCP 4560 + i, HIL_SENSOR in lockstep, HIL_ACTUATOR_CONTROLS).
//! - [`ulog`]: the flight log (ULog, one file for each arm-to-disarm), without I/O.
//! - [`view`]: the live view in the browser (`--view`) and `.tlog` replays, served read-only.
//!
//! The binary (`main.rs`, feature `cli`) parses arguments and calls [`swarm::run`]; the library
//! knows nothing of the command line.

pub mod autopilot;
pub mod battery;
pub mod failure;
pub mod geofence;
pub mod hil;
pub mod home;
pub mod mission;
pub mod params;
pub mod server;
pub mod simulator;
pub mod stack;
pub mod store;
pub mod swarm;
pub mod ulog;
pub mod vehicle;
pub mod view;

pub use home::Home;
use params::Settings;
use std::future::Future;
use std::net::SocketAddr;

pub use server::{Server, Summary};

/// Errors of the `vehicle-sim` library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A configuration value is unusable.
    #[error("configuration: {0}")]
    Config(String),
    /// The shared protocol layer failed (bind, airframe file).
    #[error(transparent)]
    Protocol(#[from] protocol::Error),
    /// An airframe is unusable (the plant's words).
    #[error(transparent)]
    Airframe(#[from] plant::Error),
    /// The data folder: a file that does not load (named with its line), or the disk.
    #[error(transparent)]
    Store(#[from] store::StoreError),
}

/// How to run one vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// Instance `i`: system id `1 + i`, ports `14580 + i` / `14540 + i` by default.
    pub instance: u8,
    /// Local address (default `0.0.0.0:14580+i`).
    pub bind: SocketAddr,
    /// Always streamed to (default `127.0.0.1:14540+i` and `127.0.0.1:14550`).
    pub remotes: Vec<SocketAddr>,
    /// MAVLink system id (default `1 + i`).
    pub system_id: u8,
    /// MAVLink component id (1, autopilot).
    pub component_id: u8,
    /// Airframe, gains, mode logic, physics rate.
    pub settings: Settings,
    /// Simulated time advances only with setpoints.
    pub lockstep: bool,
    /// Home position (the local origin).
    pub home: Home,
    /// Record every frame received and sent to this `.tlog`.
    pub tlog: Option<std::path::PathBuf>,
    /// MAVLink 2 signing: sign everything, accept only signed frames (`--signing-key`).
    pub signing_key: Option<protocol::signing::SigningKey>,
    /// Several frames a datagram (what one wake-up sends to an address goes out together, as
    /// PX4 does); `false`: one frame a datagram (`--one-frame-per-datagram`).
    pub batch: bool,
    /// Lockstep: how long to poll awake for the next setpoint after answering one. Zero by
    /// default (a vehicle sharing a runtime with other tasks must not hold its thread); the
    /// `vehicle-sim` binary of one vehicle, alone on its thread, uses [`server::LOCKSTEP_SPIN`].
    pub lockstep_spin: std::time::Duration,
    /// Real time: the timer wakes the plant at most this often, in simulated time (default
    /// 40 ms; at `--speed N`, every 40 / N ms of wall time). Messages that
    /// fall due in between go out together at the next wake-up, each stamped with its own
    /// simulated time; a received setpoint is still taken at once, at the simulated time it
    /// arrives. `--tick-ms 1` wakes at every physics step (PX4 SITL-like, 1 kHz wake-ups).
    pub tick: std::time::Duration,
    /// The data folder: parameters, mission, geofence, rally points and the signing timestamp
    /// kept across restarts ([`store`]); `None` keeps nothing.
    pub data_dir: Option<std::path::PathBuf>,
    /// A file of the data folder that does not load is moved aside (`NAME.bad`) and its
    /// defaults used, instead of refusing to start.
    pub reset_bad_data: bool,
    /// Every write to the data folder waits this long first, as a slow disk would (tests; zero
    /// by default).
    pub data_write_delay: std::time::Duration,
    /// Says at start, at INFO, where the vehicle listens and streams (a swarm says it once for
    /// all its vehicles instead, unless verbose).
    pub announce: bool,
}

impl Config {
    /// The PX4 SITL defaults for instance `i`.
    pub fn for_instance(i: u8) -> Self {
        Self {
            instance: i,
            bind: protocol::ports::vehicle_bind(i),
            remotes: protocol::ports::vehicle_remotes(i).to_vec(),
            system_id: i.saturating_add(1),
            component_id: 1,
            settings: Settings::default(),
            lockstep: false,
            home: Home::default(),
            tlog: None,
            signing_key: None,
            batch: true,
            lockstep_spin: std::time::Duration::ZERO,
            tick: std::time::Duration::from_millis(40),
            data_dir: None,
            reset_bad_data: false,
            data_write_delay: std::time::Duration::ZERO,
            announce: true,
        }
    }

    /// Checks the configuration is usable.
    pub fn validate(&self) -> Result<(), Error> {
        if self.system_id == 0 {
            return Err(Error::Config("system id 0 is the broadcast id".into()));
        }
        let hz = self.settings.simulation.physics_hz;
        if !(hz.is_finite() && (100.0..=100_000.0).contains(&hz)) {
            return Err(Error::Config(format!(
                "physics rate {hz} Hz outside [100, 100000]"
            )));
        }
        let h = &self.home;
        if !(h.latitude.abs() <= 89.0 && h.longitude.abs() <= 180.0 && h.altitude.is_finite()) {
            return Err(Error::Config(format!("home {h:?} is not on the Earth")));
        }
        let speed = self.settings.simulation.speed;
        let range = protocol::sim_params::SPEED_RANGE;
        if !(speed.is_finite() && range.contains(&speed)) {
            return Err(Error::Config(format!(
                "speed {speed}: expected {} to {}",
                range.start(),
                range.end()
            )));
        }
        if self.lockstep && speed != 1.0 {
            return Err(Error::Config(
                "--speed is for real time; lockstep already runs as fast as its setpoints come"
                    .into(),
            ));
        }
        self.settings.airframe.validate()?;
        Ok(())
    }
}

/// Binds and runs one vehicle until `shutdown` completes.
pub async fn run(config: Config, shutdown: impl Future) -> Result<Summary, Error> {
    Server::bind(config).await?.run(shutdown).await
}
