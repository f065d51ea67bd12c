//! Airframe parameters (paper, Table 1) with units, loaded from TOML and validated.
//!
//! The Table 1 airframe is embedded (`airframes/zuo-table1.toml`) and is the default. PX4's SIH
//! quadrotor is embedded too (`airframes/px4-sih-quadx.toml`), and PX4 SITL's Iris
//! (`airframes/px4-none-iris.toml`): [`Airframe::named`] finds each by name, [`Airframe::named_or_load`] takes a name or a file path (what `--airframe` takes).

mod noise;

pub use noise::{Axes, Px4Sensors, SensorNoise};

use crate::Error;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The embedded TOML of the paper's Table 1 airframe.
pub const TABLE1_TOML: &str = include_str!("../../airframes/zuo-table1.toml");

/// The embedded TOML of PX4's SIH quadrotor X (airframe 10040 with SIH's default parameters).
pub const PX4_SIH_QUADX_TOML: &str = include_str!("../../airframes/px4-sih-quadx.toml");

/// The embedded TOML of PX4's SITL Iris (airframe 10016_none_iris's rotors, Gazebo's Iris).
pub const PX4_NONE_IRIS_TOML: &str = include_str!("../../airframes/px4-none-iris.toml");

/// The embedded airframes, by name.
pub const NAMED: [(&str, &str); 3] = [
    ("zuo-table1", TABLE1_TOML),
    ("px4-sih-quadx", PX4_SIH_QUADX_TOML),
    ("px4-none-iris", PX4_NONE_IRIS_TOML),
];

/// Where the rotors sit. World ENU, body FLU as everywhere in the model.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Layout {
    /// The paper's "+" (reading note 3): rotor 1 front, 2 right, 3 back, 4 left, each
    /// `arm_length` from the centre; 1 and 3 spin counter-clockwise seen from above.
    #[default]
    Plus,
    /// PX4's quadrotor X (and SIH's): rotor 1 front right, 2 rear left, 3 front left, 4 rear
    /// right, each `arm_length` from the centre (`arm_length / sqrt 2` along each body axis:
    /// SIH_L_ROLL, SIH_L_PITCH); 1 and 2 spin counter-clockwise seen from above.
    X,
    /// Each rotor where the airframe's `[[rotors]]` entries put it (PX4's `CA_ROTORn_PX`,
    /// `CA_ROTORn_PY` and the sign of `CA_ROTORn_KM`, with y negated: FRD to FLU), for frames
    /// that are not symmetric, such as the Iris.
    Rotors,
}

/// Which way a rotor turns, seen from above.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Spin {
    /// Counter-clockwise: angular momentum along body +z (FLU), reaction torque along -z
    /// (PX4's `CA_ROTORn_KM > 0`).
    Ccw,
    /// Clockwise (PX4's `CA_ROTORn_KM < 0`).
    Cw,
}

impl Spin {
    /// +1 counter-clockwise, -1 clockwise: the sign of the rotor's angular momentum on body +z.
    #[inline]
    pub fn sign(self) -> f64 {
        match self {
            Spin::Ccw => 1.0,
            Spin::Cw => -1.0,
        }
    }
}

/// One rotor of a [`Layout::Rotors`] airframe.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rotor {
    /// The rotor axis' (x, y) from the centre of mass, body FLU, m.
    pub position: [f64; 2],
    /// Which way it turns.
    pub spin: Spin,
}

/// How a rotor's thrust and reaction torque grow with its speed `w` (rad/s).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ThrustCurve {
    /// The paper's eqs. (5), (7): `f = b w^2`, `Q = k w^2`.
    #[default]
    Quadratic,
    /// Linear in the normalised command `u = w / w_max`, with the same largest values:
    /// `f = b w_max^2 u`, `Q = k w_max^2 u` (SIH's `T_MAX u` and `Q_MAX u`).
    Linear,
}

impl ThrustCurve {
    /// A rotor's effort `e` with `f = b e`, `Q = k e`, rad^2/s^2: `w^2` or `w_max w`.
    #[inline]
    pub fn effort(self, w: f64, w_max: f64) -> f64 {
        match self {
            ThrustCurve::Quadratic => w * w,
            ThrustCurve::Linear => w_max * w,
        }
    }

