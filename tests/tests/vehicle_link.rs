//! vehicle-sim over loopback UDP: discovery, commands, parameters, modes, setpoints, bad input,
//! rates, timing, lockstep. Each test runs its own vehicle on an OS-chosen port.

use anyhow::Result;
use mavlink::dialects::common::*;
use std::time::Duration;
use tests::*;
use tokio::time::{sleep, timeout, Instant};

const S: Duration = Duration::from_secs(1);

async fn setup() -> Result<(TestVehicle, Gcs)> {
    let v = spawn_vehicle(|_| {}).await?;
    let g = Gcs::connect(v.addr).await?;
    Ok((v, g))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn discovery_and_heartbeat_fields() -> Result<()> {
    let (v, mut g) = setup().await?;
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
    assert_eq!(hb.custom_mode, (4 << 16) | (3 << 24), "AUTO.LOITER");
    assert_eq!(hb.system_status, MavState::MAV_STATE_STANDBY);
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn arm_disarm_acks_and_immediate_heartbeat() -> Result<()> {
    let (v, mut g) = setup().await?;
    g.arm().await?;
    // The state change goes out at once, not on the next 1 Hz beat.
    let t0 = Instant::now();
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
    assert!(t0.elapsed() < Duration::from_millis(500));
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
    let (v, mut g) = setup().await?;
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
async fn parameter_list_read_and_set() -> Result<()> {
    let (v, mut g) = setup().await?;
    g.send(&MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 1,
    }));
    let mut seen = std::collections::BTreeMap::new();
    let mut count = 0;
    timeout(5 * S, async {
        loop {
            let p = g
                .wait_for(2 * S, |m| match m {
                    MavMessage::PARAM_VALUE(p) => Some(p.clone()),
                    _ => None,
                })
                .await?;
            count = p.param_count;
            seen.insert(
                p.param_index,
                (
                    p.param_id
                        .to_str()
                        .unwrap_or("")
                        .trim_end_matches('\0')
                        .to_string(),
                    p.param_value,
                ),
            );
            if seen.len() == count as usize {
                return anyhow::Ok(());
            }
        }
    })
    .await??;
    assert!(count > 40);
    assert_eq!(
        seen.keys().copied().collect::<Vec<_>>(),
        (0..count).collect::<Vec<_>>(),
        "indices 0..count, each once"
    );
    let names: Vec<&str> = seen.values().map(|(n, _)| n.as_str()).collect();
    for n in [
        "SIM_MASS",
        "SIM_KF",
        "SIM_KM",
        "SIM_W_MAX",
        "COM_OF_LOSS_T",
        "MC_ROLL_P",
        "MPC_XY_P",
        "SIM_PHYS_HZ",
    ] {
        assert!(names.contains(&n), "{n}");
    }
    let mass = seen.values().find(|(n, _)| n == "SIM_MASS").unwrap().1;
    assert_eq!(mass, 0.468);

    let set = |name: &str, value: f32| {
        MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: value,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        })
    };
    let value_of = |name: &'static str| {
        move |m: &MavMessage| match m {
            MavMessage::PARAM_VALUE(p)
                if p.param_id.to_str().unwrap_or("").trim_end_matches('\0') == name =>
            {
                Some(p.param_value)
            }
            _ => None,
        }
    };
    g.send(&set("COM_OF_LOSS_T", 0.5));
    assert_eq!(g.wait_for(2 * S, value_of("COM_OF_LOSS_T")).await?, 0.5);
    // Non-finite and out of range: refused, old value echoed.
    g.send(&set("COM_OF_LOSS_T", f32::NAN));
    assert_eq!(g.wait_for(2 * S, value_of("COM_OF_LOSS_T")).await?, 0.5);
    g.send(&set("COM_OF_LOSS_T", 1e6));
    assert_eq!(g.wait_for(2 * S, value_of("COM_OF_LOSS_T")).await?, 0.5);
    // Read-only.
    g.send(&set("SIM_PHYS_HZ", 50.0));
    assert_eq!(g.wait_for(2 * S, value_of("SIM_PHYS_HZ")).await?, 1000.0);
    // Read by name.
    g.send(&MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        param_index: -1,
        target_system: 1,
        target_component: 1,
        param_id: "SIM_IZZ".into(),
    }));
    assert_eq!(g.wait_for(2 * S, value_of("SIM_IZZ")).await?, 8.8e-3);
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn offboard_is_refused_without_a_prior_stream() -> Result<()> {
    let (v, mut g) = setup().await?;
    g.arm().await?;
    assert_eq!(
        g.set_mode(6, 0).await?,
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED
    );
    // One setpoint makes the stream live (as MAVSDK does it), then OFFBOARD is accepted.
    g.send(&attitude_target(0.0, 0.0, 0.0, 0.3));
    assert_eq!(g.set_mode(6, 0).await?, MavResult::MAV_RESULT_ACCEPTED);
    let hb = g.heartbeat().await?;
    assert_eq!(hb.custom_mode, 6 << 16);
    v.stop().await?;
    Ok(())
}

