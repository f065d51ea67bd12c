//! A sweep on a real scheduler: a one-node Slurm (Debian's `slurm-wlm`: slurmctld, slurmd, and
//! munge for its authentication) started by the test itself, each in a folder of its own on
//! ports of its own; `sbatch --array=0-3 deploy/slurm/sweep.sh` runs one shard a task, and
//! `offboard sweep merge` of the four parts equals the single-process run byte for byte.
//!
//! Needs root (slurmd runs jobs as their user) and the packages (`./test.sh` installs them as
//! root); CI has both. Elsewhere it says what is missing and passes only when `CI` is unset.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tests::{built, is_root};

const TOOLS: [&str; 5] = ["munged", "slurmctld", "slurmd", "sbatch", "sinfo"];

fn found(tool: &str) -> Option<PathBuf> {
    ["/usr/sbin", "/usr/bin", "/sbin", "/bin"]
        .iter()
        .map(|d| Path::new(d).join(tool))
        .find(|p| p.exists())
}

fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// The daemons, stopped when dropped.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    daemons: Vec<Child>,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        for d in self.daemons.iter_mut().rev() {
            let _ = d.kill();
            let _ = d.wait();
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

impl Cluster {
    fn command(&self, tool: &str) -> Command {
        let mut c = Command::new(found(tool).unwrap_or_else(|| PathBuf::from(tool)));
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn daemon(&mut self, mut c: Command, log: &str) {
        let log = std::fs::File::create(self.dir.join(log)).expect("log file");
        let child = c
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
            .expect("a daemon");
        self.daemons.push(child);
    }

    fn log(&self) -> String {
        let mut out = String::new();
        for name in [
            "munged.log",
            "slurmctld.log",
            "slurmd.log",
            "slurmctld.err",
            "slurmd.err",
        ] {
            if let Ok(t) = std::fs::read_to_string(self.dir.join(name)) {
                let tail: Vec<&str> = t.lines().rev().take(15).collect();
                out += &format!(
                    "--- {name}\n{}\n",
                    tail.into_iter().rev().collect::<Vec<_>>().join("\n")
                );
            }
        }
        out
    }
}

fn hostname() -> String {
    let out = Command::new("hostname")
        .arg("-s")
        .output()
        .expect("hostname");
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

/// A random munge key in `dir`, readable by its owner only.
fn munge_key(dir: &Path) -> PathBuf {
    use std::io::Read;
    use std::os::unix::fs::PermissionsExt;
    let key = dir.join("munge/munge.key");
    let mut random = vec![0u8; 1024];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut random))
        .expect("random bytes");
    std::fs::write(&key, &random).expect("munge key");
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o400)).expect("chmod");
    key
}

/// slurm.conf of a one-node cluster whose files are all in `dir`, on free ports.
fn slurm_conf(dir: &Path, socket: &Path) -> String {
    let host = hostname();
    let at = |name: &str| dir.join(name).display().to_string();
    format!(
        "ClusterName=zq\nSlurmctldHost={host}(127.0.0.1)\nSlurmUser=root\nSlurmdUser=root\n\
         SlurmctldPort={}\nSlurmdPort={}\nAuthType=auth/munge\nAuthInfo=socket={}\n\
         CredType=cred/munge\nStateSaveLocation={}\nSlurmdSpoolDir={}\n\
         SlurmctldPidFile={}\nSlurmdPidFile={}\nSlurmctldLogFile={}\nSlurmdLogFile={}\n\
         ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nMpiDefault=none\n\
         SelectType=select/cons_tres\nSelectTypeParameters=CR_CPU\nReturnToService=2\n\
         SchedulerType=sched/builtin\nJobAcctGatherType=jobacct_gather/none\n\
         AccountingStorageType=accounting_storage/none\nSlurmctldTimeout=30\nSlurmdTimeout=30\n\
         NodeName={host} NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN\n\
         PartitionName=zq Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
        free_tcp_port(),
        free_tcp_port(),
        socket.display(),
        at("state"),
        at("spool"),
        at("slurmctld.pid"),
        at("slurmd.pid"),
        at("slurmctld.log"),
        at("slurmd.log"),
    )
}

