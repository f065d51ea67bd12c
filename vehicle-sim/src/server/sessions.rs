//! One protocol session a peer (a mission or fence transfer, an FTP session, a log download or
//! stream), as PX4 keeps one a MAVLink instance: two ground stations downloading logs, or one
//! uploading a mission while another uploads a fence, each keep their own. At most
//! [`MAX_SESSIONS`] peers at once; a newcomer past that replaces the peer heard from longest
//! ago. No I/O: a peer is its address.

use std::net::SocketAddr;

/// Peers with a session of one protocol at once.
pub const MAX_SESSIONS: usize = 8;

/// The sessions of one protocol, by peer, the most recently used last.
#[derive(Debug)]
pub struct PerPeer<T> {
    sessions: Vec<(SocketAddr, T)>,
}

impl<T> Default for PerPeer<T> {
    fn default() -> Self {
        Self {
            sessions: Vec::new(),
        }
    }
}

impl<T> PerPeer<T> {
    /// The session of `peer`, made by `new` if it has none.
    pub fn get_or(&mut self, peer: SocketAddr, new: impl FnOnce() -> T) -> &mut T {
        match self.sessions.iter().position(|(a, _)| *a == peer) {
            Some(i) => {
                let s = self.sessions.remove(i);
                self.sessions.push(s);
            }
            None => {
                if self.sessions.len() >= MAX_SESSIONS {
                    let (gone, _) = self.sessions.remove(0);
                    tracing::debug!("session of {gone} dropped for {peer}");
                }
                self.sessions.push((peer, new()));
            }
        }
        let last = self.sessions.len() - 1;
        &mut self.sessions[last].1
    }

    /// The session of `peer`, if it has one.
    #[cfg(test)]
    pub fn get(&mut self, peer: SocketAddr) -> Option<&mut T> {
        self.sessions
            .iter_mut()
            .find(|(a, _)| *a == peer)
            .map(|(_, s)| s)
    }

    /// Every session with its peer.
    pub fn iter_mut(&mut self) -> impl Iterator<Item = (SocketAddr, &mut T)> {
        self.sessions.iter_mut().map(|(a, s)| (*a, s))
    }
}

impl<T: Default> PerPeer<T> {
    /// The session of `peer`, new if it has none.
    pub fn of(&mut self, peer: SocketAddr) -> &mut T {
        self.get_or(peer, T::default)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn peer(port: u16) -> SocketAddr {
        SocketAddr::from(([127, 0, 0, 1], port))
    }

    #[test]
    fn each_peer_keeps_its_own_session() {
        let mut s = PerPeer::<u32>::default();
        *s.of(peer(1)) += 1;
        *s.of(peer(2)) += 10;
        *s.of(peer(1)) += 1;
        assert_eq!(s.get(peer(1)).copied(), Some(2));
        assert_eq!(s.get(peer(2)).copied(), Some(10));
    }

    #[test]
    fn past_the_limit_the_peer_heard_from_longest_ago_is_replaced() {
        let mut s = PerPeer::<u16>::default();
        for p in 0..MAX_SESSIONS as u16 {
            *s.of(peer(p)) = p;
        }
        // Peer 0 is used again: peer 1 is now the oldest.
        s.of(peer(0));
        *s.of(peer(100)) = 100;
        assert_eq!(s.iter_mut().count(), MAX_SESSIONS);
        assert!(s.get(peer(1)).is_none());
        assert_eq!(s.get(peer(0)).copied(), Some(0));
        assert_eq!(s.get(peer(100)).copied(), Some(100));
    }
}
