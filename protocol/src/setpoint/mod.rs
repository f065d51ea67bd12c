//! Validated setpoints, in the paper's frames, and their MAVLink messages: the types and
//! limits here, one codec a message family in [`attitude`], [`rotors`] and [`position`].
//!
//! The vehicle decodes with `*_from_mavlink` (rejecting anything non-finite, out of range or
//! malformed as a whole); the offboard encodes with `*_to_mavlink`, which validates first, so
//! a non-finite setpoint never reaches the wire.

mod attitude;
mod position;
mod rotors;

pub use attitude::{attitude_from_mavlink, attitude_to_mavlink};
pub use position::{
    position_from_mavlink, position_target_from_mavlink, position_to_mavlink, BodySetpoint,
    PositionTarget,
};
pub use rotors::{rotors_from_mavlink, rotors_to_mavlink};

use nalgebra::UnitQuaternion;

pub use crate::frames::QUATERNION_TOLERANCE;

/// Largest accepted position setpoint component, m.
pub const MAX_POSITION: f64 = 10_000.0;
/// Largest accepted velocity setpoint component, m/s.
pub const MAX_VELOCITY: f64 = 50.0;
/// Largest accepted acceleration feed-forward component, m/s^2 (about 5 g).
pub const MAX_ACCELERATION: f64 = 50.0;
/// Largest accepted body-rate feed-forward component (and yaw rate), rad/s.
pub const MAX_BODY_RATE: f64 = 20.0;
/// Largest accepted yaw setpoint magnitude, rad (one turn either way).
pub const MAX_YAW: f64 = 2.0 * std::f64::consts::PI;

/// Why a setpoint was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetpointError {
    /// A used field is NaN or infinite.
    #[error("non-finite {0}")]
    NonFinite(&'static str),
    /// A used field is outside its range.
    #[error("{field} = {value} out of range [{min}, {max}]")]
    OutOfRange {
        /// Field name.
        field: &'static str,
        /// Value received.
        value: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// The quaternion is not unit within [`QUATERNION_TOLERANCE`].
    #[error("quaternion norm {0} is not 1 (within {QUATERNION_TOLERANCE})")]
    NonUnitQuaternion(f64),
    /// A `type_mask` or frame this vehicle does not fly.
    #[error("unsupported: {0}")]
    Unsupported(&'static str),
    /// A `coordinate_frame` PX4 does not take in this message (PX4's words).
    #[error("coordinate frame {0} unsupported")]
    Frame(u8),
}

/// SET_ATTITUDE_TARGET, validated: attitude and/or body rates, and normalised thrust.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeSetpoint {
    /// Commanded attitude, body FLU -> world ENU (`None`: rates only).
    pub attitude: Option<UnitQuaternion<f64>>,
    /// Body-rate feed-forward (or rate command when `attitude` is `None`), FLU, rad/s;
    /// `None` per ignored axis.
    pub body_rates: [Option<f64>; 3],
    /// Collective thrust as a fraction of `T_max = 4 b w_max^2`, in `[0, 1]`.
    pub thrust: f64,
}

/// HIL_ACTUATOR_CONTROLS, validated: `w_i / w_max` for rotors 1..4, each in `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorSetpoint {
    /// Normalised rotor speeds.
    pub normalized: [f64; 4],
}

/// SET_POSITION_TARGET_LOCAL_NED, validated, in ENU; `None` per ignored axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionSetpoint {
    /// m, ENU.
    pub position: [Option<f64>; 3],
    /// m/s, ENU.
    pub velocity: [Option<f64>; 3],
    /// Acceleration feed-forward, m/s^2, ENU.
    pub acceleration: [Option<f64>; 3],
    /// rad, ENU.
    pub yaw: Option<f64>,
    /// rad/s, about world up.
    pub yaw_rate: Option<f64>,
}

/// Any validated setpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setpoint {
    /// Attitude and thrust (flown by the onboard attitude loop).
    Attitude(AttitudeSetpoint),
    /// Rotor speeds applied directly.
    Rotors(RotorSetpoint),
    /// Position / velocity (flown by the onboard position loop).
    Position(PositionSetpoint),
}

fn finite(v: f64, name: &'static str) -> Result<f64, SetpointError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(SetpointError::NonFinite(name))
    }
}

fn in_range(v: f64, name: &'static str, min: f64, max: f64) -> Result<f64, SetpointError> {
    let v = finite(v, name)?;
    if v < min || v > max {
        return Err(SetpointError::OutOfRange {
            field: name,
            value: v,
            min,
            max,
        });
    }
    Ok(v)
}
