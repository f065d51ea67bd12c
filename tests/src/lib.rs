//! The shared fixture of the integration tests: an in-process vehicle on a loopback port chosen
//! by the OS ([`spawn_vehicle`], [`vehicle_and_gcs`]), a minimal ground station over a real UDP
//! socket ([`Gcs`]), the message builders the tests send (`messages`, re-exported), and
//! [`fly_within`] for the offboard.
//! Every wait has a timeout. [`impair`] is a seeded impairing UDP proxy (loss, delay, jitter,
//! duplicates).

pub mod impair;
mod messages;
mod mission;
pub mod process;
pub use messages::*;
pub use process::{built, free_port, free_port_run, is_root, KillOnDrop};

use anyhow::{anyhow, bail, Result};
use mavlink::dialects::common::*;
use offboard::fly::{fly, FlightReport, FlyConfig};
use offboard::FlyError;
use protocol::link::{Link, LinkConfig, Received};
use protocol::mode::FlightMode;
use protocol::Airframe;
use std::collections::VecDeque;
use std::net::SocketAddr;
use std::time::Duration;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;
use tokio::time::{timeout, Instant};
use vehicle_sim::{Config, Server, Summary};

/// One second.
pub const S: Duration = Duration::from_secs(1);

/// A vehicle-sim running as a task of this process.
pub struct TestVehicle {
    /// Where it listens.
    pub addr: SocketAddr,
    stop: Option<oneshot::Sender<()>>,
    handle: JoinHandle<Result<Summary, vehicle_sim::Error>>,
}

/// Starts a vehicle on `127.0.0.1:0` with no default remotes; `edit` adjusts the config.
pub async fn spawn_vehicle(edit: impl FnOnce(&mut Config)) -> Result<TestVehicle> {
    init_tracing();
    let mut config = Config::for_instance(0);
    config.bind = "127.0.0.1:0".parse()?;
    config.remotes.clear();
    edit(&mut config);
    let server = Server::bind(config).await?;
    let addr = server.local_addr();
    let (tx, rx) = oneshot::channel::<()>();
    let handle = tokio::spawn(server.run(async move {
        let _ = rx.await;
    }));
    Ok(TestVehicle {
        addr,
        stop: Some(tx),
        handle,
    })
}

/// A default vehicle and a ground station already talking to it.
pub async fn vehicle_and_gcs() -> Result<(TestVehicle, Gcs)> {
    let v = spawn_vehicle(|_| {}).await?;
    let g = Gcs::connect(v.addr).await?;
    Ok((v, g))
}

/// Flies `config` with no Ctrl-C, failing the test (outer error) if it takes longer than
/// `limit`; the inner result is the flight's own.
pub async fn fly_within(
    config: FlyConfig,
    limit: Duration,
) -> Result<Result<FlightReport, FlyError>> {
    timeout(limit, fly(config, std::future::pending::<()>()))
        .await
        .map_err(|_| anyhow!("the flight did not end within {limit:?}"))
}

impl TestVehicle {
    /// Stops it and returns its summary.
    pub async fn stop(mut self) -> Result<Summary> {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
        Ok(timeout(Duration::from_secs(5), &mut self.handle).await???)
    }
}

/// Logs to the test's output when `RUST_LOG` is set.
pub fn init_tracing() {
    if std::env::var_os("RUST_LOG").is_some() {
        let _ = tracing_subscriber::fmt()
            .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
            .with_test_writer()
            .try_init();
    }
}

/// A minimal ground station / offboard peer (system 255, component 190).
pub struct Gcs {
    /// The socket.
    pub link: Link,
    /// The vehicle.
    pub to: SocketAddr,
    inbox: VecDeque<Received>,
    /// Every STATUSTEXT received so far, in order (whatever a wait was looking for).
    pub texts: Vec<String>,
    /// When our last HEARTBEAT went out (a GCS sends one a second while it waits).
    beat: Instant,
    /// HEARTBEATs we sent of our own accord (the two hellos, the 1 Hz ones).
    pub heartbeats_sent: u64,
    /// The stamp (us) of the last ODOMETRY taken from the inbox: the vehicle's clock as of the
    /// message last returned, whenever we read it.
    odometry_us: Option<u64>,
}

impl Gcs {
    /// Binds a loopback port and says hello, so the vehicle adds us as a peer: two HEARTBEATs
    /// (the vehicle streams to a young peer from its second datagram, as a GCS sends its
    /// requests right after the greeting), then one a second whenever [`Self::next`] waits.
    pub async fn connect(to: SocketAddr) -> Result<Self> {
        let link = Link::bind(LinkConfig::loopback(255, 190)).await?;
        let mut g = Self {
            link,
            to,
            inbox: VecDeque::new(),
            texts: Vec::new(),
            beat: Instant::now(),
            heartbeats_sent: 2,
            odometry_us: None,
        };
        g.send(&gcs_heartbeat());
        g.send(&gcs_heartbeat());
        Ok(g)
    }

