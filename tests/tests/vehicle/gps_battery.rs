//! GPS_RAW_INT (a 3D fix where GLOBAL_POSITION_INT says the vehicle is), BATTERY_STATUS and
//! SYS_STATUS from the battery model, and the critical-battery failsafe (COM_LOW_BAT_ACT).

use anyhow::Result;
use mavlink::dialects::common::*;
use protocol::mode::FlightMode;
use tests::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn gps_fix_agrees_with_the_global_position_and_the_battery_is_full() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    g.take_off_on_attitude().await?;
    let gps = g
        .wait_for(2 * S, |m| match m {
            MavMessage::GPS_RAW_INT(p) => Some(p.clone()),
            _ => None,
        })
        .await?;
    let global = g
        .wait_for(2 * S, |m| match m {
            MavMessage::GLOBAL_POSITION_INT(p) => Some(p.clone()),
            _ => None,
        })
        .await?;
    assert_eq!(gps.fix_type, GpsFixType::GPS_FIX_TYPE_3D_FIX);
    assert!(gps.satellites_visible >= 6 && gps.eph < 200);
    // Within what 0.1 s of flight can move it (the two are not sent at the same instant).
    assert!(
        (gps.lat - global.lat).abs() < 20 && (gps.lon - global.lon).abs() < 20,
        "{gps:?} {global:?}"
    );
    assert!(
        (gps.alt - global.alt).abs() < 200,
        "mm: {} vs {}",
        gps.alt,
        global.alt
    );
    assert!(
        (global.relative_alt - 2000).abs() < 200,
        "2 m up: {}",
        global.relative_alt
    );

    let battery = g
        .wait_for(2 * S, |m| match m {
            MavMessage::BATTERY_STATUS(b) => Some(b.clone()),
            _ => None,
        })
        .await?;
    let volts: f64 = battery
        .voltages
        .iter()
        .filter(|&&mv| mv != u16::MAX)
        .map(|&mv| mv as f64 / 1e3)
        .sum();
    assert!(
        (11.5..12.6).contains(&volts),
        "a 3S pack under load: {volts} V"
    );
    assert!(
        battery.current_battery > 500,
        "hovering draws over 5 A: {} cA",
        battery.current_battery
    );
    assert!(
        battery.current_consumed > 0 && (95..=100).contains(&battery.battery_remaining),
        "{battery:?}"
    );
    assert_eq!(
        battery.charge_state,
        MavBatteryChargeState::MAV_BATTERY_CHARGE_STATE_OK
    );
    let s = g
        .wait_for(2 * S, |m| match m {
            MavMessage::SYS_STATUS(s) => Some(s.clone()),
            _ => None,
        })
        .await?;
    assert_eq!(s.battery_remaining, battery.battery_remaining);
    assert!((s.voltage_battery as f64 / 1e3 - volts).abs() < 0.1);
    let gps_bit = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS;
    assert!(s.onboard_control_sensors_health.contains(gps_bit));
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_critical_battery_lands_the_vehicle() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    // A 30 mAh pack lasts seconds at hover; COM_LOW_BAT_ACT 2: land when critical.
    for (name, value) in [("BAT1_CAPACITY", 30.0), ("COM_LOW_BAT_ACT", 2.0)] {
        g.send(&param_set(name, value));
        g.wait_for(2 * S, |m| {
            matches!(m, MavMessage::PARAM_VALUE(p) if param_number(p) == value as f64).then_some(())
        })
        .await?;
    }
    g.arm().await?;
    assert_eq!(g.takeoff(f32::NAN).await?, MavResult::MAV_RESULT_ACCEPTED);
    let hb = g
        .wait_for(20 * S, |m| match m {
            MavMessage::HEARTBEAT(h) if h.custom_mode == FlightMode::Land.custom_mode() => {
                Some(h.clone())
            }
            _ => None,
        })
        .await?;
    assert!(hb
        .base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
    assert!(
        g.texts.iter().any(|t| t.contains("Critical battery")),
        "said why: {:?}",
        g.texts
    );
    assert!(
        g.texts.iter().any(|t| t.contains("Low battery")),
        "warned first: {:?}",
        g.texts
    );
    v.stop().await?;
    Ok(())
}
