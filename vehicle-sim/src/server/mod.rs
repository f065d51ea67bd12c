//! The MAVLink endpoint: owns the link and the vehicle, runs the clock (real time or lockstep)
//! and the telemetry streams, and hands every received frame to [`dispatch`], which parses it
//! into a typed request and applies it through the module of its protocol concern.
//!
//! | module | concern |
//! |---|---|
//! | [`dispatch`] | frame -> typed request (target filtering), request -> handler |
//! | [`commands`] | COMMAND_LONG / COMMAND_INT -> typed command -> one COMMAND_ACK |
//! | [`params`] | the PARAM protocol over [`crate::params`] |
//! | [`setpoints`] | setpoint intake, rejection counting and rate-limited reports |
//! | [`clock`] | real-time catch-up without drift; lockstep steps |
//! | [`messages`] | what the vehicle sends: one builder per message, chosen by a table |
//! | [`streams`] | which messages are due when (SET_MESSAGE_INTERVAL) |
//! | [`mission`] | the mission protocol (upload, download, clear, set current), MISSION_CURRENT, MISSION_ITEM_REACHED |
//! | [`ftp`] | MAVLink FTP over the data folder (state machine in `ftp::protocol`, the folder's checks in `ftp::sandbox`) |
//! | [`logs`] | flight logs: a ULog file for each arm-to-disarm, and the log protocol (listing, download, erase; state machine in `logs::protocol`) |
//! | [`storage`] | the data folder: loaded at start, written on change, acknowledgments held until on disk |
//! | [`view`] | the live view: this vehicle's frame and lists published to the board (`--view`) |

mod clock;
mod commands;
mod dispatch;
mod ftp;
mod logs;
mod messages;
mod mission;
mod params;
#[cfg(test)]
mod properties;
mod sessions;
mod setpoints;
mod storage;
mod streams;
mod view;

use crate::vehicle::{Event, Vehicle};
use crate::{Config, Error};
use clock::RealTime;
use dispatch::Identity;
use mavlink::dialects::common::*;
use mavlink::MessageData;
use messages::Context;
use mission::transfer::Transfer;
use protocol::link::{Link, LinkConfig, LinkStats};
use setpoints::RejectReports;
use std::future::Future;
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use streams::Streams;

use crate::home::Home;

