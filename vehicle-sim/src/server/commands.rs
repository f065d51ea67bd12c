//! The MAVLink command protocol: COMMAND_LONG / COMMAND_INT -> a typed [`Command`] ->
//! exactly one COMMAND_ACK (then the requested message, then the reason of a refusal).
//!
//! Parsing reads the seven parameters once, by name; executing never looks at a raw parameter.

use super::Server;
use crate::vehicle::Refusal;
use mavlink::dialects::common::{
    MavCmd, MavMessage, MavModeFlag, MavResult, MavSeverity, AUTOPILOT_VERSION_DATA,
    COMMAND_ACK_DATA, COMMAND_INT_DATA, COMMAND_LONG_DATA, MESSAGE_INTERVAL_DATA,
};
use mavlink::MessageData;
use protocol::mode::FlightMode;
use std::net::SocketAddr;

/// PX4's magic number for a forced disarm in the air (COMPONENT_ARM_DISARM param2).
const FORCE_DISARM: f32 = 21196.0;

/// A command as received: its id and param1..param7 (COMMAND_INT's x, y become params 5, 6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawCommand {
    /// Which command.
    pub id: MavCmd,
    /// param1..param7.
    pub params: [f32; 7],
}

impl From<&COMMAND_LONG_DATA> for RawCommand {
    fn from(m: &COMMAND_LONG_DATA) -> Self {
        Self {
            id: m.command,
            params: protocol::peer::command_params(m),
        }
    }
}

impl From<&COMMAND_INT_DATA> for RawCommand {
    fn from(m: &COMMAND_INT_DATA) -> Self {
        Self {
            id: m.command,
            params: [
                m.param1, m.param2, m.param3, m.param4, m.x as f32, m.y as f32, m.z,
            ],
        }
    }
}

/// A command this vehicle carries out, with its parameters typed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Command {
    /// COMPONENT_ARM_DISARM, param1 = 1.
    Arm,
    /// PREFLIGHT_STORAGE, param1 (PREFLIGHT_STORAGE_PARAMETER_ACTION): 0 read the stored
    /// parameters, 1 write them, 2 or 4 reset them to the defaults, 3 reset sensor calibration
    /// (we have none). Mission storage (param2) is ignored, as PX4 ignores it.
    PreflightStorage(u8),
    /// COMPONENT_ARM_DISARM, param1 = 0; `force` when param2 is PX4's 21196.
    Disarm {
        /// Disarm even in the air.
        force: bool,
    },
    /// DO_SET_MODE with CUSTOM_MODE_ENABLED: param2 main mode, param3 sub mode (PX4).
    SetMode(FlightMode),
    /// NAV_TAKEOFF: param7 altitude above mean sea level, m (`None`: `MIS_TAKEOFF_ALT`).
    Takeoff {
        /// m AMSL.
        altitude_amsl: Option<f64>,
    },
    /// NAV_LAND.
    Land,
    /// NAV_RETURN_TO_LAUNCH.
    ReturnToLaunch,
    /// MISSION_START: fly the mission from item param1.
    MissionStart {
        /// First item.
        first: usize,
    },
    /// DO_SET_MISSION_CURRENT: param1 the item to fly next.
    SetMissionCurrent {
        /// Item.
        seq: usize,
    },
    /// SET_MESSAGE_INTERVAL: param1 message id, param2 interval in µs (0 default, -1 off).
    SetMessageInterval {
        /// Message id.
        id: u32,
        /// µs.
        interval_us: f32,
    },
    /// GET_MESSAGE_INTERVAL: param1 message id; answered with MESSAGE_INTERVAL.
    GetMessageInterval {
        /// Message id.
        id: u32,
    },
    /// REQUEST_MESSAGE (param1 message id), or REQUEST_AUTOPILOT_CAPABILITIES.
    RequestMessage {
        /// Message id.
        id: u32,
    },
}

/// Outcome of a command other than acceptance, and its COMMAND_ACK result.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum CommandError {
    /// We do not implement it: UNSUPPORTED.
    Unsupported,
    /// The vehicle refused it: DENIED or TEMPORARILY_REJECTED, with the reason.
    Refused(Refusal),
}

impl From<Refusal> for CommandError {
    fn from(r: Refusal) -> Self {
        CommandError::Refused(r)
    }
}

impl CommandError {
    /// The COMMAND_ACK result and the STATUSTEXT that explains it.
    fn result(self) -> (MavResult, Option<String>) {
        match self {
            CommandError::Unsupported => (MavResult::MAV_RESULT_UNSUPPORTED, None),
            CommandError::Refused(Refusal::Denied(t)) => (MavResult::MAV_RESULT_DENIED, Some(t)),
            CommandError::Refused(Refusal::NotNow(t)) => {
                (MavResult::MAV_RESULT_TEMPORARILY_REJECTED, Some(t))
            }
        }
    }
}

fn denied(text: String) -> CommandError {
    CommandError::Refused(Refusal::Denied(text))
}