    /// The rotor speed giving effort `e` (rad/s; negative efforts give 0): `sqrt(e)` (reading
    /// note 9) or `e / w_max`.
    #[inline]
    pub fn speed(self, e: f64, w_max: f64) -> f64 {
        match self {
            ThrustCurve::Quadratic => e.max(0.0).sqrt(),
            ThrustCurve::Linear => e.max(0.0) / w_max,
        }
    }
}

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
    /// Where the rotors sit (extension; the paper's "+" by default).
    #[serde(default)]
    pub layout: Layout,
    /// The four rotors of [`Layout::Rotors`], in motor order (empty for the other layouts).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rotors: Vec<Rotor>,
    /// Thrust and reaction torque against rotor speed (extension; the paper's `b w^2` by
    /// default).
    #[serde(default)]
    pub thrust_curve: ThrustCurve,
    /// `w_max`, rotor speed limit, rad/s (extension; the paper gives none).
    #[serde(default = "default_w_max")]
    pub rotor_speed_max: f64,
    /// First-order motor lag time constant, s; 0 means none (the paper's Section 5).
    #[serde(default)]
    pub motor_time_constant: f64,
    /// Linear drag coefficient `c`, N s/m: force `-c (v - wind)` (extension, 0 by default).
    #[serde(default)]
    pub linear_drag: f64,
    /// Angular drag coefficient, N m s/rad: body torque `-c_w Omega` (extension, 0 by default;
    /// SIH_KDW).
    #[serde(default)]
    pub angular_drag: f64,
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
    /// The sensors an external flight stack reads (PX4 over its simulator interface,
    /// `vehicle-sim --flight-stack px4`): their rates and noise. PX4 SITL's defaults.
    #[serde(default)]
    pub px4_sensors: Px4Sensors,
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

    /// An embedded airframe by name (`zuo-table1`, `px4-sih-quadx`, `px4-none-iris`).
    pub fn named(name: &str) -> Option<Self> {
        NAMED
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, text)| Self::from_toml(text).expect("the embedded airframes are valid"))
    }

    /// Whether `name` is an embedded airframe's (no parsing).
    pub fn is_named(name: &str) -> bool {
        NAMED.iter().any(|(n, _)| *n == name)
    }

    /// An embedded airframe if `name_or_path` names one, otherwise the TOML file at that path.
    pub fn named_or_load(name_or_path: &str) -> Result<Self, Error> {
        if let Some(a) = Self::named(name_or_path) {
            return Ok(a);
        }
        let path = Path::new(name_or_path);
        if !path.exists() {
            let names: Vec<&str> = NAMED.iter().map(|(n, _)| *n).collect();
            return Err(Error::Airframe(format!(
                "{name_or_path:?} is neither an embedded airframe ({}) nor a file",
                names.join(", ")
            )));
        }
        Self::load(path)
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
            ("angular_drag", self.angular_drag),
            ("gust_std", self.gust_std),
            ("sensor_noise.position", self.sensor_noise.position),
            ("sensor_noise.velocity", self.sensor_noise.velocity),
            ("sensor_noise.attitude", self.sensor_noise.attitude),
            ("sensor_noise.body_rates", self.sensor_noise.body_rates),
            (
                "sensor_noise.correlation_time",
                self.sensor_noise.correlation_time,
            ),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::Airframe(format!(
                    "{name} must be finite and >= 0, got {v}"
                )));
            }
        }
        self.px4_sensors.validate()?;
        self.validate_rotors()?;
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

    /// `[[rotors]]` goes with `layout = "rotors"` and nothing else: four of them, finite, placed
    /// so that the mixer can give any roll and pitch torque (not all on one line).
    fn validate_rotors(&self) -> Result<(), Error> {
        match (self.layout, self.rotors.len()) {
            (Layout::Rotors, 4) => {}
            (Layout::Rotors, n) => {
                return Err(Error::Airframe(format!(
                    "layout \"rotors\" needs four [[rotors]] entries, got {n}"
                )))
            }
            (_, 0) => return Ok(()),
            (layout, n) => {
                return Err(Error::Airframe(format!(
                    "{n} [[rotors]] entries given, but layout is {layout:?}: they need layout = \"rotors\""
                )))
            }
        }
        for (i, r) in self.rotors.iter().enumerate() {
            if r.position.iter().any(|v| !v.is_finite()) {
                return Err(Error::Airframe(format!(
                    "rotors[{i}].position must be finite, got {:?}",
                    r.position
                )));
            }
        }
        if crate::model::Mixer::new(self).is_degenerate() {
            return Err(Error::Airframe(
                "the [[rotors]] cannot give every thrust and torque (their mixer is singular): \
                 check the positions and spins"
                    .into(),
            ));
        }
        Ok(())
    }

    /// Each rotor's spin sign in motor order (+1 counter-clockwise seen from above), as
    /// [`Spin::sign`]: the paper's "+" turns 1 and 3 counter-clockwise, PX4's X 1 and 2.
    pub fn spins(&self) -> [f64; 4] {
        match self.layout {
            Layout::Plus => [1.0, -1.0, 1.0, -1.0],
            Layout::X => [1.0, 1.0, -1.0, -1.0],
            Layout::Rotors => {
                let mut s = [0.0; 4];
                for (si, r) in s.iter_mut().zip(&self.rotors) {
                    *si = r.spin.sign();
                }
                s
            }
        }
    }

    /// Each rotor axis' (x, y) from the centre of mass in motor order, body FLU, m: the
    /// layout's (see [`Layout`]) or the `[[rotors]]` entries'.
    pub fn rotor_positions(&self) -> [[f64; 2]; 4] {
        let l = self.arm_length;
        let d = l * std::f64::consts::FRAC_1_SQRT_2;
        match self.layout {
            Layout::Plus => [[l, 0.0], [0.0, -l], [-l, 0.0], [0.0, l]],
            Layout::X => [[d, -d], [-d, d], [d, d], [-d, -d]],
            Layout::Rotors => {
                let mut p = [[0.0; 2]; 4];
                for (pi, r) in p.iter_mut().zip(&self.rotors) {
                    *pi = r.position;
                }
                p
            }
        }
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

    /// The rotor speed at which four equal rotors carry the weight, rad/s: `sqrt(m g / 4 b)`, or
    /// `m g / (4 b w_max)` on the linear curve.
    pub fn hover_rotor_speed(&self) -> f64 {
        let effort = self.weight() / (4.0 * self.thrust_coefficient);
        self.thrust_curve.speed(effort, self.rotor_speed_max)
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
    fn px4_sih_quadx_is_sihs_default_plant() {
        let a = Airframe::named("px4-sih-quadx").unwrap();
        assert_eq!((a.layout, a.thrust_curve), (Layout::X, ThrustCurve::Linear));
        assert_eq!(a.mass, 1.0);
        assert_eq!(a.inertia, [0.025, 0.025, 0.030]);
        // SIH_T_MAX 5 N and SIH_Q_MAX 0.1 N m a rotor at full command.
        let w = a.rotor_speed_max;
        let t_max = a.thrust_coefficient * a.thrust_curve.effort(w, w);
        assert!((t_max - 5.0).abs() < 1e-9, "{t_max}");
        let q_max = a.drag_torque_coefficient * a.thrust_curve.effort(w, w);
        assert!((q_max - 0.1).abs() < 1e-9, "{q_max}");
        assert!((a.max_thrust() - 20.0).abs() < 1e-9);
        // SIH_L_ROLL = SIH_L_PITCH = 0.2 m along each axis.
        assert!((a.arm_length / 2f64.sqrt() - 0.2).abs() < 1e-6);
        assert_eq!((a.linear_drag, a.angular_drag), (1.0, 0.025));
        assert_eq!(a.motor_time_constant, 0.05);
        // Hover at u = m g / T_max on the linear curve.
        assert!((a.hover_rotor_speed() / w - a.gravity / 20.0).abs() < 1e-4);
    }

    #[test]
    fn a_name_or_a_path() {
        assert_eq!(
            Airframe::named_or_load("zuo-table1").unwrap(),
            Airframe::table1()
        );
        let e = Airframe::named_or_load("no-such-airframe").unwrap_err();
        assert!(e.to_string().contains("no-such-airframe"), "{e}");
        let bad = TABLE1_TOML.replace("layout = \"plus\"", "layout = \"hexa\"");
        assert!(Airframe::from_toml(&bad).is_err());
    }

    #[test]
    fn the_curves_share_their_largest_values_and_invert() {
        for curve in [ThrustCurve::Quadratic, ThrustCurve::Linear] {
            assert_eq!(curve.effort(1000.0, 1000.0), 1e6);
            for w in [0.0, 1.0, 400.0, 999.0] {
                assert!((curve.speed(curve.effort(w, 1000.0), 1000.0) - w).abs() < 1e-9);
            }
            assert_eq!(curve.speed(-5.0, 1000.0), 0.0);
        }
        assert_eq!(ThrustCurve::Linear.effort(500.0, 1000.0), 5e5);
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
    fn px4_sensors_default_to_px4_sitls_rates_and_refuse_a_bad_value_by_name() {
        let a = Airframe::table1();
        assert_eq!(a.px4_sensors, Px4Sensors::default());
        assert_eq!((a.px4_sensors.imu_hz, a.px4_sensors.gps_hz), (250.0, 5.0));
        let text = format!("{TABLE1_TOML}\n[px4_sensors]\ngps_hz = 10.0\n");
        assert_eq!(Airframe::from_toml(&text).unwrap().px4_sensors.gps_hz, 10.0);
        let per_axis = format!("{TABLE1_TOML}\n[px4_sensors]\naccel_noise = [0.5, 1.7, 1.4]\n");
        let a = Airframe::from_toml(&per_axis).unwrap();
        assert_eq!(a.px4_sensors.accel_noise.each(), [0.5, 1.7, 1.4]);
        assert_eq!(a.px4_sensors.imu_noise(true).0, a.px4_sensors.accel_noise);
        let bad_axis = per_axis.replace("1.7", "-1.7");
        let e = Airframe::from_toml(&bad_axis).unwrap_err().to_string();
        assert!(e.contains("every axis"), "{e}");
        let bad = format!("{TABLE1_TOML}\n[px4_sensors]\naccel_noise = -1.0\n");
        let e = Airframe::from_toml(&bad).unwrap_err().to_string();
        assert!(e.contains("px4_sensors.accel_noise"), "{e}");
        let bad = format!("{TABLE1_TOML}\n[px4_sensors]\nimu_hz = 0.0\n");
        let e = Airframe::from_toml(&bad).unwrap_err().to_string();
        assert!(e.contains("px4_sensors.imu_hz"), "{e}");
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
