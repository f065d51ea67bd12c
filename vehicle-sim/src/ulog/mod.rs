//! The flight log: the ULog file PX4's logger writes (when, `SDLOG_MODE` says: the server
//! decides), with the topics PX4's tools look at ([`topics`]), every parameter, and the
//! vehicle's STATUSTEXTs as logged text. [`encode`] is the file format.
//!
//! No I/O and no clock: [`FlightLog`] turns snapshots of the vehicle (taken after each physics
//! step, at simulated time) into bytes; the server writes them to `log/` in its data folder.

pub mod encode;
pub mod topics;

use encode::{DataOf, Encoder, FormatOf};
use topics::{Snapshot, TOPICS};

/// What the log says about where it came from (ULog `I` messages).
#[derive(Debug, Clone, PartialEq)]
pub struct LogInfo {
    /// `sys_name`.
    pub sys_name: String,
    /// `ver_sw` (the crate's version).
    pub ver_sw: String,
    /// `boot_time_utc_us`: UTC at simulated time 0, µs since 1970 (`None`: unknown).
    pub boot_time_utc_us: Option<u64>,
}

impl Default for LogInfo {
    fn default() -> Self {
        Self {
            sys_name: "vehicle-sim".into(),
            ver_sw: env!("CARGO_PKG_VERSION").into(),
            boot_time_utc_us: None,
        }
    }
}

/// One log being written.
#[derive(Debug)]
pub struct FlightLog {
    enc: Encoder,
    /// When each topic is next due, and when it was last written, µs (simulated time).
    due: Vec<u64>,
    last: Vec<Option<u64>>,
    /// Arming state and mode last logged (vehicle_status is also logged on a change).
    status: (bool, protocol::mode::FlightMode),
}

impl FlightLog {
    /// A log starting now: its definitions (information, the topics' formats, every parameter
    /// with its value now), the subscriptions, and a first sample of each topic present.
    pub fn start(s: &Snapshot, info: &LogInfo) -> Self {
        let v = s.vehicle;
        let t = (v.time() * 1e6).round() as u64;
        let mut enc = Encoder::start(t);
        enc.info_str("sys_name", &info.sys_name);
        enc.info_str("ver_sw", &info.ver_sw);
        enc.info_str("ver_hw", "VEHICLE_SIM");
        enc.info_str("sys_os_name", std::env::consts::OS);
        if let Some(utc) = info.boot_time_utc_us {
            enc.info_u64("boot_time_utc_us", utc);
        }
        enc.info_u32("time_ref_utc", 0);
        for topic in TOPICS {
            let mut f = FormatOf::default();
            (topic.write)(s, &mut f);
            enc.format(topic.name, &f.0);
        }
        for (i, p) in crate::params::PARAMS.iter().enumerate() {
            let value = v.settings.get(i).unwrap_or(f64::NAN);
            if crate::params::is_int(p.name) {
                enc.param_i32(p.name, value as i32);
            } else {
                enc.param_f32(p.name, value as f32);
            }
        }
        for (id, topic) in TOPICS.iter().enumerate() {
            enc.subscribe(id as u16, topic.name);
        }
        let mut log = Self {
            enc,
            due: vec![0; TOPICS.len()],
            last: vec![None; TOPICS.len()],
            status: (v.armed(), v.mode()),
        };
        log.sample(s);
        log
    }

    /// Writes the topics due at the snapshot's time (and vehicle_status on a change of arming
    /// or mode), each at most once a time stamp.
    pub fn sample(&mut self, s: &Snapshot) {
        let v = s.vehicle;
        let t = (v.time() * 1e6).round() as u64;
        let status = (v.armed(), v.mode());
        if status != self.status {
            self.status = status;
            self.due[0] = t;
        }
        for (id, topic) in TOPICS.iter().enumerate() {
            // One sample of a topic a time stamp: a change at a time already logged (a command
            // between two steps) is logged at the next step.
            if t < self.due[id] || self.last[id] == Some(t) || !(topic.present)(v) {
                continue;
            }
            self.last[id] = Some(t);
            // The next sample one interval on, never two at one time.
            self.due[id] = t + topic.interval_us;
            let mut d = DataOf::default();
            (topic.write)(s, &mut d);
            self.enc.data(id as u16, &d.0);
        }
    }

    /// A STATUSTEXT (MAV_SEVERITY `severity`) at simulated time `t` s.
    pub fn text(&mut self, severity: u8, t: f64, text: &str) {
        self.enc
            .text(encode::log_level(severity), (t * 1e6).round() as u64, text);
    }

