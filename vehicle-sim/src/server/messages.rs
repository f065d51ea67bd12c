//! What the vehicle sends: one small builder per message, chosen by id from [`BUILDERS`]
//! (streamed by [`super::streams`] or sent on REQUEST_MESSAGE). Frames are converted by
//! `protocol::frames`, units by `protocol::units`; times are simulated time.
//!
//! (What the offboard makes of them is `protocol::state`.)

use crate::failure::Fault;
use crate::home::Home;
use crate::vehicle::Vehicle;
use mavlink::dialects::common::*;
use mavlink::MessageData;
use nalgebra::{UnitQuaternion, Vector3};
use protocol::frames;
use protocol::link::LinkStats;
use protocol::units::rad_s_to_rpm;
use std::f64::consts::PI;

/// What the builders need besides the vehicle.
pub struct Context<'a> {
    /// The vehicle.
    pub vehicle: &'a Vehicle,
    /// Home.
    pub home: Home,
    /// System id (for AUTOPILOT_VERSION's uid).
    pub system_id: u8,
    /// Link counters (SYS_STATUS errors_comm).
    pub link: LinkStats,
}

impl Context<'_> {
    /// Simulated time, ms (`time_boot_ms`).
    fn time_ms(&self) -> u32 {
        (self.vehicle.time() * 1e3).round() as u32
    }
    /// Simulated time, µs (`time_usec`).
    fn time_us(&self) -> u64 {
        (self.vehicle.time() * 1e6).round() as u64
    }
    /// Position, m, NED.
    fn position_ned(&self) -> Vector3<f64> {
        frames::enu_to_ned(&self.vehicle.measured().position)
    }
    /// Velocity, m/s, NED.
    fn velocity_ned(&self) -> Vector3<f64> {
        frames::enu_to_ned(&self.vehicle.measured().velocity)
    }
    /// Body rates, rad/s, FRD.
    fn rates_frd(&self) -> Vector3<f64> {
        frames::flu_to_frd(&self.vehicle.measured().body_rates)
    }
    /// Remaining battery, % (0..100).
    fn battery_percent(&self) -> i8 {
        let b = self.vehicle.battery();
        (b.remaining(&self.vehicle.settings.battery) * 100.0).round() as i8
    }
    /// Latitude, longitude (degE7) and altitude above mean sea level (mm) of the vehicle.
    fn global_int(&self) -> (i32, i32, i32) {
        self.global_int_at(&self.position_ned())
    }
    /// The same of a position, m NED from home.
    fn global_int_at(&self, p: &Vector3<f64>) -> (i32, i32, i32) {
        let (lat, lon) = self.home.geodetic(p.x, p.y);
        (
            (lat * 1e7).round() as i32,
            (lon * 1e7).round() as i32,
            ((self.home.altitude - p.z) * 1e3).round() as i32,
        )
    }
    /// Attitude, FRD -> NED.
    fn attitude_ned(&self) -> UnitQuaternion<f64> {
        frames::attitude_enu_flu_to_ned_frd(&self.vehicle.measured().attitude)
    }
}

/// A message builder.
type Builder = fn(&Context) -> MavMessage;

/// Every message this vehicle can send, by id (streamed or on request).
pub const BUILDERS: &[(u32, Builder)] = &[
    (HEARTBEAT_DATA::ID, |c| heartbeat(c.vehicle)),
    (SYS_STATUS_DATA::ID, sys_status),
    (ATTITUDE_DATA::ID, attitude),
    (ATTITUDE_QUATERNION_DATA::ID, attitude_quaternion),
    (LOCAL_POSITION_NED_DATA::ID, local_position_ned),
    (GLOBAL_POSITION_INT_DATA::ID, global_position_int),
    (ATTITUDE_TARGET_DATA::ID, attitude_target),
    (HIGHRES_IMU_DATA::ID, highres_imu),
    (AUTOPILOT_VERSION_DATA::ID, autopilot_version),
    (HOME_POSITION_DATA::ID, home_position),
    (EXTENDED_SYS_STATE_DATA::ID, extended_sys_state),
    (ESC_STATUS_DATA::ID, esc_status),
    (ODOMETRY_DATA::ID, odometry),
    (MISSION_CURRENT_DATA::ID, mission_current),
    (GPS_RAW_INT_DATA::ID, gps_raw_int),
    (BATTERY_STATUS_DATA::ID, battery_status),
];

