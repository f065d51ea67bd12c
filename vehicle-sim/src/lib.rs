//! `vehicle-sim`: a simulated quadrotor (Zuo, Section 2, eqs. 1-7).
//!
//! - [`plant`]: the rigid-body and rotor model as pure functions, the mixer, RK4, the ground.

pub mod plant;
