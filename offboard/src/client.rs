//! The MAVLink client side of a flight: handshake, parameters, commands with their ACKs and the
//! vehicle's reasons, telemetry intake. Works against any vehicle the [`Connection`] reaches.

use crate::FlyError;
use mavlink::dialects::common::*;
use protocol::connection::{Address, Connection};
use protocol::link::Received;
use protocol::mode::FlightMode;
use protocol::sim_params;
use protocol::units::rpm_to_rad_s;
use protocol::{Airframe, VehicleState};
use std::collections::VecDeque;
use std::time::Duration;
use tokio::time::{timeout, Instant};

/// Our MAVLink identity: an onboard computer.
pub const OFFBOARD_SYSTEM_ID: u8 = 255;
/// MAV_COMP_ID_ONBOARD_COMPUTER.
pub const OFFBOARD_COMPONENT_ID: u8 = 191;

/// A connected vehicle.
pub struct Client {
    conn: Connection,
    /// The vehicle's system id.
    pub system_id: u8,
    /// The vehicle's autopilot component id.
    pub component_id: u8,
    /// Last valid ODOMETRY, converted.
    pub state: Option<VehicleState>,
    /// When it arrived.
    pub state_at: Option<Instant>,
    /// Last HEARTBEAT.
    pub heartbeat: Option<HEARTBEAT_DATA>,
    /// When it arrived.
    pub heartbeat_at: Option<Instant>,
    /// Rotor speeds from the last ESC_STATUS, rad/s.
    pub rotor_speeds: Option<nalgebra::Vector4<f64>>,
    /// Telemetry that could not be used (non-finite, bad frames).
    pub invalid_telemetry: u64,
    texts: VecDeque<(Instant, String)>,
    inbox: VecDeque<MavMessage>,
    last_heartbeat_sent: Option<Instant>,
    /// A setpoint kept streaming every period while a command or parameter waits for its
    /// answer, so the vehicle's OFFBOARD stream stays live through the round trip.
    pub stream: Option<(MavMessage, Duration)>,
    stream_sent: Option<Instant>,
    /// Frames of the last datagram (reused: receiving allocates nothing).
    rx: Vec<Received>,
}

/// The value of parameter `name` if `m` is its PARAM_VALUE.
fn value_of(m: &MavMessage, name: &str) -> Option<f32> {
    match m {
        MavMessage::PARAM_VALUE(p)
            if p.param_id.to_str().unwrap_or("").trim_end_matches('\0') == name =>
        {
            Some(p.param_value)
        }
        _ => None,
    }
}

/// Command attempts (COMMAND_LONG resent with `confirmation` counting up, as the command protocol
/// says) and the wait for each ACK.
pub const COMMAND_ATTEMPTS: u8 = 5;
/// The wait for one COMMAND_ACK.
pub const COMMAND_TIMEOUT: Duration = Duration::from_millis(1000);
/// Parameter read / write attempts, and the wait for each PARAM_VALUE.
pub const PARAM_ATTEMPTS: usize = 5;
/// The wait for one PARAM_VALUE.
pub const PARAM_TIMEOUT: Duration = Duration::from_millis(700);

impl std::fmt::Debug for Client {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Client(system {})", self.system_id)
    }
}

