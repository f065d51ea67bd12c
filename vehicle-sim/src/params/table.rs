//! The PARAM protocol's table: each parameter's PX4 name, range, type, and how it reads and
//! writes the [`Settings`]; a write validated whole before anything changes.

use super::Settings;
use protocol::sim_params;

/// Whether parameter `name` is one PX4 types INT32 ([`ParamDef::int`]).
pub fn is_int(name: &str) -> bool {
    PARAMS.iter().any(|p| p.name == name && p.int)
}

/// One parameter: its name, range, and how to read and write it.
pub struct ParamDef {
    /// Up to 16 characters.
    pub name: &'static str,
    /// Smallest accepted value.
    pub min: f64,
    /// Largest accepted value.
    pub max: f64,
    /// Cannot be set while running.
    pub read_only: bool,
    /// PX4 types it INT32 (the rest are REAL32): it takes whole numbers only, and travels
    /// INT32, encoded bytewise as PX4 encodes it.
    pub int: bool,
    /// Reads the value.
    pub get: fn(&Settings) -> f64,
    /// Writes the value (already range-checked).
    pub set: fn(&mut Settings, f64),
}

macro_rules! param {
    ($name:literal, $min:expr, $max:expr, |$s:ident| $field:expr) => {
        ParamDef {
            name: $name,
            min: $min,
            max: $max,
            read_only: false,
            int: false,
            get: |$s| $field,
            set: |$s, v| $field = v,
        }
    };
    (int $name:literal, $min:expr, $max:expr, |$s:ident| $field:expr) => {
        ParamDef {
            int: true,
            ..param!($name, $min, $max, |$s| $field)
        }
    };
    ($name:literal, $min:expr, $max:expr, deg |$s:ident| $field:expr) => {
        ParamDef {
            name: $name,
            min: $min,
            max: $max,
            read_only: false,
            int: false,
            get: |$s| $field.to_degrees(),
            set: |$s, v| $field = v.to_radians(),
        }
    };
}

/// An airframe field as `protocol::sim_params` defines it (name, range, field).
macro_rules! airframe {
    ($p:path) => {
        ParamDef {
            name: $p.name,
            min: $p.min,
            max: $p.max,
            read_only: false,
            int: false,
            get: |s| ($p.get)(&s.airframe),
            set: |s, v| ($p.set)(&mut s.airframe, v),
        }
    };
}

