//! The folder MAVLink FTP serves: the vehicle's data folder (`--data-dir`) and nothing outside
//! it. A client's path is read as a path inside the folder (`/` is the folder, as PX4's root
//! is its SD card); a `..` component, a symbolic link anywhere on the way, or anything that
//! resolves outside the folder is refused with FileProtected before any file is touched.

use super::protocol::{Entry, Error, Files};
use std::fs;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Component, Path, PathBuf};

/// A folder served over FTP.
#[derive(Debug, Clone)]
pub struct Sandbox {
    root: PathBuf,
}

fn io(e: std::io::Error) -> Error {
    match e.kind() {
        std::io::ErrorKind::NotFound => Error::FileNotFound,
        std::io::ErrorKind::AlreadyExists => Error::FileExists,
        std::io::ErrorKind::PermissionDenied => Error::FileProtected,
        _ => Error::FailErrno(e.raw_os_error().unwrap_or(0).clamp(0, 255) as u8),
    }
}

impl Sandbox {
    /// Serves `root` (it must exist).
    pub fn new(root: &Path) -> std::io::Result<Sandbox> {
        Ok(Sandbox {
            root: fs::canonicalize(root)?,
        })
    }

    /// Where a client's path is, checked: its components are names only (no `..`), none of
    /// the folders or files on the way is a symbolic link, and the result is inside the root.
    fn resolve(&self, path: &str) -> Result<PathBuf, Error> {
        let mut at = self.root.clone();
        for c in Path::new(path.trim_start_matches('/')).components() {
            match c {
                Component::Normal(name) => {
                    at.push(name);
                    match fs::symlink_metadata(&at) {
                        Ok(m) if m.file_type().is_symlink() => return Err(Error::FileProtected),
                        _ => {}
                    }
                }
                Component::CurDir => {}
                // `..`, a root or a prefix inside the path: never followed.
                _ => return Err(Error::FileProtected),
            }
        }
        if !at.starts_with(&self.root) {
            return Err(Error::FileProtected);
        }
        Ok(at)
    }

    /// A file to be written: inside the folder, not the folder itself.
    fn writable(&self, path: &str) -> Result<PathBuf, Error> {
        let p = self.resolve(path)?;
        if p == self.root {
            return Err(Error::FileProtected);
        }
        Ok(p)
    }
}

impl Files for Sandbox {
    fn list(&mut self, dir: &str) -> Result<Vec<Entry>, Error> {
        let d = self.resolve(dir)?;
        let mut entries = Vec::new();
        for e in fs::read_dir(&d).map_err(io)? {
            let e = e.map_err(io)?;
            let name = e.file_name().to_string_lossy().into_owned();
            // Symbolic links are not listed: they are refused when named.
            let t = e.file_type().map_err(io)?;
            if t.is_dir() {
                entries.push(Entry::Dir(name));
            } else if t.is_file() {
                entries.push(Entry::File(name, e.metadata().map_err(io)?.len()));
            }
        }
        entries.sort_by(|a, b| name_of(a).cmp(name_of(b)));
        Ok(entries)
    }

    fn size(&mut self, path: &str) -> Result<u64, Error> {
        let m = fs::metadata(self.resolve(path)?).map_err(io)?;
        if !m.is_file() {
            return Err(Error::FileNotFound);
        }
        Ok(m.len())
    }

    fn read(&mut self, path: &str, offset: u64, len: usize) -> Result<Vec<u8>, Error> {
        let mut f = fs::File::open(self.resolve(path)?).map_err(io)?;
        f.seek(SeekFrom::Start(offset)).map_err(io)?;
        let mut buf = Vec::with_capacity(len);
        f.take(len as u64).read_to_end(&mut buf).map_err(io)?;
        Ok(buf)
    }

    fn create(&mut self, path: &str) -> Result<(), Error> {
        fs::File::create(self.writable(path)?).map(drop).map_err(io)
    }

    fn open_write(&mut self, path: &str) -> Result<u64, Error> {
        let p = self.writable(path)?;
        let f = fs::OpenOptions::new().write(true).open(&p).map_err(io)?;
        Ok(f.metadata().map_err(io)?.len())
    }

    fn write(&mut self, path: &str, offset: u64, data: &[u8]) -> Result<(), Error> {
        let mut f = fs::OpenOptions::new()
            .write(true)
            .open(self.writable(path)?)
            .map_err(io)?;
        f.seek(SeekFrom::Start(offset)).map_err(io)?;
        f.write_all(data).map_err(io)
    }

    fn truncate(&mut self, path: &str, len: u64) -> Result<(), Error> {
        let f = fs::OpenOptions::new()
            .write(true)
            .open(self.writable(path)?)
            .map_err(io)?;
        f.set_len(len).map_err(io)
    }

    fn remove_file(&mut self, path: &str) -> Result<(), Error> {
        fs::remove_file(self.writable(path)?).map_err(io)
    }

