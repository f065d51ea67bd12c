//! One connection of PX4's `simulator_mavlink` to the simulator, without I/O and without a
//! clock: the simulator stays, PX4 is the flight stack.
//!
//! The exchange, as PX4's `SimulatorMavlink.cpp` runs it:
//! - PX4 connects, sends a HEARTBEAT and asks for HIL_STATE_QUATERNION (SET_MESSAGE_INTERVAL);
//! - the simulator sends HIL_SENSOR (every `1 / imu_hz` of simulated time, magnetometer and
//!   barometer fresh at their own rates), HIL_GPS at its rate and the truth at the interval
//!   asked; PX4's clock is HIL_SENSOR's `time_usec`;
//! - PX4 answers each HIL_SENSOR with HIL_ACTUATOR_CONTROLS once its lockstep components are
//!   done (flag bit 0: lockstep). Until the first one the simulator sends at its own pace (the
//!   caller's timer); after it, one step of physics per actuator message ([`Session::advance`]).
//!
//! A motor command `u` in `[0, 1]` (PX4's motor `i` is our rotor `i + 1`: PX4's quad X order)
//! commands the rotor speed `u w_max`, as Gazebo's motor model (`input_scaling`) and SIH take
//! it; the airframe's thrust curve and motor lag then act on that speed.

use super::sensors::{self, bits, SensorNoise};
use crate::params::Settings;
use crate::simulator::Simulator;
use crate::Home;
use mavlink::dialects::common::*;
use nalgebra::Vector4;

/// HIL_STATE_QUATERNION's message id (what PX4's SET_MESSAGE_INTERVAL names).
const HIL_STATE_QUATERNION_ID: f32 = 115.0;

/// Why a message from the flight stack was refused; nothing was changed by it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// A motor command that is not a number in `[0, 1]`.
    #[error("HIL_ACTUATOR_CONTROLS refused: controls[{index}] = {value} is not within [0, 1]")]
    Control {
        /// Which of the four.
        index: usize,
        /// What it was.
        value: f32,
    },
    /// A SET_MESSAGE_INTERVAL for the truth with an interval that is not a number.
    #[error("SET_MESSAGE_INTERVAL refused: interval {0} us")]
    Interval(f32),
}

/// What a received message asks of the caller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Received {
    /// Nothing (a HEARTBEAT, a request taken, a message of no concern here).
    Nothing,
    /// Motor commands taken.
    Actuators {
        /// In lockstep and an answer to the newest sensors: step now ([`Session::advance`]).
        step: bool,
    },
}

/// The simulated world flown by an external flight stack over one connection.
#[derive(Debug, Clone)]
pub struct Session {
    /// The simulator (plant, sensors' sources, battery, the simulator's own failures).
    pub sim: Simulator,
    settings: Settings,
    home: Home,
    noise: SensorNoise,
    /// Simulated time of the last HIL_SENSOR, us.
    time_us: u64,
    /// The motor commands held, normalised.
    controls: [f64; 4],
    /// PX4 runs lockstep: from its first answer with the flag (HIL_ACTUATOR_CONTROLS flag
    /// bit 0); before it, and without it, the caller's timer sets the pace.
    lockstep: bool,
    /// Actuator messages taken.
    actuator_messages: u64,
    /// PX4 is armed, as its last motor commands said (HIL_ACTUATOR_CONTROLS mode, MAV_MODE
    /// flag SAFETY_ARMED).
    armed: bool,
    next_mag_us: u64,
    next_baro_us: u64,
    next_gps_us: u64,
    /// HIL_STATE_QUATERNION: its interval (us) once asked, and when it is next due.
    truth: Option<(u64, u64)>,
}

/// `1e6 / hz` us, at least 1.
fn period_us(hz: f64) -> u64 {
    ((1e6 / hz).round() as u64).max(1)
}

impl Session {
    /// A fresh world: the plant on the ground at home, time 0, rotors still.
    pub fn new(settings: Settings, home: Home) -> Self {
        let seed = settings.simulation.seed;
        Self {
            sim: Simulator::new(&settings),
            settings,
            home,
            noise: SensorNoise::new(seed),
            time_us: 0,
            controls: [0.0; 4],
            lockstep: false,
            actuator_messages: 0,
            armed: false,
            next_mag_us: 0,
            next_baro_us: 0,
            next_gps_us: 0,
            truth: None,
        }
    }

    /// The step of simulated time between two HIL_SENSORs (the IMU's period), us.
    pub fn step_us(&self) -> u64 {
        period_us(self.settings.airframe.px4_sensors.imu_hz)
    }

