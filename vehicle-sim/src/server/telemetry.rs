//! Telemetry messages built from the vehicle's state: frames converted by
//! `protocol::frames`, times in simulated time.

use crate::vehicle::Vehicle;
use mavlink::dialects::common::*;
use nalgebra::{UnitQuaternion, Vector3};
use protocol::frames;
use protocol::link::LinkStats;
use std::f64::consts::PI;

/// Where the local origin is on the Earth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Home {
    /// deg.
    pub latitude: f64,
    /// deg.
    pub longitude: f64,
    /// m above mean sea level.
    pub altitude: f64,
}

impl Default for Home {
    /// PX4 SITL's default home (Zurich).
    fn default() -> Self {
        Self {
            latitude: 47.397742,
            longitude: 8.545594,
            altitude: 488.0,
        }
    }
}

impl Home {
    /// Latitude and longitude (deg) of a local NED offset (m), flat-Earth.
    pub fn geodetic(&self, north: f64, east: f64) -> (f64, f64) {
        const R: f64 = 6_378_137.0;
        let lat = self.latitude + (north / R).to_degrees();
        let lon = self.longitude + (east / (R * self.latitude.to_radians().cos())).to_degrees();
        (lat, lon)
    }
}

/// Messages this vehicle can send, by id (streamed or on request).
pub const PRODUCIBLE: &[u32] = &[
    0,   // HEARTBEAT
    1,   // SYS_STATUS
    30,  // ATTITUDE
    31,  // ATTITUDE_QUATERNION
    32,  // LOCAL_POSITION_NED
    33,  // GLOBAL_POSITION_INT
    83,  // ATTITUDE_TARGET
    105, // HIGHRES_IMU
    148, // AUTOPILOT_VERSION
    242, // HOME_POSITION
    245, // EXTENDED_SYS_STATE
    291, // ESC_STATUS
    331, // ODOMETRY
];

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

fn time_ms(v: &Vehicle) -> u32 {
    (v.time() * 1e3).round() as u32
}
fn time_us(v: &Vehicle) -> u64 {
    (v.time() * 1e6).round() as u64
}

/// HEARTBEAT in PX4's encoding.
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

fn attitude_ned(v: &Vehicle) -> UnitQuaternion<f64> {
    frames::attitude_enu_flu_to_ned_frd(&v.plant.state.attitude)
}

