//! `vehicle-sim --flight-stack px4`: the simulator as PX4's simulator, as jMAVSim and Gazebo
//! are. PX4's `simulator_mavlink` module (in every `px4_sitl` build) connects over TCP to port
//! `4560 + i` for its instance `i`; the simulator listens there, sends the sensors and flies
//! the plant by PX4's motor commands. The flight stack that imitates PX4 steps aside, and so
//! does the vehicle's own MAVLink endpoint: PX4 serves MAVLink on its own ports (14540 + i,
//! 14550), and clients talk to PX4.
//!
//! - [`session`]: one connection's exchange, without I/O (lockstep, the motor commands);
//! - [`sensors`]: HIL_SENSOR, HIL_GPS, HIL_STATE_QUATERNION from the simulator, without I/O;
//! - [`view`]: the live view's frame of the truth, without I/O;
//! - this module: the TCP listeners, one a PX4 instance, and the exchange's timing.

pub mod sensors;
pub mod session;
pub mod view;

use crate::params::Settings;
use crate::view::{Board, Publisher};
use crate::{Error, Home};
use mavlink::dialects::common::MavMessage;
use mavlink::MavHeader;
use protocol::wire::{self, Item, StreamDecoder};
use session::{Received, Session};
use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::watch;

/// The TCP port PX4's instance 0 connects to; instance `i` connects to this + i
/// (`px4-rc.mavlinksim`).
pub const SIM_PORT_BASE: u16 = 4560;

/// A refusal is logged at most this often (the rest are counted).
const REFUSAL_LOG_EVERY: Duration = Duration::from_secs(1);

/// One simulated vehicle flown by one PX4 instance.
#[derive(Debug, Clone)]
pub struct HilConfig {
    /// PX4's instance `i` (`px4 -i`).
    pub instance: u8,
    /// Where to listen (default `0.0.0.0:4560 + i`).
    pub listen: SocketAddr,
    /// The airframe (its `[px4_sensors]`), the physics rate, the seed.
    pub settings: Settings,
    /// Where the plant stands on the Earth (HIL_GPS, the barometer).
    pub home: Home,
    /// The MAVLink system id the simulator's messages carry.
    pub system_id: u8,
}

impl HilConfig {
    /// Instance `i` on `port_base + i`.
    pub fn for_instance(i: u8, port_base: u16, settings: Settings, home: Home) -> Self {
        Self {
            instance: i,
            listen: SocketAddr::from(([0, 0, 0, 0], port_base.saturating_add(i as u16))),
            settings,
            home,
            system_id: i.saturating_add(1),
        }
    }
}

/// What one instance did, when it stops.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HilSummary {
    /// PX4's instance.
    pub instance: u8,
    /// Connections PX4 made.
    pub connections: u64,
    /// HIL_ACTUATOR_CONTROLS taken, over every connection.
    pub actuator_messages: u64,
    /// Messages refused (a motor command not in [0, 1], NaN).
    pub refused: u64,
    /// Simulated time of the last connection, s.
    pub sim_time: f64,
}

/// Bound listeners, ready to serve.
pub struct Hil {
    listeners: Vec<Instance>,
}

/// One PX4 instance's listener, and its publisher to the live view if one is attached.
struct Instance {
    config: HilConfig,
    listener: TcpListener,
    view: Option<Publisher>,
}

impl Hil {
    /// Binds every instance's listener (an error names the address).
    pub async fn bind(configs: Vec<HilConfig>) -> Result<Self, Error> {
        let mut listeners = Vec::with_capacity(configs.len());
        for c in configs {
            c.settings.airframe.validate()?;
            let l = TcpListener::bind(c.listen)
                .await
                .map_err(|e| Error::Config(format!("cannot listen on TCP {}: {e}", c.listen)))?;
            listeners.push(Instance {
                config: c,
                listener: l,
                view: None,
            });
        }
        Ok(Self { listeners })
    }

    /// A live view of every instance (`--view`): the simulator's truth, published as the
    /// plant moves.
    pub fn attach_view(&mut self) -> Arc<Board> {
        let vehicles: Vec<_> = self
            .listeners
            .iter()
            .map(|i| (i.config.system_id, i.config.home))
            .collect();
        let (board, publishers) = Board::with_publishers(&vehicles);
        for (i, p) in self.listeners.iter_mut().zip(publishers) {
            i.view = Some(p);
        }
        board
    }

    /// The addresses listened on (port 0 resolved).
    pub fn local_addrs(&self) -> Vec<SocketAddr> {
        self.listeners
            .iter()
            .filter_map(|i| i.listener.local_addr().ok())
            .collect()
    }

