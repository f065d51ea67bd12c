//! Flight logs over the link: a ULog file for each arm-to-disarm in the data
//! folder's `log/`, listed by LOG_REQUEST_LIST, downloaded by LOG_REQUEST_DATA through a lossy
//! link (each gap asked for again, as MAVSDK does) byte for byte, and erased by LOG_ERASE; two stations downloading at once each get the
//! file.

use anyhow::{bail, Context, Result};
use mavlink::dialects::common::*;
use protocol::mode::FlightMode;
use std::path::{Path, PathBuf};
use tests::impair::{proxy, Impairment};
use tests::*;

fn list() -> MavMessage {
    MavMessage::LOG_REQUEST_LIST(LOG_REQUEST_LIST_DATA {
        start: 0,
        end: 0xFFFF,
        target_system: 1,
        target_component: 1,
    })
}

fn data(id: u16, ofs: u32, count: u32) -> MavMessage {
    MavMessage::LOG_REQUEST_DATA(LOG_REQUEST_DATA_DATA {
        ofs,
        count,
        id,
        target_system: 1,
        target_component: 1,
    })
}

async fn entries(g: &mut Gcs) -> Result<Vec<LOG_ENTRY_DATA>> {
    g.send(&list());
    let first = g
        .wait_for(2 * S, |m| match m {
            MavMessage::LOG_ENTRY(e) => Some(e.clone()),
            _ => None,
        })
        .await?;
    let mut all = vec![first];
    while all.len() < usize::from(all[0].num_logs) {
        let e = g
            .wait_for(2 * S, |m| match m {
                MavMessage::LOG_ENTRY(e) => Some(e.clone()),
                _ => None,
            })
            .await?;
        all.push(e);
    }
    Ok(all)
}

/// A vehicle at 4x real time logging from arming to disarming (PX4 SITL's default, 1, also
/// logs from start) into a new data folder `name` of the temporary directory.
async fn logging_vehicle(name: &str) -> Result<(TestVehicle, PathBuf)> {
    let dir = std::env::temp_dir().join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.clone();
    let v = spawn_vehicle(move |c| {
        c.data_dir = Some(d);
        c.settings.simulation.speed = 4.0;
        c.settings.log_mode = 0.0;
    })
    .await?;
    Ok((v, dir))
}

/// Every `.ulg` under `dir`.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for day in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        for f in std::fs::read_dir(day.path())
            .into_iter()
            .flatten()
            .flatten()
        {
            out.push(f.path());
        }
    }
    out.sort();
    out
}

/// Downloads log `id` of `size` bytes, asking again for what is missing until it is whole.
async fn download(g: &mut Gcs, id: u16, size: u32) -> Result<(Vec<u8>, usize)> {
    let mut got: Vec<Option<u8>> = vec![None; size as usize];
    let mut requests = 0;
    while let Some(start) = got.iter().position(Option::is_none) {
        let len = got[start..].iter().take_while(|b| b.is_none()).count();
        requests += 1;
        if requests > 200 {
            bail!("still missing bytes after 200 requests");
        }
        g.send(&data(id, start as u32, len as u32));
        // Take what comes until the link goes quiet, then ask for the next gap.
        receive(g, id, &mut got, start + len).await;
    }
    Ok((got.into_iter().map(Option::unwrap).collect(), requests))
}

/// LOG_DATA of log `id` into `got` until the link is quiet for half a second or a piece
/// reaches `end` (bytes).
async fn receive(g: &mut Gcs, id: u16, got: &mut [Option<u8>], end: usize) {
    while let Ok(d) = g
        .wait_for(S / 2, |m| match m {
            MavMessage::LOG_DATA(d) => Some(d.clone()),
            _ => None,
        })
        .await
    {
        assert_eq!(d.id, id);
        for k in 0..usize::from(d.count) {
            got[d.ofs as usize + k] = Some(d.data[k]);
        }
        if d.ofs as usize + usize::from(d.count) >= end {
            break;
        }
    }
}

/// The ULog's messages: (type, payload) after the 16-byte header.
fn ulog_messages(b: &[u8]) -> Vec<(u8, &[u8])> {
    assert_eq!(&b[..7], b"ULog\x01\x12\x35", "ULog magic");
    let mut out = Vec::new();
    let mut i = 16;
    while i + 3 <= b.len() {
        let n = usize::from(u16::from_le_bytes([b[i], b[i + 1]]));
        out.push((b[i + 2], &b[i + 3..i + 3 + n]));
        i += 3 + n;
    }
    assert_eq!(i, b.len(), "the file ends on a whole message");
    out
}

