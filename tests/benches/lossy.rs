//! The lockstep floor's loss axis: `vehicle-sim --lockstep` and `offboard fly --lockstep` as two
//! processes (climb, the 60 s rectangle, land: about 7,300 control periods), through the seeded
//! impairing proxy of `tests/src/impair.rs`, run in this process. The proxy drops 0, 1, 5 and
//! 20 % of the datagrams each way (no delay), five flights each, interleaved; each flight's
//! figures must equal the clean flight's, bit for bit. Prints each loss's median wall time
//! against the clean flight's (through the same proxy, which costs its own hop), and the
//! resends, duplicates and datagrams sent. Then 0-5 ms of random delay each way and no loss,
//! over 10 s of the rectangle, against the same clean: the datagrams the offboard sent, so a
//! resend timer that fires early shows.
//!
//! ```text
//! cargo bench -p tests --bench lossy
//! ```
//!
//! It builds the two release binaries first (`cargo build --release`). `LOSSY_OFFBOARD=PATH`
//! flies another build of `offboard` instead (an older one, to compare): its figures are then
//! reported, not required to match.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use tests::impair::{proxy, Impairment};
use tests::process::KillOnDrop;

/// Flights per loss.
const RUNS: usize = 5;
/// The losses each way.
const LOSSES: [f64; 4] = [0.0, 0.01, 0.05, 0.20];

/// One flight through the proxy, as `offboard fly --json` reported it.
struct Flight {
    wall_s: f64,
    /// The report less what depends on the link (wall time, resends, duplicates).
    figures: serde_json::Value,
    resends: u64,
    duplicates: u64,
    /// Datagrams the offboard sent (the proxy's uplink saw them).
    sent: u64,
    /// Datagrams the proxy dropped, both ways.
    dropped: u64,
}

