//! MAVLink FTP (FILE_TRANSFER_PROTOCOL) as PX4's `MavlinkFTP` serves it: the payload's header,
//! the one session, every opcode, retransmitted requests answered again, burst reads in 35 kB
//! chunks. No I/O: files are reached through [`Files`] (the sandboxed folder in `sandbox.rs`),
//! so the protocol is tested on a map in memory.

/// Bytes of data a packet carries (251 less the 12 of the header).
pub const DATA_MAX: usize = 239;
/// A burst stops after this many bytes with `burst_complete` (PX4: "35K chunks").
const BURST_CHUNK: usize = 35_000;

/// Opcodes.
mod op {
    pub const NONE: u8 = 0;
    pub const TERMINATE_SESSION: u8 = 1;
    pub const RESET_SESSIONS: u8 = 2;
    pub const LIST_DIRECTORY: u8 = 3;
    pub const OPEN_FILE_RO: u8 = 4;
    pub const READ_FILE: u8 = 5;
    pub const CREATE_FILE: u8 = 6;
    pub const WRITE_FILE: u8 = 7;
    pub const REMOVE_FILE: u8 = 8;
    pub const CREATE_DIRECTORY: u8 = 9;
    pub const REMOVE_DIRECTORY: u8 = 10;
    pub const OPEN_FILE_WO: u8 = 11;
    pub const TRUNCATE_FILE: u8 = 12;
    pub const RENAME: u8 = 13;
    pub const CALC_FILE_CRC32: u8 = 14;
    pub const BURST_READ_FILE: u8 = 15;
    pub const ACK: u8 = 128;
    pub const NAK: u8 = 129;
}

/// A NAK's error (its first data byte).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Error {
    /// 1: failed.
    Fail,
    /// 2: failed with an errno (the second data byte).
    FailErrno(u8),
    /// 3: a size that does not fit.
    InvalidDataSize,
    /// 4: no such session.
    InvalidSession,
    /// 5: the one session is in use.
    NoSessionsAvailable,
    /// 6: read or listed past the end.
    Eof,
    /// 7: an opcode this server does not know.
    UnknownCommand,
    /// 8: it exists already.
    FileExists,
    /// 9: not to be written (outside the sandbox, a symbolic link, read-only).
    FileProtected,
    /// 10: not there.
    FileNotFound,
}

impl Error {
    fn bytes(self) -> Vec<u8> {
        match self {
            Error::Fail => vec![1],
            Error::FailErrno(e) => vec![2, e],
            Error::InvalidDataSize => vec![3],
            Error::InvalidSession => vec![4],
            Error::NoSessionsAvailable => vec![5],
            Error::Eof => vec![6],
            Error::UnknownCommand => vec![7],
            Error::FileExists => vec![8],
            Error::FileProtected => vec![9],
            Error::FileNotFound => vec![10],
        }
    }
}

/// One packet: the 12-byte header and up to [`DATA_MAX`] bytes of data.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Packet {
    /// Sequence number (a reply's is the request's plus one).
    pub seq: u16,
    /// Session id.
    pub session: u8,
    /// Opcode.
    pub opcode: u8,
    /// The opcode a reply answers.
    pub req_opcode: u8,
    /// Set on the last packet of a burst.
    pub burst_complete: bool,
    /// Offset into the file or the directory listing.
    pub offset: u32,
    /// The data (`size` is its length).
    pub data: Vec<u8>,
}

impl Packet {
    /// Reads a FILE_TRANSFER_PROTOCOL payload; a `size` beyond the payload is an error.
    pub fn decode(p: &[u8; 251]) -> Result<Packet, Error> {
        let size = p[4] as usize;
        if size > DATA_MAX {
            return Err(Error::InvalidDataSize);
        }
        Ok(Packet {
            seq: u16::from_le_bytes([p[0], p[1]]),
            session: p[2],
            opcode: p[3],
            req_opcode: p[5],
            burst_complete: p[6] != 0,
            offset: u32::from_le_bytes([p[8], p[9], p[10], p[11]]),
            data: p[12..12 + size].to_vec(),
        })
    }

