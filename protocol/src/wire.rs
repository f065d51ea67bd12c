//! MAVLink frames out of bytes: our own scanner, so that a rejected frame never yields a frame
//! hidden inside it.
//!
//! rust-mavlink's reader re-scans the bytes of a frame whose checksum fails, one byte after its
//! start marker (its maintainers added that backtracking for serial links; a later proposal
//! argues against it): a valid frame carried in the payload of a corrupted one is then decoded and
//! obeyed. The MAVLink C library's byte parser never re-reads a rejected frame's bytes. Here:
//!
//! - **Datagrams** ([`Framing::Datagram`], UDP): a datagram holds whole frames, so a candidate
//!   whose declared length runs past the datagram's end was never a frame (its marker byte is
//!   skipped and scanning goes on); a whole candidate whose checksum fails is a corrupted frame
//!   and all of its bytes are skipped.
//! - **Byte streams** ([`Framing::Stream`], serial, TCP): a corrupted frame and a marker byte
//!   that is noise look alike. A candidate that fails its checksum is taken as a corrupted frame
//!   and skipped whole when the byte right after it is another start marker or it ends exactly at
//!   the end of what has arrived (the resynchronisation rule MAVLink's maintainers settled on);
//!   otherwise its marker was noise and scanning resumes at the next byte. A frame hidden in a corrupted one that is followed by
//!   another frame is therefore never found, and the stream re-synchronises on the first frame
//!   boundary after noise. The price: noise that happens to declare a length ending on a marker
//!   byte (about 2 in 256) hides the frame after it.
//!
//! A frame is accepted on its checksum (with the message's CRC_EXTRA); ids the dialect does not
//! know cannot be checked and are skipped whole like a corrupted frame. Pure: no I/O.

use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, MavlinkVersion, Message};

/// MAVLink 1 start marker.
pub const STX_V1: u8 = 0xFE;
/// MAVLink 2 start marker.
pub const STX_V2: u8 = 0xFD;
/// MAVLink 2 incompatibility flag: the frame carries a 13-byte signature.
pub const IFLAG_SIGNED: u8 = 0x01;
/// Size of a MAVLink 2 signature (link id, 48-bit timestamp, 48-bit signature).
pub const SIGNATURE_LEN: usize = 13;

/// How frames are delimited on the link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Framing {
    /// Each datagram holds whole frames (UDP).
    Datagram,
    /// A byte stream (serial, TCP): frames may straddle reads.
    Stream,
}

/// A frame whose checksum is valid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawFrame<'a> {
    /// The whole frame, start marker to checksum (and signature).
    pub bytes: &'a [u8],
    /// MAVLink 1 or 2.
    pub version: MavlinkVersion,
    /// Sender and sequence.
    pub header: MavHeader,
    /// Message id.
    pub message_id: u32,
    /// The payload as sent (MAVLink 2 drops trailing zero bytes).
    pub payload: &'a [u8],
    /// MAVLink 2 incompatibility flags (0 for MAVLink 1).
    pub incompat_flags: u8,
}

impl RawFrame<'_> {
    /// Whether the frame carries a signature.
    pub fn is_signed(&self) -> bool {
        self.incompat_flags & IFLAG_SIGNED != 0
    }

    /// Decodes the payload with the dialect (MAVLink 2's truncated payloads are zero-extended).
    pub fn decode(&self) -> Result<MavMessage, mavlink::error::ParserError> {
        MavMessage::parse(self.version, self.message_id, self.payload)
    }

    /// The payload zero-extended to `n` bytes (MAVLink 2 truncates trailing zeros).
    pub fn payload_padded<const N: usize>(&self) -> [u8; N] {
        let mut out = [0u8; N];
        let n = self.payload.len().min(N);
        out[..n].copy_from_slice(&self.payload[..n]);
        out
    }
}

/// What the scanner found next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Item<'a> {
    /// A frame with a valid checksum.
    Frame(RawFrame<'a>),
    /// A whole candidate frame that failed its checksum (or has an id the dialect does not
    /// know), skipped whole: `len` bytes.
    Rejected {
        /// Its length, bytes.
        len: usize,
    },
    /// Bytes that are no frame (before a marker, or a marker that was noise).
    Garbage {
        /// How many, bytes.
        len: usize,
    },
    /// The rest of the buffer starts a frame that has not fully arrived (streams only; in a
    /// datagram it is garbage).
    Incomplete,
}

