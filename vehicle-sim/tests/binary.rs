//! The real `vehicle-sim` binary, started the way a user starts it: it streams to the address
//! we give it, answers us, and shuts down cleanly on Ctrl-C (SIGINT).

use mavlink::dialects::common::*;
use protocol::link::{Link, LinkConfig};
use std::process::{Command, Stdio};
use std::time::Duration;
use tokio::time::{timeout, Instant};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn binary_streams_answers_and_stops_on_ctrl_c() {
    // Our port first (chosen by the OS), then the vehicle is told to stream to it.
    let mut gcs = Link::bind(LinkConfig::loopback(255, 190)).await.unwrap();
    let me = gcs.local_addr();
    let mut child = Command::new(env!("CARGO_BIN_EXE_vehicle-sim"))
        .args([
            "--instance",
            "3",
            "--bind",
            "127.0.0.1:0",
            "--no-default-remotes",
            "--data-dir",
            "none",
            "--remote",
            &me.to_string(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("vehicle-sim starts");

    // It speaks first (MAVSDK never does), as system 1 + instance.
    let (hb_from, sysid) = timeout(Duration::from_secs(10), async {
        loop {
            for r in gcs.recv().await {
                if let MavMessage::HEARTBEAT(h) = &r.message {
                    assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);
                    return (r.from, r.header.system_id);
                }
            }
        }
    })
    .await
    .expect("a heartbeat within 10 s");
    assert_eq!(sysid, 4, "instance 3 is system 4");

    // A command to it is acknowledged.
    gcs.send_to(
        hb_from,
        &protocol::peer::command_long(
            (4, 1),
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            0,
        ),
    );
    let ack = timeout(Duration::from_secs(3), async {
        loop {
            for r in gcs.recv().await {
                if let MavMessage::COMMAND_ACK(a) = r.message {
                    return a;
                }
            }
        }
    })
    .await
    .expect("an ACK");
    assert_eq!(ack.result, MavResult::MAV_RESULT_ACCEPTED);

    // Ctrl-C: a clean exit, status 0, promptly.
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap()
        .success());
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "vehicle-sim did not stop on SIGINT"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    assert!(status.success(), "{status:?}");
    let mut log = String::new();
    use std::io::Read;
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut log)
        .unwrap();
    assert!(log.contains("stopped at t ="), "{log}");
}

#[test]
fn bad_arguments_fail_with_a_clear_message() {
    let out = Command::new(env!("CARGO_BIN_EXE_vehicle-sim"))
        .args(["--home", "91,0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("LAT,LON,ALT"), "{err}");
    let dir = std::env::temp_dir().join(format!("vs-airframe-{}", std::process::id()));
    std::fs::write(&dir, "mass = -1\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_vehicle-sim"))
        .arg("--airframe")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("airframe"), "{err}");
    let _ = std::fs::remove_file(dir);
}
