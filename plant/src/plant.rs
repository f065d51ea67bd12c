//! [`Plant`]: the rigid body and rotors of eqs. (1)-(7) with the airframe's mixer, the gusts and
//! the ground, stepped by a caller-owned clock.

use crate::disturbance::Gusts;
use crate::ground::{Contact, Ground};
use crate::model::{clamp_rotor_speeds, Mixer, Wrench};
use crate::state::{Derivative, State};
use crate::Airframe;
use crate::{dynamics, integrator};
use nalgebra::{Vector3, Vector4};

/// A simulated quadrotor: the state, its airframe, and the ground it may stand on.
///
/// `step` advances the state by `dt` under held rotor-speed commands (zero-order hold).
#[derive(Debug, Clone)]
pub struct Plant {
    /// Current state.
    pub state: State,
    /// Parameters of eqs. (1)-(7) and the extensions (read it here; change it with
    /// [`Plant::set_airframe`], which rebuilds the mixer the dynamics use).
    pub airframe: Airframe,
    /// Ground contact model (`None`: free space, as in the paper's Section 5).
    pub ground: Option<Ground>,
    /// Simulated time since start, s.
    pub time: f64,
    /// The gust process (silent while the airframe's `gust_std` is 0).
    pub gusts: Gusts,
    mixer: Mixer,
    /// The rotors' spin signs (6), kept with the mixer.
    spins: [f64; 4],
    /// `I^-1` per body axis, 1/(kg m^2), kept with the mixer.
    inverse_inertia: Vector3<f64>,
}

impl Plant {
    /// A plant at rest at the origin, in free space.
    pub fn new(airframe: Airframe) -> Self {
        let mixer = Mixer::new(&airframe);
        Self {
            state: State::default(),
            spins: airframe.spins(),
            inverse_inertia: Vector3::from(airframe.inertia).map(|i| 1.0 / i),
            airframe,
            ground: None,
            time: 0.0,
            gusts: Gusts::new(0),
            mixer,
        }
    }

    /// The same plant standing on solid ground at `z = 0`.
    pub fn with_ground(mut self) -> Self {
        self.ground = Some(Ground::default());
        self
    }

    /// The same plant with its gusts drawn from `seed`.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.gusts = Gusts::new(seed);
        self
    }

    /// The air velocity the vehicle flies in now: the steady wind plus the current gust, m/s,
    /// ENU.
    pub fn wind(&self) -> Vector3<f64> {
        Vector3::from(self.airframe.wind) + self.gusts.velocity
    }

    /// Replaces the airframe (after a parameter write), keeping the state.
    pub fn set_airframe(&mut self, airframe: Airframe) {
        self.mixer = Mixer::new(&airframe);
        self.spins = airframe.spins();
        self.inverse_inertia = Vector3::from(airframe.inertia).map(|i| 1.0 / i);
        self.airframe = airframe;
    }

    /// The mixer of this airframe (eqs. 5 and 7).
    pub fn mixer(&self) -> &Mixer {
        &self.mixer
    }

    /// Advances by `dt` seconds (one RK4 step) with rotor-speed commands `w_cmd` in rad/s, held
    /// over the step and clamped to `[0, w_max]`. Returns the ground contact event of the step.
    pub fn step(&mut self, w_cmd: &Vector4<f64>, dt: f64) -> Contact {
        let (w_cmd, wind) = self.before_step(w_cmd, dt);
        // Without motor lag the rotors turn at the command all step: one wrench serves the
        // four evaluations.
        let held = (self.airframe.motor_time_constant == 0.0).then(|| self.mixer.forward(&w_cmd));
        self.state = integrator::rk4(&self.state, dt, |s| {
            self.derivative(s, &w_cmd, &wind, held.as_ref())
        });
        self.after_step(dt)
    }

    /// Eqs. (1)-(7) at `s` with this plant's mixer, spins and inverse inertia; `wrench`, the
    /// rotors' when it is held over the step.
    #[inline(always)]
    fn derivative(
        &self,
        s: &State,
        w_cmd: &Vector4<f64>,
        wind: &Vector3<f64>,
        wrench: Option<&Wrench>,
    ) -> Derivative {
        let now;
        let wrench = match wrench {
            Some(w) => w,
            None => {
                now = self.mixer.forward(&s.rotor_speeds);
                &now
            }
        };
        let held = dynamics::Held {
            wrench,
            spins: &self.spins,
            inverse_inertia: &self.inverse_inertia,
        };
        dynamics::derivative_from(s, w_cmd, &self.airframe, wind, &held)
    }

    /// The command clamped and (without motor lag) applied, the gusts stepped: the command and
    /// the air velocity held over the step.
    #[inline]
    fn before_step(&mut self, w_cmd: &Vector4<f64>, dt: f64) -> (Vector4<f64>, Vector3<f64>) {
        let w_cmd = clamp_rotor_speeds(w_cmd, self.airframe.rotor_speed_max);
        if self.airframe.motor_time_constant == 0.0 {
            // No motor dynamics (paper, Section 5): the rotors run at their command.
            self.state.rotor_speeds = w_cmd;
        }
        self.gusts.step(&self.airframe, dt);
        (w_cmd, self.wind())
    }

    /// The clock advanced and the ground's contact resolved.
    #[inline]
    fn after_step(&mut self, dt: f64) -> Contact {
        self.time += dt;
        match &mut self.ground {
            Some(g) => g.resolve(&mut self.state, &self.airframe, dt),
            None => Contact::Airborne,
        }
    }
}
