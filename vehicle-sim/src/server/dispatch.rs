//! Dispatch, step one: a received frame becomes a typed [`Request`] (or is found to be for
//! another system, or of no concern to us). Step two, applying it, is [`Server::apply`], which
//! hands each request to the module of its protocol concern (setpoints, commands, params, ...).
//! Parsing has no side effects, as mini-redis's `Command::from_frame` has none.

use super::commands::RawCommand;
use super::logs::protocol::Request as LogRequest;
use super::mission::MissionRequest;
use super::params::ParamRequest;
use super::setpoints::Taken;
use super::{io, Server};
use mavlink::dialects::common::*;
use protocol::frames;
use protocol::link::Received;
use protocol::mode::FlightMode;
use protocol::setpoint::{self, BodySetpoint, PositionTarget, Setpoint, SetpointError};

/// The name of SET_POSITION_TARGET_LOCAL_NED in the logs and the lockstep repeat check.
const SET_POSITION_TARGET: &str = "SET_POSITION_TARGET_LOCAL_NED";

/// Who we are on the link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Identity {
    /// Our system id.
    pub system_id: u8,
    /// Our component id.
    pub component_id: u8,
}

impl Identity {
    /// Whether a message for `(system, component)` is ours to answer (0 is a broadcast).
    pub fn addresses_us(&self, target_system: u8, target_component: u8) -> bool {
        self.is_our_system(target_system) && self.is_our_component(target_component)
    }

    fn is_our_system(&self, target_system: u8) -> bool {
        target_system == 0 || target_system == self.system_id
    }

    fn is_our_component(&self, target_component: u8) -> bool {
        target_component == 0 || target_component == self.component_id
    }
}

/// Something a peer asked of this vehicle.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    /// A setpoint message, validated (or why not): its name (for the logs), its timestamp as
    /// sent (µs; 0 when it carries none), the setpoint.
    Setpoint(&'static str, u64, Result<Setpoint, SetpointError>),
    /// SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_BODY_NED, validated: its timestamp (µs) and
    /// the setpoint relative to the vehicle, turned into the world with the attitude it has
    /// when the request is applied (as PX4 does on receipt).
    BodySetpoint(u64, BodySetpoint),
    /// COMMAND_LONG / COMMAND_INT.
    Command(RawCommand),
    /// The deprecated SET_MODE (MAVProxy and older ground stations still send it).
    SetMode {
        /// PX4 `custom_mode`.
        custom_mode: u32,
    },
    /// The PARAM protocol.
    Param(ParamRequest),
    /// A TIMESYNC request (`tc1 == 0`).
    TimeSync {
        /// The requester's timestamp, echoed back.
        ts1: i64,
    },
    /// A MAVLink FTP request.
    Ftp(Box<FILE_TRANSFER_PROTOCOL_DATA>),
    /// The log protocol.
    Log(super::logs::protocol::Request),
    /// LOGGING_ACK: a reliable piece of the log stream arrived.
    LoggingAck(u16),
    /// The mission protocol.
    Mission(MissionRequest),
    /// FOLLOW_TARGET, validated: where the target is and how it moves.
    FollowTarget(FollowReport),
    /// MANUAL_CONTROL, validated: the sticks (flown in POSCTL).
    ManualControl(crate::vehicle::manual::Sticks),
    /// An input that does not hold (MANUAL_CONTROL or FOLLOW_TARGET out of range): its name and
    /// why. Nothing changes; it is counted and reported as a rejected setpoint is.
    Rejected(&'static str, String),
}

/// MANUAL_CONTROL's sticks as PX4 reads them: x, y, r in [-1000, 1000], z (throttle) in
/// [0, 1000]; anything outside is refused.
pub fn sticks_from_mavlink(
    m: &MANUAL_CONTROL_DATA,
) -> Result<crate::vehicle::manual::Sticks, String> {
    let full = -1000..=1000;
    if !(full.contains(&m.x)
        && full.contains(&m.y)
        && full.contains(&m.r)
        && (0..=1000).contains(&m.z))
    {
        return Err(format!(
            "sticks out of range: x {} y {} z {} r {}",
            m.x, m.y, m.z, m.r
        ));
    }
    Ok(crate::vehicle::manual::Sticks {
        x: m.x as f64 / 1000.0,
        y: m.y as f64 / 1000.0,
        z: m.z as f64 / 1000.0,
        r: m.r as f64 / 1000.0,
    })
}

/// A FOLLOW_TARGET as PX4 reads it: latitude, longitude (deg), altitude (m AMSL) and the
/// velocity (m/s NED; zero when it is not finite).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowReport {
    /// deg.
    pub latitude: f64,
    /// deg.
    pub longitude: f64,
    /// m AMSL.
    pub altitude: f64,
    /// m/s, NED.
    pub velocity_ned: [f64; 3],
}