/// Starts `vehicle-sim --lockstep` on a free port and returns it once it is bound.
fn vehicle(sim: &Path) -> (KillOnDrop, std::net::SocketAddr) {
    let port = tests::free_port();
    let bind: std::net::SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    let mut v = Command::new(sim)
        .args([
            "--lockstep",
            "--no-default-remotes",
            "--bind",
            &bind.to_string(),
        ])
        .args(["--data-dir", "none"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(v.stderr.take().unwrap());
    let mut line = String::new();
    while err.read_line(&mut line).unwrap() > 0 && !line.contains("vehicle-sim system") {
        line.clear();
    }
    // Keep draining its log so it never blocks on a full pipe.
    std::thread::spawn(move || {
        let mut sink = String::new();
        while err.read_line(&mut sink).map(|n| n > 0).unwrap_or(false) {
            sink.clear();
        }
    });
    (KillOnDrop(v), bind)
}

/// One lockstep flight through a proxy impairing both ways with `link`, drawing from `seed`;
/// `duration`: that much of the rectangle (None: all of it).
fn flight(
    rt: &tokio::runtime::Runtime,
    (sim, offboard): (&Path, &Path),
    link: Impairment,
    seed: u64,
    duration: Option<&str>,
) -> Flight {
    let (_v, addr) = vehicle(sim);
    let p = rt.block_on(proxy(addr, link, link, seed)).unwrap();
    let mut cmd = Command::new(offboard);
    cmd.args(["fly", "--lockstep", "--json", "--connect"])
        .arg(format!("udpout:{}", p.addr));
    if let Some(d) = duration {
        cmd.args(["--duration", d]);
    }
    let t0 = Instant::now();
    let out = cmd.output().unwrap();
    let wall_s = t0.elapsed().as_secs_f64();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let take = |j: &mut serde_json::Value, k: &str| j.as_object_mut().unwrap().remove(k);
    take(&mut j, "wall_s");
    // (An older offboard reports neither.)
    let resends = take(&mut j, "resends")
        .and_then(|v| v.as_u64())
        .unwrap_or(0);
    let duplicates = take(&mut j, "duplicates")
        .and_then(|v| v.as_u64())
        .unwrap_or(0);
    Flight {
        wall_s,
        figures: j,
        resends,
        duplicates,
        sent: p.up.seen.load(Ordering::Relaxed),
        dropped: p.up.dropped.load(Ordering::Relaxed) + p.down.dropped.load(Ordering::Relaxed),
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    // Whole flights of two processes: nothing to do when cargo only tests the bench targets.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let (sim, mut offboard): (PathBuf, PathBuf) = tests::process::release_binaries();
    let other = std::env::var_os("LOSSY_OFFBOARD").map(PathBuf::from);
    if let Some(o) = &other {
        offboard = o.clone();
        println!("lossy: flying {}", offboard.display());
    }
    let bins = (sim.as_path(), offboard.as_path());
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap();
    let mut runs: Vec<Vec<Flight>> = LOSSES.iter().map(|_| Vec::new()).collect();
    for r in 0..RUNS {
        for (k, &loss) in LOSSES.iter().enumerate() {
            let f = flight(
                &rt,
                bins,
                Impairment::lossy(loss, Duration::ZERO),
                1 + r as u64,
                None,
            );
            runs[k].push(f);
        }
    }
    let clean = &runs[0][0].figures;
    for (k, flights) in runs.iter().enumerate() {
        for f in flights {
            assert_eq!(
                &f.figures,
                clean,
                "{} % loss changed the figures",
                LOSSES[k] * 100.0
            );
        }
    }
    let clean_wall = median(runs[0].iter().map(|f| f.wall_s).collect());
    let med = |fl: &[Flight], get: fn(&Flight) -> f64| median(fl.iter().map(get).collect());
    println!(
        "lossy: the lockstep rectangle, two processes through the proxy, medians of {RUNS} (interleaved)"
    );
    println!("| loss each way | wall time | against clean | resends | duplicates | datagrams dropped | datagrams sent by the offboard |");
    println!("|---|---|---|---|---|---|---|");
    for (k, flights) in runs.iter().enumerate() {
        let wall = med(flights, |f| f.wall_s);
        println!(
            "| {:.0} % | {:.0} ms | {:.2}x | {:.0} | {:.0} | {:.0} | {:.0} |",
            LOSSES[k] * 100.0,
            wall * 1e3,
            wall / clean_wall,
            med(flights, |f| f.resends as f64),
            med(flights, |f| f.duplicates as f64),
            med(flights, |f| f.dropped as f64),
            med(flights, |f| f.sent as f64),
        );
    }
    delay_axis(&rt, bins, other.is_some());
}

/// A slow, jittery link and no loss: the resend timer must learn the round trip and not resend
/// early, so the datagrams sent stay near the clean flight's.
fn delay_axis(rt: &tokio::runtime::Runtime, bins: (&Path, &Path), other: bool) {
    let jitter = Impairment::lossy(0.0, Duration::from_millis(5));
    let (mut clean10, mut slow10) = (Vec::new(), Vec::new());
    for r in 0..2 {
        clean10.push(flight(rt, bins, Impairment::NONE, 1 + r, Some("10")));
        slow10.push(flight(rt, bins, jitter, 1 + r, Some("10")));
    }
    for f in &slow10 {
        assert!(
            other || f.figures == clean10[0].figures,
            "delay changed the figures"
        );
    }
    let sent = |fl: &[Flight]| median(fl.iter().map(|f| f.sent as f64).collect());
    println!(
        "lossy_delay: 10 s of the rectangle with 0-5 ms of random delay each way, no loss (medians of 2): wall {:.2} s against {:.2} s clean; datagrams sent by the offboard {:.0} against {:.0} clean ({:+.2} %), resends {:.0}, duplicates {:.0}",
        median(slow10.iter().map(|f| f.wall_s).collect()),
        median(clean10.iter().map(|f| f.wall_s).collect()),
        sent(&slow10),
        sent(&clean10),
        (sent(&slow10) / sent(&clean10) - 1.0) * 100.0,
        median(slow10.iter().map(|f| f.resends as f64).collect()),
        median(slow10.iter().map(|f| f.duplicates as f64).collect()),
    );
}