    /// Our 1 Hz HEARTBEAT, if one is due.
    fn keep_beating(&mut self) {
        if self.beat.elapsed() >= Duration::from_secs(1) {
            self.beat = Instant::now();
            self.heartbeats_sent += 1;
            self.send(&gcs_heartbeat());
        }
    }

    /// Sends one message to the vehicle.
    pub fn send(&mut self, m: &MavMessage) {
        self.link.send_to(self.to, m);
    }

    /// Sends raw bytes to the vehicle.
    pub fn send_raw(&mut self, bytes: &[u8]) {
        self.link.send_raw_to(self.to, bytes);
    }

    /// The next received frame, within `wait`.
    pub async fn next(&mut self, wait: Duration) -> Result<Received> {
        let deadline = Instant::now() + wait;
        loop {
            if let Some(r) = self.inbox.pop_front() {
                if let MavMessage::ODOMETRY(o) = &r.message {
                    self.odometry_us = Some(o.time_usec);
                }
                return Ok(r);
            }
            self.keep_beating();
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                bail!("nothing received within {wait:?}");
            }
            let beat_due = (self.beat + Duration::from_secs(1))
                .saturating_duration_since(Instant::now())
                .max(Duration::from_millis(1));
            let Ok(frames) = timeout(left.min(beat_due), self.link.recv()).await else {
                continue;
            };
            for r in &frames {
                if let MavMessage::STATUSTEXT(t) = &r.message {
                    let text = t.text.to_str().unwrap_or("").trim_end_matches('\0');
                    self.texts.push(text.to_string());
                }
            }
            self.inbox.extend(frames);
        }
    }

    /// The vehicle's simulated time (s) as of the message last returned: the stamp of the
    /// ODOMETRY (100 Hz) read before it. Messages arrive in the order sent, so a span between
    /// two messages measured on this clock holds whatever delays our reading: a busy machine
    /// does not change it.
    pub fn vehicle_time(&self) -> Option<f64> {
        self.odometry_us.map(|us| us as f64 * 1e-6)
    }

    /// Waits up to `wait` for a message `f` maps to `Some`.
    pub async fn wait_for<T>(
        &mut self,
        wait: Duration,
        mut f: impl FnMut(&MavMessage) -> Option<T>,
    ) -> Result<T> {
        let deadline = Instant::now() + wait;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                bail!("no matching message within {wait:?}");
            }
            let r = self.next(left).await?;
            if let Some(t) = f(&r.message) {
                return Ok(t);
            }
        }
    }

    /// Drops everything received so far.
    pub async fn drain(&mut self) {
        self.inbox.clear();
        for _ in 0..10_000 {
            if timeout(Duration::from_millis(1), self.link.recv())
                .await
                .is_err()
            {
                break;
            }
        }
    }

    /// Sends COMMAND_LONG to system 1 and waits for its ACK.
    pub async fn command(&mut self, command: MavCmd, params: [f32; 7]) -> Result<MavResult> {
        self.command_to(1, command, params).await
    }

    /// Sends COMMAND_LONG to `target_system` and waits (2 s) for the ACK of that command.
    pub async fn command_to(
        &mut self,
        target_system: u8,
        command: MavCmd,
        params: [f32; 7],
    ) -> Result<MavResult> {
        self.send(&command_long(target_system, command, params));
        self.wait_for(Duration::from_secs(2), |m| match m {
            MavMessage::COMMAND_ACK(a) if a.command == command => Some(a.result),
            _ => None,
        })
        .await
    }

    /// The next HEARTBEAT from the vehicle.
    pub async fn heartbeat(&mut self) -> Result<HEARTBEAT_DATA> {
        self.wait_for(Duration::from_secs(3), |m| match m {
            MavMessage::HEARTBEAT(h) => Some(h.clone()),
            _ => None,
        })
        .await
    }

    /// The next LOCAL_POSITION_NED.
    pub async fn local_position(&mut self) -> Result<LOCAL_POSITION_NED_DATA> {
        self.wait_for(Duration::from_secs(2), |m| match m {
            MavMessage::LOCAL_POSITION_NED(p) => Some(p.clone()),
            _ => None,
        })
        .await
    }

    /// Arms (expects ACCEPTED).
    pub async fn arm(&mut self) -> Result<()> {
        let r = self
            .command(
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            )
            .await?;
        if r != MavResult::MAV_RESULT_ACCEPTED {
            bail!("arming: {r:?}");
        }
        Ok(())
    }

    /// DO_SET_MODE in PX4's encoding.
    pub async fn set_mode(&mut self, mode: FlightMode) -> Result<MavResult> {
        let (main, sub) = mode.px4();
        self.command(
            MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, main as f32, sub as f32, 0.0, 0.0, 0.0, 0.0],
        )
        .await
    }

    /// SET_MESSAGE_INTERVAL for message `id` (`*_DATA::ID`), µs (0 default, -1 off).
    pub async fn set_message_interval(&mut self, id: u32, interval_us: f32) -> Result<MavResult> {
        let p = [id as f32, interval_us, 0.0, 0.0, 0.0, 0.0, 0.0];
        self.command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, p).await
    }

    /// REQUEST_MESSAGE for message `id` (`*_DATA::ID`).
    pub async fn request_message(&mut self, id: u32) -> Result<MavResult> {
        let p = [id as f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        self.command(MavCmd::MAV_CMD_REQUEST_MESSAGE, p).await
    }

    /// NAV_TAKEOFF to `altitude_amsl` m above mean sea level (NaN: the vehicle's default).
    pub async fn takeoff(&mut self, altitude_amsl: f32) -> Result<MavResult> {
        let p = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, altitude_amsl];
        self.command(MavCmd::MAV_CMD_NAV_TAKEOFF, p).await
    }

    /// Counts messages `id` (`*_DATA::ID`) sent over `seconds` of the vehicle's clock (from the
    /// next ODOMETRY on), so a test task that reads late counts the same. Gives up after ten
    /// times as long on ours, counting what it has.
    pub async fn count(&mut self, id: u32, seconds: f64) -> usize {
        let give_up = Instant::now() + Duration::from_secs_f64(10.0 * seconds + 2.0);
        let Ok(start) = self
            .wait_for(Duration::from_secs(2), |m| match m {
                MavMessage::ODOMETRY(o) => Some(o.time_usec as f64 * 1e-6),
                _ => None,
            })
            .await
        else {
            return 0;
        };
        let mut n = 0;
        while Instant::now() < give_up {
            let Ok(r) = self
                .next(give_up.saturating_duration_since(Instant::now()))
                .await
            else {
                break;
            };
            if self.vehicle_time().is_some_and(|t| t >= start + seconds) {
                break;
            }
            if mavlink::Message::message_id(&r.message) == id {
                n += 1;
            }
        }
        n
    }

    /// Streams attitude setpoints at 50 Hz for `seconds`, with a test-side altitude loop holding
    /// `z_up` m; `attitude` gives NED (roll, pitch, yaw). Returns the last LOCAL_POSITION_NED.
    pub async fn fly_attitude(
        &mut self,
        seconds: f64,
        z_up: f64,
        attitude: (f64, f64, f64),
    ) -> Result<LOCAL_POSITION_NED_DATA> {
        let a = Airframe::table1();
        let hover = (a.weight() / a.max_thrust()) as f32;
        let start = Instant::now();
        let mut last = self.local_position().await?;
        while start.elapsed().as_secs_f64() < seconds {
            let (roll, pitch, yaw) = attitude;
            let tilt = (roll.cos() * pitch.cos()) as f32;
            let err = z_up as f32 + last.z; // NED z
            let thrust = ((hover + 0.08 * err + 0.06 * last.vz) / tilt).clamp(0.0, 1.0);
            self.send(&attitude_target(roll, pitch, yaw, thrust));
            let deadline = Instant::now() + Duration::from_millis(20);
            while Instant::now() < deadline {
                if let Ok(Ok(p)) = timeout(deadline - Instant::now(), self.local_position()).await {
                    last = p;
                }
            }
        }
        Ok(last)
    }

    /// Arms, enters OFFBOARD on one attitude setpoint and climbs to 2 m on attitude setpoints.
    pub async fn take_off_on_attitude(&mut self) -> Result<()> {
        self.arm().await?;
        self.send(&attitude_target(0.0, 0.0, 0.0, 0.4));
        let r = self.set_mode(FlightMode::Offboard).await?;
        if r != MavResult::MAV_RESULT_ACCEPTED {
            bail!("OFFBOARD: {r:?}");
        }
        self.fly_attitude(5.0, 2.0, (0.0, 0.0, 0.0)).await?;
        Ok(())
    }
}

impl std::fmt::Debug for Gcs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Gcs({} -> {})", self.link.local_addr(), self.to)
    }
}
