//! Real time at the floor, measured from outside on the real binary (`/proc/PID/stat`):
//! - `realtime/cpu_share`: one `vehicle-sim` at 1 kHz physics with the default streams going
//!   to a listener, over 10 s (three runs; the median);
//! - `swarm/cpu_share_N`: `vehicle-sim --count N` (N = 10, 100), every vehicle's streams going
//!   to its own listener socket, over 10 s: the whole process's CPU and the listeners' ODOMETRY
//!   rate.
//!
//! Runs only under `cargo bench` (not when criterion lists or tests).

use std::net::UdpSocket;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const WINDOW: Duration = Duration::from_secs(10);

fn cpu_seconds(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    let ticks: f64 = f.get(11).and_then(|x| x.parse().ok()).unwrap_or(0.0)
        + f.get(12).and_then(|x| x.parse().ok()).unwrap_or(0.0);
    ticks / 100.0
}

/// `n` consecutive ports that bind now (a listener socket on each), from `from` on.
fn listeners(n: usize, from: u16) -> (u16, Vec<UdpSocket>) {
    let mut base = from;
    'search: loop {
        let mut socks = Vec::with_capacity(n);
        for k in 0..n as u16 {
            match UdpSocket::bind(("127.0.0.1", base + k)) {
                Ok(s) => socks.push(s),
                Err(_) => {
                    base += k + 1;
                    continue 'search;
                }
            }
        }
        return (base, socks);
    }
}

fn spawn(count: usize, bind: u16, remote_base: u16) -> Child {
    Command::new(env!("CARGO_BIN_EXE_vehicle-sim"))
        .args([
            "--count",
            &count.to_string(),
            "--bind",
            &format!("127.0.0.1:{bind}"),
            "--no-default-remotes",
            "--remote-base-port",
            &remote_base.to_string(),
        ])
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

/// CPU share of `vehicle-sim --count n` over [`WINDOW`], and the mean ODOMETRY rate (Hz) its
/// listeners read.
fn measure(n: usize) -> (f64, f64) {
    let (remote_base, socks) = listeners(n, 31000);
    let (bind, holds) = listeners(n, 29000);
    drop(holds);
    // Readers: count ODOMETRY (MAVLink 2 id 331) frames in every datagram.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let counting = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let count = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let readers: Vec<_> = socks
        .into_iter()
        .map(|s| {
            let (stop, counting, count) = (stop.clone(), counting.clone(), count.clone());
            std::thread::spawn(move || {
                s.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
                let mut buf = [0u8; 4096];
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    if let Ok((len, _)) = s.recv_from(&mut buf) {
                        if counting.load(std::sync::atomic::Ordering::Relaxed) {
                            let odo = protocol::wire::scan_datagram(&buf[..len])
                                .filter(|i| matches!(i, protocol::wire::Item::Frame(f) if f.message_id == 331))
                                .count();
                            count.fetch_add(odo as u64, std::sync::atomic::Ordering::Relaxed);
                        }
                    }
                }
            })
        })
        .collect();
    let mut child = spawn(n, bind, remote_base);
    std::thread::sleep(Duration::from_secs(2));
    counting.store(true, std::sync::atomic::Ordering::Relaxed);
    let (c0, t0) = (cpu_seconds(child.id()), Instant::now());
    std::thread::sleep(WINDOW);
    let (c1, wall) = (cpu_seconds(child.id()), t0.elapsed().as_secs_f64());
    counting.store(false, std::sync::atomic::Ordering::Relaxed);
    let odo = count.load(std::sync::atomic::Ordering::Relaxed) as f64 / wall / n as f64;
    let _ = child.kill();
    let _ = child.wait();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    for r in readers {
        let _ = r.join();
    }
    ((c1 - c0) / wall, odo)
}

fn main() {
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let mut one: Vec<(f64, f64)> = (0..3).map(|_| measure(1)).collect();
    one.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (share, odo) = one[1];
    println!(
        "realtime/cpu_share (one vehicle, 1 kHz physics, default streams to a listener, 10 s, median of 3): {:.2} % of one core; the listener read ODOMETRY at {odo:.1} Hz (runs: {})",
        share * 100.0,
        one.iter().map(|r| format!("{:.2} %", r.0 * 100.0)).collect::<Vec<_>>().join(", ")
    );
    for n in [10, 100] {
        let (share, odo) = measure(n);
        println!(
            "swarm/cpu_share_{n} (vehicle-sim --count {n}, every vehicle streaming to its own listener, 10 s): {:.1} % of one core ({:.3} % a vehicle); ODOMETRY {odo:.1} Hz a vehicle at the listeners",
            share * 100.0,
            share * 100.0 / n as f64
        );
    }
}