impl Command {
    /// Reads a command's parameters; refuses malformed ones, `Unsupported` for the rest.
    pub(super) fn parse(c: &RawCommand) -> Result<Self, CommandError> {
        let p = c.params;
        Ok(match c.id {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => match p[0] {
                1.0 => Command::Arm,
                0.0 => Command::Disarm {
                    force: p[1] == FORCE_DISARM,
                },
                other => {
                    return Err(denied(format!(
                        "ARM_DISARM param1 must be 0 or 1, got {other}"
                    )))
                }
            },
            MavCmd::MAV_CMD_DO_SET_MODE => Command::SetMode(parse_mode(p[0], p[1], p[2])?),
            MavCmd::MAV_CMD_NAV_TAKEOFF => Command::Takeoff {
                altitude_amsl: p[6].is_finite().then_some(p[6] as f64),
            },
            MavCmd::MAV_CMD_NAV_LAND => Command::Land,
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => Command::ReturnToLaunch,
            MavCmd::MAV_CMD_MISSION_START => Command::MissionStart {
                first: item_index(p[0])?,
            },
            MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT => Command::SetMissionCurrent {
                seq: item_index(p[0])?,
            },
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                if !(0.0..65536.0).contains(&p[0]) {
                    return Err(denied(format!("message id {} invalid", p[0])));
                }
                Command::SetMessageInterval {
                    id: p[0] as u32,
                    interval_us: p[1],
                }
            }
            #[allow(deprecated)]
            MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL => Command::GetMessageInterval { id: p[0] as u32 },
            MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                if !(p[0].is_finite() && p[0] >= 0.0) {
                    return Err(denied(format!("message id {} invalid", p[0])));
                }
                Command::RequestMessage { id: p[0] as u32 }
            }
            #[allow(deprecated)]
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => Command::RequestMessage {
                id: AUTOPILOT_VERSION_DATA::ID,
            },
            MavCmd::MAV_CMD_PREFLIGHT_STORAGE => match p[0] {
                a if a == 0.0 || a == 1.0 || a == 2.0 || a == 3.0 || a == 4.0 => {
                    Command::PreflightStorage(a as u8)
                }
                a => return Err(denied(format!("Storage action {a} unknown"))),
            },
            _ => return Err(CommandError::Unsupported),
        })
    }
}

/// A mission item index from a command parameter (non-negative, whole, finite).
fn item_index(p: f32) -> Result<usize, CommandError> {
    if p.is_finite() && p >= 0.0 && p.fract() == 0.0 {
        Ok(p as usize)
    } else {
        Err(denied(format!("mission item {p} invalid")))
    }
}

/// DO_SET_MODE's `base_mode` (must have CUSTOM_MODE_ENABLED; MAVSDK also sets the armed bit, so
/// only bit 0 is tested), PX4 main and sub mode.
fn parse_mode(base: f32, main: f32, sub: f32) -> Result<FlightMode, CommandError> {
    let custom = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits();
    if !base.is_finite() || (base as u32 as u8 & custom) == 0 {
        return Err(denied(
            "DO_SET_MODE needs CUSTOM_MODE_ENABLED in param1".into(),
        ));
    }
    FlightMode::from_px4(main as u8, sub as u8)
        .ok_or_else(|| denied(format!("Mode main {main} sub {sub} not supported")))
}

impl Server {
    /// Handles one command addressed to us and sends exactly one COMMAND_ACK to the sender.
    pub(super) fn handle_command(&mut self, raw: RawCommand, from: SocketAddr, sender: (u8, u8)) {
        // A stored change is acknowledged once it is on disk.
        let mut stored = None;
        let outcome = Command::parse(&raw).and_then(|c| match c {
            Command::PreflightStorage(action) => {
                stored = self.preflight_storage(action)?;
                Ok(None)
            }
            c => self.execute(c),
        });
        let (result, reply, text) = match outcome {
            Ok(reply) => (MavResult::MAV_RESULT_ACCEPTED, reply, None),
            Err(e) => {
                let (result, text) = e.result();
                (result, None, text)
            }
        };
        tracing::debug!("command {:?} from {from}: {:?}", raw.id, result);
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
        match stored {
            Some(generation) => self.after_saved(generation, Some(from), ack),
            None => self.link.send_to(from, &ack),
        }
        // A requested message follows its ACK, as PX4 sends it.
        if let Some(m) = reply {
            self.link.send_to(from, &m);
        }
        // The reason for a refusal follows the ACK, so a client waiting for the ACK sees both.
        if let Some(t) = text {
            self.status_text(MavSeverity::MAV_SEVERITY_WARNING, &t);
        }
        self.flush_events();
    }

