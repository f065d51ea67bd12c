//! Parsing a command: COMMAND_LONG / COMMAND_INT -> a [`RawCommand`] -> a typed [`Command`],
//! every parameter read once, by name, and checked; no side effects.

use crate::failure::Injection;
use crate::vehicle::Refusal;
use mavlink::dialects::common::{
    MavCmd, MavFrame, MavModeFlag, MavResult, AUTOPILOT_VERSION_DATA, COMMAND_INT_DATA,
    COMMAND_LONG_DATA,
};
use mavlink::MessageData;
use protocol::mode::FlightMode;

/// PX4's magic number for a forced disarm in the air (COMPONENT_ARM_DISARM param2).
const FORCE_DISARM: f32 = 21196.0;

/// A command as received: its id and param1..param7, with COMMAND_INT's x, y as params 5, 6 in
/// degrees (NaN for PX4's "ignore", both `INT32_MAX`), and COMMAND_INT's frame and integer x, y
/// kept for the full precision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawCommand {
    /// Which command.
    pub id: MavCmd,
    /// param1..param7.
    pub params: [f32; 7],
    /// COMMAND_INT only: its frame and its x, y as sent (degE7).
    pub int: Option<(MavFrame, [i32; 2])>,
}

impl RawCommand {
    /// A COMMAND_LONG's id and parameters.
    pub fn long(id: MavCmd, params: [f32; 7]) -> Self {
        Self {
            id,
            params,
            int: None,
        }
    }

    /// Latitude and longitude, deg (params 5, 6; COMMAND_INT's at full precision), `None` when
    /// MAVLink says "keep" (NaN, or both `INT32_MAX` in a COMMAND_INT).
    fn latitude_longitude(&self) -> Option<[f64; 2]> {
        match self.int {
            Some((_, xy)) => degrees(xy),
            None => {
                let [lat, lon] = [self.params[4], self.params[5]];
                (!lat.is_nan() && !lon.is_nan()).then_some([lat as f64, lon as f64])
            }
        }
    }
}

impl From<&COMMAND_LONG_DATA> for RawCommand {
    fn from(m: &COMMAND_LONG_DATA) -> Self {
        Self::long(m.command, protocol::peer::command_params(m))
    }
}

/// COMMAND_INT's x, y when they mean "ignore" (PX4: both `INT32_MAX`).
const XY_IGNORED: [i32; 2] = [i32::MAX; 2];

/// A NaN sent as an integer in both x and y (PX4 refuses it: DENIED).
const NAN_AS_INT: [i32; 2] = [0x7ff8_0000; 2];

/// COMMAND_INT's x, y in degrees, unless they say "ignore".
fn degrees(xy: [i32; 2]) -> Option<[f64; 2]> {
    (xy != XY_IGNORED).then_some(xy.map(protocol::frames::e7_to_degrees))
}

