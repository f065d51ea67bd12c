//! Hostile links: loss, delay, duplicates and reordering between the offboard and the vehicle
//! (through the seeded proxy of `tests::impair`), a flood of junk, a spray of spoofed peers.

use anyhow::{ensure, Context, Result};
use mavlink::dialects::common::*;
use offboard::fly::{FlyConfig, SetpointKind};
use protocol::connection::Address;
use std::time::Duration;
use tests::impair::{proxy, Impairment};
use tests::*;

fn lockstep(addr: std::net::SocketAddr) -> FlyConfig {
    let mut c = FlyConfig::new(Address::UdpOut(addr));
    c.setpoint = SetpointKind::RotorSpeed;
    c.lockstep = true;
    c
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn lockstep_over_5_percent_loss_flies_the_same_flight_as_a_clean_link() -> Result<()> {
    let clean_vehicle = spawn_vehicle(|c| c.lockstep = true).await?;
    let t0 = std::time::Instant::now();
    let clean = fly_within(lockstep(clean_vehicle.addr), 120 * S).await??;
    let clean_wall = t0.elapsed();
    clean_vehicle.stop().await?;

    let v = spawn_vehicle(|c| c.lockstep = true).await?;
    let lossy = Impairment {
        drop: 0.05,
        duplicate: 0.01,
        delay: Duration::ZERO,
        jitter: Duration::ZERO,
    };
    let p = proxy(v.addr, lossy, lossy, 5).await?;
    let t0 = std::time::Instant::now();
    let r = fly_within(lockstep(p.addr), 300 * S).await??;
    let lossy_wall = t0.elapsed();
    let s = v.stop().await?;
    let dropped = (
        p.up.dropped.load(std::sync::atomic::Ordering::Relaxed),
        p.down.dropped.load(std::sync::atomic::Ordering::Relaxed),
    );
    println!(
        "clean rms {:.6} max {:.6} ({clean_wall:?}); 5 % loss rms {:.6} max {:.6} ({lossy_wall:?}); dropped up/down {dropped:?}; repeats answered {}",
        clean.figures.pos_rms_m, clean.figures.pos_max_m, r.figures.pos_rms_m, r.figures.pos_max_m, s.counters.lockstep_repeats
    );
    assert!(r.landed && r.figures.stable);
    assert!(
        dropped.0 > 100 && dropped.1 > 100,
        "the link did lose datagrams: {dropped:?}"
    );
    assert!(
        s.counters.lockstep_repeats > 50,
        "resends were answered, not run twice"
    );
    // The same flight, bit for bit (and no timing asserted: that is the `lossy` benchmark's).
    assert_eq!(r.figures, clean.figures);
    assert!(r.samples == clean.samples, "the samples differ");
    assert!(
        r.resends > 0 && r.duplicates > 0,
        "{} {}",
        r.resends,
        r.duplicates
    );
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_repeated_lockstep_setpoint_is_answered_again_without_advancing_time() -> Result<()> {
    let v = spawn_vehicle(|c| c.lockstep = true).await?;
    let mut g = Gcs::connect(v.addr).await?;
    let mut rotors = rotor_controls(0.0);
    if let MavMessage::HIL_ACTUATOR_CONTROLS(c) = &mut rotors {
        c.time_usec = 10_000;
    }
    g.drain().await;
    // The state the vehicle had before our first step (stamped 0) may still be on its way on a
    // busy machine: an answer is stamped with the step it answers.
    let answer = |m: &MavMessage| match m {
        MavMessage::ODOMETRY(o) if o.time_usec >= 10_000 => Some(o.time_usec),
        _ => None,
    };
    let mut times = Vec::new();
    for _ in 0..3 {
        g.send(&rotors);
        times.push(g.wait_for(2 * S, answer).await?);
    }
    assert_eq!(times[0], 10_000, "the first step's answer");
    assert_eq!(times[0], times[1], "a repeat does not advance time");
    assert_eq!(times[1], times[2]);
    if let MavMessage::HIL_ACTUATOR_CONTROLS(c) = &mut rotors {
        c.time_usec = 20_000;
    }
    g.send(&rotors);
    let next = g
        .wait_for(2 * S, |m| match m {
            MavMessage::ODOMETRY(o) => Some(o.time_usec),
            _ => None,
        })
        .await?;
    assert_eq!(next, times[0] + 10_000, "a new stamp advances one period");
    let s = v.stop().await?;
    assert_eq!(s.counters.lockstep_repeats, 2);
    Ok(())
}

/// A pool of hostile datagrams of every class the issue lists: random bytes, valid-checksum
/// frames of random (non-commanding) ids with garbage payloads, truncated frames, a valid
/// command hidden after a bad checksum, MAVLink 1 frames, maximum-length frames.
fn junk_pool(n: usize) -> Vec<Vec<u8>> {
    let mut rng = plant::Rng::new(99, 0);
    let bytes = |len: usize, rng: &mut plant::Rng| -> Vec<u8> {
        (0..len).map(|_| rng.next_u64() as u8).collect()
    };
    // Telemetry and status ids: garbage in them commands nothing (setpoints and commands from a
    // stranger are the business of signing and of the setpoint checks, tested elsewhere).
    const IDS: [u32; 10] = [1, 24, 30, 32, 33, 74, 105, 147, 241, 253];
    let h = mavlink::MavHeader {
        system_id: 77,
        component_id: 1,
        sequence: 0,
    };
    let mut v1_heartbeat = Vec::new();
    mavlink::write_v1_msg(&mut v1_heartbeat, h, &gcs_heartbeat()).unwrap();
    let arm = {
        let mut f = Vec::new();
        let m = command_long(1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0; 7]);
        mavlink::write_v2_msg(&mut f, h, &m).unwrap();
        f
    };
    (0..n)
        .map(|i| match i % 6 {
            0 => {
                let len = 1 + (rng.next_u64() % 300) as usize;
                bytes(len, &mut rng)
            }
            1 => {
                let id = IDS[(rng.next_u64() % IDS.len() as u64) as usize];
                let len = 1 + (rng.next_u64() % 60) as usize;
                protocol::wire::encode_v2(h, id, &bytes(len, &mut rng))
            }
            2 => {
                let f = protocol::wire::encode_v2(h, 30, &bytes(28, &mut rng));
                let cut = 1 + (rng.next_u64() as usize % (f.len() - 1));
                f[..cut].to_vec()
            }
            3 => {
                let mut payload = bytes(4, &mut rng);
                payload.extend_from_slice(&arm);
                payload.resize(120, 0x33);
                let mut f = protocol::wire::encode_v2(h, 385, &payload);
                let k = f.len() - 1;
                f[k] ^= 0xff;
                f
            }
            4 => v1_heartbeat.clone(),
            _ => {
                let id = IDS[(rng.next_u64() % IDS.len() as u64) as usize];
                let mut f = protocol::wire::encode_v2(h, id, &bytes(255, &mut rng));
                f.truncate(f.len()); // 255-byte payload, valid checksum
                f
            }
        })
        .collect()
}

/// Sends `per_ms` datagrams from the pool to `to` every millisecond for `seconds`.
async fn flood(to: std::net::SocketAddr, per_ms: usize, seconds: u64) -> Result<u64> {
    let sock = tokio::net::UdpSocket::bind("127.0.0.1:0").await?;
    let pool = junk_pool(4096);
    let t0 = tokio::time::Instant::now();
    let mut sent = 0u64;
    let mut k = 0usize;
    for ms in 0..seconds * 1000 {
        for _ in 0..per_ms {
            if sock.try_send_to(&pool[k % pool.len()], to).is_ok() {
                sent += 1;
            }
            k += 1;
        }
        tokio::time::sleep_until(t0 + Duration::from_millis(ms + 1)).await;
    }
    Ok(sent)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_hovering_vehicle_shrugs_off_50_000_junk_datagrams_a_second_for_10_s() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    g.take_off_on_attitude().await?;
    let z0 = -g.local_position().await?.z;
    let flooding = tokio::spawn(flood(v.addr, 50, 10));
    // Hover on 50 Hz attitude setpoints (a small altitude loop), counting HEARTBEATs.
    let a = protocol::Airframe::table1();
    let hover = (a.weight() / a.max_thrust()) as f32;
    let (mut z, mut vz) = (z0, 0.0f32);
    let (mut lo, mut hi, mut beats) = (f32::MAX, f32::MIN, Vec::new());
    // 10 s of the vehicle's clock (the flood runs 10 s of ours), HEARTBEATs stamped on it: a
    // stalled test task reads late, and on this clock what it reads is not moved.
    let v0 = next_vehicle_time(&mut g).await?;
    let t0 = tokio::time::Instant::now();
    let mut next_setpoint = t0;
    while g.vehicle_time().unwrap_or(v0) < v0 + 10.0 {
        ensure!(t0.elapsed() < 60 * S, "the vehicle's clock stood still");
        if tokio::time::Instant::now() >= next_setpoint {
            let thrust = (hover + 0.08 * (z0 - z) - 0.06 * vz).clamp(0.0, 1.0);
            g.send(&attitude_target(0.0, 0.0, 0.0, thrust));
            next_setpoint += Duration::from_millis(20);
        }
        let wait = next_setpoint.saturating_duration_since(tokio::time::Instant::now());
        if let Ok(r) = g.next(wait.max(Duration::from_millis(1))).await {
            match r.message {
                MavMessage::HEARTBEAT(_) if r.header.component_id == 1 => {
                    beats.push(g.vehicle_time().unwrap_or(v0) - v0)
                }
                MavMessage::LOCAL_POSITION_NED(p) => {
                    (z, vz) = (-p.z, -p.vz);
                    lo = lo.min(z);
                    hi = hi.max(z);
                }
                _ => {}
            }
        }
    }
    let sent = flooding.await??;
    let hb = g.heartbeat().await?;
    let s = v.stop().await?;
    println!(
        "flood: {sent} datagrams in 10 s; vehicle read {} ({} rejected frames, {} bad datagrams); {} HEARTBEATs; altitude {lo:.3}..{hi:.3} m around {z0:.3}",
        s.link.datagrams_in, s.link.rejected_frames, s.link.bad_datagrams, beats.len()
    );
    assert!(sent >= 450_000, "{sent}");
    assert!(
        (9..=11).contains(&beats.len()),
        "HEARTBEAT 1 Hz ± 10 %: {beats:?}"
    );
    assert!(
        lo > z0 - 0.2 && hi < z0 + 0.2,
        "altitude {lo}..{hi} around {z0}"
    );
    assert!(
        hb.base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
        "still armed"
    );
    assert_eq!(
        s.counters.setpoints_rejected, 0,
        "no junk was taken for a setpoint"
    );
    Ok(())
}

fn rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .unwrap_or_default()
        .lines()
        .find(|l| l.starts_with("VmRSS:"))
        .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        .unwrap_or(0)
}

fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let fields: Vec<&str> = stat
        .rsplit(')')
        .next()
        .unwrap_or("")
        .split_whitespace()
        .collect();
    let ticks: f64 = fields.get(11).and_then(|u| u.parse().ok()).unwrap_or(0.0)
        + fields.get(12).and_then(|s| s.parse().ok()).unwrap_or(0.0);
    ticks / 100.0
}

/// What a spray of spoofed sources sent, and the sockets of every [`KEPT_EVERY`]th source, kept
/// open to see what the vehicle sends them.
struct Spray {
    sent: u32,
    frame_len: usize,
    kept: Vec<std::net::UdpSocket>,
}

/// One spoofed source in this many keeps its socket (the file limit is 20,000 here).
const KEPT_EVERY: u32 = 20;

/// `count` sources, each its own loopback address and port, each sending one HEARTBEAT to `to`,
/// spread over about `count / 4` ms.
fn spray_of_new_sources(to: std::net::SocketAddr, count: u32) -> tokio::task::JoinHandle<Spray> {
    tokio::spawn(async move {
        let frame = {
            let mut f = Vec::new();
            let h = mavlink::MavHeader {
                system_id: 200,
                component_id: 190,
                sequence: 0,
            };
            mavlink::write_v2_msg(&mut f, h, &gcs_heartbeat()).unwrap();
            f
        };
        let mut spray = Spray {
            sent: 0,
            frame_len: frame.len(),
            kept: Vec::new(),
        };
        for i in 0..count {
            let ip = std::net::Ipv4Addr::new(127, 0, 1 + (i / 40_000) as u8, 2);
            let Ok(s) = std::net::UdpSocket::bind((ip, 20_000 + (i % 40_000) as u16)) else {
                continue;
            };
            if s.send_to(&frame, to).is_ok() {
                spray.sent += 1;
                if i % KEPT_EVERY == 0 && s.set_nonblocking(true).is_ok() {
                    spray.kept.push(s);
                }
            }
            // Spread over about 5 s, so that a table that lets newcomers in by evicting the
            // longest silent would have the GCS out for almost all of it.
            if i % 4 == 0 {
                tokio::time::sleep(Duration::from_millis(1)).await;
            }
        }
        spray
    })
}

