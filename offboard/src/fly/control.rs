//! The control loop of a flight: the paper's controller on each state the vehicle reports, the
//! control delay, the setpoint built and validated for the vehicle, and the clock that paces
//! it all (lockstep or real time). No socket of its own: the session hands it the client.

use super::setpoints::{self, Target};
use super::stepper::Stepper;
use super::{FlyConfig, SetpointKind};
use crate::controller::{Controller, Output};
use crate::trajectory::Reference;
use crate::FlyError;
use mavlink::dialects::common::MavMessage;
use protocol::{Airframe, VehicleState};
use std::collections::VecDeque;

/// The controller, the setpoint pipeline and the stepper of one flight.
pub struct ControlLoop {
    /// The paper's laws (Fig. 2) on the controller's model.
    controller: Controller,
    /// Outputs waiting out the control delay (the oldest is sent).
    pipeline: VecDeque<Output>,
    /// Control periods between a state and the setpoint computed from it.
    delay: usize,
    /// How setpoints reach the vehicle: rotor speeds or attitude and thrust.
    kind: SetpointKind,
    /// Lockstep setpoints carry the step's stamp.
    lockstep: bool,
    /// Paces the loop: lockstep (send, then the state one period later) or a real-time timer.
    pub stepper: Stepper,
    /// The last setpoint sent (streamed again while the vehicle lands).
    pub last_setpoint: MavMessage,
    /// The vehicle's time when OFFBOARD began, s: the setpoints' `time_boot_ms` count from it.
    pub phase_start: f64,
}

impl ControlLoop {
    /// The loop of `config` on the controller's `model`, for a vehicle at `target` whose time
    /// runs `speed` times the wall clock.
    pub fn new(
        config: &FlyConfig,
        model: &Airframe,
        target: Target,
        speed: f64,
    ) -> Result<Self, FlyError> {
        let stepper = Stepper::new(
            config.lockstep,
            config.controller.h,
            config.telemetry_timeout,
            speed,
        )
        .with_spin(config.lockstep_spin);
        Ok(Self {
            controller: Controller::new(config.controller, model)?,
            pipeline: VecDeque::with_capacity(config.control_delay + 1),
            delay: config.control_delay,
            kind: config.setpoint,
            lockstep: config.lockstep,
            stepper,
            last_setpoint: setpoints::idle(config.setpoint, target, 0.0, config.lockstep),
            phase_start: 0.0,
        })
    }

    /// The controller's output for `state` and the reference `r`; `None` when it refuses the
    /// state (non-finite).
    pub fn output(&mut self, state: &VehicleState, r: &Reference) -> Option<Output> {
        self.controller.update(state, r).ok()
    }

    /// `out` into the control delay, and the setpoint to send now: the output of `delay`
    /// periods ago (the first output until there is one that old), encoded for `airframe` and
    /// `target` at the vehicle's time `now`, validated.
    pub fn setpoint(
        &mut self,
        out: Output,
        airframe: &Airframe,
        target: Target,
        now: f64,
    ) -> Result<MavMessage, FlyError> {
        self.pipeline.push_back(out);
        if self.pipeline.len() > self.delay + 1 {
            self.pipeline.pop_front();
        }
        let out = *self.pipeline.front().expect("one output was just queued");
        let t = now - self.phase_start;
        Ok(setpoints::encode(
            self.kind,
            &out,
            airframe,
            target,
            t,
            self.lockstep,
        )?)
    }
}
