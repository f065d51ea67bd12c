//! The command protocol: COMMAND_LONG resent until its COMMAND_ACK, the vehicle's reasons for a
//! refusal, mode changes through `protocol::mode`, message intervals.

use super::*;

/// A command's patience, in tries of [`COMMAND_TIMEOUT`]: COMMAND_LONG is resent with
/// `confirmation` counting up (as the command protocol says) each time the request timer runs
/// out, until its ACK or `COMMAND_ATTEMPTS * COMMAND_TIMEOUT`.
pub const COMMAND_ATTEMPTS: u8 = 5;

/// A command's patience is this times [`COMMAND_ATTEMPTS`] (5 s); each try waits as long as the
/// request timer says (`protocol::link::resend::REQUESTS`: 0.5 s at most).
pub const COMMAND_TIMEOUT: Duration = Duration::from_millis(1000);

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

/// How long arming is asked again while the vehicle answers TEMPORARILY_REJECTED.
pub const ARM_PATIENCE: Duration = Duration::from_secs(30);

/// How often it is asked again.
pub const ARM_RETRY: Duration = Duration::from_secs(1);

/// A command the vehicle did not accept, with its result and its STATUSTEXT reason if any.
fn refused(what: &str, result: MavResult, reason: Option<String>) -> ClientError {
    ClientError::Refused {
        what: what.into(),
        reason: format!(
            "{result:?}{}",
            reason.map(|r| format!(": {r}")).unwrap_or_default()
        ),
    }
}

impl Client {
    /// Sends COMMAND_LONG and waits for its ACK, for [`COMMAND_ATTEMPTS`] times
    /// [`COMMAND_TIMEOUT`], resent with `confirmation` counting up (the command protocol's
    /// retransmission) when the request timer runs out, the kept-alive setpoint streaming
    /// meanwhile. Returns the result and the vehicle's most
    /// recent STATUSTEXT since sending (its reason, when it refuses).
    pub async fn command(
        &mut self,
        command: MavCmd,
        p: [f32; 7],
    ) -> Result<(MavResult, Option<String>), ClientError> {
        self.command_with(command, p, COMMAND_ATTEMPTS, COMMAND_TIMEOUT)
            .await
    }

    /// [`Self::command`] with its own patience: `attempts` times `each`.
    pub async fn command_with(
        &mut self,
        command: MavCmd,
        p: [f32; 7],
        attempts: u8,
        each: Duration,
    ) -> Result<(MavResult, Option<String>), ClientError> {
        let sent_at = Instant::now();
        let (system, component) = (self.system_id, self.component_id);
        let answer = self
            .request(
                each * u32::from(attempts),
                |confirmation| {
                    protocol::peer::command_long((system, component), command, p, confirmation)
                },
                |m| match m {
                    MavMessage::COMMAND_ACK(a)
                        if a.command == command
                            && a.result != MavResult::MAV_RESULT_IN_PROGRESS =>
                    {
                        Some(a.result)
                    }
                    _ => None,
                },
            )
            .await?;
        if let Some(result) = answer {
            // Give a refusal's STATUSTEXT a moment to arrive.
            if result != MavResult::MAV_RESULT_ACCEPTED {
                self.pump(Duration::from_millis(50)).await?;
            }
            let reason = self
                .telemetry
                .texts
                .iter()
                .rev()
                .find(|(t, _)| *t >= sent_at)
                .map(|(_, s)| s.clone());
            return Ok((result, reason));
        }
        Err(ClientError::NoAnswer {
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
    ) -> Result<(), ClientError> {
        let (result, reason) = self.command(command, p).await?;
        if result == MavResult::MAV_RESULT_ACCEPTED {
            return Ok(());
        }
        Err(refused(what, result, reason))
    }

    /// Arms, failing unless the vehicle accepts. TEMPORARILY_REJECTED (what PX4 answers while
    /// its preflight checks still fail, such as an estimator that has not converged a few
    /// seconds after start) is asked again every [`ARM_RETRY`] for up to [`ARM_PATIENCE`], as
    /// a MAVSDK script waits for the vehicle's health first; any other refusal is final.
    pub async fn arm(&mut self) -> Result<(), ClientError> {
        let (command, params) = arm_disarm(true);
        let deadline = Instant::now() + ARM_PATIENCE;
        loop {
            let (result, reason) = self.command(command, params).await?;
            match result {
                MavResult::MAV_RESULT_ACCEPTED => return Ok(()),
                MavResult::MAV_RESULT_TEMPORARILY_REJECTED
                    if Instant::now() + ARM_RETRY < deadline =>
                {
                    let why = reason.map(|r| format!(": {r}")).unwrap_or_default();
                    tracing::info!("the vehicle is not ready to arm yet{why}; asking again");
                    let next = Instant::now() + ARM_RETRY;
                    while Instant::now() < next {
                        self.pump(next - Instant::now()).await?;
                    }
                }
                _ => return Err(refused("arming", result, reason)),
            }
        }
    }

    /// Switches to `mode` (DO_SET_MODE in PX4's encoding), failing unless the vehicle accepts.
    pub async fn set_mode(&mut self, mode: FlightMode) -> Result<(), ClientError> {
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
    pub async fn request_interval(
        &mut self,
        id: u32,
        interval: Duration,
    ) -> Result<(), ClientError> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    pub(super) fn mode_parameters_are_px4_encoded() {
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
