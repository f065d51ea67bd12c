//! What a flight records of its scored segment, one sample a control period, and the report
//! scored from it: the figures of the paper's Section 5 and the control-period jitter.

use super::{FlightReport, SetpointKind};
use crate::controller::{Divergence, Output};
use crate::report::{Figures, Sample};
use crate::trajectory::{Reference, Trajectory};
use nalgebra::Vector4;
use protocol::model::Mixer;
use protocol::{Airframe, VehicleState};

/// The samples of the scored segment.
pub struct Recorder {
    /// One a control period, reserved up front (no reallocation in flight).
    samples: Vec<Sample>,
    /// The vehicle's mixer: the torques its own loop made, from its rotor speeds.
    mixer: Mixer,
    /// Rotor-speed flights record the law's torques; attitude flights the vehicle's.
    kind: SetpointKind,
}

impl Recorder {
    /// A recorder of `capacity` samples for a vehicle of `airframe` flown with `kind`.
    pub fn new(airframe: &Airframe, kind: SetpointKind, capacity: usize) -> Self {
        Self {
            samples: Vec::with_capacity(capacity),
            mixer: Mixer::new(airframe),
            kind,
        }
    }

    /// The sample at `t` s into the trajectory: the state, the reference and the output; on
    /// an attitude flight the torques and rotor speeds are the vehicle's own (`rotor_speeds`
    /// from its ESC telemetry), which its loop made.
    pub fn record(
        &mut self,
        t: f64,
        state: &VehicleState,
        r: &Reference,
        out: &Output,
        rotor_speeds: Option<Vector4<f64>>,
    ) {
        let mut sample = Sample::of(t, state, r, out);
        if let (SetpointKind::Attitude, Some(w)) = (self.kind, rotor_speeds) {
            sample.torque = self.mixer.forward(&w).torque;
            sample.rotor_speeds = w;
        }
        self.samples.push(sample);
    }

    /// The report of the segment named `name` at control period `h`: its figures up to
    /// `divergence` if it diverged, against `trajectory`, with the loop's `jitter_ms`
    /// (`landed`, `wall_s` and the link's counts are the session's to set at the end).
    pub fn score(
        &mut self,
        name: &str,
        h: f64,
        divergence: Option<(f64, Divergence)>,
        trajectory: &dyn Trajectory,
        jitter_ms: Option<(f64, f64)>,
    ) -> FlightReport {
        FlightReport {
            figures: Figures::compute(name, &self.samples, h, divergence.map(|d| d.0), trajectory),
            samples: std::mem::take(&mut self.samples),
            divergence,
            jitter_ms,
            wall_s: 0.0,
            landed: false,
            signing_rejected: None,
            resends: 0,
            duplicates: 0,
        }
    }
}
