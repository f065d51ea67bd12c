//! The hostile-link behaviour through the real binaries, as a user runs them: `vehicle-sim` and
//! `offboard` are the executables `./test.sh` builds (next to this test in `target/<profile>/`).
//! Every command answered, no frame out of a bad frame, junk shed, malformed setpoints rejected,
//! and a lockstep flight over 5 % loss through the seeded proxy.

use anyhow::Result;
use mavlink::dialects::common::*;
use std::process::{Child, Command, Stdio};
use std::time::Duration;
use tests::impair::{proxy, Impairment};
use tests::*;

/// The real vehicle-sim on a free loopback port, no default remotes.
struct Binary {
    child: Child,
    addr: std::net::SocketAddr,
}

impl Binary {
    fn start(extra: &[&str]) -> Self {
        let port = free_port();
        let child = Command::new(built("vehicle-sim"))
            .args([
                "--bind",
                &format!("127.0.0.1:{port}"),
                "--no-default-remotes",
            ])
            .args(if extra.contains(&"--data-dir") {
                &[][..]
            } else {
                &["--data-dir", "none"][..]
            })
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(300));
        Self {
            child,
            addr: format!("127.0.0.1:{port}").parse().unwrap(),
        }
    }
}

impl Drop for Binary {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_vehicle_binary_answers_unknown_commands_sheds_junk_and_obeys_nothing_hidden(
) -> Result<()> {
    let v = Binary::start(&[]);
    let sock = tokio::net::UdpSocket::bind("127.0.0.1:0").await?;
    // 65000: one COMMAND_ACK UNSUPPORTED, built from the raw frame.
    sock.send_to(&raw_command(76, 65000, 1), v.addr).await?;
    let acks = raw_acks(&sock, Duration::from_millis(800)).await;
    assert_eq!(acks, vec![(65000, MavResult::MAV_RESULT_UNSUPPORTED as u8)]);

    // A valid ARM hidden in a bad-checksum frame, a burst of junk, a NaN setpoint.
    let mut g = Gcs::connect(v.addr).await?;
    g.heartbeat().await?;
    let arm = g.link.encode(&command_long(
        1,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    let mut payload = vec![0x55u8; 4];
    payload.extend_from_slice(&arm);
    payload.resize(120, 0x55);
    let h = mavlink::MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: 1,
    };
    let mut carrier = protocol::wire::encode_v2(h, 385, &payload);
    let k = carrier.len() - 1;
    carrier[k] ^= 0xff;
    let mut rng = plant::Rng::new(3, 0);
    for i in 0..20_000 {
        if i % 100 == 0 {
            g.send_raw(&carrier);
            tokio::time::sleep(Duration::from_millis(1)).await;
        }
        let len = 1 + (rng.next_u64() % 280) as usize;
        let junk: Vec<u8> = (0..len).map(|_| rng.next_u64() as u8).collect();
        g.send_raw(&junk);
    }
    g.drain().await;
    g.send(&attitude_target(f64::NAN, 0.0, 0.0, 0.5));
    let hb = g.heartbeat().await?;
    assert!(
        !hb.base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
        "the hidden ARM was not obeyed"
    );
    let texts = {
        let t0 = tokio::time::Instant::now();
        while t0.elapsed() < Duration::from_millis(1500) {
            let _ = g.next(Duration::from_millis(50)).await;
        }
        g.texts.clone()
    };
    assert!(
        texts.iter().any(|t| t.contains("rejected")),
        "the NaN setpoint was reported: {texts:?}"
    );
    assert!(
        g.heartbeat().await.is_ok(),
        "still heartbeating after the junk"
    );
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_binaries_fly_a_lockstep_flight_over_5_percent_loss_as_over_a_clean_link() -> Result<()>
{
    /// `offboard fly --lockstep --duration 10 --json` to `addr`, less what the link changes.
    async fn fly_json(addr: std::net::SocketAddr) -> Result<(serde_json::Value, u64)> {
        let out = tokio::task::spawn_blocking(move || {
            Command::new(built("offboard"))
                .args(["fly", "--connect", &format!("udpout:{addr}")])
                .args(["--lockstep", "--duration", "10", "--json"])
                .output()
        })
        .await??;
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let mut j: serde_json::Value = serde_json::from_slice(&out.stdout)?;
        let o = j.as_object_mut().unwrap();
        o.remove("wall_s");
        o.remove("duplicates");
        let resends = o.remove("resends").and_then(|r| r.as_u64()).unwrap();
        Ok((j, resends))
    }
    let clean_vehicle = Binary::start(&["--lockstep"]);
    let (clean, _) = fly_json(clean_vehicle.addr).await?;
    let v = Binary::start(&["--lockstep"]);
    let link = Impairment::lossy(0.05, Duration::ZERO);
    let p = proxy(v.addr, link, link, 21).await?;
    let (lossy, resends) = fly_json(p.addr).await?;
    assert_eq!(clean["landed"], true);
    assert_eq!(lossy, clean, "the figures over 5 % loss are the clean ones");
    let dropped = p.up.dropped.load(std::sync::atomic::Ordering::Relaxed)
        + p.down.dropped.load(std::sync::atomic::Ordering::Relaxed);
    assert!(dropped > 50, "the proxy did drop datagrams: {dropped}");
    assert!(resends > 0, "and the offboard resent: {resends}");
    Ok(())
}