    /// Serves every instance until `shutdown` completes.
    pub async fn run(self, shutdown: impl Future) -> Result<Vec<HilSummary>, Error> {
        let (stop_tx, stop_rx) = watch::channel(false);
        let mut tasks = Vec::new();
        for i in self.listeners {
            let stop = stop_rx.clone();
            tasks.push(tokio::spawn(serve_instance(i, stop)));
        }
        shutdown.await;
        let _ = stop_tx.send(true);
        let mut out = Vec::new();
        for t in tasks {
            if let Ok(s) = t.await {
                out.push(s);
            }
        }
        Ok(out)
    }
}

/// Binds and serves until `shutdown` completes.
pub async fn run(configs: Vec<HilConfig>, shutdown: impl Future) -> Result<Vec<HilSummary>, Error> {
    Hil::bind(configs).await?.run(shutdown).await
}

async fn serve_instance(instance: Instance, mut stop: watch::Receiver<bool>) -> HilSummary {
    let Instance {
        config: c,
        listener: l,
        mut view,
    } = instance;
    let mut summary = HilSummary {
        instance: c.instance,
        ..HilSummary::default()
    };
    let addr = l.local_addr().map_or(c.listen, |a| a);
    tracing::info!(instance = c.instance, "waiting for PX4 on TCP {addr}");
    loop {
        let accepted = tokio::select! {
            a = l.accept() => a,
            _ = stop.changed() => break,
        };
        let (stream, peer) = match accepted {
            Ok(a) => a,
            Err(e) => {
                tracing::warn!(instance = c.instance, "accept on TCP {addr}: {e}");
                continue;
            }
        };
        summary.connections += 1;
        tracing::info!(instance = c.instance, "PX4 connected from {peer}");
        let mut session = Session::new(c.settings.clone(), c.home);
        let end = exchange(stream, &mut session, &c, &mut stop, &mut summary, &mut view).await;
        summary.actuator_messages += session.actuator_messages();
        summary.sim_time = session.time_us() as f64 * 1e-6;
        tracing::info!(
            instance = c.instance,
            "PX4 {end} after {:.3} s of simulated time, {} motor commands",
            summary.sim_time,
            session.actuator_messages()
        );
        if end == End::Stopped {
            break;
        }
    }
    summary
}

#[derive(Debug, PartialEq, Eq, Clone, Copy)]
enum End {
    Disconnected,
    Stopped,
}

impl std::fmt::Display for End {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            End::Disconnected => "disconnected",
            End::Stopped => "stopped",
        })
    }
}

/// Frames of the simulator's messages, MAVLink 2.
struct Encoder {
    header: MavHeader,
    out: Vec<u8>,
}

impl Encoder {
    fn push(&mut self, messages: &[MavMessage]) {
        for m in messages {
            // Writing into a Vec cannot fail.
            let _ = mavlink::write_v2_msg(&mut self.out, self.header, m);
            self.header.sequence = self.header.sequence.wrapping_add(1);
        }
    }
}

/// The exchange on one connection: sensors at the simulator's pace (real time) until PX4
/// answers in lockstep, then one step per answer to the newest sensors.
async fn exchange(
    stream: TcpStream,
    session: &mut Session,
    c: &HilConfig,
    stop: &mut watch::Receiver<bool>,
    summary: &mut HilSummary,
    view: &mut Option<Publisher>,
) -> End {
    let _ = stream.set_nodelay(true);
    let (mut rd, mut wr) = stream.into_split();
    let mut decoder = StreamDecoder::default();
    let mut enc = Encoder {
        header: MavHeader {
            system_id: c.system_id.into(),
            component_id: 1,
            sequence: 0,
        },
        out: Vec::with_capacity(1024),
    };
    // The pace: simulated time runs `--speed` times the wall clock (1: real time, as Gazebo's
    // lockstep runs), before lockstep on the timer, in lockstep by holding each step until
    // its wall time. PX4's own timeouts of its links run on its clock, the simulator's: a
    // ground station's heartbeat once a wall second is lost at more than ten times.
    let speed = c.settings.simulation.speed;
    let mut pace = Pace::new(speed, session.time_us());
    let period = Duration::from_secs_f64(session.step_us() as f64 * 1e-6 / speed);
    let mut timer = tokio::time::interval(period);
    timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut buf = vec![0u8; 8192];
    let mut last_log: Option<Instant> = None;
    loop {
        let mut step = false;
        tokio::select! {
            n = rd.read(&mut buf) => {
                let n = match n {
                    Ok(0) | Err(_) => return End::Disconnected,
                    Ok(n) => n,
                };
                decoder.push(&buf[..n]);
                while let Some(bytes) = decoder.next_frame() {
                    let Some(Item::Frame(f)) = wire::scan_datagram(&bytes).next() else {
                        continue;
                    };
                    if let Ok(msg) = f.decode() {
                        step |= take(session, &msg, c.instance, summary, &mut last_log);
                    }
                }
            }
            _ = timer.tick(), if !session.lockstep() => step = true,
            _ = stop.changed() => return End::Stopped,
        }
        if step {
            if session.lockstep() {
                let due = pace.due(session.time_us() + session.step_us(), Instant::now());
                tokio::time::sleep_until(due.into()).await;
            } else {
                pace = Pace::new(speed, session.time_us());
            }
            let messages = session.advance();
            enc.push(&messages);
            if wr.write_all(&enc.out).await.is_err() {
                return End::Disconnected;
            }
            enc.out.clear();
            if let Some(p) = view {
                publish(p, session);
            }
        }
    }
}

