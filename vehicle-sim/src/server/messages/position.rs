//! Where the vehicle is and how it points: ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED,
//! GLOBAL_POSITION_INT, ATTITUDE_TARGET, HOME_POSITION, ODOMETRY.

use super::Context;
use mavlink::dialects::common::*;
use protocol::frames;
use std::f64::consts::PI;

pub(super) fn attitude(c: &Context) -> MavMessage {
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

pub(super) fn attitude_quaternion(c: &Context) -> MavMessage {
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

pub(super) fn local_position_ned(c: &Context) -> MavMessage {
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
pub(super) fn cm_s(v: f64) -> i16 {
    (v * 100.0).round().clamp(-32768.0, 32767.0) as i16
}

/// An angle as centidegrees in [0, 36000), as headings and courses travel.
pub(super) fn centidegrees(angle: f64) -> u16 {
    ((angle.rem_euclid(2.0 * PI).to_degrees() * 100.0).round() as u32 % 36_000) as u16
}

pub(super) fn global_position_int(c: &Context) -> MavMessage {
    let (p, v) = (c.position_ned(), c.velocity_ned());
    let (lat, lon, alt) = c.global_int();
    let yaw = frames::euler_zyx(&c.attitude_ned()).z;
    MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
        time_boot_ms: c.time_ms(),
        lat,
        lon,
        alt,
        relative_alt: frames::metres_to_mm(-p.z),
        vx: cm_s(v.x),
        vy: cm_s(v.y),
        vz: cm_s(v.z),
        hdg: centidegrees(yaw),
    })
}

pub(super) fn attitude_target(c: &Context) -> MavMessage {
    let v = c.vehicle;
    let t_max = v.sim.airframe().max_thrust();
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

pub(super) fn home_position(c: &Context) -> MavMessage {
    let home = c.home.origin_int();
    MavMessage::HOME_POSITION(HOME_POSITION_DATA {
        latitude: home.0,
        longitude: home.1,
        altitude: home.2,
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

/// PX4's convention: pose in LOCAL_NED, twist (velocity, rates) in BODY_FRD.
pub(super) fn odometry(c: &Context) -> MavMessage {
    let v = c.vehicle;
    MavMessage::ODOMETRY(protocol::state::to_odometry(&v.measured()))
}