/// A builder of a message that exists only in some states.
type WhenBuilder = fn(&Context) -> Option<MavMessage>;

/// The messages sent only in some states (streamed at their rate while they exist).
pub const WHEN_BUILDERS: &[(u32, WhenBuilder)] =
    &[(ORBIT_EXECUTION_STATUS_DATA::ID, orbit_execution_status)];

/// Builds message `id`, if this vehicle produces it (and, for [`WHEN_BUILDERS`], now).
pub fn build(id: u32, c: &Context) -> Option<MavMessage> {
    match BUILDERS.iter().find(|(i, _)| *i == id) {
        Some((_, builder)) => Some(builder(c)),
        None => WHEN_BUILDERS
            .iter()
            .find(|(i, _)| *i == id)
            .and_then(|(_, builder)| builder(c)),
    }
}

/// The ids of every message this vehicle can send.
pub fn producible() -> impl Iterator<Item = u32> {
    BUILDERS
        .iter()
        .map(|(id, _)| *id)
        .chain(WHEN_BUILDERS.iter().map(|(id, _)| *id))
}

/// ORBIT_EXECUTION_STATUS, only while orbiting (PX4 sends it while its orbit task runs): the
/// radius signed as DO_ORBIT's (positive clockwise), the centre in MAV_FRAME_GLOBAL (altitude
/// above mean sea level), as PX4's orbit task reports it.
fn orbit_execution_status(c: &Context) -> Option<MavMessage> {
    let o = c.vehicle.orbiting()?;
    let (x, y, z) = c.global_int_at(&frames::enu_to_ned(&Vector3::new(
        o.center[0],
        o.center[1],
        o.up,
    )));
    Some(MavMessage::ORBIT_EXECUTION_STATUS(
        ORBIT_EXECUTION_STATUS_DATA {
            time_usec: c.time_us(),
            radius: (o.radius.copysign(o.velocity)) as f32,
            frame: MavFrame::MAV_FRAME_GLOBAL,
            x,
            y,
            z: z as f32 / 1e3,
        },
    ))
}

/// HEARTBEAT in PX4's encoding (also sent at once on every change of mode or arming).
pub fn heartbeat(v: &Vehicle) -> MavMessage {
    let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if v.armed() {
        base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: v.mode().custom_mode(),
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode,
        system_status: if v.armed() && !v.landed() {
            MavState::MAV_STATE_ACTIVE
        } else {
            MavState::MAV_STATE_STANDBY
        },
        mavlink_version: 3,
    })
}

