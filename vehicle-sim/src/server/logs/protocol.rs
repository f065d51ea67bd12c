//! The MAVLink log protocol (LOG_REQUEST_LIST, LOG_ENTRY, LOG_REQUEST_DATA, LOG_DATA,
//! LOG_REQUEST_END, LOG_ERASE) as PX4's `mavlink_log_handler` serves it, as a state machine
//! without I/O: the logs are reached through [`LogFiles`].
//!
//! - A list request refreshes the listing and answers one LOG_ENTRY for each id in its range;
//!   ids count from 0 in the listing's order (oldest first). With no log, one LOG_ENTRY with
//!   `num_logs` 0 (the MAVLink log protocol's rule; PX4 sends nothing and a client waits for its
//!   timeout).
//! - A data request starts sending `count` bytes from `ofs` in LOG_DATA of 90 bytes, a budget
//!   of them each [`LogServer::pump`]. A new request replaces the one in progress: that is how a
//!   client resumes, or asks again for the gaps a lossy link left (MAVSDK asks for each missing
//!   range of its 46 kB chunks).
//! - A request for an unknown id or past a log's end is dropped with the reason (PX4 drops
//!   them too; the protocol has no error reply).

use mavlink::dialects::common::{MavMessage, LOG_DATA_DATA, LOG_ENTRY_DATA};

/// Bytes a LOG_DATA carries.
pub const CHUNK: usize = 90;

/// One log as listed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Entry {
    /// Bytes.
    pub size: u32,
    /// When it was last written, s since 1970 (UTC).
    pub time_utc: u32,
}

/// Where the logs are.
pub trait LogFiles {
    /// Every log, oldest first (a listing: ids are indices into it).
    fn list(&mut self) -> Vec<Entry>;
    /// Up to `buf.len()` bytes of log `id` (of the last listing) from `ofs`; 0 at its end.
    fn read(&mut self, id: u16, ofs: u32, buf: &mut [u8]) -> std::io::Result<usize>;
    /// Removes every log but the one being written.
    fn erase(&mut self);
}

/// A request of the log protocol.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Request {
    /// LOG_REQUEST_LIST: ids `start..=end` (`end` 0xFFFF: to the last).
    List {
        /// First id.
        start: u16,
        /// Last id.
        end: u16,
    },
    /// LOG_REQUEST_DATA: `count` bytes of log `id` from `ofs` (0xFFFFFFFF: to its end).
    Data {
        /// Log id.
        id: u16,
        /// Offset, bytes.
        ofs: u32,
        /// Bytes.
        count: u32,
    },
    /// LOG_REQUEST_END: stop sending.
    End,
    /// LOG_ERASE: remove every log.
    Erase,
}

impl Request {
    /// The log request a message is, with its target system and component.
    pub fn parse(m: &MavMessage) -> Option<(Self, u8, u8)> {
        Some(match m {
            MavMessage::LOG_REQUEST_LIST(r) => (
                Self::List {
                    start: r.start,
                    end: r.end,
                },
                r.target_system,
                r.target_component,
            ),
            MavMessage::LOG_REQUEST_DATA(r) => (
                Self::Data {
                    id: r.id,
                    ofs: r.ofs,
                    count: r.count,
                },
                r.target_system,
                r.target_component,
            ),
            MavMessage::LOG_REQUEST_END(r) => (Self::End, r.target_system, r.target_component),
            MavMessage::LOG_ERASE(r) => (Self::Erase, r.target_system, r.target_component),
            _ => return None,
        })
    }
}

/// Why a data request was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Refused {
    /// No log has that id.
    #[error("no log {id} (there are {logs})")]
    NoSuchLog {
        /// Asked for.
        id: u16,
        /// Logs listed.
        logs: usize,
    },
    /// The offset is at or past the log's end.
    #[error("offset {ofs} is past the end of log {id} ({size} bytes)")]
    PastTheEnd {
        /// Log.
        id: u16,
        /// Asked for.
        ofs: u32,
        /// The log's size.
        size: u32,
    },
}

/// A transfer in progress: log `id`, the next offset and the end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Sending {
    id: u16,
    next: u32,
    end: u32,
}

/// The log protocol's server.
#[derive(Debug, Default)]
pub struct LogServer {
    listed: Option<Vec<Entry>>,
    sending: Option<Sending>,
}

impl LogServer {
    /// Applies `request`: the LOG_ENTRYs of a list request, nothing for the others (the data
    /// follows from [`Self::pump`]).
    pub fn handle(
        &mut self,
        request: Request,
        files: &mut dyn LogFiles,
    ) -> Result<Vec<LOG_ENTRY_DATA>, Refused> {
        match request {
            Request::List { start, end } => Ok(self.list(start, end, files)),
            Request::Data { id, ofs, count } => {
                let logs = self.listed.get_or_insert_with(|| files.list());
                let Some(e) = logs.get(usize::from(id)) else {
                    self.sending = None;
                    return Err(Refused::NoSuchLog {
                        id,
                        logs: logs.len(),
                    });
                };
                if ofs >= e.size {
                    self.sending = None;
                    return Err(Refused::PastTheEnd {
                        id,
                        ofs,
                        size: e.size,
                    });
                }
                let end = ofs.saturating_add(count).min(e.size);
                self.sending = Some(Sending { id, next: ofs, end });
                Ok(Vec::new())
            }
            Request::End => {
                self.sending = None;
                Ok(Vec::new())
            }
            Request::Erase => {
                self.sending = None;
                self.listed = None;
                files.erase();
                Ok(Vec::new())
            }
        }
    }

