//! Who the vehicle says it is: HEARTBEAT from system 1, component 1, as a PX4 quadrotor.

use anyhow::Result;
use mavlink::dialects::common::*;
use protocol::mode::FlightMode;
use tests::*;
use tokio::time::timeout;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn discovery_and_heartbeat_fields() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    let (hb, header) = {
        let r = timeout(3 * S, async {
            loop {
                let r = g.next(3 * S).await?;
                if let MavMessage::HEARTBEAT(h) = &r.message {
                    return anyhow::Ok((h.clone(), r.header));
                }
            }
        })
        .await??;
        r
    };
    assert_eq!(header.system_id, 1);
    assert_eq!(header.component_id, 1);
    assert_eq!(hb.mavtype, MavType::MAV_TYPE_QUADROTOR);
    assert_eq!(hb.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);
    assert!(hb
        .base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED));
    assert!(!hb
        .base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
    assert_eq!(
        hb.custom_mode,
        FlightMode::Loiter.custom_mode(),
        "AUTO.LOITER"
    );
    assert_eq!(hb.system_status, MavState::MAV_STATE_STANDBY);
    v.stop().await?;
    Ok(())
}
