//! The PARAM protocol over the parameter table of [`crate::params`]: PARAM_REQUEST_LIST,
//! PARAM_REQUEST_READ (by index or name) and PARAM_SET, each answered with PARAM_VALUE (all
//! REAL32). A refused write is explained by a STATUSTEXT and echoes the old value.

use super::Server;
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
        value: f32,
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
            value: m.param_value,
        }
    }
}

/// A PARAM id as a string (up to 16 bytes, NUL-terminated when shorter).
pub fn param_name(id: &mavlink::types::CharArray<16>) -> String {
    let bytes: &[u8] = &id[..];
    let end = bytes.iter().position(|b| *b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

impl Server {
    /// Answers a PARAM protocol request from `from`.
    pub(super) fn handle_param(&mut self, request: ParamRequest, from: SocketAddr) {
        match request {
            ParamRequest::List => {
                for i in 0..PARAMS.len() {
                    let v = self.param_value(i);
                    self.link.send_to(from, &v);
                }
            }
            ParamRequest::Read(r) => {
                let index = match &r {
                    ParamRef::Index(i) => Some(*i).filter(|i| *i < PARAMS.len()),
                    ParamRef::Name(name) => params::index_of(name),
                };
                match index {
                    Some(i) => {
                        let v = self.param_value(i);
                        self.link.send_to(from, &v);
                    }
                    None => tracing::debug!("PARAM_REQUEST_READ for unknown {r:?}"),
                }
            }
            ParamRequest::Set { name, value } => self.set_param(&name, value, from),
        }
    }

    fn set_param(&mut self, name: &str, value: f32, from: SocketAddr) {
        match self.vehicle.settings.set(name, value as f64) {
            Ok(i) => {
                self.vehicle.apply_settings();
                tracing::info!("{name} = {value}");
                // Everyone hears a changed value (PX4 broadcasts it), once it is on disk.
                let v = self.param_value(i);
                match self.save_params() {
                    Some(generation) => self.after_saved(generation, None, v),
                    None => self.link.send(&v),
                }
            }
            Err(e) => {
                self.status_text(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("Param refused: {e}"),
                );
                // Echo the old value so the sender knows it did not take.
                if let Some(i) = params::index_of(name) {
                    let v = self.param_value(i);
                    self.link.send_to(from, &v);
                }
            }
        }
    }

    fn param_value(&self, i: usize) -> MavMessage {
        let p = &PARAMS[i];
        MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: self.vehicle.settings.get(i).unwrap_or(0.0) as f32,
            param_count: PARAMS.len() as u16,
            param_index: i as u16,
            param_id: p.name.into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        })
    }
}