    fn list(&mut self, start: u16, end: u16, files: &mut dyn LogFiles) -> Vec<LOG_ENTRY_DATA> {
        let logs = files.list();
        let n = u16::try_from(logs.len()).unwrap_or(u16::MAX);
        let entries = if n == 0 {
            vec![LOG_ENTRY_DATA::default()]
        } else {
            let last = end.min(n - 1);
            (start..=last)
                .map(|id| {
                    let e = logs[usize::from(id)];
                    LOG_ENTRY_DATA {
                        time_utc: e.time_utc,
                        size: e.size,
                        id,
                        num_logs: n,
                        last_log_num: n - 1,
                    }
                })
                .collect()
        };
        self.listed = Some(logs);
        entries
    }

    /// Up to `budget` LOG_DATA of the transfer in progress.
    pub fn pump(&mut self, files: &mut dyn LogFiles, budget: usize) -> Vec<LOG_DATA_DATA> {
        let mut out = Vec::new();
        while out.len() < budget {
            let Some(s) = self.sending.as_mut() else {
                break;
            };
            let want = CHUNK.min((s.end - s.next) as usize);
            let mut data = [0u8; CHUNK];
            let n = match files.read(s.id, s.next, &mut data[..want]) {
                Ok(n) if n > 0 => n,
                Ok(_) => {
                    self.sending = None;
                    break;
                }
                Err(e) => {
                    tracing::warn!("log {}: read at {}: {e}", s.id, s.next);
                    self.sending = None;
                    break;
                }
            };
            out.push(LOG_DATA_DATA {
                ofs: s.next,
                id: s.id,
                count: n as u8,
                data,
            });
            s.next += n as u32;
            if s.next >= s.end {
                self.sending = None;
            }
        }
        out
    }

