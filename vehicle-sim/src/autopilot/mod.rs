//! PX4-like onboard loops, standing in for a real autopilot's (DESIGN.md): attitude P on the
//! quaternion error feeding a rate PID ([`attitude`]); position P feeding a velocity PID and a
//! thrust vector ([`position`]); prioritised control allocation ([`allocation`]). Pure: the
//! caller passes the state and `dt`.

pub mod allocation;
pub mod attitude;
pub mod position;

pub use allocation::allocate;
pub use attitude::{AttitudeController, AttitudeGains, AttitudeTarget};
pub use position::{PositionController, PositionGains, PositionTarget};
