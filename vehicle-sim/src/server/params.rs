//! The PARAM protocol over the parameter table of [`crate::params`]: PARAM_REQUEST_LIST,
//! PARAM_REQUEST_READ (by index or name) and PARAM_SET, each answered with PARAM_VALUE: REAL32,
//! or INT32 for the parameters PX4 types so ([`params::ParamDef::int`]), encoded bytewise as PX4 does
//! (AUTOPILOT_VERSION says PARAM_ENCODE_BYTEWISE). A PARAM_SET is read by its own `param_type`
//! (an integer type bytewise, REAL32 as a float), so a client that writes 2.0 as REAL32 to an
//! INT32 parameter is understood too. A refused write is explained by a STATUSTEXT and echoes
//! the old value.

use super::Io;
use crate::params::Settings;
use crate::params::{self, PARAMS};
use mavlink::dialects::common::{
    MavMessage, MavParamType, MavSeverity, PARAM_REQUEST_READ_DATA, PARAM_SET_DATA,
    PARAM_VALUE_DATA,
};
use std::net::SocketAddr;

/// A PARAM protocol request, parsed.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamRequest {
    /// Send every parameter.
    List,
    /// Send one, by index (`param_index >= 0`) or by name.
    Read(ParamRef),
    /// Write one.
    Set {
        /// Its name.
        name: String,
        /// The value asked for.
        value: f64,
    },
}

/// How a PARAM_REQUEST_READ names its parameter.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamRef {
    /// By index.
    Index(usize),
    /// By name.
    Name(String),
}

impl From<&PARAM_REQUEST_READ_DATA> for ParamRequest {
    fn from(m: &PARAM_REQUEST_READ_DATA) -> Self {
        ParamRequest::Read(if m.param_index >= 0 {
            ParamRef::Index(m.param_index as usize)
        } else {
            ParamRef::Name(param_name(&m.param_id))
        })
    }
}

impl From<&PARAM_SET_DATA> for ParamRequest {
    fn from(m: &PARAM_SET_DATA) -> Self {
        ParamRequest::Set {
            name: param_name(&m.param_id),
            value: decode(m.param_value, m.param_type),
        }
    }
}

/// A PARAM value of type `t` as a number: integer types are encoded bytewise in the float's
/// bytes (MAVLink's PARAM_ENCODE_BYTEWISE, PX4's), REAL32 (and the rest) is the float.
pub fn decode(value: f32, t: MavParamType) -> f64 {
    let b = value.to_le_bytes();
    match t {
        MavParamType::MAV_PARAM_TYPE_INT32 => i32::from_le_bytes(b) as f64,
        MavParamType::MAV_PARAM_TYPE_UINT32 => u32::from_le_bytes(b) as f64,
        MavParamType::MAV_PARAM_TYPE_INT16 => i16::from_le_bytes([b[0], b[1]]) as f64,
        MavParamType::MAV_PARAM_TYPE_UINT16 => u16::from_le_bytes([b[0], b[1]]) as f64,
        MavParamType::MAV_PARAM_TYPE_INT8 => b[0] as i8 as f64,
        MavParamType::MAV_PARAM_TYPE_UINT8 => b[0] as f64,
        _ => value as f64,
    }
}

/// A PARAM id as a string (up to 16 bytes, NUL-terminated when shorter).
pub fn param_name(id: &mavlink::types::CharArray<16>) -> String {
    let bytes: &[u8] = &id[..];
    let end = bytes.iter().position(|b| *b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

/// Answers a PARAM protocol request from `from`: reads from `io`'s vehicle, writes to it (each
/// change kept in the data folder, its PARAM_VALUE sent to everyone once on disk).
pub fn handle(request: ParamRequest, from: SocketAddr, io: &mut Io) {
    match request {
        ParamRequest::List => {
            for i in 0..PARAMS.len() {
                let v = value(&io.vehicle.settings, i);
                io.link.send_to(from, &v);
            }
        }
        ParamRequest::Read(r) => {
            let index = match &r {
                ParamRef::Index(i) => Some(*i).filter(|i| *i < PARAMS.len()),
                ParamRef::Name(name) => params::index_of(name),
            };
            match index {
                Some(i) => {
                    let v = value(&io.vehicle.settings, i);
                    io.link.send_to(from, &v);
                }
                None => tracing::debug!("PARAM_REQUEST_READ for unknown {r:?}"),
            }
        }
        ParamRequest::Set { name, value } => set(&name, value, from, io),
    }
}

fn set(name: &str, new: f64, from: SocketAddr, io: &mut Io) {
    match io.vehicle.settings.set(name, new) {
        Ok(i) => {
            io.vehicle.apply_settings();
            tracing::info!("{name} = {new}");
            // Everyone hears a changed value (PX4 broadcasts it), once it is on disk.
            let v = value(&io.vehicle.settings, i);
            match io.storage.save_params(&io.vehicle.settings) {
                Some(generation) => io.storage.after_saved(generation, None, v, io.link),
                None => io.link.send(&v),
            }
        }
        Err(e) => {
            io.say(
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("Param refused: {e}"),
            );
            // Echo the old value so the sender knows it did not take.
            if let Some(i) = params::index_of(name) {
                let v = value(&io.vehicle.settings, i);
                io.link.send_to(from, &v);
            }
        }
    }
}

/// PARAM_VALUE of parameter `i` of `settings`.
fn value(settings: &Settings, i: usize) -> MavMessage {
    let p = &PARAMS[i];
    let (param_value, param_type) = encode(p.name, settings.get(i).unwrap_or(0.0));
    MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
        param_value,
        param_count: PARAMS.len() as u16,
        param_index: i as u16,
        param_id: p.name.into(),
        param_type,
    })
}

/// A parameter's value on the wire: INT32 bytewise for PX4's integer parameters, else REAL32.
pub fn encode(name: &str, value: f64) -> (f32, MavParamType) {
    if params::is_int(name) {
        let bits = (value.round() as i32).to_le_bytes();
        (f32::from_le_bytes(bits), MavParamType::MAV_PARAM_TYPE_INT32)
    } else {
        (value as f32, MavParamType::MAV_PARAM_TYPE_REAL32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_parameters_travel_bytewise_and_floats_as_floats() {
        let (v, t) = encode("COM_LOW_BAT_ACT", 3.0);
        assert_eq!(t, MavParamType::MAV_PARAM_TYPE_INT32);
        assert_eq!(v.to_le_bytes(), 3i32.to_le_bytes());
        assert_eq!(decode(v, t), 3.0);
        let (v, t) = encode("MPC_XY_CRUISE", 5.5);
        assert_eq!((v, t), (5.5, MavParamType::MAV_PARAM_TYPE_REAL32));
        // A client writing 2.0 as REAL32 to an INT32 parameter means 2.
        assert_eq!(decode(2.0, MavParamType::MAV_PARAM_TYPE_REAL32), 2.0);
        assert_eq!(
            decode(
                f32::from_le_bytes((-7i32).to_le_bytes()),
                MavParamType::MAV_PARAM_TYPE_INT32
            ),
            -7.0
        );
        assert_eq!(
            decode(
                f32::from_le_bytes([200, 0, 0, 0]),
                MavParamType::MAV_PARAM_TYPE_UINT8
            ),
            200.0
        );
    }
}