/// Everything the kept spoofed sources were sent: (datagrams, bytes, datagrams that are not one
/// HEARTBEAT of system 1).
fn what_the_spoofed_got(kept: &[std::net::UdpSocket]) -> (usize, usize, usize) {
    let (mut datagrams, mut bytes, mut other) = (0, 0, 0);
    let mut buf = [0u8; 2048];
    for s in kept {
        while let Ok(n) = s.recv(&mut buf) {
            datagrams += 1;
            bytes += n;
            let items: Vec<_> = protocol::wire::scan_datagram(&buf[..n]).collect();
            let heartbeat = matches!(
                &items[..],
                [protocol::wire::Item::Frame(f)]
                    if f.header.system_id == 1 && matches!(f.decode(), Ok(MavMessage::HEARTBEAT(_)))
            );
            if !heartbeat || n > 40 {
                other += 1;
            }
        }
    }
    (datagrams, bytes, other)
}

/// `t`, the vehicle's times (s) of the HEARTBEATs `who` heard between `start` and `end`: at
/// least one a second, never a gap of 1.5 s.
fn assert_heard_every_second(who: &str, t: &[f64], start: f64, end: f64) {
    let window = end - start;
    // The gaps from the spray's start to the end, both included.
    let mut times = vec![start];
    times.extend(t.iter().copied());
    times.push(end);
    let gaps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    let worst = gaps.iter().cloned().fold(0.0, f64::max);
    // The rate from the first to the last: 1 Hz within 10 %, and no burst.
    let rate = match (t.first(), t.last()) {
        (Some(a), Some(b)) if t.len() > 1 => (t.len() - 1) as f64 / (b - a),
        _ => 0.0,
    };
    let shortest = gaps[1..gaps.len() - 1]
        .iter()
        .cloned()
        .fold(f64::INFINITY, f64::min);
    println!(
        "{who}: {} HEARTBEATs in {window:.1} s ({rate:.3} Hz), gaps {shortest:.2} to {worst:.2} s",
        t.len()
    );
    assert!((0.9..=1.1).contains(&rate), "{who}: {rate:.3} Hz");
    assert!(worst < 1.5, "{who} went {worst:.2} s without a HEARTBEAT");
    assert!(
        shortest > 0.5,
        "{who}: two HEARTBEATs {shortest:.2} s apart"
    );
}

