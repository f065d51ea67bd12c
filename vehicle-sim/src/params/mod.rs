//! Everything tunable on the vehicle: the settings each part reads, here, and the PARAM
//! protocol's table over them in [`table`].
//!
//! Names follow PX4 where PX4 has the concept (COM_OF_LOSS_T, MIS_TAKEOFF_ALT, MPC_*, MC_*),
//! but the units are this simulator's, all SI (gains of the rate loop are angular
//! accelerations per rad/s of error, not PX4's normalised torque). Airframe and simulation
//! settings are `SIM_*`. Values travel as REAL32, and those PX4 types INT32 ([`ParamDef::int`]) as INT32.

use crate::autopilot::{AttitudeGains, PositionGains};
use crate::battery::BatterySettings;
use protocol::model::Mixer;
use protocol::Airframe;

mod table;

pub use table::{index_of, is_int, ParamDef, ParamError, PARAMS};

/// Mode-logic settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Navigation {
    /// COM_OF_LOSS_T: setpoints older than this are lost, s.
    pub offboard_loss_timeout: f64,
    /// COM_DISARM_LAND: disarm this long after touchdown in LAND, s.
    pub disarm_after_land: f64,
    /// MIS_TAKEOFF_ALT: takeoff altitude above the ground, m.
    pub takeoff_altitude: f64,
    /// MPC_TKO_SPEED: climb rate in TAKEOFF, m/s.
    pub takeoff_speed: f64,
    /// MPC_LAND_SPEED: descent rate in LAND, m/s.
    pub land_speed: f64,
    /// SIM_IDLE_FRAC: rotor speed while armed on the ground, fraction of `w_max`.
    pub idle_fraction: f64,
    /// MPC_XY_CRUISE: horizontal speed of missions and return to launch, m/s.
    pub cruise_speed: f64,
    /// RTL_RETURN_ALT: return-to-launch altitude above home, m (PX4's default is 60 m; 10 m
    /// keeps a simulated return short and clear of a test field).
    pub rtl_return_altitude: f64,
}

impl Default for Navigation {
    fn default() -> Self {
        Self {
            offboard_loss_timeout: 1.0,
            disarm_after_land: 2.0,
            takeoff_altitude: 2.5,
            takeoff_speed: 1.5,
            land_speed: 0.7,
            idle_fraction: 0.2,
            cruise_speed: 5.0,
            rtl_return_altitude: 10.0,
        }
    }
}

/// Simulation settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Simulation {
    /// SIM_PHYS_HZ: plant integration rate, Hz (read-only at run time).
    pub physics_hz: f64,
    /// SIM_LOCKSTEP: 1 when simulated time advances only with setpoints (read-only).
    pub lockstep: bool,
    /// SIM_LOCKSTEP_DT: simulated time each lockstep setpoint advances, s.
    pub lockstep_dt: f64,
    /// SIM_IMPACT_SPD: touchdown at or above this vertical speed is a hard impact, m/s.
    pub hard_impact_speed: f64,
    /// Seed of the gusts and the sensor noise (`--seed`; not a parameter).
    pub seed: u64,
    /// SIM_SPEED: simulated time runs this many times the wall clock in real time (`--speed`,
    /// as PX4's `PX4_SIM_SPEED_FACTOR`; read-only at run time).
    pub speed: f64,
}

impl Default for Simulation {
    fn default() -> Self {
        Self {
            physics_hz: 1000.0,
            lockstep: false,
            lockstep_dt: 0.01,
            hard_impact_speed: 3.0,
            seed: 0,
            speed: 1.0,
        }
    }
}

/// All of the vehicle's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// The airframe (plant parameters).
    pub airframe: Airframe,
    /// Attitude and rate loop.
    pub attitude: AttitudeGains,
    /// Position and velocity loop.
    pub position: PositionGains,
    /// Mode logic.
    pub navigation: Navigation,
    /// Simulation.
    pub simulation: Simulation,
    /// The battery.
    pub battery: BatterySettings,
    /// COM_LOW_BAT_ACT: what a critical (and an emergency) battery does when flying: 0 warn,
    /// 1 return to launch, 2 land, 3 return when critical and land at the emergency level (PX4's
    /// values; SITL's default 3).
    pub low_battery_action: f64,
    /// SDLOG_MODE: when a flight log is written (with a data folder): 0 from arming until
    /// disarming, 1 from start until the first disarming and then from each arming (PX4 SITL's
    /// default), 2 from start until shutdown.
    pub log_mode: f64,
    /// The geofence and where a return goes.
    pub safety: Safety,
    /// Follow target (FLW_TGT_*).
    pub follow: FollowSettings,
    /// The land detector (LNDMC_*).
    pub land: LandDetection,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            airframe: Airframe::default(),
            attitude: AttitudeGains::default(),
            position: PositionGains::default(),
            navigation: Navigation::default(),
            simulation: Simulation::default(),
            battery: BatterySettings::default(),
            low_battery_action: 3.0,
            log_mode: 1.0,
            safety: Safety::default(),
            follow: FollowSettings::default(),
            land: LandDetection::default(),
        }
    }
}

