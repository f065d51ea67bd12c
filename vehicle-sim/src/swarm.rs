//! Several vehicles in one process (`vehicle-sim --count N`): instances `i .. i+N-1`, each with
//! its own socket, system id and stream targets by the instance rule (DESIGN.md), so a MAVSDK or
//! pymavlink script talks to any one of them exactly as to a single vehicle.
//!
//! One clock: every vehicle's simulated time is the wall time since one shared epoch (real
//! time), or its own lockstep clock (`--lockstep`). Each vehicle runs as its own task on a
//! multi-thread runtime, so the swarm spreads over the cores.
//!
//! Ports: instance `k` binds `bind_base + (k - i)` and streams to `remote_base + k` (PX4:
//! 14580 + k and 14540 + k) and to the ground station (14550). PX4's rule clashes from instance
//! 40 on (14540 + 40 is instance 0's 14580); a plan in which any vehicle would stream to a port a
//! vehicle of the swarm binds is refused with the clash named, and `--remote-base-port` moves the
//! offboard ports out of the way (`--count 100 --remote-base-port 24540`: 24540 + k).

use crate::{Config, Error, Summary};
use std::future::Future;
use std::net::SocketAddr;
use std::time::Instant;

/// How to lay out a swarm.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The first vehicle's configuration (instance, bind address, remotes, settings, ...).
    pub first: Config,
    /// Vehicles, >= 1.
    pub count: u16,
    /// Instance `k` streams to `127.0.0.1:remote_base + k` (`None`: no per-instance remote).
    pub remote_base: Option<u16>,
    /// Remotes every vehicle streams to as well (the ground station's 14550, `--remote`).
    pub shared_remotes: Vec<SocketAddr>,
    /// Instance `i + j` starts `j * spacing` m east of the first's home, m.
    pub spacing: f64,
}

impl Plan {
    /// One configuration per vehicle, or the reason the plan cannot work (a port clash, an
    /// instance past system id 255, a port past 65535).
    pub fn configs(&self) -> Result<Vec<Config>, Error> {
        if self.count == 0 {
            return Err(Error::Config("--count must be at least 1".into()));
        }
        if !(self.spacing.is_finite() && self.spacing.abs() <= 1000.0) {
            return Err(Error::Config(format!(
                "spacing {} m: expected a finite value within 1000 m",
                self.spacing
            )));
        }
        let first = self.first.instance as u32;
        let last = first + self.count as u32 - 1;
        if last > 254 {
            return Err(Error::Config(format!(
                "instances {first}..{last}: instance {last} would need system id {} (MAVLink ids end at 255)",
                last + 1
            )));
        }
        let mut out = Vec::with_capacity(self.count as usize);
        for j in 0..self.count as u32 {
            out.push(self.config_of(j)?);
        }
        check_clashes(&out)?;
        Ok(out)
    }

    fn config_of(&self, j: u32) -> Result<Config, Error> {
        let mut c = self.first.clone();
        if self.count > 1 {
            c.lockstep_spin = std::time::Duration::ZERO;
        }
        let k = self.first.instance as u32 + j;
        c.instance = k as u8;
        c.system_id = (k + 1) as u8;
        let port = self.first.bind.port() as u32 + j;
        if self.first.bind.port() == 0 {
            // Every vehicle on a port the OS picks (tests).
        } else if port > 65535 {
            return Err(Error::Config(format!(
                "instance {k} would bind port {port} (past 65535)"
            )));
        } else {
            c.bind.set_port(port as u16);
        }
        c.remotes.clear();
        if let Some(base) = self.remote_base {
            let port = base as u32 + k;
            if port > 65535 {
                return Err(Error::Config(format!(
                    "instance {k} would stream to port {port} (past 65535): lower --remote-base-port"
                )));
            }
            c.remotes
                .push(SocketAddr::from(([127, 0, 0, 1], port as u16)));
        }
        for r in &self.shared_remotes {
            if !c.remotes.contains(r) {
                c.remotes.push(*r);
            }
        }
        let (lat, lon) = self.first.home.geodetic(0.0, self.spacing * j as f64);
        c.home.latitude = lat;
        c.home.longitude = lon;
        if let Some(t) = &self.first.tlog {
            if self.count > 1 {
                c.tlog = Some(per_instance(t, k));
            }
        }
        // The plan's data folder is the root of every instance's own, as PX4 SITL's are.
        c.data_dir = self.first.data_dir.as_ref().map(|d| d.join(k.to_string()));
        Ok(c)
    }
}

/// `flight.tlog` -> `flight-7.tlog` for instance 7.
fn per_instance(path: &std::path::Path, k: u32) -> std::path::PathBuf {
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("vehicle");
    let name = match path.extension().and_then(|e| e.to_str()) {
        Some(ext) => format!("{stem}-{k}.{ext}"),
        None => format!("{stem}-{k}"),
    };
    path.with_file_name(name)
}

/// Whether a datagram sent to `remote` would land on the socket bound at `bind`.
fn lands_on(remote: SocketAddr, bind: SocketAddr) -> bool {
    remote.port() == bind.port()
        && bind.port() != 0
        && (bind.ip().is_unspecified()
            || bind.ip() == remote.ip()
            || remote.ip().is_loopback() && bind.ip().is_loopback())
}

