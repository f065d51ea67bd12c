//! MAVLink 2 message signing (<https://mavlink.io/en/guide/message_signing.html>), both ways.
//!
//! The key is 32 bytes, kept in a file as 64 hexadecimal characters (`--signing-key FILE`).
//! Outgoing frames are signed: the signed flag set, a 13-byte signature (link id, 48-bit
//! timestamp in 10 µs since 2015-01-01, the first 6 bytes of SHA-256 over key, frame and those).
//! Incoming frames are accepted only with a valid signature and a timestamp newer than the last
//! one seen for their (link id, system, component) stream; a new stream may start at most one
//! minute before the newest timestamp seen (replays and stale frames are rejected).
//!
//! Unsigned frames are rejected except RADIO_STATUS (109), the one message the signing spec
//! expects an application may take unsigned: SiK-type radios inject it into the link unsigned,
//! and it commands nothing. MAVLink 1 frames cannot be signed and are rejected.
//!
//! `mavlink`'s `mav2-message-signing` feature does the cryptography and the replay table
//! (`SigningData`); what it does not do, and this module adds: the choice of unsigned messages to
//! accept (it has only all-or-nothing `allow_unsigned`), counting what is rejected and why,
//! signing frames we build ourselves (the raw COMMAND_ACK), loading the key from a file.

use crate::wire::{RawFrame, IFLAG_SIGNED, SIGNATURE_LEN};
use crate::Error;
use mavlink::dialects::common::MavMessage;
use mavlink::{MAVLinkV2MessageRaw, MavHeader, Message, SigningConfig, SigningData};
use std::path::Path;

/// The raw frame buffer of `mavlink` (its largest frame).
const FRAME_BUF: usize = mavlink::consts::MAX_FRAME_SIZE;

/// RADIO_STATUS: accepted unsigned (radios inject it).
pub const ACCEPTED_UNSIGNED: [u32; 1] = [109];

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

/// Signing state of one link: the key, our link id and timestamp, the replay table.
pub struct Signing {
    data: SigningData,
    /// What was rejected so far.
    pub stats: SigningStats,
}

impl std::fmt::Debug for Signing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Signing({:?})", self.stats)
    }
}

impl Signing {
    /// Signing with `key`, our frames on `link_id`.
    pub fn new(key: &SigningKey, link_id: u8) -> Self {
        Self {
            data: SigningData::from_config(SigningConfig::new(key.0, link_id, true, false)),
            stats: SigningStats::default(),
        }
    }

    /// One signed MAVLink 2 frame of `message` from `header`.
    pub fn encode(&self, header: MavHeader, message: &MavMessage) -> Vec<u8> {
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.serialize_message_for_signing(header, message);
        self.data.sign_message(&mut raw);
        raw.raw_bytes().to_vec()
    }

    /// Signs a MAVLink 2 frame we built ourselves (unsigned, valid checksum): sets the signed
    /// flag, recomputes the checksum, appends the signature.
    pub fn sign_frame(&self, frame: &[u8]) -> Vec<u8> {
        let mut buf = [0u8; FRAME_BUF];
        let n = frame.len().min(FRAME_BUF - SIGNATURE_LEN);
        buf[..n].copy_from_slice(&frame[..n]);
        buf[2] |= IFLAG_SIGNED;
        let crc_at = n - 2;
        let id = u32::from_le_bytes([buf[7], buf[8], buf[9], 0]);
        let crc = mavlink::calculate_crc(&buf[1..crc_at], MavMessage::extra_crc(id));
        buf[crc_at..crc_at + 2].copy_from_slice(&crc.to_le_bytes());
        let mut raw = MAVLinkV2MessageRaw::from_bytes_unparsed(buf);
        self.data.sign_message(&mut raw);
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
        } else {
            let mut buf = [0u8; FRAME_BUF];
            let n = frame.bytes.len().min(FRAME_BUF);
            buf[..n].copy_from_slice(&frame.bytes[..n]);
            if self
                .data
                .verify_signature(&MAVLinkV2MessageRaw::from_bytes_unparsed(buf))
            {
                Verdict::Accepted
            } else {
                Verdict::BadSignature
            }
        };
        match verdict {
            Verdict::Unsigned => self.stats.unsigned += 1,
            Verdict::BadSignature => self.stats.bad += 1,
            Verdict::Accepted | Verdict::AcceptedUnsigned => {}
        }
        verdict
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
        let tx = Signing::new(&key, 1);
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
        let other = Signing::new(&SigningKey([7; 32]), 1);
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
        let tx = Signing::new(&key, 1);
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
}