impl From<&COMMAND_INT_DATA> for RawCommand {
    fn from(m: &COMMAND_INT_DATA) -> Self {
        let xy = [m.x, m.y];
        let [x, y] = degrees(xy).map_or([f32::NAN; 2], |d| d.map(|v| v as f32));
        Self {
            id: m.command,
            params: [m.param1, m.param2, m.param3, m.param4, x, y, m.z],
            int: Some((m.frame, xy)),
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
    /// DO_REPOSITION (PX4: HOLD, then fly there when armed): param1 ground speed (m/s, `None`
    /// at or below 0: MPC_XY_CRUISE), param4 yaw (rad, NED), params 5-7 latitude, longitude
    /// (deg) and altitude (m AMSL); `None` keeps where the vehicle holds.
    Reposition {
        /// m/s.
        speed: Option<f64>,
        /// rad, NED.
        yaw_ned: Option<f64>,
        /// deg.
        latitude_longitude: Option<[f64; 2]>,
        /// m AMSL.
        altitude_amsl: Option<f64>,
    },
    /// INJECT_FAILURE: param1 FAILURE_UNIT, param2 FAILURE_TYPE, param3 instance (0 all).
    InjectFailure(Injection),
    /// DO_ORBIT (PX4: POSCTL.ORBIT): param1 radius (m, positive clockwise), param2 tangential
    /// speed (m/s), param3 ORBIT_YAW_BEHAVIOUR, params 5-7 the centre's latitude, longitude
    /// (deg) and altitude (m AMSL); `None` keeps what is in force.
    Orbit {
        /// m, signed.
        radius: Option<f64>,
        /// m/s.
        velocity: Option<f64>,
        /// 0 to 4, or 5 (unchanged).
        yaw_behaviour: Option<u8>,
        /// deg.
        latitude_longitude: Option<[f64; 2]>,
        /// m AMSL.
        altitude_amsl: Option<f64>,
    },
    /// LOGGING_START (param1 0: ULog, the only format): stream a log to the sender.
    LoggingStart,
    /// LOGGING_STOP.
    LoggingStop,
}

/// Outcome of a command other than acceptance, and its COMMAND_ACK result.
#[derive(Debug, Clone, PartialEq)]
pub enum CommandError {
    /// We do not implement it: UNSUPPORTED.
    Unsupported,
    /// A COMMAND_INT in a frame other than GLOBAL (or its synonym GLOBAL_INT): UNSUPPORTED_MAV_FRAME.
    UnsupportedFrame,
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
    pub fn result(self) -> (MavResult, Option<String>) {
        match self {
            CommandError::Unsupported => (MavResult::MAV_RESULT_UNSUPPORTED, None),
            CommandError::UnsupportedFrame => {
                (MavResult::MAV_RESULT_COMMAND_UNSUPPORTED_MAV_FRAME, None)
            }
            CommandError::Refused(Refusal::Denied(t)) => (MavResult::MAV_RESULT_DENIED, Some(t)),
            CommandError::Refused(Refusal::NotNow(t)) => {
                (MavResult::MAV_RESULT_TEMPORARILY_REJECTED, Some(t))
            }
        }
    }
}

/// A vehicle's refusal, or UNSUPPORTED where it has none.
pub fn refused(r: Option<Refusal>) -> CommandError {
    r.map_or(CommandError::Unsupported, CommandError::Refused)
}

pub fn denied(text: String) -> CommandError {
    CommandError::Refused(Refusal::Denied(text))
}

/// COMMAND_INT's frame and position as PX4 02e73e3 takes them.
fn check_frame(c: &RawCommand) -> Result<(), CommandError> {
    if let Some((frame, xy)) = c.int {
        if xy == NAN_AS_INT {
            return Err(denied(format!("x/y invalid of command {}", c.id as u32)));
        }
        // PX4 02e73e3 takes GLOBAL_INT only; MAVLink made GLOBAL its synonym (2024-03), and
        // MAVSDK 4 sends GLOBAL. MAVSDK 4's do_orbit labels its AMSL altitude
        // GLOBAL_RELATIVE_ALT, which PX4 refuses: taken here, for DO_ORBIT alone, with z
        // read as AMSL as MAVSDK means it (README: departures).
        #[allow(deprecated)]
        let global = matches!(
            frame,
            MavFrame::MAV_FRAME_GLOBAL | MavFrame::MAV_FRAME_GLOBAL_INT
        );
        let orbit =
            c.id == MavCmd::MAV_CMD_DO_ORBIT && frame == MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT;
        if !(global || orbit) {
            return Err(CommandError::UnsupportedFrame);
        }
    }
    Ok(())
}

impl Command {
    /// Reads a command's parameters; refuses malformed ones, `Unsupported` for the rest.
    pub fn parse(c: &RawCommand) -> Result<Self, CommandError> {
        let p = c.params;
        check_frame(c)?;
        Ok(match c.id {
            MavCmd::MAV_CMD_DO_REPOSITION => parse_reposition(c)?,
            MavCmd::MAV_CMD_DO_ORBIT => parse_orbit(c)?,
            MavCmd::MAV_CMD_INJECT_FAILURE => Command::InjectFailure(
                super::failure::injection([p[0], p[1], p[2]]).map_err(denied)?,
            ),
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
            MavCmd::MAV_CMD_LOGGING_START if p[0] == 0.0 => Command::LoggingStart,
            MavCmd::MAV_CMD_LOGGING_START => {
                return Err(denied(format!("Log streaming: format {} unknown", p[0])))
            }
            MavCmd::MAV_CMD_LOGGING_STOP => Command::LoggingStop,
            _ => return Err(CommandError::Unsupported),
        })
    }
}

/// DO_REPOSITION as PX4 reads it: param2 must ask for the mode change (bit 0) and nothing else
/// (else UNSUPPORTED); a position, altitude, yaw or speed that is out of range is DENIED.
fn parse_reposition(c: &RawCommand) -> Result<Command, CommandError> {
    let p = c.params;
    if p[1] != 1.0 {
        return Err(CommandError::Unsupported);
    }
    let speed = match p[0] {
        v if v.is_nan() || v <= 0.0 => None,
        v => optional(v, "Reposition: speed", protocol::setpoint::MAX_VELOCITY)?,
    };
    Ok(Command::Reposition {
        speed,
        yaw_ned: optional(p[3], "Reposition: yaw", protocol::setpoint::MAX_YAW)?,
        latitude_longitude: position_of(c, "Reposition")?,
        altitude_amsl: optional(p[6], "Reposition: altitude", 100_000.0)?,
    })
}

/// A parameter that may be NaN ("keep"), else within `±limit`.
fn optional(v: f32, what: &str, limit: f64) -> Result<Option<f64>, CommandError> {
    match v {
        v if v.is_nan() => Ok(None),
        v if (v as f64).abs() <= limit => Ok(Some(v as f64)),
        v => Err(denied(format!("{what} {v} out of range"))),
    }
}

/// The latitude and longitude of a command, checked to be a position.
fn position_of(c: &RawCommand, what: &str) -> Result<Option<[f64; 2]>, CommandError> {
    match c.latitude_longitude() {
        Some([lat, lon]) if !(lat.abs() <= 90.0 && lon.abs() <= 180.0) => {
            Err(denied(format!("{what}: {lat}, {lon} is not a position")))
        }
        p => Ok(p),
    }
}

/// DO_ORBIT as PX4 reads it; a radius outside 1..1000 m is PX4's "Orbit radius limit exceeded".
fn parse_orbit(c: &RawCommand) -> Result<Command, CommandError> {
    let p = c.params;
    let radius = optional(p[0], "Orbit: radius", 1e6)?;
    if radius.is_some_and(|r| !crate::stack::orbit::radius_allowed(r)) {
        return Err(denied("Orbit radius limit exceeded".into()));
    }
    let yaw_behaviour = match optional(p[2], "Orbit: yaw behaviour", 5.0)? {
        Some(b) if b >= 0.0 && b.fract() == 0.0 => Some(b as u8),
        Some(b) => return Err(denied(format!("Orbit: yaw behaviour {b} unknown"))),
        None => None,
    };
    Ok(Command::Orbit {
        radius,
        velocity: optional(p[1], "Orbit: velocity", protocol::setpoint::MAX_VELOCITY)?,
        yaw_behaviour,
        latitude_longitude: position_of(c, "Orbit")?,
        altitude_amsl: optional(p[6], "Orbit: altitude", 100_000.0)?,
    })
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

#[cfg(test)]
mod tests {
    use super::*;

    fn raw(id: MavCmd, params: [f32; 7]) -> RawCommand {
        RawCommand::long(id, params)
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

    /// MAVSDK's `goto_location`: COMMAND_INT, frame GLOBAL, change-mode flag, yaw rad.
    fn goto(frame: MavFrame, x: i32, y: i32, z: f32) -> COMMAND_INT_DATA {
        COMMAND_INT_DATA {
            command: MavCmd::MAV_CMD_DO_REPOSITION,
            frame,
            param1: -1.0,
            param2: 1.0,
            param4: 0.5,
            x,
            y,
            z,
            ..Default::default()
        }
    }

    #[test]
    #[allow(deprecated)]
    fn reposition_reads_command_int_at_full_precision_in_the_global_frames_only() {
        let m = goto(MavFrame::MAV_FRAME_GLOBAL, 473_977_421, 85_455_941, 493.0);
        let Ok(Command::Reposition {
            speed,
            yaw_ned,
            latitude_longitude: Some([lat, lon]),
            altitude_amsl,
        }) = Command::parse(&RawCommand::from(&m))
        else {
            panic!("a reposition");
        };
        // 1e-7 deg is 1.1 cm: an f32 of the integer would lose up to 32 of them.
        assert!((lat - 47.397_742_1).abs() < 1e-9 && (lon - 8.545_594_1).abs() < 1e-9);
        assert_eq!(
            (speed, yaw_ned, altitude_amsl),
            (None, Some(0.5), Some(493.0))
        );
        let synonym = goto(
            MavFrame::MAV_FRAME_GLOBAL_INT,
            473_977_421,
            85_455_941,
            493.0,
        );
        assert!(Command::parse(&RawCommand::from(&synonym)).is_ok());
        for frame in [
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            MavFrame::MAV_FRAME_LOCAL_NED,
        ] {
            let m = goto(frame, 473_977_421, 85_455_941, 5.0);
            assert_eq!(
                Command::parse(&RawCommand::from(&m)),
                Err(CommandError::UnsupportedFrame),
                "{frame:?}"
            );
        }
    }

    #[test]
    fn reposition_refuses_what_is_no_position_and_flags_px4_does_not_know() {
        let parse = |m: &COMMAND_INT_DATA| Command::parse(&RawCommand::from(m));
        let denied = |r: Result<Command, CommandError>| {
            matches!(r, Err(CommandError::Refused(Refusal::Denied(_))))
        };
        let f = MavFrame::MAV_FRAME_GLOBAL;
        assert!(
            denied(parse(&goto(f, 950_000_000, 0, 500.0))),
            "latitude 95 deg"
        );
        assert!(
            denied(parse(&goto(f, NAN_AS_INT[0], NAN_AS_INT[1], 500.0))),
            "NaN sent as int"
        );
        assert!(
            denied(parse(&goto(f, 0, 0, f32::INFINITY))),
            "infinite altitude"
        );
        let mut m = goto(f, 0, 0, 500.0);
        m.param1 = 1e6;
        assert!(denied(parse(&m)), "a ground speed of 1000 km/s");
        // Both x, y INT32_MAX: keep the position, change the altitude.
        let keep = goto(f, i32::MAX, i32::MAX, 500.0);
        assert!(matches!(
            parse(&keep),
            Ok(Command::Reposition {
                latitude_longitude: None,
                altitude_amsl: Some(500.0),
                ..
            })
        ));
        // PX4: param2 must be exactly the change-mode flag.
        for flags in [0.0, 3.0, f32::NAN] {
            let mut m = goto(f, 0, 0, 500.0);
            m.param2 = flags;
            assert_eq!(parse(&m), Err(CommandError::Unsupported), "flags {flags}");
        }
    }

    #[test]
    fn orbit_takes_mavsdks_relative_frame_alone_and_refuses_px4s_radius_limit() {
        // MAVSDK 4's do_orbit: frame GLOBAL_RELATIVE_ALT, z its AMSL altitude.
        let mut m = goto(
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            473_977_421,
            85_455_941,
            492.0,
        );
        m.command = MavCmd::MAV_CMD_DO_ORBIT;
        (m.param1, m.param2, m.param3, m.param4) = (5.0, 2.0, 0.0, f32::NAN);
        assert_eq!(
            Command::parse(&RawCommand::from(&m)),
            Ok(Command::Orbit {
                radius: Some(5.0),
                velocity: Some(2.0),
                yaw_behaviour: Some(0),
                latitude_longitude: Some([
                    protocol::frames::e7_to_degrees(473_977_421),
                    protocol::frames::e7_to_degrees(85_455_941),
                ]),
                altitude_amsl: Some(492.0),
            })
        );
        // The same frame for DO_REPOSITION stays refused, as PX4 refuses it.
        let r = goto(MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT, 0, 0, 5.0);
        assert_eq!(
            Command::parse(&RawCommand::from(&r)),
            Err(CommandError::UnsupportedFrame)
        );
        for (radius, yaw) in [(0.5, 0.0), (-1500.0, 0.0), (5.0, 2.5), (5.0, 7.0)] {
            let mut bad = m.clone();
            (bad.param1, bad.param3) = (radius, yaw);
            assert!(
                matches!(
                    Command::parse(&RawCommand::from(&bad)),
                    Err(CommandError::Refused(Refusal::Denied(_)))
                ),
                "radius {radius}, yaw behaviour {yaw}"
            );
        }
    }
}