/// Refuses a plan in which a vehicle would stream to a port a vehicle of the swarm binds.
fn check_clashes(configs: &[Config]) -> Result<(), Error> {
    for c in configs {
        for r in &c.remotes {
            if let Some(o) = configs.iter().find(|o| lands_on(*r, o.bind)) {
                return Err(Error::Config(format!(
                    "port clash: instance {} would stream to {r}, which instance {} binds \
                     (PX4's 14540 + i meets 14580 + i from instance 40 on); \
                     give --remote-base-port outside the bound ports, e.g. 24540",
                    c.instance, o.instance
                )));
            }
        }
    }
    Ok(())
}

/// The one line a swarm says at start: how many vehicles, their system ids and ports, and
/// where they stream (each vehicle's own line only when verbose).
pub fn describe(configs: &[Config]) -> String {
    let span = |v: Vec<u32>| match (v.iter().min(), v.iter().max()) {
        (Some(a), Some(b)) if a == b => a.to_string(),
        (Some(a), Some(b)) => format!("{a}-{b}"),
        _ => "-".into(),
    };
    let ids = span(configs.iter().map(|c| c.system_id as u32).collect());
    let ports = span(configs.iter().map(|c| c.bind.port() as u32).collect());
    // The remote each vehicle has of its own (the others are shared).
    let shared: Vec<SocketAddr> = configs
        .first()
        .map(|c| {
            c.remotes
                .iter()
                .filter(|r| configs.iter().all(|o| o.remotes.contains(r)))
                .copied()
                .collect()
        })
        .unwrap_or_default();
    let own: Vec<u32> = configs
        .iter()
        .flat_map(|c| c.remotes.iter().filter(|r| !shared.contains(r)))
        .map(|r| r.port() as u32)
        .collect();
    let mut to = Vec::new();
    if !own.is_empty() {
        to.push(format!("127.0.0.1:{} (one each)", span(own)));
    }
    to.extend(shared.iter().map(|r| r.to_string()));
    let mode = if configs.iter().any(|c| c.lockstep) {
        "lockstep"
    } else {
        "real time"
    };
    format!(
        "{} vehicles ({mode}): systems {ids} on UDP {ports}, streaming to {}",
        configs.len(),
        if to.is_empty() {
            "their peers only".to_string()
        } else {
            to.join(" and ")
        }
    )
}

/// The one line a swarm says at its end: the vehicles' counters added up.
pub fn stopped(summaries: &[Summary]) -> String {
    let t = summaries.iter().map(|s| s.sim_time).fold(0.0, f64::max);
    let sum = |f: fn(&Summary) -> u64| summaries.iter().map(f).sum::<u64>();
    format!(
        "{} vehicles stopped at t = {t:.2} s: {} frames in, {} bad datagrams, {} setpoints rejected",
        summaries.len(),
        sum(|s| s.link.frames_in),
        sum(|s| s.link.bad_datagrams),
        sum(|s| s.counters.setpoints_rejected),
    )
}

/// Bound vehicles, not yet running.
pub struct Swarm {
    servers: Vec<crate::Server>,
}

impl Swarm {
    /// Binds every vehicle, all or none: the first failure is returned and nothing runs.
    pub async fn bind(configs: Vec<Config>) -> Result<Self, Error> {
        let mut servers = Vec::with_capacity(configs.len());
        for c in configs {
            servers.push(crate::Server::bind(c).await?);
        }
        Ok(Self { servers })
    }

    /// A board for the live view with every vehicle of the swarm publishing to it.
    pub fn attach_view(&mut self) -> std::sync::Arc<crate::view::Board> {
        let vehicles: Vec<_> = self
            .servers
            .iter()
            .map(|s| (s.system_id(), s.home()))
            .collect();
        let (board, publishers) = crate::view::Board::with_publishers(&vehicles);
        for (s, p) in self.servers.iter_mut().zip(publishers) {
            s.attach_view(p);
        }
        board
    }

    /// Each vehicle's bound address, in instance order.
    pub fn local_addrs(&self) -> Vec<SocketAddr> {
        self.servers.iter().map(|s| s.local_addr()).collect()
    }

    /// Runs every vehicle as its own task until `shutdown` completes, all on one clock (one
    /// epoch). Returns each vehicle's summary in instance order.
    pub async fn run(self, shutdown: impl Future) -> Result<Vec<Summary>, Error> {
        let (stop, stopped) = tokio::sync::watch::channel(false);
        let epoch = Instant::now();
        let tasks: Vec<_> = self
            .servers
            .into_iter()
            .map(|s| {
                let mut stopped = stopped.clone();
                tokio::spawn(s.run_from(epoch, async move {
                    let _ = stopped.wait_for(|s| *s).await;
                }))
            })
            .collect();
        shutdown.await;
        let _ = stop.send(true);
        let mut out = Vec::with_capacity(tasks.len());
        for t in tasks {
            let summary = t
                .await
                .map_err(|e| Error::Config(format!("a vehicle task failed: {e}")))??;
            out.push(summary);
        }
        Ok(out)
    }
}