/// Takes one message from PX4 into the session: whether to step now (motor commands that
/// answer the newest sensors in lockstep). A change of lockstep is logged; a refusal is
/// counted and logged at most every [`REFUSAL_LOG_EVERY`].
fn take(
    session: &mut Session,
    msg: &MavMessage,
    instance: u8,
    summary: &mut HilSummary,
    last_log: &mut Option<Instant>,
) -> bool {
    let was = session.lockstep();
    match session.receive(msg) {
        Ok(Received::Actuators { step }) => {
            if was != session.lockstep() {
                let t = session.time_us() as f64 * 1e-6;
                match session.lockstep() {
                    true => tracing::info!(instance, "lockstep with PX4 from {t:.3} s"),
                    false => tracing::info!(instance, "PX4 left lockstep at {t:.3} s: real time"),
                }
            }
            step
        }
        Ok(Received::Nothing) => false,
        Err(refusal) => {
            summary.refused += 1;
            if last_log.is_none_or(|t| t.elapsed() >= REFUSAL_LOG_EVERY) {
                tracing::warn!(
                    instance,
                    "{refusal} (nothing moved; {} refused so far)",
                    summary.refused
                );
                *last_log = Some(Instant::now());
            }
            false
        }
    }
}

/// When a step of simulated time is due on the wall clock: simulated time `t` (us) runs `speed`
/// times the wall clock from an epoch. A step that comes late (PX4 slower than the pace) moves
/// the epoch, so the pace never hurries to catch up.
#[derive(Debug, Clone, Copy)]
struct Pace {
    speed: f64,
    epoch: Instant,
    epoch_us: u64,
}

/// Late by more than this, the pace starts again from now.
const PACE_SLACK: Duration = Duration::from_millis(20);

impl Pace {
    fn new(speed: f64, t_us: u64) -> Self {
        Self {
            speed,
            epoch: Instant::now(),
            epoch_us: t_us,
        }
    }

    /// The wall time at which simulated time `t_us` is due, seen at `now`.
    fn due(&mut self, t_us: u64, now: Instant) -> Instant {
        let ahead = t_us.saturating_sub(self.epoch_us) as f64 * 1e-6 / self.speed;
        let due = self.epoch + Duration::from_secs_f64(ahead);
        if now > due + PACE_SLACK {
            *self = Self {
                speed: self.speed,
                epoch: now,
                epoch_us: t_us,
            };
            return now;
        }
        due
    }
}

/// The view's frame of the simulator's truth, if one is due.
fn publish(p: &mut Publisher, session: &Session) {
    let (t, now) = (session.sim.time(), std::time::Instant::now());
    if p.due(t, now) {
        let messages = view::frame(
            &session.sim,
            session.armed(),
            &session.settings().battery,
            session.time_us(),
            p.slow_due(t),
        );
        p.publish(t, now, messages.iter(), None);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pace_holds_steps_to_the_wall_clock_and_never_hurries_after_a_late_one() {
        let mut p = Pace::new(2.0, 1_000_000);
        let t0 = p.epoch;
        // At 2x, 1 s of simulated time after the epoch is due half a wall second after it.
        assert_eq!(p.due(2_000_000, t0), t0 + Duration::from_millis(500));
        assert_eq!(p.due(1_004_000, t0), t0 + Duration::from_millis(2));
        // A step seen a second late is due now, and the pace counts from it.
        let late = t0 + Duration::from_secs(2);
        assert_eq!(p.due(2_000_000, late), late);
        assert_eq!(p.due(2_010_000, late), late + Duration::from_millis(5));
    }
}
