//! A swarm spread over several hosts: three network namespaces, each a host running
//! `vehicle-sim --count 3`, joined by veth pairs to a fourth where one `offboard fly` flies all
//! nine vehicles through its nine `--connect` addresses, in lockstep, as on real hosts (only the
//! addresses differ).
//!
//! Needs root (network namespaces); CI runs as root. Elsewhere it says so and passes only when
//! `CI` is unset.

use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};
use tests::{built, is_root};

fn ip(args: &[&str]) -> Output {
    let out = Command::new("ip")
        .args(args)
        .output()
        .expect("ip (iproute2)");
    assert!(
        out.status.success(),
        "ip {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The namespaces of one run, removed (and their processes with them) when dropped.
struct Hosts {
    names: Vec<String>,
    children: Vec<Child>,
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for c in &mut self.children {
            let _ = c.kill();
            let _ = c.wait();
        }
        for n in &self.names {
            let _ = Command::new("ip").args(["netns", "del", n]).status();
        }
    }
}

/// Hosts a, b, c (10.77.k.2) each joined to host o (10.77.k.1) by its own veth pair.
fn hosts() -> Hosts {
    let tag = std::process::id() % 100_000;
    let names: Vec<String> = ["a", "b", "c", "o"]
        .iter()
        .map(|h| format!("zq{tag}{h}"))
        .collect();
    let hosts = Hosts {
        names: names.clone(),
        children: Vec::new(),
    };
    for n in &names {
        ip(&["netns", "add", n]);
        ip(&["-n", n, "link", "set", "lo", "up"]);
    }
    let hub = &names[3];
    for (k, host) in names[..3].iter().enumerate() {
        let (here, there) = (format!("zq{tag}h{k}"), format!("zq{tag}o{k}"));
        ip(&[
            "link", "add", &here, "netns", host, "type", "veth", "peer", "name", &there, "netns",
            hub,
        ]);
        let net = k + 1;
        ip(&[
            "-n",
            host,
            "addr",
            "add",
            &format!("10.77.{net}.2/24"),
            "dev",
            &here,
        ]);
        ip(&[
            "-n",
            hub,
            "addr",
            "add",
            &format!("10.77.{net}.1/24"),
            "dev",
            &there,
        ]);
        ip(&["-n", host, "link", "set", &here, "up"]);
        ip(&["-n", hub, "link", "set", &there, "up"]);
    }
    hosts
}

#[test]
fn one_offboard_flies_nine_vehicles_on_three_hosts() {
    if !is_root() {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must run this test as root (network namespaces)"
        );
        eprintln!("skipped: network namespaces need root");
        return;
    }
    let mut hosts = hosts();
    for (k, host) in hosts.names[..3].to_vec().iter().enumerate() {
        let bind = format!("10.77.{}.2:14580", k + 1);
        let child = Command::new("ip")
            .args(["netns", "exec", host])
            .arg(built("vehicle-sim"))
            .args([
                "--count",
                "3",
                "--bind",
                &bind,
                "--no-default-remotes",
                "--lockstep",
            ])
            .args(["--data-dir", "none"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("vehicle-sim in its namespace");
        hosts.children.push(child);
    }
    std::thread::sleep(Duration::from_millis(500));
    let mut fly = Command::new("ip");
    fly.args(["netns", "exec", &hosts.names[3]])
        .arg(built("offboard"))
        .args(["fly", "--lockstep", "--json", "--duration", "5"]);
    for k in 1..=3 {
        for port in 14580..14583 {
            fly.args(["--connect", &format!("udpout:10.77.{k}.2:{port}")]);
        }
    }
    let t0 = Instant::now();
    let out = fly.output().expect("offboard in the fourth namespace");
    let wall = t0.elapsed();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_str(stdout.trim()).expect("one JSON object");
    let flights = json["flights"].as_array().expect("flights");
    assert_eq!(flights.len(), 9, "{json}");
    let mut names: Vec<String> = Vec::new();
    for f in flights {
        assert_eq!(f["landed"], true, "{f}");
        assert_eq!(f["stable"], true, "{f}");
        names.push(f["name"].as_str().unwrap_or("").to_string());
    }
    names.sort();
    let want: Vec<String> = (0..9).map(|j| format!("fly-rotor-speed-v{j}")).collect();
    assert_eq!(names, want, "one flight per --connect address");
    println!("nine vehicles on three hosts flown in {wall:.2?}");
}
