//! Control allocation with priorities, as an autopilot does it (PX4's mixer desaturation):
//! roll and pitch torque first, then collective thrust, then yaw torque. Built on the exact
//! mixer inverse of eqs. (5)/(7), in rotor efforts (either layout, either thrust curve) ([`protocol::model::Mixer`]); this is autopilot behaviour, not
//! part of the paper's plant.

use nalgebra::{Vector3, Vector4};
use protocol::model::{Mixer, Wrench};

/// Rotor speeds in `[0, w_max]` (rad/s) for a requested wrench. The result's wrench equals the
/// request whenever it is achievable; otherwise yaw torque is given up first, then the
/// collective is shifted, then roll/pitch torque is scaled down to fit the rotor range.
pub fn allocate(mixer: &Mixer, wrench: &Wrench) -> Vector4<f64> {
    let s_max = mixer.effort_max();
    let fits = |s: &Vector4<f64>| s.iter().all(|x| *x >= -1e-9 && *x <= s_max * (1.0 + 1e-12));
    let thrust = wrench.thrust.clamp(0.0, 4.0 * mixer.b * s_max);
    let full = mixer.inverse_effort(thrust, &wrench.torque);
    let s = if fits(&full) {
        full
    } else {
        desaturate(mixer, thrust, &wrench.torque, s_max)
    };
    mixer.speeds(&s)
}

/// Rotor efforts (rad^2/s^2) for a wrench that does not fit as asked.
fn desaturate(mixer: &Mixer, thrust: f64, torque: &Vector3<f64>, s_max: f64) -> Vector4<f64> {
    let no_yaw_torque = Vector3::new(torque.x, torque.y, 0.0);
    let mut base = mixer.inverse_effort(thrust, &no_yaw_torque);
    // Roll/pitch spread alone too wide: scale it down to fit the rotor range.
    let spread = base.max() - base.min();
    if spread > s_max {
        let k = s_max / spread;
        base = mixer.inverse_effort(thrust, &(no_yaw_torque * k));
    }
    // Shift the collective (thrust) so the roll/pitch allocation fits.
    let shift = if base.min() < 0.0 {
        -base.min()
    } else if base.max() > s_max {
        s_max - base.max()
    } else {
        0.0
    };
    base.add_scalar_mut(shift);
    // Largest share of the yaw torque that still fits.
    let delta = mixer.inverse_effort(0.0, &Vector3::new(0.0, 0.0, torque.z));
    let mut alpha: f64 = 1.0;
    for i in 0..4 {
        if delta[i] > 0.0 {
            alpha = alpha.min((s_max - base[i]) / delta[i]);
        } else if delta[i] < 0.0 {
            alpha = alpha.min(-base[i] / delta[i]);
        }
    }
    base + delta * alpha.clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::Airframe;

    #[test]
    fn allocation_keeps_roll_over_yaw_when_saturated() {
        let a = Airframe::table1();
        let m = Mixer::new(&a);
        // Achievable: exact.
        let w = Wrench {
            thrust: a.weight(),
            torque: Vector3::new(0.01, -0.01, 0.001),
        };
        let got = m.forward(&allocate(&m, &w));
        assert!((got.thrust - w.thrust).abs() < 1e-9 && (got.torque - w.torque).norm() < 1e-9);
        // Huge yaw demand with a roll demand: roll kept exactly, yaw reduced, speeds in range.
        let w = Wrench {
            thrust: a.weight(),
            torque: Vector3::new(0.05, 0.0, 1.0),
        };
        let speeds = allocate(&m, &w);
        assert!(speeds.iter().all(|x| (0.0..=a.rotor_speed_max).contains(x)));
        let got = m.forward(&speeds);
        assert!((got.torque.x - 0.05).abs() < 1e-9, "{}", got.torque);
        assert!(got.torque.z > 0.0 && got.torque.z < 1.0);
        // Zero thrust with a roll demand: the collective rises to make the roll possible.
        let w = Wrench {
            thrust: 0.0,
            torque: Vector3::new(0.05, 0.0, 0.0),
        };
        let got = m.forward(&allocate(&m, &w));
        assert!((got.torque.x - 0.05).abs() < 1e-9);
    }
}
