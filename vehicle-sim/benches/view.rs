//! The live view's costs, piece by piece (criterion medians, steady on a busy machine):
//! - `view/publish_one_vehicle`: one vehicle's frame built from its messages (HEARTBEAT,
//!   LOCAL_POSITION_NED, ATTITUDE; battery and GPS once a second) and written to its slot;
//! - `view/sample_100_vehicles`: the 25 Hz sample of a board of 100: every slot read, one
//!   `frame` event serialised and handed to a subscribed browser.
//!
//! The view's share of a core for 100 vehicles watched by one browser is then
//! 100 x 25 Hz x publish + 25 Hz x sample (a vehicle publishes at each wake-up, 25 Hz in real
//! time with the default 40 ms tick). `cargo bench -p vehicle-sim --bench realtime -- view`
//! measures the same from outside, on the real binary.

use criterion::{criterion_group, criterion_main, Criterion};
use mavlink::dialects::common::*;
use std::sync::Arc;
use vehicle_sim::home::Home;
use vehicle_sim::view::live::Feed;
use vehicle_sim::view::Board;

fn publish(c: &mut Criterion) {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let mut config = vehicle_sim::Config::for_instance(0);
    config.bind = "127.0.0.1:0".parse().unwrap();
    config.remotes.clear();
    let mut server = rt.block_on(vehicle_sim::Server::bind(config)).unwrap();
    let board = Board::new(&[(1, Home::default())]);
    let feed = Feed::new(Arc::clone(&board));
    let _watching = feed.subscribe();
    server.attach_view(board.publisher(0, 1, Home::default()));
    c.bench_function("view/publish_one_vehicle", |b| {
        b.iter(|| server.publish_view_now())
    });
}

fn sample(c: &mut Criterion) {
    let homes: Vec<(u8, Home)> = (1..=100u8).map(|id| (id, Home::default())).collect();
    let board = Board::new(&homes);
    let now = std::time::Instant::now();
    for (i, &(id, home)) in homes.iter().enumerate() {
        let mut p = board.publisher(i, id, home);
        let m = [
            MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: 12_345,
                x: 1.234_567,
                y: -7.654_321,
                z: -2.5,
                vx: 0.3,
                vy: -0.1,
                vz: 0.05,
            }),
            MavMessage::ATTITUDE(ATTITUDE_DATA {
                roll: 0.01,
                pitch: -0.02,
                yaw: 1.57,
                ..Default::default()
            }),
        ];
        p.publish(12.345, now, &m, None);
    }
    let feed = Feed::new(board);
    let mut browser = feed.subscribe();
    let (mut seen, mut frames) = (Vec::new(), Vec::new());
    c.bench_function("view/sample_100_vehicles", |b| {
        b.iter(|| {
            feed.sample(&mut seen, &mut frames);
            browser.drain()
        })
    });
}

criterion_group!(benches, publish, sample);
criterion_main!(benches);
