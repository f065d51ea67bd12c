//! The simulator: the plant of eqs. (1)-(7) with its sensors (the plant crate's [`Body`]) on
//! solid ground, the battery, and the failures injected into the sensors and the battery. It
//! takes rotor commands and time, and gives the true state and what the sensors measure. It has
//! no modes, no loops and no wire format: a flight stack (ours in [`crate::stack`], or PX4 over
//! its simulator interface) reads its measurements and gives it rotor commands, and both the
//! endpoint's messages and the HIL messages read the same sensor outputs ([`Simulator::imu`],
//! [`Simulator::gps`]).
//!
//! Frames: the truth and the estimate are in the paper's frames (ENU world, FLU body); the IMU
//! and magnetometer read in the body frame FRD, as a real sensor does.

use crate::battery::{rotor_power, Battery, BatterySettings};
use crate::failure::{Injection, Kind, Unit, Unsupported};
use crate::params::Settings;
use nalgebra::{Vector3, Vector4};
use plant::sensors::{Fault, Faults, GpsFix, Imu};
use plant::{Airframe, Body, Contact, Ground, State, VehicleState};

/// The simulated world of one vehicle.
#[derive(Debug, Clone)]
pub struct Simulator {
    body: Body,
    battery: Battery,
    /// The battery forced empty (an injected battery failure).
    battery_empty: bool,
    /// On the ground after the last step (the ground's contact).
    on_ground: bool,
}

impl Simulator {
    /// The plant standing on the ground at the origin with a full battery, as `settings` say
    /// (airframe, seed, the ground's hard-impact speed, the battery).
    pub fn new(settings: &Settings) -> Self {
        let ground = Ground {
            hard_impact_speed: settings.simulation.hard_impact_speed,
            ..Ground::default()
        };
        Self {
            body: Body::new(settings.airframe.clone(), settings.simulation.seed)
                .with_ground(ground),
            battery: Battery::full(&settings.battery),
            battery_empty: false,
            on_ground: true,
        }
    }

    /// Applies changed settings (after a parameter write), keeping the state.
    pub fn apply(&mut self, settings: &Settings) {
        let plant = &mut self.body.plant;
        plant.set_airframe(settings.airframe.clone());
        if let Some(g) = &mut plant.ground {
            g.hard_impact_speed = settings.simulation.hard_impact_speed;
        }
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.body.time()
    }

    /// The true state.
    pub fn truth(&self) -> &State {
        self.body.truth()
    }

    /// The airframe the plant flies.
    pub fn airframe(&self) -> &Airframe {
        &self.body.plant.airframe
    }

    /// On the ground (resting on it, or touched down at the last step): the world's truth, which
    /// no flight stack reads.
    pub fn on_ground(&self) -> bool {
        self.on_ground
    }

    /// The battery.
    pub fn battery(&self) -> &Battery {
        &self.battery
    }

    /// The state as the sensors measure it: the truth plus the airframe's `sensor_noise`
    /// (drawn once per step). Exactly the truth when the airframe has none.
    pub fn measured(&self) -> VehicleState {
        self.body.measured()
    }

    /// Specific force (what an accelerometer reads), body FLU, m/s^2.
    pub fn specific_force(&self) -> Vector3<f64> {
        self.body.specific_force(self.on_ground)
    }

    /// The IMU, magnetometer and barometer now, in the body frame FRD: each reads now, what it
    /// read when it stuck, or nothing when it is off.
    pub fn imu(&self) -> Imu {
        self.body.imu(self.on_ground)
    }

    /// The GPS fix now, ENU (`None`: the receiver is off): now, the fix it had when it stuck, or
    /// off by PX4's offsets when it is wrong.
    pub fn gps(&self) -> Option<GpsFix> {
        self.body.gps()
    }

    /// What is failed of each sensor.
    pub fn faults(&self) -> &Faults {
        self.body.faults()
    }

    /// The battery forced empty?
    pub fn battery_empty(&self) -> bool {
        self.battery_empty
    }

    /// Carries out an injection of a sensor's or the battery's failure (a stuck sensor keeps
    /// what it reads now); what PX4 does not support, and the motors (the flight stack's), are
    /// refused and change nothing. Returns what to say (PX4's log words).
    pub fn inject(&mut self, i: Injection) -> Result<String, Unsupported> {
        match i.unit {
            Unit::Battery if i.instance == 0 => {
                self.battery_empty = match i.kind {
                    Kind::Ok => false,
                    Kind::Off => true,
                    _ => return Err(i.unsupported()),
                };
                let state = if self.battery_empty { "empty" } else { "ok" };
                Ok(format!("CMD_INJECT_FAILURE, battery {state}"))
            }
            Unit::Sensor(sensor) => {
                let fault = match i.kind {
                    Kind::Ok => Fault::Ok,
                    Kind::Off => Fault::Off,
                    Kind::Stuck => Fault::Stuck(self.body.reading(self.on_ground)),
                    Kind::Wrong => Fault::Wrong,
                    _ => return Err(i.unsupported()),
                };
                if !self.body.fail(sensor, fault) {
                    return Err(i.unsupported());
                }
                Ok(format!(
                    "CMD_INJECT_FAILURE, {} {}",
                    sensor.name(),
                    i.kind.words()
                ))
            }
            _ => Err(i.unsupported()),
        }
    }

