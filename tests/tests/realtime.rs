//! The two long real-time checks, in one test binary so that they run side by side: the
//! vehicle's clock does not drift over 60 s, and the offboard flies the rectangle in real time
//! at 100 Hz within 25 % of lockstep.

use anyhow::Result;
use mavlink::dialects::common::*;
use offboard::fly::{fly, FlyConfig, SetpointKind};
use protocol::connection::Address;
use std::time::Duration;
use tests::*;
use tokio::time::{sleep, timeout, Instant};

const S: Duration = Duration::from_secs(1);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_time_does_not_drift_over_60_s() -> Result<()> {
    let v = spawn_vehicle(|_| {}).await?;
    let mut g = Gcs::connect(v.addr).await?;
    // Simulated time as the vehicle reports it, against our steady clock.
    let first = g.wait_for(2 * S, |m| match m {
        MavMessage::ODOMETRY(o) => Some(o.time_usec),
        _ => None,
    });
    let first = first.await?;
    let t0 = Instant::now();
    sleep(60 * S).await;
    g.drain().await;
    let last = g
        .wait_for(2 * S, |m| match m {
            MavMessage::ODOMETRY(o) => Some(o.time_usec),
            _ => None,
        })
        .await?;
    let wall = t0.elapsed().as_secs_f64();
    let sim = (last - first) as f64 * 1e-6;
    let drift = (sim - wall) / wall;
    println!(
        "60 s real time: simulated {sim:.3} s over {wall:.3} s wall ({:+.3} %)",
        drift * 100.0
    );
    assert!(drift.abs() < 0.005, "simulated {sim:.3} s in {wall:.3} s");
    let summary = v.stop().await?;
    assert_eq!(summary.counters.reanchors, 0);
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_time_flight_at_100_hz_is_within_25_percent_of_lockstep() -> Result<()> {
    let v = spawn_vehicle(|c| c.lockstep = true).await?;
    let lock = timeout(
        Duration::from_secs(300),
        fly(
            FlyConfig {
                lockstep: true,
                setpoint: SetpointKind::RotorSpeed,
                ..FlyConfig::new(Address::UdpOut(v.addr))
            },
            std::future::pending::<()>(),
        ),
    )
    .await??;
    v.stop().await?;
    let v = spawn_vehicle(|_| {}).await?;
    let c = FlyConfig::new(Address::UdpOut(v.addr));
    let rt = timeout(
        Duration::from_secs(200),
        fly(c, std::future::pending::<()>()),
    )
    .await??;
    v.stop().await?;
    let (p50, p99) = rt.jitter_ms.expect("jitter measured in real time");
    println!(
        "real time: rms {:.4} m (lockstep {:.4} m), control period jitter p50 {p50:.3} ms, p99 {p99:.3} ms, wall {:.1} s",
        rt.figures.pos_rms_m, lock.figures.pos_rms_m, rt.wall_s
    );
    assert!(rt.landed && rt.figures.stable);
    assert!(
        ((rt.figures.pos_rms_m - lock.figures.pos_rms_m) / lock.figures.pos_rms_m).abs() < 0.25
    );
    assert!(p50 > 0.0 && p50 < 5.0, "p50 {p50} ms");
    Ok(())
}
