//! MAVLink 2 message signing (<https://mavlink.io/en/guide/message_signing.html>), both ways.
//!
//! The key is 32 bytes, kept in a file as 64 hexadecimal characters (`--signing-key FILE`).
//! Outgoing frames are signed: the signed flag set, a 13-byte signature (link id, 48-bit
//! timestamp in 10 µs since 2015-01-01, the first 6 bytes of SHA-256 over key, frame and those).
//!
//! The timestamps, as the specification asks and as pymavlink, PX4, ArduPilot and MAVSDK check
//! them (this module is the one place that applies the rule, on both binaries):
//! - **ours** strictly increase on our stream (link id, our system, our component): each frame
//!   takes `max(wall clock, last + 1, newest accepted)`, so frames sent in one wake-up never
//!   share a timestamp and we are never behind the wall clock nor behind a peer that is ahead;
//!   [`Signing::restore`] starts from a timestamp kept across a restart;
//! - **theirs**: a frame is accepted only with a valid signature and a timestamp greater than
//!   the last one accepted on its (link id, system, component) stream; a new stream may start
//!   at most one minute behind the newest timestamp seen. So a replayed frame, a reordered
//!   (overtaken) one and a stale one are rejected, and only a frame with a valid signature moves
//!   a stream's timestamp (a forged one cannot lock a stream).
//!
//! Unsigned frames are rejected except RADIO_STATUS (109), the one message the signing spec
//! expects an application may take unsigned: SiK-type radios inject it into the link unsigned,
//! and it commands nothing. MAVLink 1 frames cannot be signed and are rejected.
//!
//! `mavlink`'s raw frame does the cryptography (`calculate_signature`, SHA-256); the timestamps,
//! the stream table, the choice of unsigned messages to accept, counting what is rejected and
//! why, and signing frames we build ourselves (the raw COMMAND_ACK) are ours.

use crate::wire::{RawFrame, IFLAG_SIGNED, SIGNATURE_LEN};
use crate::Error;
use mavlink::dialects::common::MavMessage;
use mavlink::{MAVLinkV2MessageRaw, MavHeader, Message};
use std::collections::HashMap;
use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

/// The raw frame buffer of `mavlink` (its largest frame).
const FRAME_BUF: usize = mavlink::consts::MAX_FRAME_SIZE;

/// RADIO_STATUS: accepted unsigned (radios inject it).
pub const ACCEPTED_UNSIGNED: [u32; 1] = [109];

/// A new stream may start this far behind the newest timestamp seen (one minute), 10 µs.
pub const NEW_STREAM_WINDOW: u64 = 60 * 100_000;

/// Streams remembered at most (each needs the key to enter); past it the stalest is forgotten.
pub const MAX_STREAMS: usize = 256;

/// 2015-01-01T00:00:00Z, the signing epoch, s since the Unix epoch.
const SIGNING_EPOCH_S: u64 = 1_420_070_400;

/// The wall clock as a signing timestamp: 10 µs since 2015-01-01 (0 before that).
pub fn wall_timestamp() -> u64 {
    let us = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros());
    (us.saturating_sub(u128::from(SIGNING_EPOCH_S) * 1_000_000) / 10) as u64 & 0xffff_ffff_ffff
}

/// A 32-byte signing key.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey(pub [u8; 32]);

impl std::fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SigningKey(..)")
    }
}

impl SigningKey {
    /// Parses 64 hexadecimal characters (surrounding whitespace ignored).
    pub fn from_hex(text: &str) -> Result<Self, Error> {
        let t = text.trim();
        if t.len() != 64 || !t.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(Error::SigningKey(format!(
                "expected 64 hexadecimal characters (32 bytes), got {} characters",
                t.len()
            )));
        }
        let mut key = [0u8; 32];
        for (i, k) in key.iter_mut().enumerate() {
            *k = u8::from_str_radix(&t[2 * i..2 * i + 2], 16).expect("checked hex");
        }
        Ok(Self(key))
    }

    /// Reads a key file.
    pub fn load(path: &Path) -> Result<Self, Error> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::io(format!("read {}", path.display()), e))?;
        Self::from_hex(&text).map_err(|e| Error::SigningKey(format!("{}: {e}", path.display())))
    }
}

/// What signing made of a received frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Signed, valid, new: accept.
    Accepted,
    /// Unsigned but one of [`ACCEPTED_UNSIGNED`]: accept.
    AcceptedUnsigned,
    /// Unsigned (or MAVLink 1): reject.
    Unsigned,
    /// A bad signature, or a replayed or stale timestamp: reject.
    BadSignature,
}

