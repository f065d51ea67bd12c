//! The position and attitude loops (PX4's `mc_pos_control`, `mc_att_control` and
//! `mc_rate_control`, then the control allocator): a target in, rotor-speed commands out
//! (rad/s). They fly the estimate they are given and know nothing of modes.

use crate::autopilot::PositionTarget;
use crate::autopilot::{allocate, AttitudeController, AttitudeTarget, PositionController};
use crate::params::{Settings, VehicleModel};
use nalgebra::{UnitQuaternion, Vector3, Vector4};
use protocol::model::Wrench;
use protocol::setpoint::{AttitudeSetpoint, RotorSetpoint};
use protocol::VehicleState;

/// What the loops fly this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Demand {
    /// OFFBOARD rotor speeds, each a fraction of the airframe's largest (flown as they are).
    Rotors(RotorSetpoint),
    /// OFFBOARD attitude and thrust (thrust a fraction of the largest).
    Attitude(AttitudeSetpoint),
    /// A position target (OFFBOARD's, or an autonomous mode's).
    Position(PositionTarget),
    /// OFFBOARD with no setpoint yet: the rotors at idle.
    Idle,
    /// On the ground with nothing to fly: idle, the integrators cleared.
    GroundIdle,
}

/// The loops and what they flew at the last step.
#[derive(Debug, Clone)]
pub struct Loops {
    attitude: AttitudeController,
    position: PositionController,
    /// The vehicle the loops are tuned for (mass, thrust, inertia, the mixer), from the
    /// parameters.
    model: VehicleModel,
    rotor_command: Vector4<f64>,
    attitude_target: Option<AttitudeTarget>,
    /// What the position loop flew at the last step (`None`: it did not run).
    position_target: Option<PositionTarget>,
}

impl Loops {
    /// Loops with `settings`' gains, for the vehicle its parameters model.
    pub fn new(settings: &Settings) -> Self {
        Self {
            attitude: AttitudeController::new(settings.attitude),
            position: PositionController::new(settings.position),
            model: settings.vehicle_model(),
            rotor_command: Vector4::zeros(),
            attitude_target: None,
            position_target: None,
        }
    }

    /// Takes changed gains and vehicle model (after a parameter write).
    pub fn apply(&mut self, settings: &Settings) {
        self.attitude.gains = settings.attitude;
        self.position.gains = settings.position;
        self.model = settings.vehicle_model();
    }

    /// The weight the model carries, N.
    pub fn weight(&self) -> f64 {
        self.model.weight()
    }

    /// The lift of the last rotor command at `attitude`: its thrust through the model's mixer,
    /// along the world's up, N.
    pub fn lift(&self, attitude: &UnitQuaternion<f64>) -> f64 {
        let thrust = self.model.mixer.forward(&self.rotor_command).thrust;
        thrust * (attitude * Vector3::z()).z
    }

    /// Clears the integrators.
    pub fn reset(&mut self) {
        self.attitude.reset();
        self.position.reset();
    }

    /// Disarmed: the integrators cleared, no attitude target.
    pub fn disarmed(&mut self) {
        self.reset();
        self.attitude_target = None;
    }

    /// Rotor speeds commanded at the last step, rad/s.
    pub fn rotor_command(&self) -> Vector4<f64> {
        self.rotor_command
    }
    /// Records the command sent to the rotors (after the motors failed off are stopped).
    pub fn set_rotor_command(&mut self, w: Vector4<f64>) {
        self.rotor_command = w;
    }
    /// What the attitude loop flew at the last step.
    pub fn attitude_target(&self) -> Option<AttitudeTarget> {
        self.attitude_target
    }
    /// What the position loop flew at the last step, ENU.
    pub fn position_target(&self) -> Option<PositionTarget> {
        self.position_target
    }
    /// The attitude loop's body-rate setpoint for the attitude `state`, FLU, rad/s.
    pub fn rate_setpoint(&self, state: &VehicleState) -> Option<Vector3<f64>> {
        let t = self.attitude_target?;
        Some(self.attitude.rate_setpoint(&state.attitude, &t))
    }