fn sys_status(c: &Context) -> MavMessage {
    use MavSysStatusSensor as S;
    let sensors = S::MAV_SYS_STATUS_SENSOR_3D_GYRO
        | S::MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | S::MAV_SYS_STATUS_SENSOR_3D_MAG
        | S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
        | S::MAV_SYS_STATUS_SENSOR_GPS
        | S::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
        | S::MAV_SYS_STATUS_SENSOR_YAW_POSITION
        | S::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
        | S::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        | S::MAV_SYS_STATUS_AHRS
        | S::MAV_SYS_STATUS_SENSOR_BATTERY
        | S::MAV_SYS_STATUS_PREARM_CHECK;
    // An injected sensor failure (off or stuck) is unhealthy, as PX4's sensor checks say.
    let f = &c.vehicle.failures();
    let mut health = sensors;
    for (fault, bit) in [
        (f.gyro, S::MAV_SYS_STATUS_SENSOR_3D_GYRO),
        (f.accel, S::MAV_SYS_STATUS_SENSOR_3D_ACCEL),
        (f.mag, S::MAV_SYS_STATUS_SENSOR_3D_MAG),
        (f.baro, S::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE),
        (f.gps, S::MAV_SYS_STATUS_SENSOR_GPS),
    ] {
        if fault.unhealthy() {
            health.remove(bit);
        }
    }
    if f.battery_empty {
        health.remove(S::MAV_SYS_STATUS_SENSOR_BATTERY);
    }
    MavMessage::SYS_STATUS(SYS_STATUS_DATA {
        onboard_control_sensors_present: sensors,
        onboard_control_sensors_enabled: sensors,
        onboard_control_sensors_health: health,
        load: 0,
        voltage_battery: (c.vehicle.battery().voltage_v * 1e3)
            .round()
            .clamp(0.0, 65_534.0) as u16,
        current_battery: (c.vehicle.battery().current_a * 100.0)
            .round()
            .clamp(0.0, 32_767.0) as i16,
        drop_rate_comm: 0,
        errors_comm: c.link.bad_datagrams.min(u16::MAX as u64) as u16,
        errors_count1: 0,
        errors_count2: 0,
        errors_count3: 0,
        errors_count4: 0,
        battery_remaining: c.battery_percent(),
        onboard_control_sensors_present_extended: MavSysStatusSensorExtended::empty(),
        onboard_control_sensors_enabled_extended: MavSysStatusSensorExtended::empty(),
        onboard_control_sensors_health_extended: MavSysStatusSensorExtended::empty(),
    })
}

fn attitude(c: &Context) -> MavMessage {
    let e = frames::euler_zyx(&c.attitude_ned());
    let rates = c.rates_frd();
    MavMessage::ATTITUDE(ATTITUDE_DATA {
        time_boot_ms: c.time_ms(),
        roll: e.x as f32,
        pitch: e.y as f32,
        yaw: e.z as f32,
        rollspeed: rates.x as f32,
        pitchspeed: rates.y as f32,
        yawspeed: rates.z as f32,
    })
}

fn attitude_quaternion(c: &Context) -> MavMessage {
    let q = frames::quat_to_wire(&c.attitude_ned());
    let rates = c.rates_frd();
    MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA {
        time_boot_ms: c.time_ms(),
        q1: q[0],
        q2: q[1],
        q3: q[2],
        q4: q[3],
        rollspeed: rates.x as f32,
        pitchspeed: rates.y as f32,
        yawspeed: rates.z as f32,
        repr_offset_q: [0.0; 4],
    })
}

fn local_position_ned(c: &Context) -> MavMessage {
    let (p, v) = (c.position_ned(), c.velocity_ned());
    MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
        time_boot_ms: c.time_ms(),
        x: p.x as f32,
        y: p.y as f32,
        z: p.z as f32,
        vx: v.x as f32,
        vy: v.y as f32,
        vz: v.z as f32,
    })
}

/// A velocity in cm/s as GLOBAL_POSITION_INT carries it.
fn cm_s(v: f64) -> i16 {
    (v * 100.0).round().clamp(-32768.0, 32767.0) as i16
}

/// An angle as centidegrees in [0, 36000), as headings and courses travel.
fn centidegrees(angle: f64) -> u16 {
    ((angle.rem_euclid(2.0 * PI).to_degrees() * 100.0).round() as u32 % 36_000) as u16
}

fn global_position_int(c: &Context) -> MavMessage {
    let (p, v) = (c.position_ned(), c.velocity_ned());
    let (lat, lon, alt) = c.global_int();
    let yaw = frames::euler_zyx(&c.attitude_ned()).z;
    MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
        time_boot_ms: c.time_ms(),
        lat,
        lon,
        alt,
        relative_alt: (-p.z * 1e3).round() as i32,
        vx: cm_s(v.x),
        vy: cm_s(v.y),
        vz: cm_s(v.z),
        hdg: centidegrees(yaw),
    })
}

