//! The vehicle's state and health: HEARTBEAT, SYS_STATUS, EXTENDED_SYS_STATE,
//! AUTOPILOT_VERSION, BATTERY_STATUS, ESC_STATUS.

use super::Context;
use crate::vehicle::Vehicle;
use mavlink::dialects::common::*;
use protocol::units::rad_s_to_rpm;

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

pub(super) fn sys_status(c: &Context) -> MavMessage {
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
    let f = c.vehicle.sensor_faults();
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
    if c.vehicle.sim.battery_empty() {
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

/// The battery: cell voltages, current, charge drawn, remaining charge and time.
pub(super) fn battery_status(c: &Context) -> MavMessage {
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

pub(super) fn autopilot_version(c: &Context) -> MavMessage {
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

pub(super) fn extended_sys_state(c: &Context) -> MavMessage {
    MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
        vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
        landed_state: c.vehicle.landed_state(),
    })
}

pub(super) fn esc_status(c: &Context) -> MavMessage {
    let w = c.vehicle.sim.truth().rotor_speeds;
    let f = c.vehicle.motor_failures();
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
