//! Telemetry rates (paced by simulated time), SET_MESSAGE_INTERVAL, REQUEST_MESSAGE, TIMESYNC.

use anyhow::Result;
use mavlink::dialects::common::*;
use mavlink::MessageData;
use tests::*;

/// LOCAL_POSITION_NEDs stamped within 3 s of the vehicle's own time (from the first one heard):
/// the rate as the vehicle paces it, whatever the load on this machine does to arrivals.
async fn local_positions_in_3_s(g: &mut Gcs) -> usize {
    let mut stamps = Vec::new();
    let t0 = tokio::time::Instant::now();
    while t0.elapsed() < 10 * S {
        if let Ok(r) = g.next(S).await {
            if let MavMessage::LOCAL_POSITION_NED(p) = r.message {
                stamps.push(p.time_boot_ms);
                if p.time_boot_ms >= stamps[0] + 3000 {
                    break;
                }
            }
        }
    }
    stamps.iter().filter(|&&t| t < stamps[0] + 3000).count()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_50_hz_stream_delivers_50_per_second_and_intervals_change() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    g.drain().await;
    let n = local_positions_in_3_s(&mut g).await; // 50 Hz by default
    assert!((145..=155).contains(&n), "50 a second: {n} in 3 s");
    let r = g
        .set_message_interval(LOCAL_POSITION_NED_DATA::ID, 100_000.0)
        .await?;
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    g.drain().await;
    let n = local_positions_in_3_s(&mut g).await;
    assert!((29..=31).contains(&n), "10 Hz: {n} in 3 s");
    // A message we cannot produce: DENIED, still an ACK.
    let r = g.set_message_interval(WIND_COV_DATA::ID, 100_000.0).await?;
    assert_eq!(r, MavResult::MAV_RESULT_DENIED);
    // REQUEST_MESSAGE: AUTOPILOT_VERSION once.
    let r = g.request_message(AUTOPILOT_VERSION_DATA::ID).await?;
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
    g.send(&MavMessage::TIMESYNC(TIMESYNC_DATA {
        tc1: 0,
        ts1: 12345,
        target_system: 1,
        target_component: 1,
    }));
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

/// Frames per datagram and the ODOMETRY stamps of 1 s of the default streams at a listener.
async fn datagrams_for_a_second(batch: bool) -> Result<(Vec<usize>, Vec<u64>)> {
    let listener = tokio::net::UdpSocket::bind("127.0.0.1:0").await?;
    let to = listener.local_addr()?;
    let v = spawn_vehicle(|c| {
        c.remotes = vec![to];
        c.batch = batch;
    })
    .await?;
    let (mut per_datagram, mut stamps) = (Vec::new(), Vec::new());
    let mut buf = [0u8; 4096];
    let deadline = tokio::time::Instant::now() + S;
    while let Ok(r) = tokio::time::timeout_at(deadline, listener.recv_from(&mut buf)).await {
        let (len, _) = r?;
        let mut n = 0;
        for item in protocol::wire::scan_datagram(&buf[..len]) {
            if let protocol::wire::Item::Frame(f) = item {
                n += 1;
                if let Ok(MavMessage::ODOMETRY(o)) = f.decode() {
                    stamps.push(o.time_usec);
                }
            }
        }
        per_datagram.push(n);
    }
    v.stop().await?;
    Ok((per_datagram, stamps))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn batched_datagrams_carry_every_step_stamp_and_one_frame_mode_sends_one_each() -> Result<()>
{
    // Default: what one wake-up sends goes in one datagram; each message keeps its own step's
    // simulated time (ODOMETRY every 10 ms exactly, however the wake-ups fell).
    let (batched, stamps) = datagrams_for_a_second(true).await?;
    assert!(batched.iter().any(|&n| n > 1), "{batched:?}");
    assert!(stamps.len() >= 80, "{} ODOMETRY in 1 s", stamps.len());
    for w in stamps.windows(2) {
        assert_eq!(
            w[1] - w[0],
            10_000,
            "ODOMETRY 10 ms apart in simulated time: {stamps:?}"
        );
    }
    // --one-frame-per-datagram: one frame in every datagram, the same streams.
    let (single, stamps) = datagrams_for_a_second(false).await?;
    assert!(single.iter().all(|&n| n == 1), "{single:?}");
    assert!(stamps.len() >= 80, "{} ODOMETRY in 1 s", stamps.len());
    let frames = |v: &[usize]| v.iter().sum::<usize>();
    assert!(
        single.len() > 3 * batched.len(),
        "{} vs {} datagrams",
        single.len(),
        batched.len()
    );
    assert!(frames(&single).abs_diff(frames(&batched)) * 10 < frames(&batched));
    Ok(())
}
