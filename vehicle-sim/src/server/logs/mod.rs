//! Flight logs on the link's side: the ULog files written (as SDLOG_MODE says: by default, as
//! PX4 SITL, one from start until the first disarming, then one for each arm-to-disarm; in
//! `log/YYYY-MM-DD/HH_MM_SS.ulg` of the data folder, named by UTC as PX4 names them) and served
//! over the log protocol ([`protocol`], the state machine without I/O). The bytes come from
//! [`crate::ulog`]; this module owns the files and the wall clock.
//!
//! A vehicle without a data folder logs nothing and lists no log.

pub mod protocol;
pub mod stream;

use crate::home::Home;
use crate::ulog::{topics::Snapshot, FlightLog, LogInfo};
use crate::vehicle::Vehicle;
use ::protocol::link::Link;
use mavlink::dialects::common::MavMessage;
use protocol::{Entry, LogFiles, LogServer, Refused, Request};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// Pending log bytes written out once they reach this, bytes (and at each housekeeping).
const WRITE_AT: usize = 64 * 1024;

/// The log being written.
#[derive(Debug)]
struct Open {
    log: FlightLog,
    file: File,
    path: PathBuf,
    /// No longer wanted: closed at the next housekeeping.
    ending: bool,
}

/// The vehicle's logs: the one being written, the folder, the protocol.
#[derive(Debug)]
pub struct Logs {
    /// `<data folder>/log` (`None`: no logs).
    dir: Option<PathBuf>,
    open: Option<Open>,
    /// The listing the protocol's ids index, and the file last read.
    listed: Vec<PathBuf>,
    reading: Option<(u16, File)>,
    /// The log protocol's downloads, one a peer.
    servers: super::sessions::PerPeer<LogServer>,
    /// Armed at the last step, and disarmed at some step since start (SDLOG_MODE 1).
    was_armed: bool,
    disarmed_once: bool,
    /// A log could not be opened or written: no new one until logging is next not wanted
    /// (the next flight), so a full disk is one warning, not one a step.
    broken: bool,
    /// Logs that could not be opened or written.
    failures: u32,
    /// The log streamed (MAV_CMD_LOGGING_START) and to whom.
    stream: Option<(stream::LogStream, SocketAddr)>,
}

impl Logs {
    /// Logs kept in `data/log` (none: no logs).
    pub fn new(data: Option<&Path>) -> Self {
        Self {
            dir: data.map(|d| d.join("log")),
            open: None,
            listed: Vec::new(),
            reading: None,
            servers: Default::default(),
            was_armed: false,
            disarmed_once: false,
            broken: false,
            failures: 0,
            stream: None,
        }
    }

    /// After a physics step: whether a log should be open (SDLOG_MODE: while armed; from start
    /// until the first disarming; always), and samples what is due. A log that should end takes
    /// its last sample and is closed at the next housekeeping (so the words of the disarming
    /// are in it).
    pub fn after_step(&mut self, vehicle: &Vehicle, home: Home) {
        let armed = vehicle.armed();
        if self.was_armed && !armed {
            self.disarmed_once = true;
        }
        self.was_armed = armed;
        let mode = vehicle.settings.log_mode;
        let wanted = armed || mode >= 2.0 || (mode >= 1.0 && !self.disarmed_once);
        let s = Snapshot { vehicle, home };
        match &mut self.open {
            Some(o) if o.ending && wanted => {
                // Wanted again before the last log closed: a new one.
                self.close();
                self.start(&s);
            }
            Some(o) => {
                if !o.ending {
                    o.log.sample(&s);
                }
                o.ending = !wanted;
                if o.log.pending() >= WRITE_AT {
                    self.write_out();
                }
            }
            None if wanted && !self.broken => self.start(&s),
            None => self.broken &= wanted,
        }
    }

    fn start(&mut self, s: &Snapshot) {
        let Some(dir) = &self.dir else {
            return;
        };
        let now = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap_or_default();
        let boot = (now.as_micros() as u64).saturating_sub((s.vehicle.time() * 1e6) as u64);
        let (day, time) = utc_names(now.as_secs());
        let folder = dir.join(day);
        let opened = std::fs::create_dir_all(&folder).and_then(|()| {
            let path = free_name(&folder, &time);
            File::create_new(&path).map(|f| (f, path))
        });
        match opened {
            Ok((file, path)) => {
                tracing::info!("logging to {}", path.display());
                let info = LogInfo {
                    boot_time_utc_us: Some(boot),
                    ..LogInfo::default()
                };
                self.open = Some(Open {
                    log: FlightLog::start(s, &info),
                    file,
                    path,
                    ending: false,
                });
                self.write_out();
            }
            Err(e) => {
                tracing::warn!("no log: {}: {e}", folder.display());
                self.broken = true;
                self.failures += 1;
            }
        }
    }

