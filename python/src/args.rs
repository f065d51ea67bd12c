//! Arguments from Python, checked before anything is stepped: every refusal is a `ValueError`
//! that names the argument, and leaves the object as it was.
//!
//! The state vector of the package (13 floats, the paper's frames): position `p` (m, ENU),
//! velocity `v` (m/s, ENU), attitude quaternion `q = (w, x, y, z)` (body FLU -> world ENU),
//! body rates `Omega` (rad/s, FLU).

use nalgebra::{UnitQuaternion, Vector3, Vector4};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use offboard::trajectory::Reference;
use plant::State;
use protocol::VehicleState;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

/// Length of the state vector.
pub const STATE_LEN: usize = 13;

/// A `ValueError` naming `name`.
pub fn invalid(name: &str, why: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("{name}: {why}"))
}

/// `obj` as a contiguous float64 numpy array (a list, a tuple or an array of another dtype is
/// converted; a string or an object that is no number is refused).
pub fn float_array<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    if let Ok(a) = obj.cast::<PyArray1<f64>>() {
        if a.is_contiguous() {
            return Ok(obj.clone());
        }
    }
    if let Ok(a) = obj.cast::<PyArray2<f64>>() {
        if a.is_contiguous() {
            return Ok(obj.clone());
        }
    }
    if obj.is_instance_of::<pyo3::types::PyString>() {
        return Err(invalid(name, "expected numbers, got a string"));
    }
    let np = obj.py().import("numpy")?;
    let kwargs = PyDict::new(obj.py());
    kwargs.set_item("dtype", "float64")?;
    np.call_method("ascontiguousarray", (obj,), Some(&kwargs))
        .map_err(|e| invalid(name, format!("expected an array of numbers ({e})")))
}

/// A flat vector of exactly `len` finite floats.
pub fn vector(obj: &Bound<'_, PyAny>, name: &str, len: usize) -> PyResult<Vec<f64>> {
    let arr = float_array(obj, name)?;
    let arr = arr.cast::<PyArray1<f64>>().map_err(|_| {
        invalid(
            name,
            format!("expected shape ({len},), got {}", shape(&arr)),
        )
    })?;
    if arr.len() != len {
        return Err(invalid(
            name,
            format!("expected shape ({len},), got ({},)", arr.len()),
        ));
    }
    // A copy, so nothing of the caller's array is held (or borrowed) past this call.
    let v = arr.to_vec().map_err(|e| invalid(name, e))?;
    finite(&v, name)?;
    Ok(v)
}

/// An `(n, m)` array of finite floats, row-major, and its `n`.
pub fn matrix(obj: &Bound<'_, PyAny>, name: &str, n: usize, m: usize) -> PyResult<Vec<f64>> {
    let arr = float_array(obj, name)?;
    let arr = arr.cast::<PyArray2<f64>>().map_err(|_| {
        invalid(
            name,
            format!("expected shape ({n}, {m}), got {}", shape(&arr)),
        )
    })?;
    if arr.shape() != [n, m] {
        return Err(invalid(
            name,
            format!("expected shape ({n}, {m}), got {:?}", arr.shape()),
        ));
    }
    // A copy, so nothing of the caller's array is held (or borrowed) past this call.
    let v = arr.to_vec().map_err(|e| invalid(name, e))?;
    finite(&v, name)?;
    Ok(v)
}

fn shape(obj: &Bound<'_, PyAny>) -> String {
    obj.getattr("shape")
        .and_then(|s| s.str().map(|s| s.to_string()))
        .unwrap_or_else(|_| "no array".into())
}

/// Refuses NaN and infinities.
pub fn finite(v: &[f64], name: &str) -> PyResult<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(invalid(
            name,
            format!("element {i} is {} (every value must be finite)", v[i]),
        )),
        None => Ok(()),
    }
}

/// A rotor-speed command: four finite speeds >= 0, rad/s.
pub fn rotor_speeds(v: &[f64], name: &str) -> PyResult<Vector4<f64>> {
    if let Some(i) = v.iter().position(|x| *x < 0.0) {
        return Err(invalid(
            name,
            format!(
                "element {i} is {} rad/s: rotor speeds are magnitudes, >= 0",
                v[i]
            ),
        ));
    }
    Ok(Vector4::new(v[0], v[1], v[2], v[3]))
}

/// A time step, s: finite and in `(0, 1]`.
pub fn time_step(dt: f64, name: &str) -> PyResult<f64> {
    if dt.is_finite() && dt > 0.0 && dt <= 1.0 {
        Ok(dt)
    } else {
        Err(invalid(name, format!("must be in (0, 1] s, got {dt}")))
    }
}

/// A count of steps: at least 1.
pub fn steps(n: i64, name: &str) -> PyResult<usize> {
    if n >= 1 {
        Ok(n as usize)
    } else {
        Err(invalid(name, format!("must be at least 1, got {n}")))
    }
}

/// A unit quaternion `(w, x, y, z)` from four finite values whose norm is within 1e-3 of 1
/// (then normalised).
pub fn quaternion(v: &[f64], name: &str) -> PyResult<UnitQuaternion<f64>> {
    let q = nalgebra::Quaternion::new(v[0], v[1], v[2], v[3]);
    let norm = q.norm();
    if (norm - 1.0).abs() > 1e-3 {
        return Err(invalid(
            name,
            format!("the quaternion (w, x, y, z) has norm {norm}, expected 1"),
        ));
    }
    Ok(UnitQuaternion::new_normalize(q))
}