    /// Whether LOG_DATA is still to be sent.
    pub fn sending(&self) -> bool {
        self.sending.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Logs in memory.
    struct Mem(Vec<Vec<u8>>);

    impl LogFiles for Mem {
        fn list(&mut self) -> Vec<Entry> {
            self.0
                .iter()
                .enumerate()
                .map(|(i, l)| Entry {
                    size: l.len() as u32,
                    time_utc: 1_797_000_000 + i as u32,
                })
                .collect()
        }
        fn read(&mut self, id: u16, ofs: u32, buf: &mut [u8]) -> std::io::Result<usize> {
            let l = &self.0[usize::from(id)];
            let from = (ofs as usize).min(l.len());
            let n = buf.len().min(l.len() - from);
            buf[..n].copy_from_slice(&l[from..from + n]);
            Ok(n)
        }
        fn erase(&mut self) {
            self.0.clear();
        }
    }

    /// Every log.
    const ALL: Request = Request::List {
        start: 0,
        end: 0xFFFF,
    };

    fn data(id: u16, ofs: u32, count: u32) -> Request {
        Request::Data { id, ofs, count }
    }

    fn logs() -> Mem {
        Mem(vec![
            (0..1000u32).map(|i| (i % 251) as u8).collect(),
            vec![7; 200],
        ])
    }

    fn drain(s: &mut LogServer, f: &mut Mem) -> Vec<LOG_DATA_DATA> {
        let mut all = Vec::new();
        loop {
            let got = s.pump(f, 4);
            if got.is_empty() {
                return all;
            }
            all.extend(got);
        }
    }

    #[test]
    fn listing_answers_each_id_in_range_oldest_first() {
        let (mut s, mut f) = (LogServer::default(), logs());
        let e = s.handle(ALL, &mut f).unwrap();
        assert_eq!(e.len(), 2);
        assert_eq!(
            (e[0].id, e[0].size, e[0].num_logs, e[0].last_log_num),
            (0, 1000, 2, 1)
        );
        assert_eq!((e[1].id, e[1].size), (1, 200));
        assert!(e[0].time_utc < e[1].time_utc);
        let e = s
            .handle(Request::List { start: 1, end: 1 }, &mut f)
            .unwrap();
        assert_eq!(e.iter().map(|e| e.id).collect::<Vec<_>>(), [1]);
    }

    #[test]
    fn no_log_is_one_entry_with_num_logs_zero() {
        let (mut s, mut f) = (LogServer::default(), Mem(Vec::new()));
        let e = s.handle(ALL, &mut f).unwrap();
        assert_eq!(e.len(), 1);
        assert_eq!((e[0].num_logs, e[0].id), (0, 0));
    }

    #[test]
    fn a_whole_log_comes_in_order_in_90_byte_pieces_with_the_budget_kept() {
        let (mut s, mut f) = (LogServer::default(), logs());
        s.handle(ALL, &mut f).unwrap();
        s.handle(data(0, 0, u32::MAX), &mut f).unwrap();
        assert_eq!(s.pump(&mut f, 3).len(), 3, "the budget");
        let rest = drain(&mut s, &mut f);
        assert_eq!(rest.len(), 12 - 3, "1000 bytes: 11 of 90 and one of 10");
        let last = rest.last().unwrap();
        assert_eq!((last.ofs, last.count), (990, 10));
        assert!(!s.sending());
    }

    #[test]
    fn a_gap_asked_for_again_is_sent_again_exactly() {
        let (mut s, mut f) = (LogServer::default(), logs());
        let want = f.0[0].clone();
        s.handle(data(0, 0, 1000), &mut f).unwrap();
        // A lossy link: every third LOG_DATA lost.
        let mut got = vec![None; 1000];
        for (i, d) in drain(&mut s, &mut f).into_iter().enumerate() {
            if i % 3 != 1 {
                for k in 0..usize::from(d.count) {
                    got[d.ofs as usize + k] = Some(d.data[k]);
                }
            }
        }
        // The client asks for each missing range, as MAVSDK does.
        while let Some(start) = got.iter().position(Option::is_none) {
            let len = got[start..].iter().take_while(|b| b.is_none()).count();
            s.handle(data(0, start as u32, len as u32), &mut f).unwrap();
            let again = drain(&mut s, &mut f);
            assert_eq!(again.len(), len.div_ceil(CHUNK), "only the gap");
            for d in again {
                for k in 0..usize::from(d.count) {
                    got[d.ofs as usize + k] = Some(d.data[k]);
                }
            }
        }
        assert_eq!(
            got.into_iter().map(Option::unwrap).collect::<Vec<_>>(),
            want
        );
    }

    #[test]
    fn bad_requests_are_refused_and_stop_nothing_else() {
        let (mut s, mut f) = (LogServer::default(), logs());
        assert_eq!(
            s.handle(
                Request::Data {
                    id: 5,
                    ofs: 0,
                    count: 10
                },
                &mut f
            ),
            Err(Refused::NoSuchLog { id: 5, logs: 2 })
        );
        assert_eq!(
            s.handle(
                Request::Data {
                    id: 1,
                    ofs: 200,
                    count: 10
                },
                &mut f
            ),
            Err(Refused::PastTheEnd {
                id: 1,
                ofs: 200,
                size: 200
            })
        );
        assert!(s.pump(&mut f, 10).is_empty());
        s.handle(data(1, 150, u32::MAX), &mut f).unwrap();
        let d = s.pump(&mut f, 10);
        assert_eq!(
            (d.len(), d[0].ofs, d[0].count),
            (1, 150, 50),
            "clamped to the end"
        );
    }

    #[test]
    fn end_stops_and_erase_removes_every_log() {
        let (mut s, mut f) = (LogServer::default(), logs());
        s.handle(data(0, 0, 1000), &mut f).unwrap();
        s.handle(Request::End, &mut f).unwrap();
        assert!(s.pump(&mut f, 10).is_empty());
        s.handle(data(0, 0, 1000), &mut f).unwrap();
        s.handle(Request::Erase, &mut f).unwrap();
        assert!(s.pump(&mut f, 10).is_empty());
        let e = s.handle(ALL, &mut f).unwrap();
        assert_eq!(e[0].num_logs, 0);
    }

    fn request() -> impl proptest::strategy::Strategy<Value = Request> {
        use proptest::prelude::*;
        prop_oneof![
            (0u16..4, prop_oneof![Just(0xFFFFu16), 0u16..4])
                .prop_map(|(start, end)| Request::List { start, end }),
            (0u16..4, 0u32..1200, prop_oneof![Just(u32::MAX), 0u32..1200])
                .prop_map(|(id, ofs, count)| Request::Data { id, ofs, count }),
            Just(Request::End),
            Just(Request::Erase),
        ]
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 300, ..Default::default() })]

        /// Whatever a client asks, in any order: every LOG_DATA is the file's own bytes at its
        /// offset, at most 90 of them, inside the file, and a pump keeps its budget.
        #[test]
        fn every_log_data_is_the_files_bytes_whatever_is_asked(
            requests in proptest::collection::vec((request(), 0usize..6), 1..20)
        ) {
            let (mut s, mut f) = (LogServer::default(), logs());
            let original = f.0.clone();
            for (r, budget) in requests {
                let erased = f.0.is_empty();
                let _ = s.handle(r, &mut f);
                let out = s.pump(&mut f, budget);
                proptest::prop_assert!(out.len() <= budget);
                for d in out {
                    proptest::prop_assert!(!erased);
                    let file = &original[usize::from(d.id)];
                    let (ofs, n) = (d.ofs as usize, usize::from(d.count));
                    proptest::prop_assert!((1..=CHUNK).contains(&n) && ofs + n <= file.len());
                    proptest::prop_assert_eq!(&d.data[..n], &file[ofs..ofs + n]);
                }
            }
        }
    }
}
