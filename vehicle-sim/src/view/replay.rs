//! A `.tlog` (ours, the offboard's, MAVProxy's, QGroundControl's) as a timeline the page plays:
//! every frame run through the same [`Track`] fold the live view uses, sampled every
//! [`SAMPLE_PERIOD`] of the vehicles' own clock. No I/O: bytes in, a [`Replay`] out.
//!
//! - A vehicle is a system whose HEARTBEAT names an autopilot (a ground station's or an
//!   offboard controller's names none).
//! - The clock is the first vehicle's `time_boot_ms`, so a lockstep flight, recorded in well
//!   under a second of wall time, replays at the pace it was flown in; a reboot (its clock going
//!   back) continues the timeline rather than rewinding it.
//! - Setpoints sent to a vehicle are shown as it would validate them; a POSITION_TARGET_LOCAL_NED
//!   from a non-vehicle (the offboard's reference) is drawn for the vehicle it last addressed.
//! - Mission, fence and rally lists are taken when a transfer (either way) completes, placed
//!   from the vehicle's HOME_POSITION (or, without one, from its first GLOBAL_POSITION_INT less
//!   its local position).

use super::plan::PlanView;
use super::track::{Track, VehicleFrame};
use crate::home::Home;
use mavlink::dialects::common::*;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};

/// The timeline's step, s of the vehicles' clock (20 Hz).
pub const SAMPLE_PERIOD: f64 = 0.05;

/// A replay: frames in time order, and the lists as they changed.
#[derive(Debug, Clone, Serialize)]
pub struct Replay {
    /// Length, s.
    pub duration: f64,
    /// Frames every [`SAMPLE_PERIOD`].
    pub frames: Vec<ReplayFrame>,
    /// Each vehicle's lists from time `t` on.
    pub plans: Vec<TimedPlan>,
    /// Records read.
    pub records: usize,
}

/// Every vehicle at one time.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayFrame {
    /// s from the start.
    pub t: f64,
    /// The vehicles that have a position by then.
    pub vehicles: Vec<VehicleFrame>,
}

/// A vehicle's lists from `t` on.
#[derive(Debug, Clone, Serialize)]
pub struct TimedPlan {
    /// s from the start.
    pub t: f64,
    /// The lists.
    pub plan: PlanView,
}

#[derive(Debug)]
struct Vehicle {
    component: u8,
    track: Track,
    home: Option<Home>,
    last_local: Option<(f64, f64, f64)>,
    lists: [Vec<MISSION_ITEM_INT_DATA>; 3],
    pending: [Option<(u16, BTreeMap<u16, MISSION_ITEM_INT_DATA>)>; 3],
}

fn kind_index(kind: MavMissionType) -> Option<usize> {
    match kind {
        MavMissionType::MAV_MISSION_TYPE_MISSION => Some(0),
        MavMissionType::MAV_MISSION_TYPE_FENCE => Some(1),
        MavMissionType::MAV_MISSION_TYPE_RALLY => Some(2),
        _ => None,
    }
}

const KINDS: [MavMissionType; 3] = [
    MavMissionType::MAV_MISSION_TYPE_MISSION,
    MavMissionType::MAV_MISSION_TYPE_FENCE,
    MavMissionType::MAV_MISSION_TYPE_RALLY,
];

/// The fold over a whole log.
#[derive(Default)]
struct Builder {
    vehicles: BTreeMap<u8, Vehicle>,
    /// Vehicles in the order they appeared (the first one's clock and home lead).
    order: Vec<u8>,
    /// The system each non-vehicle sender last sent a setpoint to.
    addressed: HashMap<u8, u8>,
    origin: Option<Home>,
    clock: Clock,
    next_sample: f64,
    out: Vec<ReplayFrame>,
    plans: Vec<TimedPlan>,
}

/// The first vehicle's clock made monotonic.
#[derive(Debug, Default)]
struct Clock {
    start: Option<f64>,
    last: f64,
    offset: f64,
}

impl Clock {
    /// Time from the start for a vehicle time `t` (s).
    fn at(&mut self, t: f64) -> f64 {
        let start = *self.start.get_or_insert(t);
        if t + self.offset < self.last {
            // Rebooted: carry on from where it was.
            self.offset = self.last - t;
        }
        self.last = t + self.offset;
        self.last - start
    }

    fn now(&self) -> f64 {
        self.start.map_or(0.0, |s| self.last - s)
    }
}

impl Builder {
    fn is_vehicle_frame(&self, sys: u8, comp: u8) -> bool {
        self.vehicles.get(&sys).is_some_and(|v| v.component == comp)
    }

