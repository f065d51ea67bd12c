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
//!
//! And the policy that keeps the vehicle from being an amplifier of spoofed traffic (a source
//! address is easy to forge, so a frame from a new address proves nothing):
//! - what is sent to everyone ([`PeerTable::broadcast`]: telemetry streams, events) goes to the
//!   remotes, the established peers, and the young peers that have sent at least
//!   [`YOUNG_AFTER_DATAGRAMS`] datagrams and were heard within [`YOUNG_LAPSE`]; a source that
//!   sent one datagram gets nothing of it;
//! - a newcomer is greeted ([`PeerTable::greet`]: one HEARTBEAT, to it alone, never to the other
//!   peers) once while it is remembered, and greetings in total are a token bucket of
//!   [`GREETINGS_PER_SECOND`] (at most that many in any second after a burst of as many);
//! - so a spray of one-datagram spoofed sources costs each at most one greeting of the size of
//!   its own frame, in total at most [`GREETINGS_PER_SECOND`] a second, and nothing to anyone
//!   else.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

/// A peer heard for this long (with three frames or more) is established, s.
pub const ESTABLISHED_AFTER: Duration = Duration::from_secs(2);
/// An established peer silent for longer than this may be replaced, s.
pub const LIVELY_WITHIN: Duration = Duration::from_secs(10);
/// Datagrams a young (not yet established) peer must have sent before it is sent broadcasts.
pub const YOUNG_AFTER_DATAGRAMS: u64 = 2;
/// A young peer silent for longer than this is sent no broadcasts, s.
pub const YOUNG_LAPSE: Duration = Duration::from_secs(3);
/// Greetings to newcomers in total: a bucket of this many, refilled at this many a second.
pub const GREETINGS_PER_SECOND: u32 = 10;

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
    /// When it was greeted (see [`PeerTable::greet`]).
    pub greeted: Option<Instant>,
}

impl Peer {
    /// Heard for [`ESTABLISHED_AFTER`] with three frames or more, and recently.
    pub fn is_established(&self, now: Instant) -> bool {
        self.frames >= 3
            && self.last_heard.duration_since(self.first_heard) >= ESTABLISHED_AFTER
            && now.saturating_duration_since(self.last_heard) <= LIVELY_WITHIN
    }

    /// Sent what goes to everyone: established, or young with [`YOUNG_AFTER_DATAGRAMS`]
    /// datagrams and heard within [`YOUNG_LAPSE`].
    pub fn receives_broadcasts(&self, now: Instant) -> bool {
        self.is_established(now)
            || (self.frames >= YOUNG_AFTER_DATAGRAMS
                && now.saturating_duration_since(self.last_heard) <= YOUNG_LAPSE)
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
    /// Greetings left in the bucket, and when it was last refilled.
    greetings: (f64, Option<Instant>),
}

impl PeerTable {
    /// An empty table of at most `capacity` peers (at least one).
    pub fn new(capacity: usize) -> Self {
        Self {
            peers: Vec::new(),
            capacity: capacity.max(1),
            greetings: (f64::from(GREETINGS_PER_SECOND), None),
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
            greeted: None,
        });
        Noted::Added { replaced }
    }

    /// Whether to greet the peer `addr` at `now` (and if so, noted as greeted): only a peer in
    /// the table, never greeted before, not established, and only while the bucket of
    /// [`GREETINGS_PER_SECOND`] has a token.
    pub fn greet(&mut self, addr: SocketAddr, now: Instant) -> bool {
        let Some(i) = self.peers.iter().position(|p| p.addr == addr) else {
            return false;
        };
        if self.peers[i].greeted.is_some() || self.peers[i].is_established(now) {
            return false;
        }
        let rate = f64::from(GREETINGS_PER_SECOND);
        let (tokens, refilled) = self.greetings;
        let elapsed = refilled.map_or(0.0, |t| now.saturating_duration_since(t).as_secs_f64());
        let tokens = (tokens + elapsed * rate).min(rate);
        if tokens < 1.0 {
            self.greetings = (tokens, Some(now));
            return false;
        }
        self.greetings = (tokens - 1.0, Some(now));
        self.peers[i].greeted = Some(now);
        true
    }

    /// Is `addr` sent what goes to everyone at `now` (a remote, or a peer that
    /// [`Peer::receives_broadcasts`])?
    pub fn in_broadcast(&self, addr: SocketAddr, now: Instant, remotes: &[SocketAddr]) -> bool {
        remotes.contains(&addr)
            || self
                .peers
                .iter()
                .any(|p| p.addr == addr && p.receives_broadcasts(now))
    }

