//! Nothing acknowledged is lost: the real `vehicle-sim` binary with `--data-dir`, killed with
//! SIGKILL at a random moment of a burst of PARAM_SETs and mission uploads, a hundred times (four
//! tests of 25, side by side). After each kill it restarts on the same folder: the files always
//! load, and every parameter and mission acknowledged before the kill is there (or a newer one
//! that was sent and not yet acknowledged). Then PREFLIGHT_STORAGE and a hand-broken file.

use anyhow::{bail, Result};
use mavlink::dialects::common::*;
use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tests::*;

/// A running vehicle-sim, killed (SIGKILL) and reaped when dropped.
struct Running(Child);

impl Running {
    /// SIGKILL, and what it said on stderr.
    fn kill(mut self) -> String {
        let _ = self.0.kill();
        let mut err = String::new();
        if let Some(mut e) = self.0.stderr.take() {
            let _ = std::io::Read::read_to_string(&mut e, &mut err);
        }
        err
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn spawn(dir: &Path, port: u16, extra: &[&str]) -> Running {
    let child = Command::new(built("vehicle-sim"))
        .args([
            "--bind",
            &format!("127.0.0.1:{port}"),
            "--no-default-remotes",
        ])
        .arg("--data-dir")
        .arg(dir)
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("vehicle-sim");
    Running(child)
}

/// The parameters the burst writes, and the values it cycles through (all valid).
const PARAMS: [(&str, f32); 3] = [
    ("BAT1_CAPACITY", 1000.0),
    ("MIS_TAKEOFF_ALT", 2.0),
    ("MPC_XY_VEL_MAX", 3.0),
];

/// A mission of `n` waypoints whose altitudes say which upload it was (`tag`).
fn mission_item(tag: u32, seq: u16, n: u16) -> MISSION_ITEM_INT_DATA {
    MISSION_ITEM_INT_DATA {
        param1: 0.0,
        param2: 0.0,
        param3: 0.0,
        param4: f32::NAN,
        x: 473_977_420 + i32::from(seq) * 100,
        y: 85_455_940,
        z: 5.0 + tag as f32 * 0.01,
        seq,
        command: MavCmd::MAV_CMD_NAV_WAYPOINT,
        target_system: 1,
        target_component: 1,
        frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        current: 0,
        autocontinue: u8::from(seq + 1 < n),
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
    }
}

/// What the burst sent and what was acknowledged.
#[derive(Default, Debug)]
struct Ledger {
    /// Per parameter: every value sent, in order, and how many of them were acknowledged when
    /// the last acknowledgment came (the values from there on may or may not have landed).
    sent: HashMap<&'static str, Vec<f32>>,
    acked: HashMap<&'static str, usize>,
    /// Missions: tags sent (MISSION_COUNT), and the last one acknowledged.
    missions_sent: Vec<u32>,
    mission_acked: Option<u32>,
}

/// A small deterministic generator (xorshift), one per iteration.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
}

/// A burst of `for_ms`: a PARAM_SET every 2 ms, a mission upload under way at all times.
async fn burst(g: &mut Gcs, for_ms: u64, iteration: u32) -> Result<Ledger> {
    let mut l = Ledger::default();
    let end = Instant::now() + Duration::from_millis(for_ms);
    let mut k = 0u32;
    let mut upload: Option<(u32, u16)> = None;
    while Instant::now() < end {
        let (name, base) = PARAMS[k as usize % PARAMS.len()];
        let value = base + (iteration * 1000 + k) as f32 * 0.001;
        g.send(&param_set(name, value));
        l.sent.entry(name).or_default().push(value);
        k += 1;
        if upload.is_none() {
            let tag = iteration * 1000 + k;
            let n = 3;
            g.send(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                count: n,
                target_system: 1,
                target_component: 1,
                mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
                opaque_id: 0,
            }));
            l.missions_sent.push(tag);
            upload = Some((tag, n));
        }
        while let Ok(r) = g.next(Duration::from_millis(2)).await {
            match r.message {
                MavMessage::PARAM_VALUE(v) => {
                    let name = PARAMS.iter().map(|p| p.0).find(|n| param_id(&v) == *n);
                    if let Some(name) = name {
                        let sent = &l.sent[name];
                        if let Some(i) = sent.iter().rposition(|x| *x == v.param_value) {
                            l.acked.insert(name, i + 1);
                        }
                    }
                }
                MavMessage::MISSION_REQUEST_INT(q) => {
                    if let Some((tag, n)) = upload {
                        g.send(&MavMessage::MISSION_ITEM_INT(mission_item(tag, q.seq, n)));
                    }
                }
                MavMessage::MISSION_ACK(a) => {
                    if let Some((tag, _)) = upload.take() {
                        if a.mavtype == MavMissionResult::MAV_MISSION_ACCEPTED {
                            l.mission_acked = Some(tag);
                        }
                    }
                }
                _ => {}
            }
        }
    }
    Ok(l)
}

