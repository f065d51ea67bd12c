//! Sticks in POSCTL (MANUAL_CONTROL, MAVSDK's manual_control): PX4's position mode in outline.
//! Pitch and roll ask for a horizontal velocity in the heading's frame up to `MPC_VEL_MANUAL`,
//! throttle a climb or descent rate up to `MPC_Z_VEL_MAX_UP` / `_DN` around its centre, yaw a
//! yaw rate up to `MPC_MAN_Y_MAX`; each stick has PX4's `MPC_HOLD_DZ` deadzone and its 0.6 expo,
//! and centred sticks hold the position. PX4's default position mode (`MPC_POS_MODE` 4) maps the
//! stick to an acceleration and is slower to build speed than this velocity mapping: measured
//! side by side in the README. No I/O, no clock.

use crate::autopilot::PositionTarget;

/// Sticks as MANUAL_CONTROL carries them for PX4, each normalised: `x` pitch (forward +),
/// `y` roll (right +), `r` yaw (clockwise +), in [-1, 1]; `z` throttle in [0, 1], 0.5 centred.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sticks {
    /// Forward, -1 to 1.
    pub x: f64,
    /// Right, -1 to 1.
    pub y: f64,
    /// Throttle, 0 to 1.
    pub z: f64,
    /// Yaw, -1 to 1.
    pub r: f64,
}

/// Sticks older than this are lost, s (PX4's `COM_RC_LOSS_T` default 0.5 s).
pub const STICKS_LOST_AFTER: f64 = 0.5;
/// PX4's `MPC_HOLD_DZ`: a stick this close to its centre is centred.
const DEADZONE: f64 = 0.1;
/// PX4's `MPC_VEL_MANUAL`, m/s.
pub const VEL_MANUAL: f64 = 10.0;
/// PX4's `MPC_MAN_Y_MAX`, rad/s (150 deg/s).
pub const YAW_RATE_MAX: f64 = 150.0 * std::f64::consts::PI / 180.0;

/// PX4's `MPC_XY_MAN_EXPO`, `MPC_Z_MAN_EXPO`, `MPC_YAW_EXPO` (all 0.6): how much of a stick
/// is cubic, `(1 - e) v + e v^3`, for fine control near the centre.
const EXPO: f64 = 0.6;

/// A stick with the deadzone taken out (rescaled so full is still full), then PX4's expo.
fn shaped(v: f64) -> f64 {
    if v.abs() <= DEADZONE {
        return 0.0;
    }
    let d = v.signum() * (v.abs() - DEADZONE) / (1.0 - DEADZONE);
    (1.0 - EXPO) * d + EXPO * d * d * d
}

impl Sticks {
    /// Every stick centred (throttle at half).
    pub fn centred(&self) -> bool {
        [self.x, self.y, (self.z - 0.5) * 2.0, self.r]
            .iter()
            .all(|v| shaped(*v) == 0.0)
    }

    /// The target for these sticks at heading `yaw` (rad ENU) with `hold` (the position and
    /// heading held while centred): velocities where a stick is out, the held axes otherwise.
    /// `up_max` and `down_max` are the climb and descent limits, m/s.
    pub fn target(
        &self,
        yaw: f64,
        hold: PositionTarget,
        up_max: f64,
        down_max: f64,
    ) -> PositionTarget {
        let mut t = hold;
        let (forward, right) = (shaped(self.x) * VEL_MANUAL, shaped(self.y) * VEL_MANUAL);
        if forward != 0.0 || right != 0.0 {
            // Heading frame: forward along the yaw (ENU), right 90 deg clockwise of it.
            let (s, c) = yaw.sin_cos();
            t.position[0] = None;
            t.position[1] = None;
            t.velocity[0] = Some(forward * c + right * s);
            t.velocity[1] = Some(forward * s - right * c);
        }
        let climb = shaped((self.z - 0.5) * 2.0);
        if climb != 0.0 {
            t.position[2] = None;
            t.velocity[2] = Some(if climb > 0.0 {
                climb * up_max
            } else {
                climb * down_max
            });
        }
        let turn = shaped(self.r);
        if turn != 0.0 {
            t.yaw = yaw;
            // Clockwise stick is a clockwise turn: negative about up.
            t.yaw_rate = Some(-turn * YAW_RATE_MAX);
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sticks(x: f64, y: f64, z: f64, r: f64) -> Sticks {
        Sticks { x, y, z, r }
    }

    fn hold() -> PositionTarget {
        PositionTarget {
            position: [Some(1.0), Some(2.0), Some(3.0)],
            velocity: [None; 3],
            acceleration: [None; 3],
            yaw: 0.5,
            yaw_rate: None,
            climb_rate_max: None,
            xy_speed_max: None,
        }
    }

    #[test]
    fn centred_sticks_hold_and_the_deadzone_is_centred() {
        let s = sticks(0.05, -0.08, 0.52, 0.0);
        assert!(s.centred());
        assert_eq!(s.target(0.0, hold(), 3.0, 1.5), hold());
    }

    #[test]
    fn forward_is_along_the_heading_and_right_is_clockwise_of_it() {
        // Facing north (yaw pi/2 ENU): full forward is 10 m/s north, full right 10 m/s east
        // (a full stick is full through the deadzone and the expo).
        let north = std::f64::consts::FRAC_PI_2;
        let f = sticks(1.0, 0.0, 0.5, 0.0).target(north, hold(), 3.0, 1.5);
        assert!(
            f.velocity[0].unwrap().abs() < 1e-9 && (f.velocity[1].unwrap() - 10.0).abs() < 1e-9
        );
        assert_eq!(f.position, [None, None, Some(3.0)], "the height still held");
        let r = sticks(0.0, 1.0, 0.5, 0.0).target(north, hold(), 3.0, 1.5);
        assert!(
            (r.velocity[0].unwrap() - 10.0).abs() < 1e-9 && r.velocity[1].unwrap().abs() < 1e-9
        );
    }

    #[test]
    fn throttle_climbs_and_descends_at_the_limits_and_yaw_turns_clockwise() {
        let up = sticks(0.0, 0.0, 1.0, 0.0).target(0.0, hold(), 3.0, 1.5);
        assert_eq!((up.position[2], up.velocity[2]), (None, Some(3.0)));
        let down = sticks(0.0, 0.0, 0.0, 0.0).target(0.0, hold(), 3.0, 1.5);
        assert_eq!(down.velocity[2], Some(-1.5));
        let turn = sticks(0.0, 0.0, 0.5, 1.0).target(0.0, hold(), 3.0, 1.5);
        assert!((turn.yaw_rate.unwrap() + YAW_RATE_MAX).abs() < 1e-12);
    }
}
