//! The peer table, without sockets or a clock (the caller passes `now`): who has sent us a valid
//! frame, and who may be pushed out when the table is full.
//!
//! The policy, which is what keeps a spray of spoofed sources from cutting a vehicle off its
//! ground station:
//! - the table holds at most `capacity` peers (at least one);
//! - a peer is *established* once it has been heard for [`ESTABLISHED_AFTER`] with three frames
//!   or more, and stays so while it is heard within [`LIVELY_WITHIN`];
//! - a newcomer to a full table takes the place of the longest-silent peer that is neither
//!   established nor a configured remote; if there is none, it is refused (its frames are still
//!   delivered, it is just not remembered);
//! - so newcomers churn only among themselves, and established peers and remotes stay.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

/// A peer heard for this long (with three frames or more) is established, s.
pub const ESTABLISHED_AFTER: Duration = Duration::from_secs(2);
/// An established peer silent for longer than this may be replaced, s.
pub const LIVELY_WITHIN: Duration = Duration::from_secs(10);

/// A peer that sent us a valid frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Peer {
    /// Its address.
    pub addr: SocketAddr,
    /// When it was first heard.
    pub first_heard: Instant,
    /// When it was last heard.
    pub last_heard: Instant,
    /// Datagrams with a valid frame heard from it.
    pub frames: u64,
    /// The system id of its last frame.
    pub system_id: u8,
}

impl Peer {
    /// Heard for [`ESTABLISHED_AFTER`] with three frames or more, and recently.
    pub fn is_established(&self, now: Instant) -> bool {
        self.frames >= 3
            && self.last_heard.duration_since(self.first_heard) >= ESTABLISHED_AFTER
            && now.saturating_duration_since(self.last_heard) <= LIVELY_WITHIN
    }
}

/// What [`PeerTable::note`] did with a datagram's sender.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Noted {
    /// A peer already in the table, heard again.
    Known,
    /// A new peer, now in the table (`replaced`: it took a non-established peer's place).
    Added {
        /// The address it pushed out, if the table was full.
        replaced: Option<SocketAddr>,
    },
    /// A new peer the full table had no room for (every place is established or a remote).
    Refused,
}

/// A bounded table of peers; see the module documentation for its policy.
#[derive(Debug, Clone)]
pub struct PeerTable {
    peers: Vec<Peer>,
    capacity: usize,
}

impl PeerTable {
    /// An empty table of at most `capacity` peers (at least one).
    pub fn new(capacity: usize) -> Self {
        Self {
            peers: Vec::new(),
            capacity: capacity.max(1),
        }
    }

    /// The peers, in no promised order.
    pub fn as_slice(&self) -> &[Peer] {
        &self.peers
    }

    /// How many peers are remembered.
    pub fn len(&self) -> usize {
        self.peers.len()
    }

    /// No peer yet?
    pub fn is_empty(&self) -> bool {
        self.peers.is_empty()
    }

    /// Records a datagram with a valid frame from `addr` (system id `system_id`, 0 when unknown)
    /// at `now`. `remotes` are never pushed out.
    pub fn note(
        &mut self,
        addr: SocketAddr,
        system_id: u8,
        now: Instant,
        remotes: &[SocketAddr],
    ) -> Noted {
        if let Some(p) = self.peers.iter_mut().find(|p| p.addr == addr) {
            p.last_heard = now;
            p.frames += 1;
            if system_id != 0 {
                p.system_id = system_id;
            }
            return Noted::Known;
        }
        let mut replaced = None;
        if self.peers.len() >= self.capacity {
            let victim = self
                .peers
                .iter()
                .enumerate()
                .filter(|(_, p)| !p.is_established(now) && !remotes.contains(&p.addr))
                .min_by_key(|(_, p)| p.last_heard)
                .map(|(i, _)| i);
            match victim {
                Some(i) => replaced = Some(self.peers.swap_remove(i).addr),
                None => return Noted::Refused,
            }
        }
        self.peers.push(Peer {
            addr,
            first_heard: now,
            last_heard: now,
            frames: 1,
            system_id,
        });
        Noted::Added { replaced }
    }