    /// The payload.
    pub fn encode(&self) -> [u8; 251] {
        let mut p = [0u8; 251];
        let n = self.data.len().min(DATA_MAX);
        p[0..2].copy_from_slice(&self.seq.to_le_bytes());
        p[2] = self.session;
        p[3] = self.opcode;
        p[4] = n as u8;
        p[5] = self.req_opcode;
        p[6] = self.burst_complete as u8;
        p[8..12].copy_from_slice(&self.offset.to_le_bytes());
        p[12..12 + n].copy_from_slice(&self.data[..n]);
        p
    }

    /// The data as a path: up to the first NUL, UTF-8.
    fn path(&self) -> Result<String, Error> {
        let end = self
            .data
            .iter()
            .position(|b| *b == 0)
            .unwrap_or(self.data.len());
        String::from_utf8(self.data[..end].to_vec()).map_err(|_| Error::FileNotFound)
    }

    /// Two NUL-separated paths (RENAME).
    fn two_paths(&self) -> Result<(String, String), Error> {
        let mut parts = self.data.split(|b| *b == 0);
        let mut next = || {
            parts
                .next()
                .filter(|p| !p.is_empty())
                .and_then(|p| String::from_utf8(p.to_vec()).ok())
                .ok_or(Error::FileNotFound)
        };
        Ok((next()?, next()?))
    }
}

/// A directory entry.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Entry {
    /// A file and its size, bytes.
    File(String, u64),
    /// A directory.
    Dir(String),
}

/// What the protocol needs of a file system. Paths are as the client sent them; the store
/// decides what they name and refuses what is outside it.
pub trait Files {
    /// A directory's entries, in a stable order.
    fn list(&mut self, dir: &str) -> Result<Vec<Entry>, Error>;
    /// A file's size, bytes (it must exist and be a file).
    fn size(&mut self, path: &str) -> Result<u64, Error>;
    /// Up to `len` bytes at `offset`.
    fn read(&mut self, path: &str, offset: u64, len: usize) -> Result<Vec<u8>, Error>;
    /// Creates a file (or empties one), to be written.
    fn create(&mut self, path: &str) -> Result<(), Error>;
    /// Opens an existing file to be written (it must be writable).
    fn open_write(&mut self, path: &str) -> Result<u64, Error>;
    /// Writes `data` at `offset`.
    fn write(&mut self, path: &str, offset: u64, data: &[u8]) -> Result<(), Error>;
    /// Cuts a file to `len` bytes.
    fn truncate(&mut self, path: &str, len: u64) -> Result<(), Error>;
    /// Removes a file.
    fn remove_file(&mut self, path: &str) -> Result<(), Error>;
    /// Creates a directory.
    fn create_dir(&mut self, path: &str) -> Result<(), Error>;
    /// Removes an empty directory.
    fn remove_dir(&mut self, path: &str) -> Result<(), Error>;
    /// Renames.
    fn rename(&mut self, from: &str, to: &str) -> Result<(), Error>;
}

