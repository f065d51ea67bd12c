//! The topics logged, named and shaped as PX4 logs them (its uORB message names, field names
//! and types, NED/FRD, SI units), so PX4's tools (pyulog, Flight Review, PlotJuggler) find them.
//! Each is a subset of PX4's fields; a sample's `timestamp` is simulated time, µs. Intervals
//! are PX4's default logging profile's (`logged_topics.cpp`).

use super::encode::Fields;
use crate::home::Home;
use crate::vehicle::Vehicle;
use nalgebra::Vector3;
use protocol::frames;
use protocol::mode::FlightMode;

/// What a topic reads.
pub struct Snapshot<'a> {
    /// The vehicle.
    pub vehicle: &'a Vehicle,
    /// Its home (the local position's reference).
    pub home: Home,
}

impl Snapshot<'_> {
    fn t_us(&self) -> u64 {
        (self.vehicle.time() * 1e6).round() as u64
    }
}

/// One logged topic.
pub struct Topic {
    /// PX4's uORB name.
    pub name: &'static str,
    /// Logged at most this often, µs.
    pub interval_us: u64,
    /// Whether it has a sample now (a setpoint exists only while its loop runs).
    pub present: fn(&Vehicle) -> bool,
    /// Writes its fields.
    pub write: fn(&Snapshot, &mut dyn Fields),
}

/// Every topic, in subscription order.
pub const TOPICS: &[Topic] = &[
    topic("vehicle_status", 1_000_000, always, vehicle_status),
    topic("vehicle_local_position", 100_000, always, local_position),
    topic(
        "vehicle_local_position_groundtruth",
        100_000,
        always,
        local_position_groundtruth,
    ),
    topic(
        "vehicle_local_position_setpoint",
        100_000,
        |v| v.flown_position_target().is_some(),
        local_position_setpoint,
    ),
    topic("vehicle_global_position", 200_000, always, global_position),
    topic("vehicle_attitude", 50_000, always, attitude),
    topic(
        "vehicle_attitude_setpoint",
        50_000,
        |v| v.attitude_target().is_some(),
        attitude_setpoint,
    ),
    topic("vehicle_angular_velocity", 20_000, always, angular_velocity),
    topic(
        "vehicle_rates_setpoint",
        20_000,
        |v| v.rate_setpoint().is_some(),
        rates_setpoint,
    ),
    topic("actuator_motors", 100_000, always, actuator_motors),
    topic("actuator_outputs", 100_000, always, actuator_outputs),
    topic("battery_status", 200_000, always, battery_status),
];

const fn topic(
    name: &'static str,
    interval_us: u64,
    present: fn(&Vehicle) -> bool,
    write: fn(&Snapshot, &mut dyn Fields),
) -> Topic {
    Topic {
        name,
        interval_us,
        present,
        write,
    }
}

fn always(_: &Vehicle) -> bool {
    true
}

/// PX4's `vehicle_status.nav_state` of a mode.
pub fn nav_state(m: FlightMode) -> u8 {
    match m {
        FlightMode::Position => 2,
        FlightMode::Mission => 3,
        FlightMode::Loiter => 4,
        FlightMode::ReturnToLaunch => 5,
        FlightMode::Offboard => 14,
        FlightMode::Takeoff => 17,
        FlightMode::Land => 18,
        FlightMode::FollowTarget => 19,
        FlightMode::Orbit => 21,
    }
}

fn vehicle_status(s: &Snapshot, f: &mut dyn Fields) {
    let v = s.vehicle;
    f.u64("timestamp", s.t_us());
    // PX4's arming_state: 1 standby, 2 armed.
    f.u8("arming_state", if v.armed() { 2 } else { 1 });
    f.u8("nav_state", nav_state(v.mode()));
    // VEHICLE_TYPE_ROTARY_WING.
    f.u8("vehicle_type", 1);
    f.bool("failsafe", false);
}

fn local(f: &mut dyn Fields, t: u64, p: &Vector3<f64>, vel: &Vector3<f64>, yaw_ned: f64) {
    f.u64("timestamp", t);
    f.u64("timestamp_sample", t);
    f.f32("x", p.x);
    f.f32("y", p.y);
    f.f32("z", p.z);
    f.f32("vx", vel.x);
    f.f32("vy", vel.y);
    f.f32("vz", vel.z);
    f.f32("heading", yaw_ned);
}

