//! Log streaming (MAV_CMD_LOGGING_START / LOGGING_STOP, LOGGING_DATA, LOGGING_DATA_ACKED,
//! LOGGING_ACK), as PX4's MAVLink log backend streams a ULog: a log of its own from the start
//! (header, definitions, then samples), cut into pieces of 249 bytes that say where their first
//! ULog message begins (255: none), numbered by a 16-bit sequence. The definitions go reliably,
//! one LOGGING_DATA_ACKED at a time, sent again every 50 ms until acknowledged and given up
//! after 50 tries (PX4's `ulog_stream_ack`); the samples follow as LOGGING_DATA, unacknowledged
//! (a client sees a gap in the sequence and waits for the next message start). No I/O, no
//! clock: the caller says what time it is.

use crate::ulog::{topics::Snapshot, FlightLog, LogInfo};
use mavlink::dialects::common::{LOGGING_DATA_ACKED_DATA, LOGGING_DATA_DATA};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// Bytes a LOGGING_DATA carries.
pub const PIECE: usize = 249;
/// A reliable piece is sent again after this without its LOGGING_ACK (PX4's ACK_TIMEOUT).
pub const ACK_TIMEOUT: Duration = Duration::from_millis(50);
/// ... at most this many times (PX4's ACK_MAX_TRIES).
pub const ACK_MAX_TRIES: u32 = 50;
/// Bytes waiting beyond this are dropped, oldest first, to the next message start (a client
/// that cannot keep up sees a gap, as on PX4).
pub const MAX_PENDING: usize = 4 << 20;

/// What to send.
#[derive(Debug, Clone, PartialEq)]
pub enum Piece {
    /// A reliable piece (the definitions).
    Acked(LOGGING_DATA_ACKED_DATA),
    /// A piece of samples.
    Data(LOGGING_DATA_DATA),
}

/// One log stream to one client.
#[derive(Debug)]
pub struct LogStream {
    log: FlightLog,
    /// Bytes not sent yet, and the offset (from the stream's start) of the first.
    pending: VecDeque<u8>,
    sent: usize,
    /// Offsets of the message starts not sent yet.
    starts: VecDeque<usize>,
    /// The definitions end here: bytes before go reliably.
    reliable_until: usize,
    sequence: u16,
    /// The reliable piece waiting for its acknowledgment: when it was last sent, how often.
    waiting: Option<(LOGGING_DATA_ACKED_DATA, Instant, u32)>,
    target: (u8, u8),
    failed: bool,
    /// [`MAX_PENDING`] (smaller in tests).
    max_pending: usize,
}

impl LogStream {
    /// A stream of a new log starting now, to the client `target` (system, component).
    pub fn start(s: &Snapshot, info: &LogInfo, target: (u8, u8)) -> Self {
        let mut stream = Self {
            log: FlightLog::start(s, info),
            pending: VecDeque::new(),
            sent: 0,
            starts: VecDeque::new(),
            reliable_until: 0,
            sequence: 0,
            waiting: None,
            target,
            failed: false,
            max_pending: MAX_PENDING,
        };
        stream.collect();
        stream.reliable_until = stream.sent + stream.pending.len();
        stream
    }

    fn collect(&mut self) {
        let (bytes, starts) = self.log.take_with_starts();
        let base = self.sent + self.pending.len();
        self.starts.extend(starts.into_iter().map(|s| base + s));
        self.pending.extend(bytes);
        // The definitions are never dropped: a client without them cannot read the rest.
        while self.pending.len() > self.max_pending && self.sent >= self.reliable_until {
            self.drop_to_next_start();
        }
    }

    /// Drops the oldest message still waiting (past the definitions) and marks the gap.
    fn drop_to_next_start(&mut self) {
        let first = self.sent;
        let next = self
            .starts
            .iter()
            .copied()
            .find(|&s| s > first && s >= self.reliable_until)
            .unwrap_or(first + self.pending.len());
        self.pending.drain(..next - first);
        self.sent = next;
        while self.starts.front().is_some_and(|&s| s < next) {
            self.starts.pop_front();
        }
        self.sequence = self.sequence.wrapping_add(1);
    }

    /// The samples due after a physics step.
    pub fn sample(&mut self, s: &Snapshot) {
        self.log.sample(s);
        self.collect();
    }

    /// A STATUSTEXT into the stream.
    pub fn text(&mut self, severity: u8, t: f64, text: &str) {
        self.log.text(severity, t, text);
        self.collect();
    }