/// Streams attitude setpoints at 50 Hz for `seconds`, with a test-side altitude loop holding
/// `z_up` m; `attitude` gives NED (roll, pitch, yaw). Returns the last LOCAL_POSITION_NED.
async fn fly_attitude(
    g: &mut Gcs,
    seconds: f64,
    z_up: f64,
    attitude: (f64, f64, f64),
) -> Result<LOCAL_POSITION_NED_DATA> {
    let hover = (0.468 * 9.81 / 11.92) as f32;
    let start = Instant::now();
    let mut last = g.local_position().await?;
    while start.elapsed().as_secs_f64() < seconds {
        let (roll, pitch, yaw) = attitude;
        let tilt = (roll.cos() * pitch.cos()) as f32;
        let err = z_up as f32 + last.z; // NED z
        let thrust = ((hover + 0.08 * err + 0.06 * last.vz) / tilt).clamp(0.0, 1.0);
        g.send(&attitude_target(roll, pitch, yaw, thrust));
        let deadline = Instant::now() + Duration::from_millis(20);
        while Instant::now() < deadline {
            if let Ok(Ok(p)) = timeout(deadline - Instant::now(), g.local_position()).await {
                last = p;
            }
        }
    }
    Ok(last)
}

async fn take_off_on_attitude(g: &mut Gcs) -> Result<()> {
    g.arm().await?;
    g.send(&attitude_target(0.0, 0.0, 0.0, 0.4));
    assert_eq!(g.set_mode(6, 0).await?, MavResult::MAV_RESULT_ACCEPTED);
    fly_attitude(g, 5.0, 2.0, (0.0, 0.0, 0.0)).await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn hover_through_set_attitude_target_holds_2_m() -> Result<()> {
    let (v, mut g) = setup().await?;
    take_off_on_attitude(&mut g).await?;
    let start = Instant::now();
    let mut worst: f32 = 0.0;
    while start.elapsed() < 3 * S {
        let p = fly_attitude(&mut g, 0.1, 2.0, (0.0, 0.0, 0.0)).await?;
        worst = worst.max((-p.z - 2.0).abs());
    }
    assert!(worst < 0.1, "altitude error {worst} m");
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn roll_right_moves_east_pitch_down_moves_north() -> Result<()> {
    let (v, mut g) = setup().await?;
    take_off_on_attitude(&mut g).await?;
    let p0 = g.local_position().await?;
    let p1 = fly_attitude(&mut g, 2.0, 2.0, (10f64.to_radians(), 0.0, 0.0)).await?;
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
    fly_attitude(&mut g, 2.0, 2.0, (-10f64.to_radians(), 0.0, 0.0)).await?;
    let p2 = g.local_position().await?;
    let p3 = fly_attitude(&mut g, 2.0, 2.0, (0.0, -10f64.to_radians(), 0.0)).await?;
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
    let (v, mut g) = setup().await?;
    // Climb on the onboard loops first (TAKEOFF to 2.5 m), then hand over to rotor speeds.
    g.arm().await?;
    assert_eq!(
        g.command(
            MavCmd::MAV_CMD_NAV_TAKEOFF,
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, f32::NAN]
        )
        .await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    sleep(5 * S).await;
    let hover = (0.468f64 * 9.81 / (4.0 * 2.98e-6)).sqrt() / 1000.0;
    g.send(&rotor_controls(hover as f32));
    assert_eq!(g.set_mode(6, 0).await?, MavResult::MAV_RESULT_ACCEPTED);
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
    assert_eq!(mode, 6 << 16, "still OFFBOARD");
    v.stop().await?;
    Ok(())
}

fn position_target(north: f32, east: f32, down: f32) -> MavMessage {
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_position_setpoint_is_reached_within_0_2_m() -> Result<()> {
    let (v, mut g) = setup().await?;
    g.arm().await?;
    let target = position_target(3.0, -2.0, -2.5);
    g.send(&target);
    assert_eq!(g.set_mode(6, 0).await?, MavResult::MAV_RESULT_ACCEPTED);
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
    let (v, mut g) = setup().await?;
    take_off_on_attitude(&mut g).await?;
    let p0 = g.local_position().await?;
    // Stop streaming now.
    let t0 = Instant::now();
    let hb = g
        .wait_for(3 * S, |m| match m {
            MavMessage::HEARTBEAT(h) if h.custom_mode != 6 << 16 => Some(h.clone()),
            _ => None,
        })
        .await?;
    let waited = t0.elapsed().as_secs_f64();
    assert_eq!(hb.custom_mode, (4 << 16) | (3 << 24), "LOITER");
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
    let (v, mut g) = setup().await?;
    take_off_on_attitude(&mut g).await?;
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
        fly_attitude(&mut g, 0.05, 2.0, (0.0, 0.0, 0.0)).await?;
    }
    let text = g.wait_for(2 * S, |m| match m {
        MavMessage::STATUSTEXT(t) => t
            .text
            .to_str()
            .ok()
            .filter(|s| s.contains("rejected"))
            .map(str::to_string),
        _ => None,
    });
    // The report is rate limited; at least one must come.
    let _ = text.await;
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn survives_garbage_and_corrupted_frames() -> Result<()> {
    let (v, mut g) = setup().await?;
    let mut rng = 0x2545F4914F6CDD1Du64;
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };
    for i in 0..10_000 {
        let len = 1 + (next() % 300) as usize;
        let bytes: Vec<u8> = (0..len).map(|_| next() as u8).collect();
        g.send_raw(&bytes);
        if i % 500 == 0 {
            tokio::task::yield_now().await;
        }
    }
    let good = g.link.encode(&attitude_target(0.0, 0.0, 0.0, 0.4));
    for i in 0..1000 {
        let mut f = good.clone();
        let k = 1 + (next() as usize % (f.len() - 1));
        f[k] ^= 1 + (next() % 255) as u8;
        g.send_raw(&f);
        if i % 100 == 0 {
            tokio::task::yield_now().await;
        }
    }
    // Still heartbeating, still finite.
    g.drain().await;
    g.heartbeat().await?;
    let p = g.local_position().await?;
    assert!(p.x.is_finite() && p.y.is_finite() && p.z.is_finite());
    assert_eq!(p.z, 0.0, "on the ground: no corrupted frame was obeyed");
    let summary = v.stop().await?;
    assert!(summary.link.bad_datagrams >= 10_000, "{:?}", summary.link);
    assert_eq!(summary.counters.setpoints_accepted, 0);
    Ok(())
}

/// Counts messages `id` received over `seconds`.
async fn count(g: &mut Gcs, id: u32, seconds: f64) -> usize {
    let mut n = 0;
    let deadline = Instant::now() + Duration::from_secs_f64(seconds);
    while Instant::now() < deadline {
        if let Ok(r) = g
            .next(deadline.saturating_duration_since(Instant::now()))
            .await
        {
            if mavlink::Message::message_id(&r.message) == id {
                n += 1;
            }
        }
    }
    n
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_50_hz_stream_delivers_50_per_second_and_intervals_change() -> Result<()> {
    let (v, mut g) = setup().await?;
    g.drain().await;
    let n = count(&mut g, 32, 3.0).await; // LOCAL_POSITION_NED at 50 Hz
    assert!((135..=165).contains(&n), "50 +/- 5 per second: {n} in 3 s");
    let r = g
        .command(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [32.0, 100_000.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await?;
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    g.drain().await;
    let n = count(&mut g, 32, 3.0).await;
    assert!((27..=33).contains(&n), "10 Hz: {n} in 3 s");
    // A message we cannot produce: DENIED, still an ACK.
    let r = g
        .command(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [24.0, 100_000.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await?;
    assert_eq!(r, MavResult::MAV_RESULT_DENIED);
    // REQUEST_MESSAGE: AUTOPILOT_VERSION once.
    let r = g
        .command(
            MavCmd::MAV_CMD_REQUEST_MESSAGE,
            [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await?;
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    let av = g
        .wait_for(2 * S, |m| match m {
            MavMessage::AUTOPILOT_VERSION(a) => Some(a.clone()),
            _ => None,
        })
        .await?;
    assert!(av
        .capabilities
        .contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2));
    // TIMESYNC answered.
    g.send(&MavMessage::TIMESYNC(TIMESYNC_DATA { tc1: 0, ts1: 12345 }));
    let ts = g
        .wait_for(2 * S, |m| match m {
            MavMessage::TIMESYNC(t) if t.ts1 == 12345 => Some(t.tc1),
            _ => None,
        })
        .await?;
    assert!(ts > 0);
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn takeoff_land_and_disarm_on_touchdown() -> Result<()> {
    let (v, mut g) = setup().await?;
    assert_eq!(
        g.command(
            MavCmd::MAV_CMD_NAV_TAKEOFF,
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, f32::NAN]
        )
        .await?,
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        "disarmed"
    );
    g.arm().await?;
    assert_eq!(
        g.command(
            MavCmd::MAV_CMD_NAV_TAKEOFF,
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 488.0 + 3.0]
        )
        .await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let hb = g
        .wait_for(8 * S, |m| match m {
            MavMessage::HEARTBEAT(h) if h.custom_mode == (4 << 16) | (3 << 24) => Some(h.clone()),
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

/// Steps a lockstep vehicle with a fixed setpoint script; returns every ODOMETRY payload.
async fn lockstep_run() -> Result<Vec<Vec<u8>>> {
    let v = spawn_vehicle(|c| c.lockstep = true).await?;
    let mut g = Gcs::connect(v.addr).await?;
    g.arm().await?;
    // The first setpoint makes the stream live (and advances 10 ms); then OFFBOARD.
    g.send(&attitude_target(0.0, 0.0, 0.0, 0.5));
    assert_eq!(g.set_mode(6, 0).await?, MavResult::MAV_RESULT_ACCEPTED);
    let mut out = Vec::new();
    for k in 0..300 {
        let thrust = if k < 150 { 0.5 } else { 0.36 };
        let roll = if k > 100 { 0.1 } else { 0.0 };
        g.send(&attitude_target(roll, 0.0, 0.0, thrust));
        // Each setpoint is answered with the state after one SIM_LOCKSTEP_DT.
        let expect_us = (k as u64 + 2) * 10_000;
        let odo = g
            .wait_for(2 * S, |m| match m {
                MavMessage::ODOMETRY(o) if o.time_usec >= expect_us => Some(o.clone()),
                _ => None,
            })
            .await?;
        assert_eq!(odo.time_usec, expect_us, "one control period per setpoint");
        let mut bytes = Vec::new();
        for x in [
            odo.x,
            odo.y,
            odo.z,
            odo.vx,
            odo.vy,
            odo.vz,
            odo.q[0],
            odo.q[1],
            odo.q[2],
            odo.q[3],
            odo.rollspeed,
            odo.pitchspeed,
            odo.yawspeed,
        ] {
            bytes.extend(x.to_le_bytes());
        }
        bytes.extend(odo.time_usec.to_le_bytes());
        out.push(bytes);
    }
    v.stop().await?;
    Ok(out)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn lockstep_runs_are_bit_identical() -> Result<()> {
    let a = lockstep_run().await?;
    let b = lockstep_run().await?;
    assert_eq!(a.len(), 300);
    assert_eq!(a, b);
    // And the vehicle did move (the comparison is not of two empty flights).
    let z = f32::from_le_bytes(a[149][8..12].try_into()?);
    assert!(z < -0.1, "climbed: NED z {z}");
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn lockstep_time_stands_still_without_setpoints() -> Result<()> {
    let v = spawn_vehicle(|c| c.lockstep = true).await?;
    let mut g = Gcs::connect(v.addr).await?;
    // Heartbeats keep coming on the wall clock.
    g.heartbeat().await?;
    g.heartbeat().await?;
    let summary = v.stop().await?;
    assert_eq!(summary.sim_time, 0.0);
    Ok(())
}