    /// Simulated time of the last HIL_SENSOR sent, us.
    pub fn time_us(&self) -> u64 {
        self.time_us
    }

    /// The motor commands held, normalised `[0, 1]`.
    pub fn controls(&self) -> [f64; 4] {
        self.controls
    }

    /// Whether PX4 sets the pace (lockstep); if not, the caller advances on its own timer.
    pub fn lockstep(&self) -> bool {
        self.lockstep
    }

    /// Whether PX4 is armed, as its last motor commands said.
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// The settings the world was made with (airframe, battery, physics rate).
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// HIL_ACTUATOR_CONTROLS taken so far.
    pub fn actuator_messages(&self) -> u64 {
        self.actuator_messages
    }

    /// Takes one message from the flight stack. A refused one changes nothing.
    pub fn receive(&mut self, msg: &MavMessage) -> Result<Received, Refusal> {
        match msg {
            MavMessage::HIL_ACTUATOR_CONTROLS(m) => {
                let mut controls = [0.0; 4];
                for (i, c) in controls.iter_mut().enumerate() {
                    let u = m.controls[i];
                    if !(u.is_finite() && (0.0..=1.0).contains(&u)) {
                        return Err(Refusal::Control { index: i, value: u });
                    }
                    *c = u as f64;
                }
                self.controls = controls;
                self.actuator_messages += 1;
                self.armed = m.mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
                // The first answer ends the free run; from then on only an answer to the newest
                // sensors steps (PX4 answers each in turn; its clock is their time).
                self.lockstep = m
                    .flags
                    .contains(HilActuatorControlsFlags::HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP);
                Ok(Received::Actuators {
                    step: self.lockstep && m.time_usec >= self.time_us,
                })
            }
            MavMessage::COMMAND_LONG(c)
                if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL
                    && c.param1 == HIL_STATE_QUATERNION_ID =>
            {
                let us = c.param2;
                if us.is_nan() {
                    return Err(Refusal::Interval(us));
                }
                // PX4's rule: -1 stops the message, 0 is its default rate (ours: each step).
                self.truth = if us < 0.0 {
                    None
                } else {
                    let every = if us == 0.0 { self.step_us() } else { us as u64 };
                    Some((every.max(1), self.time_us))
                };
                Ok(Received::Nothing)
            }
            _ => Ok(Received::Nothing),
        }
    }

    /// The rotor-speed commands of the held motor commands (rad/s): `u w_max`. A motor's
    /// failure is the flight stack's (PX4's failure injector and CA_FAILURE_MODE, on its side of
    /// the link): the simulator flies what it is sent.
    pub fn rotor_commands(&self) -> Vector4<f64> {
        let w_max = self.settings.airframe.rotor_speed_max;
        Vector4::from_fn(|i, _| self.controls[i] * w_max)
    }

    /// One IMU period of simulated time under the held motor commands (in steps of the physics
    /// rate), then the messages due at the new time: HIL_SENSOR always, HIL_GPS and
    /// HIL_STATE_QUATERNION when due.
    pub fn advance(&mut self) -> Vec<MavMessage> {
        let step = self.step_us();
        let w = self.rotor_commands();
        let hz = self.settings.simulation.physics_hz;
        let substeps = ((step as f64 * 1e-6 * hz).round() as u64).max(1);
        let dt = step as f64 * 1e-6 / substeps as f64;
        for _ in 0..substeps {
            self.sim.step(&w, dt, &self.settings.battery);
        }
        self.time_us += step;
        self.messages_due()
    }

