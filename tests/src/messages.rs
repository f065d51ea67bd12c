//! The messages the tests send, built as a ground station or an offboard program would build
//! them (HEARTBEAT, COMMAND_LONG, setpoints, parameters, mission items), and raw frames for what
//! the dialect cannot express.

use mavlink::dialects::common::*;

/// A ground station's HEARTBEAT.
pub fn gcs_heartbeat() -> MavMessage {
    protocol::peer::heartbeat(MavType::MAV_TYPE_GCS)
}

/// A COMMAND_LONG to component 1 of `target_system`.
pub fn command_long(target_system: u8, command: MavCmd, p: [f32; 7]) -> MavMessage {
    protocol::peer::command_long((target_system, 1), command, p, 0)
}

/// SET_ATTITUDE_TARGET from NED Euler angles (rad) and normalised thrust, rates ignored.
pub fn attitude_target(roll: f64, pitch: f64, yaw: f64, thrust: f32) -> MavMessage {
    let q = nalgebra::UnitQuaternion::from_euler_angles(roll, pitch, yaw);
    MavMessage::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
        time_boot_ms: 0,
        q: protocol::frames::quat_to_wire(&q),
        body_roll_rate: 0.0,
        body_pitch_rate: 0.0,
        body_yaw_rate: 0.0,
        thrust,
        target_system: 1,
        target_component: 1,
        type_mask: AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
            | AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
            | AttitudeTargetTypemask::ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE,
        thrust_body: [0.0; 3],
    })
}

/// PARAM_SET of a REAL32 parameter on system 1.
pub fn param_set(name: &str, value: f32) -> MavMessage {
    MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: value,
        target_system: 1,
        target_component: 1,
        param_id: name.into(),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    })
}

/// A PARAM_VALUE's number: INT32 bytewise (PX4's encoding, for its integer parameters), else the
/// float.
pub fn param_number(p: &PARAM_VALUE_DATA) -> f64 {
    match p.param_type {
        MavParamType::MAV_PARAM_TYPE_INT32 => {
            i32::from_le_bytes(p.param_value.to_le_bytes()) as f64
        }
        _ => p.param_value as f64,
    }
}

/// MISSION_COUNT of a plain mission to system 1.
pub fn mission_count(count: u16) -> MavMessage {
    MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count,
        target_system: 1,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    })
}

/// A mission item `north`, `east` m from the default home and `up` m above it, in MAVSDK's
/// frame (GLOBAL_RELATIVE_ALT_INT); `params` are param1..param4.
#[allow(deprecated)] // the *_INT frame is what MAVSDK and PX4 use
pub fn mission_item(
    seq: u16,
    command: MavCmd,
    params: [f32; 4],
    north: f64,
    east: f64,
    up: f32,
) -> MISSION_ITEM_INT_DATA {
    let (lat, lon) = vehicle_sim::home::Home::default().geodetic(north, east);
    MISSION_ITEM_INT_DATA {
        param1: params[0],
        param2: params[1],
        param3: params[2],
        param4: params[3],
        x: protocol::frames::degrees_to_e7(lat),
        y: protocol::frames::degrees_to_e7(lon),
        z: up,
        seq,
        command,
        target_system: 1,
        target_component: 1,
        frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        current: 0,
        autocontinue: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
    }
}

/// SET_POSITION_TARGET_LOCAL_NED holding a point (m, NED) facing north.
pub fn position_target(north: f32, east: f32, down: f32) -> MavMessage {
    use PositionTargetTypemask as M;
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: 0,
        x: north,
        y: east,
        z: down,
        vx: 0.0,
        vy: 0.0,
        vz: 0.0,
        afx: 0.0,
        afy: 0.0,
        afz: 0.0,
        yaw: 0.0,
        yaw_rate: 0.0,
        type_mask: M::POSITION_TARGET_TYPEMASK_VX_IGNORE
            | M::POSITION_TARGET_TYPEMASK_VY_IGNORE
            | M::POSITION_TARGET_TYPEMASK_VZ_IGNORE
            | M::POSITION_TARGET_TYPEMASK_AX_IGNORE
            | M::POSITION_TARGET_TYPEMASK_AY_IGNORE
            | M::POSITION_TARGET_TYPEMASK_AZ_IGNORE
            | M::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE,
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
    })
}

/// HIL_ACTUATOR_CONTROLS with the same normalised speed on the four rotors.
pub fn rotor_controls(u: f32) -> MavMessage {
    let mut controls = [0.0f32; 16];
    controls[..4].fill(u);
    MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
        time_usec: 0,
        flags: HilActuatorControlsFlags::empty(),
        controls,
        mode: MavModeFlag::empty(),
    })
}

/// COMMAND_LONG (76) or COMMAND_INT (75) carrying any command id, as raw bytes.
pub fn raw_command(message_id: u32, command: u16, target_system: u8) -> Vec<u8> {
    let mut p = [0u8; 35];
    p[28..30].copy_from_slice(&command.to_le_bytes());
    p[30] = target_system;
    p[31] = 1;
    let h = mavlink::MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: 0,
    };
    protocol::wire::encode_v2(h, message_id, &p)
}

/// The COMMAND_ACKs (command id, result) a raw socket receives within `wait`.
pub async fn raw_acks(sock: &tokio::net::UdpSocket, wait: std::time::Duration) -> Vec<(u16, u8)> {
    let mut acks = Vec::new();
    let mut buf = vec![0u8; 65536];
    let until = tokio::time::Instant::now() + wait;
    while let Ok(Ok((n, _))) = tokio::time::timeout_at(until, sock.recv_from(&mut buf)).await {
        for item in protocol::wire::scan_datagram(&buf[..n]) {
            if let protocol::wire::Item::Frame(f) = item {
                if f.message_id == 77 {
                    let p: [u8; 3] = f.payload_padded();
                    acks.push((u16::from_le_bytes([p[0], p[1]]), p[2]));
                }
            }
        }
    }
    acks
}
