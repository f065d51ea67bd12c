//! The lockstep flight at the link's floor, as users run it: `vehicle-sim --lockstep` and
//! `offboard fly --lockstep` as two processes (climb, the 60 s rectangle, land: about 7,300
//! control periods), beside a plain UDP ping-pong between two processes with the same number of
//! round trips and the same datagram sizes (the setpoint one way, a mean lockstep answer the
//! other), in two forms: blocking reads (each side sleeps in `recv` and is woken), and both
//! sides polling a non-blocking socket awake (what the lockstep link does: the floor of it).
//! Prints the medians and the ratios.
//!
//! The ping-pong's peer is this bench binary itself, started again with `FLOOR_ECHO=1` (or
//! `FLOOR_ECHO=spin`).
//!
//! Then on a busy machine (`floor_load`): with a CPU hog on every core beside them (this binary
//! again, `FLOOR_HOG=1`), five flights and five blocking ping-pongs interleaved, their medians
//! and ratio; and without hogs, two flights at once against two blocking ping-pongs at once.
//! `-- load` runs that part alone.

use criterion::Criterion;
use std::io::{BufRead, BufReader, Write};
use std::net::UdpSocket;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Round trips of the flight: climb 8 s + 60 s + landing, at 100 Hz (the flight prints its own).
const ROUND_TRIPS: usize = 7_300;

/// The echo peer: answers every datagram with `FLOOR_ANSWER` bytes to its sender; with
/// `FLOOR_ECHO=spin` it polls its socket awake. Exits after 30 s without a datagram.
fn echo() -> ! {
    let answer = vec![0u8; std::env::var("FLOOR_ANSWER").unwrap().parse().unwrap()];
    let spin = std::env::var("FLOOR_ECHO").as_deref() == Ok("spin");
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    println!("{}", sock.local_addr().unwrap().port());
    std::io::stdout().flush().unwrap();
    let mut buf = [0u8; 2048];
    sock.set_read_timeout(Some(Duration::from_secs(30)))
        .unwrap();
    sock.set_nonblocking(spin).unwrap();
    let mut heard = Instant::now();
    while heard.elapsed() < Duration::from_secs(30) {
        match sock.recv_from(&mut buf) {
            Ok((_, from)) => {
                let _ = sock.send_to(&answer, from);
                heard = Instant::now();
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => std::hint::spin_loop(),
            Err(_) => break,
        }
    }
    std::process::exit(0)
}

fn vehicle_sim() -> PathBuf {
    // vehicle-sim's binary belongs to another package: `cargo bench -p vehicle-sim -p offboard`
    // builds it beside ours (same profile directory).
    let offboard = PathBuf::from(env!("CARGO_BIN_EXE_offboard"));
    let sim = offboard.with_file_name("vehicle-sim");
    assert!(
        sim.exists(),
        "{} is not built: run `cargo bench -p vehicle-sim -p offboard` (or `cargo build --release -p vehicle-sim`)",
        sim.display()
    );
    sim
}

fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// One whole flight as two processes; returns its wall time (offboard start to exit).
fn flight(sim: &PathBuf) -> Duration {
    flight_with(sim, 100)
}

/// [`flight`] with both sides polling awake at most `spin_us` (0: plain blocking reads).
fn flight_with(sim: &PathBuf, spin_us: u64) -> Duration {
    let spin = spin_us.to_string();
    let port = free_port();
    let bind = format!("127.0.0.1:{port}");
    let mut v = Command::new(sim)
        .args(["--lockstep", "--no-default-remotes", "--bind", &bind])
        .args(["--data-dir", "none", "--lockstep-spin-us", &spin])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for it to say it is bound.
    let mut err = BufReader::new(v.stderr.take().unwrap());
    let mut line = String::new();
    while err.read_line(&mut line).unwrap() > 0 && !line.contains("vehicle-sim system") {
        line.clear();
    }
    let t0 = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_offboard"))
        .args([
            "fly",
            "--lockstep",
            "--json",
            "--connect",
            &format!("udpout:{bind}"),
            "--lockstep-spin-us",
            &spin,
        ])
        .output()
        .unwrap();
    let wall = t0.elapsed();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let _ = v.kill();
    let _ = v.wait();
    wall
}

/// The mean size of a lockstep answer datagram and of the setpoint, bytes: measured against an
/// in-process vehicle with the default streams over 1,000 periods.
fn sizes() -> (usize, usize) {
    use mavlink::dialects::common::*;
    use mavlink::MessageData;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let mut config = vehicle_sim::Config::for_instance(0);
        config.bind = "127.0.0.1:0".parse().unwrap();
        config.remotes.clear();
        config.lockstep = true;
        let server = vehicle_sim::Server::bind(config).await.unwrap();
        let to = server.local_addr();
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let task = tokio::spawn(server.run(async move {
            let _ = stopped.await;
        }));
        let sock = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
        let (mut total, mut n, mut setpoint_len) = (0usize, 0usize, 0);
        let mut buf = [0u8; 4096];
        for k in 1..=1000u64 {
            let mut controls = [0.0f32; 16];
            controls[..4].fill(0.62);
            let m = MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
                time_usec: k * 10_000,
                flags: HilActuatorControlsFlags::HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP,
                controls,
                mode: MavModeFlag::empty(),
            });
            let h = mavlink::MavHeader {
                system_id: 255,
                component_id: 190,
                sequence: k as u8,
            };
            let mut frame = Vec::new();
            mavlink::write_v2_msg(&mut frame, h, &m).unwrap();
            setpoint_len = frame.len();
            sock.send_to(&frame, to).await.unwrap();
            // The answer is the datagram with the ODOMETRY (id 331) in it.
            loop {
                let (len, _) =
                    tokio::time::timeout(Duration::from_secs(2), sock.recv_from(&mut buf))
                        .await
                        .unwrap()
                        .unwrap();
                let has_odometry = protocol::wire::scan_datagram(&buf[..len]).any(|i| {
                    matches!(i, protocol::wire::Item::Frame(f) if f.message_id == ODOMETRY_DATA::ID)
                });
                if has_odometry {
                    total += len;
                    n += 1;
                    break;
                }
            }
        }
        let _ = stop.send(());
        let _ = task.await;
        (setpoint_len, total / n)
    })
}

