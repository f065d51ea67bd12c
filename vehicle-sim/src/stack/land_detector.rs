//! The land detector (PX4's `land_detector` for a multicopter): landed or flying, decided from
//! the measurements the stack is given and the thrust it commands, never from the ground
//! itself. PX4's thresholds, with PX4's names and defaults:
//! - **lift-off**, at once: the commanded lift (the rotors' thrust through the stack's own
//!   model, along the world's up) exceeds the weight;
//! - **landed**: for `LNDMC_TRIG_TIME` (1 s) the measured vertical speed stays under
//!   `LNDMC_Z_VEL_MAX` (0.25 m/s), the horizontal speed under `LNDMC_XY_VEL_MAX` (1.5 m/s), every
//!   body rate under `LNDMC_ROT_MAX` (20 deg/s), and the thrust is low: the commanded lift under
//!   `LNDMC_LOW_T_THR` (0.3) of the weight, or, while a descent is commanded (PX4's "hit
//!   ground": told to go down, not moving), under the weight (the ground carries the rest). A
//!   vehicle slowing to a hover, lift a little under its weight but told to go nowhere, is not
//!   landed;
//! - **a hard impact**, at once: the measured vertical speed stops from a descent of at least
//!   `SIM_IMPACT_SPD` within one step (a deceleration no flight makes; the accelerometer would
//!   read it as a shock).
//!
//! No I/O, no clock: time is the measurements'.

use crate::params::LandDetection;
use protocol::VehicleState;

/// What changed at one update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Change {
    /// Nothing.
    None,
    /// Was landed, now flying.
    LiftOff,
    /// Was flying, now landed, after the trigger time.
    Touchdown,
    /// Was flying, stopped at once from a descent of `speed` m/s.
    Impact {
        /// The descent speed before the stop, m/s.
        speed: f64,
    },
}

/// The detector's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandDetector {
    landed: bool,
    /// Since when every landed condition has held, s.
    still_since: Option<f64>,
    /// The vertical speed last measured, m/s (up).
    last_climb: Option<f64>,
}

impl Default for LandDetector {
    /// Landed (a vehicle starts on the ground).
    fn default() -> Self {
        Self {
            landed: true,
            still_since: None,
            last_climb: None,
        }
    }
}

/// What the detector reads at one update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample<'a> {
    /// The estimate, at its time.
    pub state: &'a VehicleState,
    /// The commanded lift (thrust along the world's up), N.
    pub lift: f64,
    /// The weight the stack's model carries, N.
    pub weight: f64,
    /// A descent is commanded (landing, or a downward velocity target).
    pub descending: bool,
}

impl LandDetector {
    /// Landed?
    pub fn landed(&self) -> bool {
        self.landed
    }