/// The vehicle's time (s) of the next ODOMETRY the GCS hears.
async fn next_vehicle_time(g: &mut Gcs) -> Result<f64> {
    g.wait_for(2 * S, |m| {
        matches!(m, MavMessage::ODOMETRY(_)).then_some(())
    })
    .await?;
    g.vehicle_time().context("ODOMETRY")
}

/// What a receiver heard of the vehicle's HEARTBEATs: who, their times on the vehicle's clock
/// (s, the stamp of the ODOMETRY heard before each), and the newest such stamp (µs).
type Beats = (&'static str, Vec<f64>, Option<u64>);

/// Waits up to 20 ms for a frame on the GCS's link or the remote's, noting the vehicle's time
/// of each of its HEARTBEATs that either heard.
async fn note_heartbeats(
    g: &mut Gcs,
    remote: &mut protocol::link::Link,
    gcs_beats: &mut Beats,
    remote_beats: &mut Beats,
) {
    let vehicle_beat = |r: &protocol::link::Received| {
        matches!(r.message, MavMessage::HEARTBEAT(_)) && r.header.component_id == 1
    };
    tokio::select! {
        r = g.next(Duration::from_millis(20)) => if let Ok(r) = r {
            if vehicle_beat(&r) {
                if let Some(t) = g.vehicle_time() {
                    gcs_beats.1.push(t);
                }
            }
        },
        frames = remote.recv() => for r in frames {
            if let MavMessage::ODOMETRY(o) = &r.message {
                remote_beats.2 = Some(o.time_usec);
            }
            if vehicle_beat(&r) {
                if let Some(us) = remote_beats.2 {
                    remote_beats.1.push(us as f64 * 1e-6);
                }
            }
        },
    }
}

/// The spoofed sources were sent a greeting at most, of their own frame's size, and the vehicle
/// greeted no more than its bucket allows over `ran` seconds.
fn assert_the_spoofed_got_little(spray: &Spray, s: &vehicle_sim::Summary, ran: f64) {
    let (datagrams, bytes, other) = what_the_spoofed_got(&spray.kept);
    let sent_bytes = spray.kept.len() * spray.frame_len;
    println!(
        "{} kept spoofed sources sent {sent_bytes} B, were sent {datagrams} datagrams, {bytes} B; \
         the vehicle greeted {} newcomers in all",
        spray.kept.len(),
        s.link.greetings
    );
    assert_eq!(other, 0, "only greetings");
    assert!(
        bytes < sent_bytes,
        "{bytes} B out against {sent_bytes} B in"
    );
    assert!(datagrams <= spray.kept.len());
    // Greetings in all: the bucket (10) and 10 a second for the ~12 s the test ran, plus the GCS.
    assert!(
        (s.link.greetings as f64) <= 12.0 + 10.0 * ran,
        "{} greetings in {ran:.1} s",
        s.link.greetings
    );
}

/// Talks for 3 s, so that the GCS becomes an established peer, then drops what the GCS and the
/// remote heard meanwhile.
async fn become_established(g: &mut Gcs, remote: &mut protocol::link::Link) {
    let until = tokio::time::Instant::now() + 3 * S;
    while tokio::time::Instant::now() < until {
        g.send(&gcs_heartbeat());
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
    g.drain().await;
    while tokio::time::timeout(Duration::from_millis(5), remote.recv())
        .await
        .is_ok()
    {}
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn twenty_thousand_spoofed_peers_never_lock_out_an_established_ground_station() -> Result<()>
{
    let remote = protocol::link::Link::bind(protocol::link::LinkConfig::loopback(254, 190)).await?;
    let remote_addr = remote.local_addr();
    let v = spawn_vehicle(|c| c.remotes = vec![remote_addr]).await?;
    let mut g = Gcs::connect(v.addr).await?;
    let beats = |who: &'static str| -> Beats { (who, Vec::new(), None) };
    let (mut gcs_beats, mut remote_beats) = (beats("gcs"), beats("remote"));
    let talk = |g: &mut Gcs| g.send(&gcs_heartbeat());
    let mut remote = remote;
    become_established(&mut g, &mut remote).await;
    let rss0 = rss_kb();
    let vehicle_start = next_vehicle_time(&mut g).await?;
    let spray = spray_of_new_sources(v.addr, 20_000);
    // Meanwhile, and for 7 s after: the GCS keeps talking; both must keep hearing HEARTBEATs.
    let start = tokio::time::Instant::now();
    let mut spray_done = None;
    let mut spray = Some(spray);
    let mut last_talk = start;
    let mut cpu_mark = None;
    let mut cpu_idle = None;
    while start.elapsed() < 60 * S {
        if spray.as_ref().is_some_and(|h| h.is_finished()) {
            let done = spray.take().unwrap().await?;
            println!(
                "spray: {} sources, one HEARTBEAT each, in {:?}",
                done.sent,
                start.elapsed()
            );
            assert!(done.sent >= 19_000, "{}", done.sent);
            spray_done = Some((tokio::time::Instant::now(), done));
        }
        if let Some((done, _)) = &spray_done {
            if cpu_mark.is_none() && done.elapsed() >= 5 * S {
                cpu_mark = Some((tokio::time::Instant::now(), cpu_seconds()));
            }
            if let Some((t, c)) = cpu_mark {
                if t.elapsed() >= S && cpu_idle.is_none() {
                    cpu_idle = Some((cpu_seconds() - c) / t.elapsed().as_secs_f64());
                }
            }
            if done.elapsed() >= 7 * S {
                break;
            }
        }
        if last_talk.elapsed() >= Duration::from_millis(500) {
            talk(&mut g);
            last_talk = tokio::time::Instant::now();
        }
        note_heartbeats(&mut g, &mut remote, &mut gcs_beats, &mut remote_beats).await;
    }
    let rss1 = rss_kb();
    let s = v.stop().await?;
    let end = tokio::time::Instant::now();
    let (_, spray) = spray_done.expect("the spray finished within 60 s");
    let vehicle_end = g.vehicle_time().expect("ODOMETRY");
    for (who, t, _) in [&gcs_beats, &remote_beats] {
        assert_heard_every_second(who, t, vehicle_start, vehicle_end);
    }
    assert_the_spoofed_got_little(&spray, &s, (end - start).as_secs_f64());
    let idle = cpu_idle.expect("measured");
    println!(
        "memory {} -> {} kB; CPU {:.1} % of a core 5-6 s after the spray; {} peers refused",
        rss0,
        rss1,
        idle * 100.0,
        s.link.peers_refused
    );
    assert!(
        rss1.saturating_sub(rss0) < 30 * 1024,
        "memory grew {} kB",
        rss1 - rss0
    );
    assert!(idle < 0.3, "not back to idle: {:.1} %", idle * 100.0);
    Ok(())
}

const KEY: &str = "a3f1c2d4e5f60718293a4b5c6d7e8f90112233445566778899aabbccddeeff00";

/// The COMMAND_ACK of an arm or disarm command.
fn arm_ack(m: &MavMessage) -> Option<MavResult> {
    match m {
        MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
            Some(a.result)
        }
        _ => None,
    }
}

/// An unsigned ground station and one signing with another key: neither is answered, not even
/// with a HEARTBEAT.
async fn assert_strangers_unanswered(addr: std::net::SocketAddr) -> Result<()> {
    use protocol::signing::{Signing, SigningKey};
    for other in [None, Some(SigningKey([9; 32]))] {
        let mut stranger = Gcs::connect(addr).await?;
        if let Some(k) = &other {
            stranger.link.set_signing(Signing::new(k, 0));
        }
        stranger.send(&command_long(
            1,
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ));
        let heard = stranger.wait_for(Duration::from_millis(800), |m| match m {
            MavMessage::COMMAND_ACK(_) | MavMessage::HEARTBEAT(_) => Some(()),
            _ => None,
        });
        assert!(
            heard.await.is_err(),
            "a stranger ({:?}) got an answer",
            other.is_some()
        );
    }
    Ok(())
}

/// A signed ARM on a new stream (link 7) stamped two minutes ago: stale, not answered.
async fn assert_a_stale_arm_is_not_answered(g: &mut Gcs, key: &protocol::signing::SigningKey) {
    let mut stale = protocol::signing::Signing::new(key, 7);
    let two_minutes_ago = protocol::signing::wall_timestamp() - 2 * 60 * 100_000;
    let header = g.link.next_header();
    let arm = command_long(
        1,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    g.send_raw(&stale.encode_at(header, &arm, two_minutes_ago));
    let answered = g.wait_for(700 * Duration::from_millis(1), arm_ack).await;
    assert!(
        answered.is_err(),
        "a stale command is not answered: {answered:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn signing_flies_signed_peers_and_rejects_the_unsigned_the_forged_and_replays() -> Result<()>
{
    use protocol::signing::{Signing, SigningKey};
    let key = SigningKey::from_hex(KEY)?;
    let k = key.clone();
    let v = spawn_vehicle(move |c| {
        c.lockstep = true;
        c.signing_key = Some(k);
    })
    .await?;
    // The offboard, signed, flies a short lockstep flight.
    let mut c = lockstep(v.addr);
    c.duration = Some(5.0);
    c.signing_key = Some(key.clone());
    let r = fly_within(c, 120 * S).await??;
    assert!(r.landed && r.figures.stable);
    assert_eq!(
        r.signing_rejected,
        Some(protocol::signing::SigningStats::default()),
        "the offboard rejected none of the vehicle's frames"
    );

    // A signed ground station hears the vehicle; its ARM is obeyed once, and a replay of the
    // same signed bytes after a DISARM is not.
    let heard_since = tokio::time::Instant::now();
    let mut g = Gcs::connect(v.addr).await?;
    g.link.set_signing(Signing::new(&key, 3));
    g.send(&gcs_heartbeat());
    g.heartbeat().await?;
    let arm = g.link.encode(&command_long(
        1,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ));
    g.send_raw(&arm);
    let ack = g.wait_for(2 * S, arm_ack).await?;
    assert_eq!(ack, MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(
        g.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.0; 7])
            .await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    g.drain().await;
    g.send_raw(&arm); // the replay
    let replayed = g.wait_for(700 * Duration::from_millis(1), arm_ack).await;
    assert!(
        replayed.is_err(),
        "a replayed command is not answered: {replayed:?}"
    );
    assert_a_stale_arm_is_not_answered(&mut g, &key).await;
    assert!(!g
        .heartbeat()
        .await?
        .base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));

    // An unsigned ground station and one with another key are not answered at all.
    assert_strangers_unanswered(v.addr).await?;
    // The signed GCS is told, at most once a second.
    let texts = {
        let t0 = tokio::time::Instant::now();
        while t0.elapsed() < 2 * S {
            let _ = g.next(Duration::from_millis(50)).await;
        }
        g.texts
            .iter()
            .filter(|t| t.starts_with("Signing: rejected"))
            .count()
    };
    // Rejections went on for the whole time: reported, at most once a second.
    let seconds = heard_since.elapsed().as_secs_f64();
    assert!(
        texts >= 2 && texts as f64 <= seconds + 1.0,
        "{texts} reports in {seconds:.1} s: {:?}",
        g.texts
    );
    assert!(!g
        .heartbeat()
        .await?
        .base_mode
        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
    let s = v.stop().await?;
    println!("signing: {:?}", s.link);
    Ok(())
}
