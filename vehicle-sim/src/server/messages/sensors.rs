//! What its sensors read: HIGHRES_IMU, GPS_RAW_INT (with the injected failures).

use super::position::centidegrees;
use super::Context;
use mavlink::dialects::common::*;
use nalgebra::Vector3;
use plant::sensors::{pressure_hpa, Fault};
use protocol::frames;

/// A simulated GPS: a steady 3D fix with 12 satellites from the simulator's receiver
/// ([`crate::simulator::Simulator::gps`]: the same fix HIL_GPS carries to PX4), with its
/// failures: off (no fix, no position: MAVLink's "no GPS"), stuck, or wrong.
pub(super) fn gps_raw_int(c: &Context) -> MavMessage {
    let (v, (lat, lon, alt), fix) = match c.vehicle.sim.gps() {
        Some(g) => {
            let (lat, lon, alt) = c.home.global_int(&frames::enu_to_ned(&g.position));
            let shift = frames::degrees_to_e7(g.offset_degrees);
            (
                frames::enu_to_ned(&g.velocity),
                (lat.saturating_add(shift), lon.saturating_add(shift), alt),
                (GpsFixType::GPS_FIX_TYPE_3D_FIX, 12),
            )
        }
        None => (
            Vector3::zeros(),
            (0, 0, 0),
            (GpsFixType::GPS_FIX_TYPE_NO_GPS, 0),
        ),
    };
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

pub(super) fn highres_imu(c: &Context) -> MavMessage {
    let f = c.vehicle.sensor_faults();
    // Each sensor reads now, or what it read when it stuck; one that is off reads nothing
    // (zeros, and its bits cleared from fields_updated).
    let imu = c.vehicle.sim.imu();
    let acc = imu.accel.unwrap_or_default();
    let rates = imu.gyro.unwrap_or_default();
    let mag = imu.mag.unwrap_or_default();
    let alt = c.home.altitude + imu.baro_height.unwrap_or(0.0);
    let pressure = imu.baro_height.map_or(0.0, |_| pressure_hpa(alt));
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
