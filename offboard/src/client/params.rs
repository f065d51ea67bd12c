//! The parameter protocol: PARAM_REQUEST_READ and PARAM_SET until the PARAM_VALUE that answers
//! them, and the airframe a vehicle publishes through `protocol::sim_params`.

use super::*;

/// The value of parameter `name` if `m` is its PARAM_VALUE.
fn value_of(m: &MavMessage, name: &str) -> Option<f32> {
    match m {
        MavMessage::PARAM_VALUE(p)
            if p.param_id.to_str().unwrap_or("").trim_end_matches('\0') == name =>
        {
            Some(p.param_value)
        }
        _ => None,
    }
}

/// A parameter read's or write's patience, in tries of [`PARAM_TIMEOUT`].
pub const PARAM_ATTEMPTS: u32 = 5;

/// A parameter's patience is this times [`PARAM_ATTEMPTS`] (3.5 s); each try waits as long as
/// the request timer says (`protocol::link::resend::REQUESTS`: 0.5 s at most).
pub const PARAM_TIMEOUT: Duration = Duration::from_millis(700);

impl Client {
    /// Reads one parameter by name, for [`PARAM_ATTEMPTS`] times [`PARAM_TIMEOUT`] (resent
    /// when the request timer runs out).
    pub async fn read_param(&mut self, name: &str) -> Result<f32, ClientError> {
        let (system, component) = (self.system_id, self.component_id);
        let got = self
            .request(
                PARAM_TIMEOUT * PARAM_ATTEMPTS,
                |_| {
                    MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
                        param_index: -1,
                        target_system: system,
                        target_component: component,
                        param_id: name.into(),
                    })
                },
                |m| value_of(m, name),
            )
            .await?;
        got.ok_or_else(|| ClientError::NoAirframe {
            param: name.to_string(),
        })
    }

    /// Writes a parameter (PARAM_SET, REAL32) and waits for the vehicle's PARAM_VALUE echo, as
    /// the parameter protocol says (for [`PARAM_ATTEMPTS`] times [`PARAM_TIMEOUT`], resent when
    /// the request timer runs out). Refused if the echo never comes (no such parameter) or
    /// carries another value (out of the vehicle's range).
    pub async fn write_param(&mut self, name: &str, value: f32) -> Result<(), ClientError> {
        let (system, component) = (self.system_id, self.component_id);
        let echo = self
            .request(
                PARAM_TIMEOUT * PARAM_ATTEMPTS,
                |_| {
                    MavMessage::PARAM_SET(PARAM_SET_DATA {
                        param_value: value,
                        target_system: system,
                        target_component: component,
                        param_id: name.into(),
                        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
                    })
                },
                |m| value_of(m, name),
            )
            .await?;
        match echo {
            Some(v) if v == value => Ok(()),
            Some(v) => Err(ClientError::Refused {
                what: format!("PARAM_SET {name} = {value}"),
                reason: format!("the vehicle kept {v}"),
            }),
            None => Err(ClientError::Refused {
                what: format!("PARAM_SET {name} = {value}"),
                reason: "no PARAM_VALUE answer (the vehicle may not have this parameter)".into(),
            }),
        }
    }

    /// The airframe as the vehicle publishes it (vehicle-sim's SIM_* parameters).
    pub async fn read_airframe(&mut self) -> Result<Airframe, ClientError> {
        let mut a = Airframe::table1();
        a.name = "from-vehicle".into();
        for p in sim_params::with_role(sim_params::Role::Model) {
            let value = self.read_param(p.name).await?;
            (p.set)(&mut a, value as f64);
        }
        if a.layout == protocol::airframe::Layout::Rotors {
            return Err(ClientError::PlacedRotors);
        }
        a.validate()
            .map_err(|e| ClientError::BadAirframe(e.into()))?;
        Ok(a)
    }
}