    fn messages_due(&mut self) -> Vec<MavMessage> {
        let t = self.time_us;
        let p = self.settings.airframe.px4_sensors;
        let mut fields = bits::ACCEL | bits::GYRO;
        // Due at or past its time; the next time counts from the last one's, not from now, so
        // that a rate the IMU's period does not divide keeps its average.
        let due = |next: &mut u64, hz: f64| {
            let fresh = t >= *next;
            if fresh {
                *next += period_us(hz);
                if *next <= t {
                    *next = t + period_us(hz);
                }
            }
            fresh
        };
        if due(&mut self.next_mag_us, p.mag_hz) {
            fields |= bits::MAG;
        }
        if due(&mut self.next_baro_us, p.baro_hz) {
            fields |= bits::BARO;
        }
        let gps = due(&mut self.next_gps_us, p.gps_hz);
        let mut out = vec![MavMessage::HIL_SENSOR(sensors::hil_sensor(
            &self.sim,
            &self.home,
            &p,
            &mut self.noise,
            t,
            fields,
            self.controls.iter().all(|&u| u == 0.0),
        ))];
        if let Some(fix) = gps.then(|| self.sim.gps()).flatten() {
            out.push(MavMessage::HIL_GPS(sensors::hil_gps(
                &fix,
                &self.home,
                &p,
                &mut self.noise,
                t,
            )));
        }
        if let Some((every, next)) = self.truth {
            if t >= next {
                let mut next = next + every;
                if next <= t {
                    next = t + every;
                }
                self.truth = Some((every, next));
                out.push(MavMessage::HIL_STATE_QUATERNION(
                    sensors::hil_state_quaternion(&self.sim, &self.home, t),
                ));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn session() -> Session {
        Session::new(Settings::default(), Home::default())
    }

    fn actuators(u: f32, lockstep: bool) -> MavMessage {
        let mut controls = [0.0f32; 16];
        controls[..4].fill(u);
        MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
            time_usec: 0,
            controls,
            mode: MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
                | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            flags: if lockstep {
                HilActuatorControlsFlags::HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
            } else {
                HilActuatorControlsFlags::empty()
            },
        })
    }

    fn truth_interval(us: f32) -> MavMessage {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            param1: HIL_STATE_QUATERNION_ID,
            param2: us,
            ..Default::default()
        })
    }

    #[test]
    fn sensors_come_at_their_rates_on_simulated_time() {
        let mut s = session();
        s.receive(&truth_interval(5000.0)).unwrap();
        let (mut imu, mut mag, mut baro, mut gps, mut truth) = (0, 0, 0, 0, 0);
        // One second of simulated time at 250 Hz.
        for _ in 0..250 {
            for m in s.advance() {
                match m {
                    MavMessage::HIL_SENSOR(h) => {
                        imu += 1;
                        let f = h.fields_updated.bits();
                        mag += (f & bits::MAG != 0) as u32;
                        baro += (f & bits::BARO != 0) as u32;
                        assert_eq!(h.time_usec, s.time_us());
                    }
                    MavMessage::HIL_GPS(_) => gps += 1,
                    MavMessage::HIL_STATE_QUATERNION(_) => truth += 1,
                    other => panic!("{other:?}"),
                }
            }
        }
        assert_eq!(s.time_us(), 1_000_000);
        // Every 4 ms; the magnetometer at the first step at or past each 10 ms, the barometer
        // every 20 ms, the GPS every 200 ms, the truth at each 5 ms asked: each its rate over
        // the second, one more for the first (due at 0, sent at the first step) than for the
        // IMU, whose first is due at 4 ms.
        assert_eq!((imu, mag, baro, gps, truth), (250, 101, 51, 6, 201));
    }

    #[test]
    fn the_plant_moves_only_when_advanced() {
        let mut s = session();
        assert_eq!(
            s.receive(&actuators(1.0, true)).unwrap(),
            Received::Actuators { step: true }
        );
        let before = *s.sim.truth();
        // Receiving again changes the command, not the world.
        s.receive(&actuators(0.9, true)).unwrap();
        assert_eq!(*s.sim.truth(), before);
        assert_eq!(s.time_us(), 0);
        s.advance();
        assert_eq!(s.time_us(), 4000);
        assert!(s.sim.truth().velocity.z > 0.0, "full throttle climbs");
    }

    #[test]
    fn a_nan_or_out_of_range_motor_command_is_refused_and_changes_nothing() {
        let mut s = session();
        s.receive(&actuators(0.5, true)).unwrap();
        for bad in [f32::NAN, 1.5, -0.1, f32::INFINITY] {
            let e = s.receive(&actuators(bad, true)).unwrap_err();
            assert!(matches!(e, Refusal::Control { index: 0, .. }), "{e}");
            assert!(e.to_string().contains("controls[0]"), "{e}");
            assert_eq!(s.controls(), [0.5; 4]);
            assert_eq!(s.actuator_messages(), 1);
        }
        assert!(s.receive(&truth_interval(f32::NAN)).is_err());
    }

    #[test]
    fn motor_commands_map_to_rotor_speeds_linearly() {
        let mut s = session();
        s.receive(&actuators(0.5, true)).unwrap();
        let w_max = Settings::default().airframe.rotor_speed_max;
        assert_eq!(s.rotor_commands(), Vector4::repeat(0.5 * w_max));
    }
}