/// Builds message `id`, if this vehicle produces it.
pub fn build(id: u32, c: &Context) -> Option<MavMessage> {
    let v = c.vehicle;
    let s = &v.plant.state;
    let p_ned = frames::enu_to_ned(&s.position);
    let v_ned = frames::enu_to_ned(&s.velocity);
    let rates = frames::flu_to_frd(&s.body_rates);
    Some(match id {
        0 => heartbeat(v),
        1 => {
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
            MavMessage::SYS_STATUS(SYS_STATUS_DATA {
                onboard_control_sensors_present: sensors,
                onboard_control_sensors_enabled: sensors,
                onboard_control_sensors_health: sensors,
                load: 0,
                voltage_battery: 16_200,
                current_battery: -1,
                drop_rate_comm: 0,
                errors_comm: c.link.bad_datagrams.min(u16::MAX as u64) as u16,
                errors_count1: 0,
                errors_count2: 0,
                errors_count3: 0,
                errors_count4: 0,
                battery_remaining: 100,
            })
        }
        30 => {
            let e = frames::euler_zyx(&attitude_ned(v));
            MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms: time_ms(v),
                roll: e.x as f32,
                pitch: e.y as f32,
                yaw: e.z as f32,
                rollspeed: rates.x as f32,
                pitchspeed: rates.y as f32,
                yawspeed: rates.z as f32,
            })
        }
        31 => {
            let q = frames::quat_to_wire(&attitude_ned(v));
            MavMessage::ATTITUDE_QUATERNION(ATTITUDE_QUATERNION_DATA {
                time_boot_ms: time_ms(v),
                q1: q[0],
                q2: q[1],
                q3: q[2],
                q4: q[3],
                rollspeed: rates.x as f32,
                pitchspeed: rates.y as f32,
                yawspeed: rates.z as f32,
            })
        }
        32 => MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: time_ms(v),
            x: p_ned.x as f32,
            y: p_ned.y as f32,
            z: p_ned.z as f32,
            vx: v_ned.x as f32,
            vy: v_ned.y as f32,
            vz: v_ned.z as f32,
        }),
        33 => {
            let (lat, lon) = c.home.geodetic(p_ned.x, p_ned.y);
            let yaw = frames::euler_zyx(&attitude_ned(v)).z;
            let hdg = (yaw.rem_euclid(2.0 * PI).to_degrees() * 100.0).round() as u32 % 36_000;
            MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                time_boot_ms: time_ms(v),
                lat: (lat * 1e7).round() as i32,
                lon: (lon * 1e7).round() as i32,
                alt: ((c.home.altitude - p_ned.z) * 1e3).round() as i32,
                relative_alt: (-p_ned.z * 1e3).round() as i32,
                vx: (v_ned.x * 100.0).round().clamp(-32768.0, 32767.0) as i16,
                vy: (v_ned.y * 100.0).round().clamp(-32768.0, 32767.0) as i16,
                vz: (v_ned.z * 100.0).round().clamp(-32768.0, 32767.0) as i16,
                hdg: hdg as u16,
            })
        }
        83 => {
            let t_max = v.plant.airframe.max_thrust();
            let (q, r, thrust, mask) = match v.attitude_target() {
                Some(t) => {
                    let q = t.attitude.map(|q| frames::attitude_enu_flu_to_ned_frd(&q));
                    let r = [
                        t.body_rates[0],
                        t.body_rates[1].map(|x| -x),
                        t.body_rates[2].map(|x| -x),
                    ];
                    let mut mask = AttitudeTargetTypemask::empty();
                    if q.is_none() {
                        mask |= AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE;
                    }
                    (
                        q.unwrap_or_else(|| attitude_ned(v)),
                        r,
                        t.thrust / t_max,
                        mask,
                    )
                }
                None => (
                    attitude_ned(v),
                    [None; 3],
                    0.0,
                    AttitudeTargetTypemask::empty(),
                ),
            };
            MavMessage::ATTITUDE_TARGET(ATTITUDE_TARGET_DATA {
                time_boot_ms: time_ms(v),
                q: frames::quat_to_wire(&q),
                body_roll_rate: r[0].unwrap_or(0.0) as f32,
                body_pitch_rate: r[1].unwrap_or(0.0) as f32,
                body_yaw_rate: r[2].unwrap_or(0.0) as f32,
                thrust: thrust as f32,
                type_mask: mask,
            })
        }
        105 => {
            let acc = frames::flu_to_frd(&v.specific_force());
            // Earth field (gauss) near Zurich, NED, seen in the body frame.
            let mag = attitude_ned(v).inverse() * Vector3::new(0.21, 0.015, 0.42);
            let alt = c.home.altitude + s.position.z;
            let pressure = 1013.25 * (1.0 - 2.25577e-5 * alt).powf(5.25588);
            MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
                time_usec: time_us(v),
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
                pressure_alt: alt as f32,
                temperature: 25.0,
                fields_updated: HighresImuUpdatedFlags::from_bits_truncate(0x1fff),
            })
        }
        148 => MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
            capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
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
        }),
        242 => MavMessage::HOME_POSITION(HOME_POSITION_DATA {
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
        }),
        245 => MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
            vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
            landed_state: v.landed_state(),
        }),
        291 => {
            let w = v.plant.state.rotor_speeds;
            let rpm = |x: f64| (x * 60.0 / (2.0 * PI)).round() as i32;
            MavMessage::ESC_STATUS(ESC_STATUS_DATA {
                time_usec: time_us(v),
                rpm: [rpm(w[0]), rpm(w[1]), rpm(w[2]), rpm(w[3])],
                voltage: [16.2; 4],
                current: [0.0; 4],
                index: 0,
            })
        }
        331 => {
            // PX4's convention: pose in LOCAL_NED, twist (velocity, rates) in BODY_FRD.
            let q = attitude_ned(v);
            let v_body = q.inverse() * v_ned;
            let mut pose_cov = [0.0f32; 21];
            pose_cov[0] = f32::NAN; // unknown covariance, as the spec asks
            let mut vel_cov = [0.0f32; 21];
            vel_cov[0] = f32::NAN;
            MavMessage::ODOMETRY(ODOMETRY_DATA {
                time_usec: time_us(v),
                x: p_ned.x as f32,
                y: p_ned.y as f32,
                z: p_ned.z as f32,
                q: frames::quat_to_wire(&q),
                vx: v_body.x as f32,
                vy: v_body.y as f32,
                vz: v_body.z as f32,
                rollspeed: rates.x as f32,
                pitchspeed: rates.y as f32,
                yawspeed: rates.z as f32,
                pose_covariance: pose_cov,
                velocity_covariance: vel_cov,
                frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
                child_frame_id: MavFrame::MAV_FRAME_BODY_FRD,
            })
        }
        _ => return None,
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
    })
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
        for &id in PRODUCIBLE {
            let m = build(id, &c).unwrap_or_else(|| panic!("{id} not built"));
            assert_eq!(m.message_id(), id, "{}", m.message_name());
        }
        for (id, _) in super::super::streams::DEFAULT_RATES {
            assert!(PRODUCIBLE.contains(id), "{id} streamed but not producible");
        }
    }

    #[test]
    fn geodetic_offsets() {
        let h = Home::default();
        let (lat, lon) = h.geodetic(111.32, 0.0);
        assert!((lat - h.latitude - 0.001).abs() < 2e-6, "{lat}");
        assert_eq!(lon, h.longitude);
        let (_, lon) = h.geodetic(0.0, 100.0);
        assert!(lon > h.longitude);
    }
}
