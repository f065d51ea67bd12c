//! The MAVLink endpoint: owns the link and the vehicle, dispatches every message to one handler
//! per concern, paces the plant (real time or lockstep) and the telemetry streams.

mod commands;
pub mod streams;
pub mod telemetry;

use crate::params::{self, PARAMS};
use crate::vehicle::{Event, Vehicle};
use crate::{Config, Error};
use commands::Command;
use mavlink::dialects::common::*;
use protocol::link::{Link, LinkConfig, LinkStats, Received};
use protocol::mode::FlightMode;
use protocol::setpoint::{self, Setpoint, SetpointError};
use std::future::Future;
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use streams::Streams;
use telemetry::{Context, Home};

/// ODOMETRY's message id: the lockstep answer.
const ODOMETRY: u32 = 331;
/// Rejected-setpoint reports are at most this frequent, s.
const REJECT_REPORT_PERIOD: f64 = 1.0;
/// Wall-clock backlog beyond which real time is re-anchored instead of caught up, s.
const MAX_CATCH_UP: f64 = 1.0;

/// Counters a test or a log can read.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Setpoints accepted.
    pub setpoints_accepted: u64,
    /// Setpoints rejected (non-finite, out of range, malformed).
    pub setpoints_rejected: u64,
    /// Messages for another system, ignored.
    pub foreign: u64,
    /// Physics steps run.
    pub physics_steps: u64,
    /// Real-time backlogs dropped (the process was stalled past `MAX_CATCH_UP`).
    pub reanchors: u64,
}

/// What a finished run reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Simulated time reached, s.
    pub sim_time: f64,
    /// Link counters.
    pub link: LinkStats,
    /// Vehicle counters.
    pub counters: Counters,
}

/// A bound, not yet running vehicle server.
pub struct Server {
    link: Link,
    vehicle: Vehicle,
    streams: Streams,
    home: Home,
    config: Config,
    counters: Counters,
    last_reject_report: Option<Instant>,
    rejects_unreported: u64,
    due: Vec<u32>,
}

impl Server {
    /// Binds the socket and builds the vehicle.
    pub async fn bind(config: Config) -> Result<Self, Error> {
        config.validate()?;
        let link = Link::bind(LinkConfig {
            bind: config.bind,
            remotes: config.remotes.clone(),
            system_id: config.system_id,
            component_id: config.component_id,
            max_peers: 32,
        })
        .await?;
        let mut settings = config.settings.clone();
        settings.simulation.lockstep = config.lockstep;
        let vehicle = Vehicle::new(settings);
        tracing::info!(
            "vehicle-sim system {} on {} ({}), streaming to {:?}",
            config.system_id,
            link.local_addr(),
            if config.lockstep {
                "lockstep"
            } else {
                "real time"
            },
            config.remotes
        );
        Ok(Self {
            link,
            vehicle,
            streams: Streams::default(),
            home: config.home,
            config,
            counters: Counters::default(),
            last_reject_report: None,
            rejects_unreported: 0,
            due: Vec::new(),
        })
    }

    /// The bound address.
    pub fn local_addr(&self) -> SocketAddr {
        self.link.local_addr()
    }

    /// Runs until `shutdown` completes.
    pub async fn run(mut self, shutdown: impl Future) -> Result<Summary, Error> {
        tokio::pin!(shutdown);
        let dt = 1.0 / self.vehicle.settings.simulation.physics_hz;
        let mut tick = tokio::time::interval(Duration::from_secs_f64(dt.max(1e-3)));
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut wall_heartbeat = tokio::time::interval(Duration::from_secs(1));
        let mut anchor = Instant::now();
        let mut anchor_sim = 0.0;
        let lockstep = self.config.lockstep;
        // Announce ourselves at once (MAVSDK never speaks first).
        self.send_due();
        loop {
            tokio::select! {
                _ = &mut shutdown => break,
                frames = self.link.recv() => {
                    for r in frames {
                        self.handle(r);
                    }
                }
                _ = tick.tick(), if !lockstep => {
                    let elapsed = anchor.elapsed().as_secs_f64();
                    let mut target = anchor_sim + elapsed;
                    if target - self.vehicle.time() > MAX_CATCH_UP {
                        tracing::warn!("stalled {:.2} s: dropping the backlog", target - self.vehicle.time());
                        self.counters.reanchors += 1;
                        anchor = Instant::now();
                        anchor_sim = self.vehicle.time();
                        target = anchor_sim;
                    }
                    // Step until simulated time has caught up with the steady clock: no drift.
                    let steps = ((target - self.vehicle.time()) / dt + 1e-9).floor();
                    for _ in 0..steps as u64 {
                        self.step_physics(dt);
                    }
                    self.send_due();
                }
                _ = wall_heartbeat.tick(), if lockstep => {
                    // In lockstep, simulated time may stand still; the vehicle must not fall
                    // silent, so HEARTBEAT also goes out on the wall clock.
                    let hb = telemetry::heartbeat(&self.vehicle);
                    self.link.send(&hb);
                }
            }
            self.flush_events();
        }
        tracing::info!("shutting down at t = {:.3} s", self.vehicle.time());
        Ok(Summary {
            sim_time: self.vehicle.time(),
            link: self.link.stats(),
            counters: self.counters,
        })
    }

