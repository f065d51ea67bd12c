//! HIL_ACTUATOR_CONTROLS as rotor-speed setpoints: `w_i / w_max` for rotors 1..4.

use super::*;
use mavlink::dialects::common::{
    HilActuatorControlsFlags, MavModeFlag, HIL_ACTUATOR_CONTROLS_DATA,
};

/// Decodes and validates HIL_ACTUATOR_CONTROLS: `controls[0..4] = w_i / w_max` in `[0, 1]`.
pub fn rotors_from_mavlink(m: &HIL_ACTUATOR_CONTROLS_DATA) -> Result<RotorSetpoint, SetpointError> {
    let names = ["controls[0]", "controls[1]", "controls[2]", "controls[3]"];
    let mut normalized = [0.0; 4];
    for i in 0..4 {
        normalized[i] = in_range(m.controls[i] as f64, names[i], 0.0, 1.0)?;
    }
    Ok(RotorSetpoint { normalized })
}

/// Encodes rotor speeds (normalised) as HIL_ACTUATOR_CONTROLS, validating them first.
pub fn rotors_to_mavlink(
    s: &RotorSetpoint,
    time_usec: u64,
    lockstep: bool,
) -> Result<HIL_ACTUATOR_CONTROLS_DATA, SetpointError> {
    let mut controls = [0.0f32; 16];
    let names = ["rotor 1", "rotor 2", "rotor 3", "rotor 4"];
    for i in 0..4 {
        controls[i] = in_range(s.normalized[i], names[i], 0.0, 1.0)? as f32;
    }
    Ok(HIL_ACTUATOR_CONTROLS_DATA {
        time_usec,
        flags: if lockstep {
            HilActuatorControlsFlags::HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
        } else {
            HilActuatorControlsFlags::empty()
        },
        controls,
        mode: MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
            | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotors_validate_the_four_channels_only() {
        let mut m = rotors_to_mavlink(
            &RotorSetpoint {
                normalized: [0.6; 4],
            },
            0,
            false,
        )
        .unwrap();
        m.controls[7] = f32::NAN;
        assert_eq!(
            rotors_from_mavlink(&m).unwrap().normalized[0],
            0.6f32 as f64
        );
        m.controls[2] = 1.5;
        assert!(rotors_from_mavlink(&m).is_err());
        m.controls[2] = -0.1;
        assert!(rotors_from_mavlink(&m).is_err());
        assert!(rotors_to_mavlink(
            &RotorSetpoint {
                normalized: [0.5, 0.5, f64::NAN, 0.5]
            },
            0,
            false
        )
        .is_err());
    }
}