/// The geofence's action and limits, and the return's destination (PX4's names and defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Safety {
    /// GF_ACTION: on a breach, 0 nothing, 1 warn, 2 HOLD, 3 return, 4 terminate (the rotors
    /// stop), 5 land.
    pub geofence_action: f64,
    /// GF_MAX_HOR_DIST: largest distance from home, m (0: none).
    pub max_distance: f64,
    /// GF_MAX_VER_DIST: largest height above home, m (0: none).
    pub max_height: f64,
    /// RTL_TYPE: 0 the closest of home and the rally points; 1 and 5 the closest rally point
    /// (home if none); 2 to 4 home (there are no mission landings here).
    pub rtl_type: f64,
    /// SYS_FAILURE_EN: 1 takes MAV_CMD_INJECT_FAILURE (PX4 SITL's default), 0 denies it.
    pub failure_injection: f64,
    /// CA_FAILURE_MODE: 0 a motor failure is not acted on by the allocator (PX4's default: an
    /// injected motor OFF is acknowledged and the motor keeps running), 1 or 2 it stops.
    pub motor_failure_mode: f64,
}

impl Default for Safety {
    fn default() -> Self {
        Self {
            geofence_action: 2.0,
            max_distance: 0.0,
            max_height: 0.0,
            rtl_type: 0.0,
            failure_injection: 1.0,
            motor_failure_mode: 0.0,
        }
    }
}

/// The follow parameters (PX4's names and defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowSettings {
    /// FLW_TGT_HT: height above home (or the target), m.
    pub height: f64,
    /// FLW_TGT_DST: horizontal distance to the target, m.
    pub distance: f64,
    /// FLW_TGT_FA: angle from the target's course, deg (0 in front, 180 behind, 90 right).
    pub angle_deg: f64,
    /// FLW_TGT_ALT_M: 0 constant height above home, 1 above the ground (flat here: as 0),
    /// 2 above the target.
    pub altitude_mode: f64,
    /// FLW_TGT_MAX_VEL: fastest motion around the target, m/s.
    pub max_velocity: f64,
    /// FLW_TGT_RS: 0.1 (responsive) to 1 (smooth): how much of a new report is not believed.
    pub responsiveness: f64,
}

impl Default for FollowSettings {
    fn default() -> Self {
        Self {
            height: 8.0,
            distance: 8.0,
            angle_deg: 180.0,
            altitude_mode: 0.0,
            max_velocity: 5.0,
            responsiveness: 0.1,
        }
    }
}

/// The land detector's thresholds (PX4's `LNDMC_*` names and defaults; the rotation in rad/s
/// here, deg/s as a parameter, as PX4's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandDetection {
    /// LNDMC_Z_VEL_MAX: largest vertical speed while landed, m/s.
    pub z_vel_max: f64,
    /// LNDMC_XY_VEL_MAX: largest horizontal speed while landed, m/s.
    pub xy_vel_max: f64,
    /// LNDMC_ROT_MAX: largest body rate about any axis while landed, rad/s.
    pub rot_max: f64,
    /// LNDMC_TRIG_TIME: how long every landed condition must hold, s.
    pub trigger_time: f64,
    /// LNDMC_LOW_T_THR: below this fraction of the weight the thrust is low.
    pub low_thrust: f64,
}

impl Default for LandDetection {
    fn default() -> Self {
        Self {
            z_vel_max: 0.25,
            xy_vel_max: 1.5,
            rot_max: 20f64.to_radians(),
            trigger_time: 1.0,
            low_thrust: 0.3,
        }
    }
}

/// The vehicle as the flight stack's loops model it: what a PX4 vehicle keeps in its own
/// parameters (mass and thrust for the hover, the inertia for the rate loop, the rotors for the
/// allocator). Built from the parameters (the `SIM_*` airframe values), never from the plant.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleModel {
    /// kg.
    pub mass: f64,
    /// m/s^2.
    pub gravity: f64,
    /// Principal moments of inertia, kg m^2 (FLU).
    pub inertia: [f64; 3],
    /// The largest total thrust, N.
    pub max_thrust: f64,
    /// The largest rotor speed, rad/s.
    pub rotor_speed_max: f64,
    /// The allocator's mixer (eqs. 5 and 7).
    pub mixer: Mixer,
}

impl VehicleModel {
    /// The weight, N.
    pub fn weight(&self) -> f64 {
        self.mass * self.gravity
    }
}

impl Settings {
    /// The model the flight stack flies with, from the parameters.
    pub fn vehicle_model(&self) -> VehicleModel {
        let a = &self.airframe;
        VehicleModel {
            mass: a.mass,
            gravity: a.gravity,
            inertia: a.inertia,
            max_thrust: a.max_thrust(),
            rotor_speed_max: a.rotor_speed_max,
            mixer: Mixer::new(a),
        }
    }
}