/// A simulated GPS: a steady 3D fix with 12 satellites, at the vehicle's true position (the
/// same latitude, longitude and altitude as GLOBAL_POSITION_INT).
fn gps_raw_int(c: &Context) -> MavMessage {
    let (mut v, (mut lat, mut lon, mut alt)) = (c.velocity_ned(), c.global_int());
    let mut fix = (GpsFixType::GPS_FIX_TYPE_3D_FIX, 12);
    match c.vehicle.failures().gps {
        Fault::Ok => {}
        // No receiver: no fix, no position (PX4 stops publishing; MAVLink's "no GPS").
        Fault::Off => {
            (v, lat, lon, alt) = (Vector3::zeros(), 0, 0, 0);
            fix = (GpsFixType::GPS_FIX_TYPE_NO_GPS, 0);
        }
        // The fix it had when it stuck.
        Fault::Stuck(r) => {
            v = frames::enu_to_ned(&r.state.velocity);
            let p = frames::enu_to_ned(&r.state.position);
            (lat, lon, alt) = c.global_int_at(&p);
        }
        // PX4's SimulatorMavlink: +1 deg latitude and longitude, +100 m, velocity (+5, -8, +2).
        Fault::Wrong => {
            lat = lat.saturating_add(10_000_000);
            lon = lon.saturating_add(10_000_000);
            alt = alt.saturating_add(100_000);
            v += Vector3::new(5.0, -8.0, 2.0);
        }
    }
    MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
        time_usec: c.time_us(),
        lat,
        lon,
        alt,
        eph: 80,  // HDOP 0.8
        epv: 120, // VDOP 1.2
        vel: (v.xy().norm() * 100.0).round().min(65_534.0) as u16,
        cog: centidegrees(v.y.atan2(v.x)),
        fix_type: fix.0,
        satellites_visible: fix.1,
        alt_ellipsoid: alt,
        h_acc: 500,   // mm
        v_acc: 800,   // mm
        vel_acc: 100, // mm/s
        hdg_acc: 0,
        yaw: 0, // no GPS heading
    })
}

/// The battery: cell voltages, current, charge drawn, remaining charge and time.
fn battery_status(c: &Context) -> MavMessage {
    let settings = &c.vehicle.settings.battery;
    let b = c.vehicle.battery();
    let cells = settings.cells.round().clamp(1.0, 10.0) as usize;
    let cell_mv = (b.voltage_v / cells as f64 * 1e3)
        .round()
        .clamp(0.0, 65_534.0) as u16;
    let mut voltages = [u16::MAX; 10];
    voltages[..cells].fill(cell_mv);
    use crate::battery::Charge;
    MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
        current_consumed: b.consumed_mah.round() as i32,
        energy_consumed: (b.energy_j / 100.0).round() as i32, // hJ
        temperature: i16::MAX,                                // unknown
        voltages,
        current_battery: (b.current_a * 100.0).round().clamp(0.0, 32_767.0) as i16,
        id: 0,
        battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
        mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
        battery_remaining: c.battery_percent(),
        time_remaining: b.time_remaining(settings).map_or(0, |t| t.round() as i32),
        charge_state: match b.charge(settings) {
            Charge::Ok => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK,
            Charge::Low => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_LOW,
            Charge::Critical => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_CRITICAL,
            Charge::Emergency => MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_EMERGENCY,
        },
        voltages_ext: [0; 4],
        mode: MavBatteryMode::MAV_BATTERY_MODE_UNKNOWN,
        fault_bitmask: MavBatteryFault::empty(),
    })
}

