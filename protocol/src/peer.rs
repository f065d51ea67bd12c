//! Messages any MAVLink peer that is not an autopilot sends (a ground station, an offboard
//! computer, a test): its HEARTBEAT and COMMAND_LONG, built field by field (a `Default` of a
//! bitflags field is its first flag in `mavlink` 0.21: DESIGN.md, pitfalls).

use mavlink::dialects::common::{
    MavAutopilot, MavCmd, MavMessage, MavModeFlag, MavState, MavType, COMMAND_LONG_DATA,
    HEARTBEAT_DATA,
};

/// The HEARTBEAT of a peer of type `mavtype` (GCS, onboard controller): no autopilot, no mode.
pub fn heartbeat(mavtype: MavType) -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// COMMAND_LONG `command` with param1..param7 to `(system, component)`; `confirmation` counts
/// retransmissions (0 for the first).
pub fn command_long(
    target: (u8, u8),
    command: MavCmd,
    params: [f32; 7],
    confirmation: u8,
) -> MavMessage {
    let [param1, param2, param3, param4, param5, param6, param7] = params;
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1,
        param2,
        param3,
        param4,
        param5,
        param6,
        param7,
        command,
        target_system: target.0,
        target_component: target.1,
        confirmation,
    })
}

/// param1..param7 of a COMMAND_LONG.
pub fn command_params(m: &COMMAND_LONG_DATA) -> [f32; 7] {
    [
        m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_command_keeps_its_parameters_in_order() {
        let p = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];
        let m = command_long((1, 190), MavCmd::MAV_CMD_DO_SET_MODE, p, 2);
        let MavMessage::COMMAND_LONG(c) = m else {
            panic!("not a COMMAND_LONG")
        };
        assert_eq!(command_params(&c), p);
        assert_eq!(
            (c.target_system, c.target_component, c.confirmation),
            (1, 190, 2)
        );
    }

    #[test]
    fn a_peer_heartbeat_is_no_autopilot_and_not_armed() {
        let MavMessage::HEARTBEAT(h) = heartbeat(MavType::MAV_TYPE_GCS) else {
            panic!("not a HEARTBEAT")
        };
        assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_INVALID);
        assert!(h.base_mode.is_empty(), "not SAFETY_ARMED (the pitfall)");
    }
}
