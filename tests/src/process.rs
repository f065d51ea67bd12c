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

/// A loopback UDP port free a moment ago (for a binary that must be told its port), below the
/// ephemeral range as [`free_port_run`] explains.
pub fn free_port() -> u16 {
    free_port_run(1)
}

/// A base port with `n` consecutive loopback UDP ports free now (for a swarm that must be told
/// its first port), taken below the kernel's ephemeral range: a port the OS can hand to any
/// socket bound to port 0 (another test's client, a child's) could be taken between this check
/// and the swarm's bind, and a run of 100 ephemeral ports was, once, beside a busy machine.
pub fn free_port_run(n: u16) -> u16 {
    let low: u16 = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|p| p.parse().ok()))
        .unwrap_or(32768);
    let first = low.saturating_sub(20_000).max(1024);
    let width = low.saturating_sub(first).saturating_sub(n);
    assert!(width > 0, "no room below the ephemeral range for {n} ports");
    // Runs handed out by this process: two tests side by side never get the same.
    static HANDED: std::sync::Mutex<Vec<(u16, u16)>> = std::sync::Mutex::new(Vec::new());
    let mut handed = HANDED.lock().unwrap_or_else(|e| e.into_inner());
    // A start that differs per process and per call, without a random-number crate.
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::from(d.subsec_nanos()));
    let mut x = u64::from(std::process::id()) ^ (u64::from(n) << 32) ^ nanos;
    for _ in 0..200 {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let base = first + ((x >> 33) % u64::from(width)) as u16;
        if handed.iter().any(|&(b, m)| base < b + m && b < base + n) {
            continue;
        }
        let held: Vec<_> = (0..n)
            .map_while(|k| std::net::UdpSocket::bind(("127.0.0.1", base + k)).ok())
            .collect();
        if held.len() == usize::from(n) {
            handed.push((base, n));
            return base;
        }
    }
    panic!("no run of {n} free ports below the ephemeral range");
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
