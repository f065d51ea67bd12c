//! Helpers for the integration tests: an in-process vehicle on a loopback port chosen by the
//! OS, and a minimal ground station over a real UDP socket. Every wait has a timeout.

use anyhow::{anyhow, bail, Result};
use mavlink::dialects::common::*;
use protocol::link::{Link, LinkConfig, Received};
use std::collections::VecDeque;
use std::net::SocketAddr;
use std::time::Duration;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;
use tokio::time::{timeout, Instant};
use vehicle_sim::{Config, Server, Summary};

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
}

impl Gcs {
    /// Binds a loopback port and says hello, so the vehicle adds us as a peer.
    pub async fn connect(to: SocketAddr) -> Result<Self> {
        let link = Link::bind(LinkConfig {
            bind: "127.0.0.1:0".parse()?,
            remotes: vec![],
            system_id: 255,
            component_id: 190,
            max_peers: 4,
        })
        .await?;
        let mut g = Self {
            link,
            to,
            inbox: VecDeque::new(),
        };
        g.send(&gcs_heartbeat());
        Ok(g)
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
                return Ok(r);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            let frames = timeout(left, self.link.recv())
                .await
                .map_err(|_| anyhow!("nothing received within {wait:?}"))?;
            self.inbox.extend(frames);
        }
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
    pub async fn set_mode(&mut self, main: u8, sub: u8) -> Result<MavResult> {
        self.command(
            MavCmd::MAV_CMD_DO_SET_MODE,
            [1.0, main as f32, sub as f32, 0.0, 0.0, 0.0, 0.0],
        )
        .await
    }
}

impl std::fmt::Debug for Gcs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Gcs({} -> {})", self.link.local_addr(), self.to)
    }
}

/// A ground station's HEARTBEAT.
pub fn gcs_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// A COMMAND_LONG to component 1 of `target_system`.
pub fn command_long(target_system: u8, command: MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command,
        target_system,
        target_component: 1,
        confirmation: 0,
    })
}

/// SET_ATTITUDE_TARGET from NED Euler angles (rad) and normalised thrust, rates ignored.
pub fn attitude_target(roll: f64, pitch: f64, yaw: f64, thrust: f32) -> MavMessage {
    let q = nalgebra::UnitQuaternion::from_euler_angles(roll, pitch, yaw);
    MavMessage::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
        time_boot_ms: 0,
        q: protocol::frames::quat_to_wire(&q),
        body_roll_rate: 0.0,
        body_pitch_rate: 0.0,
        body_yaw_rate: 0.0,
        thrust,
        target_system: 1,
        target_component: 1,
        type_mask: AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
            | AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
            | AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE,
    })
}

/// HIL_ACTUATOR_CONTROLS with the same normalised speed on the four rotors.
pub fn rotor_controls(u: f32) -> MavMessage {
    let mut controls = [0.0f32; 16];
    controls[..4].fill(u);
    MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
        time_usec: 0,
        flags: HilActuatorControlsFlags::empty(),
        controls,
        mode: MavModeFlag::empty(),
    })
}