/// Counts of frames signing rejected.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SigningStats {
    /// Unsigned frames rejected.
    pub unsigned: u64,
    /// Frames with a bad signature, or replayed or stale.
    pub bad: u64,
}

impl SigningStats {
    /// Everything rejected.
    pub fn total(&self) -> u64 {
        self.unsigned + self.bad
    }
}

/// Reports of signing rejections at most once per [`REJECT_REPORT_PERIOD`] (a flood of
/// unsigned or forged frames costs one log line a second, on both binaries).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RejectReports {
    reported: SigningStats,
    at: Option<std::time::Instant>,
}

/// Signing rejections are reported at most this often.
pub const REJECT_REPORT_PERIOD: std::time::Duration = std::time::Duration::from_secs(1);

impl RejectReports {
    /// What was rejected since the last report, if something was and a report is due at `now`.
    pub fn due(&mut self, stats: SigningStats, now: std::time::Instant) -> Option<SigningStats> {
        if stats.total() <= self.reported.total()
            || self
                .at
                .is_some_and(|t| now.saturating_duration_since(t) < REJECT_REPORT_PERIOD)
        {
            return None;
        }
        let new = SigningStats {
            unsigned: stats.unsigned - self.reported.unsigned,
            bad: stats.bad - self.reported.bad,
        };
        self.reported = stats;
        self.at = Some(now);
        Some(new)
    }
}

/// A stream of signed frames: (link id, system, component).
pub type StreamKey = (u8, u8, u8);

/// Signing state of one link: the key, our link id and timestamps, the stream table.
pub struct Signing {
    key: SigningKey,
    link_id: u8,
    /// The timestamp of our last signed frame (0 before the first).
    last_sent: u64,
    /// The newest timestamp seen: ours, or one accepted from a peer.
    newest: u64,
    /// The last timestamp accepted on each stream.
    streams: HashMap<StreamKey, u64>,
    /// What was rejected so far.
    pub stats: SigningStats,
}

impl std::fmt::Debug for Signing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Signing({:?}, last sent {})", self.stats, self.last_sent)
    }
}

impl Signing {
    /// Signing with `key`, our frames on `link_id`.
    pub fn new(key: &SigningKey, link_id: u8) -> Self {
        Self {
            key: key.clone(),
            link_id,
            last_sent: 0,
            newest: 0,
            streams: HashMap::new(),
            stats: SigningStats::default(),
        }
    }

    /// Our next frames are stamped after `timestamp` (one kept from before a restart): never
    /// again a timestamp at or below it.
    pub fn restore(&mut self, timestamp: u64) {
        self.last_sent = self.last_sent.max(timestamp);
        self.newest = self.newest.max(timestamp);
    }

    /// The timestamp of our last signed frame (0 before the first), 10 µs since 2015.
    pub fn last_sent(&self) -> u64 {
        self.last_sent
    }

    /// The timestamp for our next frame at wall time `wall`: after the last one, not behind
    /// the wall clock, not behind the newest seen.
    fn next_timestamp(&mut self, wall: u64) -> u64 {
        let t = wall.max(self.last_sent + 1).max(self.newest);
        self.last_sent = t;
        self.newest = t;
        t
    }

    /// Fills in the signature of `raw` (signed flag set, checksum valid) at wall time `wall`.
    fn sign_raw(&mut self, raw: &mut MAVLinkV2MessageRaw, wall: u64) {
        let t = self.next_timestamp(wall);
        *raw.signature_link_id_mut() = self.link_id;
        raw.signature_timestamp_bytes_mut()
            .copy_from_slice(&t.to_le_bytes()[..6]);
        let mut value = [0u8; 6];
        raw.calculate_signature(&self.key.0, &mut value);
        raw.signature_value_mut().copy_from_slice(&value);
    }

    /// One signed MAVLink 2 frame of `message` from `header`.
    pub fn encode(&mut self, header: MavHeader, message: &MavMessage) -> Vec<u8> {
        self.encode_at(header, message, wall_timestamp())
    }

    /// [`Self::encode`] at wall time `wall` (a signing timestamp; for tests).
    pub fn encode_at(&mut self, header: MavHeader, message: &MavMessage, wall: u64) -> Vec<u8> {
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.serialize_message_for_signing(header, message);
        self.sign_raw(&mut raw, wall);
        raw.raw_bytes().to_vec()
    }