    fn heartbeat(&mut self, sys: u8, comp: u8, h: &HEARTBEAT_DATA) {
        if h.autopilot == MavAutopilot::MAV_AUTOPILOT_INVALID || self.vehicles.contains_key(&sys) {
            return;
        }
        self.vehicles.insert(
            sys,
            Vehicle {
                component: comp,
                track: Track::new(sys, [0.0; 2]),
                home: None,
                last_local: None,
                lists: Default::default(),
                pending: Default::default(),
            },
        );
        self.order.push(sys);
    }

    fn take(&mut self, sys: u8, comp: u8, m: &MavMessage) {
        if let MavMessage::HEARTBEAT(h) = m {
            self.heartbeat(sys, comp, h);
        }
        if self.is_vehicle_frame(sys, comp) {
            self.heard_from_vehicle(sys, m);
        } else {
            self.heard_from_other(sys, m);
        }
    }

    fn heard_from_vehicle(&mut self, sys: u8, m: &MavMessage) {
        let Some(v) = self.vehicles.get_mut(&sys) else {
            return;
        };
        v.track.heard_from_vehicle(m);
        let mut placed = false;
        match m {
            MavMessage::LOCAL_POSITION_NED(p) => {
                v.last_local = Some((p.x as f64, p.y as f64, p.z as f64));
                if self.order.first() == Some(&sys) {
                    self.clock.at(p.time_boot_ms as f64 * 1e-3);
                }
            }
            MavMessage::HOME_POSITION(h) => {
                let home = Home {
                    latitude: protocol::frames::e7_to_degrees(h.latitude),
                    longitude: protocol::frames::e7_to_degrees(h.longitude),
                    altitude: h.altitude as f64 * 1e-3,
                };
                placed = v.home != Some(home);
                v.home = Some(home);
            }
            MavMessage::GLOBAL_POSITION_INT(g) if v.home.is_none() => {
                if let Some((n, e, d)) = v.last_local {
                    let here = Home {
                        latitude: protocol::frames::e7_to_degrees(g.lat),
                        longitude: protocol::frames::e7_to_degrees(g.lon),
                        altitude: g.alt as f64 * 1e-3,
                    };
                    let (lat, lon) = here.geodetic(-n, -e);
                    v.home = Some(Home {
                        latitude: lat,
                        longitude: lon,
                        altitude: here.altitude + d,
                    });
                    placed = true;
                }
            }
            _ => {}
        }
        self.mission_message(Some(sys), m);
        if placed {
            self.place(sys);
        }
    }

    fn heard_from_other(&mut self, sys: u8, m: &MavMessage) {
        let target = match m {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(p) => Some(p.target_system),
            MavMessage::SET_ATTITUDE_TARGET(a) => Some(a.target_system),
            // HIL_ACTUATOR_CONTROLS names no target: the one this sender last addressed, or the
            // only vehicle.
            MavMessage::HIL_ACTUATOR_CONTROLS(_) => self
                .addressed
                .get(&sys)
                .copied()
                .or_else(|| (self.order.len() == 1).then(|| self.order[0])),
            _ => None,
        };
        if let Some(t) = target {
            self.addressed.insert(sys, t);
            if let Some(v) = self.vehicles.get_mut(&t) {
                v.track.sent_to_vehicle(m);
            }
        }
        if let MavMessage::POSITION_TARGET_LOCAL_NED(p) = m {
            let to = self
                .addressed
                .get(&sys)
                .copied()
                .or_else(|| (self.order.len() == 1).then(|| self.order[0]));
            if let Some(v) = to.and_then(|t| self.vehicles.get_mut(&t)) {
                v.track.reference(p);
            }
        }
        self.mission_message(None, m);
    }

    /// A mission-protocol message: `from_vehicle` is the sender if it is a vehicle (a download),
    /// else the list is the target's (an upload).
    fn mission_message(&mut self, from_vehicle: Option<u8>, m: &MavMessage) {
        let (target, kind, what) = match m {
            MavMessage::MISSION_COUNT(c) => (c.target_system, c.mission_type, Some(c.count)),
            MavMessage::MISSION_ITEM_INT(i) => (i.target_system, i.mission_type, None),
            MavMessage::MISSION_CLEAR_ALL(c) => (c.target_system, c.mission_type, Some(0)),
            _ => return,
        };
        let sys = from_vehicle.unwrap_or(target);
        let Some(k) = kind_index(kind) else { return };
        let Some(v) = self.vehicles.get_mut(&sys) else {
            return;
        };
        match (m, what) {
            (MavMessage::MISSION_CLEAR_ALL(_), _) => {
                v.pending[k] = None;
                v.lists[k].clear();
            }
            (_, Some(count)) => {
                v.pending[k] = Some((count, BTreeMap::new()));
                if count > 0 {
                    return;
                }
                v.lists[k].clear();
            }
            (MavMessage::MISSION_ITEM_INT(i), None) => {
                let Some((count, items)) = &mut v.pending[k] else {
                    return;
                };
                items.insert(i.seq, i.clone());
                if items.len() < *count as usize {
                    return;
                }
                v.lists[k] = items.values().cloned().collect();
                v.pending[k] = None;
            }
            _ => return,
        }
        self.place(sys);
    }

