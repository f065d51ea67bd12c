//! The MAVLink link: a tokio UDP socket we own, the `mavlink` crate as the codec, and a peer
//! table.
//!
//! `mavlink`'s own `udpin` connection answers only the last peer it heard (DESIGN.md,
//! pitfalls); here every peer that sent a valid frame is answered, plus the configured remotes.
//! Reads MAVLink 1 and 2 with our own scanner ([`crate::wire`]: nothing inside a frame that
//! fails its checksum is ever read), sends MAVLink 2. A bad datagram is counted and dropped;
//! receiving never fails.
//!
//! The peer table ([`PeerTable`], socket-free, its policy unit-tested there) is bounded and
//! newcomers never push out established peers or remotes: a spray of spoofed sources churns only
//! among themselves.
//!
//! | file | concern |
//! |---|---|
//! | `mod.rs` | the socket, the configuration, counters, what a received frame is |
//! | `peers.rs` | [`PeerTable`]: who is remembered and who may be replaced |
//! | `receive.rs` | receiving: bursts, lockstep spinning, decoding into [`Received`] |
//! | `send.rs` | sending: headers, batches, signing, the `.tlog` |
//! | `spin.rs` | how long a lockstep peer polls awake for its answer |
//! | `resend.rs` | when a lockstep peer sends its setpoint again: a timer on the round trip |

use crate::tlog::Tlog;
use crate::wire::{self, Item};
use crate::Error;
use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, MavlinkVersion};
use std::net::SocketAddr;
use std::time::Instant;
use tokio::net::UdpSocket;

mod peers;
mod receive;
pub mod resend;
mod send;
pub mod spin;

pub use peers::{
    Noted, Peer, PeerTable, ESTABLISHED_AFTER, GREETINGS_PER_SECOND, LIVELY_WITHIN,
    YOUNG_AFTER_DATAGRAMS, YOUNG_LAPSE,
};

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
/// Greetings waiting for [`Link::take_greetings`] at most (a link nobody takes them from, the
/// offboard's, keeps no more).
pub const MAX_PENDING_GREETINGS: usize = 64;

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
    /// Newcomers the peer table said to greet ([`PeerTable::greet`]).
    pub greetings: u64,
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
    peers: PeerTable,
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
    /// Newcomers to greet, since [`Self::take_greetings`] last took them.
    greetings: Vec<SocketAddr>,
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
            peers: PeerTable::new(config.max_peers),
            config,
            sequence: 0,
            stats: LinkStats::default(),
            rx: vec![0; MAX_DATAGRAM],
            tlog: None,
            unknown_commands: Vec::new(),
            signing: None,
            batch: None,
            tx: Vec::with_capacity(MAX_FRAME),
            greetings: Vec::new(),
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

    /// Our signed frames are stamped after `timestamp` from now on (one kept across a restart).
    pub fn restore_signing(&mut self, timestamp: u64) {
        if let Some(s) = &mut self.signing {
            s.restore(timestamp);
        }
    }

    /// The timestamp of our last signed frame (`None` when signing is off).
    pub fn signing_last_sent(&self) -> Option<u64> {
        self.signing.as_ref().map(|s| s.last_sent())
    }

    /// What signing has rejected so far (`None` when signing is off).
    pub fn signing_stats(&self) -> Option<crate::signing::SigningStats> {
        self.signing.as_ref().map(|s| s.stats)
    }

    /// The undecodable commands received since the last call (to be answered UNSUPPORTED).
    pub fn take_unknown_commands(&mut self) -> Vec<UnknownCommand> {
        std::mem::take(&mut self.unknown_commands)
    }

    /// The newcomers to greet since the last call (at most [`MAX_PENDING_GREETINGS`]; the peer
    /// table's bucket allows [`GREETINGS_PER_SECOND`]), moved into `out`.
    pub fn take_greetings(&mut self, out: &mut Vec<SocketAddr>) {
        out.clear();
        out.append(&mut self.greetings);
    }

    /// Peers heard from so far.
    pub fn peers(&self) -> &[Peer] {
        self.peers.as_slice()
    }

    /// Our system id.
    pub fn system_id(&self) -> u8 {
        self.config.system_id
    }
}

#[cfg(test)]
mod tests;
