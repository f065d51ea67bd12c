//! The MAVLink endpoint: owns the link and the vehicle, runs the clock (real time or lockstep)
//! and the telemetry streams, and hands every received frame to [`dispatch`], which parses it
//! into a typed request and applies it through the handler of its protocol concern. Each
//! handler owns its state and is handed what else it needs, as mini-redis's `apply(db, dst)` is:
//! the PARAM protocol and [`mission::Missions`] get [`Io`] (the vehicle, the link, the data
//! folder, lent field by field), the others the parts they read as arguments.
//!
//! | module | concern |
//! |---|---|
//! | [`dispatch`] | frame -> typed request (target filtering), request -> handler |
//! | [`commands`] | COMMAND_LONG / COMMAND_INT -> typed command (`parse`) -> outcome (`execute`) -> one COMMAND_ACK |
//! | [`params`] | the PARAM protocol over [`crate::params`] |
//! | [`setpoints`] | setpoint intake ([`setpoints::Intake`]), rejection counting and rate-limited reports |
//! | [`clock`] | real-time catch-up without drift; lockstep steps; the protocol timers' clock |
//! | [`messages`] | what the vehicle sends: one builder per message, chosen by a table |
//! | [`streams`] | which messages are due when (SET_MESSAGE_INTERVAL), and greetings |
//! | [`mission`] | the mission, fence and rally protocol ([`mission::Missions`]), MISSION_CURRENT, MISSION_ITEM_REACHED |
//! | [`sessions`] | one transfer a peer |
//! | [`ftp`] | MAVLink FTP over the data folder (state machine in `ftp::protocol`, the folder's checks in `ftp::sandbox`) |
//! | [`logs`] | flight logs: the ULog files, the log protocol and log streaming |
//! | [`storage`] | the data folder: loaded at start, written on change, acknowledgments held until on disk |
//! | [`view`] | the live view: this vehicle's frame and lists published to the board (`--view`) |

mod clock;
mod commands;
mod dispatch;
mod ftp;
mod io;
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

use crate::home::Home;
use crate::vehicle::{Event, Vehicle};
use crate::{Config, Error};
use clock::{Clocks, RealTime};
use dispatch::Identity;
use mavlink::dialects::common::*;
use mavlink::MessageData;
use mission::Missions;
use protocol::link::{Link, LinkConfig, LinkStats};
use setpoints::Intake;
use std::future::Future;
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use storage::Storage;
use streams::Telemetry;
use view::ViewLink;

