//! The long real-time checks, in one test binary so that they run side by side: the vehicle's
//! clock does not drift over 30 s; the offboard flies the rectangle in real time at 100 Hz and
//! at `--speed 10` (in the vehicle's time), and over a lossy link; at `--speed 10` simulated
//! time, the streams and the offboard-loss failsafe all run ten times as fast.
//!
//! What holds on a busy machine is asserted here: the flights land, stay stable, take the
//! control periods they should, and measure their jitter. How close a real-time flight comes to
//! lockstep depends on the machine's load (its jitter is the plant's), so those ratios are the
//! `realtime_flight` benchmark's (`cargo bench -p tests --bench realtime_flight`).

use anyhow::Result;
use mavlink::dialects::common::*;
use offboard::fly::{fly, FlyConfig};
use protocol::connection::Address;
use std::time::Duration;
use tests::*;
use tokio::time::{sleep, timeout, Instant};

const S: Duration = Duration::from_secs(1);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_time_does_not_drift_over_30_s() -> Result<()> {
    let v = spawn_vehicle(|_| {}).await?;
    let mut g = Gcs::connect(v.addr).await?;
    // Simulated time as the vehicle reports it, against our steady clock.
    let first = g.wait_for(2 * S, |m| match m {
        MavMessage::ODOMETRY(o) => Some(o.time_usec),
        _ => None,
    });
    let first = first.await?;
    let t0 = Instant::now();
    sleep(30 * S).await;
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
        "30 s real time: simulated {sim:.3} s over {wall:.3} s wall ({:+.3} %)",
        drift * 100.0
    );
    assert!(drift.abs() < 0.005, "simulated {sim:.3} s in {wall:.3} s");
    let summary = v.stop().await?;
    assert_eq!(summary.counters.reanchors, 0);
    Ok(())
}

/// Seconds of the rectangle the real-time flights fly (after their 8 s climb).
const DURATION: f64 = 10.0;

