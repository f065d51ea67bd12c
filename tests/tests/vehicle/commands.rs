//! The command protocol: one COMMAND_ACK per command, arming, takeoff and landing, and
//! commands for other systems ignored.

use anyhow::Result;
use mavlink::dialects::common::*;
use protocol::mode::FlightMode;
use std::time::Duration;
use tests::*;
use tokio::time::timeout;
use vehicle_sim::Home;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn arm_disarm_acks_and_immediate_heartbeat() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    g.arm().await?;
    // The state change goes out at once, not on the next 1 Hz beat (measured on the vehicle's
    // clock, from the ACK to the HEARTBEAT).
    let t0 = g.vehicle_time().expect("ODOMETRY before the ACK");
    let hb = g
        .wait_for(S, |m| match m {
            MavMessage::HEARTBEAT(h)
                if h.base_mode
                    .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED) =>
            {
                Some(h.clone())
            }
            _ => None,
        })
        .await?;
    let after = g.vehicle_time().expect("ODOMETRY") - t0;
    assert!(
        after < 0.5,
        "HEARTBEAT {after} s of vehicle time after the ACK"
    );
    assert!(hb
        .base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED));
    let r = g
        .command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0; 7])
        .await?;
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unknown_command_is_unsupported_and_foreign_commands_are_ignored() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    let r = g
        .command(
            MavCmd::MAV_CMD_DO_SET_SERVO,
            [1.0, 1500.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await?;
    assert_eq!(r, MavResult::MAV_RESULT_UNSUPPORTED);
    // An arm command for system 42: no ACK, and we stay disarmed.
    let r = timeout(
        Duration::from_millis(800),
        g.command_to(
            42,
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
    )
    .await;
    assert!(
        matches!(r, Err(_) | Ok(Err(_))),
        "no ACK for another system: {r:?}"
    );
    let hb = g.heartbeat().await?;
    assert!(!hb
        .base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
    let summary = v.stop().await?;
    assert!(summary.counters.foreign >= 1);
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn takeoff_land_and_disarm_on_touchdown() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    assert_eq!(
        g.takeoff(f32::NAN).await?,
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        "disarmed"
    );
    g.arm().await?;
    assert_eq!(
        g.takeoff(Home::default().altitude as f32 + 3.0).await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let hb = g
        .wait_for(8 * S, |m| match m {
            MavMessage::HEARTBEAT(h) if h.custom_mode == FlightMode::Loiter.custom_mode() => {
                Some(h.clone())
            }
            _ => None,
        })
        .await?;
    assert_eq!(hb.system_status, MavState::MAV_STATE_ACTIVE);
    let p = g.local_position().await?;
    assert!(
        (-p.z - 3.0).abs() < 0.2,
        "takeoff altitude from AMSL param7: {}",
        -p.z
    );
    assert_eq!(
        g.command(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7]).await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let hb = g
        .wait_for(15 * S, |m| match m {
            MavMessage::HEARTBEAT(h)
                if !h
                    .base_mode
                    .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED) =>
            {
                Some(h.clone())
            }
            _ => None,
        })
        .await?;
    assert_eq!(hb.system_status, MavState::MAV_STATE_STANDBY);
    let st = g
        .wait_for(2 * S, |m| match m {
            MavMessage::EXTENDED_SYS_STATE(s) => Some(s.landed_state),
            _ => None,
        })
        .await?;
    assert_eq!(st, MavLandedState::MAV_LANDED_STATE_ON_GROUND);
    g.drain().await;
    assert_eq!(g.local_position().await?.z, 0.0);
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_command_for_us_is_answered_even_one_the_dialect_cannot_decode() -> Result<()> {
    let v = spawn_vehicle(|_| {}).await?;
    let sock = tokio::net::UdpSocket::bind("127.0.0.1:0").await?;
    let unsupported = MavResult::MAV_RESULT_UNSUPPORTED as u8;
    // 65000 and 42424: not in mavlink 0.21's MavCmd; 183 DO_SET_SERVO: known, not implemented.
    for (id, command) in [
        (76, 65000),
        (76, 42424),
        (75, 65000),
        (76, 183),
        (75, 42424),
    ] {
        sock.send_to(&raw_command(id, command, 1), v.addr).await?;
        let acks: Vec<_> = raw_acks(&sock, std::time::Duration::from_millis(700))
            .await
            .into_iter()
            .filter(|a| a.0 == command)
            .collect();
        assert_eq!(
            acks,
            vec![(command, unsupported)],
            "message {id}, command {command}: exactly one ACK"
        );
    }
    // For another system: no answer at all.
    sock.send_to(&raw_command(76, 65000, 42), v.addr).await?;
    assert!(raw_acks(&sock, std::time::Duration::from_millis(500))
        .await
        .iter()
        .all(|a| a.0 != 65000));
    let s = v.stop().await?;
    assert_eq!(s.counters.commands_unsupported, 4);
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_orbit_reports_its_execution_status_as_px4_does_and_only_while_orbiting() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    let status = |m: &MavMessage| match m {
        MavMessage::ORBIT_EXECUTION_STATUS(s) => Some(s.clone()),
        _ => None,
    };
    g.arm().await?;
    let home = Home::default();
    g.takeoff(home.altitude as f32 + 3.0).await?;
    g.wait_for(15 * S, |m| match m {
        MavMessage::LOCAL_POSITION_NED(p) if p.z < -2.8 => Some(()),
        _ => None,
    })
    .await?;
    assert!(
        g.wait_for(S, status).await.is_err(),
        "no ORBIT_EXECUTION_STATUS before an orbit"
    );
    // Radius 4 m, 1.5 m/s counter-clockwise (negative), around where it is, at its altitude.
    let orbit = [4.0, -1.5, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN];
    assert_eq!(
        g.command(MavCmd::MAV_CMD_DO_ORBIT, orbit).await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let s = g.wait_for(2 * S, status).await?;
    assert_eq!(s.radius, -4.0, "signed as DO_ORBIT's velocity");
    assert_eq!(s.frame, MavFrame::MAV_FRAME_GLOBAL);
    let (lat, lon) = (
        protocol::frames::e7_to_degrees(s.x),
        protocol::frames::e7_to_degrees(s.y),
    );
    let (north, east) = home.local(lat, lon);
    assert!(
        north.hypot(east) < 0.5,
        "centred above home: {north}, {east}"
    );
    assert!(
        (f64::from(s.z) - (home.altitude + 3.0)).abs() < 0.5,
        "altitude above mean sea level: {}",
        s.z
    );
    // PX4's rate: 5 Hz.
    let n = g
        .count(
            <ORBIT_EXECUTION_STATUS_DATA as mavlink::MessageData>::ID,
            2.0,
        )
        .await;
    assert!((8..=12).contains(&n), "{n} in 2 s");
    assert_eq!(
        g.set_mode(FlightMode::Loiter).await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    g.drain().await;
    assert!(
        g.wait_for(S, status).await.is_err(),
        "none once the orbit is over"
    );
    v.stop().await?;
    Ok(())
}
