//! COMMAND_LONG / COMMAND_INT -> COMMAND_ACK.

use super::Server;
use crate::vehicle::Refusal;
use mavlink::dialects::common::{
    MavCmd, MavMessage, MavModeFlag, MavResult, MavSeverity, COMMAND_ACK_DATA,
};
use protocol::mode::FlightMode;
use std::net::SocketAddr;

/// PX4's magic number for a forced disarm in the air.
const FORCE_DISARM: f32 = 21196.0;

/// A command with its seven parameters (COMMAND_INT's x, y become params 5, 6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Which command.
    pub command: MavCmd,
    /// param1..param7.
    pub params: [f32; 7],
}

impl Server {
    /// Handles one command addressed to us and sends exactly one COMMAND_ACK to the sender.
    pub(super) fn handle_command(&mut self, c: Command, from: SocketAddr) {
        let result = self.execute(&c);
        let mut reply = None;
        let (result, text) = match result {
            Ok(r) => {
                reply = r;
                (MavResult::MAV_RESULT_ACCEPTED, None)
            }
            Err(CommandError::Unsupported) => (MavResult::MAV_RESULT_UNSUPPORTED, None),
            Err(CommandError::Refused(Refusal::Denied(t))) => {
                (MavResult::MAV_RESULT_DENIED, Some(t))
            }
            Err(CommandError::Refused(Refusal::NotNow(t))) => {
                (MavResult::MAV_RESULT_TEMPORARILY_REJECTED, Some(t))
            }
            Err(CommandError::Failed(t)) => (MavResult::MAV_RESULT_FAILED, Some(t)),
        };
        tracing::debug!("command {:?} from {from}: {:?}", c.command, result);
        self.link.send_to(
            from,
            &MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                command: c.command,
                result,
            }),
        );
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

    /// Carries out a command; `Ok(Some(m))` is a message to send after the ACK.
    fn execute(&mut self, c: &Command) -> Result<Option<MavMessage>, CommandError> {
        let p = c.params;
        match c.command {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                if p[0] == 1.0 {
                    self.vehicle.arm()?;
                } else if p[0] == 0.0 {
                    self.vehicle.disarm(p[1] == FORCE_DISARM)?;
                } else {
                    return Err(Refusal::Denied(format!(
                        "ARM_DISARM param1 must be 0 or 1, got {}",
                        p[0]
                    ))
                    .into());
                }
                Ok(None)
            }
            MavCmd::MAV_CMD_DO_SET_MODE => {
                let base = p[0];
                if !base.is_finite()
                    || (base as u32 as u8 & MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits())
                        == 0
                {
                    return Err(Refusal::Denied(
                        "DO_SET_MODE needs CUSTOM_MODE_ENABLED in param1".into(),
                    )
                    .into());
                }
                let mode = FlightMode::from_px4(p[1] as u8, p[2] as u8).ok_or_else(|| {
                    Refusal::Denied(format!("Mode main {} sub {} not supported", p[1], p[2]))
                })?;
                self.vehicle.set_mode(mode)?;
                Ok(None)
            }
            MavCmd::MAV_CMD_NAV_TAKEOFF => {
                // param7 is the altitude above mean sea level (PX4); NaN: MIS_TAKEOFF_ALT.
                let alt = if p[6].is_finite() {
                    Some(p[6] as f64 - self.home.altitude)
                } else {
                    None
                };
                self.vehicle.takeoff(alt)?;
                Ok(None)
            }
            MavCmd::MAV_CMD_NAV_LAND => {
                self.vehicle.set_mode(FlightMode::Land)?;
                Ok(None)
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                let id = p[0];
                if !(0.0..65536.0).contains(&id) {
                    return Err(Refusal::Denied(format!("message id {id} invalid")).into());
                }
                let now = self.vehicle.time();
                self.streams
                    .set_interval(id as u32, p[1] as f64, now)
                    .map_err(|e| match e {
                        super::streams::IntervalError::Unsupported => {
                            Refusal::Denied(format!("message {id} not available"))
                        }
                        super::streams::IntervalError::Invalid => {
                            Refusal::Denied(format!("interval {} us invalid", p[1]))
                        }
                    })?;
                Ok(None)
            }
            #[allow(deprecated)]
            MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL => {
                let id = p[0] as u32;
                let interval_us = self.streams.interval_us(id).unwrap_or(0);
                Ok(Some(MavMessage::MESSAGE_INTERVAL(
                    mavlink::dialects::common::MESSAGE_INTERVAL_DATA {
                        interval_us,
                        message_id: id as u16,
                    },
                )))
            }
            MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                let id = p[0];
                if !(id.is_finite() && id >= 0.0) {
                    return Err(Refusal::Denied(format!("message id {id} invalid")).into());
                }
                let msg = self
                    .build(id as u32)
                    .ok_or_else(|| Refusal::Denied(format!("message {id} not available")))?;
                Ok(Some(msg))
            }
            #[allow(deprecated)]
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                let msg = self
                    .build(148)
                    .ok_or_else(|| CommandError::Failed("no AUTOPILOT_VERSION".into()))?;
                Ok(Some(msg))
            }
            _ => Err(CommandError::Unsupported),
        }
    }
}

/// Outcome of a command other than acceptance.
#[derive(Debug)]
pub(super) enum CommandError {
    /// We do not implement it.
    Unsupported,
    /// The vehicle refused it.
    Refused(Refusal),
    /// It failed.
    Failed(String),
}

impl From<Refusal> for CommandError {
    fn from(r: Refusal) -> Self {
        CommandError::Refused(r)
    }
}