/// The CRC-32 PX4's CalcFileCRC32 answers (`crc32part` from 0: the reflected 0xEDB88320
/// polynomial, no initial or final inversion).
pub fn crc32(mut crc: u32, data: &[u8]) -> u32 {
    for b in data {
        crc ^= u32::from(*b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    crc
}

/// The one session (PX4 keeps one).
#[derive(Debug, Clone, PartialEq, Eq)]
struct Session {
    id: u8,
    path: String,
    writable: bool,
}

/// The server's state: the session, and the last request with its reply (a retransmitted
/// request is answered with the same reply, not carried out twice).
#[derive(Debug, Default)]
pub struct Ftp {
    session: Option<Session>,
    last: Option<(u16, u8, Vec<Packet>)>,
}

impl Ftp {
    /// A server with no session.
    pub fn new() -> Self {
        Self::default()
    }

    /// The replies to one request (several for a burst read).
    pub fn handle(&mut self, req: &Packet, files: &mut impl Files) -> Vec<Packet> {
        if let Some((seq, opcode, replies)) = &self.last {
            if *seq == req.seq && *opcode == req.opcode && req.opcode != op::BURST_READ_FILE {
                return replies.clone();
            }
        }
        let replies = match self.carry_out(req, files) {
            Ok(replies) => replies,
            Err(e) => vec![nak(req, e)],
        };
        self.last = Some((req.seq, req.opcode, replies.clone()));
        replies
    }

    fn carry_out(&mut self, req: &Packet, files: &mut impl Files) -> Result<Vec<Packet>, Error> {
        let ack = |data: Vec<u8>| Ok(vec![reply(req, op::ACK, data)]);
        match req.opcode {
            op::NONE => ack(vec![]),
            op::TERMINATE_SESSION => {
                self.session_of(req)?;
                self.session = None;
                ack(vec![])
            }
            op::RESET_SESSIONS => {
                self.session = None;
                ack(vec![])
            }
            op::LIST_DIRECTORY => ack(listing(&files.list(&req.path()?)?, req.offset)?),
            op::OPEN_FILE_RO | op::OPEN_FILE_WO | op::CREATE_FILE => {
                Ok(vec![self.open(req, files)?])
            }
            op::READ_FILE => {
                let s = self.session_of(req)?;
                // The length asked for is the request's `size` (its data bytes mean nothing).
                let size = match req.data.len() {
                    0 => DATA_MAX,
                    n => n,
                };
                let data = read_at(files, &s.path, req.offset, size)?;
                ack(data)
            }
            op::BURST_READ_FILE => {
                let s = self.session_of(req)?;
                Ok(burst(req, files, &s.path)?)
            }
            op::WRITE_FILE => {
                let s = self.session_of(req)?;
                if !s.writable {
                    return Err(Error::FileProtected);
                }
                files.write(&s.path, req.offset.into(), &req.data)?;
                ack(vec![])
            }
            op::TRUNCATE_FILE
            | op::REMOVE_FILE
            | op::CREATE_DIRECTORY
            | op::REMOVE_DIRECTORY
            | op::RENAME => {
                path_op(req, files)?;
                ack(vec![])
            }
            op::CALC_FILE_CRC32 => ack(file_crc(files, &req.path()?)?.to_le_bytes().to_vec()),
            _ => Err(Error::UnknownCommand),
        }
    }

    /// OpenFileRO, OpenFileWO, CreateFile: the one session, and the file's size in the ACK.
    fn open(&mut self, req: &Packet, files: &mut impl Files) -> Result<Packet, Error> {
        if self.session.is_some() {
            return Err(Error::NoSessionsAvailable);
        }
        let path = req.path()?;
        let size = match req.opcode {
            op::OPEN_FILE_RO => files.size(&path)?,
            op::OPEN_FILE_WO => files.open_write(&path)?,
            _ => {
                files.create(&path)?;
                0
            }
        };
        let writable = req.opcode != op::OPEN_FILE_RO;
        // PX4 has one session and calls it 0 (MAVSDK sends 0 whatever it was told).
        self.session = Some(Session {
            id: 0,
            path,
            writable,
        });
        let size = size.min(u32::MAX as u64) as u32;
        Ok(Packet {
            session: 0,
            ..reply(req, op::ACK, size.to_le_bytes().to_vec())
        })
    }

    fn session_of(&self, req: &Packet) -> Result<Session, Error> {
        self.session
            .clone()
            .filter(|s| s.id == req.session)
            .ok_or(Error::InvalidSession)
    }
}

/// The operations on a path with nothing to answer but an ACK.
fn path_op(req: &Packet, files: &mut impl Files) -> Result<(), Error> {
    match req.opcode {
        op::TRUNCATE_FILE => files.truncate(&req.path()?, req.offset.into()),
        op::REMOVE_FILE => files.remove_file(&req.path()?),
        op::CREATE_DIRECTORY => files.create_dir(&req.path()?),
        op::REMOVE_DIRECTORY => files.remove_dir(&req.path()?),
        _ => {
            let (from, to) = req.two_paths()?;
            files.rename(&from, &to)
        }
    }
}

/// CalcFileCRC32: the whole file through [`crc32`], 4 kB at a time.
fn file_crc(files: &mut impl Files, path: &str) -> Result<u32, Error> {
    let size = files.size(path)?;
    let (mut crc, mut at) = (0, 0);
    while at < size {
        let chunk = files.read(path, at, 4096)?;
        if chunk.is_empty() {
            break;
        }
        crc = crc32(crc, &chunk);
        at += chunk.len() as u64;
    }
    Ok(crc)
}

/// The NAK answering `req` with error `e`.
pub fn nak(req: &Packet, e: Error) -> Packet {
    reply(req, op::NAK, e.bytes())
}

/// A reply to `req`: the next sequence number, the same session and offset.
fn reply(req: &Packet, opcode: u8, data: Vec<u8>) -> Packet {
    Packet {
        seq: req.seq.wrapping_add(1),
        session: req.session,
        opcode,
        req_opcode: req.opcode,
        burst_complete: false,
        offset: req.offset,
        data,
    }
}

/// Up to `size` bytes at `offset`; EOF at or past the end.
fn read_at(files: &mut impl Files, path: &str, offset: u32, size: usize) -> Result<Vec<u8>, Error> {
    let data = files.read(path, offset.into(), size)?;
    if data.is_empty() {
        return Err(Error::Eof);
    }
    Ok(data)
}

/// A burst from the request's offset: packets of [`DATA_MAX`] bytes, each at its offset, the
/// last of a [`BURST_CHUNK`] marked `burst_complete`; at the file's end, a NAK EOF ends it.
fn burst(req: &Packet, files: &mut impl Files, path: &str) -> Result<Vec<Packet>, Error> {
    let mut out = Vec::new();
    let mut offset = req.offset;
    let mut sent = 0;
    let mut seq = req.seq;
    loop {
        let data = files.read(path, offset.into(), DATA_MAX)?;
        let at = Packet {
            seq,
            offset,
            ..req.clone()
        };
        if data.is_empty() {
            let mut eof = reply(&at, op::NAK, Error::Eof.bytes());
            eof.burst_complete = true;
            out.push(eof);
            return Ok(out);
        }
        let n = data.len();
        let mut p = reply(&at, op::ACK, data);
        sent += n;
        offset = offset.saturating_add(n as u32);
        seq = seq.wrapping_add(1);
        let complete = sent >= BURST_CHUNK;
        p.burst_complete = complete;
        out.push(p);
        if complete {
            return Ok(out);
        }
    }
}

/// ListDirectory's data from entry `offset`: `F<name>\t<size>\0` and `D<name>\0`, as many
/// whole entries as fit; EOF when `offset` is past the last.
fn listing(entries: &[Entry], offset: u32) -> Result<Vec<u8>, Error> {
    let rest = entries
        .get(offset as usize..)
        .filter(|r| !r.is_empty())
        .ok_or(Error::Eof)?;
    let mut data = Vec::new();
    for e in rest {
        let text = match e {
            Entry::File(name, size) => format!("F{name}\t{size}"),
            Entry::Dir(name) => format!("D{name}"),
        };
        if data.len() + text.len() + 1 > DATA_MAX {
            break;
        }
        data.extend_from_slice(text.as_bytes());
        data.push(0);
    }
    Ok(data)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    /// Files in memory: a path is its name, directories are the paths ending in '/'.
    #[derive(Default)]
    struct Memory(BTreeMap<String, Vec<u8>>);

    impl Files for Memory {
        fn list(&mut self, dir: &str) -> Result<Vec<Entry>, Error> {
            let prefix = format!("{}/", dir.trim_end_matches('/'));
            let prefix = if prefix == "/" {
                "/".to_string()
            } else {
                prefix
            };
            Ok(self
                .0
                .iter()
                .filter_map(|(k, v)| {
                    let name = k.strip_prefix(&prefix)?;
                    (!name.contains('/')).then(|| Entry::File(name.to_string(), v.len() as u64))
                })
                .collect())
        }
        fn size(&mut self, path: &str) -> Result<u64, Error> {
            self.0
                .get(path)
                .map(|v| v.len() as u64)
                .ok_or(Error::FileNotFound)
        }
        fn read(&mut self, path: &str, offset: u64, len: usize) -> Result<Vec<u8>, Error> {
            let v = self.0.get(path).ok_or(Error::FileNotFound)?;
            let start = (offset as usize).min(v.len());
            Ok(v[start..(start + len).min(v.len())].to_vec())
        }
        fn create(&mut self, path: &str) -> Result<(), Error> {
            self.0.insert(path.into(), vec![]);
            Ok(())
        }
        fn open_write(&mut self, path: &str) -> Result<u64, Error> {
            self.size(path)
        }
        fn write(&mut self, path: &str, offset: u64, data: &[u8]) -> Result<(), Error> {
            let v = self.0.get_mut(path).ok_or(Error::FileNotFound)?;
            let end = offset as usize + data.len();
            if v.len() < end {
                v.resize(end, 0);
            }
            v[offset as usize..end].copy_from_slice(data);
            Ok(())
        }
        fn truncate(&mut self, path: &str, len: u64) -> Result<(), Error> {
            self.0
                .get_mut(path)
                .ok_or(Error::FileNotFound)?
                .truncate(len as usize);
            Ok(())
        }
        fn remove_file(&mut self, path: &str) -> Result<(), Error> {
            self.0.remove(path).map(drop).ok_or(Error::FileNotFound)
        }
        fn create_dir(&mut self, _: &str) -> Result<(), Error> {
            Ok(())
        }
        fn remove_dir(&mut self, _: &str) -> Result<(), Error> {
            Ok(())
        }
        fn rename(&mut self, from: &str, to: &str) -> Result<(), Error> {
            let v = self.0.remove(from).ok_or(Error::FileNotFound)?;
            self.0.insert(to.into(), v);
            Ok(())
        }
    }

    fn req(seq: u16, session: u8, opcode: u8, offset: u32, data: &[u8]) -> Packet {
        Packet {
            seq,
            session,
            opcode,
            req_opcode: 0,
            burst_complete: false,
            offset,
            data: data.to_vec(),
        }
    }

    fn files() -> Memory {
        let mut m = Memory::default();
        m.0.insert("/params.txt".into(), b"MPC_XY_CRUISE = 5\n".to_vec());
        m.0.insert(
            "/log/big.bin".into(),
            (0..100_000u32).map(|i| (i % 251) as u8).collect(),
        );
        m
    }

    #[test]
    fn the_payload_round_trips_and_a_size_past_it_is_refused() {
        let p = req(7, 2, op::READ_FILE, 1234, &[9, 8, 7]);
        assert_eq!(Packet::decode(&p.encode()).unwrap(), p);
        let mut raw = p.encode();
        raw[4] = 240;
        assert_eq!(Packet::decode(&raw), Err(Error::InvalidDataSize));
    }

    #[test]
    fn list_then_eof_past_the_last_entry() {
        let (mut ftp, mut fs) = (Ftp::new(), files());
        let r = ftp.handle(&req(1, 0, op::LIST_DIRECTORY, 0, b"/"), &mut fs);
        assert_eq!(
            (r[0].opcode, r[0].seq, r[0].req_opcode),
            (op::ACK, 2, op::LIST_DIRECTORY)
        );
        assert_eq!(r[0].data, b"Fparams.txt\t18\0");
        let r = ftp.handle(&req(2, 0, op::LIST_DIRECTORY, 1, b"/"), &mut fs);
        assert_eq!((r[0].opcode, r[0].data.as_slice()), (op::NAK, &[6u8][..]));
    }

    #[test]
    fn open_read_burst_and_one_session_at_a_time() {
        let (mut ftp, mut fs) = (Ftp::new(), files());
        let open = ftp.handle(&req(1, 0, op::OPEN_FILE_RO, 0, b"/log/big.bin"), &mut fs);
        assert_eq!(open[0].data, 100_000u32.to_le_bytes());
        let s = open[0].session;
        let again = ftp.handle(&req(2, 0, op::OPEN_FILE_RO, 0, b"/params.txt"), &mut fs);
        assert_eq!(again[0].data, [5], "NoSessionsAvailable");
        let r = ftp.handle(&req(3, s, op::READ_FILE, 239, &[0; 100]), &mut fs);
        assert_eq!(r[0].data.len(), 100, "the size asked for");
        assert_eq!(r[0].data[0], 239, "byte 239 of the file is 239 % 251");
        // Bursts of 35 kB, then one to the end with EOF.
        let mut got = Vec::new();
        let mut offset = 0;
        let mut seq = 10;
        loop {
            let b = ftp.handle(&req(seq, s, op::BURST_READ_FILE, offset, &[239]), &mut fs);
            seq = b.last().unwrap().seq + 1;
            for p in &b {
                if p.opcode == op::ACK {
                    assert_eq!(p.offset as usize, got.len());
                    got.extend_from_slice(&p.data);
                }
            }
            let last = b.last().unwrap();
            assert!(last.burst_complete);
            if last.opcode == op::NAK {
                break;
            }
            offset = got.len() as u32;
        }
        assert_eq!(got, fs.0["/log/big.bin"]);
        assert_eq!(s, 0, "PX4's one session");
        let wrong = ftp.handle(&req(50, 1, op::READ_FILE, 0, &[0; 10]), &mut fs);
        assert_eq!(wrong[0].data, [4], "InvalidSession");
        ftp.handle(&req(51, s, op::TERMINATE_SESSION, 0, &[]), &mut fs);
        let r = ftp.handle(&req(52, 0, op::OPEN_FILE_RO, 0, b"/params.txt"), &mut fs);
        assert_eq!(r[0].opcode, op::ACK);
    }

    #[test]
    fn create_write_crc_rename_remove() {
        let (mut ftp, mut fs) = (Ftp::new(), files());
        let c = ftp.handle(&req(1, 0, op::CREATE_FILE, 0, b"/new.txt"), &mut fs);
        let s = c[0].session;
        ftp.handle(&req(2, s, op::WRITE_FILE, 0, b"hello "), &mut fs);
        ftp.handle(&req(3, s, op::WRITE_FILE, 6, b"world"), &mut fs);
        ftp.handle(&req(4, s, op::TERMINATE_SESSION, 0, &[]), &mut fs);
        assert_eq!(fs.0["/new.txt"], b"hello world");
        let crc = ftp.handle(&req(5, 0, op::CALC_FILE_CRC32, 0, b"/new.txt"), &mut fs);
        assert_eq!(crc[0].data, crc32(0, b"hello world").to_le_bytes());
        ftp.handle(&req(6, 0, op::RENAME, 0, b"/new.txt\0/old.txt"), &mut fs);
        assert!(fs.0.contains_key("/old.txt") && !fs.0.contains_key("/new.txt"));
        let r = ftp.handle(&req(7, 0, op::REMOVE_FILE, 0, b"/old.txt"), &mut fs);
        assert_eq!(r[0].opcode, op::ACK);
        let r = ftp.handle(&req(8, 0, op::REMOVE_FILE, 0, b"/old.txt"), &mut fs);
        assert_eq!(r[0].data, [10], "FileNotFound");
        // A read-only session does not write.
        let o = ftp.handle(&req(9, 0, op::OPEN_FILE_RO, 0, b"/params.txt"), &mut fs);
        let w = ftp.handle(&req(10, o[0].session, op::WRITE_FILE, 0, b"x"), &mut fs);
        assert_eq!(w[0].data, [9], "FileProtected");
    }

    #[test]
    fn a_retransmitted_request_gets_the_same_reply_and_is_not_done_twice() {
        let (mut ftp, mut fs) = (Ftp::new(), files());
        let c = ftp.handle(&req(1, 0, op::CREATE_FILE, 0, b"/a"), &mut fs);
        let again = ftp.handle(&req(1, 0, op::CREATE_FILE, 0, b"/a"), &mut fs);
        assert_eq!(
            c, again,
            "not NoSessionsAvailable: the reply was lost, not the request"
        );
    }

    #[test]
    fn crc32_is_pxs_crc32part() {
        // crc32part from 0 over "123456789": the reflected CRC without the inversions.
        assert_eq!(crc32(0, b"123456789"), 0x2DFD_2D88);
        assert_eq!(crc32(0, b""), 0);
    }

    #[test]
    fn unknown_opcodes_nak_with_unknown_command() {
        let (mut ftp, mut fs) = (Ftp::new(), files());
        let r = ftp.handle(&req(1, 0, 99, 0, &[]), &mut fs);
        assert_eq!((r[0].opcode, r[0].data.as_slice()), (op::NAK, &[7u8][..]));
    }
}