    fn step_physics(&mut self, dt: f64) {
        self.vehicle.step(dt);
        self.counters.physics_steps += 1;
    }

    /// Lockstep: one setpoint advances `SIM_LOCKSTEP_DT` and is answered with the new state.
    fn lockstep_advance(&mut self) {
        let s = self.vehicle.settings.simulation;
        let dt = 1.0 / s.physics_hz;
        let steps = (s.lockstep_dt / dt).round().max(1.0) as u64;
        for _ in 0..steps {
            self.step_physics(dt);
            self.send_due_except(Some(ODOMETRY));
        }
        if let Some(m) = self.build(ODOMETRY) {
            self.link.send(&m);
        }
        self.flush_events();
    }

    fn context(&self) -> Context<'_> {
        Context {
            vehicle: &self.vehicle,
            home: self.home,
            system_id: self.config.system_id,
            link: self.link.stats(),
        }
    }

    fn build(&self, id: u32) -> Option<MavMessage> {
        telemetry::build(id, &self.context())
    }

    fn send_due(&mut self) {
        self.send_due_except(None);
    }

    /// Sends every stream message due at the current simulated time, but `skip` (lockstep
    /// answers each step with its own ODOMETRY).
    fn send_due_except(&mut self, skip: Option<u32>) {
        let mut due = std::mem::take(&mut self.due);
        due.clear();
        self.streams.due(self.vehicle.time(), &mut due);
        for &id in due.iter().filter(|id| Some(**id) != skip) {
            if let Some(m) = self.build(id) {
                self.link.send(&m);
            }
        }
        self.due = due;
    }

    fn flush_events(&mut self) {
        let mut heartbeat = false;
        for e in self.vehicle.drain_events() {
            match e {
                Event::Text(severity, text) => self.status_text(severity, &text),
                Event::StateChanged => heartbeat = true,
            }
        }
        if heartbeat {
            let hb = telemetry::heartbeat(&self.vehicle);
            self.link.send(&hb);
        }
    }

    fn status_text(&mut self, severity: MavSeverity, text: &str) {
        let m = telemetry::statustext(severity, text);
        self.link.send(&m);
    }

    fn for_us(&self, target_system: u8) -> bool {
        target_system == 0 || target_system == self.config.system_id
    }

    fn for_our_component(&self, target_component: u8) -> bool {
        target_component == 0 || target_component == self.config.component_id
    }

    fn handle(&mut self, r: Received) {
        let from = r.from;
        match r.message {
            MavMessage::SET_ATTITUDE_TARGET(m) => {
                if self.note_foreign(m.target_system) {
                    return;
                }
                let s = setpoint::attitude_from_mavlink(&m).map(Setpoint::Attitude);
                self.on_setpoint("SET_ATTITUDE_TARGET", s);
            }
            MavMessage::HIL_ACTUATOR_CONTROLS(m) => {
                let s = setpoint::rotors_from_mavlink(&m).map(Setpoint::Rotors);
                self.on_setpoint("HIL_ACTUATOR_CONTROLS", s);
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(m) => {
                if self.note_foreign(m.target_system) {
                    return;
                }
                let s = setpoint::position_from_mavlink(&m).map(Setpoint::Position);
                self.on_setpoint("SET_POSITION_TARGET_LOCAL_NED", s);
            }
            MavMessage::COMMAND_LONG(m) => {
                if self.note_foreign(m.target_system) || !self.for_our_component(m.target_component)
                {
                    return;
                }
                let params = [
                    m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7,
                ];
                self.handle_command(
                    Command {
                        command: m.command,
                        params,
                    },
                    from,
                );
            }
            MavMessage::COMMAND_INT(m) => {
                if self.note_foreign(m.target_system) || !self.for_our_component(m.target_component)
                {
                    return;
                }
                let params = [
                    m.param1, m.param2, m.param3, m.param4, m.x as f32, m.y as f32, m.z,
                ];
                self.handle_command(
                    Command {
                        command: m.command,
                        params,
                    },
                    from,
                );
            }
            #[allow(deprecated)] // MAVProxy and older GCSs still send SET_MODE
            MavMessage::SET_MODE(m) => {
                if self.note_foreign(m.target_system) {
                    return;
                }
                match FlightMode::from_custom_mode(m.custom_mode) {
                    Some(mode) => {
                        if let Err(e) = self.vehicle.set_mode(mode) {
                            self.status_text(MavSeverity::MAV_SEVERITY_WARNING, &e.to_string());
                        }
                    }
                    None => self.status_text(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "SET_MODE: mode not supported",
                    ),
                }
            }
            MavMessage::PARAM_REQUEST_LIST(m) => {
                if self.note_foreign(m.target_system) {
                    return;
                }
                for i in 0..PARAMS.len() {
                    let v = self.param_value(i);
                    self.link.send_to(from, &v);
                }
            }
            MavMessage::PARAM_REQUEST_READ(m) => {
                if self.note_foreign(m.target_system) {
                    return;
                }
                let index = if m.param_index >= 0 {
                    Some(m.param_index as usize).filter(|i| *i < PARAMS.len())
                } else {
                    params::index_of(param_name(&m.param_id).as_str())
                };
                match index {
                    Some(i) => {
                        let v = self.param_value(i);
                        self.link.send_to(from, &v);
                    }
                    None => tracing::debug!(
                        "PARAM_REQUEST_READ for unknown {:?}",
                        param_name(&m.param_id)
                    ),
                }
            }
            MavMessage::PARAM_SET(m) => {
                if self.note_foreign(m.target_system) {
                    return;
                }
                let name = param_name(&m.param_id);
                match self.vehicle.settings.set(&name, m.param_value as f64) {
                    Ok(i) => {
                        self.vehicle.apply_settings();
                        tracing::info!("{name} = {}", m.param_value);
                        let v = self.param_value(i);
                        self.link.send(&v);
                    }
                    Err(e) => {
                        self.status_text(
                            MavSeverity::MAV_SEVERITY_WARNING,
                            &format!("Param refused: {e}"),
                        );
                        // Echo the old value so the sender knows it did not take.
                        if let Some(i) = params::index_of(&name) {
                            let v = self.param_value(i);
                            self.link.send_to(from, &v);
                        }
                    }
                }
            }
            MavMessage::TIMESYNC(m) if m.tc1 == 0 => {
                let now_ns = (self.vehicle.time() * 1e9) as i64;
                self.link.send_to(
                    from,
                    &MavMessage::TIMESYNC(TIMESYNC_DATA {
                        tc1: now_ns,
                        ts1: m.ts1,
                    }),
                );
            }
            MavMessage::FILE_TRANSFER_PROTOCOL(m) => {
                if self.note_foreign(m.target_system) {
                    return;
                }
                let reply = ftp_nak(&m, (r.header.system_id & 0xff) as u8, r.header.component_id);
                self.link
                    .send_to(from, &MavMessage::FILE_TRANSFER_PROTOCOL(reply));
            }
            _ => {}
        }
    }

    /// True (and counted) when a message is addressed to another system.
    fn note_foreign(&mut self, target_system: u8) -> bool {
        if self.for_us(target_system) {
            false
        } else {
            self.counters.foreign += 1;
            true
        }
    }

    fn on_setpoint(&mut self, kind: &str, s: Result<Setpoint, SetpointError>) {
        match s {
            Ok(s) => {
                self.counters.setpoints_accepted += 1;
                self.vehicle.accept_setpoint(s);
                if self.config.lockstep {
                    self.lockstep_advance();
                }
            }
            Err(e) => {
                self.counters.setpoints_rejected += 1;
                self.rejects_unreported += 1;
                tracing::debug!("{kind} rejected: {e}");
                let now = Instant::now();
                let due = self
                    .last_reject_report
                    .is_none_or(|t| now.duration_since(t).as_secs_f64() >= REJECT_REPORT_PERIOD);
                if due {
                    let n = self.rejects_unreported;
                    self.rejects_unreported = 0;
                    self.last_reject_report = Some(now);
                    self.status_text(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        &format!("{n} setpoint(s) rejected: {e}"),
                    );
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

/// A PARAM id as a string (up to 16 bytes, NUL-terminated when shorter).
fn param_name(id: &mavlink::types::CharArray<16>) -> String {
    let bytes: &[u8] = &id[..];
    let end = bytes.iter().position(|b| *b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

/// MAVLink FTP: we have no file system, so every request gets a NAK (MAVProxy and QGC then
/// fall back to the plain PARAM protocol instead of waiting for a timeout).
fn ftp_nak(
    m: &FILE_TRANSFER_PROTOCOL_DATA,
    target_system: u8,
    target_component: u8,
) -> FILE_TRANSFER_PROTOCOL_DATA {
    const NAK: u8 = 129;
    const ERR_FAIL: u8 = 1;
    const ERR_UNKNOWN_COMMAND: u8 = 7;
    const ERR_FILE_NOT_FOUND: u8 = 10;
    let req = &m.payload;
    let seq = u16::from_le_bytes([req[0], req[1]]).wrapping_add(1);
    let opcode = req[3];
    let error = match opcode {
        1..=3 => ERR_FAIL,                   // terminate / reset sessions / list directory
        4 | 6 | 7 | 9 => ERR_FILE_NOT_FOUND, // open RO, create, write, open WO
        _ => ERR_UNKNOWN_COMMAND,
    };
    let mut payload = [0u8; 251];
    payload[0..2].copy_from_slice(&seq.to_le_bytes());
    payload[2] = req[2]; // session
    payload[3] = NAK;
    payload[4] = 1; // size
    payload[5] = opcode; // req_opcode
    payload[12] = error;
    FILE_TRANSFER_PROTOCOL_DATA {
        target_network: 0,
        target_system,
        target_component,
        payload,
    }
}