    /// A LOGGING_ACK: the reliable piece `sequence` arrived.
    pub fn on_ack(&mut self, sequence: u16) {
        if self
            .waiting
            .as_ref()
            .is_some_and(|(p, _, _)| p.sequence == sequence)
        {
            self.waiting = None;
        }
    }

    /// Whether the client stopped acknowledging (the stream is over).
    pub fn failed(&self) -> bool {
        self.failed
    }

    /// The next piece: `len` bytes from the first waiting, and where its first message starts.
    fn cut(&mut self, len: usize) -> ([u8; PIECE], u8, u8) {
        let mut data = [0u8; PIECE];
        for (d, b) in data.iter_mut().zip(self.pending.drain(..len)) {
            *d = b;
        }
        let end = self.sent + len;
        let first = self
            .starts
            .iter()
            .find(|&&s| s >= self.sent && s < end)
            .map_or(255, |&s| (s - self.sent) as u8);
        while self.starts.front().is_some_and(|&s| s < end) {
            self.starts.pop_front();
        }
        self.sent = end;
        (data, len as u8, first)
    }

    /// Up to `budget` pieces at `now`: the reliable piece (again) while the definitions go,
    /// then the samples waiting.
    pub fn pump(&mut self, now: Instant, budget: usize) -> Vec<Piece> {
        let mut out = Vec::new();
        if self.failed {
            return out;
        }
        if let Some((piece, at, tries)) = &mut self.waiting {
            if now.duration_since(*at) >= ACK_TIMEOUT {
                if *tries >= ACK_MAX_TRIES {
                    self.failed = true;
                    return out;
                }
                *at = now;
                *tries += 1;
                out.push(Piece::Acked(piece.clone()));
            }
            return out;
        }
        if self.sent < self.reliable_until {
            let len = (self.reliable_until - self.sent).min(PIECE);
            let (data, length, first_message_offset) = self.cut(len);
            let piece = LOGGING_DATA_ACKED_DATA {
                sequence: self.next_sequence(),
                target_system: self.target.0,
                target_component: self.target.1,
                length,
                first_message_offset,
                data,
            };
            self.waiting = Some((piece.clone(), now, 1));
            out.push(Piece::Acked(piece));
            return out;
        }
        while out.len() < budget && !self.pending.is_empty() {
            let len = self.pending.len().min(PIECE);
            let (data, length, first_message_offset) = self.cut(len);
            out.push(Piece::Data(LOGGING_DATA_DATA {
                sequence: self.next_sequence(),
                target_system: self.target.0,
                target_component: self.target.1,
                length,
                first_message_offset,
                data,
            }));
        }
        out
    }

    fn next_sequence(&mut self) -> u16 {
        let s = self.sequence;
        self.sequence = self.sequence.wrapping_add(1);
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::home::Home;
    use crate::params::Settings;
    use crate::vehicle::Vehicle;

    fn snapshot(v: &Vehicle) -> Snapshot<'_> {
        Snapshot {
            vehicle: v,
            home: Home::default(),
        }
    }

    /// Reassembles pieces as MAVSDK does: the bytes in order, and each piece's range and the
    /// first message start it names (255: none).
    fn bytes_of(pieces: &[Piece]) -> (Vec<u8>, Vec<(usize, usize, u8)>) {
        let (mut out, mut named) = (Vec::new(), Vec::new());
        for p in pieces {
            let (data, len, first) = match p {
                Piece::Acked(a) => (a.data, a.length, a.first_message_offset),
                Piece::Data(d) => (d.data, d.length, d.first_message_offset),
            };
            named.push((out.len(), out.len() + usize::from(len), first));
            out.extend_from_slice(&data[..usize::from(len)]);
        }
        (out, named)
    }

    fn acked_sequence(p: &Piece) -> u16 {
        match p {
            Piece::Acked(a) => a.sequence,
            Piece::Data(_) => panic!("a reliable piece expected: {p:?}"),
        }
    }

