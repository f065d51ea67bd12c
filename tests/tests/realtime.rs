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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_time_rectangle_over_10_percent_loss_and_jitter_lands_within_1_5x_rms() -> Result<()> {
    use tests::impair::{proxy, Impairment};
    let clean_vehicle = spawn_vehicle(|c| c.lockstep = true).await?;
    let mut clean = FlyConfig::new(Address::UdpOut(clean_vehicle.addr));
    clean.lockstep = true;
    let clean = fly_within(clean, 120 * S).await??;
    clean_vehicle.stop().await?;

    let v = spawn_vehicle(|_| {}).await?;
    let link = Impairment::lossy(0.10, Duration::from_millis(5));
    let p = proxy(v.addr, link, link, 10).await?;
    let c = FlyConfig::new(Address::UdpOut(p.addr));
    let r = timeout(200 * S, fly(c, std::future::pending::<()>())).await??;
    v.stop().await?;
    let ratio = r.figures.pos_rms_m / clean.figures.pos_rms_m;
    println!(
        "10 % loss each way, 0-5 ms jitter, real time: rms {:.4} m (clean lockstep {:.4} m, {ratio:.3}x), max {:.4} m, landed {}",
        r.figures.pos_rms_m, clean.figures.pos_rms_m, r.figures.pos_max_m, r.landed
    );
    assert!(r.landed && r.figures.stable);
    assert!(ratio < 1.5, "{ratio}");
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_time_set_up_succeeds_over_10_percent_loss_on_every_seed() -> Result<()> {
    use tests::impair::{proxy, Impairment};
    let flights = (1..=4u64).map(|seed| async move {
        let v = spawn_vehicle(|_| {}).await?;
        let link = Impairment::lossy(0.10, Duration::from_millis(2));
        let p = proxy(v.addr, link, link, seed).await?;
        let mut c = FlyConfig::new(Address::UdpOut(p.addr));
        c.duration = Some(2.0);
        let r = timeout(120 * S, fly(c, std::future::pending::<()>())).await?;
        v.stop().await?;
        anyhow::Ok((seed, r))
    });
    for f in futures_join(flights).await {
        let (seed, r) = f?;
        match r {
            Ok(report) => assert!(report.landed, "seed {seed}: not landed"),
            Err(e) => panic!("seed {seed}: exit {}: {e:#}", e.exit_code()),
        }
    }
    Ok(())
}

/// Runs the futures side by side and returns their results in order.
async fn futures_join<F>(fs: impl Iterator<Item = F>) -> Vec<F::Output>
where
    F: std::future::Future + Send + 'static,
    F::Output: Send + 'static,
{
    let handles: Vec<_> = fs.map(tokio::spawn).collect();
    let mut out = Vec::new();
    for h in handles {
        out.push(h.await.expect("a flight task panicked"));
    }
    out
}
