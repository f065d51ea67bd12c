//! `zuo_quad._native`: the extension module of the `zuo_quad` Python package. It wraps
//! the plant crate's body, vehicle-sim's attitude loop and MAVLink endpoint, and the offboard's laws and
//! `reproduce`; it computes nothing of its own. The Python side (`zuo_quad/`) adds the
//! Gymnasium environments and the `VehicleSim` context manager.
//!
//! - [`args`]: arguments checked (shapes, finiteness, ranges) into the libraries' types;
//! - [`scenario`]: keyword arguments read as scenario keys, by the offboard's scenario code;
//! - [`plant`]: `Plant` over the plant crate's `Body`;
//! - [`vec_plant`]: `VecPlant`, `n` of them at once;
//! - [`lanes`]: a `VecPlant`'s plants in parts, one a core, stepped side by side;
//! - [`flight`]: `Plant.run`'s loop and record;
//! - [`laws`]: `Controller`, the paper's whole law;
//! - [`parts`]: its parts one by one (`PositionLaw`, `TrackingDifferentiator`, `AttitudeLaw`,
//!   `Mixer`, `attitude_command`, `thrust`);
//! - [`trajectory`]: `Trajectory`, the divergence rule, quaternions and Euler angles;
//! - [`vehicle_loop`]: `AttitudeLoop`, vehicle-sim's attitude and rate loops;
//! - [`reproduce`](mod@reproduce): `reproduce()`;
//! - [`server`]: `VehicleServer`, vehicles in-process.

mod args;
mod flight;
mod lanes;
mod laws;
mod parts;
mod plant;
mod reproduce;
mod scenario;
mod server;
mod trajectory;
mod vec_plant;
mod vehicle_loop;

use pyo3::prelude::*;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<plant::Plant>()?;
    m.add_class::<vec_plant::VecPlant>()?;
    m.add_class::<laws::Controller>()?;
    m.add_class::<parts::PositionLaw>()?;
    m.add_class::<parts::TrackingDifferentiator>()?;
    m.add_class::<parts::AttitudeLaw>()?;
    m.add_class::<parts::Mixer>()?;
    m.add_class::<trajectory::Trajectory>()?;
    m.add_class::<vehicle_loop::AttitudeLoop>()?;
    m.add_class::<server::VehicleServer>()?;
    m.add_function(wrap_pyfunction!(parts::attitude_command, m)?)?;
    m.add_function(wrap_pyfunction!(parts::thrust, m)?)?;
    m.add_function(wrap_pyfunction!(trajectory::divergence, m)?)?;
    m.add_function(wrap_pyfunction!(trajectory::quaternion_from_euler, m)?)?;
    m.add_function(wrap_pyfunction!(trajectory::euler_from_quaternion, m)?)?;
    m.add_function(wrap_pyfunction!(reproduce::reproduce, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
