//! `VecPlant`: `n` of the plant crate's [`plant::Body`] stepped at once, over the cores with
//! the GIL released ([`crate::lanes`]); each is a lone `Plant` with the same seed, bit for bit.

use crate::args::{self, invalid, state_row, STATE_LEN};
use crate::lanes::Lanes;
use crate::plant::{airframe_of, body, json};
use nalgebra::Vector4;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use plant::{Airframe, State};
use pyo3::prelude::*;
use pyo3::types::PyDict;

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
