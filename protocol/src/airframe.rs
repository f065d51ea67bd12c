//! Airframe parameters (paper, Table 1) with units, loaded from TOML and validated.
//!
//! The Table 1 airframe is embedded (`airframes/zuo-table1.toml`) and is the default.

use crate::Error;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The embedded TOML of the paper's Table 1 airframe.
pub const TABLE1_TOML: &str = include_str!("../airframes/zuo-table1.toml");

/// Rigid-body and rotor parameters of a "+" quadrotor. Every field is SI.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Airframe {
    /// A short name for logs and reports.
    #[serde(default = "default_name")]
    pub name: String,
    /// `m`, kg.
    pub mass: f64,
    /// `g`, m/s^2.
    pub gravity: f64,
    /// `l`, distance from a rotor axis to the centre of mass, m.
    pub arm_length: f64,
    /// `I_r`, rotor moment of inertia about its spin axis, kg m^2.
    pub rotor_inertia: f64,
    /// `(I_x, I_y, I_z)`, principal moments of inertia of the body, kg m^2.
    pub inertia: [f64; 3],
    /// `b`, thrust per squared rotor speed, N s^2/rad^2 (eq. 5).
    pub thrust_coefficient: f64,
    /// `k`, reaction torque per squared rotor speed, N m s^2/rad^2 (eq. 7).
    pub drag_torque_coefficient: f64,
    /// `w_max`, rotor speed limit, rad/s (extension; the paper gives none).
    #[serde(default = "default_w_max")]
    pub rotor_speed_max: f64,
    /// First-order motor lag time constant, s; 0 means none (the paper's Section 5).
    #[serde(default)]
    pub motor_time_constant: f64,
    /// Linear drag coefficient `c`, N s/m: force `-c (v - wind)` (extension, 0 by default).
    #[serde(default)]
    pub linear_drag: f64,
    /// Steady wind, ENU, m/s (acts only through `linear_drag`).
    #[serde(default)]
    pub wind: [f64; 3],
    /// Gusts on top of the steady wind: standard deviation of each ENU component, m/s, of a
    /// first-order Gauss-Markov process (the Dryden filter's first-order form); 0 = none.
    #[serde(default)]
    pub gust_std: f64,
    /// Correlation time of the gusts, s (Dryden: length scale over airspeed, `L / V`).
    #[serde(default = "default_gust_time_constant")]
    pub gust_time_constant: f64,
    /// Additive white noise on the measured state (what telemetry and a controller see).
    #[serde(default)]
    pub sensor_noise: SensorNoise,
}

/// Standard deviations of additive Gaussian white noise on each measured state component, drawn
/// once per measurement (per physics step in vehicle-sim, per control sample in `reproduce`).
/// All 0 (perfect measurement, the paper) by default.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorNoise {
    /// Position, each ENU axis, m.
    pub position: f64,
    /// Velocity, each ENU axis, m/s.
    pub velocity: f64,
    /// Attitude, each axis of a small body-frame rotation applied to the true attitude, rad.
    pub attitude: f64,
    /// Body rates, each FLU axis, rad/s.
    pub body_rates: f64,
}

impl SensorNoise {
    /// No noise at all.
    pub fn is_zero(&self) -> bool {
        self.position == 0.0
            && self.velocity == 0.0
            && self.attitude == 0.0
            && self.body_rates == 0.0
    }
}

fn default_gust_time_constant() -> f64 {
    1.0
}

fn default_name() -> String {
    "custom".into()
}
fn default_w_max() -> f64 {
    1000.0
}

impl Default for Airframe {
    /// The paper's Table 1 airframe.
    fn default() -> Self {
        Self::table1()
    }
}

impl Airframe {
    /// The paper's Table 1 airframe, parsed from the embedded TOML.
    pub fn table1() -> Self {
        Self::from_toml(TABLE1_TOML).expect("the embedded Table 1 airframe is valid")
    }

    /// Parses and validates an airframe from TOML text.
    pub fn from_toml(text: &str) -> Result<Self, Error> {
        let a: Airframe = toml::from_str(text)?;
        a.validate()?;
        Ok(a)
    }

    /// Reads, parses and validates an airframe TOML file.
    pub fn load(path: &Path) -> Result<Self, Error> {
        let in_file = |source: Error| Error::AirframeFile {
            path: path.to_path_buf(),
            source: Box::new(source),
        };
        let text = std::fs::read_to_string(path).map_err(|e| in_file(Error::io("read", e)))?;
        Self::from_toml(&text).map_err(in_file)
    }

