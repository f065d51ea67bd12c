//! Contact with solid ground at `z = 0` (world frame ENU).
//!
//! Not in the paper (its Section 5 flies in free space). A vehicle on the ground rests on it and
//! never sinks through it; it lifts off only when the thrust's vertical component exceeds its
//! weight. Touching down faster than `hard_impact_speed` is reported as an impact, and the
//! vehicle stops there all the same.

use crate::model::Mixer;
use crate::state::State;
use crate::Airframe;
use nalgebra::{UnitQuaternion, Vector3};

/// What happened at the ground during one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Contact {
    /// Above the ground.
    Airborne,
    /// Resting on the ground (thrust below weight).
    Resting,
    /// Came down onto the ground at `speed` m/s (below the hard-impact speed).
    Touchdown {
        /// Vertical speed at contact, m/s.
        speed: f64,
    },
    /// Came down onto the ground at `speed` m/s, at or above the hard-impact speed.
    Impact {
        /// Vertical speed at contact, m/s.
        speed: f64,
    },
}

/// The ground model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ground {
    /// Vertical speed at or above which a touchdown is an impact, m/s.
    pub hard_impact_speed: f64,
    /// Below this vertical speed a contact is just resting, m/s.
    pub resting_speed: f64,
}

impl Default for Ground {
    fn default() -> Self {
        Self {
            hard_impact_speed: 3.0,
            resting_speed: 0.1,
        }
    }
}

impl Ground {
    /// Enforces the contact after a step of `dt` s: no penetration, no sliding, no tipping over
    /// while the thrust cannot carry the weight.
    pub fn resolve(&self, s: &mut State, a: &Airframe, _dt: f64) -> Contact {
        if s.position.z > 0.0 {
            return Contact::Airborne;
        }
        let thrust = Mixer::new(a).forward(&s.rotor_speeds).thrust;
        let lift = thrust * (s.attitude * Vector3::z()).z;
        let vz = s.velocity.z;
        s.position.z = 0.0;
        if lift > a.weight() && vz >= 0.0 {
            // Lifting off: the ground pushes no more.
            return Contact::Airborne;
        }
        // On the ground: it carries the weight; friction holds the vehicle; it sits level.
        s.velocity = Vector3::zeros();
        s.body_rates = Vector3::zeros();
        let yaw = s.euler().z;
        s.attitude = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
        let speed = -vz;
        if speed >= self.hard_impact_speed {
            Contact::Impact { speed }
        } else if speed >= self.resting_speed {
            Contact::Touchdown { speed }
        } else {
            Contact::Resting
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Plant;
    use nalgebra::Vector4;

    #[test]
    fn a_landed_vehicle_rests_and_never_sinks() {
        let a = Airframe::table1();
        let w = Vector4::repeat(a.hover_rotor_speed() * 0.9);
        let mut plant = Plant::new(a).with_ground();
        for _ in 0..2000 {
            let c = plant.step(&w, 1e-3);
            assert_eq!(c, Contact::Resting);
            assert_eq!(plant.state.position.z, 0.0);
        }
    }

    #[test]
    fn lifts_off_only_above_weight() {
        let a = Airframe::table1();
        let wh = a.hover_rotor_speed();
        let mut plant = Plant::new(a).with_ground();
        for _ in 0..500 {
            plant.step(&Vector4::repeat(wh * 0.999), 1e-3);
        }
        assert_eq!(plant.state.position.z, 0.0);
        for _ in 0..500 {
            plant.step(&Vector4::repeat(wh * 1.05), 1e-3);
        }
        assert!(plant.state.position.z > 0.01, "{}", plant.state.position.z);
    }

    #[test]
    fn a_drop_is_a_hard_impact_and_stops_at_the_ground() {
        let mut plant = Plant::new(Airframe::table1()).with_ground();
        plant.state.position.z = 2.0; // falls at sqrt(2 g h) = 6.3 m/s
        let mut events = vec![];
        for _ in 0..1000 {
            match plant.step(&Vector4::zeros(), 1e-3) {
                Contact::Airborne | Contact::Resting => {}
                e => events.push(e),
            }
        }
        assert_eq!(events.len(), 1, "{events:?}");
        match events[0] {
            Contact::Impact { speed } => assert!((speed - 6.26).abs() < 0.05, "{speed}"),
            e => panic!("expected an impact, got {e:?}"),
        }
        assert_eq!(plant.state.position.z, 0.0);
        assert_eq!(plant.state.velocity, Vector3::zeros());
    }
}