    /// Signs a MAVLink 2 frame we built ourselves (unsigned, valid checksum): sets the signed
    /// flag, recomputes the checksum, appends the signature.
    pub fn sign_frame(&mut self, frame: &[u8]) -> Vec<u8> {
        let mut buf = [0u8; FRAME_BUF];
        let n = frame.len().min(FRAME_BUF - SIGNATURE_LEN);
        buf[..n].copy_from_slice(&frame[..n]);
        buf[2] |= IFLAG_SIGNED;
        let crc_at = n - 2;
        let id = u32::from_le_bytes([buf[7], buf[8], buf[9], 0]);
        let crc = mavlink::calculate_crc(&buf[1..crc_at], MavMessage::extra_crc(id));
        buf[crc_at..crc_at + 2].copy_from_slice(&crc.to_le_bytes());
        let mut raw = MAVLinkV2MessageRaw::from_bytes_unparsed(buf);
        self.sign_raw(&mut raw, wall_timestamp());
        raw.raw_bytes().to_vec()
    }

    /// Checks a received frame, counting what is rejected.
    pub fn verify(&mut self, frame: &RawFrame) -> Verdict {
        let verdict = if !frame.is_signed() {
            if ACCEPTED_UNSIGNED.contains(&frame.message_id) {
                Verdict::AcceptedUnsigned
            } else {
                Verdict::Unsigned
            }
        } else if self.verify_signed(frame) {
            Verdict::Accepted
        } else {
            Verdict::BadSignature
        };
        match verdict {
            Verdict::Unsigned => self.stats.unsigned += 1,
            Verdict::BadSignature => self.stats.bad += 1,
            Verdict::Accepted | Verdict::AcceptedUnsigned => {}
        }
        verdict
    }

    /// A signed frame: a timestamp newer than its stream's (or, for a new stream, within a
    /// minute of the newest seen), and a valid signature; only then is the stream moved on.
    fn verify_signed(&mut self, frame: &RawFrame) -> bool {
        let mut buf = [0u8; FRAME_BUF];
        let n = frame.bytes.len().min(FRAME_BUF);
        buf[..n].copy_from_slice(&frame.bytes[..n]);
        let raw = MAVLinkV2MessageRaw::from_bytes_unparsed(buf);
        let t = raw.signature_timestamp();
        let stream = (
            raw.signature_link_id(),
            (raw.system_id() & 0xff) as u8,
            raw.component_id(),
        );
        match self.streams.get(&stream) {
            Some(&last) if t <= last => return false,
            Some(_) => {}
            None if t + NEW_STREAM_WINDOW < self.newest => return false,
            None => {}
        }
        let mut value = [0u8; 6];
        raw.calculate_signature(&self.key.0, &mut value);
        if value != raw.signature_value() {
            return false;
        }
        if self.streams.len() >= MAX_STREAMS && !self.streams.contains_key(&stream) {
            if let Some(stalest) = self
                .streams
                .iter()
                .min_by_key(|(_, t)| **t)
                .map(|(k, _)| *k)
            {
                self.streams.remove(&stalest);
            }
        }
        self.streams.insert(stream, t);
        self.newest = self.newest.max(t);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::{scan_datagram, Item};

    const KEY: &str = "000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1f";

    fn header(seq: u8) -> MavHeader {
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: seq,
        }
    }

