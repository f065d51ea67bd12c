//! The MAVLink client side of a flight: handshake, parameters, commands with their ACKs and the
//! vehicle's reasons, telemetry intake. Works against any vehicle the [`Connection`] reaches.
//!
//! | file | concern |
//! |---|---|
//! | `mod.rs` | the connection: handshake (the first autopilot HEARTBEAT), our own HEARTBEAT, sending; [`ClientError`] |
//! | `telemetry.rs` | what the vehicle reports, kept as its latest state; waiting for an answer |
//! | `commands.rs` | the command protocol (retries, ACKs, reasons), modes, message intervals |
//! | `params.rs` | the parameter protocol, and the airframe a vehicle publishes |

mod commands;
mod params;
mod telemetry;

pub use commands::{arm_disarm, set_mode_params, COMMAND_ATTEMPTS, COMMAND_TIMEOUT};
pub use params::{PARAM_ATTEMPTS, PARAM_TIMEOUT};
pub use telemetry::{Telemetry, MAX_INBOX, MAX_TEXTS};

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

/// What the MAVLink client protocols can fail with; a flight wraps it in
/// [`crate::FlyError::Client`], with the same words and exit code.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// No autopilot HEARTBEAT arrived.
    #[error("no HEARTBEAT from an autopilot at {address} within {seconds:.0} s (is the vehicle running, and is this the right address?)")]
    NoHeartbeat {
        /// The address tried.
        address: String,
        /// How long we waited.
        seconds: f64,
    },
    /// The vehicle refused (or never acknowledged) a request.
    #[error("{what} refused by the vehicle: {reason}")]
    Refused {
        /// What we asked.
        what: String,
        /// Its answer.
        reason: String,
    },
    /// A command got no COMMAND_ACK after every retry: the link or the vehicle is gone.
    #[error("no COMMAND_ACK for {what} within {seconds:.0} s of retries (link lost?)")]
    NoAnswer {
        /// The command.
        what: String,
        /// How long we tried.
        seconds: f64,
    },
    /// The vehicle does not publish an airframe parameter.
    #[error("the vehicle did not answer PARAM_REQUEST_READ {param}; give --airframe FILE")]
    NoAirframe {
        /// The parameter asked for.
        param: String,
    },
    /// The vehicle places its rotors one by one (SIM_LAYOUT 2), and its parameters do not carry
    /// the positions.
    #[error(
        "the vehicle's rotors are placed one by one (SIM_LAYOUT 2), which its parameters do not \
         carry; give --airframe FILE (the file the vehicle flies)"
    )]
    PlacedRotors,
    /// The vehicle's airframe parameters are unusable.
    #[error("the vehicle's airframe parameters")]
    BadAirframe(#[source] protocol::Error),
    /// The link failed.
    #[error("link")]
    Link(#[from] protocol::Error),
}

impl ClientError {
    /// The documented exit code: 2 no heartbeat, 3 refused (or the airframe unavailable), 4 the
    /// link lost (a command never answered, a socket error).
    pub fn exit_code(&self) -> u8 {
        match self {
            ClientError::NoHeartbeat { .. } => 2,
            ClientError::Refused { .. }
            | ClientError::NoAirframe { .. }
            | ClientError::PlacedRotors
            | ClientError::BadAirframe(_) => 3,
            ClientError::NoAnswer { .. } | ClientError::Link(_) => 4,
        }
    }
}

/// A connected vehicle.
pub struct Client {
    conn: Connection,
    /// The vehicle's system id.
    pub system_id: u8,
    /// The vehicle's autopilot component id.
    pub component_id: u8,
    /// What the vehicle reported (socket-free bookkeeping).
    pub telemetry: Telemetry,
    last_heartbeat_sent: Option<Instant>,
    /// A setpoint kept streaming every period while a command or parameter waits for its
    /// answer, so the vehicle's OFFBOARD stream stays live through the round trip.
    pub stream: Option<(MavMessage, Duration)>,
    stream_sent: Option<Instant>,
    /// Frames of the last datagram (reused: receiving allocates nothing).
    rx: Vec<Received>,
    /// Signing rejections logged so far (at most a line a second).
    signing_reported: protocol::signing::RejectReports,
    /// When a command or parameter request goes again, adapted to how fast the vehicle answers
    /// them (`protocol::link::resend`).
    requests: protocol::link::resend::ResendTimer,
}

impl std::fmt::Debug for Client {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Client(system {})", self.system_id)
    }
}

/// While connecting, our HEARTBEAT goes this often until an autopilot's comes.
const HELLO_EVERY: Duration = Duration::from_millis(100);