/// The median spacing of the samples' (simulated) times, s.
fn median_spacing(r: &offboard::fly::FlightReport) -> f64 {
    let mut d: Vec<f64> = r.samples.windows(2).map(|w| w[1].t - w[0].t).collect();
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_time_flights_at_100_hz_and_at_speed_ten_land_in_the_vehicle_s_time() -> Result<()> {
    let v = spawn_vehicle(|c| c.lockstep = true).await?;
    let mut lock = FlyConfig::new(Address::UdpOut(v.addr));
    let h = lock.controller.h;
    lock.lockstep = true;
    lock.duration = Some(DURATION);
    let lock = fly_within(lock, 300 * S).await??;
    v.stop().await?;
    for speed in [1.0, 10.0] {
        let v = spawn_vehicle(|c| c.settings.simulation.speed = speed).await?;
        let mut c = FlyConfig::new(Address::UdpOut(v.addr));
        c.duration = Some(DURATION);
        let rt = fly_within(c, 200 * S).await??;
        v.stop().await?;
        let (p50, p99) = rt.jitter_ms.expect("jitter measured in real time");
        println!(
            "--speed {speed}: rms {:.4} m (lockstep {:.4} m), control period jitter p50 {p50:.3} ms, p99 {p99:.3} ms of simulated time, wall {:.1} s",
            rt.figures.pos_rms_m, lock.figures.pos_rms_m, rt.wall_s
        );
        assert!(rt.landed && rt.figures.stable, "--speed {speed}");
        // Periods of the vehicle's time: the offboard took its SIM_SPEED and ticked in it.
        let spacing = median_spacing(&rt);
        assert!(
            (spacing - h).abs() < 0.2 * h,
            "--speed {speed}: samples {spacing} s apart, h = {h} s"
        );
        assert!(p50.is_finite() && p50 >= 0.0 && p99 >= p50, "{p50} {p99}");
        // The same simulated duration as lockstep, give or take the periods a late tick skips.
        let n = rt.samples.len() as f64;
        let want = lock.samples.len() as f64;
        assert!(
            (n - want).abs() <= 0.2 * want,
            "{n} samples, lockstep {want}"
        );
    }
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_time_rectangle_over_10_percent_loss_and_jitter_lands_stable() -> Result<()> {
    use tests::impair::{proxy, Impairment};
    let v = spawn_vehicle(|_| {}).await?;
    let link = Impairment::lossy(0.10, Duration::from_millis(5));
    let p = proxy(v.addr, link, link, 10).await?;
    let mut c = FlyConfig::new(Address::UdpOut(p.addr));
    c.duration = Some(DURATION);
    let r = timeout(200 * S, fly(c, std::future::pending::<()>())).await??;
    v.stop().await?;
    println!(
        "10 % loss each way, 0-5 ms jitter, real time: rms {:.4} m, max {:.4} m, landed {}",
        r.figures.pos_rms_m, r.figures.pos_max_m, r.landed
    );
    assert!(r.landed && r.figures.stable);
    let dropped = p.up.dropped.load(std::sync::atomic::Ordering::Relaxed)
        + p.down.dropped.load(std::sync::atomic::Ordering::Relaxed);
    assert!(dropped > 100, "the proxy dropped {dropped}");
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
/// What a ground station counts at `--speed 10` over 20 s of wall time.
#[derive(Default)]
struct Counted {
    first_us: Option<u64>,
    last_us: u64,
    heartbeats: u64,
    odometry: u64,
}

async fn count_for(g: &mut Gcs, wall: Duration) -> Result<(Counted, f64)> {
    let mut c = Counted::default();
    let t0 = Instant::now();
    while t0.elapsed() < wall {
        let r = g.next(S).await?;
        match r.message {
            MavMessage::ODOMETRY(o) => {
                c.first_us.get_or_insert(o.time_usec);
                c.last_us = o.time_usec;
                c.odometry += 1;
            }
            MavMessage::HEARTBEAT(_) if r.sender() == (1, 1) && c.first_us.is_some() => {
                c.heartbeats += 1;
            }
            _ => {}
        }
    }
    Ok((c, t0.elapsed().as_secs_f64()))
}

/// The newest simulated time the vehicle reported, s (from its ODOMETRY).
fn newest(m: &MavMessage, t: &mut f64) {
    if let MavMessage::ODOMETRY(o) = m {
        *t = o.time_usec as f64 * 1e-6;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn at_speed_ten_time_streams_and_the_offboard_failsafe_run_ten_times_as_fast() -> Result<()> {
    let v = spawn_vehicle(|c| c.settings.simulation.speed = 10.0).await?;
    let mut g = Gcs::connect(v.addr).await?;
    let (c, wall) = count_for(&mut g, 20 * S).await?;
    let sim = (c.last_us - c.first_us.unwrap_or(c.last_us)) as f64 * 1e-6;
    let (heartbeat_hz, odometry_hz) = (c.heartbeats as f64 / sim, c.odometry as f64 / sim);
    println!(
        "--speed 10: {sim:.2} s simulated in {wall:.2} s ({:.4}x); HEARTBEAT {heartbeat_hz:.4} Hz, \
         ODOMETRY {odometry_hz:.3} Hz of simulated time",
        sim / wall
    );
    assert!(
        (sim / wall / 10.0 - 1.0).abs() < 0.01,
        "{sim} s in {wall} s"
    );
    assert!(
        (heartbeat_hz - 1.0).abs() < 0.02,
        "HEARTBEAT {heartbeat_hz} Hz"
    );
    assert!(
        (odometry_hz / 100.0 - 1.0).abs() < 0.02,
        "ODOMETRY {odometry_hz} Hz"
    );
    // OFFBOARD on a stream of setpoints, then silence: LOITER 1 s of simulated time later.
    // When the last setpoint left is read off the vehicle's clock, as NTP does: of every
    // ODOMETRY, (10 x our time - its stamp) is the clocks' offset plus how late we read it, so
    // the smallest is the offset, whatever a busy machine delays.
    let mut t = 0.0;
    let streaming = Instant::now();
    let mut offset = f64::INFINITY;
    let mut asked = false;
    while streaming.elapsed() < Duration::from_millis(800) {
        g.send(&position_target(0.0, 0.0, 0.0));
        if !asked && streaming.elapsed() > Duration::from_millis(300) {
            asked = true;
            assert_eq!(
                g.set_mode(protocol::mode::FlightMode::Offboard).await?,
                MavResult::MAV_RESULT_ACCEPTED
            );
        }
        if let Ok(r) = g.next(Duration::from_millis(10)).await {
            newest(&r.message, &mut t);
            if matches!(r.message, MavMessage::ODOMETRY(_)) {
                offset = offset.min(10.0 * streaming.elapsed().as_secs_f64() - t);
            }
        }
    }
    let stopped = 10.0 * streaming.elapsed().as_secs_f64() - offset;
    let mut fired = None;
    while fired.is_none() && streaming.elapsed() < 5 * S {
        let r = g.next(S).await?;
        newest(&r.message, &mut t);
        if let MavMessage::HEARTBEAT(h) = &r.message {
            if h.custom_mode == protocol::mode::FlightMode::Loiter.custom_mode() {
                fired = Some(t);
            }
        }
    }
    let after = fired.expect("LOITER within 5 s of wall time") - stopped;
    println!("offboard-loss failsafe {after:.3} s of simulated time after the last setpoint");
    // The failsafe is checked at the plant's 40 ms wake-ups (4 ms of wall time here), and
    // its HEARTBEAT is timed by the ODOMETRY read before it: within a wake-up either side.
    assert!(
        (0.9..1.15).contains(&after),
        "{after} s (COM_OF_LOSS_T 1 s)"
    );
    v.stop().await?;
    Ok(())
}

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