    #[test]
    fn the_definitions_go_one_acknowledged_piece_at_a_time_then_the_samples_stream() {
        let mut v = Vehicle::new(Settings::default());
        let t0 = Instant::now();
        let mut s = LogStream::start(&snapshot(&v), &LogInfo::default(), (245, 190));
        let mut pieces = Vec::new();
        let mut now = t0;
        // The reliable phase: each piece waits for its ack.
        loop {
            let out = s.pump(now, 100);
            if out.is_empty() {
                break;
            }
            if let Piece::Data(_) = out[0] {
                pieces.extend(out);
                break;
            }
            assert_eq!(out.len(), 1, "one reliable piece at a time");
            assert!(s.pump(now, 100).is_empty(), "nothing more before the ack");
            s.on_ack(acked_sequence(&out[0]));
            pieces.extend(out);
            now += Duration::from_millis(1);
        }
        let reliable = pieces.len();
        assert!(reliable > 3, "the definitions take several pieces");
        for _ in 0..1000 {
            v.step(1e-3);
            s.sample(&snapshot(&v));
        }
        pieces.extend(s.pump(now, 10_000));
        assert!(pieces[reliable..]
            .iter()
            .all(|p| matches!(p, Piece::Data(_))));
        // In order, no gap, and the bytes are a ULog whose messages start where the pieces say.
        let seq: Vec<u16> = pieces
            .iter()
            .map(|p| match p {
                Piece::Acked(a) => a.sequence,
                Piece::Data(d) => d.sequence,
            })
            .collect();
        assert!(seq.windows(2).all(|w| w[1] == w[0] + 1), "{seq:?}");
        let (bytes, named) = bytes_of(&pieces);
        assert_eq!(&bytes[..7], b"ULog\x01\x12\x35");
        let mut starts = vec![0];
        let mut i = 16;
        while i < bytes.len() {
            starts.push(i);
            let n = usize::from(u16::from_le_bytes([bytes[i], bytes[i + 1]]));
            i += 3 + n;
        }
        assert_eq!(i, bytes.len(), "whole messages");
        // Each piece names the first message starting in it, or 255 when none does.
        for (a, b, first) in named {
            let want = starts
                .iter()
                .find(|&&t| t >= a && t < b)
                .map_or(255, |&t| (t - a) as u8);
            assert_eq!(first, want, "piece at {a}");
        }
        match &pieces[0] {
            Piece::Acked(a) => assert_eq!((a.target_system, a.target_component), (245, 190)),
            Piece::Data(_) => unreachable!(),
        }
    }

    #[test]
    fn an_unacknowledged_piece_is_sent_again_every_50_ms_and_given_up_after_50() {
        let v = Vehicle::new(Settings::default());
        let t0 = Instant::now();
        let mut s = LogStream::start(&snapshot(&v), &LogInfo::default(), (1, 1));
        let first = s.pump(t0, 10);
        assert!(s.pump(t0 + Duration::from_millis(49), 10).is_empty());
        let again = s.pump(t0 + ACK_TIMEOUT, 10);
        assert_eq!(again, first, "the same piece, the same sequence");
        let mut t = t0 + ACK_TIMEOUT;
        for _ in 0..ACK_MAX_TRIES {
            t += ACK_TIMEOUT;
            s.pump(t, 10);
        }
        assert!(s.failed());
        assert!(s.pump(t + ACK_TIMEOUT, 10).is_empty());
        // An acknowledgment of another piece changes nothing.
        let mut s = LogStream::start(&snapshot(&v), &LogInfo::default(), (1, 1));
        let p = s.pump(t0, 10);
        s.on_ack(acked_sequence(&p[0]).wrapping_add(7));
        assert_eq!(s.pump(t0 + ACK_TIMEOUT, 10), p);
    }

    #[test]
    fn a_client_that_cannot_keep_up_sees_a_gap_that_ends_at_a_message_start() {
        let mut v = Vehicle::new(Settings::default());
        let t0 = Instant::now();
        let mut s = LogStream::start(&snapshot(&v), &LogInfo::default(), (1, 1));
        loop {
            let out = s.pump(t0, 1);
            match out.first() {
                Some(Piece::Acked(a)) => s.on_ack(a.sequence),
                _ => break,
            }
        }
        let before = s.sequence;
        // Three times what may wait, none of it sent.
        s.max_pending = 20_000;
        v.arm().unwrap();
        let mut made = 0;
        while made < 60_000 {
            v.step(1e-3);
            let n = s.pending.len();
            s.sample(&snapshot(&v));
            made += s.pending.len().saturating_sub(n);
            assert!(s.pending.len() <= 20_000);
        }
        assert!(s.sequence != before, "the drop moved the sequence on");
        // What is sent next begins at a message start.
        let p = s.pump(t0, 1);
        match &p[0] {
            Piece::Data(d) => assert_eq!(d.first_message_offset, 0),
            Piece::Acked(_) => panic!("samples expected"),
        }
    }
}