    /// PREFLIGHT_STORAGE's parameter action (disarmed only: parameters do not jump in flight);
    /// the generation whose write the ACK waits for.
    fn preflight_storage(&mut self, action: u8) -> Result<Option<u64>, CommandError> {
        if self.vehicle.armed() {
            return Err(CommandError::Refused(Refusal::NotNow(
                "Storage: disarm first".into(),
            )));
        }
        match action {
            0 => {
                let Some(dir) = self.store.as_ref().map(|s| s.dir().to_path_buf()) else {
                    return Err(denied("Storage: no data folder".into()));
                };
                let stored = super::storage::load_params(&dir, &self.defaults, false)
                    .map_err(|e| denied(format!("{e}").chars().take(50).collect()))?;
                self.vehicle.settings = stored.unwrap_or_else(|| self.defaults.clone());
                self.vehicle.apply_settings();
                Ok(None)
            }
            1 => match self.save_params() {
                Some(g) => Ok(Some(g)),
                None => Err(denied("Storage: no data folder".into())),
            },
            2 | 4 => {
                self.vehicle.settings = self.defaults.clone();
                self.vehicle.apply_settings();
                Ok(self.save_params())
            }
            _ => Ok(None), // 3: no sensor calibration to reset
        }
    }

    /// Carries out a command; `Ok(Some(m))` is a message to send after the ACK.
    fn execute(&mut self, c: Command) -> Result<Option<MavMessage>, CommandError> {
        match c {
            Command::PreflightStorage(_) => {}
            Command::Arm => self.vehicle.arm()?,
            Command::Disarm { force } => self.vehicle.disarm(force)?,
            Command::SetMode(mode) => self.vehicle.set_mode(mode)?,
            Command::Takeoff { altitude_amsl } => self
                .vehicle
                .takeoff(altitude_amsl.map(|a| a - self.home.altitude))?,
            Command::Land => self.vehicle.set_mode(FlightMode::Land)?,
            Command::ReturnToLaunch => self.vehicle.set_mode(FlightMode::ReturnToLaunch)?,
            Command::MissionStart { first } => {
                if first > 0 {
                    self.vehicle.set_mission_current(first)?;
                }
                self.vehicle.set_mode(FlightMode::Mission)?;
            }
            Command::SetMissionCurrent { seq } => self.vehicle.set_mission_current(seq)?,
            Command::SetMessageInterval { id, interval_us } => {
                let now = self.vehicle.time();
                self.streams
                    .set_interval(id, interval_us as f64, now)
                    .map_err(|e| match e {
                        super::streams::IntervalError::Unsupported => {
                            denied(format!("message {id} not available"))
                        }
                        super::streams::IntervalError::Invalid => {
                            denied(format!("interval {interval_us} us invalid"))
                        }
                    })?;
            }
            Command::GetMessageInterval { id } => {
                let interval_us = self.streams.interval_us(id).unwrap_or(0);
                return Ok(Some(MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA {
                    interval_us,
                    message_id: id as u16,
                })));
            }
            Command::RequestMessage { id } => {
                let msg = self
                    .build(id)
                    .ok_or_else(|| denied(format!("message {id} not available")))?;
                return Ok(Some(msg));
            }
        }
        Ok(None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(id: MavCmd, params: [f32; 7]) -> RawCommand {
        RawCommand { id, params }
    }

    #[test]
    fn parameters_are_read_by_name() {
        use MavCmd::*;
        let p = |p0, p1| [p0, p1, 0.0, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(
            Command::parse(&raw(MAV_CMD_COMPONENT_ARM_DISARM, p(1.0, 0.0))),
            Ok(Command::Arm)
        );
        assert_eq!(
            Command::parse(&raw(MAV_CMD_COMPONENT_ARM_DISARM, p(0.0, FORCE_DISARM))),
            Ok(Command::Disarm { force: true })
        );
        assert!(matches!(
            Command::parse(&raw(MAV_CMD_COMPONENT_ARM_DISARM, p(2.0, 0.0))),
            Err(CommandError::Refused(Refusal::Denied(_)))
        ));
        // MAVSDK's DO_SET_MODE when armed: base_mode 129 (custom + armed), OFFBOARD.
        let mut set_mode = p(129.0, 6.0);
        assert_eq!(
            Command::parse(&raw(MAV_CMD_DO_SET_MODE, set_mode)),
            Ok(Command::SetMode(FlightMode::Offboard))
        );
        set_mode[0] = 0.0;
        assert!(Command::parse(&raw(MAV_CMD_DO_SET_MODE, set_mode)).is_err());
        let mut takeoff = [0.0; 7];
        takeoff[6] = f32::NAN;
        assert_eq!(
            Command::parse(&raw(MAV_CMD_NAV_TAKEOFF, takeoff)),
            Ok(Command::Takeoff {
                altitude_amsl: None
            })
        );
        assert!(Command::parse(&raw(MAV_CMD_REQUEST_MESSAGE, p(f32::NAN, 0.0))).is_err());
        assert_eq!(
            Command::parse(&raw(MAV_CMD_DO_REPOSITION, [0.0; 7])),
            Err(CommandError::Unsupported)
        );
    }
}
