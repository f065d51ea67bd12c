//! The real binaries, run the way a user runs them: `vehicle-sim` in one process, `offboard fly`
//! in another, talking over loopback UDP; `offboard demo`; and the exit code of a failure.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn offboard() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_offboard"))
}

/// `vehicle-sim` next to `offboard` in the same target directory (`cargo test --workspace`
/// builds it for its own integration tests).
fn vehicle_sim() -> PathBuf {
    let p = offboard().with_file_name(format!("vehicle-sim{}", std::env::consts::EXE_SUFFIX));
    assert!(
        p.exists(),
        "{} is missing: run `cargo build -p vehicle-sim` (./test.sh does)",
        p.display()
    );
    p
}

/// A free loopback UDP port (bound and released; the vehicle binds it right after).
fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A child process killed when dropped: a failing assertion leaves no vehicle-sim running.
struct KillOnDrop(std::process::Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn wait_exit(child: &mut std::process::Child, limit: Duration) -> std::process::ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            panic!("process did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn two_processes_fly_the_rectangle_in_lockstep() {
    let port = free_port();
    let mut sim = vehicle(port, ["--lockstep"]);
    let out = Command::new(offboard())
        .args([
            "fly",
            "--connect",
            &format!("udpout:127.0.0.1:{port}"),
            "--lockstep",
            "--duration",
            "25",
            "--json",
        ])
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    let _ = Command::new("kill")
        .args(["-INT", &sim.0.id().to_string()])
        .status();
    let sim_status = wait_exit(&mut sim.0, Duration::from_secs(5));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "offboard fly failed: {:?}\n{}",
        out.status,
        stderr
            .chars()
            .rev()
            .take(2000)
            .collect::<String>()
            .chars()
            .rev()
            .collect::<String>()
    );
    assert!(sim_status.success(), "vehicle-sim exit {sim_status:?}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(
        lines.len(),
        1,
        "exactly one JSON object on stdout: {stdout}"
    );
    let v: serde_json::Value = serde_json::from_str(lines[0]).unwrap();
    for key in offboard::report::FIGURE_KEYS {
        assert!(v.get(key).is_some(), "{key} in {v}");
    }
    assert_eq!(v["stable"], true);
    assert_eq!(v["landed"], true);
    assert!(v["pos_rms_m"].as_f64().unwrap() < 0.3, "{v}");
}

