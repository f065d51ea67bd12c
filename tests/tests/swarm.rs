//! Swarms across the link: one process hosting several vehicles (`vehicle_sim::swarm`), one
//! offboard flying several (`offboard::fly::fly_many`).
//!
//! - Lockstep: four vehicles, each its own lockstep clock, flown at once, give exactly the
//!   figures of one vehicle flown alone.
//! - Real time: every vehicle of a swarm streams to its own listener as its own system, on one
//!   clock.

use anyhow::Result;
use mavlink::dialects::common::*;
use offboard::fly::{fly_many, FlyConfig};
use protocol::connection::Address;
use std::time::Duration;
use tokio::time::timeout;
use vehicle_sim::swarm::{Plan, Swarm};

fn plan(count: u16, lockstep: bool) -> Plan {
    let mut first = vehicle_sim::Config::for_instance(0);
    first.bind = "127.0.0.1:0".parse().unwrap();
    first.lockstep = lockstep;
    Plan {
        first,
        count,
        remote_base: None,
        shared_remotes: Vec::new(),
        spacing: 2.0,
    }
}

fn flight(address: Address) -> FlyConfig {
    let mut c = FlyConfig::new(address);
    c.lockstep = true;
    c.duration = Some(8.0);
    c
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn four_lockstep_vehicles_flown_at_once_fly_exactly_the_single_flight() -> Result<()> {
    let swarm = Swarm::bind(plan(4, true).configs()?).await?;
    let addrs = swarm.local_addrs();
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let vehicles = tokio::spawn(swarm.run(async move {
        let _ = stopped.await;
    }));
    let configs: Vec<_> = addrs.iter().map(|a| flight(Address::UdpOut(*a))).collect();
    let results = timeout(
        Duration::from_secs(60),
        fly_many(configs, std::future::pending::<()>()),
    )
    .await?;
    let _ = stop.send(());
    let summaries = timeout(Duration::from_secs(10), vehicles).await???;
    // Alone: the same flight against one in-process vehicle.
    let alone = timeout(
        Duration::from_secs(60),
        offboard::demo::fly_against_sim(
            flight(Address::UdpOut("127.0.0.1:9".parse()?)),
            std::future::pending::<()>(),
        ),
    )
    .await??;
    assert_eq!(results.len(), 4);
    for r in results {
        let r = r?;
        assert!(r.landed);
        assert_eq!(
            r.figures.pos_rms_m, alone.figures.pos_rms_m,
            "bit-identical"
        );
        assert_eq!(r.figures.tau_peak_nm, alone.figures.tau_peak_nm);
        assert_eq!(r.samples.len(), alone.samples.len());
    }
    // Each vehicle ran its own clock: all reached the same simulated time, stepped by its flight.
    let t = summaries[0].sim_time;
    assert!(t > 8.0);
    assert!(summaries.iter().all(|s| s.sim_time == t), "{summaries:?}");
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_vehicle_of_a_real_time_swarm_streams_as_its_own_system_on_one_clock() -> Result<()> {
    const N: usize = 6;
    // A listener per vehicle, each the vehicle's only remote.
    let mut listeners = Vec::new();
    for _ in 0..N {
        listeners.push(tokio::net::UdpSocket::bind("127.0.0.1:0").await?);
    }
    let mut configs = plan(N as u16, false).configs()?;
    for (c, l) in configs.iter_mut().zip(&listeners) {
        c.remotes = vec![l.local_addr()?];
    }
    let swarm = Swarm::bind(configs).await?;
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let vehicles = tokio::spawn(swarm.run(async move {
        let _ = stopped.await;
    }));
    tokio::time::sleep(Duration::from_millis(1500)).await;
    // Each listener: frames from system k + 1 only, ODOMETRY among them; the latest stamps.
    let mut stamps = Vec::new();
    for (k, l) in listeners.iter().enumerate() {
        let mut buf = [0u8; 4096];
        let mut latest = None;
        let deadline = tokio::time::Instant::now() + Duration::from_millis(300);
        while let Ok(r) = tokio::time::timeout_at(deadline, l.recv_from(&mut buf)).await {
            let (len, _) = r?;
            for item in protocol::wire::scan_datagram(&buf[..len]) {
                let protocol::wire::Item::Frame(f) = item else {
                    continue;
                };
                assert_eq!(f.header.system_id as usize, k + 1, "listener {k}");
                if let Ok(MavMessage::ODOMETRY(o)) = f.decode() {
                    latest = Some(o.time_usec);
                }
            }
        }
        stamps.push(latest.expect("ODOMETRY at every listener"));
    }
    let _ = stop.send(());
    timeout(Duration::from_secs(10), vehicles).await???;
    // One clock: the newest stamps (read one listener after another, 300 ms each) advance in
    // step with the wall clock, vehicle to vehicle.
    for w in stamps.windows(2) {
        let gap = (w[1] as f64 - w[0] as f64) * 1e-6;
        assert!((0.2..0.45).contains(&gap), "stamps {stamps:?}");
    }
    Ok(())
}