    /// The bytes written since the last call.
    pub fn take(&mut self) -> Vec<u8> {
        self.enc.take()
    }

    /// The bytes written since the last call, and where in them each ULog message begins.
    pub fn take_with_starts(&mut self) -> (Vec<u8>, Vec<usize>) {
        self.enc.take_with_starts()
    }

    /// Bytes waiting to be taken.
    pub fn pending(&self) -> usize {
        self.enc.pending()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::home::Home;
    use crate::params::Settings;
    use crate::vehicle::Vehicle;

    /// (type, payload) of each message from byte `i` on (16: after the file header).
    fn messages(b: &[u8], mut i: usize) -> Vec<(u8, Vec<u8>)> {
        let mut out = Vec::new();
        while i + 3 <= b.len() {
            let n = usize::from(u16::from_le_bytes([b[i], b[i + 1]]));
            out.push((b[i + 2], b[i + 3..i + 3 + n].to_vec()));
            i += 3 + n;
        }
        out
    }

    fn snapshot(v: &Vehicle) -> Snapshot<'_> {
        Snapshot {
            vehicle: v,
            home: Home::default(),
        }
    }

    #[test]
    fn definitions_come_before_the_first_subscription_and_every_sample_after() {
        let mut v = Vehicle::new(Settings::default());
        v.arm().unwrap();
        let mut log = FlightLog::start(&snapshot(&v), &LogInfo::default());
        for _ in 0..1000 {
            v.step(1e-3);
            log.sample(&snapshot(&v));
        }
        let m = messages(&log.take(), 16);
        let first_a = m.iter().position(|(k, _)| *k == b'A').unwrap();
        assert!(m[..first_a].iter().all(|(k, _)| b"BIFP".contains(k)));
        assert!(m[first_a..].iter().all(|(k, _)| b"ADL".contains(k)));
        let params = m.iter().filter(|(k, _)| *k == b'P').count();
        assert_eq!(params, crate::params::PARAMS.len());
        assert_eq!(m.iter().filter(|(k, _)| *k == b'F').count(), TOPICS.len());
    }

    #[test]
    fn each_topic_is_sampled_at_its_interval() {
        let mut v = Vehicle::new(Settings::default());
        v.arm().unwrap();
        v.takeoff(None).unwrap();
        let mut log = FlightLog::start(&snapshot(&v), &LogInfo::default());
        log.take();
        // Two seconds at 1 kHz.
        for _ in 0..2000 {
            v.step(1e-3);
            log.sample(&snapshot(&v));
        }
        let mut count = vec![0; TOPICS.len()];
        let mut last_t = vec![0u64; TOPICS.len()];
        for (k, p) in messages(&log.take(), 0) {
            if k == b'D' {
                let id = usize::from(u16::from_le_bytes([p[0], p[1]]));
                let t = u64::from_le_bytes(p[2..10].try_into().unwrap());
                assert!(t > last_t[id], "{}: time goes forward", TOPICS[id].name);
                last_t[id] = t;
                count[id] += 1;
            }
        }
        for (id, topic) in TOPICS.iter().enumerate() {
            let expected = 2_000_000 / topic.interval_us;
            assert!(
                count[id] == expected || count[id] + 1 == expected,
                "{}: {} samples in 2 s, expected {expected}",
                topic.name,
                count[id]
            );
        }
    }

    #[test]
    fn a_change_of_mode_logs_the_status_at_once_but_never_twice_a_time_stamp() {
        let mut v = Vehicle::new(Settings::default());
        v.arm().unwrap();
        let mut log = FlightLog::start(&snapshot(&v), &LogInfo::default());
        log.take();
        let status = |b: &[u8]| -> Vec<u64> {
            messages(b, 0)
                .into_iter()
                .filter(|(k, p)| *k == b'D' && p[..2] == [0, 0])
                .map(|(_, p)| u64::from_le_bytes(p[2..10].try_into().unwrap()))
                .collect()
        };
        // A command before the next step: the change is at a time already logged (0).
        v.takeoff(None).unwrap();
        log.sample(&snapshot(&v));
        assert!(status(&log.take()).is_empty(), "not twice at one time");
        v.step(1e-3);
        log.sample(&snapshot(&v));
        assert_eq!(status(&log.take()), [1000], "logged at the next step");
        v.step(1e-3);
        log.sample(&snapshot(&v));
        assert!(status(&log.take()).is_empty(), "then at its interval");
    }
}