fn ping_pong(peer: std::net::SocketAddr, request: &[u8], spin: bool) -> Duration {
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    sock.set_nonblocking(spin).unwrap();
    let mut buf = [0u8; 4096];
    let t0 = Instant::now();
    for _ in 0..ROUND_TRIPS {
        sock.send_to(request, peer).unwrap();
        let sent = Instant::now();
        loop {
            match sock.recv_from(&mut buf) {
                Ok(_) => break,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    assert!(sent.elapsed() < Duration::from_secs(2), "echo lost");
                    std::hint::spin_loop();
                }
                Err(e) => panic!("{e}"),
            }
        }
    }
    t0.elapsed()
}

/// Starts the echo peer (`spin`: polling awake) and returns it with its address.
fn echo_peer(answer: usize, spin: bool) -> (std::process::Child, std::net::SocketAddr) {
    let mut peer = Command::new(std::env::current_exe().unwrap())
        .env("FLOOR_ECHO", if spin { "spin" } else { "1" })
        .env("FLOOR_ANSWER", answer.to_string())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut port = String::new();
    BufReader::new(peer.stdout.take().unwrap())
        .read_line(&mut port)
        .unwrap();
    let addr = format!("127.0.0.1:{}", port.trim()).parse().unwrap();
    (peer, addr)
}