/// The length a frame starting at `buf[0]` declares, if enough of its header is there.
fn declared_len(buf: &[u8]) -> Option<usize> {
    match *buf.first()? {
        STX_V2 => {
            let (len, flags) = (*buf.get(1)? as usize, *buf.get(2)?);
            let signature = if flags & IFLAG_SIGNED != 0 {
                SIGNATURE_LEN
            } else {
                0
            };
            Some(10 + len + 2 + signature)
        }
        STX_V1 => Some(6 + *buf.get(1)? as usize + 2),
        _ => None,
    }
}

/// Checks a whole candidate `f` (its declared length): the frame if its checksum is valid.
fn check(f: &[u8]) -> Option<RawFrame<'_>> {
    let (version, header_len) = if f[0] == STX_V2 {
        (MavlinkVersion::V2, 10)
    } else {
        (MavlinkVersion::V1, 6)
    };
    let len = f[1] as usize;
    let (incompat_flags, header, message_id) = match version {
        MavlinkVersion::V2 => (
            f[2],
            MavHeader {
                sequence: f[4],
                system_id: f[5] as u32,
                component_id: f[6],
            },
            u32::from_le_bytes([f[7], f[8], f[9], 0]),
        ),
        MavlinkVersion::V1 => (
            0,
            MavHeader {
                sequence: f[2],
                system_id: f[3] as u32,
                component_id: f[4],
            },
            f[5] as u32,
        ),
    };
    // Only the signature flag is defined for us; a frame with others is not ours to read.
    if incompat_flags & !IFLAG_SIGNED != 0 {
        return None;
    }
    MavMessage::default_message_from_id(message_id)?;
    let crc_end = header_len + len;
    let crc = u16::from_le_bytes([f[crc_end], f[crc_end + 1]]);
    if crc != mavlink::calculate_crc(&f[1..crc_end], MavMessage::extra_crc(message_id)) {
        return None;
    }
    Some(RawFrame {
        bytes: f,
        version,
        header,
        message_id,
        payload: &f[header_len..crc_end],
        incompat_flags,
    })
}

/// Scans `buf` from its start and returns the next item with the bytes it covers (0 for
/// [`Item::Incomplete`]).
pub fn next_item(buf: &[u8], framing: Framing) -> Option<(Item<'_>, usize)> {
    if buf.is_empty() {
        return None;
    }
    let Some(start) = buf.iter().position(|b| *b == STX_V2 || *b == STX_V1) else {
        return Some((Item::Garbage { len: buf.len() }, buf.len()));
    };
    if start > 0 {
        return Some((Item::Garbage { len: start }, start));
    }
    let noise = (Item::Garbage { len: 1 }, 1);
    let Some(len) = declared_len(buf).filter(|n| *n <= buf.len()) else {
        return Some(match framing {
            Framing::Stream => (Item::Incomplete, 0),
            // A datagram holds whole frames: this marker was not one's start.
            Framing::Datagram => noise,
        });
    };
    if let Some(frame) = check(&buf[..len]) {
        return Some((Item::Frame(frame), len));
    }
    let corrupted = match framing {
        Framing::Datagram => true,
        Framing::Stream => {
            len == buf.len() || matches!(buf.get(len), Some(&STX_V2) | Some(&STX_V1))
        }
    };
    Some(if corrupted {
        (Item::Rejected { len }, len)
    } else {
        noise
    })
}

/// Every item of a datagram, in order.
pub fn scan_datagram(datagram: &[u8]) -> impl Iterator<Item = Item<'_>> {
    let mut rest = datagram;
    std::iter::from_fn(move || {
        let (item, used) = next_item(rest, Framing::Datagram)?;
        rest = &rest[used.max(1).min(rest.len())..];
        Some(item)
    })
}

/// A byte stream's frames: bytes are pushed as they arrive, whole frames come out, nothing
/// inside a rejected frame is ever read again (see the module docs for the rule).
#[derive(Debug, Default, Clone)]
pub struct StreamDecoder {
    buf: Vec<u8>,
    /// Bytes skipped as garbage or as rejected frames.
    pub skipped: u64,
}

/// More than this many bytes waiting without a frame is noise: the oldest are dropped.
const STREAM_BUFFER_MAX: usize = 4096;

