//! The MAVLink command protocol: COMMAND_LONG / COMMAND_INT -> a typed [`Command`]
//! ([`parse`], no side effects) -> carried out to an [`execute::Outcome`] -> exactly one
//! COMMAND_ACK (then the requested message, then the reason of a refusal).

mod execute;
pub mod failure;
pub mod parse;

pub use parse::RawCommand;