#[test]
fn sihs_plant_by_name_flies_both_setpoint_kinds_with_its_drag_lag() {
    // vehicle-sim --airframe px4-sih-quadx: the offboard reads SIH's model from the vehicle
    // (X layout, linear thrust) and flies it with rotor speeds (its own X mixer) and with
    // attitude setpoints. SIH's 1 N s/m drag, which law (9) does not model, leaves the same
    // along-track lag on both: c v / (m K1) = 1 N s/m x 2 m/s / (1 kg x 2) = 1.0 m.
    for setpoint in ["rotor-speed", "attitude"] {
        let port = free_port();
        let sim = vehicle(port, ["--lockstep", "--airframe", "px4-sih-quadx"]);
        let out = Command::new(offboard())
            .args(["fly", "--lockstep", "--duration", "20", "--json"])
            .args(["--setpoint", setpoint, "--connect"])
            .arg(format!("udpout:127.0.0.1:{port}"))
            .stderr(Stdio::piped())
            .output()
            .unwrap();
        drop(sim);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{setpoint}: {stderr}");
        assert!(
            stderr.contains("airframe (read from the vehicle): m 1 kg, b 5e-6, k 1e-7"),
            "{stderr}"
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(
            (v["stable"].as_bool(), v["landed"].as_bool()),
            (Some(true), Some(true))
        );
        let max = v["pos_max_m"].as_f64().unwrap();
        assert!((0.95..1.1).contains(&max), "{setpoint}: {v}");
    }
}

#[test]
fn demo_runs_both_setpoint_kinds_and_prints_one_json_object() {
    let dir = std::env::temp_dir().join(format!("offboard-demo-{}", std::process::id()));
    let out = Command::new(offboard())
        .args(["demo", "--duration", "20", "--json", "--report"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let flights = v["flights"].as_array().unwrap();
    assert_eq!(flights.len(), 2);
    assert_eq!(flights[0]["setpoint"], "rotor-speed");
    assert_eq!(flights[1]["setpoint"], "attitude");
    for f in flights {
        assert_eq!(f["stable"], true, "{f}");
        assert_eq!(f["landed"], true, "{f}");
    }
    for stem in ["fly-rotor-speed-lockstep", "fly-attitude-lockstep"] {
        for ext in ["csv", "png", "svg", "json"] {
            let p = dir.join(format!("{stem}.{ext}"));
            assert!(
                std::fs::metadata(&p)
                    .map(|m| m.len() > 100)
                    .unwrap_or(false),
                "{}",
                p.display()
            );
        }
    }
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn no_vehicle_exits_2_with_clear_words() {
    let port = free_port();
    let t0 = Instant::now();
    let out = Command::new(offboard())
        .args([
            "fly",
            "--connect",
            &format!("udpout:127.0.0.1:{port}"),
            "--heartbeat-timeout",
            "1",
        ])
        .output()
        .unwrap();
    assert!(t0.elapsed() < Duration::from_secs(5));
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no HEARTBEAT"), "{err}");
}

#[test]
fn bad_address_is_refused_before_anything_is_sent() {
    let out = Command::new(offboard())
        .args(["fly", "--connect", "ftp:1.2.3.4:5"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("expected udpin"), "{err}");
}

#[test]
fn reproduce_json_is_one_object_with_three_cases() {
    let out = Command::new(offboard())
        .args(["reproduce", "--json", "--no-plots"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let cases = v["cases"].as_array().unwrap();
    let names: Vec<&str> = cases.iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert_eq!(
        names,
        ["proposed", "algorithm-a", "algorithm-a-proposed-gains"]
    );
    assert_eq!(cases[2]["stable"], false);
    assert!(cases[2]["diverged_at_s"].as_f64().is_some());
    assert!(cases[0]["diverged_at_s"].is_null());
}

#[test]
fn reproduce_runs_the_paper_literally_and_reports_both_times_of_the_divergence() {
    let out = Command::new(offboard())
        .args([
            "reproduce",
            "--json",
            "--no-plots",
            "--case",
            "algorithm-a-proposed-gains",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let c = &v["cases"][0];
    assert_eq!(c["saturation"], "paper");
    let (from, at) = (
        c["diverging_from_s"].as_f64().unwrap(),
        c["diverged_at_s"].as_f64().unwrap(),
    );
    assert!(
        from < at && at < 25.0,
        "paper mode: off the track at {from} s, tilt 90 deg at {at} s"
    );
    assert!(
        c["pos_rms_m"].as_f64().unwrap() > 1.0,
        "figures up to divergence, not null"
    );
    let guarded = Command::new(offboard())
        .args([
            "reproduce",
            "--json",
            "--no-plots",
            "--case",
            "algorithm-a-proposed-gains",
            "--saturation",
            "guarded",
        ])
        .output()
        .unwrap();
    let g: serde_json::Value = serde_json::from_slice(&guarded.stdout).unwrap();
    assert_eq!(g["cases"][0]["saturation"], "guarded");
    assert!(
        g["cases"][0]["diverged_at_s"].as_f64().unwrap() > at,
        "the guards postpone it"
    );
}

fn scenario_file(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("offboard-bin-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_bad_scenario_is_refused_with_file_line_and_key_and_nothing_runs() {
    let p = scenario_file("bad.toml", "duration = 10\n\n[controller]\nf = 0.2\n");
    let out = Command::new(offboard())
        .args(["reproduce", "--no-plots", "--scenario"])
        .arg(&p)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("{}:4: controller.f:", p.display())),
        "{err}"
    );
    assert!(
        out.stdout.is_empty(),
        "nothing ran: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    let out = Command::new(offboard())
        .args(["sweep", "--no-plots", "--vary", "controller.k3=1,-1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("controller.k3") && err.contains("--set"),
        "{err}"
    );
}

fn sweep_json(extra: &[&str]) -> String {
    let out = Command::new(offboard())
        .args([
            "sweep",
            "--json",
            "--no-plots",
            "--duration",
            "10",
            "--vary",
            "controller.f=2,5,10,30",
            "--vary",
            "controller.k3=1,2",
        ])
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn sweeps_are_the_same_on_any_thread_count_and_shards_merge_to_one_run() {
    let one = sweep_json(&["--threads", "1"]);
    assert_eq!(one, sweep_json(&["--threads", "3"]));
    let v: serde_json::Value = serde_json::from_str(&one).unwrap();
    let cases = v["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 8);
    assert_eq!(
        cases[7]["params"],
        serde_json::json!({"controller.f": 30, "controller.k3": 2})
    );
    assert!(cases[0]["pos_rms_m"].as_f64().is_some());
    let parts: Vec<PathBuf> = (0..3)
        .map(|k| {
            scenario_file(
                &format!("part{k}.json"),
                &sweep_json(&["--shard", &format!("{k}/3")]),
            )
        })
        .collect();
    let merged = Command::new(offboard())
        .args(["sweep", "merge", "--json", "--no-plots"])
        .args(&parts)
        .output()
        .unwrap();
    assert!(
        merged.status.success(),
        "{}",
        String::from_utf8_lossy(&merged.stderr)
    );
    assert_eq!(String::from_utf8(merged.stdout).unwrap(), one);
}

#[test]
fn every_shipped_scenario_loads_and_flies() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        n += 1;
        let out = Command::new(offboard())
            .args(["reproduce", "--json", "--no-plots", "--scenario"])
            .arg(&p)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}: {}",
            p.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["cases"][0]["stable"], true, "{}", p.display());
    }
    assert!(n >= 5, "the five scenarios of the README at least: {n}");
}

/// `vehicle-sim` on `port`, keeping nothing (`--data-dir none`), with `extra` arguments.
fn vehicle<I, S>(port: u16, extra: I) -> KillOnDrop
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    KillOnDrop(
        Command::new(vehicle_sim())
            .args(["--bind", &format!("127.0.0.1:{port}")])
            .args(["--no-default-remotes", "--data-dir", "none"])
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    )
}

/// `vehicle-sim` in real time on `port`, streaming to `remote` too if given.
fn real_time_vehicle(port: u16, remote: Option<u16>) -> KillOnDrop {
    let remote = remote.map(|r| format!("127.0.0.1:{r}"));
    vehicle(port, remote.iter().flat_map(|r| ["--remote", r.as_str()]))
}

#[test]
fn a_vehicle_killed_mid_flight_ends_the_flight_with_exit_4_and_a_restarted_one_flies_again() {
    let port = free_port();
    let mut sim = real_time_vehicle(port, None);
    let mut fly = Command::new(offboard())
        .args(["fly", "--connect", &format!("udpout:127.0.0.1:{port}")])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Climb (2 s), settle (6 s), then into the rectangle.
    std::thread::sleep(Duration::from_secs(11));
    assert!(
        fly.try_wait().unwrap().is_none(),
        "still flying before the kill"
    );
    sim.0.kill().unwrap(); // SIGKILL
    let killed = Instant::now();
    let status = wait_exit(&mut fly, Duration::from_secs(10));
    let took = killed.elapsed();
    let _ = sim.0.wait();
    let mut stderr = String::new();
    use std::io::Read;
    fly.stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    assert_eq!(status.code(), Some(4), "{stderr}");
    assert!(
        took < Duration::from_secs(5),
        "exited {took:?} after the kill"
    );
    assert!(stderr.contains("telemetry lost"), "{stderr}");
    // The same port, a new vehicle, a new flight.
    let mut again = vehicle(port, ["--lockstep"]);
    let out = Command::new(offboard())
        .args([
            "fly",
            "--connect",
            &format!("udpout:127.0.0.1:{port}"),
            "--lockstep",
            "--duration",
            "5",
        ])
        .output()
        .unwrap();
    let _ = again.0.kill();
    let _ = again.0.wait();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("offboard exited 4 {took:?} after the vehicle's SIGKILL");
}

#[test]
fn an_offboard_killed_mid_flight_leaves_the_vehicle_loitering_in_the_air() {
    use mavlink::dialects::common::MavMessage;
    use protocol::link::{Link, LinkConfig};
    use protocol::mode::FlightMode;
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let mut gcs = Link::bind(LinkConfig::loopback(250, 190)).await.unwrap();
        let port = free_port();
        let mut sim = real_time_vehicle(port, Some(gcs.local_addr().port()));
        let mut fly = Command::new(offboard())
            .args(["fly", "--connect", &format!("udpout:127.0.0.1:{port}")])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // Watch until it is in OFFBOARD, well up, on the trajectory.
        let mut mode = None;
        let mut alt = 0.0f32;
        let watch_until = Instant::now() + Duration::from_secs(11);
        while Instant::now() < watch_until {
            if let Ok(frames) = tokio::time::timeout(Duration::from_millis(200), gcs.recv()).await {
                for r in frames {
                    match r.message {
                        MavMessage::HEARTBEAT(h) if r.header.component_id == 1 => {
                            mode = FlightMode::from_custom_mode(h.custom_mode)
                        }
                        MavMessage::LOCAL_POSITION_NED(p) => alt = -p.z,
                        _ => {}
                    }
                }
            }
        }
        assert_eq!(
            mode,
            Some(FlightMode::Offboard),
            "flying offboard before the kill"
        );
        assert!(alt > 1.5, "airborne: {alt} m");
        fly.kill().unwrap(); // SIGKILL
        let killed = Instant::now();
        let _ = fly.wait();
        let mut loiter_after = None;
        let mut lowest = f32::MAX;
        let until = Instant::now() + Duration::from_secs(5);
        while Instant::now() < until {
            if let Ok(frames) = tokio::time::timeout(Duration::from_millis(100), gcs.recv()).await {
                for r in frames {
                    match r.message {
                        MavMessage::HEARTBEAT(h)
                            if r.header.component_id == 1
                                && loiter_after.is_none()
                                && FlightMode::from_custom_mode(h.custom_mode)
                                    == Some(FlightMode::Loiter) =>
                        {
                            loiter_after = Some(killed.elapsed());
                        }
                        MavMessage::LOCAL_POSITION_NED(p) => lowest = lowest.min(-p.z),
                        _ => {}
                    }
                }
            }
        }
        let _ = sim.0.kill();
        let _ = sim.0.wait();
        let after = loiter_after.expect("the failsafe switched to LOITER");
        // COM_OF_LOSS_T is 1 s; the last setpoint left at most one period before the kill.
        assert!(
            after <= Duration::from_millis(1200),
            "LOITER {after:?} after the kill"
        );
        assert!(lowest > 1.0, "stayed airborne: lowest {lowest} m");
        eprintln!("LOITER {after:?} after the offboard's SIGKILL; lowest {lowest:.2} m over 5 s");
    });
}

#[test]
fn signed_binaries_fly_together_and_a_wrong_key_is_never_heard() {
    let key = scenario_file(
        "key.hex",
        "c0ffee00112233445566778899aabbccddeeff00112233445566778899aabbcc\n",
    );
    let wrong = scenario_file("wrong.hex", &"5a".repeat(32));
    let port = free_port();
    let mut sim = vehicle(
        port,
        [
            std::ffi::OsStr::new("--lockstep"),
            "--signing-key".as_ref(),
            key.as_os_str(),
        ],
    );
    let fly = |k: &std::path::Path, extra: &[&str]| {
        Command::new(offboard())
            .args([
                "fly",
                "--connect",
                &format!("udpout:127.0.0.1:{port}"),
                "--lockstep",
                "--duration",
                "5",
                "--signing-key",
            ])
            .arg(k)
            .args(extra)
            .output()
            .unwrap()
    };
    let ok = fly(&key, &["--json"]);
    let bad = fly(&wrong, &["--heartbeat-timeout", "2"]);
    let _ = sim.0.kill();
    let _ = sim.0.wait();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&ok.stdout).unwrap();
    assert_eq!(v["landed"], true);
    assert_eq!(
        bad.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
}