/// Period of the wall-clock protocol timers, s.
const HOUSEKEEPING: Duration = Duration::from_millis(50);
/// Peers the vehicle's link remembers at most.
const MAX_PEERS: usize = 32;
/// Lockstep: how long the vehicle polls for the next setpoint after answering one before it
/// sleeps. A round trip awake costs a few µs; one through sleep and wake-up, tens.
pub const LOCKSTEP_SPIN: Duration = Duration::from_micros(100);
/// Lockstep: setpoints answered awake in a row before the run loop looks at its timers and
/// shutdown.
const LOCKSTEP_SPIN_ROUNDS: usize = 64;
/// In real time, with every stream off, the plant is still stepped this often (so a mode change
/// is announced within it), s.
pub const MAX_WAKE: f64 = 0.1;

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
    /// Commands the dialect could not decode, answered UNSUPPORTED.
    pub commands_unsupported: u64,
    /// Lockstep setpoints repeated by their sender (answered again, time not advanced).
    pub lockstep_repeats: u64,
    /// Commands for us received (decodable or not).
    pub commands: u64,
    /// COMMAND_ACKs sent (exactly one per command).
    pub acks_sent: u64,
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
    rejects: RejectReports,
    due: Vec<u32>,
    /// Real time: when the protocol timers last ran (on [`Self::protocol_now`]'s clock).
    housekept: Option<Instant>,
    /// Simulated time 0 as an instant: the protocol timers' clock in real time.
    sim_epoch: Instant,
    /// Frames of the last wake-up (reused: receiving allocates nothing).
    inbox: Vec<protocol::link::Received>,
    /// Mission, fence and rally transfers, one a peer.
    transfers: sessions::PerPeer<Transfer>,
    /// The kind, timestamp and sender of the last lockstep setpoint (a repeat is answered, not
    /// run).
    last_lockstep_stamp: Option<setpoints::LastStep>,
    /// Newcomers to greet (reused).
    greet: Vec<SocketAddr>,
    /// The data folder's writer (`None`: keep nothing).
    store: Option<crate::store::Store>,
    /// MAVLink FTP over the data folder.
    ftp: ftp::FtpServer,
    /// The flight logs (written in the data folder's `log/`) and the log protocol.
    logs: logs::Logs,
    /// The log streamed (MAV_CMD_LOGGING_START) and to whom.
    log_stream: Option<(logs::stream::LogStream, SocketAddr)>,
    /// The settings before anything stored was applied: what "changed" is measured from, and
    /// what PREFLIGHT_STORAGE resets to.
    defaults: crate::params::Settings,
    /// The geofence and the rally points (stored and served; not enforced).
    fence: Vec<MISSION_ITEM_INT_DATA>,
    rally: Vec<MISSION_ITEM_INT_DATA>,
    /// Acknowledgments waiting for their write.
    held: Vec<storage::Held>,
    /// The signing timestamp on disk.
    signing_reserved: u64,
    /// Signing rejections reported so far, and when.
    signing_reported: protocol::signing::RejectReports,
    /// The live view's publisher (`--view`), if any.
    view: Option<crate::view::Publisher>,
    /// Lockstep: how long to poll awake for the next setpoint, adapted (at most
    /// `config.lockstep_spin`).
    spin: protocol::link::spin::AdaptiveSpin,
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
            max_peers: MAX_PEERS,
        })
        .await?;
        let mut link = link;
        if let Some(path) = &config.tlog {
            link.set_tlog(protocol::tlog::Tlog::create(path)?);
        }
        if let Some(key) = &config.signing_key {
            link.set_signing(protocol::signing::Signing::new(key, 0));
        }
        link.set_batching(config.batch);
        let mut settings = config.settings.clone();
        settings.simulation.lockstep = config.lockstep;
        let defaults = settings.clone();
        let vehicle = Vehicle::new(settings);
        let (store, loaded) = match &config.data_dir {
            Some(dir) => {
                let loaded = storage::load(dir, &defaults, &config.home, config.reset_bad_data)?;
                let store = crate::store::Store::open_slow(dir, config.data_write_delay)?;
                (Some(store), loaded)
            }
            None => (None, storage::Loaded::default()),
        };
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
        let spin = protocol::link::spin::AdaptiveSpin::new(config.lockstep_spin);
        let ftp = ftp::FtpServer::new(config.data_dir.as_deref());
        let logs = logs::Logs::new(config.data_dir.as_deref());
        Self {
            link,
            vehicle,
            streams: Streams::default(),
            home: config.home,
            config,
            counters: Counters::default(),
            rejects: RejectReports::default(),
            due: Vec::new(),
            inbox: Vec::new(),
            housekept: None,
            sim_epoch: Instant::now(),
            transfers: Default::default(),
            last_lockstep_stamp: None,
            greet: Vec::new(),
            ftp,
            logs,
            log_stream: None,
            store,
            defaults,
            fence: Vec::new(),
            rally: Vec::new(),
            held: Vec::new(),
            signing_reserved: 0,
            signing_reported: Default::default(),
            view: None,
            spin,
        }
        .loaded(loaded)
    }

    /// The server with what the data folder held applied.
    fn loaded(mut self, loaded: storage::Loaded) -> Result<Self, Error> {
        let kept = loaded.signing;
        self.apply_loaded(loaded);
        self.start_signing_store(kept)?;
        Ok(self)
    }

    /// The bound address.
    pub fn local_addr(&self) -> SocketAddr {
        self.link.local_addr()
    }

    /// Runs until `shutdown` completes.
    pub async fn run(self, shutdown: impl Future) -> Result<Summary, Error> {
        let now = Instant::now();
        self.run_from(now, shutdown).await
    }

    /// [`Self::run`] with simulated time 0 at wall time `epoch` (a swarm shares one epoch, so
    /// all its vehicles keep one clock).
    pub async fn run_from(
        mut self,
        epoch: Instant,
        shutdown: impl Future,
    ) -> Result<Summary, Error> {
        tokio::pin!(shutdown);
        let dt = 1.0 / self.vehicle.settings.simulation.physics_hz;
        let mut wall_heartbeat = tokio::time::interval(Duration::from_secs(1));
        // Lockstep: the protocol timers on the wall clock (mission transfers) have their own
        // timer; in real time they ride on the plant's wake-ups.
        let mut housekeeping = tokio::time::interval(HOUSEKEEPING);
        housekeeping.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let speed = self.vehicle.settings.simulation.speed;
        let mut clock = RealTime::new(epoch, self.vehicle.time(), dt, speed);
        let lockstep = self.config.lockstep;
        // Real time: one timer, re-armed for the next stream message due (no 1 kHz wake-up).
        let wake = tokio::time::sleep_until(epoch.into());
        tokio::pin!(wake);
        let mut inbox = std::mem::take(&mut self.inbox);
        // Announce ourselves at once (MAVSDK never speaks first).
        self.send_due();
        loop {
            let mut received = false;
            tokio::select! {
                _ = &mut shutdown => break,
                _ = self.link.recv_into(&mut inbox) => {
                    received = true;
                    if !lockstep {
                        // A setpoint acts at the simulated time it arrives.
                        self.real_time_tick(&mut clock, dt);
                    }
                    self.on_frames(&mut inbox);
                }
                _ = &mut wake, if !lockstep => self.real_time_tick(&mut clock, dt),
                _ = wall_heartbeat.tick(), if lockstep => {
                    // In lockstep, simulated time may stand still; the vehicle must not fall
                    // silent, so HEARTBEAT also goes out on the wall clock.
                    let hb = messages::heartbeat(&self.vehicle);
                    self.link.send(&hb);
                }
                _ = housekeeping.tick(), if lockstep => self.housekeeping(),
                (generation, error) = storage::next_saved(&mut self.store) => {
                    self.on_saved(generation, error);
                }
            }
            self.flush_events();
            self.publish_view();
            self.link.flush();
            if lockstep && received && !self.config.lockstep_spin.is_zero() {
                self.spin_for_setpoints(&mut inbox);
            }
            if !lockstep {
                let next = self.next_wake();
                wake.as_mut().reset(clock.wall_at(next).into());
            }
        }
        tracing::info!("shutting down at t = {:.3} s", self.vehicle.time());
        self.logs.close();
        match self.link.close_tlog() {
            Ok(Some(n)) => tracing::info!("tlog: {n} frames written"),
            Ok(None) => {}
            Err(e) => tracing::warn!("{e}"),
        }
        Ok(Summary {
            sim_time: self.vehicle.time(),
            link: self.link.stats(),
            counters: self.counters,
        })
    }

    /// Handles the frames of one wake-up, then greets the newcomers the peer table allows.
    fn on_frames(&mut self, inbox: &mut Vec<protocol::link::Received>) {
        for r in inbox.drain(..) {
            self.handle(r);
        }
        self.answer_unknown_commands();
        self.greet_newcomers();
    }

    /// One HEARTBEAT to each newcomer the peer table says to greet, to it alone (in lockstep,
    /// time and every stream stand still until its first setpoint; and a young peer is sent no
    /// broadcast: `protocol::link::PeerTable`'s policy, no amplifier of spoofed sources).
    fn greet_newcomers(&mut self) {
        let mut greet = std::mem::take(&mut self.greet);
        self.link.take_greetings(&mut greet);
        if !greet.is_empty() {
            let hb = messages::heartbeat(&self.vehicle);
            for &addr in &greet {
                self.link.send_to(addr, &hb);
            }
        }
        self.greet = greet;
    }

    /// Lockstep: the next setpoint usually follows an answer within microseconds, so wait for
    /// it awake ([`LOCKSTEP_SPIN`] each, [`LOCKSTEP_SPIN_ROUNDS`] answers at most before the
    /// run loop's other duties get their turn).
    fn spin_for_setpoints(&mut self, inbox: &mut Vec<protocol::link::Received>) {
        for _ in 0..LOCKSTEP_SPIN_ROUNDS {
            // Adapted to what spinning wins: nothing on a machine whose cores are busy.
            let budget = self.spin.budget();
            if budget.is_zero() {
                return;
            }
            if !self.link.spin_recv_into(inbox, budget) {
                self.spin.lost();
                return;
            }
            self.spin.won();
            self.on_frames(inbox);
            self.flush_events();
            self.link.flush();
        }
    }

    /// Protocol timers on the wall clock: mission transfers, signing reports.
    fn housekeeping(&mut self) {
        self.mission_tick();
        self.logs_tick();
        self.report_signing_rejects();
        self.renew_signing_reserve();
    }

    /// The protocol timers' clock (mission-transfer retries and timeouts, housekeeping): in
    /// real time simulated time as an instant, so at `--speed N` they run N times as fast as
    /// everything else simulated; in lockstep the wall clock (simulated time may stand still
    /// while a ground station waits for an answer).
    fn protocol_now(&self) -> Instant {
        if self.config.lockstep {
            Instant::now()
        } else {
            self.sim_epoch + Duration::from_secs_f64(self.vehicle.time())
        }
    }

    /// The simulated time of the next real-time wake-up: the next stream message due, but no
    /// sooner than one `tick` on (what falls due in between goes out together, each message
    /// stamped with its own step's time) and no later than [`MAX_WAKE`].
    fn next_wake(&self) -> f64 {
        let t = self.vehicle.time();
        let step = 1.0 / self.vehicle.settings.simulation.physics_hz;
        // The tick is simulated time: at `--speed N` the plant wakes N times as often, and
        // what a client sees per simulated second is what it sees at N = 1.
        let soonest = t + self.config.tick.as_secs_f64().max(step);
        let latest = t + MAX_WAKE.max(soonest - t);
        self.streams
            .next_due()
            .map_or(latest, |due| due.clamp(soonest, latest))
    }

    /// Frames signing rejected since the last report: one STATUSTEXT at most once a second.
    fn report_signing_rejects(&mut self) {
        let Some(stats) = self.link.signing_stats() else {
            return;
        };
        if let Some(new) = self.signing_reported.due(stats, Instant::now()) {
            // Within STATUSTEXT's 50 characters.
            let text = format!(
                "Signing: rejected {} unsigned, {} bad or replayed",
                new.unsigned, new.bad
            );
            tracing::warn!("{text}");
            self.status_text(MavSeverity::MAV_SEVERITY_WARNING, &text);
        }
    }

    /// A COMMAND_LONG / COMMAND_INT whose command id `mavlink`'s `MavCmd` does not know cannot be
    /// decoded, but it is still a command for us: exactly one COMMAND_ACK UNSUPPORTED with its id,
    /// as the command protocol and PX4 answer, built from the raw frame.
    fn answer_unknown_commands(&mut self) {
        let us = self.identity();
        for u in self.link.take_unknown_commands() {
            if !us.addresses_us(u.target.0, u.target.1) {
                continue;
            }
            tracing::info!("command {} from {:?}: unsupported", u.command, u.sender);
            let unsupported = mavlink::dialects::common::MavResult::MAV_RESULT_UNSUPPORTED as u8;
            let header = self.link.next_header();
            let ack = protocol::wire::command_ack(header, u.command, unsupported, u.sender);
            self.link.send_encoded_to(u.from, &ack);
            self.counters.commands_unsupported += 1;
            self.counters.commands += 1;
            self.counters.acks_sent += 1;
        }
    }

    /// One datagram from `from` through the real intake and dispatch, as if it had just arrived
    /// on the socket, with the vehicle's answers sent as usual; then `steps` physics steps. For
    /// fuzzing and property tests: no wait, no clock.
    pub fn ingest(&mut self, datagram: &[u8], from: std::net::SocketAddr, steps: usize) {
        let frames = self.link.decode(datagram, from, Instant::now());
        for r in frames {
            self.handle(r);
        }
        self.answer_unknown_commands();
        self.greet_newcomers();
        let dt = 1.0 / self.vehicle.settings.simulation.physics_hz;
        for _ in 0..steps {
            self.step_physics(dt);
        }
        self.flush_events();
        self.link.flush();
    }

    /// Its home (the local origin).
    pub fn home(&self) -> Home {
        self.home
    }

    /// Its MAVLink system id.
    pub fn system_id(&self) -> u8 {
        self.config.system_id
    }

    /// The vehicle (read-only).
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }

    /// The counters so far.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Steps until simulated time has caught up with the steady clock (no drift), sending after
    /// each step the stream messages due at its time.
    fn real_time_tick(&mut self, clock: &mut RealTime, dt: f64) {
        // The protocol timers ride on the plant's wake-ups (no wake-up of their own).
        let at = self.protocol_now();
        if self
            .housekept
            .is_none_or(|t| at < t || at - t >= HOUSEKEEPING)
        {
            self.housekept = Some(at);
            self.housekeeping();
        }
        let catch = clock.catch_up(Instant::now(), self.vehicle.time());
        if let Some(backlog) = catch.dropped {
            tracing::warn!("stalled {backlog:.2} s: dropping the backlog");
            self.counters.reanchors += 1;
        }
        // Each step's messages carry its own simulated time, however many steps a wake-up runs.
        for _ in 0..catch.steps {
            self.step_physics(dt);
            self.send_due();
        }
    }

    fn step_physics(&mut self, dt: f64) {
        self.vehicle.step(dt);
        self.counters.physics_steps += 1;
        self.logs.after_step(&self.vehicle, self.home);
        self.sample_log_stream();
    }

    /// Lockstep: one setpoint (from `from`) advances `SIM_LOCKSTEP_DT` and is answered with the
    /// new state.
    fn lockstep_advance(&mut self, from: SocketAddr) {
        let s = self.vehicle.settings.simulation;
        let dt = 1.0 / s.physics_hz;
        for _ in 0..clock::lockstep_steps(s.lockstep_dt, s.physics_hz) {
            self.step_physics(dt);
            self.send_due_except(Some(ODOMETRY_DATA::ID));
        }
        self.lockstep_answer(from);
        self.flush_events();
    }

    /// The answer to a lockstep setpoint from `from`: ODOMETRY stamped with the current
    /// simulated time, to everyone and to `from` (a young peer is sent no broadcast yet).
    fn lockstep_answer(&mut self, from: SocketAddr) {
        if let Some(m) = self.build(ODOMETRY_DATA::ID) {
            self.link.send_and_to(from, &m);
        }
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
        messages::build(id, &self.context())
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
        let events = self.vehicle.drain_events();
        if !events.is_empty() {
            // An arming by command starts its log now, so its words are in it.
            self.logs.after_step(&self.vehicle, self.home);
        }
        for e in events {
            match e {
                Event::Text(severity, text) => {
                    self.logs.text(severity as u8, self.vehicle.time(), &text);
                    if let Some((s, _)) = &mut self.log_stream {
                        s.text(severity as u8, self.vehicle.time(), &text);
                    }
                    self.status_text(severity, &text);
                }
                Event::StateChanged => heartbeat = true,
                Event::MissionItemReached(seq) => self.send_item_reached(seq),
                Event::MissionCurrent => self.send_mission_current(),
            }
        }
        if heartbeat {
            let hb = messages::heartbeat(&self.vehicle);
            self.link.send(&hb);
        }
    }

    fn status_text(&mut self, severity: MavSeverity, text: &str) {
        let m = messages::statustext(severity, text);
        self.link.send(&m);
    }

    fn identity(&self) -> Identity {
        Identity {
            system_id: self.config.system_id,
            component_id: self.config.component_id,
        }
    }
}