/// Binds every vehicle ([`Swarm::bind`]) and runs them until `shutdown` completes.
pub async fn run(configs: Vec<Config>, shutdown: impl Future) -> Result<Vec<Summary>, Error> {
    Swarm::bind(configs).await?.run(shutdown).await
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(count: u16, remote_base: Option<u16>) -> Plan {
        Plan {
            first: Config::for_instance(0),
            count,
            remote_base,
            shared_remotes: vec!["127.0.0.1:14550".parse().unwrap()],
            spacing: 2.0,
        }
    }

    #[test]
    fn the_px4_rule_for_the_first_forty() {
        let c = plan(40, Some(protocol::ports::OFFBOARD_BASE))
            .configs()
            .unwrap();
        assert_eq!(c.len(), 40);
        for (k, v) in c.iter().enumerate() {
            assert_eq!(v.instance as usize, k);
            assert_eq!(v.system_id as usize, k + 1);
            assert_eq!(v.bind.port() as usize, 14580 + k);
            assert_eq!(v.remotes[0].port() as usize, 14540 + k);
            assert!(v.remotes.iter().any(|r| r.port() == 14550));
        }
        // Instance 10's offboard port is the ground station's: one remote, not two.
        assert_eq!(c[10].remotes.len(), 1);
        // Spawned 2 m apart, east.
        let east = c[0].home.local(c[3].home.latitude, c[3].home.longitude).1;
        assert!((east - 6.0).abs() < 1e-6, "{east}");
    }

    #[test]
    fn instance_forty_clashes_with_a_clear_error_and_a_remote_base_fixes_it() {
        let e = plan(41, Some(protocol::ports::OFFBOARD_BASE))
            .configs()
            .unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("instance 40") && msg.contains("instance 0"),
            "{msg}"
        );
        assert!(msg.contains("--remote-base-port"), "{msg}");
        let c = plan(100, Some(24540)).configs().unwrap();
        assert_eq!(c[99].bind.port(), 14679);
        assert_eq!(c[99].remotes[0].port(), 24639);
        assert_eq!(c[57].system_id, 58);
    }

    #[test]
    fn impossible_plans_are_refused() {
        assert!(plan(0, None).configs().is_err());
        assert!(
            plan(256, Some(24540)).configs().is_err(),
            "system ids end at 255"
        );
        let mut p = plan(3, Some(65534));
        assert!(p.configs().is_err(), "remote port past 65535");
        p.remote_base = None;
        p.first.bind.set_port(65534);
        assert!(p.configs().is_err(), "bind port past 65535");
        let mut p = plan(2, None);
        p.spacing = f64::NAN;
        assert!(p.configs().is_err());
        // A shared remote on a bound port is a clash too.
        let mut p = plan(3, None);
        p.shared_remotes = vec!["127.0.0.1:14581".parse().unwrap()];
        assert!(p
            .configs()
            .unwrap_err()
            .to_string()
            .contains("instance 1 binds"));
    }

    #[test]
    fn port_zero_binds_each_vehicle_where_the_os_says() {
        let mut p = plan(5, None);
        p.first.bind = "127.0.0.1:0".parse().unwrap();
        let c = p.configs().unwrap();
        assert!(c.iter().all(|v| v.bind.port() == 0));
    }

    #[test]
    fn every_vehicle_of_a_swarm_runs_at_its_speed_and_a_bad_one_is_refused() {
        let mut p = plan(4, None);
        p.first.settings.simulation.speed = 5.0;
        let c = p.configs().unwrap();
        assert!(c.iter().all(|v| v.settings.simulation.speed == 5.0));
        assert!(c.iter().all(|v| v.validate().is_ok()));
        for bad in [0.0, -1.0, f64::NAN, 1e6] {
            let mut v = c[0].clone();
            v.settings.simulation.speed = bad;
            assert!(v.validate().is_err(), "speed {bad}");
        }
        let mut v = c[0].clone();
        v.lockstep = true;
        assert!(v.validate().unwrap_err().to_string().contains("--speed"));
    }

    #[test]
    fn tlogs_get_the_instance_in_their_name() {
        let mut p = plan(2, None);
        p.first.tlog = Some("/tmp/run/flight.tlog".into());
        let c = p.configs().unwrap();
        assert_eq!(
            c[1].tlog.as_deref(),
            Some(std::path::Path::new("/tmp/run/flight-1.tlog"))
        );
    }

    #[test]
    fn a_swarm_is_described_in_one_line() {
        let plan = Plan {
            first: Config::for_instance(0),
            count: 100,
            remote_base: Some(24540),
            shared_remotes: vec![SocketAddr::from(([127, 0, 0, 1], 14550))],
            spacing: 2.0,
        };
        let line = describe(&plan.configs().unwrap());
        assert_eq!(
            line,
            "100 vehicles (real time): systems 1-100 on UDP 14580-14679, streaming to \
             127.0.0.1:24540-24639 (one each) and 127.0.0.1:14550"
        );
    }
}