use io::{context, io, say, Io};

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
    config: Config,
    counters: Counters,
    /// The endpoint's clocks (the protocol timers', lockstep's polling).
    clock: Clocks,
    /// What goes out on the clock.
    telemetry: Telemetry,
    /// Setpoint intake.
    intake: Intake,
    /// The mission, fence and rally lists and their transfers.
    missions: Missions,
    /// MAVLink FTP over the data folder, a session a peer.
    ftp: ftp::FtpServer,
    /// The flight logs (written in the data folder's `log/`), downloads and streaming.
    logs: logs::Logs,
    /// The data folder.
    storage: Storage,
    /// The live view's publisher (`--view`), if any.
    view: ViewLink,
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
        let vehicle = Vehicle::new(settings.clone());
        let (storage, loaded) = Storage::open(&config, settings)?;
        let started = format!(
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
        if config.announce {
            tracing::info!("{started}");
        } else {
            tracing::debug!("{started}");
        }
        let server = Self {
            link,
            vehicle,
            counters: Counters::default(),
            clock: Clocks::new(config.lockstep_spin),
            telemetry: Telemetry::default(),
            intake: Intake::default(),
            missions: Missions::default(),
            ftp: ftp::FtpServer::new(config.data_dir.as_deref()),
            logs: logs::Logs::new(config.data_dir.as_deref()),
            storage,
            view: ViewLink::default(),
            config,
        };
        server.loaded(loaded)
    }

    /// The server with what the data folder held applied.
    fn loaded(mut self, loaded: storage::Loaded) -> Result<Self, Error> {
        let home = self.config.home;
        if let Some(dir) = self.storage.dir() {
            if let Some(line) = loaded.summary(dir, self.storage.defaults(), &home) {
                tracing::info!("{line}");
            }
        }
        if let Some(s) = loaded.settings {
            self.vehicle.settings = s;
            self.vehicle.apply_settings();
        }
        if !loaded.mission.is_empty() {
            match crate::mission::Mission::from_items(loaded.mission, &home) {
                Ok(m) => self.vehicle.set_mission(m),
                Err(e) => tracing::warn!("stored mission refused: {e:?}"),
            }
        }
        self.missions
            .restore(loaded.fence, loaded.rally, &mut self.vehicle, &home);
        self.storage.start_signing(&mut self.link, loaded.signing)?;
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
        // Frames of the last wake-up (reused: receiving allocates nothing).
        let mut inbox = Vec::new();
        // Announce ourselves at once (MAVSDK never speaks first).
        self.send_due(None);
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
                (generation, error) = self.storage.next_saved() => {
                    self.storage.on_saved(generation, error, &mut self.link);
                }
            }
            self.flush_events();
            self.view.publish(&context!(self));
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
        self.telemetry
            .greet_newcomers(&self.vehicle, &mut self.link);
    }

    /// Lockstep: the next setpoint usually follows an answer within microseconds, so wait for
    /// it awake ([`LOCKSTEP_SPIN`] each, [`LOCKSTEP_SPIN_ROUNDS`] answers at most before the
    /// run loop's other duties get their turn).
    fn spin_for_setpoints(&mut self, inbox: &mut Vec<protocol::link::Received>) {
        for _ in 0..LOCKSTEP_SPIN_ROUNDS {
            // Adapted to what spinning wins: nothing on a machine whose cores are busy.
            let budget = self.clock.spin.budget();
            if budget.is_zero() {
                return;
            }
            if !self.link.spin_recv_into(inbox, budget) {
                self.clock.spin.lost();
                return;
            }
            self.clock.spin.won();
            self.on_frames(inbox);
            self.flush_events();
            self.link.flush();
        }
    }

    /// Protocol timers on the wall clock: mission transfers, logs, signing reports.
    fn housekeeping(&mut self) {
        let now = self.protocol_now();
        if self.missions.tick(now, &mut io!(self)) {
            self.view.lists(&self.missions, &self.vehicle);
        }
        self.logs.tick(now, &mut self.link);
        self.report_signing_rejects();
        self.storage.renew_signing_reserve(&self.link);
    }

    /// The protocol timers' clock now ([`Clocks::protocol_now`]).
    fn protocol_now(&self) -> Instant {
        self.clock
            .protocol_now(self.config.lockstep, self.vehicle.time())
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
        self.telemetry
            .streams
            .next_due()
            .map_or(latest, |due| due.clamp(soonest, latest))
    }

    /// Frames signing rejected since the last report: one STATUSTEXT at most once a second.
    fn report_signing_rejects(&mut self) {
        let Some(stats) = self.link.signing_stats() else {
            return;
        };
        if let Some(new) = self.intake.signing_reported.due(stats, Instant::now()) {
            // Within STATUSTEXT's 50 characters.
            let text = format!(
                "Signing: rejected {} unsigned, {} bad or replayed",
                new.unsigned, new.bad
            );
            tracing::warn!("{text}");
            say(&mut self.link, MavSeverity::MAV_SEVERITY_WARNING, &text);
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
        self.telemetry
            .greet_newcomers(&self.vehicle, &mut self.link);
        let dt = 1.0 / self.vehicle.settings.simulation.physics_hz;
        for _ in 0..steps {
            self.step_physics(dt);
        }
        self.flush_events();
        self.link.flush();
    }

    /// Publishes to the view's board (`--view`): this vehicle's slot, and its lists now.
    pub fn attach_view(&mut self, publisher: crate::view::Publisher) {
        self.view.attach(publisher);
        self.view.lists(&self.missions, &self.vehicle);
        self.view.publish(&context!(self));
    }

    /// Publishes this vehicle's frame now, due or not (what the run loop does when one is due;
    /// public for the view's benchmark).
    pub fn publish_view_now(&mut self) {
        self.view.publish_now(&context!(self));
    }

    /// Its home (the local origin).
    pub fn home(&self) -> Home {
        self.config.home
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
        if self.clock.housekeeping_due(at, HOUSEKEEPING) {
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
            self.send_due(None);
        }
    }

    fn step_physics(&mut self, dt: f64) {
        self.vehicle.step(dt);
        self.counters.physics_steps += 1;
        let home = self.config.home;
        self.logs.after_step(&self.vehicle, home);
        self.logs.sample_stream(&self.vehicle, home);
    }

    /// Lockstep: one setpoint (from `from`) advances `SIM_LOCKSTEP_DT` and is answered with the
    /// new state.
    fn lockstep_advance(&mut self, from: SocketAddr) {
        let s = self.vehicle.settings.simulation;
        let dt = 1.0 / s.physics_hz;
        for _ in 0..clock::lockstep_steps(s.lockstep_dt, s.physics_hz) {
            self.step_physics(dt);
            self.send_due(Some(ODOMETRY_DATA::ID));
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

    fn build(&self, id: u32) -> Option<MavMessage> {
        messages::build(id, &context!(self))
    }

    /// Sends every stream message due at the current simulated time, but `skip`.
    fn send_due(&mut self, skip: Option<u32>) {
        self.telemetry
            .send_due(skip, &context!(self), &mut self.link);
    }

    /// What the vehicle has to tell since the last time: STATUSTEXTs (logged too), a HEARTBEAT
    /// on a change of mode or arming, the mission's progress.
    fn flush_events(&mut self) {
        let mut heartbeat = false;
        let events = self.vehicle.drain_events();
        if !events.is_empty() {
            // An arming by command starts its log now, so its words are in it.
            self.logs.after_step(&self.vehicle, self.config.home);
        }
        for e in events {
            match e {
                Event::Text(severity, text) => {
                    self.logs.said(severity as u8, self.vehicle.time(), &text);
                    say(&mut self.link, severity, &text);
                }
                Event::StateChanged => heartbeat = true,
                Event::MissionItemReached(seq) => mission::send_item_reached(&mut self.link, seq),
                Event::MissionCurrent => mission::send_mission_current(&mut io!(self)),
            }
        }
        if heartbeat {
            let hb = messages::heartbeat(&self.vehicle);
            self.link.send(&hb);
        }
    }

    fn identity(&self) -> Identity {
        Identity {
            system_id: self.config.system_id,
            component_id: self.config.component_id,
        }
    }
}
