//! What `vehicle-sim` and `offboard` share.
//!
//! - [`frames`]: ENU/FLU (the paper's frames) <-> NED/FRD (MAVLink's), the only place frames are
//!   converted.
//! - [`airframe`]: airframe parameters (paper, Table 1) with units; TOML load and validation.
//! - [`connection`]: `udpin:`/`udpout:`/`tcpout:`/`serial:` addresses and one connection type.
//! - [`link`]: the UDP socket, MAVLink 2 codec, peer table and bad-input counters.
//! - [`mode`]: PX4 flight modes and their `custom_mode` encoding.
//! - [`setpoint`]: validated setpoints and their MAVLink messages.
//! - [`telemetry`]: the vehicle state a controller sees, in the paper's frames.

pub mod airframe;
pub mod connection;
pub mod frames;
pub mod link;
pub mod mode;
pub mod setpoint;
pub mod telemetry;

pub use mavlink;

pub use airframe::Airframe;
pub use telemetry::VehicleState;

/// Errors of the `protocol` crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An airframe file or value is unusable.
    #[error("airframe: {0}")]
    Airframe(String),
    /// The link could not be set up.
    #[error("link: {0}")]
    Link(String),
}
