//! `Plant.run`: a flight of N steps recorded as arrays, from held commands, one command a
//! step, a Python function, or the paper's controller (flown as `reproduce` flies it).

use crate::args::{self, invalid, state_row, STATE_LEN};
use crate::laws::Controller;
use nalgebra::Vector4;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use offboard::controller::{divergence, Divergence};
use offboard::trajectory::Trajectory;
use plant::Body;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Where the rotor speeds of a flight come from (other than a controller).
pub enum Commands {
    /// The same command every step, rad/s.
    Held(Vector4<f64>),
    /// Row `i` at step `i`, rad/s, row-major (N, 4).
    Rows(Vec<f64>),
    /// `f(t, state) -> 4 floats`, called every step.
    Function(Py<PyAny>),
}

impl Commands {
    /// `source` read for a flight of `n` steps.
    pub fn of(source: &Bound<'_, PyAny>, n: usize) -> PyResult<Self> {
        if source.is_callable() {
            return Ok(Commands::Function(source.clone().unbind()));
        }
        let expected = format!(
            "expected 4 rotor speeds, an ({n}, 4) array (one row a step), a function \
             f(t, state) or a Controller"
        );
        let arr = args::float_array(source, "source").map_err(|_| invalid("source", &expected))?;
        if arr.cast::<PyArray1<f64>>().is_ok() {
            let v = args::vector(&arr, "source", 4)?;
            return Ok(Commands::Held(args::rotor_speeds(&v, "source")?));
        }
        if arr.cast::<PyArray2<f64>>().is_ok() {
            let v = args::matrix(&arr, "source", n, 4)?;
            if let Some(i) = v.iter().position(|x| *x < 0.0) {
                return Err(invalid(
                    "source",
                    format!("row {} holds {} rad/s: rotor speeds are >= 0", i / 4, v[i]),
                ));
            }
            return Ok(Commands::Rows(v));
        }
        Err(invalid("source", expected))
    }

    fn at(&self, py: Python<'_>, i: usize, t: f64, state: &[f64]) -> PyResult<Vector4<f64>> {
        match self {
            Commands::Held(w) => Ok(*w),
            Commands::Rows(v) => Ok(Vector4::from_column_slice(&v[4 * i..4 * i + 4])),
            Commands::Function(f) => {
                let s = PyArray1::from_slice(py, state);
                let out = f.bind(py).call1((t, s))?;
                let name = format!("source(t={t}, state) result");
                args::rotor_speeds(&args::vector(&out, &name, 4)?, &name)
            }
        }
    }
}

/// A flight's record.
pub struct Flight {
    n: usize,
    t: Vec<f64>,
    states: Vec<f64>,
    commands: Vec<f64>,
    stopped: Option<(f64, String)>,
}

impl Flight {
    /// An empty record for `n` steps.
    pub fn new(n: usize) -> Self {
        Self {
            n,
            t: Vec::with_capacity(n + 1),
            states: Vec::with_capacity((n + 1) * STATE_LEN),
            commands: Vec::with_capacity(n * 4),
            stopped: None,
        }
    }

    fn record(&mut self, body: &Body) {
        self.t.push(body.plant.time);
        self.states.extend_from_slice(&state_row(&body.plant.state));
    }

    /// Flies `commands`. Runs on a copy of `body`, kept only when every command was good.
    pub fn commanded(
        &mut self,
        py: Python<'_>,
        body: &mut Body,
        commands: &mut Commands,
        dt: f64,
    ) -> PyResult<()> {
        let mut b = body.clone();
        self.record(&b);
        for i in 0..self.n {
            if !b.plant.state.is_finite() {
                self.stopped = Some((b.plant.time, Divergence::NonFinite.to_string()));
                break;
            }
            let row = state_row(&b.plant.state);
            let w = commands.at(py, i, b.plant.time, &row)?;
            self.commands.extend_from_slice(w.as_slice());
            b.step(&w, dt);
            self.record(&b);
        }
        *body = b;
        Ok(())
    }

    /// Flies the controller every `h` s on what the sensors measure, physics every `dt` s, as
    /// `reproduce` does (no control delay): the divergence rule on the truth, the measurement,
    /// the command, held over the substeps. Runs on copies, kept only when it succeeds.
    pub fn controlled(
        &mut self,
        py: Python<'_>,
        body: &mut Body,
        c: &mut Controller,
        trajectory: &dyn Trajectory,
        dt: f64,
    ) -> PyResult<()> {
        let h = c.inner.config().h;
        let sub = (h / dt).round();
        if sub < 1.0 || (sub * dt - h).abs() > 1e-9 * h {
            return Err(invalid(
                "dt",
                format!("{dt} s does not divide the controller's period h = {h} s"),
            ));
        }
        let sub = sub as usize;
        let mut b = body.clone();
        let mut ctl = c.inner.clone();
        let t0 = b.plant.time;
        self.record(&b);
        let mut k = 0usize;
        'flight: while k * sub < self.n {
            let t = t0 + k as f64 * h;
            let truth = b.plant.state.observed(t);
            let r = trajectory.sample(t);
            if let Some(d) = divergence(&truth, &r) {
                self.stopped = Some((t, d.to_string()));
                break;
            }
            let measured = b.measure(h);
            let out = match Controller::sample(py, c.position_law(), &mut ctl, &measured, &r)? {
                Ok(out) => out,
                Err(_) => {
                    self.stopped = Some((t, Divergence::NonFinite.to_string()));
                    break 'flight;
                }
            };
            for _ in 0..sub.min(self.n - k * sub) {
                self.commands.extend_from_slice(out.rotor_speeds.as_slice());
                b.step(&out.rotor_speeds, dt);
                self.record(&b);
            }
            c.last = Some(out);
            k += 1;
        }
        *body = b;
        c.inner = ctl;
        Ok(())
    }

    /// `{"t", "state", "rotor_speeds", "divergence"}`.
    pub fn into_dict(self, py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        let d = PyDict::new(py);
        let rows = self.t.len();
        let steps = self.commands.len() / 4;
        d.set_item("t", PyArray1::from_vec(py, self.t))?;
        d.set_item(
            "state",
            PyArray1::from_vec(py, self.states).reshape([rows, STATE_LEN])?,
        )?;
        d.set_item(
            "rotor_speeds",
            PyArray1::from_vec(py, self.commands).reshape([steps, 4])?,
        )?;
        match self.stopped {
            None => d.set_item("divergence", py.None())?,
            Some((t, why)) => {
                let s = PyDict::new(py);
                s.set_item("t", t)?;
                s.set_item("reason", why)?;
                d.set_item("divergence", s)?;
            }
        }
        Ok(d)
    }
}
