//! A LiPo battery for the ground station's pre-flight checks, MAVSDK's `battery()` and a
//! low-battery failsafe. Not in the paper.
//!
//! The rotors draw their aerodynamic power: each rotor's drag torque of eq. (7), `k w^2`, times
//! its speed, `P = sum k w_i^3` (W), over a drive efficiency; the avionics draw a constant
//! current. The open-circuit voltage falls linearly with the remaining charge between
//! `BAT1_V_CHARGED` and `BAT1_V_EMPTY` per cell, and sags under load by the internal resistance:
//! `V = V_oc - I R`, with `I = P / V` solved exactly.

/// Battery settings (PX4's BAT1_* names in the parameter table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatterySettings {
    /// BAT1_CAPACITY, mAh.
    pub capacity_mah: f64,
    /// BAT1_N_CELLS, cells in series.
    pub cells: f64,
    /// BAT1_V_CHARGED, V per cell when full.
    pub v_charged: f64,
    /// BAT1_V_EMPTY, V per cell when empty.
    pub v_empty: f64,
    /// BAT1_R_INTERNAL, Ω for the pack.
    pub r_internal: f64,
    /// SIM_BAT_EFF: motors and ESCs, mechanical power over electrical power.
    pub efficiency: f64,
    /// SIM_BAT_AVIONICS: current of everything but the motors, A.
    pub avionics_a: f64,
    /// BAT_LOW_THR: remaining fraction below which the battery is low (a warning).
    pub low_threshold: f64,
    /// BAT_CRIT_THR: remaining fraction below which it is critical (the failsafe acts).
    pub critical_threshold: f64,
    /// BAT_EMERGEN_THR: remaining fraction below which it is an emergency (the failsafe acts
    /// again: COM_LOW_BAT_ACT 3 lands then).
    pub emergency_threshold: f64,
}

impl Default for BatterySettings {
    /// A 3S 2200 mAh pack: about 9 minutes of hover for the Table 1 airframe.
    fn default() -> Self {
        Self {
            capacity_mah: 2200.0,
            cells: 3.0,
            v_charged: 4.2,
            v_empty: 3.5,
            r_internal: 0.02,
            efficiency: 0.7,
            avionics_a: 0.3,
            low_threshold: 0.15,
            critical_threshold: 0.07,
            emergency_threshold: 0.05,
        }
    }
}

/// How full the battery is, in PX4's terms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Charge {
    /// Above the low threshold.
    Ok,
    /// Below BAT_LOW_THR.
    Low,
    /// Below BAT_CRIT_THR.
    Critical,
    /// Below BAT_EMERGEN_THR.
    Emergency,
}

/// The battery's state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Battery {
    /// Charge drawn so far, mAh.
    pub consumed_mah: f64,
    /// Energy drawn so far, J.
    pub energy_j: f64,
    /// Present current, A.
    pub current_a: f64,
    /// Present terminal voltage of the pack, V.
    pub voltage_v: f64,
}

impl Battery {
    /// A full battery at rest.
    pub fn full(s: &BatterySettings) -> Self {
        Self {
            voltage_v: s.cells * s.v_charged,
            ..Self::default()
        }
    }

    /// Remaining charge, 0..1.
    pub fn remaining(&self, s: &BatterySettings) -> f64 {
        (1.0 - self.consumed_mah / s.capacity_mah).clamp(0.0, 1.0)
    }

    /// Low, critical or fine.
    pub fn charge(&self, s: &BatterySettings) -> Charge {
        let r = self.remaining(s);
        if r < s.emergency_threshold {
            Charge::Emergency
        } else if r < s.critical_threshold {
            Charge::Critical
        } else if r < s.low_threshold {
            Charge::Low
        } else {
            Charge::Ok
        }
    }

    /// Open-circuit voltage of the pack at the present charge, V.
    pub fn open_circuit_voltage(&self, s: &BatterySettings) -> f64 {
        s.cells * (s.v_empty + (s.v_charged - s.v_empty) * self.remaining(s))
    }

