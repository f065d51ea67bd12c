//! `vehicle-sim`: a simulated quadrotor (Zuo, Section 2, eqs. 1-7).
//!
//! - [`autopilot`]: PX4-like attitude/rate and position/velocity loops.
//! - [`plant`]: the rigid-body and rotor model as pure functions, the mixer, RK4, the ground.

pub mod autopilot;
pub mod plant;