impl StreamDecoder {
    /// Appends bytes that arrived.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
        if self.buf.len() > STREAM_BUFFER_MAX {
            let drop = self.buf.len() - STREAM_BUFFER_MAX;
            self.buf.drain(..drop);
            self.skipped += drop as u64;
        }
    }

    /// The next whole frame's bytes, if one has arrived (garbage and rejected frames before it
    /// are skipped and counted).
    pub fn next_frame(&mut self) -> Option<Vec<u8>> {
        loop {
            let (item, used) = next_item(&self.buf, Framing::Stream)?;
            match item {
                Item::Incomplete => return None,
                Item::Frame(f) => {
                    let bytes = f.bytes.to_vec();
                    self.buf.drain(..used);
                    return Some(bytes);
                }
                Item::Rejected { .. } | Item::Garbage { .. } => {
                    self.skipped += used as u64;
                    self.buf.drain(..used);
                }
            }
        }
    }
}

/// The `command` id and the target `(system, component)` of a COMMAND_LONG (76) or COMMAND_INT
/// (75) frame, read from the payload's fixed offsets (28, 30, 31 in both, trailing zeros
/// restored), whether or not the dialect knows the command.
pub fn command_of(frame: &RawFrame) -> Option<(u16, u8, u8)> {
    if frame.message_id != 75 && frame.message_id != 76 {
        return None;
    }
    let p: [u8; 32] = frame.payload_padded();
    Some((u16::from_le_bytes([p[28], p[29]]), p[30], p[31]))
}

/// Encodes one MAVLink 2 frame from its parts (payload given in full; trailing zeros are
/// dropped as MAVLink 2 requires, keeping at least one byte).
pub fn encode_v2(header: MavHeader, message_id: u32, payload: &[u8]) -> Vec<u8> {
    let mut n = payload.len();
    while n > 1 && payload[n - 1] == 0 {
        n -= 1;
    }
    let id = message_id.to_le_bytes();
    let mut f = Vec::with_capacity(12 + n);
    f.extend_from_slice(&[
        STX_V2,
        n as u8,
        0,
        0,
        header.sequence,
        header.system_id as u8,
        header.component_id,
        id[0],
        id[1],
        id[2],
    ]);
    f.extend_from_slice(&payload[..n]);
    let crc = mavlink::calculate_crc(&f[1..], MavMessage::extra_crc(message_id));
    f.extend_from_slice(&crc.to_le_bytes());
    f
}

