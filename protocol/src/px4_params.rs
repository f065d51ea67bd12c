//! The PX4 parameters that make PX4's mixer (its control allocation) match an airframe, for
//! flying the airframe's plant with real PX4 over the simulator interface
//! (`vehicle-sim --flight-stack px4`). PX4's SITL start script takes each `PX4_PARAM_<NAME>`
//! environment variable as `param set <NAME>`, so the list is printed as those variables.
//!
//! What each one says, with our motor i as PX4's motor i (CA_ROTOR i - 1):
//! - `CA_AIRFRAME` 0 (multirotor) and `CA_ROTOR_COUNT` 4;
//! - `CA_ROTORn_PX`, `CA_ROTORn_PY`: the rotor's position in PX4's body frame (FRD, m);
//! - `CA_ROTORn_KM`: the reaction torque per thrust, `k / b` (m), positive for a rotor that
//!   turns counter-clockwise seen from above;
//! - `CA_ROTORn_CT`: the rotor's thrust at full command, `b w_max^2` (N);
//! - `THR_MDL_FAC`: how thrust grows with the command, `f = T (fac u^2 + (1 - fac) u)`: 1 on
//!   the paper's `b w^2` curve (w = u w_max), 0 on the linear one;
//! - `MPC_THR_HOVER`: the collective thrust that carries the weight, `m g / T_max`.
//!
//! No I/O: the caller prints.

use crate::airframe::ThrustCurve;
use crate::frames::flu_to_frd;
use crate::Airframe;
use nalgebra::Vector3;

/// One PX4 parameter: its name and value.
#[derive(Debug, Clone, PartialEq)]
pub struct Px4Param {
    /// PX4's parameter name.
    pub name: String,
    /// Its value, in PX4's unit for it.
    pub value: f64,
}

impl Px4Param {
    fn new(name: impl Into<String>, value: f64) -> Self {
        Self {
            name: name.into(),
            value,
        }
    }

    /// The environment variable PX4's SITL start script reads: `PX4_PARAM_<NAME>=<value>`.
    pub fn env(&self) -> String {
        // (+ 0.0 writes a negative zero, the FRD y of a rotor on the x axis, as 0)
        format!("PX4_PARAM_{}={}", self.name, self.value + 0.0)
    }
}

/// The parameters that make PX4's mixer match airframe `a` (see the module's list).
pub fn mixer_params(a: &Airframe) -> Vec<Px4Param> {
    let mut p = vec![
        Px4Param::new("CA_AIRFRAME", 0.0),
        Px4Param::new("CA_ROTOR_COUNT", 4.0),
    ];
    let km = a.drag_torque_coefficient / a.thrust_coefficient;
    let ct = a.thrust_coefficient * a.rotor_speed_max * a.rotor_speed_max;
    for (i, (xy, spin)) in a.rotor_positions().iter().zip(a.spins()).enumerate() {
        let frd = flu_to_frd(&Vector3::new(xy[0], xy[1], 0.0));
        p.push(Px4Param::new(format!("CA_ROTOR{i}_PX"), frd.x));
        p.push(Px4Param::new(format!("CA_ROTOR{i}_PY"), frd.y));
        p.push(Px4Param::new(format!("CA_ROTOR{i}_KM"), spin * km));
        p.push(Px4Param::new(format!("CA_ROTOR{i}_CT"), ct));
    }
    let fac = match a.thrust_curve {
        ThrustCurve::Quadratic => 1.0,
        ThrustCurve::Linear => 0.0,
    };
    p.push(Px4Param::new("THR_MDL_FAC", fac));
    p.push(Px4Param::new("MPC_THR_HOVER", a.weight() / a.max_thrust()));
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    fn value(p: &[Px4Param], name: &str) -> f64 {
        p.iter().find(|q| q.name == name).unwrap().value
    }

    #[test]
    fn the_iris_gives_back_px4s_own_10016_none_iris_rotors() {
        // PX4's airframe file: CA_ROTOR0 (0.1515, 0.245, 0.05), 1 (-0.1515, -0.1875, 0.05),
        // 2 (0.1515, -0.245, -0.05), 3 (-0.1515, 0.1875, -0.05), in FRD.
        let p = mixer_params(&Airframe::named("px4-none-iris").unwrap());
        let want = [
            (0.1515, 0.245, 0.05),
            (-0.1515, -0.1875, 0.05),
            (0.1515, -0.245, -0.05),
            (-0.1515, 0.1875, -0.05),
        ];
        for (i, (px, py, km)) in want.into_iter().enumerate() {
            assert_eq!(value(&p, &format!("CA_ROTOR{i}_PX")), px);
            assert_eq!(value(&p, &format!("CA_ROTOR{i}_PY")), py);
            assert!((value(&p, &format!("CA_ROTOR{i}_KM")) - km).abs() < 1e-12);
        }
    }

    #[test]
    fn table1s_plus_puts_rotor_2_on_px4s_right_and_hovers_at_its_thrust_ratio() {
        // Sign test: our rotor 2 is on the right (FLU y < 0), PX4's right is +y (FRD).
        let a = Airframe::table1();
        let p = mixer_params(&a);
        assert_eq!(value(&p, "CA_ROTOR0_PX"), 0.225);
        assert_eq!(value(&p, "CA_ROTOR1_PY"), 0.225);
        assert_eq!(value(&p, "CA_ROTOR3_PY"), -0.225);
        // Rotors 1 and 3 turn counter-clockwise (reading note 3): KM > 0.
        assert!(value(&p, "CA_ROTOR0_KM") > 0.0 && value(&p, "CA_ROTOR1_KM") < 0.0);
        assert!((value(&p, "CA_ROTOR0_KM") - 1.14e-7 / 2.98e-6).abs() < 1e-12);
        assert_eq!(value(&p, "THR_MDL_FAC"), 1.0);
        // 0.468 kg x 9.81 / 11.92 N.
        assert!((value(&p, "MPC_THR_HOVER") - 0.385).abs() < 1e-3);
        assert_eq!(p[0].env(), "PX4_PARAM_CA_AIRFRAME=0");
        assert_eq!(p[3].env(), "PX4_PARAM_CA_ROTOR0_PY=0");
    }

    #[test]
    fn sihs_quad_x_is_px4s_quad_x() {
        let p = mixer_params(&Airframe::named("px4-sih-quadx").unwrap());
        // SIH_L_ROLL 0.2 m: rotor 1 front right.
        assert!((value(&p, "CA_ROTOR0_PX") - 0.2).abs() < 1e-9);
        assert!((value(&p, "CA_ROTOR0_PY") - 0.2).abs() < 1e-9);
        assert_eq!(value(&p, "THR_MDL_FAC"), 0.0);
        assert!((value(&p, "CA_ROTOR0_CT") - 5.0).abs() < 1e-9);
    }
}
