//! Tried as a new user would, with the real binaries: state kept from an earlier run must not
//! surprise. A geofence around the take-off point is uploaded and kept; after a restart
//! vehicle-sim says at start that it restored it; `offboard fly` then fails, naming the mode
//! the vehicle went to (AUTO.LOITER) and the vehicle's own words about the geofence;
//! `vehicle-sim --reset` says it removed the fence, and the next flight lands.

use anyhow::{ensure, Context, Result};
use mavlink::dialects::common::*;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use tests::*;

/// vehicle-sim in lockstep on `port` with the data folder `dir`, its stderr lines sent on.
struct Vehicle {
    child: Child,
    lines: mpsc::Receiver<String>,
    seen: std::cell::RefCell<Vec<String>>,
}

impl Vehicle {
    fn start(port: u16, dir: &Path, extra: &[&str]) -> Self {
        let mut child = Command::new(built("vehicle-sim"))
            .args([
                "--bind",
                &format!("127.0.0.1:{port}"),
                "--no-default-remotes",
            ])
            .args(["--lockstep", "--data-dir"])
            .arg(dir)
            .args(extra)
            .env("NO_COLOR", "1")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("vehicle-sim starts");
        let (tx, lines) = mpsc::channel();
        let stderr = child.stderr.take().expect("piped");
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let v = Self {
            child,
            lines,
            seen: Default::default(),
        };
        // Up once it has said where it listens.
        v.said("vehicle-sim system", Duration::from_secs(10))
            .expect("vehicle-sim says where it listens");
        v
    }

    /// The first line so far or within `within` containing `what`, or every line seen.
    fn said(&self, what: &str, within: Duration) -> Result<String, Vec<String>> {
        let deadline = Instant::now() + within;
        let mut seen = self.seen.borrow_mut();
        if let Some(l) = seen.iter().find(|l| l.contains(what)) {
            return Ok(l.clone());
        }
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            match self.lines.recv_timeout(left) {
                Ok(l) => {
                    seen.push(l.clone());
                    if l.contains(what) {
                        return Ok(l);
                    }
                }
                Err(_) => break,
            }
        }
        Err(seen.clone())
    }
}

impl Drop for Vehicle {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `offboard fly --lockstep` against the vehicle on `port`, killed after two minutes.
fn fly(port: u16) -> Result<Output> {
    let mut child = Command::new(built("offboard"))
        .args(["fly", "--lockstep", "--connect"])
        .arg(format!("udpout:127.0.0.1:{port}"))
        .env("NO_COLOR", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()?;
    let deadline = Instant::now() + Duration::from_secs(120);
    while child.try_wait()?.is_none() {
        ensure!(
            Instant::now() < deadline,
            "offboard fly took over two minutes"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(child.wait_with_output()?)
}

/// An exclusion circle of 30 m around home: the take-off point is inside it.
fn fence_around_home() -> MISSION_ITEM_INT_DATA {
    let mut circle = mission_item(
        0,
        MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
        [30.0, 0.0, 0.0, 0.0],
        0.0,
        0.0,
        0.0,
    );
    circle.mission_type = MavMissionType::MAV_MISSION_TYPE_FENCE;
    circle
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_kept_fence_is_named_at_start_and_in_the_refusal_and_reset_removes_it() -> Result<()> {
    let dir = std::env::temp_dir().join(format!("vs-first-use-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let port = free_port();

    // A first run: a ground station uploads a geofence, which the vehicle keeps.
    let first = Vehicle::start(port, &dir, &[]);
    let mut g = Gcs::connect(format!("127.0.0.1:{port}").parse()?).await?;
    let kind = MavMissionType::MAV_MISSION_TYPE_FENCE;
    let result = tokio::time::timeout(5 * S, g.upload_list(kind, &[fence_around_home()])).await??;
    ensure!(
        result == MavMissionResult::MAV_MISSION_ACCEPTED,
        "{result:?}"
    );
    drop(g);
    drop(first);

    // After a restart it says what it restored.
    let again = Vehicle::start(port, &dir, &[]);
    let restored = again
        .said("restored from", Duration::from_secs(10))
        .map_err(|seen| anyhow::anyhow!("no restore line in {seen:?}"))?;
    ensure!(
        restored.contains("fence of 1 circle") && restored.contains("--reset"),
        "{restored}"
    );

    // The flight stops at the fence, and says where the vehicle went and what it said.
    let out = fly(port)?;
    let err = String::from_utf8_lossy(&out.stderr);
    println!("{restored}\n{err}");
    ensure!(!out.status.success(), "a flight through the fence: {err}");
    ensure!(err.contains("AUTO.LOITER"), "the mode by name: {err}");
    ensure!(
        err.contains("it said: \"Geofence"),
        "the vehicle's words: {err}"
    );
    drop(again);

    // --reset removes the fence and says so; the next flight lands.
    let reset = Vehicle::start(port, &dir, &["--reset"]);
    let said = reset
        .said("reset ", Duration::from_secs(10))
        .map_err(|seen| anyhow::anyhow!("no reset line in {seen:?}"))?;
    ensure!(said.contains("removed fence.waypoints"), "{said}");
    ensure!(
        !dir.join("0/fence.waypoints").exists(),
        "the fence file is gone"
    );
    let out = fly(port).context("the flight after --reset")?;
    ensure!(
        out.status.success(),
        "the flight after --reset: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    drop(reset);
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

#[test]
fn a_swarm_of_100_says_at_most_five_lines_at_start() {
    let base = free_port_run(100);
    let mut child = Command::new(built("vehicle-sim"))
        .args(["--count", "100", "--bind", &format!("127.0.0.1:{base}")])
        .args(["--no-default-remotes", "--data-dir", "none"])
        .env("NO_COLOR", "1")
        .env_remove("RUST_LOG")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("vehicle-sim starts");
    let stderr = child.stderr.take().expect("piped");
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    // Start-up is over once the swarm has said its line and a second has passed quietly.
    let mut lines = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(20);
    while Instant::now() < deadline {
        match rx.recv_timeout(Duration::from_secs(1)) {
            Ok(l) => lines.push(l),
            Err(_) if lines.iter().any(|l| l.contains("100 vehicles")) => break,
            Err(_) => {}
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    assert!(
        lines
            .iter()
            .any(|l| l.contains("100 vehicles") && l.contains("systems 1-100")),
        "{lines:#?}"
    );
    assert!(
        lines.len() <= 5,
        "{} lines at start: {lines:#?}",
        lines.len()
    );
}
