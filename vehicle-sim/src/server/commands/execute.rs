//! Carrying out a parsed [`Command`]: [`Server::execute`] returns an [`Outcome`], and
//! [`Server::handle_command`] sends exactly one COMMAND_ACK for it (held until a stored change
//! is on disk), then the requested message, then the reason of a refusal.

use super::parse::{denied, refused, Command, CommandError, RawCommand};
use crate::server::streams::IntervalError;
use crate::server::Server;
use crate::vehicle::{OrbitRequest, Refusal, Reposition};
use mavlink::dialects::common::{
    MavMessage, MavResult, MavSeverity, COMMAND_ACK_DATA, MESSAGE_INTERVAL_DATA,
};
use protocol::mode::FlightMode;
use std::net::SocketAddr;

/// What a command carried out leaves to do after its ACK.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Nothing more.
    Done,
    /// This message follows the ACK (REQUEST_MESSAGE, GET_MESSAGE_INTERVAL).
    Reply(Box<MavMessage>),
    /// A change being written: the ACK waits for this generation to be on disk.
    Stored(u64),
}

impl Server {
    /// Handles one command addressed to us from `from` (`sender`: its system and component)
    /// and sends exactly one COMMAND_ACK to it.
    pub(in crate::server) fn handle_command(
        &mut self,
        raw: RawCommand,
        from: SocketAddr,
        sender: (u8, u8),
    ) {
        let outcome = Command::parse(&raw).and_then(|c| self.execute(c, from, sender));
        let (result, outcome, text) = match outcome {
            Ok(o) => (MavResult::MAV_RESULT_ACCEPTED, o, None),
            Err(e) => {
                let (result, text) = e.result();
                (result, Outcome::Done, text)
            }
        };
        let frame = raw.int.map(|(f, _)| f);
        tracing::debug!(
            "command {:?} (int {frame:?}, params {:?}) from {from}: {result:?}",
            raw.id,
            raw.params
        );
        self.counters.commands += 1;
        self.counters.acks_sent += 1;
        let ack = MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command: raw.id,
            result,
            progress: 0,
            result_param2: 0,
            target_system: sender.0,
            target_component: sender.1,
        });
        match outcome {
            Outcome::Stored(generation) => {
                self.storage
                    .after_saved(generation, Some(from), ack, &mut self.link);
            }
            Outcome::Reply(m) => {
                // A requested message follows its ACK, as PX4 sends it.
                self.link.send_to(from, &ack);
                self.link.send_to(from, &m);
            }
            Outcome::Done => self.link.send_to(from, &ack),
        }
        // The reason for a refusal follows the ACK, so a client waiting for the ACK sees both.
        if let Some(t) = text {
            super::super::say(&mut self.link, MavSeverity::MAV_SEVERITY_WARNING, &t);
        }
    }

    /// PREFLIGHT_STORAGE's parameter action (disarmed only: parameters do not jump in flight).
    fn preflight_storage(&mut self, action: u8) -> Result<Outcome, CommandError> {
        if self.vehicle.armed() {
            return Err(CommandError::Refused(Refusal::NotNow(
                "Storage: disarm first".into(),
            )));
        }
        let no_folder = || denied("Storage: no data folder".into());
        match action {
            0 => {
                let Some(dir) = self.storage.dir().map(|d| d.to_path_buf()) else {
                    return Err(no_folder());
                };
                let defaults = self.storage.defaults();
                let stored = super::super::storage::load_params(&dir, defaults, false)
                    .map_err(|e| denied(format!("{e}").chars().take(50).collect()))?;
                self.vehicle.settings = stored.unwrap_or_else(|| defaults.clone());
                self.vehicle.apply_settings();
                Ok(Outcome::Done)
            }
            1 => self
                .storage
                .save_params(&self.vehicle.settings)
                .map(Outcome::Stored)
                .ok_or_else(no_folder),
            2 | 4 => {
                self.vehicle.settings = self.storage.defaults().clone();
                self.vehicle.apply_settings();
                let saved = self.storage.save_params(&self.vehicle.settings);
                Ok(saved.map_or(Outcome::Done, Outcome::Stored))
            }
            _ => Ok(Outcome::Done), // 3: no sensor calibration to reset
        }
    }

    /// A command's latitude, longitude (deg) and altitude (m AMSL) as the navigator's (east,
    /// north) and height above home, m.
    fn local_target(
        &self,
        latitude_longitude: Option<[f64; 2]>,
        altitude_amsl: Option<f64>,
    ) -> (Option<[f64; 2]>, Option<f64>) {
        let home = self.config.home;
        let east_north = latitude_longitude.map(|[lat, lon]| home.enu(lat, lon));
        (east_north, altitude_amsl.map(|a| a - home.altitude))
    }

    /// Carries out a command from `from` (`sender`); what is left to do after the ACK is the
    /// [`Outcome`].
    fn execute(
        &mut self,
        c: Command,
        from: SocketAddr,
        sender: (u8, u8),
    ) -> Result<Outcome, CommandError> {
        match c {
            Command::PreflightStorage(action) => return self.preflight_storage(action),
            Command::LoggingStart => {
                let home = self.config.home;
                self.logs.start_stream(from, sender, &self.vehicle, home);
            }
            Command::LoggingStop => self.logs.stop_stream(),
            Command::SetMessageInterval { .. }
            | Command::GetMessageInterval { .. }
            | Command::RequestMessage { .. } => return self.message_command(c),
            c => self.flight_command(c)?,
        }
        Ok(Outcome::Done)
    }

    /// The commands the vehicle carries out (arming, modes, missions, failures, targets).
    fn flight_command(&mut self, c: Command) -> Result<(), CommandError> {
        let v = &mut self.vehicle;
        match c {
            Command::Arm => v.arm()?,
            Command::Disarm { force } => v.disarm(force)?,
            Command::SetMode(mode) => v.set_mode(mode)?,
            Command::Takeoff { altitude_amsl } => {
                let home = self.config.home.altitude;
                v.takeoff(altitude_amsl.map(|a| a - home))?;
            }
            Command::Land => v.set_mode(FlightMode::Land)?,
            Command::ReturnToLaunch => v.set_mode(FlightMode::ReturnToLaunch)?,
            Command::MissionStart { first } => {
                if first > 0 {
                    v.set_mission_current(first)?;
                }
                v.set_mode(FlightMode::Mission)?;
            }
            Command::SetMissionCurrent { seq } => v.set_mission_current(seq)?,
            Command::InjectFailure(i) => drop(v.inject_failure(i).map_err(refused)?),
            Command::Reposition {
                speed,
                yaw_ned,
                latitude_longitude,
                altitude_amsl,
            } => {
                let (east_north, up) = self.local_target(latitude_longitude, altitude_amsl);
                self.vehicle.reposition(Reposition {
                    east_north,
                    up,
                    yaw: yaw_ned.map(protocol::frames::yaw_ned_to_enu),
                    speed,
                })?;
            }
            Command::Orbit {
                radius,
                velocity,
                yaw_behaviour,
                latitude_longitude,
                altitude_amsl,
            } => {
                let (center, up) = self.local_target(latitude_longitude, altitude_amsl);
                self.vehicle.orbit(OrbitRequest {
                    radius,
                    velocity,
                    yaw_behaviour,
                    center,
                    up,
                })?;
            }
            // The endpoint's own commands are carried out by `execute`.
            _ => return Err(CommandError::Unsupported),
        }
        Ok(())
    }

    /// SET_MESSAGE_INTERVAL, GET_MESSAGE_INTERVAL, REQUEST_MESSAGE.
    fn message_command(&mut self, c: Command) -> Result<Outcome, CommandError> {
        match c {
            Command::SetMessageInterval { id, interval_us } => {
                let now = self.vehicle.time();
                self.telemetry
                    .streams
                    .set_interval(id, interval_us as f64, now)
                    .map_err(|e| match e {
                        IntervalError::Unsupported => denied(format!("message {id} not available")),
                        IntervalError::Invalid => {
                            denied(format!("interval {interval_us} us invalid"))
                        }
                    })?;
                Ok(Outcome::Done)
            }
            Command::GetMessageInterval { id } => {
                let interval_us = self.telemetry.streams.interval_us(id).unwrap_or(0);
                let m = MESSAGE_INTERVAL_DATA {
                    interval_us,
                    message_id: id as u16,
                };
                Ok(Outcome::Reply(Box::new(MavMessage::MESSAGE_INTERVAL(m))))
            }
            Command::RequestMessage { id } => {
                let msg = self
                    .build(id)
                    .ok_or_else(|| denied(format!("message {id} not available")))?;
                Ok(Outcome::Reply(Box::new(msg)))
            }
            _ => Err(CommandError::Unsupported),
        }
    }
}
