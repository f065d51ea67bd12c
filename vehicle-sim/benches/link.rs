//! Benchmarks across the link and the clock:
//! - one lockstep step round trip over loopback UDP (setpoint in, ODOMETRY out): criterion's
//!   median, then p50/p99 over 5,000 round trips;
//! - shedding junk: `link/decode_junk` (criterion: one hostile datagram through the link's
//!   scanner and decoder), then a real-time vehicle flooded over loopback as fast as one thread
//!   can send for 3 s: the datagrams per second it read and shed.

use criterion::Criterion;
use mavlink::dialects::common::*;
use protocol::link::{Link, LinkConfig};
use std::time::{Duration, Instant};
use vehicle_sim::{Config, Server};

fn setpoint() -> MavMessage {
    let mut controls = [0.0f32; 16];
    controls[..4].fill(0.62);
    MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
        time_usec: 0,
        flags: HilActuatorControlsFlags::HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP,
        controls,
        mode: MavModeFlag::empty(),
    })
}

struct Rig {
    gcs: Link,
    to: std::net::SocketAddr,
    msg: MavMessage,
}

impl Rig {
    async fn new(lockstep: bool) -> (Self, tokio::sync::oneshot::Sender<()>) {
        let mut config = Config::for_instance(0);
        config.bind = "127.0.0.1:0".parse().unwrap();
        config.remotes.clear();
        config.lockstep = lockstep;
        let server = Server::bind(config).await.unwrap();
        let to = server.local_addr();
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        tokio::spawn(server.run(async move {
            let _ = rx.await;
        }));
        let gcs = Link::bind(LinkConfig::loopback(255, 190)).await.unwrap();
        (
            Self {
                gcs,
                to,
                msg: setpoint(),
            },
            tx,
        )
    }

    /// One lockstep step: send a setpoint, wait for the ODOMETRY it causes.
    async fn round_trip(&mut self) {
        self.gcs.send_to(self.to, &self.msg);
        loop {
            let frames = tokio::time::timeout(Duration::from_secs(2), self.gcs.recv())
                .await
                .expect("lockstep reply");
            if frames
                .iter()
                .any(|r| matches!(r.message, MavMessage::ODOMETRY(_)))
            {
                return;
            }
        }
    }
}

/// Hostile datagrams: random bytes, frames with a broken checksum, truncated frames, valid
/// telemetry frames with garbage payloads (ids that command nothing).
fn junk(n: usize) -> Vec<Vec<u8>> {
    let mut rng = plant::Rng::new(7, 0);
    let h = mavlink::MavHeader {
        system_id: 77,
        component_id: 1,
        sequence: 0,
    };
    (0..n)
        .map(|i| {
            let len = 1 + (rng.next_u64() % 200) as usize;
            let bytes: Vec<u8> = (0..len).map(|_| rng.next_u64() as u8).collect();
            match i % 4 {
                0 => bytes,
                1 => {
                    let mut f = protocol::wire::encode_v2(h, 30, &bytes);
                    let k = f.len() - 1;
                    f[k] ^= 0x5a;
                    f
                }
                2 => {
                    let f = protocol::wire::encode_v2(h, 33, &bytes);
                    f[..1 + f.len() / 2].to_vec()
                }
                _ => protocol::wire::encode_v2(h, 105, &bytes[..len.min(60)]),
            }
        })
        .collect()
}

fn main() {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let (mut rig, stop) = rt.block_on(Rig::new(true));
    rt.block_on(rig.round_trip());

    let mut c = Criterion::default().configure_from_args();
    c.bench_function("lockstep/round_trip", |b| {
        b.iter_custom(|iters| {
            rt.block_on(async {
                let t0 = Instant::now();
                for _ in 0..iters {
                    rig.round_trip().await;
                }
                t0.elapsed()
            })
        })
    });
    let pool = junk(1024);
    let mut link = rt.block_on(Link::bind(LinkConfig::loopback(1, 1))).unwrap();
    let from: std::net::SocketAddr = "127.0.0.1:9".parse().unwrap();
    let mut k = 0usize;
    c.bench_function("link/decode_junk", |b| {
        b.iter(|| {
            k = (k + 1) % pool.len();
            link.decode(criterion::black_box(&pool[k]), from, Instant::now())
        })
    });
    c.final_summary();

    // Percentiles.
    let mut samples: Vec<f64> = rt.block_on(async {
        let mut v = Vec::with_capacity(5000);
        for _ in 0..5000 {
            let t0 = Instant::now();
            rig.round_trip().await;
            v.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        v
    });
    samples.sort_by(f64::total_cmp);
    let pct = |p: f64| samples[((samples.len() - 1) as f64 * p) as usize];
    println!(
        "lockstep/round_trip percentiles over {}: p50 {:.1} us, p99 {:.1} us, max {:.1} us",
        samples.len(),
        pct(0.5),
        pct(0.99),
        pct(1.0)
    );
    let _ = stop.send(());

    // The shed rate (skipped when criterion is only listing or testing).
    if std::env::args().any(|a| a == "--bench") {
        shed_rate(&rt, &pool);
    }
}

/// Floods a real-time vehicle as fast as one thread can send, for 3 s, and prints what it read.
fn shed_rate(rt: &tokio::runtime::Runtime, pool: &[Vec<u8>]) {
    // Shed rate: flood a real-time vehicle as fast as one thread can send, for 3 s.
    let mut config = Config::for_instance(0);
    config.bind = "127.0.0.1:0".parse().unwrap();
    config.remotes.clear();
    let server = rt.block_on(Server::bind(config)).unwrap();
    let to = server.local_addr();
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let handle = rt.spawn(server.run(async move {
        let _ = rx.await;
    }));
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let (mut sent, t0) = (0u64, Instant::now());
    while t0.elapsed() < Duration::from_secs(3) {
        for d in pool {
            if sock.send_to(d, to).is_ok() {
                sent += 1;
            }
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    std::thread::sleep(Duration::from_millis(200));
    let _ = tx.send(());
    let summary = rt.block_on(handle).unwrap().unwrap();
    println!(
        "shed/flood (3 s, one sender thread): sent {:.0} datagrams/s, the vehicle read {:.0}/s ({} frames, {} rejected, {} bad datagrams), the kernel dropped the rest",
        sent as f64 / wall,
        summary.link.datagrams_in as f64 / wall,
        summary.link.frames_in,
        summary.link.rejected_frames,
        summary.link.bad_datagrams
    );
}
