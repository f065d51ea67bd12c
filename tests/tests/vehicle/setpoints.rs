//! Offboard setpoints of the three kinds, OFFBOARD entry, the loss failsafe, and malformed
//! setpoints rejected with the previous one in force.

use anyhow::Result;
use mavlink::dialects::common::*;
use protocol::mode::FlightMode;
use protocol::Airframe;
use std::time::Duration;
use tests::*;
use tokio::time::{sleep, Instant};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn offboard_is_refused_without_a_prior_stream() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    g.arm().await?;
    assert_eq!(
        g.set_mode(FlightMode::Offboard).await?,
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED
    );
    // One setpoint makes the stream live (as MAVSDK does it), then OFFBOARD is accepted.
    g.send(&attitude_target(0.0, 0.0, 0.0, 0.3));
    assert_eq!(
        g.set_mode(FlightMode::Offboard).await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let hb = g.heartbeat().await?;
    assert_eq!(hb.custom_mode, FlightMode::Offboard.custom_mode());
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hover_through_set_attitude_target_holds_2_m() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    g.take_off_on_attitude().await?;
    let start = Instant::now();
    let mut worst: f32 = 0.0;
    while start.elapsed() < 3 * S {
        let p = g.fly_attitude(0.1, 2.0, (0.0, 0.0, 0.0)).await?;
        worst = worst.max((-p.z - 2.0).abs());
    }
    assert!(worst < 0.1, "altitude error {worst} m");
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn roll_right_moves_east_pitch_down_moves_north() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    g.take_off_on_attitude().await?;
    let p0 = g.local_position().await?;
    let p1 = g
        .fly_attitude(2.0, 2.0, (10f64.to_radians(), 0.0, 0.0))
        .await?;
    assert!(
        p1.vy > 0.5 && p1.y > p0.y + 0.5,
        "roll +10 deg: east velocity {} m/s",
        p1.vy
    );
    assert!(
        p1.vx.abs() < 0.3 * p1.vy.abs(),
        "little north motion: {}",
        p1.vx
    );
    // Level out, then pitch nose down.
    g.fly_attitude(2.0, 2.0, (-10f64.to_radians(), 0.0, 0.0))
        .await?;
    let p2 = g.local_position().await?;
    let p3 = g
        .fly_attitude(2.0, 2.0, (0.0, -10f64.to_radians(), 0.0))
        .await?;
    assert!(
        p3.vx > 0.5 && p3.x > p2.x + 0.5,
        "pitch -10 deg: north velocity {} m/s",
        p3.vx
    );
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hil_actuator_controls_at_hover_speed_hold_altitude() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    // Climb on the onboard loops first (TAKEOFF to 2.5 m), then hand over to rotor speeds.
    g.arm().await?;
    assert_eq!(g.takeoff(f32::NAN).await?, MavResult::MAV_RESULT_ACCEPTED);
    sleep(5 * S).await;
    // Five seconds unread: the socket buffer is full of telemetry, and an ACK arriving now
    // could be dropped by the kernel. Read the backlog first.
    g.drain().await;
    let a = Airframe::table1();
    let hover = a.hover_rotor_speed() / a.rotor_speed_max;
    g.send(&rotor_controls(hover as f32));
    assert_eq!(
        g.set_mode(FlightMode::Offboard).await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    // Keep streaming while watching position and mode.
    let mut first = None;
    let mut last = None;
    let mut mode = 0;
    let start = Instant::now();
    while start.elapsed() < 3 * S {
        g.send(&rotor_controls(hover as f32));
        let tick = Instant::now() + Duration::from_millis(20);
        while let Ok(r) = g.next(tick.saturating_duration_since(Instant::now())).await {
            match r.message {
                MavMessage::LOCAL_POSITION_NED(p) if start.elapsed() > S => {
                    first.get_or_insert(p.z);
                    last = Some(p.z);
                }
                MavMessage::HEARTBEAT(h) => mode = h.custom_mode,
                _ => {}
            }
        }
    }
    let (z0, z1) = (first.expect("positions"), last.expect("positions"));
    assert!(
        (z1 - z0).abs() < 0.15,
        "altitude change {} m over 2 s (NED z {z0} -> {z1})",
        z1 - z0
    );
    assert!(z1 < -1.5, "still up: {z1}");
    assert_eq!(mode, FlightMode::Offboard.custom_mode(), "still OFFBOARD");
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_position_setpoint_is_reached_within_0_2_m() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    g.arm().await?;
    let target = position_target(3.0, -2.0, -2.5);
    g.send(&target);
    assert_eq!(
        g.set_mode(FlightMode::Offboard).await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let start = Instant::now();
    while start.elapsed() < 10 * S {
        g.send(&target);
        sleep(Duration::from_millis(50)).await;
    }
    g.drain().await;
    let p = g.local_position().await?;
    let err = ((p.x - 3.0).powi(2) + (p.y + 2.0).powi(2) + (p.z + 2.5).powi(2)).sqrt();
    assert!(
        err < 0.2,
        "position error {err} m at ({}, {}, {})",
        p.x,
        p.y,
        p.z
    );
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn setpoint_loss_switches_to_loiter_in_time_and_does_not_fall() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    g.take_off_on_attitude().await?;
    let p0 = g.local_position().await?;
    // Stop streaming now. The span is timed on the vehicle's clock: a command sent after the
    // last setpoint is answered after it, so the ODOMETRY read before its ACK is stamped no
    // earlier than that setpoint's arrival, less one 10 ms period.
    let r = g
        .command(
            MavCmd::MAV_CMD_REQUEST_MESSAGE,
            [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await?;
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED, "AUTOPILOT_VERSION");
    let t0 = g.vehicle_time().expect("ODOMETRY before the ACK");
    let hb = g
        .wait_for(3 * S, |m| match m {
            MavMessage::HEARTBEAT(h) if h.custom_mode != FlightMode::Offboard.custom_mode() => {
                Some(h.clone())
            }
            _ => None,
        })
        .await?;
    let waited = g.vehicle_time().expect("ODOMETRY") - t0;
    assert_eq!(hb.custom_mode, FlightMode::Loiter.custom_mode(), "LOITER");
    assert!(waited < 1.0 + 0.2, "failsafe after {waited:.3} s");
    assert!(waited > 0.8, "not before COM_OF_LOSS_T: {waited:.3} s");
    sleep(3 * S).await;
    g.drain().await;
    let p1 = g.local_position().await?;
    assert!(
        (p1.z - p0.z).abs() < 0.3,
        "held altitude: {} -> {}",
        p0.z,
        p1.z
    );
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn garbage_setpoints_are_rejected_and_the_previous_one_stays() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    g.take_off_on_attitude().await?;
    g.drain().await;
    let mut bad = Vec::new();
    let mut m = attitude_target(0.0, 0.0, 0.0, 0.4);
    if let MavMessage::SET_ATTITUDE_TARGET(d) = &mut m {
        d.q = [f32::NAN, 0.0, 0.0, 0.0];
    }
    bad.push(m);
    let mut m = attitude_target(0.0, 0.0, 0.0, 0.4);
    if let MavMessage::SET_ATTITUDE_TARGET(d) = &mut m {
        d.q = [0.0; 4];
    }
    bad.push(m);
    bad.push(attitude_target(0.0, 0.0, 0.0, 5.0));
    // Interleave the bad ones with the test-side altitude loop for 2 s.
    let start = Instant::now();
    let mut i = 0;
    while start.elapsed() < 2 * S {
        g.send(&bad[i % bad.len()]);
        i += 1;
        g.fly_attitude(0.05, 2.0, (0.0, 0.0, 0.0)).await?;
    }
    // Rejections are reported by STATUSTEXT, rate limited to one a second: over the 2 s of
    // bad setpoints (and the climb before them, which had none) at least one, at most three.
    let reports = g
        .texts
        .iter()
        .filter(|t| t.contains("setpoint(s) rejected"))
        .count();
    assert!(
        (1..=3).contains(&reports),
        "{reports} reports: {:?}",
        g.texts
    );
    let p = g.local_position().await?;
    assert!(
        (-p.z - 2.0).abs() < 0.15,
        "flew on the good setpoints: z = {}",
        -p.z
    );
    let summary = v.stop().await?;
    assert!(
        summary.counters.setpoints_rejected >= 30,
        "{}",
        summary.counters.setpoints_rejected
    );
    Ok(())
}