fn param_id(v: &PARAM_VALUE_DATA) -> String {
    let b: &[u8] = &v.param_id[..];
    let end = b.iter().position(|c| *c == 0).unwrap_or(b.len());
    String::from_utf8_lossy(&b[..end]).into_owned()
}

async fn read_param(g: &mut Gcs, name: &str) -> Result<f32> {
    g.send(&MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        param_index: -1,
        target_system: 1,
        target_component: 1,
        param_id: name.into(),
    }));
    g.wait_for(Duration::from_secs(2), |m| match m {
        MavMessage::PARAM_VALUE(v) if param_id(v) == name => Some(v.param_value),
        _ => None,
    })
    .await
}

/// The stored mission's tag (from its first item's altitude), `None` when empty.
async fn mission_tag(g: &mut Gcs) -> Result<Option<u32>> {
    let items = g.download_mission().await?;
    Ok(items.first().map(|i| ((i.z - 5.0) / 0.01).round() as u32))
}

/// Connects to the vehicle at `addr` (retrying while it starts).
async fn connect(addr: SocketAddr) -> Result<Gcs> {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        // Hellos sent before the process has bound are lost: try again every 100 ms.
        let mut g = Gcs::connect(addr).await?;
        let heard = g
            .wait_for(Duration::from_millis(100), |m| {
                matches!(m, MavMessage::HEARTBEAT(_)).then_some(())
            })
            .await;
        if heard.is_ok() {
            return Ok(g);
        }
        if Instant::now() > deadline {
            bail!("no HEARTBEAT from {addr}");
        }
    }
}

/// A vehicle on the data folder `dir`, and a ground station that heard it. The port is free a
/// moment before the vehicle binds it, so another test may take it in between: a vehicle that
/// exits at once (its bind failed) is started again on another port, three times at most.
async fn start(dir: &Path, extra: &[&str]) -> Result<(Running, Gcs)> {
    let mut last = String::new();
    for _ in 0..3 {
        let port = free_port();
        let addr: SocketAddr = ([127, 0, 0, 1], port).into();
        let mut child = spawn(dir, port, extra);
        match connect(addr).await {
            Ok(g) => return Ok((child, g)),
            Err(e) if matches!(child.0.try_wait(), Ok(Some(_))) => {
                last = format!("{e}: {}", child.kill());
            }
            Err(e) => bail!("{e}: {}", child.kill()),
        }
    }
    bail!("three starts failed; the last: {last}")
}