/// A 13-vector (position, velocity, quaternion w x y z, body rates) as the plant's state, the
/// rotor speeds given apart.
pub fn state(v: &[f64], name: &str, rotors: Vector4<f64>) -> PyResult<State> {
    Ok(State {
        position: Vector3::new(v[0], v[1], v[2]),
        velocity: Vector3::new(v[3], v[4], v[5]),
        attitude: quaternion(&v[6..10], name)?,
        body_rates: Vector3::new(v[10], v[11], v[12]),
        rotor_speeds: rotors,
    })
}

/// A 13-vector as what a controller measures at `time` s.
pub fn vehicle_state(v: &[f64], name: &str, time: f64) -> PyResult<VehicleState> {
    Ok(state(v, name, Vector4::zeros())?.observed(time))
}

/// The state as 13 floats, in the order of the package's state vector.
pub fn write_state(s: &VehicleState, out: &mut [f64]) {
    let q = s.attitude.quaternion();
    out[0..3].copy_from_slice(s.position.as_slice());
    out[3..6].copy_from_slice(s.velocity.as_slice());
    out[6..10].copy_from_slice(&[q.w, q.i, q.j, q.k]);
    out[10..13].copy_from_slice(s.body_rates.as_slice());
}

/// The plant's state as 13 floats.
pub fn state_row(s: &State) -> [f64; STATE_LEN] {
    let mut out = [0.0; STATE_LEN];
    write_state(&s.observed(0.0), &mut out);
    out
}

/// A reference from a dict: `position` (m, ENU, required), `velocity` (m/s), `acceleration`
/// (m/s^2), `jerk` (m/s^3), each three floats, zero when absent; `yaw` (rad, ENU), 0 when
/// absent.
pub fn reference(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Reference> {
    let d = obj.cast::<PyDict>().map_err(|_| {
        invalid(
            name,
            "expected a dict with position (and velocity, acceleration, jerk, yaw)",
        )
    })?;
    for key in d.keys() {
        let k: String = key.extract().unwrap_or_default();
        if !["position", "velocity", "acceleration", "jerk", "yaw"].contains(&k.as_str()) {
            return Err(invalid(
                name,
                format!("unknown key {key}: expected position, velocity, acceleration, jerk, yaw"),
            ));
        }
    }
    let v3 = |key: &str, required: bool| -> PyResult<Vector3<f64>> {
        match d.get_item(key)? {
            Some(x) => Ok(Vector3::from_column_slice(&vector(
                &x,
                &format!("{name}[{key:?}]"),
                3,
            )?)),
            None if required => Err(invalid(name, format!("{key:?} is required"))),
            None => Ok(Vector3::zeros()),
        }
    };
    let yaw = match d.get_item("yaw")? {
        Some(y) => {
            let y: f64 = y
                .extract()
                .map_err(|_| invalid(&format!("{name}[\"yaw\"]"), "expected a number"))?;
            finite(&[y], &format!("{name}[\"yaw\"]"))?;
            y
        }
        None => 0.0,
    };
    Ok(Reference {
        position: v3("position", true)?,
        velocity: v3("velocity", false)?,
        acceleration: v3("acceleration", false)?,
        jerk: v3("jerk", false)?,
        yaw,
    })
}

/// A reference as a dict of numpy arrays (and the yaw as a float).
pub fn reference_dict<'py>(py: Python<'py>, r: &Reference) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("position", PyArray1::from_slice(py, r.position.as_slice()))?;
    d.set_item("velocity", PyArray1::from_slice(py, r.velocity.as_slice()))?;
    d.set_item(
        "acceleration",
        PyArray1::from_slice(py, r.acceleration.as_slice()),
    )?;
    d.set_item("jerk", PyArray1::from_slice(py, r.jerk.as_slice()))?;
    d.set_item("yaw", r.yaw)?;
    Ok(d)
}

/// A Python value as a TOML value (a scenario key's value): bool, int, float, str, a sequence or
/// an array, a dict.
pub fn toml_value(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<toml::Value> {
    if let Ok(b) = obj.cast::<pyo3::types::PyBool>() {
        return Ok(toml::Value::Boolean(b.is_true()));
    }
    if obj.is_instance_of::<pyo3::types::PyInt>() {
        let i: i64 = obj.extract()?;
        return Ok(toml::Value::Integer(i));
    }
    if let Ok(s) = obj.cast::<pyo3::types::PyString>() {
        return Ok(toml::Value::String(s.extract::<String>()?));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, v) in d.iter() {
            let k: String = k
                .extract()
                .map_err(|_| invalid(name, "keys must be strings"))?;
            let inner = format!("{name}.{k}");
            t.insert(k, toml_value(&v, &inner)?);
        }
        return Ok(toml::Value::Table(t));
    }
    if let Ok(x) = obj.extract::<f64>() {
        if obj.hasattr("__len__")? {
            // A 0-d array is a number; anything longer is a list below.
        } else {
            return Ok(toml::Value::Float(x));
        }
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() || obj.hasattr("tolist")? {
        let list = if obj.hasattr("tolist")? {
            obj.call_method0("tolist")?
        } else {
            obj.clone()
        };
        if let Ok(x) = list.extract::<f64>() {
            return Ok(toml::Value::Float(x));
        }
        let mut out = Vec::new();
        for item in list.try_iter()? {
            out.push(toml_value(&item?, name)?);
        }
        return Ok(toml::Value::Array(out));
    }
    Err(invalid(
        name,
        format!(
            "cannot be given as a scenario value: {}",
            obj.get_type().name()?
        ),
    ))
}