    /// One update on `sample` with the thresholds `p` and the hard-impact speed `impact`
    /// (m/s).
    pub fn update(&mut self, sample: Sample<'_>, p: &LandDetection, impact: f64) -> Change {
        let s = sample.state;
        let climb = s.velocity.z;
        let last = self.last_climb.replace(climb);
        if self.landed {
            if sample.lift > sample.weight {
                self.landed = false;
                self.still_since = None;
                return Change::LiftOff;
            }
            return Change::None;
        }
        if let Some(before) = last {
            if -before >= impact && climb - before >= impact && climb.abs() < p.z_vel_max {
                self.landed = true;
                self.still_since = None;
                return Change::Impact { speed: -before };
            }
        }
        let still = climb.abs() < p.z_vel_max
            && s.velocity.xy().norm() < p.xy_vel_max
            && s.body_rates.amax() < p.rot_max
            && (sample.lift < p.low_thrust * sample.weight
                || (sample.descending && sample.lift < sample.weight));
        if !still {
            self.still_since = None;
            return Change::None;
        }
        let since = *self.still_since.get_or_insert(s.time);
        if s.time - since >= p.trigger_time {
            self.landed = true;
            self.still_since = None;
            return Change::Touchdown;
        }
        Change::None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    const WEIGHT: f64 = 10.0;

    fn at(time: f64, climb: f64) -> VehicleState {
        VehicleState {
            time,
            velocity: Vector3::new(0.0, 0.0, climb),
            ..VehicleState::default()
        }
    }

    fn update(d: &mut LandDetector, s: &VehicleState, lift: f64) -> Change {
        descend(d, s, lift, true)
    }

    fn descend(d: &mut LandDetector, s: &VehicleState, lift: f64, descending: bool) -> Change {
        let p = LandDetection::default();
        let sample = Sample {
            state: s,
            lift,
            weight: WEIGHT,
            descending,
        };
        d.update(sample, &p, 3.0)
    }

    #[test]
    fn lift_above_the_weight_lifts_off_and_stillness_below_it_lands_after_the_trigger_time() {
        let mut d = LandDetector::default();
        assert_eq!(update(&mut d, &at(0.0, 0.0), 2.0), Change::None, "idle");
        assert!(d.landed());
        assert_eq!(update(&mut d, &at(0.1, 0.0), 12.0), Change::LiftOff);
        assert!(!d.landed());
        // Hovering: the lift carries the weight, so it is not landed however still.
        for k in 0..300 {
            let t = 0.2 + k as f64 * 0.01;
            assert_eq!(update(&mut d, &at(t, 0.0), WEIGHT + 0.01), Change::None);
        }
        // Slowing to a hover, the lift a little under the weight, told to go nowhere: flying.
        for k in 0..300 {
            let t = 0.2 + k as f64 * 0.01;
            let s = at(t, 0.1);
            assert_eq!(descend(&mut d, &s, WEIGHT - 0.5, false), Change::None);
        }
        // With the rotors near idle it would be landed all the same.
        let mut idle = d;
        descend(&mut idle, &at(3.0, 0.0), 2.0, false);
        assert_eq!(
            descend(&mut idle, &at(4.0, 0.0), 2.0, false),
            Change::Touchdown
        );
        // Descending at 0.5 m/s: not landed.
        assert_eq!(update(&mut d, &at(3.5, -0.5), 9.0), Change::None);
        // On the ground, the lift below the weight: landed once 1 s has passed.
        assert_eq!(update(&mut d, &at(4.0, 0.0), 7.0), Change::None);
        assert_eq!(update(&mut d, &at(4.9, 0.0), 7.0), Change::None);
        assert!(!d.landed());
        assert_eq!(update(&mut d, &at(5.0, 0.0), 7.0), Change::Touchdown);
        assert!(d.landed());
    }

    #[test]
    fn a_sudden_stop_from_a_fast_descent_is_an_impact_at_once() {
        let mut d = LandDetector::default();
        update(&mut d, &at(0.0, 0.0), 12.0);
        assert_eq!(update(&mut d, &at(1.0, -5.0), 0.0), Change::None);
        assert_eq!(
            update(&mut d, &at(1.001, 0.0), 0.0),
            Change::Impact { speed: 5.0 }
        );
        assert!(d.landed());
        // A slow touchdown is no impact.
        let mut d = LandDetector::default();
        update(&mut d, &at(0.0, 0.0), 12.0);
        update(&mut d, &at(1.0, -1.0), 8.0);
        assert_eq!(update(&mut d, &at(1.001, 0.0), 8.0), Change::None);
    }

    #[test]
    fn spinning_or_sliding_is_not_landed() {
        let mut d = LandDetector::default();
        update(&mut d, &at(0.0, 0.0), 12.0);
        let mut spinning = at(0.0, 0.0);
        spinning.body_rates.z = 1.0;
        let mut sliding = at(0.0, 0.0);
        sliding.velocity.x = 2.0;
        for k in 0..300 {
            let t = k as f64 * 0.01;
            let s = if k % 2 == 0 {
                &mut spinning
            } else {
                &mut sliding
            };
            s.time = t;
            assert_eq!(update(&mut d, s, 5.0), Change::None);
        }
    }
}
