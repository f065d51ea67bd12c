//! `offboard`: Zuo's PD + tracking-differentiator controller, and the paper's Section 5.
//!
//! - [`trajectory`]: the Section 5 rectangle (`fsg`), hover, and the [`trajectory::Trajectory`]
//!   trait.
//! - [`law`]: position law (9), attitude commands (14)/(17), thrust (13), TD (21), torque law
//!   (22), algorithm A (20) — pure math.
//! - [`controller`]: the laws composed as Fig. 2 with the mixer inverse; the divergence rule.
//! - [`client`]: handshake, parameters, commands with ACKs and reasons, telemetry intake, and
//!   their [`client::ClientError`].
//! - [`scenario`]: one experiment in TOML, checked before anything runs.
//! - [`fly`]: the flight over MAVLink (rotor-speed or attitude setpoints, lockstep or real time).
//! - `demo` (feature `sim`): vehicle-sim and the offboard side by side over loopback UDP (the
//!   main job).
//! - [`reproduce`]: the closed loop of Section 5 in one process on the plant crate's [`plant::Body`]
//!   (no vehicle-sim).
//! - [`sweep`]: grids of scenario keys across cores, shards and their merge.
//! - [`report`], [`plot`]: figures, CSV, and Fig. 3 as PNG/SVG.
//!
//! The library knows nothing of the command line: the `offboard` binary (`main.rs` and `cli/`,
//! feature `cli`) parses arguments and calls it.

pub mod client;
pub mod controller;
#[cfg(feature = "sim")]
pub mod demo;
pub mod fly;
pub mod law;
pub mod plot;
pub mod report;
pub mod reproduce;
pub mod scenario;
pub mod sweep;
pub mod trajectory;

pub use controller::{Controller, ControllerConfig, Law};

/// Errors of the `offboard` library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A configuration value is unusable.
    #[error("configuration: {0}")]
    Config(String),
    /// One named setting is out of range: `key` as a scenario file spells it.
    #[error("{key}: {reason}")]
    Invalid {
        /// The key, e.g. `f` or `controller.f`.
        key: String,
        /// Why, with the value.
        reason: String,
    },
    /// A scenario file is unusable (its file, line and key are in the error).
    #[error(transparent)]
    Scenario(#[from] scenario::ScenarioError),
    /// A value that must be finite is not; nothing was changed or sent.
    #[error("non-finite {0}")]
    NonFinite(&'static str),
    /// Writing a report, CSV or plot failed.
    #[error("report: {0}")]
    Report(String),
}

impl Error {
    /// An [`Error::Invalid`].
    pub fn invalid(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::Invalid {
            key: key.into(),
            reason: reason.into(),
        }
    }
}

/// Exit code of a flight handed to the vehicle's failsafe after divergence (the flight itself
/// returns `Ok` with [`fly::FlightReport::divergence`] set, so its figures are still reported).
pub const EXIT_DIVERGED: u8 = 5;

/// Why a flight ended early. Each has clear words and its own exit code ([`FlyError::exit_code`]).
#[derive(Debug, thiserror::Error)]
pub enum FlyError {
    /// The client protocols failed: no HEARTBEAT, a command or parameter refused or never
    /// answered, no usable airframe, the link (its own words and exit code).
    #[error(transparent)]
    Client(#[from] client::ClientError),
    /// The vehicle did not do what a step of the flight needs (e.g. land).
    #[error("{what} refused by the vehicle: {reason}")]
    Refused {
        /// What we asked.
        what: String,
        /// Its answer.
        reason: String,
    },
    /// No usable telemetry within the timeout in flight: streaming stopped, LOITER requested.
    #[error(
        "telemetry lost for {seconds:.2} s: stopped streaming and asked the vehicle to LOITER"
    )]
    TelemetryLost {
        /// The timeout.
        seconds: f64,
    },
    /// The vehicle reported a non-finite state: streaming stopped.
    #[error("the vehicle reported a non-finite state: stopped streaming")]
    NonFiniteTelemetry,
    /// Ctrl-C in flight: LAND was commanded.
    #[error("interrupted: commanded LAND ({})", if *landed { "landed and disarmed" } else { "not confirmed landed before the timeout" })]
    Interrupted {
        /// Touchdown confirmed.
        landed: bool,
    },
    /// The link failed.
    #[error("link")]
    Link(#[from] protocol::Error),
    /// A setpoint failed validation; it was not sent.
    #[error("refusing to send a bad setpoint")]
    BadSetpoint(#[from] protocol::setpoint::SetpointError),
    /// Controller configuration or output.
    #[error(transparent)]
    Controller(#[from] Error),
    /// A flight's task of [`fly::fly_many`] panicked or was cancelled.
    #[error("a flight task failed: {0}")]
    Task(String),
    /// The in-process vehicle of `demo` could not start.
    #[cfg(feature = "sim")]
    #[error("vehicle-sim")]
    Simulator(#[from] vehicle_sim::Error),
}

impl FlyError {
    /// The documented exit code: 2 no heartbeat, 3 refused (or the airframe unavailable), 4 the
    /// link lost (telemetry, a command never answered, a socket error) or non-finite telemetry,
    /// 130 interrupted, 1 a bad configuration or setpoint of ours (and [`EXIT_DIVERGED`] for a
    /// diverged flight).
    pub fn exit_code(&self) -> u8 {
        match self {
            FlyError::Client(e) => e.exit_code(),
            FlyError::Refused { .. } => 3,
            FlyError::TelemetryLost { .. } | FlyError::NonFiniteTelemetry | FlyError::Link(_) => 4,
            FlyError::Interrupted { .. } => 130,
            FlyError::BadSetpoint(_) | FlyError::Controller(_) | FlyError::Task(_) => 1,
            #[cfg(feature = "sim")]
            FlyError::Simulator(_) => 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::error::Error as _;

    #[test]
    fn exit_codes_come_from_the_variant() {
        assert_eq!(
            FlyError::from(client::ClientError::NoHeartbeat {
                address: "udpout:127.0.0.1:1".into(),
                seconds: 1.0
            })
            .exit_code(),
            2
        );
        let no_ack = client::ClientError::NoAnswer {
            what: "arming".into(),
            seconds: 5.0,
        };
        assert_eq!(FlyError::from(no_ack).exit_code(), 4);
        let unpublished = client::ClientError::NoAirframe {
            param: "SIM_MASS".into(),
        };
        let e = FlyError::from(unpublished);
        assert_eq!(e.exit_code(), 3);
        assert!(e.to_string().contains("give --airframe FILE"), "{e}");
        let refused = FlyError::Refused {
            what: "arming".into(),
            reason: "diverged".into(),
        };
        assert_eq!(refused.exit_code(), 3, "the text plays no part");
        assert_eq!(FlyError::TelemetryLost { seconds: 0.5 }.exit_code(), 4);
        assert_eq!(FlyError::NonFiniteTelemetry.exit_code(), 4);
        assert_eq!(FlyError::Interrupted { landed: true }.exit_code(), 130);
        assert_eq!(FlyError::Controller(Error::NonFinite("x")).exit_code(), 1);
    }

    #[test]
    fn errors_keep_their_source() {
        let e = FlyError::from(protocol::Error::Closed);
        assert_eq!(
            e.source().map(|s| s.to_string()).as_deref(),
            Some("connection closed by the other end")
        );
        let bad = protocol::setpoint::SetpointError::NonFinite("thrust");
        let e = FlyError::from(bad);
        assert!(e.source().is_some_and(|s| s.to_string().contains("thrust")));
    }
}
