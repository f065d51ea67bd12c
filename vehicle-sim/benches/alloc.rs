//! Allocations in the vehicle's hot paths, counted by a counting global allocator (dhat):
//! - one lockstep period (a setpoint in over loopback UDP, ten physics steps, the streams due,
//!   the answer out), 1,000 periods after 1,000 of warm-up;
//! - real time: 2 s of 1 kHz physics with the default streams going to a listener, after 2 s of
//!   warm-up.
//!
//! Both sides of the socket are counted (the whole process). Expected: 0 after warm-up.

#[global_allocator]
static ALLOC: dhat::Alloc = dhat::Alloc;

use mavlink::dialects::common::*;
use mavlink::MessageData;
use std::time::Duration;
use vehicle_sim::{Config, Server};

fn blocks() -> u64 {
    dhat::HeapStats::get().total_blocks
}

fn setpoint(stamp_us: u64, seq: u8, frame: &mut Vec<u8>) {
    let rotors = protocol::setpoint::RotorSetpoint {
        normalized: [0.62; 4],
    };
    let data = protocol::setpoint::rotors_to_mavlink(&rotors, stamp_us, true).unwrap();
    let h = mavlink::MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: seq,
    };
    frame.clear();
    let _ = mavlink::write_v2_msg(frame, h, &MavMessage::HIL_ACTUATOR_CONTROLS(data));
}

async fn serve(
    lockstep: bool,
    listener: Option<std::net::SocketAddr>,
) -> (std::net::SocketAddr, tokio::sync::oneshot::Sender<()>) {
    let mut config = Config::for_instance(0);
    config.bind = "127.0.0.1:0".parse().unwrap();
    config.remotes = listener.into_iter().collect();
    config.lockstep = lockstep;
    let server = Server::bind(config).await.unwrap();
    let to = server.local_addr();
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    tokio::spawn(server.run(async move {
        let _ = stopped.await;
    }));
    (to, stop)
}

/// Allocations in `n` lockstep periods after `warm` periods.
async fn lockstep_periods(warm: u64, n: u64) -> u64 {
    let (to, stop) = serve(true, None).await;
    let sock = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let mut frame = Vec::with_capacity(300);
    let mut buf = [0u8; 4096];
    let mut before = 0;
    for k in 1..=warm + n {
        if k == warm + 1 {
            before = blocks();
        }
        setpoint(k * 10_000, k as u8, &mut frame);
        sock.send_to(&frame, to).await.unwrap();
        // The answer carries ODOMETRY (id 331), last in its datagram.
        loop {
            let (len, _) = tokio::time::timeout(Duration::from_secs(2), sock.recv_from(&mut buf))
                .await
                .expect("lockstep answer")
                .unwrap();
            if protocol::wire::scan_datagram(&buf[..len]).any(|i| {
                matches!(i, protocol::wire::Item::Frame(f) if f.message_id == ODOMETRY_DATA::ID)
            }) {
                break;
            }
        }
    }
    let after = blocks();
    let _ = stop.send(());
    after - before
}

/// Allocations in `seconds` of real time after `warm` s, with a listener reading everything;
/// also the datagrams the listener read in that time.
async fn real_time(warm: f64, seconds: f64) -> (u64, u64) {
    let listener = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let (_to, stop) = serve(false, Some(listener.local_addr().unwrap())).await;
    let mut buf = [0u8; 4096];
    read_for(&listener, &mut buf, warm).await;
    let before = blocks();
    let got = read_for(&listener, &mut buf, seconds).await;
    let after = blocks();
    let _ = stop.send(());
    (after - before, got)
}

/// Reads (and counts) datagrams on `listener` for `secs`.
async fn read_for(listener: &tokio::net::UdpSocket, buf: &mut [u8], secs: f64) -> u64 {
    let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(secs);
    let mut n = 0u64;
    while let Ok(Ok(_)) = tokio::time::timeout_at(deadline, listener.recv_from(buf)).await {
        n += 1;
    }
    n
}

fn main() {
    let _profiler = dhat::Profiler::builder().testing().build();
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let benching = std::env::args().any(|a| a == "--bench");
    let (warm, n) = if benching { (1000, 1000) } else { (50, 50) };
    let lockstep = rt.block_on(lockstep_periods(warm, n));
    println!(
        "alloc/lockstep_period: {lockstep} allocations in {n} periods after {warm} of warm-up"
    );
    let (secs_warm, secs) = if benching { (2.0, 2.0) } else { (0.3, 0.3) };
    let (real, datagrams) = rt.block_on(real_time(secs_warm, secs));
    println!(
        "alloc/realtime_tick: {real} allocations in {secs} s of 1 kHz physics ({datagrams} datagrams to the listener) after {secs_warm} s"
    );
}
