//! The soak: the real `vehicle-sim` binary holding a swarm of real-time vehicles for a long
//! time (an hour by default) while the real `offboard` binary flies some of them, flight after
//! flight. Every minute it notes the vehicle process's resident memory and CPU, each vehicle's
//! clock against the wall clock, and the rates of its HEARTBEAT and ATTITUDE streams; at the
//! end it prints the figures the README quotes. A bench, not a test: it asserts nothing and
//! takes as long as it is told.
//!
//! ```text
//! cargo bench -p tests --bench soak -- [--minutes 60] [--vehicles 100] [--fly 10] [--port 34580]
//! ```
//!
//! It builds the two release binaries first (`cargo build --release`). The vehicles bind
//! `127.0.0.1:PORT + k` and stream to `127.0.0.1:PORT + 1000 + k`, where this tool listens; all
//! traffic stays on loopback.

use mavlink::dialects::common::*;
use std::collections::HashMap;
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
struct Options {
    minutes: f64,
    vehicles: u16,
    fly: u16,
    port: u16,
    sample: Duration,
}

fn options() -> Options {
    let mut o = Options {
        minutes: 60.0,
        vehicles: 100,
        fly: 10,
        port: 34_580,
        sample: Duration::from_secs(60),
    };
    let args: Vec<String> = std::env::args().collect();
    let mut i = 1;
    while i < args.len() {
        let value = args.get(i + 1).cloned().unwrap_or_default();
        match args[i].as_str() {
            "--minutes" => o.minutes = value.parse().expect("--minutes"),
            "--vehicles" => o.vehicles = value.parse().expect("--vehicles"),
            "--fly" => o.fly = value.parse().expect("--fly"),
            "--port" => o.port = value.parse().expect("--port"),
            "--sample-s" => o.sample = Duration::from_secs_f64(value.parse().expect("--sample-s")),
            _ => {
                i += 1; // cargo's own --bench, and anything else: ignored
                continue;
            }
        }
        i += 2;
    }
    o.fly = o.fly.min(o.vehicles);
    o
}

/// Resident memory (kB) and CPU time (s) of process `pid`, from /proc.
fn rss_and_cpu(pid: u32) -> (u64, f64) {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let rss = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap_or(0);
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let fields: Vec<&str> = stat
        .rsplit_once(')')
        .map_or("", |(_, rest)| rest)
        .split_whitespace()
        .collect();
    let ticks: f64 = fields.get(11).and_then(|u| u.parse().ok()).unwrap_or(0.0)
        + fields.get(12).and_then(|s| s.parse().ok()).unwrap_or(0.0);
    (rss, ticks / 100.0)
}

/// What one vehicle's listener heard.
#[derive(Debug, Default, Clone, Copy)]
struct Heard {
    heartbeats: u64,
    attitudes: u64,
    /// The first and the latest ATTITUDE: (wall, simulated ms).
    first: Option<(Instant, u32)>,
    last: Option<(Instant, u32)>,
}

/// Listens on every vehicle's remote port (non-blocking), counting.
struct Listeners {
    sockets: Vec<UdpSocket>,
    heard: Vec<Heard>,
}

impl Listeners {
    fn bind(o: &Options) -> Self {
        let sockets: Vec<UdpSocket> = (0..o.vehicles)
            .map(|k| {
                let s = UdpSocket::bind(("127.0.0.1", o.port + 1000 + k)).expect("listener port");
                s.set_nonblocking(true).expect("non-blocking");
                s
            })
            .collect();
        let heard = vec![Heard::default(); sockets.len()];
        Self { sockets, heard }
    }

    /// Reads everything waiting.
    fn poll(&mut self) -> usize {
        let mut buf = [0u8; 65_536];
        let mut n = 0;
        for (s, h) in self.sockets.iter().zip(self.heard.iter_mut()) {
            while let Ok(len) = s.recv(&mut buf) {
                n += 1;
                let now = Instant::now();
                for item in protocol::wire::scan_datagram(&buf[..len]) {
                    let protocol::wire::Item::Frame(f) = item else {
                        continue;
                    };
                    match f.decode() {
                        Ok(MavMessage::HEARTBEAT(_)) => h.heartbeats += 1,
                        Ok(MavMessage::ATTITUDE(a)) => {
                            h.attitudes += 1;
                            h.first.get_or_insert((now, a.time_boot_ms));
                            h.last = Some((now, a.time_boot_ms));
                        }
                        _ => {}
                    }
                }
            }
        }
        n
    }