fn attitude_target(c: &Context) -> MavMessage {
    let v = c.vehicle;
    let t_max = v.sim.plant.airframe.max_thrust();
    let (q, rates, thrust, mask) = match v.attitude_target() {
        Some(t) => {
            let mut mask = AttitudeTargetTypemask::empty();
            if t.attitude.is_none() {
                mask |= AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE;
            }
            (
                t.attitude.map_or_else(
                    || c.attitude_ned(),
                    |q| frames::attitude_enu_flu_to_ned_frd(&q),
                ),
                frames::flu_to_frd_axes(t.body_rates),
                t.thrust / t_max,
                mask,
            )
        }
        None => (
            c.attitude_ned(),
            [None; 3],
            0.0,
            AttitudeTargetTypemask::empty(),
        ),
    };
    MavMessage::ATTITUDE_TARGET(ATTITUDE_TARGET_DATA {
        time_boot_ms: c.time_ms(),
        q: frames::quat_to_wire(&q),
        body_roll_rate: rates[0].unwrap_or(0.0) as f32,
        body_pitch_rate: rates[1].unwrap_or(0.0) as f32,
        body_yaw_rate: rates[2].unwrap_or(0.0) as f32,
        thrust: thrust as f32,
        type_mask: mask,
    })
}

fn highres_imu(c: &Context) -> MavMessage {
    let f = c.vehicle.failures();
    // Each sensor reads now, or what it read when it stuck; one that is off reads nothing
    // (zeros, and its bits cleared from fields_updated).
    let imu = c.vehicle.sim.imu();
    let acc = imu.accel.unwrap_or_default();
    let rates = imu.gyro.unwrap_or_default();
    let mag = imu.mag.unwrap_or_default();
    let alt = c.home.altitude + imu.baro_height.unwrap_or(0.0);
    let pressure = imu
        .baro_height
        .map_or(0.0, |_| 1013.25 * (1.0f64 - 2.25577e-5 * alt).powf(5.25588));
    let mut updated = 0x1fff_u16;
    for (fault, bits) in [
        (f.accel, 0x7),
        (f.gyro, 0x38),
        (f.mag, 0x1c0),
        (f.baro, 0x1a00),
    ] {
        if fault != Fault::Ok {
            updated &= !bits;
        }
    }
    MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
        time_usec: c.time_us(),
        xacc: acc.x as f32,
        yacc: acc.y as f32,
        zacc: acc.z as f32,
        xgyro: rates.x as f32,
        ygyro: rates.y as f32,
        zgyro: rates.z as f32,
        xmag: mag.x as f32,
        ymag: mag.y as f32,
        zmag: mag.z as f32,
        abs_pressure: pressure as f32,
        diff_pressure: 0.0,
        pressure_alt: imu.baro_height.map_or(0.0, |_| alt as f32),
        temperature: 25.0,
        fields_updated: HighresImuUpdatedFlags::from_bits_truncate(updated),
        id: 0,
    })
}

fn autopilot_version(c: &Context) -> MavMessage {
    MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
        capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
        uid: 0x5a55_0000_0000_0000 | c.system_id as u64,
        // PX4's encoding: major << 24 | minor << 16 | patch << 8 | type (255 = release).
        flight_sw_version: (1 << 24) | (14 << 16) | 0xff,
        middleware_sw_version: 0,
        os_sw_version: 0,
        board_version: 0,
        vendor_id: 0,
        product_id: 0,
        flight_custom_version: *b"zuoquad\0",
        middleware_custom_version: [0; 8],
        os_custom_version: [0; 8],
        uid2: [0; 18],
    })
}

fn home_position(c: &Context) -> MavMessage {
    MavMessage::HOME_POSITION(HOME_POSITION_DATA {
        latitude: (c.home.latitude * 1e7).round() as i32,
        longitude: (c.home.longitude * 1e7).round() as i32,
        altitude: (c.home.altitude * 1e3).round() as i32,
        x: 0.0,
        y: 0.0,
        z: 0.0,
        q: [1.0, 0.0, 0.0, 0.0],
        approach_x: 0.0,
        approach_y: 0.0,
        approach_z: 0.0,
        time_usec: c.time_us(),
    })
}

