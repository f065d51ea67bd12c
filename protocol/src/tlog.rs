//! `.tlog` recording, the format MAVProxy, QGroundControl and pymavlink read: each record is
//! 8 bytes of big-endian microseconds since the Unix epoch, then one MAVLink frame.
//!
//! Frames are handed to a writer thread through a channel, so the control loop never waits for
//! the disk; closing (or dropping) a [`Tlog`] drains the channel, flushes and closes the file,
//! so a run ended by Ctrl-C keeps every frame it recorded.
//!
//! [`records`] reads a `.tlog` back (ours or any tool's), resynchronising past damage.

use crate::Error;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{SystemTime, UNIX_EPOCH};

/// A `.tlog` being written.
#[derive(Debug)]
pub struct Tlog {
    path: PathBuf,
    tx: Option<mpsc::Sender<(u64, Vec<u8>)>>,
    writer: Option<JoinHandle<std::io::Result<u64>>>,
}

/// Microseconds since the Unix epoch, now.
fn now_us() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as u64)
}

impl Tlog {
    /// Creates (truncates) `path` and starts its writer.
    pub fn create(path: &Path) -> Result<Self, Error> {
        let file = std::fs::File::create(path)
            .map_err(|e| Error::io(format!("tlog {}", path.display()), e))?;
        let (tx, rx) = mpsc::channel::<(u64, Vec<u8>)>();
        let writer = std::thread::Builder::new()
            .name("tlog".into())
            .spawn(move || {
                let mut out = std::io::BufWriter::new(file);
                let mut records = 0u64;
                for (us, frame) in rx {
                    out.write_all(&us.to_be_bytes())?;
                    out.write_all(&frame)?;
                    records += 1;
                }
                out.flush()?;
                Ok(records)
            })
            .map_err(|e| Error::io("tlog writer thread", e))?;
        Ok(Self {
            path: path.to_path_buf(),
            tx: Some(tx),
            writer: Some(writer),
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Records one frame (sent or received), stamped now. Never blocks.
    pub fn record(&self, frame: &[u8]) {
        if let Some(tx) = &self.tx {
            // The writer only ends when we close it; a failed write ends it early and later
            // records are dropped (reported by `close`).
            let _ = tx.send((now_us(), frame.to_vec()));
        }
    }

    /// Writes everything recorded, closes the file, and returns how many records it holds.
    pub fn close(mut self) -> Result<u64, Error> {
        self.finish()
    }

    fn finish(&mut self) -> Result<u64, Error> {
        drop(self.tx.take());
        match self.writer.take() {
            Some(w) => w
                .join()
                .map_err(|_| Error::io("tlog writer", std::io::Error::other("panicked")))?
                .map_err(|e| Error::io(format!("tlog {}", self.path.display()), e)),
            None => Ok(0),
        }
    }
}

impl Drop for Tlog {
    fn drop(&mut self) {
        if let Err(e) = self.finish() {
            tracing::warn!("{e}");
        }
    }
}

/// One record of a `.tlog`: when it was recorded and its frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Record<'a> {
    /// Microseconds since the Unix epoch, as the recorder stamped it.
    pub time_us: u64,
    /// The frame, with a valid checksum.
    pub frame: crate::wire::RawFrame<'a>,
}

/// Every record of a `.tlog`'s bytes, in order. Damage (a truncated tail, bytes that are no
/// record, a frame failing its checksum) is skipped: the reader moves on byte by byte until a
/// timestamp is again followed by a whole, valid frame, as pymavlink's reader does.
pub fn records(bytes: &[u8]) -> impl Iterator<Item = Record<'_>> {
    let mut at = 0usize;
    std::iter::from_fn(move || {
        while at + 8 < bytes.len() {
            let stamp: [u8; 8] = bytes[at..at + 8].try_into().ok()?;
            let rest = &bytes[at + 8..];
            if let Some((crate::wire::Item::Frame(frame), len)) =
                crate::wire::next_item(rest, crate::wire::Framing::Datagram)
            {
                at += 8 + len;
                return Some(Record {
                    time_us: u64::from_be_bytes(stamp),
                    frame,
                });
            }
            at += 1;
        }
        None
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{MavMessage, MavType};
    use mavlink::MavHeader;

    #[test]
    fn records_are_big_endian_microseconds_then_a_frame() {
        let dir = std::env::temp_dir().join(format!("tlog-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.tlog");
        let t = Tlog::create(&path).unwrap();
        let before = now_us();
        let mut frames = Vec::new();
        for seq in 0..3u8 {
            let mut f = Vec::new();
            let h = MavHeader {
                system_id: 1,
                component_id: 1,
                sequence: seq,
            };
            mavlink::write_v2_msg(&mut f, h, &crate::peer::heartbeat(MavType::MAV_TYPE_GCS))
                .unwrap();
            t.record(&f);
            frames.push(f);
        }
        assert_eq!(t.close().unwrap(), 3);
        let bytes = std::fs::read(&path).unwrap();
        let mut at = 0;
        let mut last = 0;
        for f in &frames {
            let us = u64::from_be_bytes(bytes[at..at + 8].try_into().unwrap());
            assert!(us >= before && us >= last, "increasing, since the epoch");
            last = us;
            assert_eq!(&bytes[at + 8..at + 8 + f.len()], &f[..]);
            let mut r = mavlink::MavlinkReader::new(&bytes[at + 8..at + 8 + f.len()]);
            let (_, m) = r.read_any_message::<MavMessage>().unwrap();
            assert!(matches!(m, MavMessage::HEARTBEAT(_)));
            at += 8 + f.len();
        }
        assert_eq!(at, bytes.len());
        let read: Vec<_> = records(&bytes).collect();
        assert_eq!(read.len(), 3);
        assert!(read
            .iter()
            .zip(&frames)
            .all(|(r, f)| r.frame.bytes == &f[..]));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    fn record(us: u64, seq: u8) -> Vec<u8> {
        let mut out = us.to_be_bytes().to_vec();
        let h = MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: seq,
        };
        mavlink::write_v2_msg(&mut out, h, &crate::peer::heartbeat(MavType::MAV_TYPE_GCS)).unwrap();
        out
    }

    #[test]
    fn damage_is_skipped_and_the_reader_finds_the_next_record() {
        let mut bytes = record(10, 0);
        bytes.extend_from_slice(b"noise between records");
        let mut bad = record(20, 1);
        let n = bad.len();
        bad[n - 1] ^= 0xff; // checksum broken
        bytes.extend(bad);
        bytes.extend(record(30, 2));
        let mut tail = record(40, 3);
        tail.truncate(tail.len() - 3); // cut off mid-frame
        bytes.extend(tail);
        let read: Vec<_> = records(&bytes)
            .map(|r| (r.time_us, r.frame.header.sequence))
            .collect();
        assert_eq!(read, vec![(10, 0), (30, 2)]);
        assert_eq!(records(&[]).count(), 0);
        assert_eq!(records(&[0u8; 7]).count(), 0);
    }
}