    fn idle(&self, settings: &Settings) -> Vector4<f64> {
        Vector4::repeat(settings.navigation.idle_fraction * self.model.rotor_speed_max)
    }

    /// One step of `dt` s: `demand` flown on the estimate `s`, `landed` as the land detector
    /// says (on the ground, below the weight, the integrators do not wind up). Returns rotor
    /// speeds, rad/s.
    pub fn fly(
        &mut self,
        demand: Demand,
        s: &VehicleState,
        landed: bool,
        settings: &Settings,
        dt: f64,
    ) -> Vector4<f64> {
        let a = &self.model;
        let (m, g, t_max) = (a.mass, a.gravity, a.max_thrust);
        self.position_target = None;
        let target = match demand {
            Demand::Rotors(r) => {
                self.attitude_target = None;
                return Vector4::from(r.normalized) * a.rotor_speed_max;
            }
            Demand::Attitude(at) => AttitudeTarget {
                attitude: at.attitude,
                body_rates: at.body_rates,
                thrust: at.thrust * t_max,
            },
            Demand::Position(pt) => {
                self.position_target = Some(pt);
                self.position
                    .update(&s.position, &s.velocity, &pt, m, g, t_max, dt)
            }
            Demand::Idle => return self.idle(settings),
            Demand::GroundIdle => {
                self.disarmed();
                return self.idle(settings);
            }
        };
        self.attitude_target = Some(target);
        let inertia = Vector3::from(self.model.inertia);
        let torque = self
            .attitude
            .update(&s.attitude, &s.body_rates, &inertia, &target, dt);
        if landed && target.thrust < self.model.weight() {
            // Still on the ground: keep the integrators from winding up against it.
            self.reset();
        }
        allocate(
            &self.model.mixer,
            &Wrench {
                thrust: target.thrust,
                torque,
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotor_setpoints_are_flown_as_they_are_and_idle_is_idle() {
        let s = Settings::default();
        let mut l = Loops::new(&s);
        let st = VehicleState::default();
        let half = Demand::Rotors(RotorSetpoint {
            normalized: [0.5; 4],
        });
        let w = l.fly(half, &st, false, &s, 1e-3);
        assert_eq!(w, Vector4::repeat(0.5 * s.airframe.rotor_speed_max));
        assert_eq!(l.attitude_target(), None);
        let idle = l.fly(Demand::GroundIdle, &st, true, &s, 1e-3);
        let want = s.navigation.idle_fraction * s.airframe.rotor_speed_max;
        assert_eq!(idle, Vector4::repeat(want));
    }

    #[test]
    fn hover_thrust_level_gives_equal_rotors_carrying_the_weight() {
        let s = Settings::default();
        let mut l = Loops::new(&s);
        let a = &s.airframe;
        let demand = Demand::Attitude(AttitudeSetpoint {
            attitude: Some(nalgebra::UnitQuaternion::identity()),
            body_rates: [None; 3],
            thrust: a.weight() / a.max_thrust(),
        });
        let w = l.fly(demand, &VehicleState::default(), false, &s, 1e-3);
        let hover = a.hover_rotor_speed();
        for i in 0..4 {
            assert!((w[i] - hover).abs() < 1e-6 * hover, "{w}");
        }
        assert!(l.attitude_target().is_some());
    }

    #[test]
    fn a_position_target_above_climbs_and_is_recorded() {
        let s = Settings::default();
        let mut l = Loops::new(&s);
        let t = PositionTarget {
            position: [Some(0.0), Some(0.0), Some(5.0)],
            velocity: [None; 3],
            acceleration: [None; 3],
            yaw: 0.0,
            yaw_rate: None,
            climb_rate_max: None,
            xy_speed_max: None,
        };
        l.fly(
            Demand::Position(t),
            &VehicleState::default(),
            false,
            &s,
            1e-3,
        );
        let thrust = l.attitude_target().unwrap().thrust;
        assert!(thrust > s.airframe.weight(), "{thrust}");
        assert_eq!(l.position_target(), Some(t));
    }
}
