//! The quadrotor of Zuo's paper (Section 2, eqs. 1-7) as a library of its own: pure functions
//! and state machines with no I/O, no clock and no MAVLink, which the simulator (vehicle-sim),
//! the offboard's in-process reproduction and the Python package all step.
//!
//! - [`airframe`]: the airframe's parameters (Table 1 and PX4's two quadrotors, embedded) with
//!   units, loaded from TOML and validated; the thrust curve, motor lag, drag, wind and gusts,
//!   sensor noise.
//! - [`model`]: the model a controller shares with the plant: `W` of eq. (2), its inverse and
//!   derivative, the gyroscopic torque (6), the mixer (5)/(7) and its inverse.
//! - [`frames`]: ENU/FLU (the paper's frames) <-> NED/FRD (MAVLink's), and local metres <->
//!   degrees: the only place frames are converted (the `protocol` crate re-exports it whole).
//! - [`state`]: the plant's state and its derivative; [`VehicleState`], the state as measured.
//! - [`dynamics`]: eqs. (1)-(7) as `derivative(state, rotor commands, airframe, wind)`.
//! - [`integrator`]: fixed-step RK4 with a unit quaternion.
//! - [`ground`]: solid ground: resting, touchdown, hard impact.
//! - [`disturbance`]: a seeded generator, gusts, the noise on the measured state.
//! - [`Plant`]: state + airframe + gusts + ground, stepped by a caller-owned clock.
//! - [`sensors`]: IMU, magnetometer, barometer and GPS readings, and their failures (off,
//!   stuck, wrong).
//! - [`Body`]: a plant with its sensors, the one pairing every user shares.

pub mod airframe;
pub mod body;
pub mod disturbance;
pub mod dynamics;
pub mod frames;
pub mod ground;
pub mod integrator;
pub mod model;
mod plant;
pub mod sensors;
pub mod state;

pub use airframe::{Airframe, Px4Sensors, SensorNoise};
pub use body::Body;
pub use disturbance::{Gusts, Rng, StateNoise};
pub use dynamics::derivative;
pub use ground::{Contact, Ground};
pub use plant::Plant;
pub use state::{Derivative, State, VehicleState};

use std::path::PathBuf;

/// Errors of the `plant` crate: an airframe that cannot be used. Each keeps its cause as its
/// `source`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An airframe value is unusable (the message names the field).
    #[error("airframe: {0}")]
    Airframe(String),
    /// An airframe's TOML does not parse (unknown key, wrong type, syntax).
    #[error("airframe: {0}")]
    AirframeToml(#[from] toml::de::Error),
    /// An airframe file could not be read or is unusable.
    #[error("{}: {source}", path.display())]
    AirframeFile {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: Box<Error>,
    },
    /// A file could not be read.
    #[error("{what}: {source}")]
    Io {
        /// What was being done (`read`).
        what: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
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
