//! `Plant`: the plant crate's [`Body`] (eqs. 1-7, RK4, gusts, the ground, with its sensors), one
//! at a time; `VecPlant` (in `vec_plant`) steps `n` of the same [`Body`], so each of its plants
//! is a lone `Plant` with the same seed, bit for bit.

use crate::args::{self, invalid, state_row, STATE_LEN};
use crate::laws::Controller;
use crate::scenario::Keys;
use crate::trajectory::Trajectory;
use crate::vehicle_loop::AttitudeLoop;
use nalgebra::Vector4;
use numpy::PyArray1;
use plant::{Airframe, Body, Ground, State};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The plant crate's [`Body`] for the constructors' arguments: free space, or solid ground at
/// z = 0.
pub fn body(airframe: Airframe, seed: u64, ground: bool) -> Body {
    let b = Body::new(airframe, seed);
    if ground {
        b.with_ground(Ground::default())
    } else {
        b
    }
}

/// `steps` RK4 steps of `dt` s under the held command `w` (rad/s).
#[inline]
pub fn advance(b: &mut Body, w: &Vector4<f64>, dt: f64, steps: usize) {
    for _ in 0..steps {
        b.step(w, dt);
    }
}

/// An airframe from the constructor's keywords, through the scenario keys.
pub(crate) fn airframe_of(
    airframe: &str,
    disturbance: Option<&Bound<'_, PyDict>>,
) -> PyResult<Airframe> {
    let s = Keys::default()
        .airframe(airframe)?
        .table("disturbance", disturbance)?
        .scenario()?;
    if s.control_delay != 0 {
        return Err(invalid(
            "disturbance.control_delay",
            "is the controller's, not the plant's: delay the commands you step",
        ));
    }
    Ok(s.plant)
}

fn state_array<'py>(py: Python<'py>, s: &State) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, &state_row(s))
}

pub(crate) fn json<'py>(
    py: Python<'py>,
    value: &impl serde::Serialize,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(|e| invalid("json", e))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// A simulated quadrotor: the paper's rigid body and rotors (eqs. 1-7), integrated by RK4.
///
/// Frames and units: the paper's (world ENU, body FLU, z up). The state vector has 13 floats:
/// position (m), velocity (m/s), attitude quaternion (w, x, y, z; body -> world), body rates
/// (rad/s). Rotor speeds are rad/s, clamped to the airframe's `rotor_speed_max`; without motor
/// lag the rotors run at their command.
///
/// `airframe`: `"table1"` (the paper's Table 1), `"px4-sih-quadx"`, `"px4-none-iris"`, or an
/// airframe TOML file. `disturbance`: the scenario file's `[disturbance]` keys (`wind`, `drag`,
/// `gust_std`, `gust_time_constant`, `motor_time_constant`, `sensor_noise` = {`position`,
/// `velocity`, `attitude`, `body_rates`, `correlation_time`}). `seed`: the gusts' and the
/// sensors' draws. `ground`: solid ground at z = 0 (free space by default, as the paper).
#[pyclass(module = "zuo_quad._native")]
pub struct Plant {
    pub body: Body,
    seed: u64,
}

#[pymethods]
impl Plant {
    #[new]
    #[pyo3(signature = (airframe = "table1", seed = None, disturbance = None, ground = false))]
    fn new(
        airframe: &str,
        seed: Option<u64>,
        disturbance: Option<&Bound<'_, PyDict>>,
        ground: bool,
    ) -> PyResult<Self> {
        let seed = seed.unwrap_or(0);
        Ok(Self {
            body: body(airframe_of(airframe, disturbance)?, seed, ground),
            seed,
        })
    }