/// The parameter table, in index order.
pub static PARAMS: &[ParamDef] = &[
    airframe!(sim_params::MASS),
    airframe!(sim_params::GRAVITY),
    airframe!(sim_params::ARM_LEN),
    airframe!(sim_params::ROTOR_INERT),
    airframe!(sim_params::IXX),
    airframe!(sim_params::IYY),
    airframe!(sim_params::IZZ),
    airframe!(sim_params::KF),
    airframe!(sim_params::KM),
    airframe!(sim_params::W_MAX),
    airframe!(sim_params::MOTOR_TAU),
    airframe!(sim_params::DRAG),
    airframe!(sim_params::WIND_E),
    airframe!(sim_params::WIND_N),
    airframe!(sim_params::WIND_U),
    airframe!(sim_params::GUST_STD),
    airframe!(sim_params::GUST_TAU),
    airframe!(sim_params::NOISE_POS),
    airframe!(sim_params::NOISE_VEL),
    airframe!(sim_params::NOISE_ATT),
    airframe!(sim_params::NOISE_RATE),
    airframe!(sim_params::LAYOUT),
    airframe!(sim_params::THR_CURVE),
    airframe!(sim_params::ANG_DRAG),
    airframe!(sim_params::NOISE_TAU),
    ParamDef {
        name: "SIM_PHYS_HZ",
        min: 100.0,
        max: 100_000.0,
        read_only: true,
        int: false,
        get: |s| s.simulation.physics_hz,
        set: |s, v| s.simulation.physics_hz = v,
    },
    ParamDef {
        name: "SIM_LOCKSTEP",
        min: 0.0,
        max: 1.0,
        read_only: true,
        int: true,
        get: |s| if s.simulation.lockstep { 1.0 } else { 0.0 },
        set: |s, v| s.simulation.lockstep = v > 0.5,
    },
    param!("SIM_LOCKSTEP_DT", 1e-4, 1.0, |s| s.simulation.lockstep_dt),
    ParamDef {
        name: "SIM_SPEED",
        min: *protocol::sim_params::SPEED_RANGE.start(),
        max: *protocol::sim_params::SPEED_RANGE.end(),
        read_only: true,
        int: false,
        get: |s| s.simulation.speed,
        set: |s, v| s.simulation.speed = v,
    },
    param!("SIM_IMPACT_SPD", 0.1, 100.0, |s| s
        .simulation
        .hard_impact_speed),
    param!("SIM_IDLE_FRAC", 0.0, 0.5, |s| s.navigation.idle_fraction),
    param!("COM_OF_LOSS_T", 0.05, 60.0, |s| s
        .navigation
        .offboard_loss_timeout),
    param!("COM_DISARM_LAND", 0.0, 60.0, |s| s
        .navigation
        .disarm_after_land),
    param!("MIS_TAKEOFF_ALT", 0.5, 100.0, |s| s
        .navigation
        .takeoff_altitude),
    param!("MPC_TKO_SPEED", 0.1, 10.0, |s| s.navigation.takeoff_speed),
    param!("MPC_XY_CRUISE", 0.1, 50.0, |s| s.navigation.cruise_speed),
    param!("BAT1_CAPACITY", 1.0, 1e6, |s| s.battery.capacity_mah),
    param!(int "BAT1_N_CELLS", 1.0, 14.0, |s| s.battery.cells),
    param!("BAT1_V_CHARGED", 3.0, 5.0, |s| s.battery.v_charged),
    param!("BAT1_V_EMPTY", 2.5, 4.0, |s| s.battery.v_empty),
    param!("BAT1_R_INTERNAL", 0.0, 1.0, |s| s.battery.r_internal),
    param!("BAT_LOW_THR", 0.0, 0.5, |s| s.battery.low_threshold),
    param!("BAT_CRIT_THR", 0.0, 0.5, |s| s.battery.critical_threshold),
    param!("BAT_EMERGEN_THR", 0.0, 0.5, |s| s
        .battery
        .emergency_threshold),
    param!(int "COM_LOW_BAT_ACT", 0.0, 3.0, |s| s.low_battery_action),
    param!(int "SDLOG_MODE", 0.0, 2.0, |s| s.log_mode),
    param!(int "SYS_FAILURE_EN", 0.0, 1.0, |s| s.safety.failure_injection),
    param!("FLW_TGT_HT", 8.0, 1000.0, |s| s.follow.height),
    param!("FLW_TGT_DST", 1.0, 1000.0, |s| s.follow.distance),
    param!("FLW_TGT_FA", -180.0, 180.0, |s| s.follow.angle_deg),
    param!(int "FLW_TGT_ALT_M", 0.0, 2.0, |s| s.follow.altitude_mode),
    param!("FLW_TGT_MAX_VEL", 0.0, 20.0, |s| s.follow.max_velocity),
    param!("FLW_TGT_RS", 0.0, 1.0, |s| s.follow.responsiveness),
    param!(int "CA_FAILURE_MODE", 0.0, 2.0, |s| s.safety.motor_failure_mode),
    param!(int "GF_ACTION", 0.0, 5.0, |s| s.safety.geofence_action),
    param!("GF_MAX_HOR_DIST", 0.0, 10_000.0, |s| s.safety.max_distance),
    param!("GF_MAX_VER_DIST", 0.0, 10_000.0, |s| s.safety.max_height),
    param!(int "RTL_TYPE", 0.0, 5.0, |s| s.safety.rtl_type),
    param!("SIM_BAT_EFF", 0.1, 1.0, |s| s.battery.efficiency),
    param!("SIM_BAT_AVIONICS", 0.0, 10.0, |s| s.battery.avionics_a),
    param!("RTL_RETURN_ALT", 1.0, 500.0, |s| s
        .navigation
        .rtl_return_altitude),
    param!("MPC_LAND_SPEED", 0.1, 5.0, |s| s.navigation.land_speed),
    param!("MPC_XY_P", 0.0, 10.0, |s| s.position.position_p.x),
    param!("MPC_Z_P", 0.0, 10.0, |s| s.position.position_p.z),
    param!("MPC_XY_VEL_P_ACC", 0.0, 20.0, |s| s.position.velocity_p.x),
    param!("MPC_XY_VEL_I_ACC", 0.0, 20.0, |s| s.position.velocity_i.x),
    param!("MPC_XY_VEL_D_ACC", 0.0, 5.0, |s| s.position.velocity_d.x),
    param!("MPC_Z_VEL_P_ACC", 0.0, 20.0, |s| s.position.velocity_p.z),
    param!("MPC_Z_VEL_I_ACC", 0.0, 20.0, |s| s.position.velocity_i.z),
    param!("MPC_Z_VEL_D_ACC", 0.0, 5.0, |s| s.position.velocity_d.z),
    param!("MPC_XY_VEL_MAX", 0.1, 50.0, |s| s.position.xy_vel_max),
    param!("MPC_Z_VEL_MAX_UP", 0.1, 20.0, |s| s.position.z_vel_max_up),
    param!("MPC_Z_VEL_MAX_DN", 0.1, 20.0, |s| s.position.z_vel_max_down),
    param!("MPC_TILTMAX_AIR", 1.0, 89.0, deg | s | s.position.tilt_max),
    param!("MC_ROLL_P", 0.0, 50.0, |s| s.attitude.attitude_p.x),
    param!("MC_PITCH_P", 0.0, 50.0, |s| s.attitude.attitude_p.y),
    param!("MC_YAW_P", 0.0, 50.0, |s| s.attitude.attitude_p.z),
    param!("MC_ROLLRATE_P", 0.0, 500.0, |s| s.attitude.rate_p.x),
    param!("MC_ROLLRATE_I", 0.0, 500.0, |s| s.attitude.rate_i.x),
    param!("MC_ROLLRATE_D", 0.0, 5.0, |s| s.attitude.rate_d.x),
    param!("MC_PITCHRATE_P", 0.0, 500.0, |s| s.attitude.rate_p.y),
    param!("MC_PITCHRATE_I", 0.0, 500.0, |s| s.attitude.rate_i.y),
    param!("MC_PITCHRATE_D", 0.0, 5.0, |s| s.attitude.rate_d.y),
    param!("MC_YAWRATE_P", 0.0, 500.0, |s| s.attitude.rate_p.z),
    param!("MC_YAWRATE_I", 0.0, 500.0, |s| s.attitude.rate_i.z),
    param!("MC_YAWRATE_D", 0.0, 5.0, |s| s.attitude.rate_d.z),
    param!(
        "MC_ROLLRATE_MAX",
        1.0,
        3000.0,
        deg | s | s.attitude.rate_max.x
    ),
    param!(
        "MC_PITCHRATE_MAX",
        1.0,
        3000.0,
        deg | s | s.attitude.rate_max.y
    ),
    param!(
        "MC_YAWRATE_MAX",
        1.0,
        3000.0,
        deg | s | s.attitude.rate_max.z
    ),
    param!("LNDMC_Z_VEL_MAX", 0.01, 10.0, |s| s.land.z_vel_max),
    param!("LNDMC_XY_VEL_MAX", 0.01, 20.0, |s| s.land.xy_vel_max),
    param!("LNDMC_ROT_MAX", 1.0, 360.0, deg | s | s.land.rot_max),
    param!("LNDMC_TRIG_TIME", 0.1, 10.0, |s| s.land.trigger_time),
    param!("LNDMC_LOW_T_THR", 0.05, 0.9, |s| s.land.low_thrust),
];

