//! The `SIM_*` parameters that carry the airframe over the PARAM protocol: one table both sides
//! read, so a name, a range or a field is written once.
//!
//! vehicle-sim serves each entry (its PARAM table takes name, range and field from here);
//! offboard reads the [`Role::Model`] entries to build its model of a vehicle that publishes its
//! airframe, and writes the [`Role::Disturbance`] entries to put a scenario's wind, gusts, drag,
//! motor lag and sensor noise on the vehicle. Units are SI, as in [`Airframe`].

use crate::airframe::{Layout, ThrustCurve};
use crate::Airframe;

/// What the offboard side does with a parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Part of the model the controller needs (mass, inertia, rotor constants): read by
    /// `offboard` from a vehicle that publishes its airframe.
    Model,
    /// A plant disturbance (wind, gusts, drag, motor lag, sensor noise): written by `offboard`
    /// when a scenario asks for one.
    Disturbance,
}

/// One airframe field as a MAVLink parameter.
#[derive(Debug, Clone, Copy)]
pub struct AirframeParam {
    /// The parameter id (at most 16 characters).
    pub name: &'static str,
    /// Smallest value the vehicle accepts.
    pub min: f64,
    /// Largest value the vehicle accepts.
    pub max: f64,
    /// What the offboard side does with it.
    pub role: Role,
    /// Reads the field.
    pub get: fn(&Airframe) -> f64,
    /// Writes the field.
    pub set: fn(&mut Airframe, f64),
}

macro_rules! airframe_param {
    ($const:ident, $name:literal, $min:expr, $max:expr, $role:ident, |$a:ident| $field:expr, $doc:literal) => {
        #[doc = $doc]
        pub const $const: AirframeParam = AirframeParam {
            name: $name,
            min: $min,
            max: $max,
            role: Role::$role,
            get: |$a| $field,
            set: |$a, v| $field = v,
        };
    };
}

airframe_param!(
    MASS,
    "SIM_MASS",
    0.01,
    100.0,
    Model,
    |a| a.mass,
    "Mass m, kg."
);
airframe_param!(
    GRAVITY,
    "SIM_GRAVITY",
    0.1,
    100.0,
    Model,
    |a| a.gravity,
    "Gravity g, m/s^2."
);
airframe_param!(
    ARM_LEN,
    "SIM_ARM_LEN",
    0.01,
    10.0,
    Model,
    |a| a.arm_length,
    "Arm length l, m."
);
airframe_param!(
    ROTOR_INERT,
    "SIM_ROTOR_INERT",
    0.0,
    1.0,
    Model,
    |a| a.rotor_inertia,
    "Rotor inertia J_r, kg m^2."
);
airframe_param!(
    IXX,
    "SIM_IXX",
    1e-6,
    100.0,
    Model,
    |a| a.inertia[0],
    "Inertia I_x, kg m^2."
);
airframe_param!(
    IYY,
    "SIM_IYY",
    1e-6,
    100.0,
    Model,
    |a| a.inertia[1],
    "Inertia I_y, kg m^2."
);
airframe_param!(
    IZZ,
    "SIM_IZZ",
    1e-6,
    100.0,
    Model,
    |a| a.inertia[2],
    "Inertia I_z, kg m^2."
);
airframe_param!(
    KF,
    "SIM_KF",
    1e-12,
    1.0,
    Model,
    |a| a.thrust_coefficient,
    "Thrust coefficient b, N s^2."
);
airframe_param!(
    KM,
    "SIM_KM",
    1e-14,
    1.0,
    Model,
    |a| a.drag_torque_coefficient,
    "Drag-torque coefficient d, N m s^2."
);
airframe_param!(
    W_MAX,
    "SIM_W_MAX",
    1.0,
    1e5,
    Model,
    |a| a.rotor_speed_max,
    "Largest rotor speed, rad/s."
);
airframe_param!(
    NOISE_TAU,
    "SIM_NOISE_TAU",
    0.0,
    100.0,
    Disturbance,
    |a| a.sensor_noise.correlation_time,
    "Correlation time of the position, velocity and attitude noise, s (0: white)."
);