impl FollowReport {
    /// Checks a FOLLOW_TARGET: a position that is none, or a non-finite altitude, is refused
    /// (the target keeps its last report).
    pub fn from_mavlink(m: &FOLLOW_TARGET_DATA) -> Result<FollowReport, String> {
        let (lat, lon) = (frames::e7_to_degrees(m.lat), frames::e7_to_degrees(m.lon));
        if !((-90.0..=90.0).contains(&lat) && (-180.0..=180.0).contains(&lon)) {
            return Err(format!("follow target at {lat}, {lon}: invalid"));
        }
        if !m.alt.is_finite() {
            return Err("FOLLOW_TARGET altitude not finite".into());
        }
        // PX4 reads the velocity whatever `est_capabilities` says (MAVSDK sends it without the
        // bit); a NaN one counts as none.
        let velocity_ned = if m.vel.iter().all(|v| v.is_finite()) {
            m.vel.map(f64::from)
        } else {
            [0.0; 3]
        };
        Ok(FollowReport {
            latitude: lat,
            longitude: lon,
            altitude: m.alt as f64,
            velocity_ned,
        })
    }
}

/// What a received message is to us.
#[derive(Debug, Clone, PartialEq)]
pub enum Parsed {
    /// A request to carry out.
    Request(Request),
    /// Addressed to another system: counted, ignored.
    Foreign,
    /// Not ours to act on (telemetry of others, another component's command, unknown).
    Ignored,
}

/// Parses one message for the vehicle `us`.
pub fn parse(message: &MavMessage, us: Identity) -> Parsed {
    if let Some(parsed) = parse_setpoint(message, us) {
        return parsed;
    }
    match message {
        MavMessage::COMMAND_LONG(m) => command(us, m.target_system, m.target_component, m.into()),
        MavMessage::COMMAND_INT(m) => command(us, m.target_system, m.target_component, m.into()),
        #[allow(deprecated)]
        MavMessage::SET_MODE(m) => for_us(
            us,
            m.target_system,
            Request::SetMode {
                custom_mode: m.custom_mode,
            },
        ),
        MavMessage::PARAM_REQUEST_LIST(m) => {
            for_us(us, m.target_system, Request::Param(ParamRequest::List))
        }
        MavMessage::PARAM_REQUEST_READ(m) => for_us(us, m.target_system, Request::Param(m.into())),
        MavMessage::PARAM_SET(m) => for_us(us, m.target_system, Request::Param(m.into())),
        MavMessage::TIMESYNC(m) if m.tc1 == 0 => Parsed::Request(Request::TimeSync { ts1: m.ts1 }),
        MavMessage::FILE_TRANSFER_PROTOCOL(m) => {
            for_us(us, m.target_system, Request::Ftp(Box::new(m.clone())))
        }
        MavMessage::LOGGING_ACK(m) => addressed(
            us,
            m.target_system,
            m.target_component,
            Request::LoggingAck(m.sequence),
        ),
        MavMessage::MANUAL_CONTROL(m) => match sticks_from_mavlink(m) {
            Ok(s) => for_us(us, m.target, Request::ManualControl(s)),
            Err(e) => for_us(us, m.target, Request::Rejected("MANUAL_CONTROL", e)),
        },
        // FOLLOW_TARGET has no target fields: heard from any peer, as PX4 hears it.
        MavMessage::FOLLOW_TARGET(m) => match FollowReport::from_mavlink(m) {
            Ok(r) => Parsed::Request(Request::FollowTarget(r)),
            Err(e) => Parsed::Request(Request::Rejected("FOLLOW_TARGET", e)),
        },
        _ => {
            if let Some((request, system, component)) = MissionRequest::parse(message) {
                addressed(us, system, component, Request::Mission(request))
            } else if let Some((request, system, component)) = LogRequest::parse(message) {
                addressed(us, system, component, Request::Log(request))
            } else {
                Parsed::Ignored
            }
        }
    }
}