    /// A STATUSTEXT into the log being written.
    pub fn text(&mut self, severity: u8, t: f64, text: &str) {
        if let Some(o) = &mut self.open {
            o.log.text(severity, t, text);
        }
    }

    /// Writes what is pending to the file (a write that fails ends the log, with a warning).
    pub fn write_out(&mut self) {
        let Some(o) = &mut self.open else {
            return;
        };
        let bytes = o.log.take();
        if let Err(e) = o.file.write_all(&bytes) {
            tracing::warn!("log {}: {e}; logging stopped", o.path.display());
            self.open = None;
            self.broken = true;
            self.failures += 1;
        }
    }

    /// Ends the log being written (disarmed, or shutting down).
    pub fn close(&mut self) {
        self.write_out();
        if let Some(o) = self.open.take() {
            if let Err(e) = o.file.sync_all() {
                tracing::warn!("log {}: {e}", o.path.display());
            }
            tracing::info!("log {} closed", o.path.display());
        }
    }

    /// Whether the log being written ends at the next housekeeping.
    pub fn ending(&self) -> bool {
        self.open.as_ref().is_some_and(|o| o.ending)
    }

    /// The path of the log being written.
    pub fn writing(&self) -> Option<&Path> {
        self.open.as_ref().map(|o| o.path.as_path())
    }

    /// A log-protocol request from `from` (in that peer's session): the LOG_ENTRYs to send,
    /// or why it was dropped.
    pub fn handle(
        &mut self,
        request: Request,
        from: SocketAddr,
    ) -> Result<Vec<mavlink::dialects::common::LOG_ENTRY_DATA>, Refused> {
        // What is written so far is what a listing sees.
        self.write_out();
        let mut server = std::mem::take(self.servers.of(from));
        let r = server.handle(request, self);
        *self.servers.of(from) = server;
        r
    }

    /// Up to `budget` LOG_DATA of each peer's download in progress, with the peer it goes to.
    pub fn pump(
        &mut self,
        budget: usize,
    ) -> Vec<(
        std::net::SocketAddr,
        mavlink::dialects::common::LOG_DATA_DATA,
    )> {
        let mut out = Vec::new();
        let mut servers = std::mem::take(&mut self.servers);
        for (peer, server) in servers.iter_mut() {
            if server.sending() {
                out.extend(server.pump(self, budget).into_iter().map(|d| (peer, d)));
            }
        }
        self.servers = servers;
        out
    }
}

impl LogFiles for Logs {
    fn list(&mut self) -> Vec<Entry> {
        self.reading = None;
        let found = self.dir.as_deref().map(ulog_files).unwrap_or_default();
        // Ids index the listing: a file that cannot be read is left out of both.
        let (listed, entries): (Vec<PathBuf>, Vec<Entry>) = found
            .into_iter()
            .filter_map(|p| {
                let m = std::fs::metadata(&p).ok()?;
                let time = m.modified().ok()?.duration_since(UNIX_EPOCH).ok()?;
                let e = Entry {
                    size: u32::try_from(m.len()).unwrap_or(u32::MAX),
                    time_utc: time.as_secs() as u32,
                };
                Some((p, e))
            })
            .unzip();
        self.listed = listed;
        entries
    }

    fn read(&mut self, id: u16, ofs: u32, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.reading.as_ref().is_none_or(|(i, _)| *i != id) {
            let path = self
                .listed
                .get(usize::from(id))
                .ok_or(std::io::ErrorKind::NotFound)?;
            self.reading = Some((id, File::open(path)?));
        }
        let (_, f) = self.reading.as_mut().expect("opened above");
        f.seek(SeekFrom::Start(u64::from(ofs)))?;
        let mut n = 0;
        while n < buf.len() {
            match f.read(&mut buf[n..])? {
                0 => break,
                k => n += k,
            }
        }
        Ok(n)
    }

    fn erase(&mut self) {
        self.reading = None;
        let Some(dir) = self.dir.clone() else {
            return;
        };
        let writing = self.writing().map(Path::to_path_buf);
        for f in ulog_files(&dir) {
            if Some(&f) != writing.as_ref() {
                if let Err(e) = std::fs::remove_file(&f) {
                    tracing::warn!("log erase: {}: {e}", f.display());
                }
            }
        }
        // The day folders left empty go too.
        if let Ok(days) = std::fs::read_dir(&dir) {
            for d in days.flatten() {
                let _ = std::fs::remove_dir(d.path());
            }
        }
        tracing::info!("logs erased");
    }
}

