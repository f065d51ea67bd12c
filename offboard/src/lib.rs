//! `offboard`: Zuo's PD + tracking-differentiator controller, and the paper's Section 5.
//!
//! - [`trajectory`]: the Section 5 rectangle (`fsg`), hover, and the [`trajectory::Trajectory`]
//!   trait.
//! - [`law`]: position law (9), attitude commands (14)/(17), thrust (13), TD (21), torque law
//!   (22), algorithm A (20) — pure math.
//! - [`controller`]: the laws composed as Fig. 2 with the mixer inverse; the divergence rule.
//! - [`client`]: handshake, parameters, commands with ACKs and reasons, telemetry intake.
//! - [`fly`]: the flight over MAVLink (rotor-speed or attitude setpoints, lockstep or real time).
//! - [`demo`]: vehicle-sim and the offboard side by side over loopback UDP (the main job).
//! - [`reproduce`]: the closed loop of Section 5 in one process on `vehicle-sim`'s plant.
//! - [`report`], [`plot`]: figures, CSV, and Fig. 3 as PNG/SVG.

pub mod client;
pub mod controller;
pub mod demo;
pub mod fly;
pub mod law;
pub mod plot;
pub mod report;
pub mod reproduce;
pub mod trajectory;

pub use controller::{Controller, ControllerConfig, ControllerKind};

/// Errors of the `offboard` library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A configuration value is unusable.
    #[error("configuration: {0}")]
    Config(String),
    /// A value that must be finite is not; nothing was changed or sent.
    #[error("non-finite {0}")]
    NonFinite(&'static str),
    /// Writing a report, CSV or plot failed.
    #[error("report: {0}")]
    Report(String),
}

/// Why a flight ended early. Each has clear words; the binary maps them to exit codes.
#[derive(Debug, thiserror::Error)]
pub enum FlyError {
    /// No autopilot HEARTBEAT arrived.
    #[error("no HEARTBEAT from an autopilot at {address} within {seconds:.0} s (is the vehicle running, and is this the right address?)")]
    NoHeartbeat {
        /// The address tried.
        address: String,
        /// How long we waited.
        seconds: f64,
    },
    /// The vehicle refused (or never acknowledged) a step of the flight.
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
    #[error("link: {0}")]
    Link(String),
    /// No usable airframe.
    #[error("airframe: {0}")]
    Airframe(String),
    /// Controller configuration or output.
    #[error(transparent)]
    Controller(#[from] Error),
}
