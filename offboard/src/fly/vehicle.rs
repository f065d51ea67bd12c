//! The vehicle as a flight reaches it, set up once before anything flies: the link (the
//! heartbeat handshake, a `.tlog` if asked), the airframe (given, or read from the vehicle's
//! `SIM_*` parameters), a scenario's disturbances written to it, the speed its time runs at,
//! and the telemetry streams the flight needs.

use super::console::Speaker;
use super::setpoints::Target;
use super::{FlyConfig, SetpointKind};
use crate::client::Client;
use crate::FlyError;
use mavlink::dialects::common::{ESC_STATUS_DATA, ODOMETRY_DATA};
use mavlink::MessageData;
use protocol::Airframe;
use std::time::Duration;

/// A vehicle set up for a flight.
pub struct Vehicle {
    /// The MAVLink client: the link, the vehicle's telemetry, commands and the setpoint stream.
    pub client: Client,
    /// The vehicle's system and component id, the setpoints' target.
    pub target: Target,
    /// The airframe the setpoints are scaled to (given, or read from the vehicle).
    pub airframe: Airframe,
    /// The vehicle's time runs this many times the wall clock (1 in lockstep).
    pub speed: f64,
}

impl Vehicle {
    /// Connects, reads the airframe (or takes the configured one), writes the scenario's
    /// disturbances, finds the speed and asks for the streams the flight needs.
    pub async fn open(config: &FlyConfig, speaker: &mut Speaker) -> Result<Self, FlyError> {
        let tlog = config
            .tlog
            .as_deref()
            .map(protocol::tlog::Tlog::create)
            .transpose()?;
        let key = config.signing_key.as_ref();
        let mut client =
            Client::connect(&config.address, config.heartbeat_timeout, tlog, key).await?;
        let target = (client.system_id, client.component_id);
        speaker.phase(&format!(
            "vehicle: system {} at {}",
            target.0, config.address
        ));
        let (airframe, source) = match &config.airframe {
            Some(a) => (a.clone(), "given"),
            None => (client.read_airframe().await?, "read from the vehicle"),
        };
        write_vehicle_params(&mut client, config, speaker).await?;
        let speed = speed_of(&mut client, config).await?;
        if speed != 1.0 {
            speaker.phase(&format!(
                "the vehicle runs at {speed} x real time (SIM_SPEED)"
            ));
        }
        // Parameters travel as f32: shown with the precision they carry.
        let a = &airframe;
        speaker.phase(&format!(
            "airframe ({source}): m {} kg, b {:e}, k {:e}, w_max {} rad/s",
            a.mass as f32,
            a.thrust_coefficient as f32,
            a.drag_torque_coefficient as f32,
            a.rotor_speed_max as f32
        ));
        let h = Duration::from_secs_f64(config.controller.h);
        if !config.lockstep {
            client.request_interval(ODOMETRY_DATA::ID, h).await?;
        }
        if config.setpoint == SetpointKind::Attitude {
            // The torques are the vehicle's then: read its rotor speeds every control period.
            client.request_interval(ESC_STATUS_DATA::ID, h).await?;
        }
        Ok(Self {
            client,
            target,
            airframe,
            speed,
        })
    }

    /// The controller's model: the airframe with its mass and inertia scaled by the
    /// configuration's model error.
    pub fn model(&self, config: &FlyConfig) -> Airframe {
        let mut model = self.airframe.clone();
        model.mass *= config.model_scale.0;
        model.inertia = model.inertia.map(|i| i * config.model_scale.1);
        model
    }
}

/// The speed to fly at: 1 in lockstep; else `config.speed`, checked against the vehicle's
/// SIM_SPEED when it publishes its airframe (vehicle-sim), or SIM_SPEED itself when none is
/// given. A vehicle with no airframe parameters (PX4) is not asked: its speed is `config.speed`
/// or 1.
async fn speed_of(client: &mut Client, config: &FlyConfig) -> Result<f64, FlyError> {
    if config.lockstep {
        return match config.speed {
            Some(s) if s != 1.0 => Err(FlyError::Refused {
                what: "--speed".into(),
                reason: "lockstep already runs as fast as the vehicle answers".into(),
            }),
            _ => Ok(1.0),
        };
    }
    let vehicle = if config.airframe.is_none() {
        client.read_param("SIM_SPEED").await.ok().map(f64::from)
    } else {
        None
    };
    match (config.speed, vehicle) {
        (Some(s), Some(v)) if (s - v).abs() > 1e-3 * v => Err(FlyError::Refused {
            what: "--speed".into(),
            reason: format!("the vehicle runs at SIM_SPEED {v}, not {s}"),
        }),
        (s, v) => Ok(s.or(v).unwrap_or(1.0)),
    }
}

/// A scenario's plant disturbances written to the vehicle (each confirmed), and said.
async fn write_vehicle_params(
    client: &mut Client,
    config: &FlyConfig,
    speaker: &mut Speaker,
) -> Result<(), FlyError> {
    for (name, value) in &config.vehicle_params {
        client.write_param(name, *value).await?;
    }
    if !config.vehicle_params.is_empty() {
        speaker.phase(&format!(
            "scenario disturbances set on the vehicle: {}",
            config
                .vehicle_params
                .iter()
                .map(|(k, v)| format!("{k} = {v}"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    Ok(())
}