/// `request` when `target_system` is ours (or 0), else foreign.
fn for_us(us: Identity, target_system: u8, request: Request) -> Parsed {
    if us.is_our_system(target_system) {
        Parsed::Request(request)
    } else {
        Parsed::Foreign
    }
}

/// The setpoint messages (attitude, rotor speeds, position), each checked into a request; `None`
/// for any other message.
fn parse_setpoint(message: &MavMessage, us: Identity) -> Option<Parsed> {
    Some(match message {
        MavMessage::SET_ATTITUDE_TARGET(m) => for_us(
            us,
            m.target_system,
            Request::Setpoint(
                "SET_ATTITUDE_TARGET",
                m.time_boot_ms as u64 * 1000,
                setpoint::attitude_from_mavlink(m).map(Setpoint::Attitude),
            ),
        ),
        // HIL_ACTUATOR_CONTROLS has no target fields: obeyed from any peer (README, departures).
        MavMessage::HIL_ACTUATOR_CONTROLS(m) => Parsed::Request(Request::Setpoint(
            "HIL_ACTUATOR_CONTROLS",
            m.time_usec,
            setpoint::rotors_from_mavlink(m).map(Setpoint::Rotors),
        )),
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(m) => {
            let stamp = m.time_boot_ms as u64 * 1000;
            let request = match setpoint::position_target_from_mavlink(m) {
                Ok(PositionTarget::Body(b)) => Request::BodySetpoint(stamp, b),
                Ok(PositionTarget::Local(p)) => {
                    Request::Setpoint(SET_POSITION_TARGET, stamp, Ok(Setpoint::Position(p)))
                }
                Err(e) => Request::Setpoint(SET_POSITION_TARGET, stamp, Err(e)),
            };
            for_us(us, m.target_system, request)
        }
        _ => return None,
    })
}

fn command(us: Identity, target_system: u8, target_component: u8, raw: RawCommand) -> Parsed {
    addressed(us, target_system, target_component, Request::Command(raw))
}

/// A request with a target system and component: for another system, for another component
/// of ours (ignored), or ours.
fn addressed(us: Identity, target_system: u8, target_component: u8, request: Request) -> Parsed {
    if !us.is_our_system(target_system) {
        Parsed::Foreign
    } else if !us.is_our_component(target_component) {
        Parsed::Ignored
    } else {
        Parsed::Request(request)
    }
}

impl Server {
    /// Parses and applies one received frame.
    pub(super) fn handle(&mut self, r: Received) {
        match parse(&r.message, self.identity()) {
            Parsed::Request(request) => self.apply(request, &r),
            Parsed::Foreign => self.counters.foreign += 1,
            Parsed::Ignored => {}
        }
    }