    /// Places vehicle `sys` on the map and its lists from its home, if known.
    fn place(&mut self, sys: u8) {
        if self.origin.is_none() && self.order.first() == Some(&sys) {
            self.origin = self.vehicles.get(&sys).and_then(|v| v.home);
            if self.origin.is_some() {
                let all: Vec<u8> = self.order.iter().copied().filter(|s| *s != sys).collect();
                for s in all {
                    self.place(s);
                }
            }
        }
        let t = self.clock.now();
        let Some(v) = self.vehicles.get_mut(&sys) else {
            return;
        };
        let Some(home) = v.home else { return };
        if let Some(origin) = self.origin {
            let [e, n] = origin.enu(home.latitude, home.longitude);
            v.track.set_home([e as f32, n as f32]);
        }
        let mut plan = PlanView {
            id: sys,
            ..PlanView::default()
        };
        for (k, kind) in KINDS.iter().enumerate() {
            plan.set(*kind, &v.lists[k], &home);
        }
        if plan.mission.is_empty() && plan.fence.is_empty() && plan.rally.is_empty() {
            let had = self.plans.iter().rev().find(|p| p.plan.id == sys);
            if had.is_none_or(|p| p.plan == plan) {
                return;
            }
        }
        self.plans.push(TimedPlan { t, plan });
    }

    /// A frame of every positioned vehicle, if the clock has passed the next sample.
    fn sample(&mut self) {
        let t = self.clock.now();
        if self.clock.start.is_none() || t < self.next_sample {
            return;
        }
        // On the grid k * SAMPLE_PERIOD, robust to a time a rounding below a grid point.
        self.next_sample = ((t / SAMPLE_PERIOD + 1e-6).floor() + 1.0) * SAMPLE_PERIOD - 1e-9;
        let vehicles = self
            .order
            .iter()
            .filter_map(|s| self.vehicles[s].track.frame().cloned())
            .collect();
        self.out.push(ReplayFrame { t, vehicles });
    }
}

