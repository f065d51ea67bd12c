//! The paper's control laws, each a small pure type: no I/O, no clock (the caller passes `h`).
//!
//! - [`position`]: position law (9) (reading note 1), attitude commands (14)/(17), thrust (13).
//! - [`td`]: the third-order tracking differentiator (21).
//! - [`attitude`]: the torque law (22) and "algorithm A", law (20).

pub mod attitude;
pub mod position;
pub mod td;

pub use attitude::AttitudeLaw;
pub use position::PositionLaw;
pub use td::TrackingDifferentiator;