    /// Puts the plant in `state` (13 floats; at rest at the origin, level, when None) with
    /// `rotor_speeds` (rad/s; stopped when None) at time 0. With `seed`, the gusts and sensor
    /// noise restart from it; without, they go on. Returns the state.
    #[pyo3(signature = (state = None, rotor_speeds = None, seed = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        state: Option<&Bound<'py, PyAny>>,
        rotor_speeds: Option<&Bound<'py, PyAny>>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let w = match rotor_speeds {
            Some(w) => args::rotor_speeds(&args::vector(w, "rotor_speeds", 4)?, "rotor_speeds")?,
            None => Vector4::zeros(),
        };
        let s = match state {
            Some(s) => args::state(&args::vector(s, "state", STATE_LEN)?, "state", w)?,
            None => State {
                rotor_speeds: w,
                ..State::default()
            },
        };
        if let Some(seed) = seed {
            self.seed = seed;
            self.body.reseed(seed);
        }
        self.body.reset(s);
        Ok(state_array(py, &self.body.plant.state))
    }

    /// `steps` RK4 steps of `dt` s (in (0, 1]) with the rotor speeds (4 floats, rad/s, >= 0)
    /// held. Returns the state after them.
    #[pyo3(signature = (rotor_speeds, dt, steps = 1))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        rotor_speeds: &Bound<'py, PyAny>,
        dt: f64,
        steps: i64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let w = args::rotor_speeds(
            &args::vector(rotor_speeds, "rotor_speeds", 4)?,
            "rotor_speeds",
        )?;
        let dt = args::time_step(dt, "dt")?;
        let steps = args::steps(steps, "steps")?;
        advance(&mut self.body, &w, dt, steps);
        Ok(state_array(py, &self.body.plant.state))
    }

    /// `steps` steps of `dt` s flying `attitude` (quaternion w, x, y, z, body FLU -> world
    /// ENU) and `thrust` (a fraction of the largest, in [0, 1]) through vehicle-sim's attitude
    /// loop (`attitude_loop`, an `AttitudeLoop`), run at every step on the true state. Returns
    /// the state after them.
    #[pyo3(signature = (attitude_loop, attitude, thrust, dt, steps = 1))]
    fn step_attitude<'py>(
        &mut self,
        py: Python<'py>,
        mut attitude_loop: PyRefMut<'py, AttitudeLoop>,
        attitude: &Bound<'py, PyAny>,
        thrust: f64,
        dt: f64,
        steps: i64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let target = crate::vehicle_loop::target(attitude, thrust)?;
        let dt = args::time_step(dt, "dt")?;
        let steps = args::steps(steps, "steps")?;
        for _ in 0..steps {
            let truth = self.body.plant.state.observed(self.body.plant.time);
            let w = attitude_loop.fly(target, &truth, dt);
            self.body.step(&w, dt);
        }
        Ok(state_array(py, &self.body.plant.state))
    }

    /// What the sensors measure now, `dt` s after the last measurement (the airframe's or
    /// `disturbance`'s `sensor_noise`; the truth when it has none), as 13 floats.
    fn measure<'py>(&mut self, py: Python<'py>, dt: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let dt = args::time_step(dt, "dt")?;
        let m = self.body.measure(dt);
        let mut out = [0.0; STATE_LEN];
        args::write_state(&m, &mut out);
        Ok(PyArray1::from_slice(py, &out))
    }

    /// Flies `t_end` s in steps of `dt` s and returns `{"t", "state", "rotor_speeds",
    /// "divergence"}`: times (N+1), states (N+1, 13), the commands (N, 4), and why and when a
    /// flight stopped early (`None` when it did not).
    ///
    /// `source` gives the rotor speeds: 4 floats held throughout; an (N, 4) array, one row a
    /// step; a function `f(t, state) -> 4 floats` called every step; or a `Controller`, run
    /// every `controller.h` s on what the sensors measure, with `reference` (a `Trajectory`
    /// or a reference dict), as `reproduce` flies (the divergence rule stops it).
    #[pyo3(signature = (source, t_end, dt, reference = None))]
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        source: &Bound<'py, PyAny>,
        t_end: f64,
        dt: f64,
        reference: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let dt = args::time_step(dt, "dt")?;
        if !(t_end.is_finite() && t_end > 0.0 && t_end / dt <= 1e8) {
            return Err(invalid(
                "t_end",
                format!("must be > 0 s and at most 1e8 steps of dt, got {t_end}"),
            ));
        }
        let n = (t_end / dt).round().max(1.0) as usize;
        let mut flight = crate::flight::Flight::new(n);
        if let Ok(mut c) = source.extract::<PyRefMut<'py, Controller>>() {
            let traj = Trajectory::of_reference(reference)?;
            flight.controlled(py, &mut self.body, &mut c, &traj, dt)?;
        } else {
            if reference.is_some() {
                return Err(invalid("reference", "is for a Controller source only"));
            }
            let mut commands = crate::flight::Commands::of(source, n)?;
            flight.commanded(py, &mut self.body, &mut commands, dt)?;
        }
        flight.into_dict(py)
    }

    /// The state: 13 floats (position, velocity, quaternion w x y z, body rates).
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        state_array(py, &self.body.plant.state)
    }

    /// Position, m, ENU.
    #[getter]
    fn position<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.body.plant.state.position.as_slice())
    }

    /// Velocity, m/s, ENU.
    #[getter]
    fn velocity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.body.plant.state.velocity.as_slice())
    }

    /// Attitude quaternion (w, x, y, z), body FLU -> world ENU.
    #[getter]
    fn quaternion<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &state_row(&self.body.plant.state)[6..10])
    }

    /// Body rates (p, q, r), rad/s, FLU.
    #[getter]
    fn body_rates<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.body.plant.state.body_rates.as_slice())
    }

    /// Rotor speeds, rad/s.
    #[getter]
    fn rotor_speeds<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.body.plant.state.rotor_speeds.as_slice())
    }

    /// Z-Y-X Euler angles (phi, theta, psi), rad.
    #[getter]
    fn euler<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.body.plant.state.euler().as_slice())
    }

    /// Simulated time since the last reset, s.
    #[getter]
    fn time(&self) -> f64 {
        self.body.plant.time
    }

    /// The seed the gusts and noise were last drawn from.
    #[getter]
    fn seed(&self) -> u64 {
        self.seed
    }

    /// The airframe as a dict (SI units: mass kg, inertia kg m^2, thrust_coefficient
    /// N s^2/rad^2, rotor_speed_max rad/s, ...), as its TOML file names the keys.
    #[getter]
    fn airframe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json(py, &self.body.plant.airframe)
    }

    /// The rotor speed that holds the weight, rad/s.
    #[getter]
    fn hover_rotor_speed(&self) -> f64 {
        self.body.plant.airframe.hover_rotor_speed()
    }

    fn __repr__(&self) -> String {
        format!(
            "Plant(airframe={:?}, seed={}, t={:.3} s)",
            self.body.plant.airframe.name, self.seed, self.body.plant.time
        )
    }
}