    fn first(d: &[u8]) -> RawFrame<'_> {
        match scan_datagram(d).next() {
            Some(Item::Frame(f)) => f,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn keys_are_64_hex_characters() {
        assert_eq!(SigningKey::from_hex(KEY).unwrap().0[31], 0x1f);
        assert!(SigningKey::from_hex(&KEY[..62]).is_err());
        assert!(SigningKey::from_hex(&KEY.replace('0', "g")).is_err());
        assert_eq!(SigningKey::from_hex(&format!("  {KEY}\n")).unwrap().0[1], 1);
    }

    #[test]
    fn signed_frames_verify_once_and_replays_and_other_keys_do_not() {
        let key = SigningKey::from_hex(KEY).unwrap();
        let mut tx = Signing::new(&key, 1);
        let mut rx = Signing::new(&key, 0);
        let hb = crate::peer::heartbeat(mavlink::dialects::common::MavType::MAV_TYPE_GCS);
        let a = tx.encode(header(0), &hb);
        let b = tx.encode(header(1), &hb);
        assert_eq!(
            first(&a).decode().unwrap(),
            hb,
            "the crate decodes a signed frame"
        );
        assert!(first(&a).is_signed());
        assert_eq!(rx.verify(&first(&a)), Verdict::Accepted);
        assert_eq!(rx.verify(&first(&a)), Verdict::BadSignature, "a replay");
        assert_eq!(rx.verify(&first(&b)), Verdict::Accepted, "newer timestamp");
        let mut other = Signing::new(&SigningKey([7; 32]), 1);
        let c = other.encode(header(2), &hb);
        assert_eq!(rx.verify(&first(&c)), Verdict::BadSignature, "another key");
        let mut tampered = tx.encode(header(3), &hb);
        tampered[12] ^= 1; // a payload byte: the checksum fails first
        assert!(matches!(
            scan_datagram(&tampered).next(),
            Some(Item::Rejected { .. })
        ));
        let mut plain = Vec::new();
        mavlink::write_v2_msg(&mut plain, header(4), &hb).unwrap();
        assert_eq!(rx.verify(&first(&plain)), Verdict::Unsigned);
        assert_eq!(
            rx.stats,
            SigningStats {
                unsigned: 1,
                bad: 2
            }
        );
    }

    #[test]
    fn frames_we_build_ourselves_are_signed_too_and_radio_status_may_come_unsigned() {
        let key = SigningKey::from_hex(KEY).unwrap();
        let mut tx = Signing::new(&key, 1);
        let mut rx = Signing::new(&key, 0);
        let ack = crate::wire::command_ack(header(0), 65000, 3, (1, 1));
        let signed = tx.sign_frame(&ack);
        let f = first(&signed);
        assert!(f.is_signed());
        assert_eq!(crate::wire::command_of(&f), None);
        assert_eq!(&f.payload[..2], &65000u16.to_le_bytes());
        assert_eq!(rx.verify(&f), Verdict::Accepted);
        let radio = crate::wire::encode_v2(header(1), 109, &[1, 2, 3, 4, 5, 6, 7, 8, 9]);
        assert_eq!(rx.verify(&first(&radio)), Verdict::AcceptedUnsigned);
    }

    fn stamp(frame: &[u8]) -> (u8, u64) {
        let sig = &frame[frame.len() - SIGNATURE_LEN..];
        let mut t = [0u8; 8];
        t[..6].copy_from_slice(&sig[1..7]);
        (sig[0], u64::from_le_bytes(t))
    }

    #[test]
    fn our_timestamps_strictly_increase_when_the_clock_stands_still_and_never_lag_it() {
        let key = SigningKey::from_hex(KEY).unwrap();
        let mut tx = Signing::new(&key, 3);
        let hb = crate::peer::heartbeat(mavlink::dialects::common::MavType::MAV_TYPE_GCS);
        let wall = 500_000_000_000;
        // A burst in one wake-up, the clock not moving: +1 each.
        let burst: Vec<u64> = (0..5)
            .map(|k| stamp(&tx.encode_at(header(k), &hb, wall)).1)
            .collect();
        assert_eq!(burst, (wall..wall + 5).collect::<Vec<_>>());
        // The clock jumps ahead: we follow it; it goes back: we keep going up.
        assert_eq!(
            stamp(&tx.encode_at(header(5), &hb, wall + 1000)).1,
            wall + 1000
        );
        assert_eq!(
            stamp(&tx.encode_at(header(6), &hb, wall - 1000)).1,
            wall + 1001
        );
        assert_eq!(
            stamp(&tx.encode_at(header(7), &hb, wall)).0,
            3,
            "our link id"
        );
        // Frames we build ourselves are on the same stream.
        // They take the real clock's time (it is past `wall`), read between two readings of
        // it: a 10 µs tick may fall between the frame's reading and ours.
        let ack = crate::wire::command_ack(header(8), 400, 0, (1, 1));
        let before = wall_timestamp();
        let signed = stamp(&tx.sign_frame(&ack)).1;
        let after = wall_timestamp();
        assert!(
            signed > wall + 1002 && (before..=after).contains(&signed),
            "{before} <= {signed} <= {after}"
        );
        // The real clock: now, in 10 µs since 2015 (past 3.6e12 from 2026 on).
        let before = wall_timestamp();
        let now = stamp(&Signing::new(&key, 0).encode(header(0), &hb)).1;
        assert!(
            (before..=wall_timestamp()).contains(&now) && now > 3_600_000_000_000,
            "{before} <= {now}"
        );
    }

    #[test]
    fn a_restored_timestamp_is_never_used_again_even_with_the_clock_behind_it() {
        let key = SigningKey::from_hex(KEY).unwrap();
        let hb = crate::peer::heartbeat(mavlink::dialects::common::MavType::MAV_TYPE_GCS);
        let kept = wall_timestamp() + 10 * NEW_STREAM_WINDOW; // sent ahead of the clock
        let mut tx = Signing::new(&key, 0);
        tx.restore(kept);
        let t = stamp(&tx.encode(header(0), &hb)).1;
        assert_eq!(t, kept + 1);
        assert_eq!(tx.last_sent(), kept + 1);
        tx.restore(5); // an older one changes nothing
        assert_eq!(stamp(&tx.encode(header(1), &hb)).1, kept + 2);
    }

    #[test]
    fn replayed_reordered_stale_and_forged_frames_are_rejected_and_move_no_stream() {
        let key = SigningKey::from_hex(KEY).unwrap();
        let hb = crate::peer::heartbeat(mavlink::dialects::common::MavType::MAV_TYPE_GCS);
        let wall = wall_timestamp();
        let mut tx = Signing::new(&key, 1);
        let mut rx = Signing::new(&key, 0);
        let frames: Vec<Vec<u8>> = (0..4).map(|k| tx.encode_at(header(k), &hb, wall)).collect();
        assert_eq!(rx.verify(&first(&frames[0])), Verdict::Accepted);
        assert_eq!(rx.verify(&first(&frames[2])), Verdict::Accepted);
        assert_eq!(
            rx.verify(&first(&frames[1])),
            Verdict::BadSignature,
            "overtaken"
        );
        assert_eq!(
            rx.verify(&first(&frames[2])),
            Verdict::BadSignature,
            "replayed"
        );
        // A forged frame far ahead on the same stream: rejected, and the stream not moved.
        let mut forger = Signing::new(&SigningKey([9; 32]), 1);
        let forged = forger.encode_at(header(9), &hb, wall + 1_000_000);
        assert_eq!(rx.verify(&first(&forged)), Verdict::BadSignature);
        assert_eq!(
            rx.verify(&first(&frames[3])),
            Verdict::Accepted,
            "not locked out"
        );
        // Another stream (link 2) starting more than a minute back: stale.
        let mut old = Signing::new(&key, 2);
        let stale = old.encode_at(header(0), &hb, wall - NEW_STREAM_WINDOW - 10);
        assert_eq!(
            rx.verify(&first(&stale)),
            Verdict::BadSignature,
            "stale new stream"
        );
        let mut recent = Signing::new(&key, 2);
        let fresh = recent.encode_at(header(0), &hb, wall - NEW_STREAM_WINDOW + 10);
        assert_eq!(
            rx.verify(&first(&fresh)),
            Verdict::Accepted,
            "within the minute"
        );
        assert_eq!(rx.stats.bad, 4);
    }

    #[test]
    fn the_stream_table_is_bounded() {
        let key = SigningKey::from_hex(KEY).unwrap();
        let hb = crate::peer::heartbeat(mavlink::dialects::common::MavType::MAV_TYPE_GCS);
        let mut rx = Signing::new(&key, 0);
        let wall = wall_timestamp();
        for k in 0..(MAX_STREAMS as u32 + 50) {
            let mut tx = Signing::new(&key, (k % 250) as u8);
            let h = MavHeader {
                system_id: 1 + k / 250,
                component_id: 1,
                sequence: 0,
            };
            let f = tx.encode_at(h, &hb, wall + u64::from(k));
            assert_eq!(rx.verify(&first(&f)), Verdict::Accepted);
        }
        assert_eq!(rx.streams.len(), MAX_STREAMS);
    }

    #[test]
    fn rejections_are_reported_at_most_once_a_second_with_what_came_since() {
        let t0 = std::time::Instant::now();
        let mut r = RejectReports::default();
        let s = |unsigned, bad| SigningStats { unsigned, bad };
        assert_eq!(r.due(s(0, 0), t0), None, "nothing rejected");
        assert_eq!(r.due(s(3, 1), t0), Some(s(3, 1)), "the first at once");
        let ms = std::time::Duration::from_millis;
        assert_eq!(r.due(s(500, 1), t0 + ms(500)), None, "a flood: held");
        assert_eq!(r.due(s(900, 7), t0 + ms(1000)), Some(s(897, 6)));
        assert_eq!(r.due(s(900, 7), t0 + ms(5000)), None, "nothing new");
    }
}
