//! The MAVLink link: a tokio UDP socket we own, the `mavlink` crate as the codec, and a peer
//! table.
//!
//! `mavlink`'s own `udpin` connection answers only the last peer it heard (DESIGN.md,
//! pitfalls); here every peer that sent a valid frame is answered, plus the configured remotes.
//! Reads MAVLink 1 and 2 with our own scanner ([`crate::frame`]: nothing inside a frame that
//! fails its checksum is ever read), sends MAVLink 2. A bad datagram is counted and dropped;
//! receiving never fails.
//!
//! The peer table is bounded and newcomers never push out established peers: a peer is
//! established once it has been heard for [`ESTABLISHED_AFTER`] with at least three frames and
//! stays so while it is heard within [`LIVELY_WITHIN`]. A newcomer to a full table takes the
//! place of the longest-silent peer that is not established, or is not remembered (its frames are
//! still delivered, and it is answered directly where a handler replies). A spray of spoofed
//! sources therefore churns only among themselves.

use crate::frame::{self, Item};
use crate::tlog::Tlog;
use crate::Error;
use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, MavlinkVersion};
use std::net::SocketAddr;
use std::time::Instant;
use tokio::net::UdpSocket;

/// Largest UDP datagram we read, bytes.
const MAX_DATAGRAM: usize = 65_536;
/// A batch is sent before it would grow past this, bytes: one Ethernet MTU less the IP and UDP
/// headers (1500 - 28), so a batch crosses any real network unfragmented.
pub const MAX_BATCH_BYTES: usize = 1472;
/// The largest MAVLink 2 frame (signed), bytes.
const MAX_FRAME: usize = 280;
/// Datagrams read per wake-up at most, so a flood cannot starve the caller's timers.
pub const MAX_DRAIN: usize = 64;
/// Frames a wake-up stops draining at (the receive vector's bound, bar one datagram's).
pub const MAX_FRAMES_PER_WAKE: usize = 1024;
/// Items (frames, rejected frames, garbage runs) scanned in one datagram at most.
const MAX_ITEMS_PER_DATAGRAM: usize = 512;
/// A peer heard for this long (with three frames or more) is established, s.
pub const ESTABLISHED_AFTER: std::time::Duration = std::time::Duration::from_secs(2);
/// An established peer silent for longer than this may be replaced, s.
pub const LIVELY_WITHIN: std::time::Duration = std::time::Duration::from_secs(10);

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
    /// Whole frames skipped for a bad checksum or an id the dialect does not know.
    pub rejected_frames: u64,
    /// New peers not remembered because the table was full of established ones.
    pub peers_refused: u64,
    /// Peers added to the table so far (a new one deserves a HEARTBEAT at once).
    pub peers_added: u64,
    /// Frames sent (counted once per destination).
    pub frames_out: u64,
    /// Datagrams sent (one per frame, or one per batch, per destination).
    pub datagrams_out: u64,
    /// Sends that failed (buffer full, unreachable).
    pub send_errors: u64,
}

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

/// A COMMAND_LONG or COMMAND_INT with a valid checksum that the dialect could not decode (a
/// command id `mavlink`'s `MavCmd` does not have): what is needed to answer it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UnknownCommand {
    /// Who sent it.
    pub from: SocketAddr,
    /// Its sender's system and component id.
    pub sender: (u8, u8),
    /// The command id.
    pub command: u16,
    /// Its target system and component.
    pub target: (u8, u8),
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
    /// The same socket (a duplicate descriptor, non-blocking) for reads and writes that go
    /// straight to the kernel, past tokio's cached readiness: sending, draining, spinning.
    raw: std::net::UdpSocket,
    config: LinkConfig,
    peers: Vec<Peer>,
    sequence: u8,
    stats: LinkStats,
    rx: Vec<u8>,
    tlog: Option<Tlog>,
    unknown_commands: Vec<UnknownCommand>,
    signing: Option<crate::signing::Signing>,
    /// Frames for everyone, queued as one datagram while batching is on ([`Self::set_batching`]).
    batch: Option<Batch>,
    /// Scratch for one encoded frame (reused: sending allocates nothing).
    tx: Vec<u8>,
}

