//! `Plant` and `VecPlant`: the plant crate's [`Body`] (eqs. 1-7, RK4, gusts, the ground, with its
//! sensors), one at a time or `n` at once. Both step the same [`Body`], so each plant of a
//! `VecPlant` is a lone `Plant` with the same seed, bit for bit.

use crate::args::{self, invalid, state_row, STATE_LEN};
use crate::lanes::Lanes;
use crate::laws::Controller;
use crate::scenario::Keys;
use crate::trajectory::Trajectory;
use crate::vehicle_loop::AttitudeLoop;
use nalgebra::Vector4;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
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
fn airframe_of(airframe: &str, disturbance: Option<&Bound<'_, PyDict>>) -> PyResult<Airframe> {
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

fn json<'py>(py: Python<'py>, value: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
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

/// `n` plants stepped at once, spread over the cores with the GIL released: rotor commands in
/// as an (n, 4) array, states out as (n, 13). Plant `i` is `Plant(airframe, seeds[i],
/// disturbance, ground)`, bit for bit. `seeds`: None (plant i gets seed i), an int s (s + i),
/// or n ints.
#[pyclass(module = "zuo_quad._native")]
pub struct VecPlant {
    bodies: Lanes,
    seeds: Vec<u64>,
    /// Every plant's airframe.
    airframe: Airframe,
}

fn seeds_of(n: usize, seeds: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<u64>> {
    match seeds {
        None => Ok((0..n as u64).collect()),
        Some(s) => {
            if let Ok(base) = s.extract::<u64>() {
                return Ok((0..n as u64).map(|i| base.wrapping_add(i)).collect());
            }
            let v: Vec<u64> = s
                .extract()
                .map_err(|_| invalid("seeds", "expected None, an int >= 0 or n ints >= 0"))?;
            if v.len() != n {
                return Err(invalid(
                    "seeds",
                    format!("expected {n} seeds, got {}", v.len()),
                ));
            }
            Ok(v)
        }
    }
}

#[pymethods]
impl VecPlant {
    #[new]
    #[pyo3(signature = (n, airframe = "table1", seeds = None, disturbance = None, ground = false))]
    fn new(
        n: i64,
        airframe: &str,
        seeds: Option<&Bound<'_, PyAny>>,
        disturbance: Option<&Bound<'_, PyDict>>,
        ground: bool,
    ) -> PyResult<Self> {
        if !(1..=10_000_000).contains(&n) {
            return Err(invalid("n", format!("must be in [1, 10000000], got {n}")));
        }
        let n = n as usize;
        let seeds = seeds_of(n, seeds)?;
        let a = airframe_of(airframe, disturbance)?;
        let bodies = seeds.iter().map(|s| body(a.clone(), *s, ground)).collect();
        Ok(Self {
            bodies: Lanes::new(bodies),
            seeds,
            airframe: a,
        })
    }

    fn __len__(&self) -> usize {
        self.bodies.len()
    }

    /// Puts plants in `states` ((k, 13), or one 13-vector for all; at rest at the origin when
    /// None) with `rotor_speeds` ((k, 4) or 4 floats, rad/s; stopped when None) at time 0:
    /// every plant, or those `indices` name (k of them). `seeds` ((k,) ints, or None to go on
    /// with their streams) restarts their gusts and noise. Returns all states, (n, 13).
    #[pyo3(signature = (states = None, rotor_speeds = None, seeds = None, indices = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        states: Option<&Bound<'py, PyAny>>,
        rotor_speeds: Option<&Bound<'py, PyAny>>,
        seeds: Option<Vec<u64>>,
        indices: Option<Vec<i64>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.bodies.len();
        let idx: Vec<usize> = match indices {
            None => (0..n).collect(),
            Some(v) => v
                .iter()
                .map(|&i| {
                    if (0..n as i64).contains(&i) {
                        Ok(i as usize)
                    } else {
                        Err(invalid("indices", format!("{i} is not in [0, {n})")))
                    }
                })
                .collect::<PyResult<_>>()?,
        };
        let k = idx.len();
        let rows =
            |obj: Option<&Bound<'py, PyAny>>, name: &str, m: usize| -> PyResult<Option<Vec<f64>>> {
                let Some(obj) = obj else { return Ok(None) };
                let flat = args::float_array(obj, name)?;
                let v = if flat.cast::<PyArray1<f64>>().is_ok() {
                    args::vector(obj, name, m)?.repeat(k)
                } else {
                    args::matrix(obj, name, k, m)?
                };
                Ok(Some(v))
            };
        let w = rows(rotor_speeds, "rotor_speeds", 4)?;
        let s = rows(states, "states", STATE_LEN)?;
        if let Some(seeds) = &seeds {
            if seeds.len() != k {
                return Err(invalid(
                    "seeds",
                    format!("expected {k} seeds, got {}", seeds.len()),
                ));
            }
        }
        let mut new_states = Vec::with_capacity(k);
        for j in 0..k {
            let rotors = match &w {
                Some(w) => args::rotor_speeds(&w[4 * j..4 * j + 4], "rotor_speeds")?,
                None => Vector4::zeros(),
            };
            new_states.push(match &s {
                Some(s) => args::state(&s[STATE_LEN * j..STATE_LEN * (j + 1)], "states", rotors)?,
                None => State {
                    rotor_speeds: rotors,
                    ..State::default()
                },
            });
        }
        for (j, &i) in idx.iter().enumerate() {
            if let Some(seeds) = &seeds {
                self.seeds[i] = seeds[j];
                self.bodies.with_mut(i, |b| b.reseed(seeds[j]));
            }
            self.bodies.with_mut(i, |b| b.reset(new_states[j]));
        }
        Ok(self.states(py))
    }

    /// `steps` RK4 steps of `dt` s for every plant, plant `i` under row `i` of `rotor_speeds`
    /// ((n, 4), rad/s, >= 0), held. The GIL is released while the plants step. Returns the
    /// states, (n, 13).
    #[pyo3(signature = (rotor_speeds, dt, steps = 1))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        rotor_speeds: &Bound<'py, PyAny>,
        dt: f64,
        steps: i64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.bodies.len();
        let w = args::matrix(rotor_speeds, "rotor_speeds", n, 4)?;
        if let Some(i) = w.iter().position(|x| *x < 0.0) {
            return Err(invalid(
                "rotor_speeds",
                format!(
                    "row {}, column {} is {} rad/s: rotor speeds are magnitudes, >= 0",
                    i / 4,
                    i % 4,
                    w[i]
                ),
            ));
        }
        let dt = args::time_step(dt, "dt")?;
        let steps = args::steps(steps, "steps")?;
        let bodies = &mut self.bodies;
        let out = py.detach(move || bodies.step(w, dt, steps));
        PyArray1::from_vec(py, out).reshape([n, STATE_LEN])
    }

    /// Which plants the divergence rule stops (non-finite state, tilt >= 90 deg, or more than
    /// 100 m from `reference_positions`, (n, 3), m, ENU): a bool array (n,).
    fn diverged<'py>(
        &self,
        py: Python<'py>,
        reference_positions: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let n = self.bodies.len();
        let p = args::matrix(reference_positions, "reference_positions", n, 3)?;
        let mut out = Vec::with_capacity(n);
        self.bodies.visit(|i, b| {
            let r = offboard::trajectory::Reference::hold(
                nalgebra::Vector3::new(p[3 * i], p[3 * i + 1], p[3 * i + 2]),
                0.0,
            );
            let s = b.plant.state.observed(b.plant.time);
            out.push(offboard::controller::divergence(&s, &r).is_some());
        });
        Ok(PyArray1::from_vec(py, out))
    }

    /// The states, (n, 13).
    #[getter]
    fn states<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let mut out = Vec::with_capacity(self.bodies.len() * STATE_LEN);
        self.bodies
            .visit(|_, b| out.extend_from_slice(&state_row(&b.plant.state)));
        PyArray1::from_vec(py, out)
            .reshape([self.bodies.len(), STATE_LEN])
            .expect("n rows of 13")
    }

    /// The rotor speeds, (n, 4), rad/s.
    #[getter]
    fn rotor_speeds<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let mut out = Vec::with_capacity(self.bodies.len() * 4);
        self.bodies
            .visit(|_, b| out.extend_from_slice(b.plant.state.rotor_speeds.as_slice()));
        PyArray1::from_vec(py, out)
            .reshape([self.bodies.len(), 4])
            .expect("n rows of 4")
    }

    /// Each plant's simulated time since its reset, s, (n,).
    #[getter]
    fn times<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let mut out = Vec::with_capacity(self.bodies.len());
        self.bodies.visit(|_, b| out.push(b.plant.time));
        PyArray1::from_vec(py, out)
    }

    /// Each plant's seed, (n,).
    #[getter]
    fn seeds<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        PyArray1::from_slice(py, &self.seeds)
    }

    /// The airframe (every plant's) as a dict.
    #[getter]
    fn airframe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json(py, &self.airframe)
    }

    /// The rotor speed that holds the weight, rad/s.
    #[getter]
    fn hover_rotor_speed(&self) -> f64 {
        self.airframe.hover_rotor_speed()
    }

    fn __repr__(&self) -> String {
        format!(
            "VecPlant(n={}, airframe={:?})",
            self.bodies.len(),
            self.airframe.name
        )
    }
}
