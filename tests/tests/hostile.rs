//! Hostile links: loss, delay, duplicates and reordering between the offboard and the vehicle
//! (through the seeded proxy of `tests::impair`), a flood of junk, a spray of spoofed peers.

use anyhow::Result;
use mavlink::dialects::common::*;
use offboard::fly::{FlyConfig, SetpointKind};
use protocol::connection::Address;
use std::time::Duration;
use tests::impair::{proxy, Impairment};
use tests::*;

fn lockstep(addr: std::net::SocketAddr) -> FlyConfig {
    let mut c = FlyConfig::new(Address::UdpOut(addr));
    c.setpoint = SetpointKind::RotorSpeed;
    c.lockstep = true;
    c
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn lockstep_over_5_percent_loss_flies_the_same_flight_as_a_clean_link() -> Result<()> {
    let clean_vehicle = spawn_vehicle(|c| c.lockstep = true).await?;
    let t0 = std::time::Instant::now();
    let clean = fly_within(lockstep(clean_vehicle.addr), 120 * S).await??;
    let clean_wall = t0.elapsed();
    clean_vehicle.stop().await?;

    let v = spawn_vehicle(|c| c.lockstep = true).await?;
    let lossy = Impairment {
        drop: 0.05,
        duplicate: 0.01,
        delay: Duration::ZERO,
        jitter: Duration::ZERO,
    };
    let p = proxy(v.addr, lossy, lossy, 5).await?;
    let t0 = std::time::Instant::now();
    let r = fly_within(lockstep(p.addr), 300 * S).await??;
    let lossy_wall = t0.elapsed();
    let s = v.stop().await?;
    let dropped = (
        p.up.dropped.load(std::sync::atomic::Ordering::Relaxed),
        p.down.dropped.load(std::sync::atomic::Ordering::Relaxed),
    );
    println!(
        "clean rms {:.6} max {:.6} ({clean_wall:?}); 5 % loss rms {:.6} max {:.6} ({lossy_wall:?}); dropped up/down {dropped:?}; repeats answered {}",
        clean.figures.pos_rms_m, clean.figures.pos_max_m, r.figures.pos_rms_m, r.figures.pos_max_m, s.counters.lockstep_repeats
    );
    assert!(r.landed && r.figures.stable);
    assert!(
        dropped.0 > 100 && dropped.1 > 100,
        "the link did lose datagrams: {dropped:?}"
    );
    assert!(
        s.counters.lockstep_repeats > 50,
        "resends were answered, not run twice"
    );
    assert_eq!(r.samples.len(), clean.samples.len());
    let within = |a: f64, b: f64| ((a - b) / b).abs() < 0.01;
    assert!(within(r.figures.pos_rms_m, clean.figures.pos_rms_m));
    assert!(within(r.figures.pos_max_m, clean.figures.pos_max_m));
    assert!(within(r.figures.tau_energy, clean.figures.tau_energy));
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_repeated_lockstep_setpoint_is_answered_again_without_advancing_time() -> Result<()> {
    let v = spawn_vehicle(|c| c.lockstep = true).await?;
    let mut g = Gcs::connect(v.addr).await?;
    let mut rotors = rotor_controls(0.0);
    if let MavMessage::HIL_ACTUATOR_CONTROLS(c) = &mut rotors {
        c.time_usec = 10_000;
    }
    g.drain().await;
    let mut times = Vec::new();
    for _ in 0..3 {
        g.send(&rotors);
        times.push(
            g.wait_for(2 * S, |m| match m {
                MavMessage::ODOMETRY(o) => Some(o.time_usec),
                _ => None,
            })
            .await?,
        );
    }
    assert_eq!(times[0], times[1], "a repeat does not advance time");
    assert_eq!(times[1], times[2]);
    if let MavMessage::HIL_ACTUATOR_CONTROLS(c) = &mut rotors {
        c.time_usec = 20_000;
    }
    g.send(&rotors);
    let next = g
        .wait_for(2 * S, |m| match m {
            MavMessage::ODOMETRY(o) => Some(o.time_usec),
            _ => None,
        })
        .await?;
    assert_eq!(next, times[0] + 10_000, "a new stamp advances one period");
    let s = v.stop().await?;
    assert_eq!(s.counters.lockstep_repeats, 2);
    Ok(())
}