fn yaw_ned(q_enu_flu: &nalgebra::UnitQuaternion<f64>) -> f64 {
    frames::euler_zyx(&frames::attitude_enu_flu_to_ned_frd(q_enu_flu)).z
}

fn local_position(s: &Snapshot, f: &mut dyn Fields) {
    let v = s.vehicle;
    let m = v.measured();
    local(
        f,
        s.t_us(),
        &frames::enu_to_ned(&m.position),
        &frames::enu_to_ned(&m.velocity),
        yaw_ned(&m.attitude),
    );
    // The acceleration: what the accelerometer reads, rotated to the world, less gravity.
    let g = v.sim.airframe().gravity;
    let a = frames::enu_to_ned(&(m.attitude * v.specific_force() - Vector3::z() * g));
    f.f32("ax", a.x);
    f.f32("ay", a.y);
    f.f32("az", a.z);
    for valid in [
        "xy_valid",
        "z_valid",
        "v_xy_valid",
        "v_z_valid",
        "xy_global",
    ] {
        f.bool(valid, true);
    }
    f.f64("ref_lat", s.home.latitude);
    f.f64("ref_lon", s.home.longitude);
    f.f32("ref_alt", s.home.altitude);
}

fn local_position_groundtruth(s: &Snapshot, f: &mut dyn Fields) {
    let st = s.vehicle.sim.truth();
    local(
        f,
        s.t_us(),
        &frames::enu_to_ned(&st.position),
        &frames::enu_to_ned(&st.velocity),
        yaw_ned(&st.attitude),
    );
}

/// A free axis is NaN, as PX4 logs it.
fn axes(v: [Option<f64>; 3]) -> [f64; 3] {
    frames::enu_to_ned_axes(v).map(|x| x.unwrap_or(f64::NAN))
}

fn local_position_setpoint(s: &Snapshot, f: &mut dyn Fields) {
    let t = s.vehicle.flown_position_target();
    let none = [None; 3];
    let p = axes(t.map_or(none, |t| t.position));
    let vel = axes(t.map_or(none, |t| t.velocity));
    let acc = axes(t.map_or(none, |t| t.acceleration));
    f.u64("timestamp", s.t_us());
    for (name, x) in ["x", "y", "z"].iter().zip(p) {
        f.f32(name, x);
    }
    for (name, x) in ["vx", "vy", "vz"].iter().zip(vel) {
        f.f32(name, x);
    }
    f.f32s("acceleration", &acc);
    f.f32("yaw", t.map_or(f64::NAN, |t| frames::yaw_enu_to_ned(t.yaw)));
    f.f32(
        "yawspeed",
        t.and_then(|t| t.yaw_rate)
            .map_or(f64::NAN, frames::yaw_rate_enu_to_ned),
    );
}

fn global_position(s: &Snapshot, f: &mut dyn Fields) {
    let p = frames::enu_to_ned(&s.vehicle.measured().position);
    let (lat, lon) = s.home.geodetic(p.x, p.y);
    f.u64("timestamp", s.t_us());
    f.f64("lat", lat);
    f.f64("lon", lon);
    f.f32("alt", s.home.altitude - p.z);
    f.bool("lat_lon_valid", true);
    f.bool("alt_valid", true);
}

fn quaternion(q: &nalgebra::UnitQuaternion<f64>) -> [f64; 4] {
    frames::quat_to_wire(q).map(f64::from)
}

fn attitude(s: &Snapshot, f: &mut dyn Fields) {
    let t = s.t_us();
    let q = frames::attitude_enu_flu_to_ned_frd(&s.vehicle.measured().attitude);
    f.u64("timestamp", t);
    f.u64("timestamp_sample", t);
    f.f32s("q", &quaternion(&q));
}

/// Collective thrust along body z (FRD: up is negative), normalised by the airframe's maximum.
fn thrust_body(v: &Vehicle, thrust_n: f64) -> [f64; 3] {
    [0.0, 0.0, -thrust_n / v.sim.airframe().max_thrust()]
}