/// The replay of a `.tlog`'s bytes; an error if no vehicle's position is in it.
pub fn from_tlog(bytes: &[u8]) -> Result<Replay, crate::Error> {
    let mut b = Builder::default();
    let mut records = 0usize;
    for r in protocol::tlog::records(bytes) {
        records += 1;
        let Ok(m) = r.frame.decode() else { continue };
        let h = r.frame.header;
        b.take(h.system_id as u8, h.component_id, &m);
        b.sample();
    }
    if b.out.is_empty() {
        return Err(crate::Error::Config(format!(
            "replay: {records} records, no vehicle position (LOCAL_POSITION_NED from a system \
             whose HEARTBEAT names an autopilot) among them"
        )));
    }
    Ok(Replay {
        duration: b.clock.now(),
        frames: b.out,
        plans: b.plans,
        records,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::MavHeader;

    fn rec(out: &mut Vec<u8>, us: u64, sys: u8, comp: u8, m: &MavMessage) {
        out.extend_from_slice(&us.to_be_bytes());
        let h = MavHeader {
            system_id: sys as u32,
            component_id: comp,
            sequence: 0,
        };
        mavlink::write_v2_msg(out, h, m).unwrap();
    }

    fn heartbeat(autopilot: MavAutopilot) -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            autopilot,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            ..Default::default()
        })
    }

    fn local(ms: u32, north: f32) -> MavMessage {
        MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: ms,
            x: north,
            z: -1.0,
            ..Default::default()
        })
    }

    #[test]
    fn a_lockstep_log_plays_on_the_vehicles_clock_with_the_offboards_reference() {
        let mut log = Vec::new();
        // The offboard (255) speaks first; it names no autopilot.
        rec(
            &mut log,
            0,
            255,
            190,
            &heartbeat(MavAutopilot::MAV_AUTOPILOT_INVALID),
        );
        rec(
            &mut log,
            1,
            1,
            1,
            &heartbeat(MavAutopilot::MAV_AUTOPILOT_PX4),
        );
        // 10 s of flight recorded in 10 ms of wall time.
        for k in 0..=200u32 {
            rec(
                &mut log,
                2 + k as u64 * 50,
                1,
                1,
                &local(1000 + k * 50, k as f32 * 0.1),
            );
            let sp = MavMessage::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
                target_system: 1,
                q: [1.0, 0.0, 0.0, 0.0],
                thrust: 0.5,
                type_mask: AttitudeTargetTypemask::from_bits_truncate(7),
                ..Default::default()
            });
            rec(&mut log, 3 + k as u64 * 50, 255, 190, &sp);
            let reference = MavMessage::POSITION_TARGET_LOCAL_NED(POSITION_TARGET_LOCAL_NED_DATA {
                x: k as f32 * 0.1 + 0.5,
                ..Default::default()
            });
            rec(&mut log, 4 + k as u64 * 50, 255, 190, &reference);
        }
        let r = from_tlog(&log).unwrap();
        assert!((r.duration - 10.0).abs() < 1e-9, "{}", r.duration);
        assert_eq!(r.frames.len(), 201, "20 Hz of the vehicle's 10 s");
        let last = &r.frames.last().unwrap().vehicles;
        assert_eq!(last.len(), 1, "the offboard is no vehicle");
        assert!((last[0].pos[1] - 20.0).abs() < 1e-4);
        let reference = last[0].reference.unwrap();
        assert!((reference[1] - 19.9 - 0.5).abs() < 1e-4, "{reference:?}");
        assert!(matches!(
            last[0].setpoint,
            Some(super::super::track::SetpointView::Attitude { .. })
        ));
    }

    #[test]
    fn a_reboot_continues_the_timeline_and_garbage_is_no_replay() {
        let mut log = Vec::new();
        rec(
            &mut log,
            0,
            1,
            1,
            &heartbeat(MavAutopilot::MAV_AUTOPILOT_PX4),
        );
        rec(&mut log, 1, 1, 1, &local(5000, 0.0));
        rec(&mut log, 2, 1, 1, &local(6000, 0.0));
        rec(&mut log, 3, 1, 1, &local(100, 0.0));
        rec(&mut log, 4, 1, 1, &local(1100, 0.0));
        let r = from_tlog(&log).unwrap();
        let times: Vec<f64> = r.frames.iter().map(|f| f.t).collect();
        assert_eq!(times, vec![0.0, 1.0, 2.0], "no rewind");
        assert!(from_tlog(b"not a tlog at all").is_err());
        let mut gcs_only = Vec::new();
        rec(
            &mut gcs_only,
            0,
            255,
            190,
            &heartbeat(MavAutopilot::MAV_AUTOPILOT_INVALID),
        );
        assert!(from_tlog(&gcs_only).is_err());
    }

    #[test]
    fn an_uploaded_mission_is_placed_from_the_home_the_vehicle_reports() {
        let home = Home::default();
        let (lat, lon) = home.geodetic(10.0, 0.0);
        let mut log = Vec::new();
        rec(
            &mut log,
            0,
            1,
            1,
            &heartbeat(MavAutopilot::MAV_AUTOPILOT_PX4),
        );
        rec(&mut log, 1, 1, 1, &local(0, 0.0));
        let hp = MavMessage::HOME_POSITION(HOME_POSITION_DATA {
            latitude: protocol::frames::degrees_to_e7(home.latitude),
            longitude: protocol::frames::degrees_to_e7(home.longitude),
            altitude: protocol::frames::metres_to_mm(home.altitude),
            ..Default::default()
        });
        rec(&mut log, 2, 1, 1, &hp);
        let count = MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            target_system: 1,
            count: 1,
            ..Default::default()
        });
        rec(&mut log, 3, 255, 190, &count);
        let item = MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
            target_system: 1,
            seq: 0,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            x: protocol::frames::degrees_to_e7(lat),
            y: protocol::frames::degrees_to_e7(lon),
            z: 5.0,
            ..Default::default()
        });
        rec(&mut log, 4, 255, 190, &item);
        rec(&mut log, 5, 1, 1, &local(100, 0.0));
        let r = from_tlog(&log).unwrap();
        let plan = &r.plans.last().unwrap().plan;
        assert_eq!(plan.mission.len(), 1);
        assert!(
            (plan.mission[0][1] - 10.0).abs() < 0.02,
            "{:?}",
            plan.mission
        );
    }
}
