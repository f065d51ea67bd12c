//! A seeded impairing UDP proxy: what a radio does to a link, in our own code (this machine has
//! no `tc netem`). Put it between a client and a vehicle: each direction drops, delays (a fixed
//! delay plus uniform jitter, which also reorders), and duplicates datagrams with its own seeded
//! generator, so a run's impairments repeat exactly for a seed (their timing does not).

use plant::Rng;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::net::UdpSocket;

/// What one direction of the link does to each datagram.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impairment {
    /// Probability of dropping it.
    pub drop: f64,
    /// Probability of delivering it twice.
    pub duplicate: f64,
    /// Fixed delay.
    pub delay: Duration,
    /// Extra delay, uniform in `[0, jitter]` (datagrams overtake each other).
    pub jitter: Duration,
}

impl Impairment {
    /// A perfect link.
    pub const NONE: Impairment = Impairment {
        drop: 0.0,
        duplicate: 0.0,
        delay: Duration::ZERO,
        jitter: Duration::ZERO,
    };

    /// `drop` loss and uniform `jitter`, nothing else.
    pub fn lossy(drop: f64, jitter: Duration) -> Self {
        Self {
            drop,
            jitter,
            ..Self::NONE
        }
    }
}

/// Counters of one direction.
#[derive(Debug, Default)]
pub struct Counts {
    /// Datagrams in.
    pub seen: AtomicU64,
    /// Dropped.
    pub dropped: AtomicU64,
    /// Delivered twice.
    pub duplicated: AtomicU64,
}

/// A running proxy: clients talk to `addr`; it talks to the vehicle.
pub struct Proxy {
    /// Where clients send.
    pub addr: SocketAddr,
    /// Client -> vehicle.
    pub up: Arc<Counts>,
    /// Vehicle -> client.
    pub down: Arc<Counts>,
    tasks: Vec<tokio::task::JoinHandle<()>>,
}

impl Drop for Proxy {
    fn drop(&mut self) {
        for t in &self.tasks {
            t.abort();
        }
    }
}

/// Forwards one direction: every datagram `from` receives goes to `to(...)` through `imp`.
fn forward(
    from: Arc<UdpSocket>,
    to: Arc<UdpSocket>,
    dest: Arc<tokio::sync::Mutex<Option<SocketAddr>>>,
    learn: Option<Arc<tokio::sync::Mutex<Option<SocketAddr>>>>,
    imp: Impairment,
    mut rng: Rng,
    counts: Arc<Counts>,
) -> tokio::task::JoinHandle<()> {
    tokio::spawn(async move {
        let mut buf = vec![0u8; 65536];
        loop {
            let Ok((n, src)) = from.recv_from(&mut buf).await else {
                continue;
            };
            if let Some(l) = &learn {
                *l.lock().await = Some(src);
            }
            counts.seen.fetch_add(1, Ordering::Relaxed);
            if rng.uniform() < imp.drop {
                counts.dropped.fetch_add(1, Ordering::Relaxed);
                continue;
            }
            let Some(to_addr) = *dest.lock().await else {
                continue;
            };
            let copies = if rng.uniform() < imp.duplicate {
                counts.duplicated.fetch_add(1, Ordering::Relaxed);
                2
            } else {
                1
            };
            for _ in 0..copies {
                let wait = imp.delay + imp.jitter.mul_f64(rng.uniform());
                let bytes = buf[..n].to_vec();
                let to = to.clone();
                if wait.is_zero() {
                    let _ = to.send_to(&bytes, to_addr).await;
                } else {
                    tokio::spawn(async move {
                        tokio::time::sleep(wait).await;
                        let _ = to.send_to(&bytes, to_addr).await;
                    });
                }
            }
        }
    })
}

/// Starts a proxy to `vehicle` impairing the uplink (client -> vehicle) with `up` and the
/// downlink with `down`, drawing from `seed`.
pub async fn proxy(
    vehicle: SocketAddr,
    up: Impairment,
    down: Impairment,
    seed: u64,
) -> anyhow::Result<Proxy> {
    let front = Arc::new(UdpSocket::bind("127.0.0.1:0").await?);
    let back = Arc::new(UdpSocket::bind("127.0.0.1:0").await?);
    let addr = front.local_addr()?;
    let client = Arc::new(tokio::sync::Mutex::new(None));
    let vehicle_addr = Arc::new(tokio::sync::Mutex::new(Some(vehicle)));
    let (cu, cd) = (Arc::new(Counts::default()), Arc::new(Counts::default()));
    let tasks = vec![
        forward(
            front.clone(),
            back.clone(),
            vehicle_addr,
            Some(client.clone()),
            up,
            Rng::new(seed, 101),
            cu.clone(),
        ),
        forward(
            back,
            front,
            client,
            None,
            down,
            Rng::new(seed, 202),
            cd.clone(),
        ),
    ];
    Ok(Proxy {
        addr,
        up: cu,
        down: cd,
        tasks,
    })
}
