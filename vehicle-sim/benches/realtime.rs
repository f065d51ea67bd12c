//! Real time at the floor, measured from outside on the real binary (`/proc/PID/stat`):
//! - `realtime/cpu_share`: one `vehicle-sim` at 1 kHz physics with the default streams going
//!   to a listener, over 10 s (three runs; the median);
//! - `swarm/cpu_share_N`: `vehicle-sim --count N` (N = 10, 100), every vehicle's streams going
//!   to its own listener socket, over 10 s: the whole process's CPU and the listeners' ODOMETRY
//!   rate;
//! - `view/cost_100`: the live view's cost, `vehicle-sim --count 100` as above with and without
//!   `--view` and one browser-like reader of its event stream, alternated three times; the
//!   median of the paired differences.
//!
//! Runs only under `cargo bench` (not when criterion lists or tests); `-- view` (or `swarm`,
//! `realtime`) runs that section alone.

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

fn spawn(count: usize, bind: u16, remote_base: u16, view: bool) -> Child {
    spawn_with(count, bind, remote_base, view, 1.0)
}

fn spawn_with(count: usize, bind: u16, remote_base: u16, view: bool, speed: f64) -> Child {
    let mut c = Command::new(env!("CARGO_BIN_EXE_vehicle-sim"));
    if view {
        c.args(["--view", "127.0.0.1:0"]).stdout(Stdio::piped());
    }
    c.args(["--speed", &speed.to_string()]);
    c.args([
        "--data-dir",
        "none",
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

/// A browser-like reader of the view's event stream: counts `frame` events until `stop`.
fn view_reader(
    child: &mut Child,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    counting: std::sync::Arc<std::sync::atomic::AtomicBool>,
    frames: std::sync::Arc<std::sync::atomic::AtomicU64>,
) -> std::thread::JoinHandle<()> {
    use std::io::{BufRead, Read, Write};
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr = line
        .trim()
        .trim_start_matches("view: http://")
        .trim_end_matches('/')
        .to_string();
    std::thread::spawn(move || {
        let mut s = std::net::TcpStream::connect(&addr).unwrap();
        s.write_all(b"GET /events HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
            .unwrap();
        s.set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        let mut buf = vec![0u8; 1 << 16];
        let mut carry: Vec<u8> = Vec::new();
        while !stop.load(std::sync::atomic::Ordering::Relaxed) {
            let Ok(n) = s.read(&mut buf) else { continue };
            carry.extend_from_slice(&buf[..n]);
            let found = carry.windows(12).filter(|w| w == b"event: frame").count();
            if counting.load(std::sync::atomic::Ordering::Relaxed) {
                frames.fetch_add(found as u64, std::sync::atomic::Ordering::Relaxed);
            }
            let keep = carry.len().saturating_sub(11);
            carry.drain(..keep);
        }
    })
}

/// CPU share of `vehicle-sim --count n` over [`WINDOW`], and the mean ODOMETRY rate (Hz) its
/// listeners read.
fn measure(n: usize, view: bool) -> (f64, f64, f64) {
    measure_with(n, view, view)
}

/// [`measure`] with `--view` (`view`) and a reader of its events (`watched`).
fn measure_with(n: usize, view: bool, watched: bool) -> (f64, f64, f64) {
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
    let mut child = spawn(n, bind, remote_base, view);
    let frames = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let browser =
        watched.then(|| view_reader(&mut child, stop.clone(), counting.clone(), frames.clone()));
    std::thread::sleep(Duration::from_secs(2));
    counting.store(true, std::sync::atomic::Ordering::Relaxed);
    let (c0, t0) = (cpu_seconds(child.id()), Instant::now());
    std::thread::sleep(WINDOW);
    let (c1, wall) = (cpu_seconds(child.id()), t0.elapsed().as_secs_f64());
    counting.store(false, std::sync::atomic::Ordering::Relaxed);
    let odo = count.load(std::sync::atomic::Ordering::Relaxed) as f64 / wall / n as f64;
    let frames_hz = frames.load(std::sync::atomic::Ordering::Relaxed) as f64 / wall;
    let _ = child.kill();
    let _ = child.wait();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    for r in readers.into_iter().chain(browser) {
        let _ = r.join();
    }
    ((c1 - c0) / wall, odo, frames_hz)
}

/// Whether `vehicle-sim --count n --speed s` keeps up over 5 s of wall time: simulated time
/// within 1 % of `s` times the wall clock and every listener's ODOMETRY within 1 % of 100 Hz of
/// simulated time. Returns (keeps up, simulated / wall, the slowest listener's Hz, CPU share).
fn keeps_up(n: usize, speed: f64) -> (bool, f64, f64, f64) {
    use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
    use std::sync::Arc;
    let (remote_base, socks) = listeners(n, 31000);
    let (bind, holds) = listeners(n, 29000);
    drop(holds);
    let (stop, counting) = (
        Arc::new(AtomicBool::new(false)),
        Arc::new(AtomicBool::new(false)),
    );
    let counts: Arc<Vec<AtomicU64>> = Arc::new((0..n).map(|_| AtomicU64::new(0)).collect());
    // Listener 0's first and last ODOMETRY time while counting, µs.
    let (first, last) = (
        Arc::new(AtomicU64::new(u64::MAX)),
        Arc::new(AtomicU64::new(0)),
    );
    let readers: Vec<_> = socks
        .into_iter()
        .enumerate()
        .map(|(k, s)| {
            let (stop, counting, counts) = (stop.clone(), counting.clone(), counts.clone());
            let (first, last) = (first.clone(), last.clone());
            std::thread::spawn(move || {
                s.set_read_timeout(Some(Duration::from_millis(200)))
                    .unwrap();
                let _ = socket_buffer(&s);
                let mut buf = [0u8; 65536];
                while !stop.load(Relaxed) {
                    let Ok((len, _)) = s.recv_from(&mut buf) else {
                        continue;
                    };
                    if !counting.load(Relaxed) {
                        continue;
                    }
                    for item in protocol::wire::scan_datagram(&buf[..len]) {
                        let protocol::wire::Item::Frame(f) = item else {
                            continue;
                        };
                        if f.message_id != 331 {
                            continue;
                        }
                        counts[k].fetch_add(1, Relaxed);
                        if k == 0 {
                            let us = u64::from_le_bytes(f.payload_padded::<8>());
                            first.fetch_min(us, Relaxed);
                            last.fetch_max(us, Relaxed);
                        }
                    }
                }
            })
        })
        .collect();
    let mut child = spawn_with(n, bind, remote_base, false, speed);
    std::thread::sleep(Duration::from_secs(2));
    counting.store(true, Relaxed);
    let (c0, t0) = (cpu_seconds(child.id()), Instant::now());
    std::thread::sleep(Duration::from_secs(5));
    counting.store(false, Relaxed);
    let (c1, wall) = (cpu_seconds(child.id()), t0.elapsed().as_secs_f64());
    let _ = child.kill();
    let _ = child.wait();
    stop.store(true, Relaxed);
    for r in readers {
        let _ = r.join();
    }
    let sim = (last.load(Relaxed).saturating_sub(first.load(Relaxed))) as f64 * 1e-6;
    let slowest = counts.iter().map(|c| c.load(Relaxed)).min().unwrap_or(0) as f64 / sim.max(1e-9);
    let rate = sim / wall;
    let ok = (rate / speed - 1.0).abs() < 0.01 && slowest >= 99.0;
    (ok, rate, slowest, (c1 - c0) / wall)
}

/// A listener's receive buffer, as large as the kernel allows a user (a fast swarm sends
/// thousands of datagrams a second to each).
fn socket_buffer(s: &UdpSocket) -> std::io::Result<()> {
    socket2::SockRef::from(s).set_recv_buffer_size(4 << 20)
}

/// The real-time factor against vehicle count: the highest speed of a ladder each count keeps
/// up with.
fn speed_curve() {
    const LADDER: [f64; 10] = [1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0, 1000.0];
    for n in [1usize, 10, 50, 100, 250] {
        let mut best = None;
        let mut tried = Vec::new();
        for s in LADDER {
            let (ok, rate, slowest, cpu) = keeps_up(n, s);
            tried.push(format!(
                "{s}x: {rate:.2}x, slowest {slowest:.1} Hz, {:.0} % CPU{}",
                cpu * 100.0,
                if ok { "" } else { " (behind)" }
            ));
            if !ok {
                break;
            }
            best = Some((s, cpu));
        }
        let (s, cpu) = best.unwrap_or((0.0, 0.0));
        println!(
            "speed/max_{n} (vehicle-sim --count {n} --speed S, every vehicle's ODOMETRY to its own listener, 5 s each): highest S keeping up {s}x ({:.1} vehicle-seconds a wall second, {:.0} % CPU); tried: {}",
            s * n as f64,
            cpu * 100.0,
            tried.join("; ")
        );
    }
}

/// One round of the view's bench: CPU shares without `--view`, with it unwatched, with it
/// watched; ODOMETRY rate and the reader's frames per second.
type Round = (f64, f64, f64, f64, f64);

/// The view's cost for 100 vehicles: paired runs without and with it.
fn view_cost() {
    let mut runs = Vec::new();
    for _ in 0..3 {
        let (plain, _, _) = measure(100, false);
        let (unwatched, _, _) = measure_with(100, true, false);
        let (viewed, odo, hz) = measure(100, true);
        runs.push((plain, unwatched, viewed, odo, hz));
    }
    let median = |f: &dyn Fn(&Round) -> f64| {
        let mut v: Vec<f64> = runs.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        v[1]
    };
    println!(
        "view/cost_100 (vehicle-sim --count 100, streams to listeners; without --view, with it unwatched, with one reader of /events; 10 s each, 3 rounds): watched median +{:.2} % of one core, unwatched +{:.2} %; rounds (without, unwatched, watched, reader's frames/s): {}",
        median(&|r| r.2 - r.0) * 100.0,
        median(&|r| r.1 - r.0) * 100.0,
        runs.iter()
            .map(|r| format!("({:.1} %, {:.1} %, {:.1} %, {:.1} Hz; ODOMETRY {:.1} Hz)", r.0 * 100.0, r.1 * 100.0, r.2 * 100.0, r.4, r.3))
            .collect::<Vec<_>>()
            .join(", ")
    );
}

fn main() {
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let only: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let run = |name: &str| only.is_empty() || only.iter().any(|o| name.contains(o.as_str()));
    if run("view") {
        view_cost();
    }
    if run("speed") {
        speed_curve();
    }
    if run("realtime") {
        realtime_one();
    }
    if run("swarm") {
        swarm_shares();
    }
}

fn realtime_one() {
    let mut one: Vec<(f64, f64, f64)> = (0..3).map(|_| measure(1, false)).collect();
    one.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (share, odo, _) = one[1];
    println!(
        "realtime/cpu_share (one vehicle, 1 kHz physics, default streams to a listener, 10 s, median of 3): {:.2} % of one core; the listener read ODOMETRY at {odo:.1} Hz (runs: {})",
        share * 100.0,
        one.iter().map(|r| format!("{:.2} %", r.0 * 100.0)).collect::<Vec<_>>().join(", ")
    );
}

fn swarm_shares() {
    for n in [10, 50, 100, 250] {
        let (share, odo, _) = measure(n, false);
        println!(
            "swarm/cpu_share_{n} (vehicle-sim --count {n}, every vehicle streaming to its own listener, 10 s): {:.1} % of one core ({:.3} % a vehicle); ODOMETRY {odo:.1} Hz a vehicle at the listeners",
            share * 100.0,
            share * 100.0 / n as f64
        );
    }
}
