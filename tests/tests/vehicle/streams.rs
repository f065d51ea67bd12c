//! Telemetry rates (paced by simulated time), SET_MESSAGE_INTERVAL, REQUEST_MESSAGE, TIMESYNC.

use anyhow::Result;
use mavlink::dialects::common::*;
use mavlink::MessageData;
use tests::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_50_hz_stream_delivers_50_per_second_and_intervals_change() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    g.drain().await;
    let n = g.count(LOCAL_POSITION_NED_DATA::ID, 3.0).await; // 50 Hz by default
    assert!((135..=165).contains(&n), "50 +/- 5 per second: {n} in 3 s");
    let r = g
        .set_message_interval(LOCAL_POSITION_NED_DATA::ID, 100_000.0)
        .await?;
    assert_eq!(r, MavResult::MAV_RESULT_ACCEPTED);
    g.drain().await;
    let n = g.count(LOCAL_POSITION_NED_DATA::ID, 3.0).await;
    assert!((27..=33).contains(&n), "10 Hz: {n} in 3 s");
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