/// Frames queued for every peer and remote, sent as one datagram by [`Link::flush`].
#[derive(Debug, Default)]
struct Batch {
    bytes: Vec<u8>,
    frames: u64,
}

impl Link {
    /// Binds the socket.
    pub async fn bind(config: LinkConfig) -> Result<Self, Error> {
        let bound = std::net::UdpSocket::bind(config.bind)
            .map_err(|e| Error::io(format!("bind {}", config.bind), e))?;
        let io = |e| Error::io("socket", e);
        bound.set_nonblocking(true).map_err(io)?;
        let raw = bound.try_clone().map_err(io)?;
        let socket = UdpSocket::from_std(bound).map_err(io)?;
        Ok(Self {
            socket,
            raw,
            config,
            peers: Vec::new(),
            sequence: 0,
            stats: LinkStats::default(),
            rx: vec![0; MAX_DATAGRAM],
            tlog: None,
            unknown_commands: Vec::new(),
            signing: None,
            batch: None,
            tx: Vec::with_capacity(MAX_FRAME),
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

    /// Signs everything sent from now on and accepts only signed frames
    /// ([`crate::signing`]).
    pub fn set_signing(&mut self, signing: crate::signing::Signing) {
        self.signing = Some(signing);
    }

    /// What signing has rejected so far (`None` when signing is off).
    pub fn signing_stats(&self) -> Option<crate::signing::SigningStats> {
        self.signing.as_ref().map(|s| s.stats)
    }

    /// Batching on: what [`Self::send`] and [`Self::send_raw`] address to everyone is queued and
    /// goes out as one datagram per address at [`Self::flush`] (or when the next frame would take
    /// it past [`MAX_BATCH_BYTES`]), as PX4's MAVLink module sends a loop's messages. Off: one
    /// frame a datagram, for a tool that reads only the first frame of a datagram.
    pub fn set_batching(&mut self, on: bool) {
        if !on {
            self.flush();
        }
        self.batch = on.then(|| Batch {
            bytes: Vec::with_capacity(MAX_BATCH_BYTES),
            frames: 0,
        });
    }

    /// Sends the queued batch (nothing when batching is off or nothing is queued).
    pub fn flush(&mut self) {
        let Some(batch) = &mut self.batch else {
            return;
        };
        if batch.frames == 0 {
            return;
        }
        for addr in Self::broadcast_addrs(&self.config, &self.peers) {
            if Self::send_datagram(&self.raw, &mut self.stats, &batch.bytes, addr) {
                self.stats.frames_out += batch.frames - 1;
            }
        }
        batch.bytes.clear();
        batch.frames = 0;
    }

    /// Every remote, then every peer that is not a remote.
    fn broadcast_addrs<'a>(
        config: &'a LinkConfig,
        peers: &'a [Peer],
    ) -> impl Iterator<Item = SocketAddr> + 'a {
        let remotes = config.remotes.iter().copied();
        let others = peers
            .iter()
            .map(|p| p.addr)
            .filter(|a| !config.remotes.contains(a));
        remotes.chain(others)
    }

    /// The undecodable commands received since the last call (to be answered UNSUPPORTED).
    pub fn take_unknown_commands(&mut self) -> Vec<UnknownCommand> {
        std::mem::take(&mut self.unknown_commands)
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
        let mut out = Vec::new();
        self.recv_into(&mut out).await;
        out
    }

    /// [`Self::recv`] into `out` (cleared first), allocating nothing once `out` has grown to a
    /// datagram's frames; then every datagram already waiting on the socket is decoded too
    /// (at most [`MAX_DRAIN`]), so a burst costs one wake-up. Cancel-safe.
    pub async fn recv_into(&mut self, out: &mut Vec<Received>) {
        out.clear();
        match self.socket.recv_from(&mut self.rx).await {
            // Past the only await: nothing below can be cancelled half-way.
            Ok((n, from)) => {
                let rx = std::mem::take(&mut self.rx);
                self.decode_into(&rx[..n], from, Instant::now(), out);
                self.rx = rx;
            }
            Err(e) => {
                // ICMP port-unreachable from an earlier send surfaces here on some systems.
                tracing::trace!("recv error: {e}");
                self.stats.bad_datagrams += 1;
            }
        }
        self.drain_into(out, MAX_DRAIN - 1);
    }

    /// Waits for a datagram by polling the socket for up to `spin` without sleeping, then
    /// decodes it and what else is waiting into `out` (cleared first). True if one came. For a
    /// lockstep peer whose answer comes within microseconds: no wake-up from sleep (which
    /// costs tens of µs on a virtual machine) when both sides have a core.
    pub fn spin_recv_into(&mut self, out: &mut Vec<Received>, spin: std::time::Duration) -> bool {
        out.clear();
        let deadline = Instant::now() + spin;
        loop {
            if self.try_read_into(out) {
                self.drain_into(out, MAX_DRAIN - 1);
                return true;
            }
            if Instant::now() >= deadline {
                return false;
            }
            std::hint::spin_loop();
        }
    }

    /// Decodes up to `max` datagrams already waiting on the socket into `out` (fewer once it
    /// holds [`MAX_FRAMES_PER_WAKE`] frames: a flood of many-frame datagrams cannot grow it).
    fn drain_into(&mut self, out: &mut Vec<Received>, max: usize) {
        for _ in 0..max {
            if out.len() >= MAX_FRAMES_PER_WAKE || !self.try_read_into(out) {
                break;
            }
        }
    }

    /// One datagram if one is waiting (a direct, non-blocking read), decoded into `out`.
    fn try_read_into(&mut self, out: &mut Vec<Received>) -> bool {
        match self.raw.recv_from(&mut self.rx) {
            Ok((n, from)) => {
                let rx = std::mem::take(&mut self.rx);
                self.decode_into(&rx[..n], from, Instant::now(), out);
                self.rx = rx;
                true
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => false,
            Err(e) => {
                tracing::trace!("recv error: {e}");
                self.stats.bad_datagrams += 1;
                true
            }
        }
    }

    /// Decodes a datagram and records its sender as a peer if it held a valid frame.
    pub fn decode(&mut self, datagram: &[u8], from: SocketAddr, now: Instant) -> Vec<Received> {
        let mut out = Vec::new();
        self.decode_into(datagram, from, now, &mut out);
        out
    }

    /// [`Self::decode`], appending to `out`.
    pub fn decode_into(
        &mut self,
        datagram: &[u8],
        from: SocketAddr,
        now: Instant,
        out: &mut Vec<Received>,
    ) {
        self.stats.datagrams_in += 1;
        let start = out.len();
        let mut valid = 0u64;
        for item in frame::scan_datagram(datagram).take(MAX_ITEMS_PER_DATAGRAM) {
            let f = match item {
                Item::Frame(f) => f,
                Item::Rejected { .. } => {
                    self.stats.rejected_frames += 1;
                    continue;
                }
                Item::Garbage { .. } | Item::Incomplete => continue,
            };
            let sender = ((f.header.system_id & 0xff) as u8, f.header.component_id);
            if sender == (self.config.system_id, self.config.component_id) {
                continue; // our own frame reflected back
            }
            if let Some(s) = &mut self.signing {
                use crate::signing::Verdict;
                if matches!(s.verify(&f), Verdict::Unsigned | Verdict::BadSignature) {
                    continue;
                }
            }
            valid += 1;
            if let Some(t) = &self.tlog {
                t.record(f.bytes);
            }
            match f.decode() {
                Ok(message) => out.push(Received {
                    header: f.header,
                    version: f.version,
                    message,
                    from,
                }),
                Err(e) => {
                    tracing::debug!("undecodable frame {} from {from}: {e}", f.message_id);
                    self.stats.bad_frames += 1;
                    if let Some((command, ts, tc)) = frame::command_of(&f) {
                        self.unknown_commands.push(UnknownCommand {
                            from,
                            sender,
                            command,
                            target: (ts, tc),
                        });
                    }
                }
            }
        }
        if valid == 0 {
            self.stats.bad_datagrams += 1;
        } else {
            self.stats.frames_in += (out.len() - start) as u64;
            let system_id = out.get(start).map_or(0, |r| r.sender().0);
            self.note_peer(from, system_id, now);
        }
    }

    fn note_peer(&mut self, addr: SocketAddr, system_id: u8, now: Instant) {
        if let Some(p) = self.peers.iter_mut().find(|p| p.addr == addr) {
            p.last_heard = now;
            p.frames += 1;
            if system_id != 0 {
                p.system_id = system_id;
            }
            return;
        }
        if self.peers.len() >= self.config.max_peers.max(1) {
            let remotes = &self.config.remotes;
            let replaceable = self
                .peers
                .iter()
                .enumerate()
                .filter(|(_, p)| !p.is_established(now) && !remotes.contains(&p.addr))
                .min_by_key(|(_, p)| p.last_heard)
                .map(|(i, _)| i);
            match replaceable {
                Some(i) => {
                    self.peers.swap_remove(i);
                }
                None => {
                    self.stats.peers_refused += 1;
                    return;
                }
            }
        }
        tracing::info!("new peer {addr} (system {system_id})");
        self.stats.peers_added += 1;
        self.peers.push(Peer {
            addr,
            first_heard: now,
            last_heard: now,
            frames: 1,
            system_id,
        });
    }

    /// The header of our next frame (advancing our sequence number).
    pub fn next_header(&mut self) -> MavHeader {
        let header = MavHeader {
            system_id: self.config.system_id as u32,
            component_id: self.config.component_id,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        header
    }

    /// Sends a frame we encoded ourselves (with [`Self::next_header`]) to one address, recorded
    /// in the `.tlog` like any frame we send.
    pub fn send_encoded_to(&mut self, addr: SocketAddr, frame: &[u8]) {
        self.flush();
        let signed;
        let frame = match &self.signing {
            Some(s) => {
                signed = s.sign_frame(frame);
                &signed[..]
            }
            None => frame,
        };
        if let Some(t) = &self.tlog {
            t.record(frame);
        }
        Self::send_datagram(&self.raw, &mut self.stats, frame, addr);
    }

    /// Encodes a message as one MAVLink 2 frame from us (advancing our sequence number).
    pub fn encode(&mut self, message: &MavMessage) -> Vec<u8> {
        let mut buf = Vec::with_capacity(MAX_FRAME);
        self.encode_into(message, &mut buf);
        buf
    }

    /// Appends `message` as one MAVLink 2 frame from us to `buf` (signed when signing is on),
    /// recorded in the `.tlog`. Allocates nothing unsigned.
    fn encode_into(&mut self, message: &MavMessage, buf: &mut Vec<u8>) {
        let header = self.next_header();
        let start = buf.len();
        match &self.signing {
            Some(s) => buf.extend_from_slice(&s.encode(header, message)),
            None => {
                // Writing to a Vec cannot fail.
                let _ = mavlink::write_v2_msg(buf, header, message);
            }
        }
        if let Some(t) = &self.tlog {
            t.record(&buf[start..]);
        }
    }

    /// Sends a message to every peer and every remote (each address once); queued while
    /// batching.
    pub fn send(&mut self, message: &MavMessage) {
        if self.batch.is_some() {
            self.make_room();
            let mut batch = self.batch.take().unwrap_or_default();
            self.encode_into(message, &mut batch.bytes);
            batch.frames += 1;
            self.batch = Some(batch);
            return;
        }
        let mut tx = std::mem::take(&mut self.tx);
        tx.clear();
        self.encode_into(message, &mut tx);
        self.send_everyone(&tx);
        self.tx = tx;
    }

    /// Flushes the batch if one more frame might not fit.
    fn make_room(&mut self) {
        if self
            .batch
            .as_ref()
            .is_some_and(|b| b.bytes.len() + MAX_FRAME > MAX_BATCH_BYTES)
        {
            self.flush();
        }
    }

    /// Sends a message to one address (after anything queued, so order is kept).
    pub fn send_to(&mut self, addr: SocketAddr, message: &MavMessage) {
        self.flush();
        let mut tx = std::mem::take(&mut self.tx);
        tx.clear();
        self.encode_into(message, &mut tx);
        Self::send_datagram(&self.raw, &mut self.stats, &tx, addr);
        self.tx = tx;
    }

    /// Sends raw bytes (a frame, or anything) to one address, alone in its datagram.
    pub fn send_raw_to(&mut self, addr: SocketAddr, bytes: &[u8]) {
        self.flush();
        Self::send_datagram(&self.raw, &mut self.stats, bytes, addr);
    }

    /// Sends an already encoded frame to every peer and remote; queued while batching.
    pub fn send_raw(&mut self, frame: &[u8]) {
        if self.batch.is_some() && frame.len() <= MAX_FRAME {
            self.make_room();
            if let Some(b) = &mut self.batch {
                b.bytes.extend_from_slice(frame);
                b.frames += 1;
            }
            return;
        }
        self.flush();
        self.send_everyone(frame);
    }

    fn send_everyone(&mut self, datagram: &[u8]) {
        for addr in Self::broadcast_addrs(&self.config, &self.peers) {
            Self::send_datagram(&self.raw, &mut self.stats, datagram, addr);
        }
    }

    /// One datagram to `addr`, counted as one frame out (true) or a send error.
    fn send_datagram(
        socket: &std::net::UdpSocket,
        stats: &mut LinkStats,
        datagram: &[u8],
        addr: SocketAddr,
    ) -> bool {
        match socket.send_to(datagram, addr) {
            Ok(_) => {
                stats.frames_out += 1;
                stats.datagrams_out += 1;
                true
            }
            Err(e) => {
                tracing::trace!("send to {addr}: {e}");
                stats.send_errors += 1;
                false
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
        // One wake-up may drain both datagrams.
        let mut frames = 0;
        while frames < 2 {
            let got = tokio::time::timeout(Duration::from_secs(2), server.recv())
                .await
                .unwrap();
            frames += got.len();
        }
        assert_eq!(frames, 2);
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
    async fn a_batch_is_one_datagram_per_address_and_keeps_order() {
        let mut v = Link::bind(cfg(1)).await.unwrap();
        let raw = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
        let to = raw.local_addr().unwrap();
        v.config.remotes.push(to);
        v.set_batching(true);
        for _ in 0..3 {
            v.send(&heartbeat());
        }
        assert_eq!(v.stats().datagrams_out, 0, "queued until flush");
        v.flush();
        v.flush(); // nothing queued: nothing sent
        let mut buf = [0u8; 2048];
        let wait = Duration::from_secs(2);
        let (n, _) = tokio::time::timeout(wait, raw.recv_from(&mut buf))
            .await
            .unwrap()
            .unwrap();
        let seqs: Vec<u8> = crate::frame::scan_datagram(&buf[..n])
            .filter_map(|i| match i {
                Item::Frame(f) => Some(f.header.sequence),
                _ => None,
            })
            .collect();
        assert_eq!(seqs, [0, 1, 2], "three frames in one datagram, in order");
        // A direct send goes after what is queued, never before it.
        v.send(&heartbeat());
        v.send_to(to, &heartbeat());
        let mut order = Vec::new();
        for _ in 0..2 {
            tokio::time::timeout(wait, raw.recv_from(&mut buf))
                .await
                .unwrap()
                .unwrap();
            order.push(buf[4]); // the sequence byte of a MAVLink 2 frame
        }
        assert_eq!(order, [3, 4]);
        assert_eq!((v.stats().frames_out, v.stats().datagrams_out), (5, 3));
        // Past one MTU, a batch is split, each datagram within MAX_BATCH_BYTES.
        for _ in 0..200 {
            v.send(&heartbeat());
        }
        v.flush();
        let mut total = 0;
        while total < 200 {
            let (n, _) = tokio::time::timeout(wait, raw.recv_from(&mut buf))
                .await
                .unwrap()
                .unwrap();
            assert!(n <= MAX_BATCH_BYTES, "{n} bytes");
            total += crate::frame::scan_datagram(&buf[..n]).count();
        }
        assert_eq!(total, 200);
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

    #[tokio::test]
    async fn a_spray_of_newcomers_never_evicts_an_established_peer() {
        let mut link = Link::bind(cfg(1)).await.unwrap();
        let mut other = Link::bind(cfg(2)).await.unwrap();
        let frame = other.encode(&heartbeat());
        let gcs: SocketAddr = "127.0.0.1:14550".parse().unwrap();
        let t0 = Instant::now();
        for s in 0..4 {
            link.decode(&frame, gcs, t0 + Duration::from_secs(s));
        }
        let t = t0 + Duration::from_secs(3);
        assert!(link.peers()[0].is_established(t));
        for port in 0..20_000u32 {
            let from: SocketAddr =
                format!("127.0.0.{}:{}", 2 + port / 60_000, 1024 + port % 60_000)
                    .parse()
                    .unwrap();
            link.decode(&frame, from, t + Duration::from_micros(port as u64 * 50));
        }
        assert_eq!(link.peers().len(), 4, "bounded");
        assert!(
            link.peers().iter().any(|p| p.addr == gcs),
            "the established GCS stays"
        );
        // A table full of established peers refuses newcomers rather than evict one.
        let mut full = Link::bind(LinkConfig {
            max_peers: 1,
            ..cfg(1)
        })
        .await
        .unwrap();
        for s in 0..4 {
            full.decode(&frame, gcs, t0 + Duration::from_secs(s));
        }
        full.decode(&frame, "127.0.0.1:9999".parse().unwrap(), t);
        assert_eq!(full.peers()[0].addr, gcs);
        assert_eq!(full.stats().peers_refused, 1);
        // ... until it falls silent.
        full.decode(
            &frame,
            "127.0.0.1:9999".parse().unwrap(),
            t + LIVELY_WITHIN * 2,
        );
        assert_eq!(full.peers()[0].addr.port(), 9999);
    }

    #[tokio::test]
    async fn undecodable_commands_are_queued_with_their_id_and_target() {
        let mut link = Link::bind(cfg(1)).await.unwrap();
        let mut raw = [0u8; 33];
        raw[28..30].copy_from_slice(&42424u16.to_le_bytes());
        raw[30] = 1;
        raw[31] = 1;
        let h = MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 0,
        };
        let from: SocketAddr = "127.0.0.1:9".parse().unwrap();
        let got = link.decode(&crate::frame::encode_v2(h, 76, &raw), from, Instant::now());
        assert!(got.is_empty());
        let u = link.take_unknown_commands();
        assert_eq!(
            u,
            vec![UnknownCommand {
                from,
                sender: (255, 190),
                command: 42424,
                target: (1, 1)
            }]
        );
        assert!(link.take_unknown_commands().is_empty());
        assert_eq!(link.stats().bad_frames, 1);
    }
}