impl Client {
    /// Opens `address`, recording every frame to `tlog` if given, signing with `signing_key` if
    /// given (then only signed frames are accepted), and waits up to `wait` for an autopilot's
    /// HEARTBEAT.
    pub async fn connect(
        address: &Address,
        wait: Duration,
        tlog: Option<protocol::tlog::Tlog>,
        signing_key: Option<&protocol::signing::SigningKey>,
    ) -> Result<Self, ClientError> {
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
            telemetry: Telemetry::default(),
            last_heartbeat_sent: None,
            stream: None,
            stream_sent: None,
            rx: Vec::new(),
            signing_reported: Default::default(),
            requests: protocol::link::resend::ResendTimer::new(protocol::link::resend::REQUESTS),
        };
        let deadline = Instant::now() + wait;
        let mut hello_at = Instant::now();
        loop {
            // Say hello too, so a vehicle we send to learns our address (udpout): every
            // HELLO_EVERY until it answers, since a lost hello would cost a second.
            if Instant::now() >= hello_at {
                c.last_heartbeat_sent = None;
                hello_at = Instant::now() + HELLO_EVERY;
            }
            c.keepalive().await?;
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(ClientError::NoHeartbeat {
                    address: address.to_string(),
                    seconds: wait.as_secs_f64(),
                });
            }
            match timeout(left.min(HELLO_EVERY), c.conn.recv()).await {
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
    pub async fn keepalive(&mut self) -> Result<(), ClientError> {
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
    pub async fn send(&mut self, m: &MavMessage) -> Result<(), ClientError> {
        Ok(self.conn.send(m).await?)
    }

    /// Closes the `.tlog`, if recording (flushed), returning its record count.
    pub fn close_tlog(&mut self) -> Result<Option<u64>, ClientError> {
        Ok(self.conn.close_tlog()?)
    }
}

/// Receiving: the socket pumped into the [`Telemetry`], waiting for an answer.
impl Client {
    pub(super) fn absorb(&mut self, r: Received) {
        self.telemetry
            .absorb((self.system_id, self.component_id), r);
    }

    /// Receives whatever arrives within `wait` (at least one batch if any comes).
    pub async fn pump(&mut self, wait: Duration) -> Result<(), ClientError> {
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
        if got {
            self.report_signing_rejects();
        }
        got
    }

    /// Frames signing rejected since the last report: one warning at most once a second.
    fn report_signing_rejects(&mut self) {
        let Some(stats) = self.conn.signing_stats() else {
            return;
        };
        if let Some(new) = self.signing_reported.due(stats, std::time::Instant::now()) {
            tracing::warn!(
                "signing: rejected {} unsigned and {} bad or replayed frames from the link",
                new.unsigned,
                new.bad
            );
        }
    }

    /// Signing rejections so far (`None` when signing is off).
    pub fn signing_stats(&self) -> Option<protocol::signing::SigningStats> {
        self.conn.signing_stats()
    }

    /// Receives one batch (no timeout: use in `select!`).
    pub async fn recv_batch(&mut self) -> Result<(), ClientError> {
        // The buffer stays in place across the await: a cancelled receive (the real-time
        // loop's select, a timeout) keeps it, so nothing is allocated again.
        let got = self.conn.recv_into(&mut self.rx).await;
        let mut frames = std::mem::take(&mut self.rx);
        for r in frames.drain(..) {
            self.absorb(r);
        }
        self.rx = frames;
        self.report_signing_rejects();
        Ok(got?)
    }

    /// Sends the kept-alive setpoint (and our HEARTBEAT) if one is due.
    pub(super) async fn keep_streaming(&mut self) -> Result<(), ClientError> {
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
    pub(super) async fn wait_inbox<T>(
        &mut self,
        wait: Duration,
        mut f: impl FnMut(&MavMessage) -> Option<T>,
    ) -> Option<T> {
        let deadline = Instant::now() + wait;
        loop {
            if let Some(i) = self.telemetry.inbox.iter().position(|m| f(m).is_some()) {
                let m = self.telemetry.inbox.remove(i)?;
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

    /// A request and its answer: `msg(k)` (the k-th try) sent until `pick` finds the answer
    /// in the inbox or `patience` has passed. Each try waits as long as the request timer says
    /// (the measured round trip of the tries answered at once, doubled on each loss in a row),
    /// so a lost request or answer costs a few round trips, not a fixed second.
    pub(super) async fn request<T>(
        &mut self,
        patience: Duration,
        mut msg: impl FnMut(u8) -> MavMessage,
        mut pick: impl FnMut(&MavMessage) -> Option<T>,
    ) -> Result<Option<T>, ClientError> {
        let deadline = Instant::now() + patience;
        for k in 0..=u8::MAX {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            self.send(&msg(k)).await?;
            let sent = Instant::now();
            match self
                .wait_inbox(self.requests.timeout().min(left), &mut pick)
                .await
            {
                Some(answer) => {
                    if k == 0 {
                        self.requests.sample(sent.elapsed());
                    } else {
                        self.requests.answered();
                    }
                    return Ok(Some(answer));
                }
                None => self.requests.expired(),
            }
        }
        Ok(None)
    }

    /// Armed, per the last HEARTBEAT.
    pub fn armed(&self) -> bool {
        self.telemetry.heartbeat.as_ref().is_some_and(|h| {
            h.base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
        })
    }

    /// PX4 `custom_mode` of the last HEARTBEAT.
    pub fn custom_mode(&self) -> u32 {
        self.telemetry
            .heartbeat
            .as_ref()
            .map_or(0, |h| h.custom_mode)
    }

    /// The flight mode of the last HEARTBEAT, if it is one `protocol::mode` names.
    pub fn mode(&self) -> Option<FlightMode> {
        self.telemetry
            .heartbeat
            .as_ref()
            .and_then(|h| FlightMode::from_custom_mode(h.custom_mode))
    }
}