/// Waits until the one node is idle (30 s at most).
fn wait_idle(c: &Cluster) {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let state = c
            .command("sinfo")
            .args(["-h", "-o", "%T"])
            .output()
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
            .unwrap_or_default();
        if state == "idle" {
            return;
        }
        assert!(
            Instant::now() < deadline,
            "the node is not idle within 30 s (state {state:?})\n{}",
            c.log()
        );
        std::thread::sleep(Duration::from_millis(250));
    }
}

/// munged, slurmctld and slurmd of a one-node cluster, up and the node idle.
fn cluster() -> Cluster {
    let dir = std::env::temp_dir().join(format!("zq-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    for sub in ["state", "spool", "munge"] {
        std::fs::create_dir_all(dir.join(sub)).expect("folders");
    }
    let key = munge_key(&dir);
    let socket = dir.join("munge/munge.socket");
    let conf = dir.join("slurm.conf");
    std::fs::write(&conf, slurm_conf(&dir, &socket)).expect("slurm.conf");
    let mut c = Cluster {
        dir: dir.clone(),
        conf,
        daemons: Vec::new(),
    };
    let mut munged = c.command("munged");
    munged.args(["-F", "--force", "--key-file"]).arg(&key);
    munged.arg("--socket").arg(&socket);
    munged.arg("--pid-file").arg(dir.join("munge/munged.pid"));
    munged.arg("--log-file").arg(dir.join("munged.log"));
    munged.arg("--seed-file").arg(dir.join("munge/munge.seed"));
    c.daemon(munged, "munged.err");
    let deadline = Instant::now() + Duration::from_secs(10);
    while !socket.exists() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
    }
    let mut ctld = c.command("slurmctld");
    ctld.args(["-D", "-i"]);
    c.daemon(ctld, "slurmctld.err");
    std::thread::sleep(Duration::from_millis(500));
    let mut slurmd = c.command("slurmd");
    slurmd.args(["-D"]);
    c.daemon(slurmd, "slurmd.err");
    wait_idle(&c);
    c
}

const SWEEP: [&str; 6] = [
    "--duration",
    "10",
    "--vary",
    "controller.f=2,5,10,30",
    "--vary",
    "controller.k3=1,2",
];

#[test]
fn a_sweep_as_a_slurm_array_job_merges_to_the_single_run() {
    let missing: Vec<&str> = TOOLS
        .iter()
        .copied()
        .filter(|t| found(t).is_none())
        .collect();
    if !is_root() || !missing.is_empty() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must run this test as root with slurm-wlm and munge installed (./test.sh installs \
             them as root); missing: {missing:?}, root: {}",
            is_root()
        );
        eprintln!("skipped: needs root and {missing:?}");
        return;
    }
    let single = Command::new(built("offboard"))
        .args(["sweep", "--json", "--no-plots"])
        .args(SWEEP)
        .output()
        .expect("offboard sweep");
    assert!(
        single.status.success(),
        "{}",
        String::from_utf8_lossy(&single.stderr)
    );
    let c = cluster();
    let parts = c.dir.join("parts");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/slurm/sweep.sh");
    let t0 = Instant::now();
    let job = c
        .command("sbatch")
        .args(["--wait", "--array=0-3", "--chdir"])
        .arg(&c.dir)
        .arg("--output")
        .arg(c.dir.join("task-%a.out"))
        .env("OFFBOARD", built("offboard"))
        .arg(&script)
        .arg(&parts)
        .arg("4")
        .args(SWEEP)
        .output()
        .expect("sbatch");
    let wall = t0.elapsed();
    assert!(
        job.status.success(),
        "sbatch: {}{}\n{}",
        String::from_utf8_lossy(&job.stdout),
        String::from_utf8_lossy(&job.stderr),
        c.log()
    );
    let files: Vec<PathBuf> = (0..4)
        .map(|k| parts.join(format!("part-{k}.json")))
        .collect();
    for f in &files {
        assert!(f.exists(), "{} missing\n{}", f.display(), c.log());
    }
    let merged = Command::new(built("offboard"))
        .args(["sweep", "merge", "--json", "--no-plots"])
        .args(&files)
        .output()
        .expect("merge");
    assert!(
        merged.status.success(),
        "{}",
        String::from_utf8_lossy(&merged.stderr)
    );
    assert_eq!(
        String::from_utf8_lossy(&merged.stdout),
        String::from_utf8_lossy(&single.stdout),
        "the merged shards differ from the single run"
    );
    println!("four array tasks on a one-node Slurm in {wall:.2?}; merged = single run");
}
