//! Sticks in POSCTL (MANUAL_CONTROL, MAVSDK's manual_control): PX4's position mode with its
//! default `MPC_POS_MODE` 4, acceleration based ([`StickAcceleration`], PX4's
//! `StickAccelerationXY`). Pitch and roll ask for a horizontal acceleration in the heading's
//! frame, against a drag that makes full stick settle at `MPC_VEL_MANUAL` and brakes harder once
//! the sticks centre, jerk-limited (`MPC_JERK_MAX`); the velocity is its integral, and the
//! position locks where it comes to rest. Throttle asks for a climb or descent rate up to
//! `MPC_Z_VEL_MAX_UP` / `_DN` around its centre, yaw a yaw rate up to `MPC_MAN_Y_MAX`; each
//! stick has PX4's `MPC_HOLD_DZ` deadzone and its 0.6 expo. No I/O, no clock.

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
/// PX4's `MPC_ACC_HOR`, m/s^2: full stick's acceleration is twice this (half is lost to the
/// drag on average).
pub const ACC_HOR: f64 = 3.0;
/// PX4's `MPC_JERK_MAX`, m/s^3.
pub const JERK_MAX: f64 = 8.0;
/// The time constant of PX4's brake boost, s.
const BRAKE_BOOST_TAU: f64 = 0.8;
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

    /// Whether the throttle is out of its centre (a climb or descent asked for).
    pub fn climbing(&self) -> bool {
        shaped((self.z - 0.5) * 2.0) != 0.0
    }

    /// Whether the yaw stick is out (a turn asked for).
    pub fn turning(&self) -> bool {
        shaped(self.r) != 0.0
    }

    /// The pitch and roll sticks shaped and turned into the world (ENU east, north) at heading
    /// `yaw`: forward along the yaw, right 90 deg clockwise of it; no longer than 1.
    fn horizontal(&self, yaw: f64) -> [f64; 2] {
        let (forward, right) = (shaped(self.x), shaped(self.y));
        let n = forward.hypot(right).max(1.0);
        let (s, c) = yaw.sin_cos();
        [(forward * c + right * s) / n, (forward * s - right * c) / n]
    }

    /// The vertical and yaw part of the target for these sticks at heading `yaw` (rad ENU),
    /// from `hold` (the height and heading held while their sticks are centred): a climb rate
    /// where the throttle is out, a yaw rate where the yaw stick is. `up_max` and `down_max`
    /// are the climb and descent limits, m/s. The horizontal part is [`StickAcceleration`]'s.
    pub fn target(
        &self,
        yaw: f64,
        hold: PositionTarget,
        up_max: f64,
        down_max: f64,
    ) -> PositionTarget {
        let mut t = hold;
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

/// PX4's acceleration-based horizontal stick (`StickAccelerationXY`, `MPC_POS_MODE` 4): its
/// velocity and acceleration setpoints, ENU (east, north), integrated step by step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StickAcceleration {
    velocity: [f64; 2],
    acceleration: [f64; 2],
    /// The drag's boost (1 while a stick is out, rising towards 3.2 once centred).
    brake_boost: f64,
    /// When it was last updated, s (a gap restarts it from the vehicle's velocity).
    last: Option<f64>,
}

impl Default for StickAcceleration {
    fn default() -> Self {
        Self {
            velocity: [0.0; 2],
            acceleration: [0.0; 2],
            brake_boost: 1.0,
            last: None,
        }
    }
}

