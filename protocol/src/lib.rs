//! What `vehicle-sim` and `offboard` share.
//!
//! - [`frames`]: ENU/FLU (the paper's frames) <-> NED/FRD (MAVLink's), local metres <-> degrees
//!   x 1e7: the only place frames are converted (the plant crate's module, re-exported whole).
//! - [`wire`]: MAVLink frames out of bytes (our own scanner: nothing inside a frame that fails
//!   its checksum is read), raw COMMAND_ACKs for commands the dialect cannot decode.
//! - [`signing`]: MAVLink 2 message signing: sign what we send, accept only what is signed.
//! - [`sim_params`]: the `SIM_*` parameters that carry the airframe, one table for both sides.
//! - `cli` (feature `cli`, for the binaries only): logging, the runtime choice, number lists.
//! - [`airframe`]: airframe parameters (paper, Table 1) with units; TOML load and validation
//!   (the plant crate's, re-exported).
//! - [`connection`]: `udpin:`/`udpout:`/`tcpout:`/`serial:` addresses and one connection type.
//! - [`failure`]: MAV_CMD_INJECT_FAILURE's units and types by PX4's names, one table for both sides.
//! - [`link`]: the UDP socket, MAVLink 2 codec, peer table and bad-input counters.
//! - [`mode`]: PX4 flight modes and their `custom_mode` encoding.
//! - [`model`]: the quadrotor model both sides share: `W` of eq. (2), its inverse and
//!   derivative, the gyroscopic torque (6), the mixer (5)/(7) and its inverse (the plant
//!   crate's, re-exported).
//! - [`peer`]: what a non-autopilot peer sends: its HEARTBEAT, COMMAND_LONG.
//! - [`ports`]: PX4 SITL's port rule (instance `i`: 14580 + i, 14540 + i, 14550).
//! - [`setpoint`]: validated setpoints and their MAVLink messages.
//! - [`state`]: the vehicle state a controller reads (from ODOMETRY), in the paper's frames.
//! - [`tlog`]: `.tlog` recording (both directions, written off the control loop).
//! - [`units`]: unit conversions of the wire (rotor speeds in rpm).

#[cfg(feature = "cli")]
pub mod cli;
pub mod connection;
pub mod failure;
pub mod link;
pub mod mode;
pub mod peer;
pub mod ports;
pub mod px4_params;
pub mod setpoint;
pub mod signing;
pub mod sim_params;
pub mod state;
pub mod tlog;
pub mod units;
pub mod wire;

pub use mavlink;

pub use plant::{airframe, frames, model};
pub use plant::{Airframe, Px4Sensors, SensorNoise, VehicleState};

/// Errors of the `protocol` crate. Each keeps its cause as its `source`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An airframe is unusable (the plant crate's error, with its words).
    #[error(transparent)]
    Airframe(#[from] plant::Error),
    /// A connection address does not parse.
    #[error("address {address:?}: {why} (expected udpin:HOST:PORT, udpout:HOST:PORT, tcpout:HOST:PORT or serial:DEV:BAUD)")]
    Address {
        /// What was given.
        address: String,
        /// What is wrong with it.
        why: String,
    },
    /// A socket, stream or device operation failed.
    #[error("{what}: {source}")]
    Io {
        /// What was being done (`bind 0.0.0.0:14580`, `tcpout:…`, `read`).
        what: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A serial device could not be set up.
    #[error("serial:{device}: could not set {baud} baud raw mode")]
    SerialSetup {
        /// The device path.
        device: String,
        /// The baud rate asked for.
        baud: u32,
    },
    /// The other end closed a stream connection.
    #[error("connection closed by the other end")]
    Closed,
    /// A signing key is unusable.
    #[error("signing key: {0}")]
    SigningKey(String),
}

impl Error {
    /// An I/O error with what was being done.
    pub fn io(what: impl Into<String>, source: std::io::Error) -> Self {
        Error::Io {
            what: what.into(),
            source,
        }
    }
}