    /// A big battery for vehicle `k` (an hour of flights), through its own link.
    fn big_battery(&self, k: u16, vehicle: SocketAddr) {
        let mut id = [0u8; 16];
        id[..13].copy_from_slice(b"BAT1_CAPACITY");
        let m = MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: 1e6,
            target_system: (1 + k) as u8,
            target_component: 1,
            param_id: id.into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        });
        let mut frame = Vec::new();
        let h = mavlink::MavHeader {
            system_id: 250,
            component_id: 190,
            sequence: 0,
        };
        mavlink::write_v2_msg(&mut frame, h, &m).expect("encode");
        let _ = self.sockets[k as usize].send_to(&frame, vehicle);
    }
}

/// One sample of the whole swarm.
#[derive(Debug, Clone, Copy)]
struct Sample {
    at_s: f64,
    rss_kb: u64,
    cpu_s: f64,
    heartbeats: u64,
    attitudes: u64,
}

fn spawn_vehicles(bin: &PathBuf, o: &Options, dir: &std::path::Path) -> Child {
    Command::new(bin)
        .args(["--bind", &format!("127.0.0.1:{}", o.port)])
        .args(["--count", &o.vehicles.to_string()])
        .args(["--no-default-remotes", "--remote-base-port"])
        .arg((o.port + 1000).to_string())
        .args(["--data-dir", "none"])
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(dir.join("vehicle-sim.log")).expect("log"))
        .spawn()
        .expect("vehicle-sim")
}

fn spawn_flight(bin: &PathBuf, o: &Options, dir: &std::path::Path, n: u32) -> Child {
    Command::new(bin)
        .args(["fly", "--connect", &format!("udpout:127.0.0.1:{}", o.port)])
        .args(["--swarm", &o.fly.to_string(), "--setpoint", "attitude"])
        .stdout(std::fs::File::create(dir.join(format!("flight-{n}.txt"))).expect("log"))
        .stderr(Stdio::null())
        .spawn()
        .expect("offboard")
}

