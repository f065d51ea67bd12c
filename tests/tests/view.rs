//! The live view across its real sockets: what a vehicle is told (mission, fence, setpoint)
//! reaches the page's event stream in metres; browsers that stop reading neither slow the
//! physics nor the browser that keeps reading, and are let go; the server answers only its
//! own read-only routes.

use anyhow::{anyhow, Context, Result};
use mavlink::dialects::common::*;
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::time::Duration;
use tests::{built, mission_item, position_target, Gcs, S};
use tokio::io::{AsyncBufReadExt, AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio::time::{timeout, Instant};
use vehicle_sim::swarm::{Plan, Swarm};
use vehicle_sim::view::http::{Source, ViewServer};
use vehicle_sim::view::live::Feed;

/// One server-sent event: its name and its data as JSON.
struct Events {
    lines: tokio::io::Lines<tokio::io::BufReader<TcpStream>>,
}

impl Events {
    async fn open(view: SocketAddr) -> Result<Self> {
        let mut s = TcpStream::connect(view).await?;
        s.write_all(b"GET /events HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
            .await?;
        let mut lines = tokio::io::BufReader::new(s).lines();
        let status = timeout(S, lines.next_line()).await??.unwrap_or_default();
        anyhow::ensure!(status.contains("200"), "{status}");
        Ok(Self { lines })
    }

    async fn next(&mut self) -> Result<(String, serde_json::Value)> {
        let mut name = String::new();
        loop {
            let line = timeout(2 * S, self.lines.next_line())
                .await
                .context("no event within 2 s")??
                .ok_or_else(|| anyhow!("the stream ended"))?;
            if let Some(n) = line.strip_prefix("event: ") {
                name = n.to_string();
            } else if let Some(d) = line.strip_prefix("data: ") {
                return Ok((name, serde_json::from_str(d)?));
            }
        }
    }

    /// The first event of `name` for which `f` gives a value, within `wait`.
    async fn until<T>(
        &mut self,
        name: &str,
        wait: Duration,
        mut f: impl FnMut(&serde_json::Value) -> Option<T>,
    ) -> Result<T> {
        let deadline = Instant::now() + wait;
        while Instant::now() < deadline {
            let (n, data) = self.next().await?;
            if n == name {
                if let Some(t) = f(&data) {
                    return Ok(t);
                }
            }
        }
        Err(anyhow!("no such {name} event within {wait:?}"))
    }
}

async fn get(view: SocketAddr, request: &str) -> Result<String> {
    let mut s = TcpStream::connect(view).await?;
    s.write_all(request.as_bytes()).await?;
    let mut out = String::new();
    timeout(2 * S, s.read_to_string(&mut out)).await??;
    Ok(out)
}

fn near(v: &serde_json::Value, want: &[f64], tol: f64) -> bool {
    let got: Vec<f64> = v
        .as_array()
        .map(|a| a.iter().filter_map(|x| x.as_f64()).collect())
        .unwrap_or_default();
    got.len() == want.len() && got.iter().zip(want).all(|(g, w)| (g - w).abs() < tol)
}

/// A running swarm of `count` with its view: the view's address, the vehicles', and how to
/// stop it.
struct Live {
    view: SocketAddr,
    vehicles: Vec<SocketAddr>,
    stop: tokio::sync::oneshot::Sender<()>,
    swarm: tokio::task::JoinHandle<Result<Vec<vehicle_sim::Summary>, vehicle_sim::Error>>,
}

async fn live(count: u16) -> Result<Live> {
    tests::init_tracing();
    let mut first = vehicle_sim::Config::for_instance(0);
    first.bind = "127.0.0.1:0".parse()?;
    first.remotes.clear();
    let plan = Plan {
        first,
        count,
        remote_base: None,
        shared_remotes: Vec::new(),
        spacing: 2.0,
    };
    let mut swarm = Swarm::bind(plan.configs()?).await?;
    let addrs = swarm.local_addrs();
    let feed = Feed::new(swarm.attach_view());
    let server = ViewServer::bind("127.0.0.1:0".parse()?, Source::Live(feed)).await?;
    let view: SocketAddr = server.url()["http://".len()..]
        .trim_end_matches('/')
        .parse()?;
    tokio::spawn(server.run(std::future::pending::<()>()));
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let swarm = tokio::spawn(swarm.run(async move {
        let _ = stopped.await;
    }));
    Ok(Live {
        view,
        vehicles: addrs,
        stop,
        swarm,
    })
}

/// A mission of two items and a fence of one circle, uploaded.
async fn upload_lists(g: &mut Gcs) -> Result<()> {
    use MavCmd::*;
    let mission = [
        mission_item(0, MAV_CMD_NAV_TAKEOFF, [0.0; 4], 0.0, 0.0, 3.0),
        mission_item(1, MAV_CMD_NAV_WAYPOINT, [0.0; 4], 10.0, 5.0, 3.0),
    ];
    assert_eq!(
        g.upload_mission(&mission).await?,
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    let fence = MavMissionType::MAV_MISSION_TYPE_FENCE;
    g.send(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: 1,
        target_system: 1,
        target_component: 1,
        mission_type: fence,
        opaque_id: 0,
    }));
    let mut circle = mission_item(
        0,
        MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
        [50.0, 0.0, 0.0, 0.0],
        1.0,
        1.0,
        0.0,
    );
    circle.mission_type = fence;
    g.send(&MavMessage::MISSION_ITEM_INT(circle));
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn what_the_vehicle_is_told_reaches_the_page_in_metres() -> Result<()> {
    let Live {
        view,
        vehicles,
        stop,
        swarm,
    } = live(2).await?;
    let mut events = Events::open(view).await?;
    let mut g = Gcs::connect(vehicles[0]).await?;
    upload_lists(&mut g).await?;
    // The lists, placed east, north, up from home (the take-off item has its position too:
    // home itself).
    let p = events
        .until("plan", 3 * S, |p| {
            let done = p["id"] == 1 && p["fence"].as_array().is_some_and(|f| f.len() == 1);
            done.then(|| p.clone())
        })
        .await?;
    assert!(near(&p["mission"][1], &[5.0, 10.0, 3.0], 0.05), "{p}");
    assert_eq!(p["fence"][0]["shape"], "circle");
    assert_eq!(p["fence"][0]["inclusion"], true);
    assert_eq!(p["fence"][0]["radius"], 50.0);
    assert!(near(&p["fence"][0]["center"], &[1.0, 1.0], 0.05), "{p}");

    // A setpoint in force is shown in ENU; the second vehicle's home is 2 m east of the first.
    g.send(&position_target(1.0, 2.0, -3.0));
    let f = events
        .until("frame", 2 * S, |f| {
            let v = f["vehicles"].as_array()?;
            (v.len() == 2 && v[0]["setpoint"]["kind"] == "position").then(|| f.clone())
        })
        .await?;
    let v = &f["vehicles"];
    assert!(
        near(&v[0]["setpoint"]["pos"], &[2.0, 1.0, 3.0], 1e-6),
        "{f}"
    );
    assert!(near(&v[1]["home"], &[2.0, 0.0], 1e-6), "{f}");
    assert_eq!(v[1]["setpoint"], serde_json::Value::Null);
    assert_eq!(v[0]["mode"], "LOITER");

    // Only the read-only routes, only for this machine's names.
    let post = get(view, "POST /events HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").await?;
    assert!(post.starts_with("HTTP/1.1 405"), "{post}");
    let rebound = get(view, "GET /info HTTP/1.1\r\nHost: attacker.example\r\n\r\n").await?;
    assert!(rebound.starts_with("HTTP/1.1 403"), "{rebound}");
    let other = get(
        view,
        "GET /../../etc/passwd HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n",
    )
    .await?;
    assert!(other.starts_with("HTTP/1.1 404"), "{other}");
    let info = get(view, "GET /info HTTP/1.1\r\nHost: localhost\r\n\r\n").await?;
    assert!(info.ends_with(r#"{"mode":"live","vehicles":2}"#), "{info}");
    let _ = stop.send(());
    timeout(5 * S, swarm).await???;
    Ok(())
}

/// A browser that asks for the stream and never reads (its receive buffer as small as the
/// kernel allows).
async fn stalled(view: SocketAddr) -> Result<TcpStream> {
    let s = tokio::net::TcpSocket::new_v4()?;
    s.set_recv_buffer_size(2048)?;
    let mut s = s.connect(view).await?;
    s.write_all(b"GET /events HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        .await?;
    Ok(s)
}

/// The vehicle's clock: (its `time_boot_ms` in s, when we received it).
async fn vehicle_clock(g: &mut Gcs) -> Result<(f64, Instant)> {
    let m = g
        .wait_for(2 * S, |m| match m {
            MavMessage::ATTITUDE(a) => Some(a.time_boot_ms),
            _ => None,
        })
        .await?;
    Ok((m as f64 * 1e-3, Instant::now()))
}

/// `vehicle-sim --count 10 --view` as a user runs it: the process, its view's address and
/// vehicle 0's.
fn spawn_with_view() -> Result<(std::process::Child, SocketAddr, SocketAddr)> {
    let mut child = Command::new(built("vehicle-sim"))
        .args([
            "--count",
            "10",
            "--bind",
            "127.0.0.1:0",
            "--no-default-remotes",
        ])
        .args(["--data-dir", "none", "--view", "127.0.0.1:0"])
        // Each vehicle's own start line (vehicle 0's address is read from it).
        .arg("-v")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()?;
    let mut out = BufReader::new(child.stdout.take().context("stdout")?);
    let mut line = String::new();
    out.read_line(&mut line)?;
    let view: SocketAddr = line
        .trim()
        .strip_prefix("view: http://")
        .and_then(|s| s.strip_suffix('/'))
        .ok_or_else(|| anyhow!("{line}"))?
        .parse()?;
    // Vehicle 0's address, from its log line; the rest of the log drained on a thread.
    let err = BufReader::new(child.stderr.take().context("stderr")?);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for l in err.lines().map_while(Result::ok) {
            if let Some(rest) = l.split("vehicle-sim system 1 on ").nth(1) {
                let _ = tx.send(rest.split_whitespace().next().unwrap_or("").to_string());
            }
        }
    });
    let vehicle: SocketAddr = rx.recv_timeout(Duration::from_secs(5))?.parse()?;
    Ok((child, view, vehicle))
}

/// The server let `stalled` go: what it holds drains, then the stream ends.
async fn assert_let_go(stalled: Vec<TcpStream>) {
    for mut s in stalled {
        let mut sink = vec![0u8; 1 << 16];
        let ended = timeout(5 * S, async {
            loop {
                match s.read(&mut sink).await {
                    Ok(0) | Err(_) => return,
                    Ok(_) => {}
                }
            }
        })
        .await;
        assert!(
            ended.is_ok(),
            "a stalled browser's stream was still open after 12 s"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn browsers_that_stop_reading_do_not_slow_the_physics_and_are_let_go() -> Result<()> {
    let (child, view, vehicle) = spawn_with_view()?;
    let _running = tests::KillOnDrop(child);
    let mut stalled_ones = Vec::new();
    for _ in 0..6 {
        stalled_ones.push(stalled(view).await?);
    }
    // One browser that keeps reading: its frames' arrival times.
    let frames = Arc::new(std::sync::Mutex::new(Vec::<Instant>::new()));
    let reader = {
        let frames = Arc::clone(&frames);
        let mut events = Events::open(view).await?;
        tokio::spawn(async move {
            while let Ok((name, _)) = events.next().await {
                if name == "frame" {
                    frames.lock().unwrap().push(Instant::now());
                }
            }
        })
    };
    let mut g = Gcs::connect(vehicle).await?;
    let (t0, w0) = vehicle_clock(&mut g).await?;
    tokio::time::sleep(Duration::from_secs(12)).await;
    g.drain().await;
    let (t1, w1) = vehicle_clock(&mut g).await?;
    let rate = (t1 - t0) / (w1 - w0).as_secs_f64();
    assert!(
        (rate - 1.0).abs() < 0.01,
        "simulated time ran at {rate:.4} of real time beside six stalled browsers"
    );
    let got: Vec<Instant> = frames.lock().unwrap().clone();
    let span = got.last().zip(got.first()).map(|(l, f)| *l - *f);
    let worst = got
        .windows(2)
        .map(|w| w[1] - w[0])
        .max()
        .unwrap_or_default();
    let hz = got.len() as f64 / span.unwrap_or_default().as_secs_f64().max(1e-9);
    assert!(hz > 20.0, "the reading browser got {hz:.1} frames a second");
    assert!(worst < Duration::from_millis(500), "a gap of {worst:?}");
    // Each write waits WRITE_TIMEOUT at most.
    assert_let_go(stalled_ones).await;
    reader.abort();
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_vehicle_px4_flies_shows_its_truth_on_the_page() -> Result<()> {
    // `vehicle-sim --flight-stack px4 --view`: PX4's telemetry goes to PX4's ports, so the page
    // shows the simulator's truth. A client in PX4's place: the hello, then armed full-throttle
    // motor commands in lockstep, each answering the newest HIL_SENSOR.
    use mavlink::{MavHeader, MavlinkVersion};
    use vehicle_sim::hil::{Hil, HilConfig};
    tests::init_tracing();
    let mut settings = vehicle_sim::params::Settings::default();
    settings.simulation.speed = 1000.0; // as fast as the client answers
    let mut c = HilConfig::for_instance(0, 0, settings, vehicle_sim::Home::default());
    c.listen = "127.0.0.1:0".parse()?;
    let mut hil = Hil::bind(vec![c]).await?;
    let sim = hil.local_addrs()[0];
    let server = ViewServer::bind(
        "127.0.0.1:0".parse()?,
        Source::Live(Feed::new(hil.attach_view())),
    )
    .await?;
    let view: SocketAddr = server.url()["http://".len()..]
        .trim_end_matches('/')
        .parse()?;
    tokio::spawn(server.run(std::future::pending::<()>()));
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let run = tokio::spawn(hil.run(async move {
        let _ = stopped.await;
    }));

    let px4 = std::net::TcpStream::connect(sim)?;
    px4.set_read_timeout(Some(2 * S))?;
    let (mut rd, mut wr) = (px4.try_clone()?, px4);
    let header = MavHeader {
        system_id: 1,
        component_id: 1,
        sequence: 0,
    };
    let send = move |wr: &mut std::net::TcpStream, m: &MavMessage| {
        mavlink::write_versioned_msg(wr, MavlinkVersion::V2, header, m).map(|_| ())
    };
    let answer = |t: u64| {
        MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
            time_usec: t,
            controls: [1.0; 16],
            mode: MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
            flags: HilActuatorControlsFlags::HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP,
        })
    };
    let exchange = tokio::task::spawn_blocking(move || -> Result<u64> {
        use protocol::wire::{scan_datagram, Item, StreamDecoder};
        use std::io::Read;
        let (mut decoder, mut buf, mut steps) = (StreamDecoder::default(), [0u8; 4096], 0);
        while steps < 1000 {
            let n = rd.read(&mut buf)?;
            anyhow::ensure!(n > 0, "the simulator closed the connection");
            decoder.push(&buf[..n]);
            while let Some(bytes) = decoder.next_frame() {
                let Some(Item::Frame(f)) = scan_datagram(&bytes).next() else {
                    continue;
                };
                if let Ok(MavMessage::HIL_SENSOR(s)) = f.decode() {
                    send(&mut wr, &answer(s.time_usec))?;
                    steps += 1;
                }
            }
        }
        Ok(steps)
    });
    assert_eq!(timeout(30 * S, exchange).await???, 1000);
    // 4 s of full throttle from the ground: armed, and well up.
    let mut events = Events::open(view).await?;
    let f = events
        .until("frame", 3 * S, |f| {
            let v = &f["vehicles"][0];
            (v["armed"] == true && v["pos"][2].as_f64()? > 5.0).then(|| v.clone())
        })
        .await?;
    assert!(f["pos"][0].as_f64().unwrap().abs() < 0.1, "{f}");
    let _ = stop.send(());
    let summaries = timeout(5 * S, run).await???;
    assert_eq!(summaries[0].refused, 0);
    Ok(())
}