fn norm(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

impl StickAcceleration {
    /// Whether the velocity setpoint is non-zero (the position is not locked).
    pub fn moving(&self) -> bool {
        self.velocity != [0.0; 2]
    }

    /// One update at time `now` (s): `sticks` at heading `yaw` (rad ENU), the vehicle flying
    /// at `velocity` (ENU, m/s; where a restart begins), accelerations no steeper than
    /// `tilt_max` (rad) allows. Returns the velocity and acceleration setpoints, ENU.
    pub fn update(
        &mut self,
        sticks: &Sticks,
        yaw: f64,
        velocity: [f64; 2],
        now: f64,
        tilt_max: f64,
    ) -> ([f64; 2], [f64; 2]) {
        let dt = match self.last {
            Some(t) if now >= t && now - t < 0.1 => now - t,
            _ => {
                *self = Self {
                    velocity,
                    ..Self::default()
                };
                0.0
            }
        };
        self.last = Some(now);
        let stick = sticks.horizontal(yaw);
        let scale = 2.0 * ACC_HOR;
        let mut acc = [stick[0] * scale, stick[1] * scale];
        // The drag: full stick settles at MPC_VEL_MANUAL; once centred it is boosted (towards
        // max(2, sqrt(MPC_VEL_MANUAL))), and below 1 m/s it grows as a square root, to stop.
        let target = if norm(stick) == 0.0 {
            VEL_MANUAL.sqrt().max(2.0)
        } else {
            1.0
        };
        self.brake_boost += (target - self.brake_boost) * dt / (dt + BRAKE_BOOST_TAU);
        let coefficient = scale / VEL_MANUAL * self.brake_boost;
        let v = self.velocity;
        let speed = norm(v);
        let boosted = if speed > 0.0 {
            let root = if speed < 1.0 { speed.sqrt() } else { speed };
            [v[0] / speed * root, v[1] / speed * root]
        } else {
            [0.0; 2]
        };
        let brake = (self.brake_boost - 1.0).clamp(0.0, 1.0);
        let mut drag = [0.0; 2];
        for i in 0..2 {
            drag[i] = coefficient * (brake * boosted[i] + (1.0 - brake) * v[i]);
        }
        // The drag never turns the velocity round: near zero it stops.
        let sign_changed = (0..2).any(|i| sign(self.acceleration[i]) != sign(acc[i]));
        if (norm(acc) == 0.0 || sign_changed) && speed < norm(drag) * dt {
            drag = [0.0; 2];
            self.velocity = [0.0; 2];
        }
        for i in 0..2 {
            acc[i] -= drag[i];
        }
        // The jerk limit, shared between the axes by the direction of the change.
        let change = [acc[0] - self.acceleration[0], acc[1] - self.acceleration[1]];
        let n = norm(change);
        if n > 0.0 {
            for i in 0..2 {
                let step = (change[i].abs() / n) * JERK_MAX * dt;
                acc[i] = self.acceleration[i] + change[i].clamp(-step, step);
            }
        }
        let most = tilt_max.tan() * 9.81;
        let a = norm(acc);
        self.acceleration = acc;
        if a > most {
            acc = [acc[0] * most / a, acc[1] * most / a];
        }
        for i in 0..2 {
            self.velocity[i] += acc[i] * dt;
        }
        (self.velocity, acc)
    }
}

/// -1, 0 or 1.
fn sign(x: f64) -> i8 {
    i8::from(x > 0.0) - i8::from(x < 0.0)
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

    /// `seconds` of `s` at 1 kHz from `acc`'s state: the velocity setpoints, and the largest
    /// change of acceleration in one step.
    fn fly(
        acc: &mut StickAcceleration,
        s: Sticks,
        yaw: f64,
        t0: f64,
        seconds: f64,
    ) -> (Vec<[f64; 2]>, f64) {
        let (mut out, mut jerk, mut last) = (Vec::new(), 0.0f64, None::<[f64; 2]>);
        for k in 1..=(seconds * 1000.0).round() as usize {
            let (v, a) = acc.update(&s, yaw, [0.0; 2], t0 + k as f64 * 1e-3, 45f64.to_radians());
            if let Some(p) = last {
                jerk = jerk.max(norm([a[0] - p[0], a[1] - p[1]]));
            }
            last = Some(a);
            out.push(v);
        }
        (out, jerk)
    }

    #[test]
    fn full_stick_settles_at_mpc_vel_manual_along_the_heading_and_right_is_clockwise_of_it() {
        // Facing north (yaw pi/2 ENU): full forward flies north, full right east.
        let north = std::f64::consts::FRAC_PI_2;
        let mut a = StickAcceleration::default();
        let (v, _) = fly(&mut a, sticks(1.0, 0.0, 0.5, 0.0), north, 0.0, 20.0);
        let end = v.last().unwrap();
        assert!(
            end[0].abs() < 1e-6 && (end[1] - VEL_MANUAL).abs() < 0.05,
            "{end:?}"
        );
        let mut a = StickAcceleration::default();
        let (v, _) = fly(&mut a, sticks(0.0, 1.0, 0.5, 0.0), north, 0.0, 20.0);
        let end = v.last().unwrap();
        assert!(
            (end[0] - VEL_MANUAL).abs() < 0.05 && end[1].abs() < 1e-6,
            "{end:?}"
        );
    }

    #[test]
    fn speed_builds_as_an_acceleration_against_the_drag_jerk_limited() {
        // Half stick: 2.3 m/s through the deadzone and expo, reached over seconds (the drag's
        // time constant is MPC_VEL_MANUAL / (2 MPC_ACC_HOR) = 1.7 s), not at once.
        let mut a = StickAcceleration::default();
        let (v, jerk) = fly(&mut a, sticks(0.5, 0.0, 0.5, 0.0), 0.0, 0.0, 12.0);
        let steady = shaped(0.5) * VEL_MANUAL;
        assert!(
            (v[11_999][0] - steady).abs() < 0.02 * steady,
            "{:?}",
            v[11_999]
        );
        assert!(v[999][0] < 0.5 * steady, "after 1 s: {:?}", v[999]);
        assert!(v[2999][0] > 0.7 * steady, "after 3 s: {:?}", v[2999]);
        assert!(jerk <= JERK_MAX * 1e-3 + 1e-9, "jerk {jerk}");
    }

    #[test]
    fn centred_sticks_brake_to_a_stop_without_turning_back() {
        let mut a = StickAcceleration::default();
        fly(&mut a, sticks(1.0, 0.0, 0.5, 0.0), 0.0, 0.0, 5.0);
        assert!(a.moving());
        let (v, _) = fly(&mut a, sticks(0.0, 0.0, 0.5, 0.0), 0.0, 5.0, 10.0);
        assert!(v.iter().all(|v| v[0] >= 0.0), "never backwards");
        let stopped = v.iter().position(|v| *v == [0.0; 2]).expect("stops");
        assert!(stopped < 6000, "stopped {} ms after centring", stopped);
        assert!(!a.moving());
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