    /// Every remote, then every peer that is not a remote and [`Peer::receives_broadcasts`] at
    /// `now`: where a frame for everyone goes.
    pub fn broadcast<'a>(
        &'a self,
        remotes: &'a [SocketAddr],
        now: Instant,
    ) -> impl Iterator<Item = SocketAddr> + 'a {
        let others = self
            .peers
            .iter()
            .filter(move |p| p.receives_broadcasts(now))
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
        for _ in 0..YOUNG_AFTER_DATAGRAMS {
            t.note(addr(2), 1, t0, &remotes);
            t.note(addr(3), 1, t0, &remotes);
        }
        let to: Vec<_> = t.broadcast(&remotes, t0).collect();
        assert_eq!(to, vec![addr(1), addr(2), addr(3)]);
    }

    #[test]
    fn a_source_of_one_datagram_is_sent_no_broadcast_and_a_young_one_lapses_after_3_s() {
        let t0 = Instant::now();
        let remotes = [addr(14540)];
        let mut t = PeerTable::new(8);
        t.note(addr(1), 200, t0, &remotes);
        assert!(!t.in_broadcast(addr(1), t0, &remotes));
        assert_eq!(t.broadcast(&remotes, t0).collect::<Vec<_>>(), remotes);
        // Its second datagram: a client that keeps talking (a HEARTBEAT, then a command).
        let t1 = t0 + Duration::from_millis(300);
        t.note(addr(1), 200, t1, &remotes);
        assert!(t.in_broadcast(addr(1), t1, &remotes));
        // Young and silent past YOUNG_LAPSE: no more broadcasts.
        let late = t1 + YOUNG_LAPSE + Duration::from_millis(1);
        assert!(!t.in_broadcast(addr(1), late, &remotes));
        // Established and silent as long: still sent them (until LIVELY_WITHIN).
        let g = addr(14550);
        let est = establish(&mut t, g, t0);
        assert!(t.in_broadcast(g, est + YOUNG_LAPSE + Duration::from_millis(1), &remotes));
        assert!(
            t.in_broadcast(addr(14540), late, &remotes),
            "a remote, always"
        );
    }

    #[test]
    fn a_newcomer_is_greeted_once_and_greetings_in_total_are_a_bucket_of_ten_a_second() {
        let t0 = Instant::now();
        let mut t = PeerTable::new(64);
        assert!(!t.greet(addr(1), t0), "not in the table: not greeted");
        t.note(addr(1), 1, t0, &[]);
        assert!(t.greet(addr(1), t0));
        assert!(
            !t.greet(addr(1), t0 + Duration::from_secs(5)),
            "once per source"
        );
        // A burst of 40 newcomers within a millisecond: the rest of the bucket (9) is greeted.
        let greeted = (2..42u16)
            .filter(|&k| {
                t.note(addr(k), 1, t0, &[]);
                t.greet(addr(k), t0)
            })
            .count();
        assert_eq!(greeted, GREETINGS_PER_SECOND as usize - 1);
        // Half a second on: five tokens back; a second on from empty: ten, never more.
        let half = t0 + Duration::from_millis(500);
        let later: Vec<bool> = (100..110u16)
            .map(|k| {
                t.note(addr(k), 1, half, &[]);
                t.greet(addr(k), half)
            })
            .collect();
        assert_eq!(later.iter().filter(|g| **g).count(), 5, "{later:?}");
        let much_later = half + Duration::from_secs(60);
        let n = (200..240u16)
            .filter(|&k| {
                t.note(addr(k), 1, much_later, &[]);
                t.greet(addr(k), much_later)
            })
            .count();
        assert_eq!(n, GREETINGS_PER_SECOND as usize);
        // An established peer is never greeted (it hears the streams).
        let mut u = PeerTable::new(4);
        let est = establish(&mut u, addr(9), t0);
        assert!(!u.greet(addr(9), est));
    }

    #[test]
    fn a_spray_of_20_000_one_datagram_sources_gets_at_most_ten_greetings_a_second_and_no_broadcast()
    {
        // The policy alone: 20,000 sources over 4 s (one every 200 µs), each greeted if the
        // table says so; an established GCS and a remote meanwhile.
        let t0 = Instant::now();
        let remotes = [addr(14540)];
        let gcs = addr(14550);
        let mut t = PeerTable::new(32);
        let start = establish(&mut t, gcs, t0);
        let (mut greetings, mut in_broadcast) = (0u32, 0u32);
        for k in 0..20_000u32 {
            let now = start + Duration::from_micros(200 * u64::from(k));
            let a = SocketAddr::from(([127, 1, (k >> 8) as u8, k as u8], 20_000));
            t.note(a, 200, now, &remotes);
            greetings += u32::from(t.greet(a, now));
            in_broadcast += u32::from(t.broadcast(&remotes, now).any(|b| b == a));
            t.note(gcs, 255, now, &remotes); // the GCS keeps talking
        }
        // 10 at once, then 10 a second over 4 s.
        assert!(greetings <= 10 + 40 + 1, "{greetings}");
        assert!(greetings >= 40, "{greetings}");
        assert_eq!(in_broadcast, 0);
        let end = start + Duration::from_secs(4);
        assert_eq!(
            t.broadcast(&remotes, end).collect::<Vec<_>>(),
            vec![addr(14540), gcs]
        );
    }
}
