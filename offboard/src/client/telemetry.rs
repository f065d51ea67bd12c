//! Telemetry intake: what the vehicle sends (HEARTBEAT, ODOMETRY, ESC_STATUS, STATUSTEXT) kept
//! as its latest state, the inbox a request waits on, and the setpoint kept streaming meanwhile.

use super::*;

/// STATUSTEXTs kept at most (the oldest go first).
pub const MAX_TEXTS: usize = 32;
/// COMMAND_ACKs and PARAM_VALUEs waiting for a request at most (the oldest go first).
pub const MAX_INBOX: usize = 256;

/// What the vehicle reported, kept as its latest state: no socket, no clock but the arrival
/// stamps (so it is fuzzed on its own, `fuzz/fuzz_targets/client_bookkeeping.rs`).
#[derive(Debug, Default, Clone)]
pub struct Telemetry {
    /// Last valid ODOMETRY, converted.
    pub state: Option<VehicleState>,
    /// When it arrived.
    pub state_at: Option<Instant>,
    /// Last HEARTBEAT of the autopilot.
    pub heartbeat: Option<HEARTBEAT_DATA>,
    /// When it arrived.
    pub heartbeat_at: Option<Instant>,
    /// Rotor speeds from the last ESC_STATUS, rad/s.
    pub rotor_speeds: Option<nalgebra::Vector4<f64>>,
    /// Telemetry that could not be used (non-finite, bad frames).
    pub invalid_telemetry: u64,
    /// The vehicle's STATUSTEXTs (at most [`MAX_TEXTS`]), with their arrival.
    pub texts: VecDeque<(Instant, String)>,
    /// Answers waiting for a request (at most [`MAX_INBOX`]).
    pub inbox: VecDeque<MavMessage>,
}

impl Telemetry {
    /// Takes in one frame; only the vehicle's (`vehicle`: its system and autopilot component,
    /// 0 while unknown) count.
    pub fn absorb(&mut self, vehicle: (u8, u8), r: Received) {
        let from_vehicle = vehicle.0 == 0 || r.sender().0 == vehicle.0;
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
            MavMessage::HEARTBEAT(h) if r.header.component_id == vehicle.1 || vehicle.1 == 0 => {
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
                while self.texts.len() > MAX_TEXTS {
                    self.texts.pop_front();
                }
            }
            MavMessage::COMMAND_ACK(_) | MavMessage::PARAM_VALUE(_) => {
                self.inbox.push_back(r.message);
                while self.inbox.len() > MAX_INBOX {
                    self.inbox.pop_front();
                }
            }
            _ => {}
        }
    }
}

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
