//! `offboard`: Zuo's PD + tracking-differentiator controller, and the paper's Section 5.
//!
//! - [`trajectory`]: the Section 5 rectangle (`fsg`), hover, and the [`trajectory::Trajectory`]
//!   trait.
//! - [`law`]: position law (9), attitude commands (14)/(17), thrust (13), TD (21), torque law
//!   (22), algorithm A (20) — pure math.
//! - [`controller`]: the laws composed as Fig. 2 with the mixer inverse; the divergence rule.
//! - [`reproduce`]: the closed loop of Section 5 in one process on `vehicle-sim`'s plant.
//! - [`report`], [`plot`]: figures, CSV, and Fig. 3 as PNG/SVG.

pub mod controller;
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