/// Where the rotors sit: 0 the paper's "+", 1 PX4's X, 2 placed one by one (values round to
/// the nearest). The positions of layout 2 are not parameters: a client needs the airframe
/// file.
pub const LAYOUT: AirframeParam = AirframeParam {
    name: "SIM_LAYOUT",
    min: 0.0,
    max: 2.0,
    role: Role::Model,
    get: |a| match a.layout {
        Layout::Plus => 0.0,
        Layout::X => 1.0,
        Layout::Rotors => 2.0,
    },
    set: |a, v| {
        a.layout = if v >= 1.5 {
            Layout::Rotors
        } else if v >= 0.5 {
            Layout::X
        } else {
            Layout::Plus
        }
    },
};

/// The thrust curve: 0 the paper's `b w^2`, 1 linear in the command (SIH's).
pub const THR_CURVE: AirframeParam = AirframeParam {
    name: "SIM_THR_CURVE",
    min: 0.0,
    max: 1.0,
    role: Role::Model,
    get: |a| match a.thrust_curve {
        ThrustCurve::Quadratic => 0.0,
        ThrustCurve::Linear => 1.0,
    },
    set: |a, v| {
        a.thrust_curve = if v >= 0.5 {
            ThrustCurve::Linear
        } else {
            ThrustCurve::Quadratic
        }
    },
};

airframe_param!(
    MOTOR_TAU,
    "SIM_MOTOR_TAU",
    0.0,
    1.0,
    Disturbance,
    |a| a.motor_time_constant,
    "Motor time constant, s (0: none)."
);
airframe_param!(
    DRAG,
    "SIM_DRAG",
    0.0,
    100.0,
    Disturbance,
    |a| a.linear_drag,
    "Linear drag, N s/m."
);
airframe_param!(
    ANG_DRAG,
    "SIM_ANG_DRAG",
    0.0,
    10.0,
    Disturbance,
    |a| a.angular_drag,
    "Angular drag, N m s/rad (SIH_KDW)."
);
airframe_param!(
    WIND_E,
    "SIM_WIND_E",
    -50.0,
    50.0,
    Disturbance,
    |a| a.wind[0],
    "Steady wind, east, m/s."
);
airframe_param!(
    WIND_N,
    "SIM_WIND_N",
    -50.0,
    50.0,
    Disturbance,
    |a| a.wind[1],
    "Steady wind, north, m/s."
);
airframe_param!(
    WIND_U,
    "SIM_WIND_U",
    -50.0,
    50.0,
    Disturbance,
    |a| a.wind[2],
    "Steady wind, up, m/s."
);
airframe_param!(
    GUST_STD,
    "SIM_GUST_STD",
    0.0,
    20.0,
    Disturbance,
    |a| a.gust_std,
    "Gust standard deviation per axis, m/s."
);
airframe_param!(
    GUST_TAU,
    "SIM_GUST_TAU",
    0.01,
    100.0,
    Disturbance,
    |a| a.gust_time_constant,
    "Gust correlation time, s."
);
airframe_param!(
    NOISE_POS,
    "SIM_NOISE_POS",
    0.0,
    10.0,
    Disturbance,
    |a| a.sensor_noise.position,
    "Position noise, m (1 sigma)."
);
airframe_param!(
    NOISE_VEL,
    "SIM_NOISE_VEL",
    0.0,
    10.0,
    Disturbance,
    |a| a.sensor_noise.velocity,
    "Velocity noise, m/s (1 sigma)."
);
airframe_param!(
    NOISE_ATT,
    "SIM_NOISE_ATT",
    0.0,
    0.5,
    Disturbance,
    |a| a.sensor_noise.attitude,
    "Attitude noise, rad (1 sigma)."
);
airframe_param!(
    NOISE_RATE,
    "SIM_NOISE_RATE",
    0.0,
    5.0,
    Disturbance,
    |a| a.sensor_noise.body_rates,
    "Body-rate noise, rad/s (1 sigma)."
);