/// A COMMAND_ACK (77) for a command id the dialect may not know: `command`, `result`
/// (MAV_RESULT), to `(target_system, target_component)`.
pub fn command_ack(header: MavHeader, command: u16, result: u8, target: (u8, u8)) -> Vec<u8> {
    let c = command.to_le_bytes();
    // command u16, result u8, progress u8, result_param2 i32, target_system, target_component.
    let payload = [c[0], c[1], result, 0, 0, 0, 0, 0, target.0, target.1];
    encode_v2(header, 77, &payload)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::*;

    fn frame(m: &MavMessage, seq: u8) -> Vec<u8> {
        let mut buf = Vec::new();
        let h = MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: seq,
        };
        mavlink::write_v2_msg(&mut buf, h, m).unwrap();
        buf
    }

    fn heartbeat() -> MavMessage {
        crate::peer::heartbeat(MavType::MAV_TYPE_GCS)
    }

    fn timesync() -> MavMessage {
        MavMessage::TIMESYNC(TIMESYNC_DATA {
            tc1: 0,
            ts1: 42,
            target_system: 1,
            target_component: 1,
        })
    }

    /// A frame with `inner` (a whole valid frame) hidden in its payload and a broken checksum.
    fn hiding(inner: &[u8]) -> Vec<u8> {
        let mut payload = vec![0x55; 4];
        payload.extend_from_slice(inner);
        let h = MavHeader {
            system_id: 7,
            component_id: 1,
            sequence: 0,
        };
        // A TUNNEL (385) frame long enough to carry it; flip the checksum.
        payload.resize(payload.len().max(40), 0x55);
        let mut f = encode_v2(h, 385, &payload);
        let n = f.len();
        f[n - 1] ^= 0xff;
        f
    }

    fn frames(datagram: &[u8]) -> Vec<MavMessage> {
        scan_datagram(datagram)
            .filter_map(|i| match i {
                Item::Frame(f) => f.decode().ok(),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn whole_frames_come_out_of_a_datagram_in_order() {
        let mut d = frame(&heartbeat(), 1);
        d.extend(frame(&timesync(), 2));
        let got = frames(&d);
        assert_eq!(got, vec![heartbeat(), timesync()]);
    }

    #[test]
    fn a_frame_hidden_in_a_bad_checksum_frame_is_not_found_in_a_datagram() {
        let d = hiding(&frame(&timesync(), 3));
        let items: Vec<_> = scan_datagram(&d).collect();
        assert_eq!(items, vec![Item::Rejected { len: d.len() }]);
        // rust-mavlink's reader finds it (what this scanner exists to avoid).
        let mut r = mavlink::MavlinkReader::new(&d[..]);
        let found = (0..4).any(|_| {
            matches!(
                r.read_any_message::<MavMessage>(),
                Ok((_, MavMessage::TIMESYNC(_)))
            )
        });
        assert!(
            found,
            "rust-mavlink 0.21 re-scans the rejected frame's bytes"
        );
    }

    #[test]
    fn garbage_and_a_truncated_candidate_before_a_frame_are_skipped_in_a_datagram() {
        let mut d = vec![1, 2, STX_V2, 200, 0, 9];
        d.extend(frame(&heartbeat(), 1));
        assert_eq!(frames(&d), vec![heartbeat()]);
    }

    #[test]
    fn streams_resynchronise_after_noise_but_never_read_inside_a_corrupted_frame() {
        // Noise with a marker, then a good frame: found.
        let mut s = StreamDecoder::default();
        s.push(&[9, STX_V2, 3, 0, 0]);
        s.push(&frame(&heartbeat(), 1));
        let f = s.next_frame().expect("re-synchronised");
        assert_eq!(f, frame(&heartbeat(), 1));
        assert!(s.skipped >= 2);
        // A corrupted frame hiding one, followed by a good frame: only the good one.
        let mut s = StreamDecoder::default();
        s.push(&hiding(&frame(&timesync(), 3)));
        s.push(&frame(&heartbeat(), 4));
        let f = s.next_frame().unwrap();
        assert_eq!(f, frame(&heartbeat(), 4));
        assert!(s.next_frame().is_none());
    }

    #[test]
    fn a_stream_frame_split_over_reads_comes_out_whole() {
        let f = frame(&timesync(), 5);
        let mut s = StreamDecoder::default();
        s.push(&f[..7]);
        assert!(s.next_frame().is_none());
        s.push(&f[7..]);
        assert_eq!(s.next_frame().unwrap(), f);
    }

    #[test]
    fn command_ids_and_targets_come_from_the_raw_payload() {
        let m = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: 1.0,
            param2: 0.0,
            param3: 0.0,
            param4: 0.0,
            param5: 0.0,
            param6: 0.0,
            param7: 0.0,
            command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            target_system: 1,
            target_component: 1,
            confirmation: 0,
        });
        let d = frame(&m, 0);
        let Some(Item::Frame(f)) = scan_datagram(&d).next() else {
            panic!()
        };
        assert_eq!(command_of(&f), Some((400, 1, 1)));
        // An id the crate cannot decode: the frame is valid, the decode fails, the id is read.
        let mut raw = [0u8; 33];
        raw[28..30].copy_from_slice(&65000u16.to_le_bytes());
        raw[30] = 1;
        raw[31] = 1;
        let h = MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 0,
        };
        let d = encode_v2(h, 76, &raw);
        let Some(Item::Frame(f)) = scan_datagram(&d).next() else {
            panic!("a valid frame")
        };
        assert!(f.decode().is_err());
        assert_eq!(command_of(&f), Some((65000, 1, 1)));
        // Our raw COMMAND_ACK decodes with the crate for a known command.
        let ack = command_ack(h, 400, 3, (255, 190));
        let Some(Item::Frame(f)) = scan_datagram(&ack).next() else {
            panic!()
        };
        let MavMessage::COMMAND_ACK(a) = f.decode().unwrap() else {
            panic!()
        };
        assert_eq!(a.command, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM);
        assert_eq!(a.result, MavResult::MAV_RESULT_UNSUPPORTED);
        assert_eq!((a.target_system, a.target_component), (255, 190));
    }
}
