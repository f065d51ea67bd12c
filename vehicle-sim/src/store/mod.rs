//! What a vehicle keeps across restarts in its data folder (`--data-dir`, as PX4 SITL keeps its
//! working directory): the parameters changed from the defaults, the mission, the geofence, the
//! rally points and the signing timestamp.
//!
//! | file | holds |
//! |---|---|
//! | `params.toml` | `NAME = value`, the parameters that differ from the defaults |
//! | `mission.waypoints`, `fence.waypoints`, `rally.waypoints` | QGC WPL 110 lists |
//! | `signing.toml` | `timestamp = N`: no signed frame of ours was, or will be, stamped at or below N after a restart |
//!
//! Writes go to a thread of their own (the physics loop never waits on a disk): each is a
//! temporary file, fsync, rename over the old one, fsync of the folder, so a file is always
//! the old one or the new one, whole. Each write has a generation; the thread reports the
//! generations on disk, and the server sends the acknowledgment of a stored change (PARAM_VALUE,
//! MISSION_ACK, COMMAND_ACK of PREFLIGHT_STORAGE) only once its generation is durable: what was
//! acknowledged is never lost, whenever the process dies.
//!
//! Loading names the file and line of anything it cannot read ([`StoreError::Bad`]).

pub mod format;

use std::io::Write;
use std::path::{Path, PathBuf};

/// Parameters.
pub const PARAMS: &str = "params.toml";
/// The mission.
pub const MISSION: &str = "mission.waypoints";
/// The geofence.
pub const FENCE: &str = "fence.waypoints";
/// The rally points.
pub const RALLY: &str = "rally.waypoints";
/// The signing timestamp.
pub const SIGNING: &str = "signing.toml";

/// What can go wrong with the data folder.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// A file that does not read: its path, line (1-based) and why.
    #[error("{file}:{line}: {why}")]
    Bad {
        /// The file.
        file: String,
        /// The line.
        line: usize,
        /// What is wrong.
        why: String,
    },
    /// The disk.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The error.
        source: std::io::Error,
    },
}

fn io(what: String) -> impl FnOnce(std::io::Error) -> StoreError {
    move |source| StoreError::Io { what, source }
}

/// Reads `name` in `dir` (`None` when it does not exist).
pub fn read(dir: &Path, name: &str) -> Result<Option<String>, StoreError> {
    let path = dir.join(name);
    match std::fs::read_to_string(&path) {
        Ok(t) => Ok(Some(t)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(io(format!("read {}", path.display()))(e)),
    }
}

/// Writes `text` to `dir/name` atomically and durably: temporary file, fsync, rename, fsync of
/// the folder.
pub fn write_atomic(dir: &Path, name: &str, text: &str) -> Result<(), StoreError> {
    let path = dir.join(name);
    let tmp = dir.join(format!(".{name}.tmp"));
    let mut f = std::fs::File::create(&tmp).map_err(io(format!("create {}", tmp.display())))?;
    f.write_all(text.as_bytes())
        .and_then(|()| f.sync_all())
        .map_err(io(format!("write {}", tmp.display())))?;
    drop(f);
    std::fs::rename(&tmp, &path).map_err(io(format!("rename to {}", path.display())))?;
    std::fs::File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(io(format!("sync {}", dir.display())))
}

/// Moves `dir/name` aside to `name.bad` (a file that did not load, when asked to start from
/// The files [`reset`] removes: the state a restart would restore.
pub const KEPT_STATE: [&str; 4] = [PARAMS, MISSION, FENCE, RALLY];

/// `vehicle-sim --reset`: removes the stored parameters, mission, geofence and rally points of
/// the data folder `dir`, and its flight logs (`log/`) too with `logs`. The signing timestamp
/// stays: without it, frames signed before the restart could be replayed. Returns what it
/// removed.
pub fn reset(dir: &Path, logs: bool) -> Result<Vec<String>, StoreError> {
    let mut removed = Vec::new();
    for name in KEPT_STATE {
        let path = dir.join(name);
        match std::fs::remove_file(&path) {
            Ok(()) => removed.push(name.to_string()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(source) => {
                let what = format!("removing {}", path.display());
                return Err(StoreError::Io { what, source });
            }
        }
    }
    let log = dir.join("log");
    if logs && log.is_dir() {
        std::fs::remove_dir_all(&log).map_err(|source| StoreError::Io {
            what: format!("removing {}", log.display()),
            source,
        })?;
        removed.push("log/".to_string());
    }
    Ok(removed)
}

/// defaults).
pub fn set_aside(dir: &Path, name: &str) -> Result<PathBuf, StoreError> {
    let to = dir.join(format!("{name}.bad"));
    std::fs::rename(dir.join(name), &to).map_err(io(format!("move {name} aside")))?;
    Ok(to)
}

/// The signing timestamp kept in `signing.toml` of `dir` (`timestamp = N`).
pub fn parse_signing(file: &str, text: &str) -> Result<u64, StoreError> {
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let value = line
            .strip_prefix("timestamp")
            .and_then(|r| r.trim().strip_prefix('='))
            .map(str::trim);
        return value.and_then(|v| v.parse().ok()).ok_or(StoreError::Bad {
            file: file.to_string(),
            line: i + 1,
            why: format!("expected timestamp = N (10 µs since 2015), got {line:?}"),
        });
    }
    Err(StoreError::Bad {
        file: file.to_string(),
        line: 1,
        why: "no timestamp".into(),
    })
}

/// One write for the thread.
struct Job {
    generation: u64,
    name: &'static str,
    text: String,
}

/// The writer thread's end: writes asked for, and the generations it reports durable.
#[derive(Debug)]
pub struct Store {
    dir: PathBuf,
    jobs: std::sync::mpsc::Sender<Job>,
    /// Generations written, as they land (with the error, if a write failed).
    pub saved: tokio::sync::mpsc::UnboundedReceiver<(u64, Option<String>)>,
    requested: u64,
    durable: u64,
}

impl Store {
    /// The writer thread of `dir` (created if missing).
    pub fn open(dir: &Path) -> Result<Self, StoreError> {
        Self::open_slow(dir, std::time::Duration::ZERO)
    }

    /// [`Self::open`] with every batch of writes waiting `delay` first, as a slow disk would (so
    /// a test can see that acknowledgments wait for the disk).
    pub fn open_slow(dir: &Path, delay: std::time::Duration) -> Result<Self, StoreError> {
        std::fs::create_dir_all(dir).map_err(io(format!("create {}", dir.display())))?;
        let (jobs, rx) = std::sync::mpsc::channel::<Job>();
        let (done, saved) = tokio::sync::mpsc::unbounded_channel();
        let folder = dir.to_path_buf();
        std::thread::Builder::new()
            .name("vehicle-sim-store".into())
            .spawn(move || writer(&folder, &rx, &done, delay))
            .map_err(io("spawn the store's writer".into()))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            jobs,
            saved,
            requested: 0,
            durable: 0,
        })
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Asks for `text` to become `name`; the generation that will say it is on disk.
    pub fn write(&mut self, name: &'static str, text: String) -> u64 {
        self.requested += 1;
        let job = Job {
            generation: self.requested,
            name,
            text,
        };
        if self.jobs.send(job).is_err() {
            tracing::warn!("the store's writer is gone: {name} not saved");
        }
        self.requested
    }

    /// Notes a generation the thread reported; the newest durable one.
    pub fn landed(&mut self, generation: u64) -> u64 {
        self.durable = self.durable.max(generation);
        self.durable
    }

    /// Everything asked for up to `generation` is on disk.
    pub fn is_durable(&self, generation: u64) -> bool {
        self.durable >= generation
    }
}

