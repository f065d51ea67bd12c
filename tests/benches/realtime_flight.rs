//! How close a real-time flight comes to lockstep, on this machine as it is now: the
//! rectangle (climb, 60 s, land) flown by the offboard against an in-process vehicle in
//! lockstep, in real time at 100 Hz, at `--speed 10`, and in real time through the impairing
//! proxy at 10 % loss and 0-5 ms of jitter each way. Prints each flight's RMS against
//! lockstep's, its control-period jitter, and the wall times. The tests assert only what holds on
//! a busy machine (they land, stay stable, tick in the vehicle's time); these ratios depend on
//! the load, since the loop's jitter becomes the plant's.
//!
//! ```text
//! cargo bench -p tests --bench realtime_flight
//! ```

use offboard::fly::{fly, FlightReport, FlyConfig};
use protocol::connection::Address;
use std::time::Duration;
use tests::impair::{proxy, Impairment};
use tests::spawn_vehicle;

async fn flight(lockstep: bool, speed: f64, link: Option<Impairment>) -> FlightReport {
    let v = spawn_vehicle(|c| {
        c.lockstep = lockstep;
        c.settings.simulation.speed = speed;
    })
    .await
    .unwrap();
    let p = match link {
        Some(l) => Some(proxy(v.addr, l, l, 10).await.unwrap()),
        None => None,
    };
    let mut c = FlyConfig::new(Address::UdpOut(p.as_ref().map_or(v.addr, |p| p.addr)));
    c.lockstep = lockstep;
    let r = fly(c, std::future::pending::<()>()).await.unwrap();
    v.stop().await.unwrap();
    r
}

fn main() {
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let lock = flight(true, 1.0, None).await;
        let base = lock.figures.pos_rms_m;
        println!("realtime_flight: the rectangle, in-process vehicle, one flight each");
        println!(
            "| flight | RMS | against lockstep | jitter p50 / p99 (ms of simulated time) | wall |"
        );
        println!("|---|---|---|---|---|");
        println!(
            "| lockstep | {base:.4} m | 1.000 | - | {:.1} s |",
            lock.wall_s
        );
        let jitter = Impairment::lossy(0.10, Duration::from_millis(5));
        for (name, speed, link) in [
            ("real time, 100 Hz", 1.0, None),
            ("real time, --speed 10", 10.0, None),
            (
                "real time, 10 % loss and 0-5 ms jitter each way",
                1.0,
                Some(jitter),
            ),
        ] {
            let r = flight(false, speed, link).await;
            let (p50, p99) = r.jitter_ms.unwrap_or((f64::NAN, f64::NAN));
            println!(
                "| {name} | {:.4} m | {:.3} | {p50:.2} / {p99:.2} | {:.1} s |",
                r.figures.pos_rms_m,
                r.figures.pos_rms_m / base,
                r.wall_s
            );
        }
    });
}
