//! The real binaries and the machine the tests run them on: where the binaries are, a free
//! port, root or not, a child that cannot outlive its test.

/// A real binary of the workspace (`vehicle-sim`, `offboard`), built next to the running test
/// executable in `target/<profile>/` (`./test.sh`'s `cargo test --no-run` builds them).
pub fn built(name: &str) -> std::path::PathBuf {
    let exe = std::env::current_exe().expect("test executable");
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target/<profile>");
    let p = dir.join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    assert!(
        p.exists(),
        "{} is missing: run `cargo build --workspace --bins` (./test.sh does)",
        p.display()
    );
    p
}

/// A child process killed and reaped when this is dropped (a failed assertion must not leave it
/// running).
pub struct KillOnDrop(pub std::process::Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Whether this process runs as root (network namespaces and the Slurm daemons need it).
pub fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Uid:"))
                .map(|l| l.split_whitespace().nth(1) == Some("0"))
        })
        .unwrap_or(false)
}

/// A loopback UDP port free a moment ago (for a binary that must be told its port).
pub fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .expect("a free loopback port")
}

/// The workspace's release binaries (`vehicle-sim`, `offboard`), built now: the benchmarks that
/// run them as users do (`cargo build --release` is quick when they are up to date).
pub fn release_binaries() -> (std::path::PathBuf, std::path::PathBuf) {
    use std::path::PathBuf;
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let ok = std::process::Command::new(cargo)
        .current_dir(&root)
        .args([
            "build",
            "--release",
            "-p",
            "vehicle-sim",
            "-p",
            "offboard",
            "--bins",
        ])
        .status()
        .expect("cargo build")
        .success();
    assert!(ok, "cargo build --release failed");
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target"));
    let release = target.join("release");
    (release.join("vehicle-sim"), release.join("offboard"))
}