    /// Forced empty (an injected battery failure, as PX4's battery simulator does): all the
    /// charge drawn.
    pub fn empty(&mut self, s: &BatterySettings) {
        self.consumed_mah = self.consumed_mah.max(s.capacity_mah);
    }

    /// Draws `rotor_power_w` (mechanical, W) plus the avionics for `dt` s.
    pub fn step(&mut self, s: &BatterySettings, rotor_power_w: f64, dt: f64) {
        let v_oc = self.open_circuit_voltage(s);
        let p = rotor_power_w.max(0.0) / s.efficiency;
        // I = P / (V_oc - I R): R I^2 - V_oc I + P = 0, the smaller root; beyond the pack's
        // largest power (V_oc^2 / 4R) it delivers that.
        let motor_a = if s.r_internal > 0.0 {
            let disc = (v_oc * v_oc - 4.0 * s.r_internal * p).max(0.0);
            (v_oc - disc.sqrt()) / (2.0 * s.r_internal)
        } else {
            p / v_oc
        };
        self.current_a = motor_a + s.avionics_a;
        self.voltage_v = v_oc - self.current_a * s.r_internal;
        self.consumed_mah += self.current_a * dt / 3.6;
        self.energy_j += self.voltage_v * self.current_a * dt;
    }

    /// Seconds left at the present current (`None` when drawing none).
    pub fn time_remaining(&self, s: &BatterySettings) -> Option<f64> {
        let left_mah = s.capacity_mah - self.consumed_mah;
        (self.current_a > 1e-6).then(|| left_mah.max(0.0) * 3.6 / self.current_a)
    }
}

/// The rotors' aerodynamic power, W: `sum k w_i^3` (eq. 7's drag torque times speed).
pub fn rotor_power(drag_torque_coefficient: f64, rotor_speeds: &nalgebra::Vector4<f64>) -> f64 {
    rotor_speeds
        .iter()
        .map(|w| drag_torque_coefficient * w.abs().powi(3))
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::Airframe;

    #[test]
    fn hover_drains_a_3s_2200_pack_in_about_nine_minutes() {
        let a = Airframe::table1();
        let s = BatterySettings::default();
        let w = nalgebra::Vector4::repeat(a.hover_rotor_speed());
        let p = rotor_power(a.drag_torque_coefficient, &w);
        assert!((100.0..120.0).contains(&p), "hover power {p} W");
        let mut b = Battery::full(&s);
        let mut t = 0.0;
        while b.charge(&s) != Charge::Critical {
            b.step(&s, p, 1.0);
            t += 1.0;
        }
        let minutes = t / 60.0;
        assert!((7.0..10.0).contains(&minutes), "{minutes} min to critical");
        assert!(
            b.voltage_v < s.cells * 3.6,
            "sagging near empty: {} V",
            b.voltage_v
        );
    }

    #[test]
    fn voltage_sags_under_load_and_charge_is_counted() {
        let s = BatterySettings::default();
        let mut b = Battery::full(&s);
        b.step(&s, 0.0, 1.0);
        let idle_v = b.voltage_v;
        assert!((idle_v - 12.6 + 0.3 * 0.02).abs() < 1e-9, "{idle_v}");
        b.step(&s, 200.0, 3.6);
        assert!(b.voltage_v < idle_v - 0.4, "sags by I R: {} V", b.voltage_v);
        // The motors get 200 W / 0.7 (less the avionics current's share of the sag).
        let motor_w = (b.current_a - s.avionics_a) * b.voltage_v;
        assert!((motor_w - 200.0 / 0.7).abs() < 0.5, "{motor_w} W");
        // 3.6 s at I amperes is I mAh.
        assert!((b.consumed_mah - 0.3 / 3.6 - b.current_a).abs() < 1e-9);
        let left = b.time_remaining(&s).unwrap();
        assert!((left - (2200.0 - b.consumed_mah) * 3.6 / b.current_a).abs() < 1e-9);
    }
}