/// Arms, takes off past 2 m, lands and waits for the disarming.
async fn fly_up_and_down(g: &mut Gcs) -> Result<()> {
    g.arm().await?;
    assert_eq!(g.takeoff(f32::NAN).await?, MavResult::MAV_RESULT_ACCEPTED);
    g.wait_for(20 * S, |m| match m {
        MavMessage::LOCAL_POSITION_NED(p) if p.z < -2.0 => Some(()),
        _ => None,
    })
    .await?;
    assert_eq!(
        g.set_mode(FlightMode::Land).await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    g.wait_for(30 * S, |m| match m {
        MavMessage::HEARTBEAT(h)
            if !h
                .base_mode
                .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED) =>
        {
            Some(())
        }
        _ => None,
    })
    .await?;

    Ok(())
}

/// The file is a ULog with the topics PX4's tools plot, and samples of them.
fn check_ulog(got: &[u8]) {
    let m = ulog_messages(got);
    assert_eq!(m[0].0, b'B', "flag bits first");
    let names: Vec<&[u8]> = m
        .iter()
        .filter(|(k, _)| *k == b'A')
        .map(|(_, p)| &p[3..])
        .collect();
    for t in [
        &b"vehicle_local_position"[..],
        b"vehicle_attitude",
        b"vehicle_attitude_setpoint",
        b"actuator_outputs",
        b"battery_status",
        b"vehicle_status",
    ] {
        assert!(
            names.contains(&t),
            "{} subscribed",
            String::from_utf8_lossy(t)
        );
    }
    let samples = m.iter().filter(|(k, _)| *k == b'D').count();
    assert!(samples > 500, "{samples} samples in the flight");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_flight_is_logged_listed_downloaded_through_loss_and_erased() -> Result<()> {
    let (v, dir) = logging_vehicle("vs-ulog").await?;
    let mut g = Gcs::connect(v.addr).await?;
    let none = entries(&mut g).await?;
    assert_eq!((none.len(), none[0].num_logs), (1, 0), "no log yet");

    fly_up_and_down(&mut g).await?;

    // The log closes at the vehicle's next housekeeping (50 ms simulated, 12.5 ms here).
    tokio::time::sleep(S / 2).await;
    let on_disk = files(&dir.join("log"));
    assert_eq!(
        on_disk.len(),
        1,
        "one log for one arm-to-disarm: {on_disk:?}"
    );
    let want = std::fs::read(&on_disk[0])?;
    let listed = entries(&mut g).await?;
    assert_eq!(listed.len(), 1);
    assert_eq!(listed[0].size as usize, want.len());
    assert!(listed[0].time_utc > 1_700_000_000, "a UTC time");

    // An id past the listing gets nothing.
    g.send(&data(3, 0, 90));
    assert!(g
        .wait_for(S / 2, |m| matches!(m, MavMessage::LOG_DATA(_))
            .then_some(()))
        .await
        .is_err());

    // Through a link that loses a fifth of what the vehicle sends.
    let lossy = Impairment::lossy(0.2, std::time::Duration::ZERO);
    let p = proxy(v.addr, Impairment::NONE, lossy, 17).await?;
    let mut lg = Gcs::connect(p.addr).await?;
    let (got, requests) = download(&mut lg, 0, listed[0].size).await?;
    assert!(got == want, "the download is the file, byte for byte");
    assert!(requests > 1, "the loss made gaps to ask for again");

    check_ulog(&got);

    g.send(&MavMessage::LOG_ERASE(LOG_ERASE_DATA {
        target_system: 1,
        target_component: 1,
    }));
    let after = entries(&mut g).await?;
    assert_eq!(after[0].num_logs, 0, "erased");
    assert!(files(&dir.join("log")).is_empty());
    v.stop().await?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

/// What one request for the whole of log `id` brings, until the link goes quiet or its last
/// piece comes: the bytes received (`None` where a datagram was lost).
async fn one_request(g: &mut Gcs, id: u16, size: u32) -> Vec<Option<u8>> {
    let mut got = vec![None; size as usize];
    receive(g, id, &mut got, size as usize).await;
    got
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_stations_download_the_same_log_at_once_each_byte_for_byte() -> Result<()> {
    // PX4 keeps a log download for each MAVLink link: a second station asking for the log does
    // not take the first one's transfer.
    let (v, dir) = logging_vehicle("vs-ulog2").await?;
    let mut a = Gcs::connect(v.addr).await?;
    fly_up_and_down(&mut a).await?;
    tokio::time::sleep(S / 2).await;
    // The second station comes now (a socket left unread through the flight would be full).
    let mut b = Gcs::connect(v.addr).await?;
    let want = std::fs::read(&files(&dir.join("log"))[0])?;
    let size = entries(&mut a).await.context("the first lists")?[0].size;
    let listed = entries(&mut b).await.context("the second lists")?;
    assert_eq!(listed[0].size, size);
    assert_eq!(size as usize, want.len());
    // Several bursts long, so that one transfer taking the other's would show.
    let burst = 256 * 90;
    assert!(want.len() > 2 * burst, "a log of {} bytes", want.len());
    a.send(&data(0, 0, size));
    b.send(&data(0, 0, size));
    let (got_a, got_b) = tokio::join!(one_request(&mut a, 0, size), one_request(&mut b, 0, size));
    for (who, got) in [("first", &got_a), ("second", &got_b)] {
        // Each request's first burst goes out at once; what comes after it comes from the
        // station's own transfer going on. A transfer taken by the other station would leave
        // this one with its first burst alone, however few datagrams a busy machine loses.
        let furthest = got.iter().rposition(Option::is_some).map_or(0, |i| i + 1);
        assert!(
            furthest > burst,
            "the {who} station had nothing past its first burst ({furthest} of {} bytes)",
            want.len()
        );
    }
    // What was lost, asked for again: each has the file byte for byte.
    for g in [&mut a, &mut b] {
        let (got, _) = download(g, 0, size).await?;
        assert!(got == want, "the download is the file, byte for byte");
    }
    v.stop().await?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_vehicle_without_a_data_folder_lists_no_log() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    g.arm().await?;
    let e = entries(&mut g).await?;
    assert_eq!((e.len(), e[0].num_logs), (1, 0));
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_log_streamed_through_a_lossy_link_keeps_its_definitions_whole() -> Result<()> {
    let v = spawn_vehicle(|_| {}).await?;
    // A fifth of each direction lost: the reliable pieces (and their acks) are sent again.
    let lossy = Impairment::lossy(0.2, std::time::Duration::ZERO);
    let p = proxy(v.addr, lossy, lossy, 23).await?;
    let mut g = Gcs::connect(p.addr).await?;
    assert_eq!(
        command_over_loss(&mut g, MavCmd::MAV_CMD_LOGGING_START).await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    // (sequence, first message offset, bytes) of each reliable piece, acknowledged as MAVSDK does.
    let mut reliable = std::collections::BTreeMap::new();
    let mut samples = 0;
    let t0 = std::time::Instant::now();
    while t0.elapsed() < 4 * S {
        let Ok(r) = g.next(S / 2).await else { continue };
        match r.message {
            MavMessage::LOGGING_DATA_ACKED(a) => {
                assert_eq!((a.target_system, a.target_component), (255, 190));
                g.send(&MavMessage::LOGGING_ACK(LOGGING_ACK_DATA {
                    sequence: a.sequence,
                    target_system: 1,
                    target_component: 1,
                }));
                reliable.insert(a.sequence, a.data[..usize::from(a.length)].to_vec());
            }
            MavMessage::LOGGING_DATA(_) => samples += 1,
            _ => {}
        }
    }
    // The definitions: consecutive sequences from 0, nothing missing, a whole ULog prefix.
    let seqs: Vec<u16> = reliable.keys().copied().collect();
    assert_eq!(
        seqs,
        (0..seqs.len() as u16).collect::<Vec<_>>(),
        "no reliable piece lost"
    );
    let defs: Vec<u8> = reliable.into_values().flatten().collect();
    let m = ulog_messages(&defs);
    assert_eq!(m[0].0, b'B');
    assert!(m
        .iter()
        .any(|(k, p)| *k == b'A' && p.ends_with(b"vehicle_attitude")));
    assert!(samples > 20, "{samples} pieces of samples in 4 s");
    assert_eq!(
        command_over_loss(&mut g, MavCmd::MAV_CMD_LOGGING_STOP).await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    v.stop().await?;
    Ok(())
}

/// A command with all-zero parameters, sent again until an answer comes through the loss.
async fn command_over_loss(g: &mut Gcs, c: MavCmd) -> Result<MavResult> {
    for _ in 0..10 {
        if let Ok(r) = g.command(c, [0.0; 7]).await {
            return Ok(r);
        }
    }
    bail!("no answer to {c:?} in 10 tries")
}
