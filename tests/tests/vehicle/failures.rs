//! MAV_CMD_INJECT_FAILURE over the link: refused with DENIED while SYS_FAILURE_EN is
//! 0, as PX4's MAVLink receiver does; taken when enabled, with the failure in what the vehicle
//! reports; what PX4 does not support is UNSUPPORTED; the parameter is INT32 on the wire.

use anyhow::Result;
use mavlink::dialects::common::*;
use tests::*;

const INJECT: MavCmd = MavCmd::MAV_CMD_INJECT_FAILURE;

fn inject(unit: f32, kind: f32, instance: f32) -> [f32; 7] {
    [unit, kind, instance, 0.0, 0.0, 0.0, 0.0]
}

async fn gps_fix(g: &mut Gcs) -> Result<(GpsFixType, u8)> {
    g.wait_for(3 * S, |m| match m {
        MavMessage::GPS_RAW_INT(r) => Some((r.fix_type, r.satellites_visible)),
        _ => None,
    })
    .await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn failure_injection_is_denied_when_disabled_and_reported_when_taken() -> Result<()> {
    let (_v, mut g) = vehicle_and_gcs().await?;
    g.send(&param_set("SYS_FAILURE_EN", 0.0));
    let echo = g
        .wait_for(2 * S, |m| match m {
            MavMessage::PARAM_VALUE(p) if p.param_id.to_str().ok() == Some("SYS_FAILURE_EN") => {
                Some(p.clone())
            }
            _ => None,
        })
        .await?;
    assert_eq!(echo.param_type, MavParamType::MAV_PARAM_TYPE_INT32);
    assert_eq!(param_number(&echo), 0.0);
    assert_eq!(
        g.command(INJECT, inject(4.0, 1.0, 0.0)).await?,
        MavResult::MAV_RESULT_DENIED
    );
    assert_eq!(
        gps_fix(&mut g).await?.0,
        GpsFixType::GPS_FIX_TYPE_3D_FIX,
        "nothing failed"
    );

    g.send(&param_set("SYS_FAILURE_EN", 1.0));
    g.wait_for(2 * S, |m| {
        matches!(m, MavMessage::PARAM_VALUE(p) if param_number(p) == 1.0).then_some(())
    })
    .await?;
    assert_eq!(
        g.command(INJECT, inject(4.0, 1.0, 0.0)).await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    g.wait_for(3 * S, |m| {
        matches!(m, MavMessage::GPS_RAW_INT(r) if r.fix_type == GpsFixType::GPS_FIX_TYPE_NO_GPS && r.satellites_visible == 0)
            .then_some(())
    })
    .await?;
    let sys = g
        .wait_for(3 * S, |m| match m {
            MavMessage::SYS_STATUS(s) => Some(s.clone()),
            _ => None,
        })
        .await?;
    assert!(!sys
        .onboard_control_sensors_health
        .contains(MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS));
    // A failed sensor refuses arming.
    assert_ne!(
        g.command(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        )
        .await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        g.command(INJECT, inject(4.0, 0.0, 0.0)).await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    g.wait_for(3 * S, |m| {
        matches!(m, MavMessage::GPS_RAW_INT(r) if r.fix_type == GpsFixType::GPS_FIX_TYPE_3D_FIX)
            .then_some(())
    })
    .await?;
    // Unsupported by PX4: a wrong baro, an airspeed sensor; unknown values are DENIED.
    assert_eq!(
        g.command(INJECT, inject(3.0, 4.0, 0.0)).await?,
        MavResult::MAV_RESULT_UNSUPPORTED
    );
    assert_eq!(
        g.command(INJECT, inject(8.0, 1.0, 0.0)).await?,
        MavResult::MAV_RESULT_UNSUPPORTED
    );
    assert_eq!(
        g.command(INJECT, inject(42.0, 1.0, 0.0)).await?,
        MavResult::MAV_RESULT_DENIED
    );
    Ok(())
}