impl Client {
    /// Opens `address`, recording every frame to `tlog` if given, signing with `signing_key` if
    /// given (then only signed frames are accepted), and waits up to `wait` for an autopilot's
    /// HEARTBEAT.
    pub async fn connect(
        address: &Address,
        wait: Duration,
        tlog: Option<protocol::tlog::Tlog>,
        signing_key: Option<&protocol::signing::SigningKey>,
    ) -> Result<Self, FlyError> {
        let mut conn = Connection::open(address, OFFBOARD_SYSTEM_ID, OFFBOARD_COMPONENT_ID).await?;
        if let Some(t) = tlog {
            conn.set_tlog(t);
        }
        if let Some(key) = signing_key {
            conn.set_signing(protocol::signing::Signing::new(key, 1));
        }
        let mut c = Self {
            conn,
            system_id: 0,
            component_id: 0,
            state: None,
            state_at: None,
            heartbeat: None,
            heartbeat_at: None,
            rotor_speeds: None,
            invalid_telemetry: 0,
            texts: VecDeque::new(),
            inbox: VecDeque::new(),
            last_heartbeat_sent: None,
            stream: None,
            stream_sent: None,
            rx: Vec::new(),
        };
        let deadline = Instant::now() + wait;
        loop {
            // Say hello too, so a vehicle we send to learns our address (udpout).
            c.keepalive().await?;
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(FlyError::NoHeartbeat {
                    address: address.to_string(),
                    seconds: wait.as_secs_f64(),
                });
            }
            match timeout(left.min(Duration::from_millis(500)), c.conn.recv()).await {
                Ok(Ok(frames)) => {
                    for r in frames {
                        if let MavMessage::HEARTBEAT(h) = &r.message {
                            if h.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID
                                && c.system_id == 0
                            {
                                c.system_id = r.sender().0;
                                c.component_id = r.header.component_id;
                                tracing::info!(
                                    "vehicle: system {} component {} ({:?}) at {}",
                                    c.system_id,
                                    c.component_id,
                                    h.autopilot,
                                    r.from
                                );
                            }
                        }
                        c.absorb(r);
                    }
                    if c.system_id != 0 {
                        return Ok(c);
                    }
                }
                Ok(Err(e)) => return Err(e.into()),
                Err(_) => {}
            }
        }
    }

    /// Sends our HEARTBEAT at 1 Hz (call often).
    pub async fn keepalive(&mut self) -> Result<(), FlyError> {
        if self
            .last_heartbeat_sent
            .is_some_and(|t| t.elapsed() < Duration::from_secs(1))
        {
            return Ok(());
        }
        self.last_heartbeat_sent = Some(Instant::now());
        self.send(&protocol::peer::heartbeat(
            MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        ))
        .await
    }

    /// Sends a message.
    pub async fn send(&mut self, m: &MavMessage) -> Result<(), FlyError> {
        Ok(self.conn.send(m).await?)
    }

    fn absorb(&mut self, r: Received) {
        let from_vehicle = self.system_id == 0 || r.sender().0 == self.system_id;
        if !from_vehicle {
            return;
        }
        match &r.message {
            MavMessage::ODOMETRY(o) => match VehicleState::from_odometry(o) {
                Ok(s) => {
                    self.state = Some(s);
                    self.state_at = Some(Instant::now());
                }
                Err(e) => {
                    self.invalid_telemetry += 1;
                    tracing::warn!("unusable ODOMETRY: {e}");
                }
            },
            MavMessage::ESC_STATUS(e) if e.index == 0 => {
                self.rotor_speeds = Some(nalgebra::Vector4::from(e.rpm.map(rpm_to_rad_s)));
            }
            MavMessage::HEARTBEAT(h)
                if r.header.component_id == self.component_id || self.component_id == 0 =>
            {
                self.heartbeat = Some(h.clone());
                self.heartbeat_at = Some(Instant::now());
            }
            MavMessage::STATUSTEXT(t) => {
                let text = t
                    .text
                    .to_str()
                    .unwrap_or("")
                    .trim_end_matches('\0')
                    .to_string();
                tracing::info!("vehicle says: {text}");
                self.texts.push_back((Instant::now(), text));
                while self.texts.len() > 32 {
                    self.texts.pop_front();
                }
            }
            MavMessage::COMMAND_ACK(_) | MavMessage::PARAM_VALUE(_) => {
                self.inbox.push_back(r.message);
                while self.inbox.len() > 256 {
                    self.inbox.pop_front();
                }
            }
            _ => {}
        }
    }

    /// Receives whatever arrives within `wait` (at least one batch if any comes).
    pub async fn pump(&mut self, wait: Duration) -> Result<(), FlyError> {
        match timeout(wait, self.recv_batch()).await {
            Ok(r) => r,
            Err(_) => Ok(()),
        }
    }

    /// Takes in a datagram if one comes within `spin`, polling awake (lockstep answers); true
    /// if one came.
    pub fn spin_pump(&mut self, spin: Duration) -> bool {
        let mut frames = std::mem::take(&mut self.rx);
        let got = self.conn.spin_recv_into(&mut frames, spin);
        for r in frames.drain(..) {
            self.absorb(r);
        }
        self.rx = frames;
        got
    }

    /// Receives one batch (no timeout: use in `select!`).
    pub async fn recv_batch(&mut self) -> Result<(), FlyError> {
        // The buffer stays in place across the await: a cancelled receive (the real-time
        // loop's select, a timeout) keeps it, so nothing is allocated again.
        let got = self.conn.recv_into(&mut self.rx).await;
        let mut frames = std::mem::take(&mut self.rx);
        for r in frames.drain(..) {
            self.absorb(r);
        }
        self.rx = frames;
        Ok(got?)
    }

    /// Sends the kept-alive setpoint (and our HEARTBEAT) if one is due.
    async fn keep_streaming(&mut self) -> Result<(), FlyError> {
        self.keepalive().await?;
        let Some((m, period)) = self.stream.clone() else {
            return Ok(());
        };
        if self.stream_sent.is_none_or(|t| t.elapsed() >= period) {
            self.stream_sent = Some(Instant::now());
            self.send(&m).await?;
        }
        Ok(())
    }

    /// Waits up to `wait` for a queued message `f` maps to `Some`, streaming the kept-alive
    /// setpoint meanwhile.
    async fn wait_inbox<T>(
        &mut self,
        wait: Duration,
        mut f: impl FnMut(&MavMessage) -> Option<T>,
    ) -> Option<T> {
        let deadline = Instant::now() + wait;
        loop {
            if let Some(i) = self.inbox.iter().position(|m| f(m).is_some()) {
                let m = self.inbox.remove(i)?;
                return f(&m);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return None;
            }
            if self.keep_streaming().await.is_err() {
                return None;
            }
            let slice = self.stream.as_ref().map_or(left, |(_, p)| left.min(*p));
            if self.pump(slice).await.is_err() {
                return None;
            }
        }
    }

    /// Sends COMMAND_LONG and waits for its ACK: [`COMMAND_ATTEMPTS`] tries of
    /// [`COMMAND_TIMEOUT`], `confirmation` counting up (the command protocol's retransmission),
    /// the kept-alive setpoint streaming meanwhile. Returns the result and the vehicle's most
    /// recent STATUSTEXT since sending (its reason, when it refuses).
    pub async fn command(
        &mut self,
        command: MavCmd,
        p: [f32; 7],
    ) -> Result<(MavResult, Option<String>), FlyError> {
        self.command_with(command, p, COMMAND_ATTEMPTS, COMMAND_TIMEOUT)
            .await
    }

    /// [`Self::command`] with its own number of attempts and wait for each.
    pub async fn command_with(
        &mut self,
        command: MavCmd,
        p: [f32; 7],
        attempts: u8,
        each: Duration,
    ) -> Result<(MavResult, Option<String>), FlyError> {
        let sent_at = Instant::now();
        for confirmation in 0..attempts {
            let msg = protocol::peer::command_long(
                (self.system_id, self.component_id),
                command,
                p,
                confirmation,
            );
            self.send(&msg).await?;
            if let Some(result) = self
                .wait_inbox(each, |m| match m {
                    MavMessage::COMMAND_ACK(a)
                        if a.command == command
                            && a.result != MavResult::MAV_RESULT_IN_PROGRESS =>
                    {
                        Some(a.result)
                    }
                    _ => None,
                })
                .await
            {
                // Give a refusal's STATUSTEXT a moment to arrive.
                if result != MavResult::MAV_RESULT_ACCEPTED {
                    self.pump(Duration::from_millis(50)).await?;
                }
                let reason = self
                    .texts
                    .iter()
                    .rev()
                    .find(|(t, _)| *t >= sent_at)
                    .map(|(_, s)| s.clone());
                return Ok((result, reason));
            }
        }
        Err(FlyError::NoAnswer {
            what: format!("{command:?}"),
            seconds: attempts as f64 * each.as_secs_f64(),
        })
    }

    /// Sends a command and fails unless it is ACCEPTED, with the vehicle's words.
    pub async fn require(
        &mut self,
        what: &str,
        command: MavCmd,
        p: [f32; 7],
    ) -> Result<(), FlyError> {
        let (result, reason) = self.command(command, p).await?;
        if result == MavResult::MAV_RESULT_ACCEPTED {
            return Ok(());
        }
        Err(FlyError::Refused {
            what: what.into(),
            reason: format!(
                "{result:?}{}",
                reason.map(|r| format!(": {r}")).unwrap_or_default()
            ),
        })
    }

    /// Reads one parameter by name ([`PARAM_ATTEMPTS`] tries of [`PARAM_TIMEOUT`]).
    pub async fn read_param(&mut self, name: &str) -> Result<f32, FlyError> {
        for _ in 0..PARAM_ATTEMPTS {
            self.send(&MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
                param_index: -1,
                target_system: self.system_id,
                target_component: self.component_id,
                param_id: name.into(),
            }))
            .await?;
            let got = self.wait_inbox(PARAM_TIMEOUT, |m| value_of(m, name)).await;
            if let Some(v) = got {
                return Ok(v);
            }
        }
        Err(FlyError::NoAirframe {
            param: name.to_string(),
        })
    }

    /// Writes a parameter (PARAM_SET, REAL32) and waits for the vehicle's PARAM_VALUE echo, as
    /// the parameter protocol says ([`PARAM_ATTEMPTS`] tries). Refused if the echo never comes (no such
    /// parameter) or carries another value (out of the vehicle's range).
    pub async fn write_param(&mut self, name: &str, value: f32) -> Result<(), FlyError> {
        for _ in 0..PARAM_ATTEMPTS {
            self.send(&MavMessage::PARAM_SET(PARAM_SET_DATA {
                param_value: value,
                target_system: self.system_id,
                target_component: self.component_id,
                param_id: name.into(),
                param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
            }))
            .await?;
            let echo = self.wait_inbox(PARAM_TIMEOUT, |m| value_of(m, name)).await;
            match echo {
                Some(v) if v == value => return Ok(()),
                Some(v) => {
                    return Err(FlyError::Refused {
                        what: format!("PARAM_SET {name} = {value}"),
                        reason: format!("the vehicle kept {v}"),
                    })
                }
                None => {}
            }
        }
        Err(FlyError::Refused {
            what: format!("PARAM_SET {name} = {value}"),
            reason: "no PARAM_VALUE answer (the vehicle may not have this parameter)".into(),
        })
    }

    /// The airframe as the vehicle publishes it (vehicle-sim's SIM_* parameters).
    pub async fn read_airframe(&mut self) -> Result<Airframe, FlyError> {
        let mut a = Airframe::table1();
        a.name = "from-vehicle".into();
        for p in sim_params::with_role(sim_params::Role::Model) {
            let value = self.read_param(p.name).await?;
            (p.set)(&mut a, value as f64);
        }
        a.validate().map_err(FlyError::BadAirframe)?;
        Ok(a)
    }

    /// Closes the `.tlog`, if recording (flushed), returning its record count.
    pub fn close_tlog(&mut self) -> Result<Option<u64>, FlyError> {
        Ok(self.conn.close_tlog()?)
    }

    /// Armed, per the last HEARTBEAT.
    pub fn armed(&self) -> bool {
        self.heartbeat.as_ref().is_some_and(|h| {
            h.base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
        })
    }

    /// PX4 `custom_mode` of the last HEARTBEAT.
    pub fn custom_mode(&self) -> u32 {
        self.heartbeat.as_ref().map_or(0, |h| h.custom_mode)
    }

    /// The flight mode of the last HEARTBEAT, if it is one `protocol::mode` names.
    pub fn mode(&self) -> Option<FlightMode> {
        self.heartbeat
            .as_ref()
            .and_then(|h| FlightMode::from_custom_mode(h.custom_mode))
    }

    /// Arms, failing unless the vehicle accepts.
    pub async fn arm(&mut self) -> Result<(), FlyError> {
        let (command, params) = arm_disarm(true);
        self.require("arming", command, params).await
    }

    /// Switches to `mode` (DO_SET_MODE in PX4's encoding), failing unless the vehicle accepts.
    pub async fn set_mode(&mut self, mode: FlightMode) -> Result<(), FlyError> {
        let what = format!("switching to {mode}");
        self.require(&what, MavCmd::MAV_CMD_DO_SET_MODE, set_mode_params(mode))
            .await
    }

    /// Asks for `mode` and does not insist (a failsafe hand-over: the answer changes nothing).
    pub async fn request_mode(&mut self, mode: FlightMode) {
        // A hand-over: the setpoint stream stops here, and a vehicle that is gone must not hold
        // up the exit (three tries of 300 ms).
        self.stream = None;
        let params = set_mode_params(mode);
        let each = Duration::from_millis(300);
        if let Err(e) = self
            .command_with(MavCmd::MAV_CMD_DO_SET_MODE, params, 3, each)
            .await
        {
            tracing::warn!("asking for {mode}: {e}");
        }
    }

    /// Asks for message `id` (`*_DATA::ID`) every `interval` (best effort: a vehicle may refuse).
    pub async fn request_interval(&mut self, id: u32, interval: Duration) -> Result<(), FlyError> {
        let (r, _) = self
            .command(
                MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                [
                    id as f32,
                    interval.as_micros() as f32,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                ],
            )
            .await?;
        if r != MavResult::MAV_RESULT_ACCEPTED {
            tracing::warn!("interval request for message {id}: {r:?}");
        }
        Ok(())
    }
}

/// DO_SET_MODE's parameters for a PX4 mode: CUSTOM_MODE_ENABLED, main mode, sub mode.
pub fn set_mode_params(mode: FlightMode) -> [f32; 7] {
    let (main, sub) = mode.px4();
    let custom = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as f32;
    [custom, main as f32, sub as f32, 0.0, 0.0, 0.0, 0.0]
}

/// COMPONENT_ARM_DISARM and its parameters.
pub fn arm_disarm(arm: bool) -> (MavCmd, [f32; 7]) {
    let p1 = if arm { 1.0 } else { 0.0 };
    (
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [p1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mode_parameters_are_px4_encoded() {
        assert_eq!(
            set_mode_params(FlightMode::Offboard),
            [1.0, 6.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        );
        assert_eq!(
            set_mode_params(FlightMode::Loiter),
            [1.0, 4.0, 3.0, 0.0, 0.0, 0.0, 0.0]
        );
        assert_eq!(arm_disarm(true).1[0], 1.0);
    }
}