    fn create_dir(&mut self, path: &str) -> Result<(), Error> {
        fs::create_dir(self.writable(path)?).map_err(io)
    }

    fn remove_dir(&mut self, path: &str) -> Result<(), Error> {
        fs::remove_dir(self.writable(path)?).map_err(io)
    }

    fn rename(&mut self, from: &str, to: &str) -> Result<(), Error> {
        fs::rename(self.writable(from)?, self.writable(to)?).map_err(io)
    }
}

fn name_of(e: &Entry) -> &str {
    match e {
        Entry::File(n, _) | Entry::Dir(n) => n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn folder(name: &str) -> (PathBuf, Sandbox) {
        let base = std::env::temp_dir().join(format!("vs-ftp-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&base);
        let root = base.join("data");
        fs::create_dir_all(root.join("logs")).unwrap();
        fs::write(root.join("params.txt"), "A = 1\n").unwrap();
        fs::write(base.join("secret.txt"), "outside").unwrap();
        let s = Sandbox::new(&root).unwrap();
        (base, s)
    }

    #[test]
    fn lists_and_reads_inside_the_folder() {
        let (base, mut s) = folder("inside");
        assert_eq!(
            s.list("/").unwrap(),
            vec![
                Entry::Dir("logs".into()),
                Entry::File("params.txt".into(), 6)
            ]
        );
        assert_eq!(s.read("/params.txt", 2, 10).unwrap(), b"= 1\n");
        assert_eq!(
            s.read("params.txt", 0, 1).unwrap(),
            b"A",
            "relative is the same"
        );
        fs::remove_dir_all(base).unwrap();
    }

    #[test]
    fn every_way_out_is_refused_and_touches_nothing() {
        let (base, mut s) = folder("escape");
        // `..`, however written.
        for p in [
            "../secret.txt",
            "/../secret.txt",
            "logs/../../secret.txt",
            "/logs/..",
        ] {
            assert_eq!(s.read(p, 0, 10), Err(Error::FileProtected), "{p}");
            assert_eq!(s.create(p), Err(Error::FileProtected), "{p}");
            assert_eq!(s.remove_file(p), Err(Error::FileProtected), "{p}");
        }
        // An absolute path is inside the folder: the host's /etc/passwd is not reached.
        assert_eq!(s.read("/etc/passwd", 0, 10), Err(Error::FileNotFound));
        let abs = base.join("secret.txt");
        assert_eq!(
            s.read(abs.to_str().unwrap(), 0, 10),
            Err(Error::FileNotFound)
        );
        // A symbolic link, to a file or a folder outside, is never followed.
        std::os::unix::fs::symlink(base.join("secret.txt"), base.join("data/link.txt")).unwrap();
        std::os::unix::fs::symlink(&base, base.join("data/up")).unwrap();
        assert_eq!(s.read("/link.txt", 0, 10), Err(Error::FileProtected));
        assert_eq!(s.read("/up/secret.txt", 0, 10), Err(Error::FileProtected));
        assert_eq!(s.write("/link.txt", 0, b"x"), Err(Error::FileProtected));
        assert_eq!(s.remove_file("/link.txt"), Err(Error::FileProtected));
        assert_eq!(
            s.rename("/params.txt", "/up/stolen.txt"),
            Err(Error::FileProtected)
        );
        assert!(!s.list("/").unwrap().iter().any(|e| name_of(e) == "up"));
        assert_eq!(
            fs::read_to_string(base.join("secret.txt")).unwrap(),
            "outside"
        );
        assert!(!base.join("stolen.txt").exists());
        // The folder itself is not a file to remove or replace.
        assert_eq!(s.remove_dir("/"), Err(Error::FileProtected));
        fs::remove_dir_all(base).unwrap();
    }

    #[test]
    fn writes_create_and_remove_inside() {
        let (base, mut s) = folder("write");
        s.create("/logs/a.bin").unwrap();
        s.write("/logs/a.bin", 0, b"abc").unwrap();
        s.write("/logs/a.bin", 5, b"z").unwrap();
        assert_eq!(fs::read(base.join("data/logs/a.bin")).unwrap(), b"abc\0\0z");
        s.truncate("/logs/a.bin", 2).unwrap();
        assert_eq!(s.size("/logs/a.bin").unwrap(), 2);
        s.create_dir("/missions").unwrap();
        assert_eq!(s.create_dir("/missions"), Err(Error::FileExists));
        s.rename("/logs/a.bin", "/missions/b.bin").unwrap();
        s.remove_file("/missions/b.bin").unwrap();
        s.remove_dir("/missions").unwrap();
        assert_eq!(s.size("/nothing"), Err(Error::FileNotFound));
        assert_eq!(
            s.size("/logs"),
            Err(Error::FileNotFound),
            "a folder is no file"
        );
        fs::remove_dir_all(base).unwrap();
    }
}