/// Why a parameter write was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// No such parameter.
    #[error("unknown parameter {0}")]
    Unknown(String),
    /// Fixed at start-up.
    #[error("{0} is read-only")]
    ReadOnly(&'static str),
    /// NaN or infinite.
    #[error("{0}: value must be finite")]
    NonFinite(&'static str),
    /// Outside `[min, max]`.
    #[error("{name}: {value} outside [{min}, {max}]")]
    OutOfRange {
        /// Parameter.
        name: &'static str,
        /// Value refused.
        value: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// The result would be an unusable airframe.
    #[error("{0}")]
    Invalid(String),
}

/// Index of a parameter by name.
pub fn index_of(name: &str) -> Option<usize> {
    PARAMS.iter().position(|p| p.name == name)
}

impl Settings {
    /// Value of parameter `i`.
    pub fn get(&self, i: usize) -> Option<f64> {
        PARAMS.get(i).map(|p| (p.get)(self))
    }

    /// Writes parameter `name`, validating it and the resulting airframe; on error nothing
    /// changes. Returns the parameter's index.
    pub fn set(&mut self, name: &str, value: f64) -> Result<usize, ParamError> {
        let i = index_of(name).ok_or_else(|| ParamError::Unknown(name.to_string()))?;
        let p = &PARAMS[i];
        if p.read_only {
            return Err(ParamError::ReadOnly(p.name));
        }
        if !value.is_finite() {
            return Err(ParamError::NonFinite(p.name));
        }
        if is_int(p.name) && value.fract() != 0.0 {
            return Err(ParamError::Invalid(format!(
                "{} takes whole numbers, got {value}",
                p.name
            )));
        }
        if value < p.min || value > p.max {
            return Err(ParamError::OutOfRange {
                name: p.name,
                value,
                min: p.min,
                max: p.max,
            });
        }
        let mut next = self.clone();
        (p.set)(&mut next, value);
        next.airframe
            .validate()
            .map_err(|e| ParamError::Invalid(e.to_string()))?;
        let b = &next.battery;
        if b.v_empty >= b.v_charged
            || b.critical_threshold > b.low_threshold
            || b.emergency_threshold > b.critical_threshold
        {
            return Err(ParamError::Invalid(format!(
                "{}: needs BAT1_V_EMPTY < BAT1_V_CHARGED and BAT_EMERGEN_THR <= BAT_CRIT_THR <= BAT_LOW_THR",
                p.name
            )));
        }
        *self = next;
        Ok(i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_fit_16_chars() {
        for (i, p) in PARAMS.iter().enumerate() {
            assert!(p.name.len() <= 16, "{}", p.name);
            assert_eq!(index_of(p.name), Some(i), "{} duplicated", p.name);
            let v = Settings::default().get(i).unwrap();
            assert!(
                v.is_finite() && v >= p.min && v <= p.max,
                "{} default {v} in range",
                p.name
            );
        }
    }

    #[test]
    fn set_validates_and_changes_nothing_on_error() {
        let mut s = Settings::default();
        let before = s.clone();
        assert!(matches!(
            s.set("COM_OF_LOSS_T", f64::NAN),
            Err(ParamError::NonFinite(_))
        ));
        assert!(matches!(
            s.set("COM_OF_LOSS_T", 1e9),
            Err(ParamError::OutOfRange { .. })
        ));
        assert!(matches!(
            s.set("SIM_PHYS_HZ", 500.0),
            Err(ParamError::ReadOnly(_))
        ));
        assert!(matches!(s.set("NOPE", 1.0), Err(ParamError::Unknown(_))));
        // A rotor limit too low to lift the vehicle is refused by the airframe check.
        assert!(matches!(
            s.set("SIM_W_MAX", 100.0),
            Err(ParamError::Invalid(_))
        ));
        assert_eq!(s, before);
        s.set("COM_OF_LOSS_T", 0.5).unwrap();
        assert_eq!(s.navigation.offboard_loss_timeout, 0.5);
        s.set("MPC_TILTMAX_AIR", 30.0).unwrap();
        assert!((s.position.tilt_max - 30f64.to_radians()).abs() < 1e-12);
        assert!((s.get(index_of("MPC_TILTMAX_AIR").unwrap()).unwrap() - 30.0).abs() < 1e-9);
    }

    #[test]
    fn every_shared_airframe_parameter_is_served_with_its_shared_range_and_field() {
        let s = Settings::default();
        for p in protocol::sim_params::AIRFRAME_PARAMS.iter() {
            let i = index_of(p.name).unwrap_or_else(|| panic!("{} not served", p.name));
            assert_eq!((PARAMS[i].min, PARAMS[i].max), (p.min, p.max), "{}", p.name);
            assert_eq!(s.get(i), Some((p.get)(&s.airframe)), "{}", p.name);
        }
    }

    #[test]
    fn the_int32_parameters_are_px4s() {
        let ints: Vec<&str> = PARAMS.iter().filter(|p| p.int).map(|p| p.name).collect();
        assert_eq!(
            ints,
            [
                "SIM_LOCKSTEP",
                "BAT1_N_CELLS",
                "COM_LOW_BAT_ACT",
                "SDLOG_MODE",
                "SYS_FAILURE_EN",
                "FLW_TGT_ALT_M",
                "CA_FAILURE_MODE",
                "GF_ACTION",
                "RTL_TYPE",
            ]
        );
        assert!(is_int("GF_ACTION") && !is_int("MPC_XY_CRUISE") && !is_int("NO_SUCH"));
        let mut s = Settings::default();
        assert!(s.set("SDLOG_MODE", 0.5).is_err(), "whole numbers only");
        assert!(s.set("SDLOG_MODE", 2.0).is_ok());
    }
}