/// LOG_DATA sent at most at once: on a request, then at each housekeeping tick (20 a second),
/// about 460 kB/s: MAVSDK's chunk of 512 in two ticks.
pub const LOG_BURST: usize = 256;

impl Logs {
    /// A log-protocol request from `from`: the listing's LOG_ENTRYs at once, a download's first
    /// burst at once.
    pub fn handle_request(&mut self, request: Request, from: SocketAddr, link: &mut Link) {
        match self.handle(request, from) {
            Ok(entries) => {
                for e in entries {
                    link.send_to(from, &MavMessage::LOG_ENTRY(e));
                }
                if matches!(request, Request::Data { .. }) {
                    self.send_data(link);
                }
            }
            Err(e) => tracing::info!("log request from {from} dropped: {e}"),
        }
    }

    /// Housekeeping at `now` (the protocol timers' clock): what is logged goes to disk; the
    /// downloads and the stream go on.
    pub fn tick(&mut self, now: Instant, link: &mut Link) {
        if self.ending() {
            self.close();
        }
        self.write_out();
        self.send_data(link);
        self.send_stream(now, link);
    }

    /// MAV_CMD_LOGGING_START from `from` (system, component `target`): a new log of `vehicle`
    /// streamed to it (one stream at a time, as PX4 has; a second request takes it over).
    pub fn start_stream(
        &mut self,
        from: SocketAddr,
        target: (u8, u8),
        vehicle: &Vehicle,
        home: Home,
    ) {
        let s = Snapshot { vehicle, home };
        tracing::info!("log streaming to {from}");
        self.stream = Some((
            stream::LogStream::start(&s, &LogInfo::default(), target),
            from,
        ));
    }

    /// MAV_CMD_LOGGING_STOP.
    pub fn stop_stream(&mut self) {
        self.stream = None;
    }

    /// After a physics step: the stream's samples.
    pub fn sample_stream(&mut self, vehicle: &Vehicle, home: Home) {
        if let Some((stream, _)) = &mut self.stream {
            stream.sample(&Snapshot { vehicle, home });
        }
    }

    /// A STATUSTEXT at `t` (s), in the log being written and the one streamed.
    pub fn said(&mut self, severity: u8, t: f64, text: &str) {
        self.text(severity, t, text);
        if let Some((s, _)) = &mut self.stream {
            s.text(severity, t, text);
        }
    }

    /// LOGGING_ACK at `now`: the next reliable piece goes at once.
    pub fn on_ack(&mut self, sequence: u16, now: Instant, link: &mut Link) {
        if let Some((stream, _)) = &mut self.stream {
            stream.on_ack(sequence);
        }
        self.send_stream(now, link);
    }

    fn send_stream(&mut self, now: Instant, link: &mut Link) {
        let Some((stream, to)) = &mut self.stream else {
            return;
        };
        let to = *to;
        let pieces = stream.pump(now, LOG_BURST);
        if stream.failed() {
            tracing::warn!("log streaming to {to}: no acknowledgment, stopped");
            self.stream = None;
        }
        for p in pieces {
            let m = match p {
                stream::Piece::Acked(a) => MavMessage::LOGGING_DATA_ACKED(a),
                stream::Piece::Data(d) => MavMessage::LOGGING_DATA(d),
            };
            link.send_to(to, &m);
        }
    }

    fn send_data(&mut self, link: &mut Link) {
        for (to, d) in self.pump(LOG_BURST) {
            link.send_to(to, &MavMessage::LOG_DATA(d));
        }
    }
}