/// SIM_SPEED's range (`vehicle-sim --speed`, `offboard fly --speed`): simulated time from 0.01
/// to 1000 times the wall clock.
pub const SPEED_RANGE: std::ops::RangeInclusive<f64> = 0.01..=1000.0;

/// Every airframe parameter, in vehicle-sim's PARAM index order.
pub const AIRFRAME_PARAMS: [AirframeParam; 25] = [
    MASS,
    GRAVITY,
    ARM_LEN,
    ROTOR_INERT,
    IXX,
    IYY,
    IZZ,
    KF,
    KM,
    W_MAX,
    MOTOR_TAU,
    DRAG,
    WIND_E,
    WIND_N,
    WIND_U,
    GUST_STD,
    GUST_TAU,
    NOISE_POS,
    NOISE_VEL,
    NOISE_ATT,
    NOISE_RATE,
    LAYOUT,
    THR_CURVE,
    ANG_DRAG,
    NOISE_TAU,
];

/// The parameters of one role, in table order.
pub fn with_role(role: Role) -> impl Iterator<Item = &'static AirframeParam> {
    AIRFRAME_PARAMS.iter().filter(move |p| p.role == role)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_entry_writes_and_reads_its_own_field_only() {
        for (i, p) in AIRFRAME_PARAMS.iter().enumerate() {
            let mut a = Airframe::table1();
            let before: Vec<f64> = AIRFRAME_PARAMS.iter().map(|q| (q.get)(&a)).collect();
            let v = (p.min + p.max) / 2.0 + 1e-3 * p.max.abs().min(1.0);
            (p.set)(&mut a, v);
            // The layout and the curve are choices: a value reads as the nearer one.
            let choice = matches!(p.name, "SIM_LAYOUT" | "SIM_THR_CURVE");
            let expect = if choice { v.round() } else { v };
            assert_eq!((p.get)(&a), expect, "{}", p.name);
            for (j, q) in AIRFRAME_PARAMS.iter().enumerate() {
                if j != i {
                    assert_eq!((q.get)(&a), before[j], "{} changed {}", p.name, q.name);
                }
            }
        }
    }

    #[test]
    fn names_are_unique_mavlink_ids_and_table1_is_in_range() {
        let a = Airframe::table1();
        for (i, p) in AIRFRAME_PARAMS.iter().enumerate() {
            assert!(
                p.name.len() <= 16 && p.name.starts_with("SIM_"),
                "{}",
                p.name
            );
            assert!(AIRFRAME_PARAMS[..i].iter().all(|q| q.name != p.name));
            let v = (p.get)(&a);
            assert!(p.min <= v && v <= p.max, "{} = {v}", p.name);
        }
    }

    #[test]
    fn sihs_plant_travels_as_parameters() {
        let sih = Airframe::named("px4-sih-quadx").unwrap();
        let mut a = Airframe::table1();
        for p in &AIRFRAME_PARAMS {
            (p.set)(&mut a, (p.get)(&sih) as f32 as f64);
        }
        assert_eq!((a.layout, a.thrust_curve), (sih.layout, sih.thrust_curve));
        assert_eq!(a.angular_drag as f32, 0.025);
        for p in &AIRFRAME_PARAMS {
            let v = (p.get)(&sih);
            assert!(p.min <= v && v <= p.max, "{} = {v}", p.name);
        }
    }

    #[test]
    fn the_model_is_what_the_controller_needs_and_disturbances_are_the_rest() {
        let model: Vec<_> = with_role(Role::Model).map(|p| p.name).collect();
        assert_eq!(model.len(), 12);
        assert!(model.contains(&"SIM_MASS") && model.contains(&"SIM_W_MAX"));
        let disturbances = with_role(Role::Disturbance).count();
        assert_eq!(model.len() + disturbances, AIRFRAME_PARAMS.len());
        assert_eq!(disturbances, 13);
    }
}