/// Kill-and-restart rounds `first..first + n`, each on a data folder of its own.
async fn rounds(first: u32, n: u32) -> Result<()> {
    let root = std::env::temp_dir().join(format!("vs-persist-{}-{first}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ u64::from(first));
    let (mut params_checked, mut missions_checked) = (0, 0);
    for it in first..first + n {
        let dir = root.join(it.to_string());
        // A disk 20 ms slow: acknowledging before the write lands would be caught.
        let (child, mut g) = start(&dir, &["--data-write-delay-ms", "20"])
            .await
            .map_err(|e| anyhow::anyhow!("round {it}: no start: {e}"))?;
        let ledger = burst(&mut g, 20 + rng.next() % 300, it).await?;
        drop(child); // SIGKILL
        drop(g);
        let (child, mut g) = start(&dir, &[])
            .await
            .map_err(|e| anyhow::anyhow!("round {it}: no restart: {e}"))?;
        for (name, sent) in &ledger.sent {
            let Some(&acked) = ledger.acked.get(name) else {
                continue;
            };
            let got = read_param(&mut g, name).await?;
            // The last acknowledged value, or one sent after it.
            assert!(
                sent[acked - 1..].contains(&got),
                "round {it}: {name} = {got}, acknowledged {} (sent after: {:?})",
                sent[acked - 1],
                &sent[acked..]
            );
            params_checked += 1;
        }
        if let Some(acked) = ledger.mission_acked {
            let got = mission_tag(&mut g).await?;
            let i = ledger
                .missions_sent
                .iter()
                .position(|t| *t == acked)
                .unwrap();
            assert!(
                got.is_some_and(|t| ledger.missions_sent[i..].contains(&t)),
                "round {it}: mission {got:?}, acknowledged {acked}"
            );
            missions_checked += 1;
        }
        drop(child);
    }
    eprintln!("{n} rounds: {params_checked} parameters and {missions_checked} missions found as acknowledged");
    assert!(
        params_checked >= n as usize,
        "the bursts acknowledged too little to check"
    );
    assert!(missions_checked >= n as usize / 2);
    let _ = std::fs::remove_dir_all(&root);
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigkill_during_writes_loses_nothing_acknowledged_rounds_0_to_24() -> Result<()> {
    rounds(0, 25).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigkill_during_writes_loses_nothing_acknowledged_rounds_25_to_49() -> Result<()> {
    rounds(25, 25).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigkill_during_writes_loses_nothing_acknowledged_rounds_50_to_74() -> Result<()> {
    rounds(50, 25).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigkill_during_writes_loses_nothing_acknowledged_rounds_75_to_99() -> Result<()> {
    rounds(75, 25).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn preflight_storage_resets_and_a_broken_file_is_named_or_set_aside() -> Result<()> {
    let dir = std::env::temp_dir().join(format!("vs-persist-storage-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let port = free_port();
    let child = spawn(&dir, port, &[]);
    let mut g = connect(([127, 0, 0, 1], port).into()).await?;
    g.send(&param_set("MIS_TAKEOFF_ALT", 7.5));
    // The echo of a PARAM_SET is its acknowledgment: the value is on disk once it comes.
    let echo = g
        .wait_for(Duration::from_secs(2), |m| match m {
            MavMessage::PARAM_VALUE(v) if param_id(v) == "MIS_TAKEOFF_ALT" => Some(v.param_value),
            _ => None,
        })
        .await?;
    assert_eq!(echo, 7.5);
    // Instance 0 keeps its state in DIR/0.
    let params = dir.join("0").join("params.toml");
    let text = std::fs::read_to_string(&params)?;
    assert!(text.contains("MIS_TAKEOFF_ALT = 7.5"), "{text}");
    // Reset to the defaults (param1 = 2): acknowledged once written; the file keeps nothing.
    let reset = g
        .command(
            MavCmd::MAV_CMD_PREFLIGHT_STORAGE,
            [2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await?;
    assert_eq!(reset, MavResult::MAV_RESULT_ACCEPTED);
    assert_ne!(read_param(&mut g, "MIS_TAKEOFF_ALT").await?, 7.5);
    assert!(!std::fs::read_to_string(&params)?.contains("MIS_TAKEOFF_ALT"));
    let bad = g
        .command(
            MavCmd::MAV_CMD_PREFLIGHT_STORAGE,
            [9.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
        .await?;
    assert_eq!(bad, MavResult::MAV_RESULT_DENIED);
    drop(child);
    // A hand-broken file: the vehicle refuses to start and names file and line ...
    std::fs::write(&params, "# edited\nMIS_TAKEOFF_ALT = 2\nSIM_MASS = -1\n")?;
    let out = Command::new(built("vehicle-sim"))
        .args([
            "--bind",
            "127.0.0.1:0",
            "--no-default-remotes",
            "--data-dir",
        ])
        .arg(&dir)
        .output()?;
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("params.toml:3:") && err.contains("SIM_MASS"),
        "{err}"
    );
    // ... or, asked to, sets it aside and starts from the defaults.
    let port = free_port();
    let child = spawn(&dir, port, &["--reset-bad-data"]);
    let mut g = connect(([127, 0, 0, 1], port).into()).await?;
    assert_eq!(read_param(&mut g, "MIS_TAKEOFF_ALT").await?, 2.5);
    assert!(dir.join("0").join("params.toml.bad").exists());
    drop(child);
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

/// On a slow disk (every write 300 ms late), the acknowledgment of a stored change waits for
/// it: PARAM_SET's PARAM_VALUE, the upload's MISSION_ACK and PREFLIGHT_STORAGE's COMMAND_ACK
/// come only once the file holds the change, while the vehicle keeps streaming meanwhile.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn acknowledgments_wait_for_a_slow_disk_and_the_vehicle_keeps_streaming() -> Result<()> {
    let dir = std::env::temp_dir().join(format!("vs-persist-slow-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.clone();
    let v = spawn_vehicle(move |c| {
        c.data_dir = Some(d);
        c.data_write_delay = Duration::from_millis(300);
    })
    .await?;
    let mut g = Gcs::connect(v.addr).await?;
    g.heartbeat().await?;
    let t0 = Instant::now();
    g.send(&param_set("MIS_TAKEOFF_ALT", 6.5));
    let mut streamed = 0;
    let echo = loop {
        let r = g.next(Duration::from_secs(3)).await?;
        match r.message {
            MavMessage::PARAM_VALUE(p) if param_id(&p) == "MIS_TAKEOFF_ALT" => break p,
            MavMessage::ATTITUDE(_) => streamed += 1,
            _ => {}
        }
    };
    let waited = t0.elapsed();
    assert_eq!(echo.param_value, 6.5);
    assert!(
        waited >= Duration::from_millis(290),
        "acknowledged after {waited:?}"
    );
    let text = std::fs::read_to_string(dir.join("params.toml"))?;
    assert!(
        text.contains("MIS_TAKEOFF_ALT = 6.5"),
        "acknowledged, on disk: {text}"
    );
    assert!(
        streamed > 10,
        "the vehicle streamed meanwhile ({streamed} ATTITUDE)"
    );
    // A mission upload's final MISSION_ACK waits the same way.
    let t1 = Instant::now();
    g.send(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: 1,
        target_system: 1,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    }));
    g.wait_for(Duration::from_secs(2), |m| {
        matches!(m, MavMessage::MISSION_REQUEST_INT(_)).then_some(())
    })
    .await?;
    g.send(&MavMessage::MISSION_ITEM_INT(mission_item(7, 0, 1)));
    let ack = g
        .wait_for(Duration::from_secs(3), |m| match m {
            MavMessage::MISSION_ACK(a) => Some(a.mavtype),
            _ => None,
        })
        .await?;
    assert_eq!(ack, MavMissionResult::MAV_MISSION_ACCEPTED);
    assert!(
        t1.elapsed() >= Duration::from_millis(290),
        "{:?}",
        t1.elapsed()
    );
    assert!(
        std::fs::read_to_string(dir.join("mission.waypoints"))?
            .lines()
            .count()
            == 2
    );
    v.stop().await?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