fn extended_sys_state(c: &Context) -> MavMessage {
    MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
        vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
        landed_state: c.vehicle.landed_state(),
    })
}

fn esc_status(c: &Context) -> MavMessage {
    let w = c.vehicle.sim.plant.state.rotor_speeds;
    let f = &c.vehicle.failures();
    let (mut rpm, mut voltage, mut current) = ([0; 4], [16.2; 4], [0.0; 4]);
    for i in 0..4 {
        rpm[i] = rad_s_to_rpm(w[i]);
        // PX4's failure injector: STUCK blocks a motor's telemetry, WRONG scales it.
        if f.esc_blocked & (1 << i) != 0 {
            (rpm[i], voltage[i], current[i]) = (0, 0.0, 0.0);
        } else if f.esc_wrong & (1 << i) != 0 {
            rpm[i] = rpm[i].saturating_mul(10);
            voltage[i] *= 0.1;
            current[i] *= 0.1;
        }
    }
    MavMessage::ESC_STATUS(ESC_STATUS_DATA {
        time_usec: c.time_us(),
        rpm,
        voltage,
        current,
        index: 0,
    })
}

/// PX4's convention: pose in LOCAL_NED, twist (velocity, rates) in BODY_FRD.
fn odometry(c: &Context) -> MavMessage {
    let v = c.vehicle;
    MavMessage::ODOMETRY(v.measured().to_odometry())
}

/// The current mission item, the mission's length and state.
fn mission_current(c: &Context) -> MavMessage {
    let v = c.vehicle;
    let total = v.mission().len();
    let (current, complete) = v.mission_progress();
    MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
        seq: current as u16,
        total: total as u16,
        mission_state: mission_state(v.mode(), total, current, complete),
        mission_mode: u8::from(v.mode() == protocol::mode::FlightMode::Mission),
        mission_id: 0,
        fence_id: 0,
        rally_points_id: 0,
    })
}

/// A STATUSTEXT (text cut to 50 bytes).
pub fn statustext(severity: MavSeverity, text: &str) -> MavMessage {
    let mut t = text.to_string();
    while t.len() > 50 {
        t.pop();
    }
    MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity,
        text: t.as_str().into(),
        id: 0,
        chunk_seq: 0,
    })
}

/// MISSION_CURRENT's state of a mission.
fn mission_state(
    mode: protocol::mode::FlightMode,
    len: usize,
    current: usize,
    complete: bool,
) -> MissionState {
    if len == 0 {
        MissionState::MISSION_STATE_NO_MISSION
    } else if complete {
        MissionState::MISSION_STATE_COMPLETE
    } else if mode == protocol::mode::FlightMode::Mission {
        MissionState::MISSION_STATE_ACTIVE
    } else if current == 0 {
        MissionState::MISSION_STATE_NOT_STARTED
    } else {
        MissionState::MISSION_STATE_PAUSED
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Settings;
    use mavlink::Message;

    #[test]
    fn every_producible_id_builds_that_message() {
        let v = Vehicle::new(Settings::default());
        let c = Context {
            vehicle: &v,
            home: Home::default(),
            system_id: 1,
            link: LinkStats::default(),
        };
        for (id, _) in BUILDERS {
            let id = *id;
            let m = build(id, &c).unwrap_or_else(|| panic!("{id} not built"));
            assert_eq!(m.message_id(), id, "{}", m.message_name());
        }
        assert!(
            build(ORBIT_EXECUTION_STATUS_DATA::ID, &c).is_none(),
            "only while orbiting"
        );
        for (id, _) in super::super::streams::DEFAULT_RATES {
            assert!(
                producible().any(|p| p == *id),
                "{id} streamed but not producible"
            );
        }
        assert!(build(9999, &c).is_none());
    }
}
