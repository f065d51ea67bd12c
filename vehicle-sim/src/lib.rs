//! `vehicle-sim`: a simulated quadrotor (Zuo, Section 2, eqs. 1-7).
//!
//! - [`autopilot`]: PX4-like attitude/rate and position/velocity loops.
//! - [`plant`]: the rigid-body and rotor model as pure functions, the mixer, RK4, the ground.
//! - [`params`]: every tunable and the PARAM-protocol table.
//! - [`vehicle`]: plant + loops + the mode state machine, without I/O.

pub mod autopilot;
pub mod params;
pub mod plant;
pub mod vehicle;