/// A CPU hog: one busy core until killed (or after 5 minutes).
fn hog() -> ! {
    let t0 = Instant::now();
    let mut x = 0u64;
    while t0.elapsed() < Duration::from_secs(300) {
        for _ in 0..1_000_000 {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
    }
    std::process::exit(0)
}

/// One hog a core.
fn hogs() -> Vec<std::process::Child> {
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
    (0..cores)
        .map(|_| {
            Command::new(std::env::current_exe().unwrap())
                .env("FLOOR_HOG", "1")
                .spawn()
                .unwrap()
        })
        .collect()
}

/// The busy machine and two flights at once (see the module's comment).
fn under_load(sim: &PathBuf, request: &[u8], answer: usize) {
    let (mut peer, addr) = echo_peer(answer, false);
    let mut hogs = hogs();
    std::thread::sleep(Duration::from_millis(500));
    let (mut flights, mut pings, mut blocking) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..5 {
        flights.push(flight(sim).as_secs_f64());
        pings.push(ping_pong(addr, request, false).as_secs_f64());
        blocking.push(flight_with(sim, 0).as_secs_f64());
    }
    for h in &mut hogs {
        let _ = h.kill();
        let _ = h.wait();
    }
    let (f, p, b) = (
        median(flights.clone()),
        median(pings.clone()),
        median(blocking),
    );
    println!(
        "floor_load: with a CPU hog on each core, lockstep flight {:.0} ms (with plain blocking reads {:.0} ms), blocking ping-pong {:.0} ms (medians of 5, interleaved): flight / blocking ping-pong {:.2} (runs: flights {:?} ms, ping-pongs {:?} ms)",
        f * 1e3,
        b * 1e3,
        p * 1e3,
        f / p,
        flights.iter().map(|x| (x * 1e3).round()).collect::<Vec<_>>(),
        pings.iter().map(|x| (x * 1e3).round()).collect::<Vec<_>>()
    );
    let _ = peer.kill();
    let _ = peer.wait();
    // Two at once, no hogs: the default spin against plain blocking reads, interleaved.
    let two = |spin_us: u64| {
        std::thread::scope(|s| {
            let a = s.spawn(|| flight_with(sim, spin_us).as_secs_f64());
            let b = s.spawn(|| flight_with(sim, spin_us).as_secs_f64());
            [a.join().unwrap(), b.join().unwrap()]
        })
    };
    let (mut spun, mut plain) = (Vec::new(), Vec::new());
    for _ in 0..3 {
        spun.extend(two(100));
        plain.extend(two(0));
    }
    let (f2, b2) = (median(spun), median(plain));
    println!(
        "floor_two: two lockstep flights at once {:.0} ms each, with plain blocking reads {:.0} ms each (medians of 6, interleaved): {:.2}",
        f2 * 1e3,
        b2 * 1e3,
        f2 / b2
    );
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    if std::env::var_os("FLOOR_ECHO").is_some() {
        echo();
    }
    if std::env::var_os("FLOOR_HOG").is_some() {
        hog();
    }
    // Two processes and whole flights: nothing to do when criterion only lists or tests.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let sim = vehicle_sim();
    let (request, answer) = sizes();
    let request_bytes = vec![0u8; request];
    if std::env::args().any(|a| a == "load") {
        under_load(&sim, &request_bytes, answer);
        return;
    }
    let mut c = Criterion::default().configure_from_args();
    let mut g = c.benchmark_group("floor");
    g.sample_size(10);
    let mut flights = Vec::new();
    g.bench_function("lockstep_flight_two_processes", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let d = flight(&sim);
                flights.push(d.as_secs_f64());
                total += d;
            }
            total
        })
    });
    let mut medians = Vec::new();
    for (name, spin) in [
        ("udp_ping_pong_two_processes_7300", false),
        ("udp_ping_pong_polled_two_processes_7300", true),
    ] {
        let (mut peer, addr) = echo_peer(answer, spin);
        let mut runs = Vec::new();
        g.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let d = ping_pong(addr, &request_bytes, spin);
                    runs.push(d.as_secs_f64());
                    total += d;
                }
                total
            })
        });
        let _ = peer.kill();
        let _ = peer.wait();
        medians.push(median(runs));
    }
    g.finish();
    c.final_summary();
    under_load(&sim, &request_bytes, answer);
    let (f, p, s) = (median(flights), medians[0], medians[1]);
    let per = |x: f64| x * 1e6 / ROUND_TRIPS as f64;
    println!(
        "floor: lockstep flight {:.1} ms ({:.1} us a period); UDP ping-pong of {ROUND_TRIPS} round trips ({request} B -> {answer} B): blocking {:.1} ms ({:.1} us each), polled {:.1} ms ({:.1} us each); flight / blocking {:.2}, flight / polled {:.2}",
        f * 1e3,
        per(f),
        p * 1e3,
        per(p),
        s * 1e3,
        per(s),
        f / p,
        f / s
    );
}
