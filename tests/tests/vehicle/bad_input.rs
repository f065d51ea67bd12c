//! Garbage and corrupted frames: counted, never obeyed, never fatal.

use anyhow::Result;
use mavlink::dialects::common::*;
use tests::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn survives_garbage_and_corrupted_frames() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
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
        // Pace the burst so the kernel's socket buffer (not the vehicle) never drops any:
        // every datagram sent must be counted.
        if i % 100 == 0 {
            tokio::time::sleep(std::time::Duration::from_millis(1)).await;
        }
    }
    let good = g.link.encode(&attitude_target(0.0, 0.0, 0.0, 0.4));
    for i in 0..1000 {
        let mut f = good.clone();
        let k = 1 + (next() as usize % (f.len() - 1));
        f[k] ^= 1 + (next() % 255) as u8;
        g.send_raw(&f);
        if i % 100 == 0 {
            tokio::time::sleep(std::time::Duration::from_millis(1)).await;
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_command_hidden_inside_a_bad_checksum_frame_is_never_obeyed() -> Result<()> {
    use mavlink::dialects::common::*;
    let (v, mut g) = vehicle_and_gcs().await?;
    let arm = g.link.encode(&command_long(
        1,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    let timesync = g.link.encode(&MavMessage::TIMESYNC(TIMESYNC_DATA {
        tc1: 0,
        ts1: 7,
        target_system: 1,
        target_component: 1,
    }));
    // A TUNNEL frame whose payload carries the valid frames, its checksum broken; then the same
    // bytes on a datagram of their own after a valid HEARTBEAT (so the datagram is not all bad).
    let mut payload = vec![0x55u8; 4];
    payload.extend_from_slice(&arm);
    payload.extend_from_slice(&timesync);
    payload.resize(200, 0x55);
    let h = mavlink::MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: 9,
    };
    let mut carrier = protocol::wire::encode_v2(h, 385, &payload);
    let n = carrier.len();
    carrier[n - 2] ^= 0x5a;
    for i in 0..200 {
        g.send_raw(&carrier);
        let mut d = g.link.encode(&gcs_heartbeat());
        d.extend_from_slice(&carrier);
        g.send_raw(&d);
        // Paced, so that the kernel's socket buffer drops few (on a loaded machine some go).
        if i % 10 == 0 {
            tokio::time::sleep(std::time::Duration::from_millis(1)).await;
        }
    }
    let answered = g
        .wait_for(std::time::Duration::from_millis(800), |m| match m {
            MavMessage::COMMAND_ACK(a) => Some(a.command),
            MavMessage::TIMESYNC(t) if t.ts1 == 7 => Some(MavCmd::MAV_CMD_REQUEST_MESSAGE),
            _ => None,
        })
        .await;
    assert!(
        answered.is_err(),
        "nothing inside the corrupted frame was answered: {answered:?}"
    );
    assert!(!g
        .heartbeat()
        .await?
        .base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
    let s = v.stop().await?;
    // Every carrier that reached the vehicle was rejected: the bare ones (bad datagrams) and the
    // ones after a HEARTBEAT (every valid frame but the GCS's own HEARTBEATs).
    let carriers_in = s.link.bad_datagrams + s.link.frames_in - g.heartbeats_sent;
    assert_eq!(s.link.rejected_frames, carriers_in, "{:?}", s.link);
    assert!(carriers_in >= 300, "most of the 400 arrived: {:?}", s.link);
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn out_of_range_sticks_and_follow_target_reports_are_rejected_counted_and_reported(
) -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    // x = 5000 is past MANUAL_CONTROL's -1000..1000.
    g.send(&MavMessage::MANUAL_CONTROL(MANUAL_CONTROL_DATA {
        x: 5000,
        y: 0,
        z: 500,
        r: 0,
        buttons: 0,
        target: 1,
        ..Default::default()
    }));
    let text = g
        .wait_for(2 * S, |m| match m {
            MavMessage::STATUSTEXT(t) => {
                let s = t.text.to_str().unwrap_or("").to_string();
                s.contains("rejected").then_some(s)
            }
            _ => None,
        })
        .await?;
    assert!(text.contains("sticks out of range"), "{text}");
    // A latitude of 100 deg.
    g.send(&MavMessage::FOLLOW_TARGET(FOLLOW_TARGET_DATA {
        lat: 1_000_000_000,
        lon: 0,
        ..Default::default()
    }));
    // For another system: not ours, not counted.
    g.send(&MavMessage::MANUAL_CONTROL(MANUAL_CONTROL_DATA {
        x: 5000,
        target: 42,
        ..Default::default()
    }));
    // A command's answer: everything sent before it has been handled.
    g.request_message(<HEARTBEAT_DATA as mavlink::MessageData>::ID)
        .await?;
    let s = v.stop().await?;
    assert_eq!(s.counters.setpoints_rejected, 2);
    assert_eq!(s.counters.foreign, 1);
    Ok(())
}
