//! The socket-free peer table driven by arbitrary traffic: each 4 bytes are one datagram (which
//! of 64 sources, how long after the last one, its system id).
//!
//! Invariants, after every datagram: the table never holds more than its capacity nor the same
//! address twice; a remote once in the table is never pushed out; a peer established at the
//! moment a newcomer arrives is never pushed out by it; `Refused` only when every place is
//! established or a remote.
#![no_main]

use libfuzzer_sys::fuzz_target;
use protocol::link::{Noted, PeerTable};
use std::net::SocketAddr;
use std::time::{Duration, Instant};

fuzz_target!(|data: &[u8]| {
    let Some((&cap, ops)) = data.split_first() else {
        return;
    };
    let capacity = 1 + cap as usize % 8;
    let addr = |k: u8| SocketAddr::from(([127, 0, 0, 1], 20_000 + u16::from(k % 64)));
    let remotes = [addr(0), addr(1)];
    let mut table = PeerTable::new(capacity);
    let mut now = Instant::now();
    for op in ops.chunks_exact(4) {
        now += Duration::from_millis(u64::from(u16::from_le_bytes([op[1], op[2]])) * 4);
        let from = addr(op[0]);
        let before: Vec<_> = table.as_slice().to_vec();
        let noted = table.note(from, op[3], now, &remotes);
        let after = table.as_slice();
        assert!(after.len() <= capacity, "{} > {capacity}", after.len());
        for (i, p) in after.iter().enumerate() {
            assert!(after[..i].iter().all(|q| q.addr != p.addr), "{} twice", p.addr);
        }
        assert!(after.iter().any(|p| p.addr == from) || noted == Noted::Refused);
        for p in &before {
            let kept = after.iter().any(|q| q.addr == p.addr);
            if remotes.contains(&p.addr) || p.is_established(now) {
                assert!(kept, "{} pushed out ({noted:?})", p.addr);
            }
        }
        if noted == Noted::Refused {
            assert_eq!(before.len(), capacity);
            assert!(before
                .iter()
                .all(|p| remotes.contains(&p.addr) || p.is_established(now)));
        }
    }
});