/// The thread: each job written in order (a burst of writes of one file is written once, the
/// newest text), then its generation reported.
fn writer(
    dir: &Path,
    jobs: &std::sync::mpsc::Receiver<Job>,
    done: &tokio::sync::mpsc::UnboundedSender<(u64, Option<String>)>,
    delay: std::time::Duration,
) {
    while let Ok(first) = jobs.recv() {
        std::thread::sleep(delay);
        let mut batch = vec![first];
        while let Ok(more) = jobs.try_recv() {
            batch.push(more);
        }
        let newest = batch.iter().map(|j| j.generation).max().unwrap_or(0);
        let mut error = None;
        for (i, job) in batch.iter().enumerate() {
            if batch[i + 1..].iter().any(|later| later.name == job.name) {
                continue; // a newer text of this file follows
            }
            if let Err(e) = write_atomic(dir, job.name, &job.text) {
                tracing::error!("{e}");
                error = Some(e.to_string());
            }
        }
        if done.send((newest, error)).is_err() {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("vehicle-sim-store-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_write_is_whole_and_reported_durable_in_order() {
        let dir = temp("write");
        let mut s = Store::open(&dir).unwrap();
        let g1 = s.write(PARAMS, "A = 1\n".into());
        let g2 = s.write(PARAMS, "A = 2\n".into());
        assert!(!s.is_durable(g1));
        let mut got = 0;
        while got < g2 {
            let (g, error) = s.saved.blocking_recv().unwrap();
            assert_eq!(error, None);
            got = s.landed(g);
        }
        assert!(s.is_durable(g1) && s.is_durable(g2));
        assert_eq!(read(&dir, PARAMS).unwrap().as_deref(), Some("A = 2\n"));
        assert_eq!(read(&dir, MISSION).unwrap(), None);
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(
            names,
            vec![std::ffi::OsString::from(PARAMS)],
            "no temporary file left"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_signing_file_reads_its_timestamp_or_names_the_line() {
        assert_eq!(
            parse_signing(SIGNING, "# kept\ntimestamp = 12345\n").unwrap(),
            12345
        );
        let e = parse_signing(SIGNING, "\ntimestamp: 5\n").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("signing.toml:2: expected timestamp"),
            "{e}"
        );
        assert!(parse_signing(SIGNING, "").is_err());
    }

    #[test]
    fn reset_removes_the_restored_state_and_keeps_the_signing_timestamp() {
        let dir = std::env::temp_dir().join(format!("vs-reset-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("log/2026-12-22")).unwrap();
        for name in [PARAMS, FENCE, SIGNING, "log/2026-12-22/a.ulg"] {
            std::fs::write(dir.join(name), "x").unwrap();
        }
        assert_eq!(reset(&dir, false).unwrap(), vec![PARAMS, FENCE]);
        assert!(dir.join(SIGNING).exists() && dir.join("log").exists());
        assert_eq!(reset(&dir, true).unwrap(), vec!["log/"]);
        assert!(!dir.join("log").exists() && dir.join(SIGNING).exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