fn attitude_setpoint(s: &Snapshot, f: &mut dyn Fields) {
    let v = s.vehicle;
    let target = v.attitude_target();
    let q = target
        .and_then(|t| t.attitude)
        .unwrap_or_else(|| v.measured().attitude);
    f.u64("timestamp", s.t_us());
    f.f32(
        "yaw_sp_move_rate",
        target
            .and_then(|t| t.body_rates[2])
            .map_or(0.0, frames::yaw_rate_enu_to_ned),
    );
    f.f32s("q_d", &quaternion(&frames::attitude_enu_flu_to_ned_frd(&q)));
    f.f32s(
        "thrust_body",
        &thrust_body(v, target.map_or(0.0, |t| t.thrust)),
    );
}

fn angular_velocity(s: &Snapshot, f: &mut dyn Fields) {
    let t = s.t_us();
    let w = frames::flu_to_frd(&s.vehicle.measured().body_rates);
    f.u64("timestamp", t);
    f.u64("timestamp_sample", t);
    f.f32s("xyz", w.as_slice());
}

fn rates_setpoint(s: &Snapshot, f: &mut dyn Fields) {
    let v = s.vehicle;
    let w = frames::flu_to_frd(&v.rate_setpoint().unwrap_or_else(Vector3::zeros));
    f.u64("timestamp", s.t_us());
    f.f32("roll", w.x);
    f.f32("pitch", w.y);
    f.f32("yaw", w.z);
    let thrust = v.attitude_target().map_or(0.0, |t| t.thrust);
    f.f32s("thrust_body", &thrust_body(v, thrust));
}

/// The rotors' commands, normalised (0..1 of the maximum rotor speed); NaN for the 8 PX4
/// motors a quadrotor lacks.
fn motors(v: &Vehicle) -> [f64; 12] {
    let w = v.rotor_command() / v.sim.airframe().rotor_speed_max;
    let mut c = [f64::NAN; 12];
    c[..4].copy_from_slice(w.as_slice());
    c
}

fn actuator_motors(s: &Snapshot, f: &mut dyn Fields) {
    let t = s.t_us();
    f.u64("timestamp", t);
    f.u64("timestamp_sample", t);
    f.f32s("control", &motors(s.vehicle));
}

/// PWM of the motor outputs as PX4 SITL logs them: 900 µs disarmed (PWM_MAIN_DIS), 1000 to
/// 2000 µs armed; 0 for the unused 12 of 16.
fn actuator_outputs(s: &Snapshot, f: &mut dyn Fields) {
    let v = s.vehicle;
    let mut out = [0.0; 16];
    for (o, c) in out.iter_mut().zip(&motors(v)[..4]) {
        *o = if v.armed() {
            1000.0 + 1000.0 * c
        } else {
            900.0
        };
    }
    f.u64("timestamp", s.t_us());
    f.u32("noutputs", 16);
    f.f32s("output", &out);
}

fn battery_status(s: &Snapshot, f: &mut dyn Fields) {
    let v = s.vehicle;
    let (b, set) = (v.battery(), &v.settings.battery);
    f.u64("timestamp", s.t_us());
    f.f32("voltage_v", b.voltage_v);
    f.f32("current_a", b.current_a);
    f.f32("discharged_mah", b.consumed_mah);
    f.f32("remaining", b.remaining(set));
    f.bool("connected", true);
    f.u8("cell_count", set.cells as u8);
    // PX4's warning: 0 none, 1 low, 2 critical, 3 emergency.
    f.u8("warning", b.charge(set) as u8);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Settings;
    use crate::ulog::encode::FormatOf;

    #[test]
    fn every_topic_starts_with_its_timestamp_and_names_its_fields_once() {
        let v = Vehicle::new(Settings::default());
        let s = Snapshot {
            vehicle: &v,
            home: Home::default(),
        };
        for t in TOPICS {
            let mut fm = FormatOf::default();
            (t.write)(&s, &mut fm);
            assert!(fm.0.starts_with("uint64_t timestamp;"), "{}", t.name);
            let names: Vec<&str> =
                fm.0.split(';')
                    .filter_map(|f| f.split(' ').nth(1))
                    .collect();
            let mut unique = names.clone();
            unique.sort_unstable();
            unique.dedup();
            assert_eq!(unique.len(), names.len(), "{}: {names:?}", t.name);
        }
    }

    #[test]
    fn nav_states_are_px4s() {
        assert_eq!(nav_state(FlightMode::Offboard), 14);
        assert_eq!(nav_state(FlightMode::Loiter), 4);
        assert_eq!(nav_state(FlightMode::Orbit), 21);
    }
}