fn main() {
    // `cargo bench` passes --bench; `cargo test --all-targets` runs bench targets without it
    // (as criterion does, do nothing then: an hour is not a test).
    if !std::env::args().any(|a| a == "--bench") {
        println!("soak: a bench (cargo bench -p tests --bench soak); nothing to test");
        return;
    }
    let o = options();
    let (vehicle_bin, offboard_bin) = tests::process::release_binaries();
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/soak");
    std::fs::create_dir_all(&dir).expect("target/soak");
    println!("soak: {o:?}; logs in {}", dir.display());
    let mut listeners = Listeners::bind(&o);
    let mut vehicles = spawn_vehicles(&vehicle_bin, &o, &dir);
    let pid = vehicles.id();
    let start = Instant::now();
    // Let the swarm come up, then give the flown ones a battery for the hour.
    while start.elapsed() < Duration::from_secs(5) {
        listeners.poll();
        std::thread::sleep(Duration::from_millis(5));
    }
    for k in 0..o.fly {
        listeners.big_battery(k, SocketAddr::from(([127, 0, 0, 1], o.port + k)));
    }
    let end = start + Duration::from_secs_f64(o.minutes * 60.0);
    let mut samples: Vec<Sample> = Vec::new();
    let mut next_sample = Instant::now();
    let mut flight: Option<Child> = None;
    let mut flights = 0u32;
    let mut flights_ok = 0u32;
    while Instant::now() < end {
        listeners.poll();
        if let Some(f) = &mut flight {
            if let Ok(Some(status)) = f.try_wait() {
                flights_ok += u32::from(status.success());
                flight = None;
            }
        }
        if flight.is_none() && Instant::now() + Duration::from_secs(100) < end {
            flights += 1;
            flight = Some(spawn_flight(&offboard_bin, &o, &dir, flights));
        }
        if Instant::now() >= next_sample {
            next_sample += o.sample;
            let (rss_kb, cpu_s) = rss_and_cpu(pid);
            let s = Sample {
                at_s: start.elapsed().as_secs_f64(),
                rss_kb,
                cpu_s,
                heartbeats: listeners.heard.iter().map(|h| h.heartbeats).sum(),
                attitudes: listeners.heard.iter().map(|h| h.attitudes).sum(),
            };
            println!(
                "t {:7.0} s  RSS {:7} kB  CPU {:8.1} s  HEARTBEAT {:9}  ATTITUDE {:11}  flights {flights_ok}/{flights}",
                s.at_s, s.rss_kb, s.cpu_s, s.heartbeats, s.attitudes
            );
            samples.push(s);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    if let Some(mut f) = flight {
        let _ = f.kill();
        let _ = f.wait();
    }
    let _ = vehicles.kill();
    let _ = vehicles.wait();
    report(&o, &samples, &listeners.heard, flights_ok, flights);
}

/// The figures: RSS from the end of the first minute on, clock drift and stream rates of every
/// vehicle, CPU.
fn report(o: &Options, samples: &[Sample], heard: &[Heard], flights_ok: u32, flights: u32) {
    let settled: Vec<&Sample> = samples.iter().skip(1).collect();
    let (Some(first), Some(last)) = (settled.first(), settled.last()) else {
        println!("too short to report");
        return;
    };
    let rss_min = settled.iter().map(|s| s.rss_kb).min().unwrap_or(0);
    let rss_max = settled.iter().map(|s| s.rss_kb).max().unwrap_or(0);
    let span = last.at_s - first.at_s;
    let cpu = (last.cpu_s - first.cpu_s) / span.max(1e-9);
    let hb_rate = (last.heartbeats - first.heartbeats) as f64 / span / f64::from(o.vehicles);
    let att_rate = (last.attitudes - first.attitudes) as f64 / span / f64::from(o.vehicles);
    // Each vehicle's simulated clock against the wall clock over the whole run.
    let drifts: Vec<f64> = heard
        .iter()
        .filter_map(|h| {
            let ((w0, t0), (w1, t1)) = (h.first?, h.last?);
            let wall = (w1 - w0).as_secs_f64();
            let sim = f64::from(t1.wrapping_sub(t0)) / 1000.0;
            (wall > 0.0).then(|| (sim - wall) / wall)
        })
        .collect();
    let worst_drift = drifts.iter().map(|d| d.abs()).fold(0.0, f64::max);
    // Each minute's rate against the whole run's: the worst window, either way.
    let window_rates = |f: fn(&Sample) -> u64| -> (f64, f64) {
        let whole = (f(last) - f(first)) as f64 / span;
        settled.windows(2).fold((0.0f64, 0.0f64), |(lo, hi), w| {
            let r = (f(w[1]) - f(w[0])) as f64 / (w[1].at_s - w[0].at_s) / whole - 1.0;
            (lo.min(r), hi.max(r))
        })
    };
    let (hb_lo, hb_hi) = window_rates(|s| s.heartbeats);
    let (att_lo, att_hi) = window_rates(|s| s.attitudes);
    let mut per_vehicle: HashMap<&str, (f64, f64)> = HashMap::new();
    for (name, rate, nominal) in [("HEARTBEAT", hb_rate, 1.0), ("ATTITUDE", att_rate, 100.0)] {
        per_vehicle.insert(name, (rate, (rate - nominal) / nominal));
    }
    println!("\n== soak: {} vehicles for {:.1} min, {} flown ({flights_ok} of {flights} flights finished) ==", o.vehicles, (last.at_s) / 60.0, o.fly);
    println!(
        "RSS from minute 1 to the end: {rss_min} to {rss_max} kB (spread {} kB; first {}, last {})",
        rss_max - rss_min,
        first.rss_kb,
        last.rss_kb
    );
    println!(
        "clock drift, simulated against wall, worst of {} vehicles: {:.4} %",
        drifts.len(),
        worst_drift * 100.0
    );
    for name in ["HEARTBEAT", "ATTITUDE"] {
        let (rate, off) = per_vehicle[name];
        println!(
            "{name}: {rate:.3} Hz a vehicle ({:+.3} % of nominal)",
            off * 100.0
        );
    }
    println!(
        "each window's rate against the whole run's: HEARTBEAT {:+.3} to {:+.3} %, ATTITUDE {:+.3} to {:+.3} %",
        hb_lo * 100.0,
        hb_hi * 100.0,
        att_lo * 100.0,
        att_hi * 100.0
    );
    println!("CPU: {:.1} % of a core", cpu * 100.0);
}