/// Every `*.ulg` in the day folders of `dir`, oldest first (the names sort by time).
fn ulog_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(days) = std::fs::read_dir(dir) else {
        return out;
    };
    for day in days.flatten() {
        // No symbolic link is followed out of the folder.
        if !day.file_type().is_ok_and(|t| t.is_dir()) {
            continue;
        }
        let Ok(files) = std::fs::read_dir(day.path()) else {
            continue;
        };
        for f in files.flatten() {
            let p = f.path();
            if f.file_type().is_ok_and(|t| t.is_file()) && p.extension().is_some_and(|e| e == "ulg")
            {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// `HH_MM_SS.ulg` in `folder`, or `HH_MM_SS_N.ulg` if taken (two flights in one second, as
/// a fast lockstep run makes).
fn free_name(folder: &Path, time: &str) -> PathBuf {
    let first = folder.join(format!("{time}.ulg"));
    if !first.exists() {
        return first;
    }
    (1..)
        .map(|n| folder.join(format!("{time}_{n}.ulg")))
        .find(|p| !p.exists())
        .expect("some number is free")
}

/// `("YYYY-MM-DD", "HH_MM_SS")` of `secs` since 1970, UTC (PX4's log folder and file names).
pub fn utc_names(secs: u64) -> (String, String) {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let (y, m, d) = civil_from_days(days);
    (
        format!("{y:04}-{m:02}-{d:02}"),
        format!("{:02}_{:02}_{:02}", rem / 3600, rem / 60 % 60, rem % 60),
    )
}

/// The Gregorian date of a day count since 1970-01-01 (the proleptic calendar's arithmetic of
/// 400-year eras).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_names_are_px4s_folder_and_file_names() {
        assert_eq!(utc_names(0), ("1970-01-01".into(), "00_00_00".into()));
        // 2026-12-17 22:08:19 UTC, the PX4 log this was checked against.
        assert_eq!(
            utc_names(1_797_545_299),
            ("2026-12-17".into(), "22_08_19".into())
        );
        // A leap day.
        assert_eq!(utc_names(951_782_400).0, "2000-02-29");
    }

    /// Steps `v` for `seconds` at 1 kHz with `logs` following.
    fn run(v: &mut Vehicle, logs: &mut Logs, seconds: f64) {
        for _ in 0..(seconds * 1000.0) as usize {
            v.step(1e-3);
            logs.after_step(v, Home::default());
        }
        // The housekeeping closes a log no longer wanted.
        if logs.ending() {
            logs.close();
        }
    }

    fn count(dir: &Path) -> usize {
        ulog_files(&dir.join("log")).len()
    }

    #[test]
    fn sdlog_mode_says_when_a_log_is_written() {
        for (mode, files_after) in [
            (0.0, [0, 1, 2, 2]),
            (1.0, [1, 1, 2, 2]),
            (2.0, [1, 1, 1, 1]),
        ] {
            let d = std::env::temp_dir().join(format!("vs-sdlog-{}-{mode}", std::process::id()));
            let _ = std::fs::remove_dir_all(&d);
            let mut logs = Logs::new(Some(&d));
            let mut v = Vehicle::new(crate::params::Settings::default());
            v.settings.log_mode = mode;
            run(&mut v, &mut logs, 0.1);
            let mut seen = vec![count(&d)];
            v.arm().unwrap();
            run(&mut v, &mut logs, 0.1);
            v.disarm(false).unwrap();
            run(&mut v, &mut logs, 0.1);
            seen.push(count(&d));
            v.arm().unwrap();
            run(&mut v, &mut logs, 0.1);
            seen.push(count(&d));
            v.disarm(false).unwrap();
            run(&mut v, &mut logs, 0.1);
            seen.push(count(&d));
            assert_eq!(seen, files_after, "SDLOG_MODE {mode}");
            assert_eq!(logs.writing().is_some(), mode == 2.0, "SDLOG_MODE {mode}");
            std::fs::remove_dir_all(&d).unwrap();
        }
    }

    #[test]
    fn a_log_that_cannot_be_opened_is_one_failure_until_the_next_flight() {
        let d = std::env::temp_dir().join(format!("vs-nolog-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        // `log` is a file: no folder can be made there.
        std::fs::write(d.join("log"), b"in the way").unwrap();
        let mut logs = Logs::new(Some(&d));
        let mut v = Vehicle::new(crate::params::Settings::default());
        v.settings.log_mode = 0.0;
        v.arm().unwrap();
        run(&mut v, &mut logs, 1.0);
        assert_eq!(
            (logs.failures, logs.writing()),
            (1, None),
            "tried once, not each step"
        );
        v.disarm(false).unwrap();
        run(&mut v, &mut logs, 0.1);
        v.arm().unwrap();
        run(&mut v, &mut logs, 0.1);
        assert_eq!(logs.failures, 2, "tried again on the next flight");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_second_flight_in_the_same_second_gets_its_own_file() {
        let d = std::env::temp_dir().join(format!("vs-logs-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let a = free_name(&d, "10_00_00");
        std::fs::write(&a, b"x").unwrap();
        let b = free_name(&d, "10_00_00");
        assert_ne!(a, b);
        assert!(b.ends_with("10_00_00_1.ulg"));
        std::fs::remove_dir_all(&d).unwrap();
    }
}
