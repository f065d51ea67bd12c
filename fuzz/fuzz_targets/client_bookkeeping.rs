//! The offboard client's bookkeeping and the vehicle's peer table, both without a socket, driven
//! by arbitrary traffic: each chunk is one datagram (a length byte, which of 16 sources sent
//! it, how long after the last, then its bytes). Every frame in it goes through the client's
//! `Telemetry::absorb` (as from the vehicle, system 1 component 1) and its sender through the
//! `PeerTable` (note, greet, broadcast).
//!
//! Invariants, after every datagram: the client keeps at most `MAX_TEXTS` texts and `MAX_INBOX`
//! answers; a state it holds is finite with a unit quaternion; the HEARTBEAT it holds came from
//! system 1 component 1; the table holds at most its capacity, no address twice; a source is in
//! the broadcast set exactly when `in_broadcast` says so; a source is greeted at most once while
//! remembered, and greetings never outrun the bucket (10, then 10 a second).
#![no_main]

use libfuzzer_sys::fuzz_target;
use offboard::client::{Telemetry, MAX_INBOX, MAX_TEXTS};
use protocol::link::{PeerTable, Received, GREETINGS_PER_SECOND};
use protocol::wire::{scan_datagram, Item};
use std::collections::HashSet;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

fuzz_target!(|data: &[u8]| {
    let mut telemetry = Telemetry::default();
    let mut table = PeerTable::new(8);
    let remotes = [SocketAddr::from(([127, 0, 0, 1], 14540))];
    let start = Instant::now();
    let mut now = start;
    let mut greeted = HashSet::new();
    let mut greetings = 0u64;
    let mut vehicle_heartbeat = None;
    let mut rest = data;
    while let [len, who, gap, tail @ ..] = rest {
        let n = (*len as usize).min(tail.len());
        let (datagram, next) = tail.split_at(n);
        rest = next;
        now += Duration::from_millis(u64::from(*gap) * 8);
        let from = SocketAddr::from(([127, 0, 0, 1], 20_000 + u16::from(who % 16)));
        let mut valid = false;
        for item in scan_datagram(datagram) {
            let Item::Frame(f) = item else { continue };
            let Ok(message) = f.decode() else { continue };
            valid = true;
            if let mavlink::dialects::common::MavMessage::HEARTBEAT(h) = &message {
                if (f.header.system_id, f.header.component_id) == (1, 1) {
                    vehicle_heartbeat = Some(h.clone());
                }
            }
            let r = Received {
                header: f.header,
                version: f.version,
                message,
                from,
            };
            telemetry.absorb((1, 1), r);
        }
        assert_eq!(telemetry.heartbeat, vehicle_heartbeat, "only the autopilot's HEARTBEAT");
        assert!(telemetry.texts.len() <= MAX_TEXTS);
        assert!(telemetry.inbox.len() <= MAX_INBOX);
        if let Some(s) = &telemetry.state {
            assert!(s.is_finite(), "{s:?}");
            assert!((s.attitude.norm() - 1.0).abs() < 1e-9);
        }
        if !valid {
            continue;
        }
        let before: HashSet<SocketAddr> = table.as_slice().iter().map(|p| p.addr).collect();
        table.note(from, 200, now, &remotes);
        if !before.contains(&from) {
            greeted.remove(&from); // a newcomer again (it was pushed out): may be greeted again
        }
        if table.greet(from, now) {
            assert!(greeted.insert(from), "{from} greeted twice while remembered");
            greetings += 1;
        }
        let elapsed = now.duration_since(start).as_secs_f64();
        let bucket = f64::from(GREETINGS_PER_SECOND);
        assert!(greetings as f64 <= bucket + bucket * elapsed + 1e-9, "{greetings} in {elapsed} s");
        let peers = table.as_slice();
        assert!(peers.len() <= 8);
        let addrs: HashSet<_> = peers.iter().map(|p| p.addr).collect();
        assert_eq!(addrs.len(), peers.len(), "an address twice");
        let broadcast: Vec<_> = table.broadcast(&remotes, now).collect();
        for p in peers {
            assert_eq!(broadcast.contains(&p.addr), table.in_broadcast(p.addr, now, &remotes));
        }
    }
});
