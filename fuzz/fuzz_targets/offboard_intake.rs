//! The offboard's telemetry intake: bytes as a UDP datagram (our scanner) and as a byte stream
//! in two pieces (serial/TCP), every frame decoded, ODOMETRY turned into the state the
//! controller reads.
//!
//! Invariants: the scanner accounts for every byte and returns only frames whose checksum
//! holds; the stream decoder never returns a frame the datagram scanner would reject; a state
//! accepted from ODOMETRY is finite with a unit quaternion.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mavlink::dialects::common::MavMessage;
use protocol::wire::{scan_datagram, Item, StreamDecoder};

fuzz_target!(|data: &[u8]| {
    let mut covered = 0usize;
    for item in scan_datagram(data) {
        match item {
            Item::Frame(f) => {
                covered += f.bytes.len();
                if let Ok(MavMessage::ODOMETRY(o)) = f.decode() {
                    if let Ok(s) = protocol::state::from_odometry(&o) {
                        assert!(s.is_finite(), "{s:?}");
                        assert!((s.attitude.norm() - 1.0).abs() < 1e-9);
                    }
                }
                let _ = protocol::wire::command_of(&f);
            }
            Item::Rejected { len } | Item::Garbage { len } => covered += len,
            Item::Incomplete => unreachable!("datagrams hold whole frames"),
        }
    }
    assert_eq!(covered, data.len(), "every byte is a frame, a rejected frame or garbage");
    let cut = data.first().map_or(0, |b| *b as usize % (data.len() + 1));
    let mut s = StreamDecoder::default();
    s.push(&data[..cut]);
    let mut frames = Vec::new();
    while let Some(f) = s.next_frame() {
        frames.push(f);
    }
    s.push(&data[cut..]);
    while let Some(f) = s.next_frame() {
        frames.push(f);
    }
    for f in &frames {
        assert!(
            matches!(scan_datagram(f).next(), Some(Item::Frame(g)) if g.bytes.len() == f.len()),
            "the stream gave a frame that does not check"
        );
    }
});