    /// Every remote, then every peer that is not a remote: where a frame for everyone goes.
    pub fn broadcast<'a>(
        &'a self,
        remotes: &'a [SocketAddr],
    ) -> impl Iterator<Item = SocketAddr> + 'a {
        let others = self
            .peers
            .iter()
            .map(|p| p.addr)
            .filter(|a| !remotes.contains(a));
        remotes.iter().copied().chain(others)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn addr(port: u16) -> SocketAddr {
        SocketAddr::from(([10, 0, 0, 1], port))
    }

    /// Heard three times over `ESTABLISHED_AFTER`: established at `t0 + ESTABLISHED_AFTER`.
    fn establish(t: &mut PeerTable, a: SocketAddr, t0: Instant) -> Instant {
        for k in 0..3u32 {
            t.note(a, 255, t0 + ESTABLISHED_AFTER * k / 2, &[]);
        }
        t0 + ESTABLISHED_AFTER
    }

    #[test]
    fn a_peer_is_established_after_three_frames_over_two_seconds_and_lapses_when_silent() {
        let t0 = Instant::now();
        let mut t = PeerTable::new(4);
        t.note(addr(1), 255, t0, &[]);
        t.note(addr(1), 255, t0 + Duration::from_millis(10), &[]);
        t.note(addr(1), 255, t0 + ESTABLISHED_AFTER, &[]);
        let p = t.as_slice()[0];
        assert_eq!(p.frames, 3);
        assert!(p.is_established(t0 + ESTABLISHED_AFTER));
        // Two frames over a long time are not enough, nor three frames in a burst.
        let mut u = PeerTable::new(4);
        u.note(addr(2), 1, t0, &[]);
        u.note(addr(2), 1, t0 + Duration::from_secs(60), &[]);
        assert!(!u.as_slice()[0].is_established(t0 + Duration::from_secs(60)));
        let mut w = PeerTable::new(4);
        for _ in 0..10 {
            w.note(addr(3), 1, t0, &[]);
        }
        assert!(!w.as_slice()[0].is_established(t0));
        // Silent past LIVELY_WITHIN: no longer established.
        let late = t0 + ESTABLISHED_AFTER + LIVELY_WITHIN + Duration::from_millis(1);
        assert!(!p.is_established(late));
    }

    #[test]
    fn a_known_peer_keeps_its_place_and_its_last_nonzero_system_id() {
        let t0 = Instant::now();
        let mut t = PeerTable::new(2);
        assert_eq!(t.note(addr(1), 7, t0, &[]), Noted::Added { replaced: None });
        assert_eq!(t.note(addr(1), 0, t0, &[]), Noted::Known);
        assert_eq!(t.as_slice()[0].system_id, 7);
        assert_eq!(t.note(addr(1), 9, t0, &[]), Noted::Known);
        assert_eq!(t.as_slice()[0].system_id, 9);
        assert_eq!(t.len(), 1);
    }

    #[test]
    fn newcomers_replace_the_longest_silent_newcomer_never_an_established_peer_or_a_remote() {
        let t0 = Instant::now();
        let gcs = addr(14550);
        let remote = addr(14540);
        let remotes = [remote];
        let mut t = PeerTable::new(3);
        let now = establish(&mut t, gcs, t0);
        t.note(remote, 1, now, &remotes);
        t.note(addr(100), 1, now, &remotes);
        // Full: the next newcomer replaces the only replaceable one, the newcomer 100.
        let later = now + Duration::from_millis(5);
        assert_eq!(
            t.note(addr(101), 1, later, &remotes),
            Noted::Added {
                replaced: Some(addr(100))
            }
        );
        // A spray of 10,000 spoofed sources: the GCS and the remote are always there.
        for k in 0..10_000u16 {
            let at = later + Duration::from_micros(k as u64);
            let n = t.note(addr(1000 + k), 1, at, &remotes);
            assert!(matches!(n, Noted::Added { replaced: Some(_) }), "{n:?}");
            let addrs: Vec<_> = t.as_slice().iter().map(|p| p.addr).collect();
            assert!(addrs.contains(&gcs) && addrs.contains(&remote), "{addrs:?}");
            assert_eq!(t.len(), 3);
        }
    }

    #[test]
    fn a_table_full_of_established_peers_refuses_newcomers_until_one_lapses() {
        let t0 = Instant::now();
        let mut t = PeerTable::new(2);
        establish(&mut t, addr(1), t0);
        let now = establish(&mut t, addr(2), t0);
        assert_eq!(t.note(addr(3), 1, now, &[]), Noted::Refused);
        assert_eq!(t.len(), 2);
        // Peer 1 heard last at t0 + 2 s; past LIVELY_WITHIN after that it is replaceable.
        let late = now + LIVELY_WITHIN + Duration::from_millis(1);
        t.note(addr(2), 1, late, &[]);
        assert_eq!(
            t.note(addr(3), 1, late, &[]),
            Noted::Added {
                replaced: Some(addr(1))
            }
        );
    }

    #[test]
    fn a_capacity_of_zero_still_holds_one_peer() {
        let mut t = PeerTable::new(0);
        assert!(t.is_empty());
        t.note(addr(1), 1, Instant::now(), &[]);
        assert_eq!(t.len(), 1);
    }

    #[test]
    fn broadcast_goes_to_every_remote_then_every_other_peer_once() {
        let t0 = Instant::now();
        let remotes = [addr(1), addr(2)];
        let mut t = PeerTable::new(4);
        t.note(addr(2), 1, t0, &remotes);
        t.note(addr(3), 1, t0, &remotes);
        let to: Vec<_> = t.broadcast(&remotes).collect();
        assert_eq!(to, vec![addr(1), addr(2), addr(3)]);
    }
}