    /// One step of `dt` seconds under the rotor-speed commands `w_cmd` (rad/s, held over the
    /// step): the plant (RK4, gusts, the ground), the sensors' next measurement, the battery
    /// drained by the rotors' power (`battery`: its settings).
    pub fn step(&mut self, w_cmd: &Vector4<f64>, dt: f64, battery: &BatterySettings) {
        let contact = self.body.step(w_cmd, dt);
        self.on_ground = !matches!(contact, Contact::Airborne);
        if !self.airframe().sensor_noise.is_zero() {
            self.body.measure(dt);
        }
        let power = rotor_power(
            self.airframe().drag_torque_coefficient,
            &self.truth().rotor_speeds,
        );
        self.battery.step(battery, power, dt);
        if self.battery_empty {
            self.battery.empty(battery);
        }
    }

    /// The plant, to set up a test's world.
    #[cfg(test)]
    pub(crate) fn plant_mut(&mut self) -> &mut plant::Plant {
        &mut self.body.plant
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plant::sensors::Sensor;

    fn inject(sim: &mut Simulator, unit: Unit, kind: Kind, instance: u8) -> Result<String, String> {
        sim.inject(Injection {
            unit,
            kind,
            instance,
        })
        .map_err(|u| u.0)
    }

    #[test]
    fn a_hover_with_constant_rotor_commands_stays_and_drains_the_battery() {
        let s = Settings::default();
        let mut sim = Simulator::new(&s);
        sim.plant_mut().ground = None;
        sim.plant_mut().state.position = Vector3::new(0.0, 0.0, 10.0);
        let w = Vector4::repeat(s.airframe.hover_rotor_speed());
        for _ in 0..2000 {
            sim.step(&w, 1e-3, &s.battery);
        }
        let p = sim.truth().position;
        assert!((p - Vector3::new(0.0, 0.0, 10.0)).norm() < 1e-6, "{p}");
        assert!(!sim.on_ground());
        assert!(
            sim.battery().remaining(&s.battery) < 1.0,
            "the rotors drained it"
        );
    }

    #[test]
    fn sensors_go_off_stick_and_come_back() {
        let s = Settings::default();
        let mut sim = Simulator::new(&s);
        let gps = Unit::Sensor(Sensor::Gps);
        inject(&mut sim, gps, Kind::Stuck, 0).unwrap();
        assert!(matches!(sim.faults().gps, Fault::Stuck(_)));
        assert_eq!(sim.faults().unhealthy(), Some(Sensor::Gps));
        inject(&mut sim, gps, Kind::Wrong, 0).unwrap();
        assert_eq!(sim.faults().gps, Fault::Wrong);
        assert_eq!(sim.faults().unhealthy(), None, "a wrong GPS looks healthy");
        assert_eq!(sim.gps().unwrap().offset_degrees, 1.0);
        inject(&mut sim, Unit::Sensor(Sensor::Gyro), Kind::Off, 0).unwrap();
        assert_eq!(sim.imu().gyro, None);
        let before = *sim.faults();
        assert!(
            inject(&mut sim, Unit::Sensor(Sensor::Baro), Kind::Wrong, 0).is_err(),
            "a wrong baro: unsupported"
        );
        assert!(
            inject(&mut sim, Unit::Motor, Kind::Off, 1).is_err(),
            "the stack's"
        );
        assert!(inject(&mut sim, Unit::Other(8), Kind::Off, 0).is_err());
        assert_eq!(*sim.faults(), before, "a refusal changes nothing");
        inject(&mut sim, Unit::Sensor(Sensor::Gyro), Kind::Ok, 0).unwrap();
        inject(&mut sim, gps, Kind::Ok, 0).unwrap();
        assert_eq!(*sim.faults(), Faults::default());
    }

    #[test]
    fn the_battery_empties_for_instance_0_only() {
        let s = Settings::default();
        let mut sim = Simulator::new(&s);
        assert!(inject(&mut sim, Unit::Battery, Kind::Off, 1).is_err());
        assert!(!sim.battery_empty());
        let said = inject(&mut sim, Unit::Battery, Kind::Off, 0).unwrap();
        assert!(said.contains("battery empty"), "{said}");
        sim.step(&Vector4::zeros(), 1e-3, &s.battery);
        assert!(sim.battery_empty());
        assert_eq!(sim.battery().remaining(&s.battery), 0.0);
        assert!(inject(&mut sim, Unit::Battery, Kind::Stuck, 0).is_err());
        inject(&mut sim, Unit::Battery, Kind::Ok, 0).unwrap();
        assert!(!sim.battery_empty());
    }
}