    /// Carries out a request from the sender of `r`, through the handler of its concern; then
    /// what the vehicle has to tell.
    fn apply(&mut self, request: Request, r: &Received) {
        let source = (r.from, r.sender());
        match request {
            Request::Setpoint(kind, stamp, s) => self.on_setpoint((kind, stamp, s), source),
            Request::BodySetpoint(stamp, b) => {
                // Turned into the world by the attitude the vehicle estimates, as PX4 does.
                let world = b.in_world(&self.vehicle.measured().attitude);
                let s = Ok(Setpoint::Position(world));
                self.on_setpoint((SET_POSITION_TARGET, stamp, s), source);
            }
            Request::Command(c) => self.handle_command(c, r.from, r.sender()),
            Request::SetMode { custom_mode } => {
                let refused = match FlightMode::from_custom_mode(custom_mode) {
                    Some(mode) => self.vehicle.set_mode(mode).err().map(|e| e.to_string()),
                    None => Some("SET_MODE: mode not supported".to_string()),
                };
                if let Some(why) = refused {
                    super::say(&mut self.link, MavSeverity::MAV_SEVERITY_WARNING, &why);
                }
            }
            Request::Param(p) => super::params::handle(p, r.from, &mut io!(self)),
            Request::TimeSync { ts1 } => {
                let (target_system, target_component) = r.sender();
                let reply = TIMESYNC_DATA {
                    tc1: (self.vehicle.time() * 1e9) as i64,
                    ts1,
                    target_system,
                    target_component,
                };
                self.link.send_to(r.from, &MavMessage::TIMESYNC(reply));
            }
            Request::Ftp(m) => {
                for reply in self.ftp.handle(&m, r.from, r.sender()) {
                    self.link
                        .send_to(r.from, &MavMessage::FILE_TRANSFER_PROTOCOL(reply));
                }
            }
            Request::Mission(m) => {
                let now = self.protocol_now();
                if self.missions.handle(m, r, now, &mut io!(self)) {
                    self.view.lists(&self.missions, &self.vehicle);
                }
            }
            Request::Log(l) => self.logs.handle_request(l, r.from, &mut self.link),
            Request::LoggingAck(sequence) => {
                let now = self.protocol_now();
                self.logs.on_ack(sequence, now, &mut self.link);
            }
            Request::ManualControl(s) => self.vehicle.manual_control(s),
            Request::Rejected(kind, why) => {
                self.intake
                    .rejected(kind, &why, &mut self.counters, &mut self.link);
            }
            Request::FollowTarget(f) => {
                let home = self.config.home;
                let [east, north] = home.enu(f.latitude, f.longitude);
                let v = protocol::frames::ned_to_enu(&nalgebra::Vector3::from(f.velocity_ned));
                self.vehicle.follow_target(crate::vehicle::follow::Report {
                    position: nalgebra::Vector3::new(east, north, f.altitude - home.altitude),
                    velocity: v,
                });
            }
        }
        self.flush_events();
    }

    /// A setpoint from `source` into the intake; in lockstep an accepted one advances time one
    /// period and is answered, a repeat is only answered again.
    fn on_setpoint(
        &mut self,
        incoming: super::setpoints::Incoming,
        source: super::setpoints::Source,
    ) {
        let lockstep = self.config.lockstep;
        let taken = self.intake.setpoint(
            incoming,
            source,
            lockstep,
            &mut self.vehicle,
            &mut self.counters,
            &mut self.link,
        );
        match taken {
            Taken::Accepted if lockstep => self.lockstep_advance(source.0),
            Taken::Repeat => self.lockstep_answer(source.0),
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::MavCmd;

    const US: Identity = Identity {
        system_id: 1,
        component_id: 1,
    };

    fn command_long(target_system: u8, target_component: u8) -> MavMessage {
        let arm = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        protocol::peer::command_long(
            (target_system, target_component),
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            arm,
            0,
        )
    }

    #[test]
    fn commands_are_for_our_system_and_component_or_broadcast() {
        for (sys, comp) in [(1, 1), (0, 0), (1, 0), (0, 1)] {
            assert!(
                matches!(parse(&command_long(sys, comp), US), Parsed::Request(Request::Command(c)) if c.params[0] == 1.0),
                "{sys}/{comp}"
            );
        }
        assert_eq!(parse(&command_long(2, 1), US), Parsed::Foreign);
        assert_eq!(parse(&command_long(1, 190), US), Parsed::Ignored);
    }

    #[test]
    fn a_malformed_setpoint_parses_to_its_rejection() {
        let mut controls = [0.0f32; 16];
        controls[0] = f32::NAN;
        let m = MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
            time_usec: 0,
            flags: HilActuatorControlsFlags::empty(),
            controls,
            mode: MavModeFlag::empty(),
        });
        assert!(matches!(
            parse(&m, US),
            Parsed::Request(Request::Setpoint("HIL_ACTUATOR_CONTROLS", 0, Err(_)))
        ));
    }

    #[test]
    fn telemetry_of_others_and_timesync_answers_are_ignored() {
        let sync = |tc1| {
            MavMessage::TIMESYNC(TIMESYNC_DATA {
                tc1,
                ts1: 7,
                target_system: 0,
                target_component: 0,
            })
        };
        let answer = sync(5);
        assert_eq!(parse(&answer, US), Parsed::Ignored);
        let request = sync(0);
        assert_eq!(
            parse(&request, US),
            Parsed::Request(Request::TimeSync { ts1: 7 })
        );
    }
}