    /// Checks every parameter is finite and physically meaningful.
    pub fn validate(&self) -> Result<(), Error> {
        let positive = [
            ("mass", self.mass),
            ("gravity", self.gravity),
            ("arm_length", self.arm_length),
            ("inertia[0]", self.inertia[0]),
            ("inertia[1]", self.inertia[1]),
            ("inertia[2]", self.inertia[2]),
            ("thrust_coefficient", self.thrust_coefficient),
            ("drag_torque_coefficient", self.drag_torque_coefficient),
            ("rotor_speed_max", self.rotor_speed_max),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::Airframe(format!(
                    "{name} must be finite and > 0, got {v}"
                )));
            }
        }
        let non_negative = [
            ("rotor_inertia", self.rotor_inertia),
            ("motor_time_constant", self.motor_time_constant),
            ("linear_drag", self.linear_drag),
            ("gust_std", self.gust_std),
            ("sensor_noise.position", self.sensor_noise.position),
            ("sensor_noise.velocity", self.sensor_noise.velocity),
            ("sensor_noise.attitude", self.sensor_noise.attitude),
            ("sensor_noise.body_rates", self.sensor_noise.body_rates),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::Airframe(format!(
                    "{name} must be finite and >= 0, got {v}"
                )));
            }
        }
        if !(self.gust_time_constant.is_finite() && self.gust_time_constant > 0.0) {
            return Err(Error::Airframe(format!(
                "gust_time_constant must be finite and > 0, got {}",
                self.gust_time_constant
            )));
        }
        if self.wind.iter().any(|w| !w.is_finite()) {
            return Err(Error::Airframe("wind must be finite".into()));
        }
        if self.hover_rotor_speed() >= self.rotor_speed_max {
            return Err(Error::Airframe(format!(
                "rotor_speed_max {} rad/s cannot lift the vehicle (hover needs {:.1} rad/s)",
                self.rotor_speed_max,
                self.hover_rotor_speed()
            )));
        }
        Ok(())
    }

    /// `T_max = 4 b w_max^2`, the largest total thrust, N. A normalised thrust `u` in
    /// SET_ATTITUDE_TARGET means `u T_max`.
    pub fn max_thrust(&self) -> f64 {
        4.0 * self.thrust_coefficient * self.rotor_speed_max * self.rotor_speed_max
    }

    /// Weight `m g`, N.
    pub fn weight(&self) -> f64 {
        self.mass * self.gravity
    }

    /// The rotor speed at which four equal rotors carry the weight: `sqrt(m g / 4 b)`, rad/s.
    pub fn hover_rotor_speed(&self) -> f64 {
        (self.weight() / (4.0 * self.thrust_coefficient)).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_default_is_table1() {
        let a = Airframe::default();
        assert_eq!(a.mass, 0.468);
        assert_eq!(a.gravity, 9.81);
        assert_eq!(a.arm_length, 0.225);
        assert_eq!(a.rotor_inertia, 3.36e-5);
        assert_eq!(a.inertia, [4.8e-3, 4.8e-3, 8.8e-3]);
        assert_eq!(a.thrust_coefficient, 2.98e-6);
        assert_eq!(a.drag_torque_coefficient, 1.14e-7);
        assert_eq!(a.rotor_speed_max, 1000.0);
        assert_eq!(a.motor_time_constant, 0.0);
        assert_eq!(a.linear_drag, 0.0);
        assert!((a.max_thrust() - 11.92).abs() < 1e-9);
        assert!((a.hover_rotor_speed() - 620.6).abs() < 0.1);
    }

    #[test]
    fn rejects_bad_values_with_a_clear_message() {
        let bad = TABLE1_TOML.replace("mass = 0.468", "mass = -1.0");
        let e = Airframe::from_toml(&bad).unwrap_err().to_string();
        assert!(e.contains("mass"), "{e}");
        let bad = TABLE1_TOML.replace("rotor_speed_max = 1000.0", "rotor_speed_max = 300.0");
        let e = Airframe::from_toml(&bad).unwrap_err().to_string();
        assert!(e.contains("cannot lift"), "{e}");
        let bad = TABLE1_TOML.replace("gravity = 9.81", "gravity = nan");
        assert!(Airframe::from_toml(&bad).is_err());
        let bad = format!("{TABLE1_TOML}\nbogus = 1\n");
        let e = Airframe::from_toml(&bad).unwrap_err().to_string();
        assert!(e.contains("bogus"), "{e}");
    }

    #[test]
    fn optional_extensions_default_off() {
        let minimal = r#"
            mass = 1.0
            gravity = 9.81
            arm_length = 0.2
            rotor_inertia = 0.0
            inertia = [0.01, 0.01, 0.02]
            thrust_coefficient = 1e-5
            drag_torque_coefficient = 1e-7
        "#;
        let a = Airframe::from_toml(minimal).unwrap();
        assert_eq!(a.rotor_speed_max, 1000.0);
        assert_eq!(a.motor_time_constant, 0.0);
        assert_eq!(a.wind, [0.0; 3]);
        assert_eq!(a.gust_std, 0.0);
        assert!(a.sensor_noise.is_zero());
    }

    #[test]
    fn sensor_noise_is_a_table_and_must_not_be_negative() {
        let noisy = TABLE1_TOML.replace("position = 0.0 ", "position = 0.05 ");
        let a = Airframe::from_toml(&noisy).unwrap();
        assert_eq!(a.sensor_noise.position, 0.05);
        assert_eq!(a.sensor_noise.velocity, 0.0);
        let bad = TABLE1_TOML.replace("body_rates = 0.0", "rates = 0.05");
        let e = Airframe::from_toml(&bad).unwrap_err().to_string();
        assert!(e.contains("rates"), "{e}");
        let bad = TABLE1_TOML.replace("attitude = 0.0", "attitude = -0.1");
        let e = Airframe::from_toml(&bad).unwrap_err().to_string();
        assert!(e.contains("sensor_noise.attitude"), "{e}");
        let bad = TABLE1_TOML.replace("gust_time_constant = 1.0", "gust_time_constant = 0.0");
        assert!(Airframe::from_toml(&bad).is_err());
        let bad = format!("{TABLE1_TOML}\nbogus = 1\n");
        let e = Airframe::from_toml(&bad).unwrap_err().to_string();
        assert!(e.contains("bogus"), "{e}");
    }
}
