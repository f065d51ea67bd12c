//! The MAVLink link: a tokio UDP socket we own, the `mavlink` crate as the codec, and a peer
//! table.
//!
//! `mavlink`'s own `udpin` connection answers only the last peer it heard (DESIGN.md,
//! pitfalls); here every peer that sent a valid frame is answered, plus the configured remotes.
//! Reads MAVLink 1 and 2, sends MAVLink 2. A bad datagram is counted and dropped; receiving
//! never fails.

use crate::tlog::Tlog;
use crate::Error;
use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, MavlinkVersion};
use std::net::SocketAddr;
use std::time::Instant;
use tokio::net::UdpSocket;

/// Largest UDP datagram we read, bytes.
const MAX_DATAGRAM: usize = 65_536;
/// Frames decoded from one datagram at most (a guard against pathological input).
const MAX_FRAMES_PER_DATAGRAM: usize = 256;

/// Where and as whom a link talks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LinkConfig {
    /// Local address to bind (`0.0.0.0:14580`, `127.0.0.1:0`, ...).
    pub bind: SocketAddr,
    /// Addresses always sent to, heard from or not.
    pub remotes: Vec<SocketAddr>,
    /// Our system id.
    pub system_id: u8,
    /// Our component id.
    pub component_id: u8,
    /// Most peers remembered; the longest silent is forgotten first.
    pub max_peers: usize,
}

impl LinkConfig {
    /// An endpoint on `127.0.0.1` at a port the OS picks, no remotes, a few peers (tests and
    /// in-process tools).
    pub fn loopback(system_id: u8, component_id: u8) -> Self {
        Self {
            bind: SocketAddr::from(([127, 0, 0, 1], 0)),
            remotes: Vec::new(),
            system_id,
            component_id,
            max_peers: 4,
        }
    }
}

/// Counters of what crossed the link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Datagrams received.
    pub datagrams_in: u64,
    /// Valid frames decoded.
    pub frames_in: u64,
    /// Datagrams that held no valid frame (garbage, bad CRC, truncated).
    pub bad_datagrams: u64,
    /// Frames with a valid CRC that failed to parse (unknown id, bad enum value).
    pub bad_frames: u64,
    /// Frames sent (counted once per destination).
    pub frames_out: u64,
    /// Sends that failed (buffer full, unreachable).
    pub send_errors: u64,
}

/// A peer that sent us a valid frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Peer {
    /// Its address.
    pub addr: SocketAddr,
    /// When it was last heard.
    pub last_heard: Instant,
    /// The system id of its last frame.
    pub system_id: u8,
}

/// One decoded frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Received {
    /// Sender's header (system, component, sequence).
    pub header: MavHeader,
    /// MAVLink 1 or 2.
    pub version: MavlinkVersion,
    /// The message.
    pub message: MavMessage,
    /// Where it came from.
    pub from: SocketAddr,
}

/// Records a received frame: re-encoded from its header and message, which gives the bytes that
/// arrived for every frame this crate decodes (MAVLink 1 or 2, unsigned, extension fields
/// truncated as the sender did when they are zero).
pub fn record_received(tlog: &Tlog, r: &Received) {
    let mut frame = Vec::with_capacity(300);
    if mavlink::write_versioned_msg(&mut frame, r.version, r.header, &r.message).is_ok() {
        tlog.record(&frame);
    }
}

impl Received {
    /// The sender's system and component id (MAVLink system ids are one byte on the wire).
    pub fn sender(&self) -> (u8, u8) {
        (
            (self.header.system_id & 0xff) as u8,
            self.header.component_id,
        )
    }
}

/// A UDP MAVLink endpoint with a peer table.
#[derive(Debug)]
pub struct Link {
    socket: UdpSocket,
    config: LinkConfig,
    peers: Vec<Peer>,
    sequence: u8,
    stats: LinkStats,
    rx: Vec<u8>,
    tlog: Option<Tlog>,
}

impl Link {
    /// Binds the socket.
    pub async fn bind(config: LinkConfig) -> Result<Self, Error> {
        let socket = UdpSocket::bind(config.bind)
            .await
            .map_err(|e| Error::io(format!("bind {}", config.bind), e))?;
        // tokio tracks readiness; a fresh socket is not known writable until polled once, and
        // `try_send_to` would report WouldBlock.
        socket
            .writable()
            .await
            .map_err(|e| Error::io("socket", e))?;
        Ok(Self {
            socket,
            config,
            peers: Vec::new(),
            sequence: 0,
            stats: LinkStats::default(),
            rx: vec![0; MAX_DATAGRAM],
            tlog: None,
        })
    }

    /// The bound address (with the port the OS chose for port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.socket.local_addr().unwrap_or(self.config.bind)
    }

    /// Counters.
    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    /// Records every frame received and sent from now on in `tlog`.
    pub fn set_tlog(&mut self, tlog: Tlog) {
        self.tlog = Some(tlog);
    }

    /// Stops recording and closes the `.tlog` (flushed), returning its record count.
    pub fn close_tlog(&mut self) -> Result<Option<u64>, Error> {
        self.tlog.take().map(Tlog::close).transpose()
    }

    /// Peers heard from so far.
    pub fn peers(&self) -> &[Peer] {
        &self.peers
    }

    /// Our system id.
    pub fn system_id(&self) -> u8 {
        self.config.system_id
    }

    /// Waits for one datagram and decodes every valid frame in it (possibly none). Never fails:
    /// socket errors and bad input are counted. Cancel-safe (the only await is the receive).
    pub async fn recv(&mut self) -> Vec<Received> {
        match self.socket.recv_from(&mut self.rx).await {
            Ok((n, from)) => {
                // Past the only await: taking the buffer here keeps `recv` cancel-safe.
                let rx = std::mem::take(&mut self.rx);
                let out = self.decode(&rx[..n], from, Instant::now());
                self.rx = rx;
                out
            }
            Err(e) => {
                // ICMP port-unreachable from an earlier send surfaces here on some systems.
                tracing::trace!("recv error: {e}");
                self.stats.bad_datagrams += 1;
                Vec::new()
            }
        }
    }

    /// Decodes a datagram and records its sender as a peer if it held a valid frame.
    pub fn decode(&mut self, datagram: &[u8], from: SocketAddr, now: Instant) -> Vec<Received> {
        self.stats.datagrams_in += 1;
        let mut out = Vec::new();
        let mut reader = mavlink::MavlinkReader::new(datagram);
        for _ in 0..MAX_FRAMES_PER_DATAGRAM {
            match reader.read_any_message::<MavMessage>() {
                Ok((header, message)) => {
                    if header.system_id == self.config.system_id as u32
                        && header.component_id == self.config.component_id
                    {
                        continue; // our own frame reflected back
                    }
                    out.push(Received {
                        header,
                        version: MavlinkVersion::V2,
                        message,
                        from,
                    });
                }
                Err(mavlink::error::MessageReadError::Parse(e)) => {
                    tracing::debug!("unparsable frame from {from}: {e}");
                    self.stats.bad_frames += 1;
                }
                Err(_) => break, // end of datagram
            }
        }
        if out.is_empty() {
            self.stats.bad_datagrams += 1;
        } else {
            self.stats.frames_in += out.len() as u64;
            let system_id = out[0].sender().0;
            self.note_peer(from, system_id, now);
        }
        // MAVLink 1 frames start with 0xFE; mark them.
        if datagram.first() == Some(&mavlink::MAV_STX) {
            for r in &mut out {
                r.version = MavlinkVersion::V1;
            }
        }
        if let Some(t) = &self.tlog {
            for r in &out {
                record_received(t, r);
            }
        }
        out
    }

    fn note_peer(&mut self, addr: SocketAddr, system_id: u8, now: Instant) {
        if let Some(p) = self.peers.iter_mut().find(|p| p.addr == addr) {
            p.last_heard = now;
            p.system_id = system_id;
            return;
        }
        if self.peers.len() >= self.config.max_peers.max(1) {
            if let Some(i) = self
                .peers
                .iter()
                .enumerate()
                .min_by_key(|(_, p)| p.last_heard)
                .map(|(i, _)| i)
            {
                self.peers.swap_remove(i);
            }
        }
        tracing::info!("new peer {addr} (system {system_id})");
        self.peers.push(Peer {
            addr,
            last_heard: now,
            system_id,
        });
    }

    /// Encodes a message as one MAVLink 2 frame from us (advancing our sequence number).
    pub fn encode(&mut self, message: &MavMessage) -> Vec<u8> {
        let header = MavHeader {
            system_id: self.config.system_id as u32,
            component_id: self.config.component_id,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        let mut buf = Vec::with_capacity(300);
        // Writing to a Vec cannot fail.
        let _ = mavlink::write_v2_msg(&mut buf, header, message);
        if let Some(t) = &self.tlog {
            t.record(&buf);
        }
        buf
    }

    /// Sends a message to every peer and every remote (each address once).
    pub fn send(&mut self, message: &MavMessage) {
        let frame = self.encode(message);
        for addr in &self.config.remotes {
            Self::send_frame(&self.socket, &mut self.stats, &frame, *addr);
        }
        for p in &self.peers {
            if !self.config.remotes.contains(&p.addr) {
                Self::send_frame(&self.socket, &mut self.stats, &frame, p.addr);
            }
        }
    }

    /// Sends a message to one address.
    pub fn send_to(&mut self, addr: SocketAddr, message: &MavMessage) {
        let frame = self.encode(message);
        Self::send_frame(&self.socket, &mut self.stats, &frame, addr);
    }

    /// Sends raw bytes (a frame, or anything) to one address.
    pub fn send_raw_to(&mut self, addr: SocketAddr, bytes: &[u8]) {
        Self::send_frame(&self.socket, &mut self.stats, bytes, addr);
    }

    /// Sends an already encoded frame to every peer and remote.
    pub fn send_raw(&mut self, frame: &[u8]) {
        for addr in &self.config.remotes {
            Self::send_frame(&self.socket, &mut self.stats, frame, *addr);
        }
        for p in &self.peers {
            if !self.config.remotes.contains(&p.addr) {
                Self::send_frame(&self.socket, &mut self.stats, frame, p.addr);
            }
        }
    }

    fn send_frame(socket: &UdpSocket, stats: &mut LinkStats, frame: &[u8], addr: SocketAddr) {
        match socket.try_send_to(frame, addr) {
            Ok(_) => stats.frames_out += 1,
            Err(e) => {
                tracing::trace!("send to {addr}: {e}");
                stats.send_errors += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::MavType;
    use std::time::Duration;

    fn cfg(sysid: u8) -> LinkConfig {
        LinkConfig::loopback(sysid, 1)
    }

    fn heartbeat() -> MavMessage {
        crate::peer::heartbeat(MavType::MAV_TYPE_GCS)
    }

    #[tokio::test]
    async fn answers_every_peer_not_just_the_last() {
        let mut server = Link::bind(cfg(1)).await.unwrap();
        let mut a = Link::bind(cfg(200)).await.unwrap();
        let mut b = Link::bind(cfg(201)).await.unwrap();
        let to = server.local_addr();
        a.send_to(to, &heartbeat());
        b.send_to(to, &heartbeat());
        for _ in 0..2 {
            let got = tokio::time::timeout(Duration::from_secs(2), server.recv())
                .await
                .unwrap();
            assert_eq!(got.len(), 1);
        }
        assert_eq!(server.peers().len(), 2);
        server.send(&heartbeat());
        for l in [&mut a, &mut b] {
            let got = tokio::time::timeout(Duration::from_secs(2), l.recv())
                .await
                .unwrap();
            assert_eq!(got[0].header.system_id, 1);
            assert!(matches!(got[0].message, MavMessage::HEARTBEAT(_)));
        }
    }

    #[tokio::test]
    async fn garbage_and_corrupted_frames_are_counted_not_fatal() {
        let mut link = Link::bind(cfg(1)).await.unwrap();
        let from: SocketAddr = "127.0.0.1:9".parse().unwrap();
        let now = Instant::now();
        assert!(link.decode(b"hello world", from, now).is_empty());
        let mut other = Link::bind(cfg(2)).await.unwrap();
        let mut frame = other.encode(&heartbeat());
        let ok = link.decode(&frame, from, now);
        assert_eq!(ok.len(), 1);
        let last = frame.len() - 3;
        frame[last] ^= 0x55; // corrupt the payload: CRC fails
        assert!(link.decode(&frame, from, now).is_empty());
        let s = link.stats();
        assert_eq!((s.datagrams_in, s.frames_in, s.bad_datagrams), (3, 1, 2));
        assert_eq!(link.peers().len(), 1, "only the valid frame made a peer");
        // Two frames in one datagram.
        let mut two = other.encode(&heartbeat());
        two.extend(other.encode(&heartbeat()));
        assert_eq!(link.decode(&two, from, now).len(), 2);
    }

    #[tokio::test]
    async fn recv_survives_cancellation() {
        let mut server = Link::bind(cfg(1)).await.unwrap();
        let mut a = Link::bind(cfg(2)).await.unwrap();
        for _ in 0..3 {
            // A receive cancelled by a timeout must not lose the buffer.
            assert!(
                tokio::time::timeout(Duration::from_millis(5), server.recv())
                    .await
                    .is_err()
            );
        }
        a.send_to(server.local_addr(), &heartbeat());
        let got = tokio::time::timeout(Duration::from_secs(2), server.recv())
            .await
            .unwrap();
        assert_eq!(got.len(), 1);
    }

    #[tokio::test]
    async fn peer_table_is_bounded() {
        let mut link = Link::bind(cfg(1)).await.unwrap();
        let mut other = Link::bind(cfg(2)).await.unwrap();
        let frame = other.encode(&heartbeat());
        let t0 = Instant::now();
        for port in 0..10u16 {
            let from: SocketAddr = format!("127.0.0.1:{}", 20000 + port).parse().unwrap();
            link.decode(&frame, from, t0 + Duration::from_millis(port as u64));
        }
        assert_eq!(link.peers().len(), 4);
        assert!(
            link.peers().iter().all(|p| p.addr.port() >= 20006),
            "oldest forgotten first"
        );
    }
}
