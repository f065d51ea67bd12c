//! The live view in the browser (`vehicle-sim --view ADDR`) and replays of any `.tlog`
//! (`vehicle-sim view FILE.tlog`).
//!
//! | module | concern |
//! |---|---|
//! | [`track`] | one vehicle as shown, folded from the MAVLink messages it sends (no I/O) |
//! | [`plan`] | mission, geofence and rally lists placed in metres (no I/O) |
//! | [`replay`] | a `.tlog`'s bytes -> a timeline of frames (no I/O) |
//! | this module | the [`Board`] the vehicles publish to, one slot each, and their [`Publisher`]s |
//! | [`live`] | the 25 Hz sampler: the board -> server-sent events, bounded, dropping the oldest |
//! | [`http`] | the read-only HTTP server: the page, its script, `/events`, `/replay.json` |
//!
//! Invariants: the simulation never waits for the view (a vehicle writes its slot under a lock
//! held for a copy; the sampler serialises outside it; a client that stops reading loses frames,
//! never delays them for others); the page is built into the binary (no network, no build
//! step); nothing the view serves can command a vehicle.

pub mod http;
pub mod live;
pub mod plan;
pub mod replay;
pub mod track;

use crate::home::Home;
use mavlink::dialects::common::{MavMessage, MavMissionType, MISSION_ITEM_INT_DATA};
use plan::PlanView;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use track::{SetpointView, Track, VehicleFrame};

/// A vehicle publishes its frame at most this often in simulated time, s (50 Hz: the page,
/// sampled at 25 Hz of wall time, is never more than one sample behind).
pub const PUBLISH_PERIOD: f64 = 0.02;
/// What changes slowly (battery, GPS) is folded in at most this often, s of simulated time.
pub const SLOW_PERIOD: f64 = 1.0;
/// With no browser attached, a vehicle publishes only this often, s of simulated time (so the
/// view costs next to nothing unwatched, and a browser that connects finds every slot filled).
pub const IDLE_PUBLISH_PERIOD: f64 = 1.0;
/// ... and at most this often in wall time (lockstep runs far faster than real time; nobody
/// sees more than the sampler takes).
pub const PUBLISH_WALL_PERIOD: Duration = Duration::from_millis(10);

/// What every vehicle of the process last published: one slot a vehicle.
#[derive(Debug)]
pub struct Board {
    origin: Home,
    slots: Vec<Slot>,
    /// Browsers subscribed to the live feed now.
    viewers: AtomicUsize,
}

#[derive(Debug, Default)]
struct Slot {
    frame: Mutex<Option<VehicleFrame>>,
    /// The lists, and how often they changed.
    plan: Mutex<(u64, PlanView)>,
}

/// Locks a slot's mutex; a vehicle task that panicked holding it left a whole value behind
/// (every write is one assignment), so a poisoned lock is still read.
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl Board {
    /// A board for vehicles with these `(system id, home)` and a publisher for each, in order.
    pub fn with_publishers(vehicles: &[(u8, Home)]) -> (Arc<Self>, Vec<Publisher>) {
        let board = Self::new(vehicles);
        let publishers = vehicles
            .iter()
            .enumerate()
            .map(|(i, &(id, home))| board.publisher(i, id, home))
            .collect();
        (board, publishers)
    }

    /// A board for vehicles with these `(system id, home)`; the map's origin is the first's home.
    pub fn new(vehicles: &[(u8, Home)]) -> Arc<Self> {
        let origin = vehicles.first().map_or_else(Home::default, |v| v.1);
        let slots = vehicles
            .iter()
            .map(|&(id, _)| Slot {
                plan: Mutex::new((
                    0,
                    PlanView {
                        id,
                        ..PlanView::default()
                    },
                )),
                ..Slot::default()
            })
            .collect();
        Arc::new(Self {
            origin,
            slots,
            viewers: AtomicUsize::new(0),
        })
    }

    /// A browser subscribed (`true`) or left.
    pub fn watched(&self, subscribed: bool) {
        if subscribed {
            self.viewers.fetch_add(1, Ordering::Relaxed);
        } else {
            self.viewers.fetch_sub(1, Ordering::Relaxed);
        }
    }

    /// Whether any browser is subscribed.
    pub fn has_viewers(&self) -> bool {
        self.viewers.load(Ordering::Relaxed) > 0
    }

    /// Vehicles on the board.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Whether the board has no vehicle.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// The publisher of vehicle `index` (system id `id`, home `home`).
    pub fn publisher(self: &Arc<Self>, index: usize, id: u8, home: Home) -> Publisher {
        let [east, north] = self.origin.enu(home.latitude, home.longitude);
        Publisher {
            board: Arc::clone(self),
            index,
            home,
            track: Track::new(id, [east as f32, north as f32]),
            last: f64::NEG_INFINITY,
            last_slow: f64::NEG_INFINITY,
            next_wall: Instant::now(),
        }
    }

    /// Every published frame, in vehicle order (into `out`, cleared first).
    pub fn frames(&self, out: &mut Vec<VehicleFrame>) {
        out.clear();
        out.extend(self.slots.iter().filter_map(|s| lock(&s.frame).clone()));
    }

    /// The lists of every vehicle whose lists changed since `seen` (one generation a vehicle;
    /// resized and updated here). A `seen` of `u64::MAX` gives every vehicle's.
    pub fn plans_since(&self, seen: &mut Vec<u64>) -> Vec<PlanView> {
        seen.resize(self.slots.len(), 0);
        let mut out = Vec::new();
        for (slot, seen) in self.slots.iter().zip(seen.iter_mut()) {
            let p = lock(&slot.plan);
            if p.0 != *seen {
                *seen = p.0;
                out.push(p.1.clone());
            }
        }
        out
    }
}

/// One vehicle's writer of its slot, held by its server.
#[derive(Debug)]
pub struct Publisher {
    board: Arc<Board>,
    index: usize,
    home: Home,
    track: Track,
    /// Simulated time of the last publication, s.
    last: f64,
    /// ... and of the last slow messages, s.
    last_slow: f64,
    next_wall: Instant,
}

impl Publisher {
    /// Whether a frame is due at simulated time `t` (a clock that went back starts again):
    /// every [`PUBLISH_PERIOD`] while a browser watches, else every [`IDLE_PUBLISH_PERIOD`].
    pub fn due(&self, t: f64, now: Instant) -> bool {
        let period = if self.board.has_viewers() {
            PUBLISH_PERIOD
        } else {
            IDLE_PUBLISH_PERIOD
        };
        (t - self.last >= period || t < self.last) && now >= self.next_wall
    }

    /// Whether the slow messages (battery, GPS: [`SLOW_PERIOD`]) are due with the next frame.
    pub fn slow_due(&self, t: f64) -> bool {
        t - self.last_slow >= SLOW_PERIOD || t < self.last_slow
    }

    /// Folds what the vehicle sends (`messages`) and its setpoint in force into its frame and
    /// publishes it at simulated time `t`.
    pub fn publish<'a>(
        &mut self,
        t: f64,
        now: Instant,
        messages: impl IntoIterator<Item = &'a MavMessage>,
        setpoint: Option<SetpointView>,
    ) {
        for m in messages {
            if matches!(m, MavMessage::SYS_STATUS(_) | MavMessage::GPS_RAW_INT(_)) {
                self.last_slow = t;
            }
            self.track.heard_from_vehicle(m);
        }
        self.track.set_setpoint(setpoint);
        self.last = t;
        self.next_wall = now + PUBLISH_WALL_PERIOD;
        if let (Some(frame), Some(slot)) = (self.track.frame(), self.board.slots.get(self.index)) {
            *lock(&slot.frame) = Some(frame.clone());
        }
    }

    /// The list of `kind` is now `items` (uploaded, cleared or loaded).
    pub fn set_list(&mut self, kind: MavMissionType, items: &[MISSION_ITEM_INT_DATA]) {
        if let Some(slot) = self.board.slots.get(self.index) {
            let mut p = lock(&slot.plan);
            p.1.set(kind, items, &self.home);
            p.0 += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::*;

    #[test]
    fn publishers_fill_their_own_slots_and_homes_are_placed_from_the_first() {
        let a = Home::default();
        let (lat, lon) = a.geodetic(0.0, 6.0);
        let b = Home {
            latitude: lat,
            longitude: lon,
            ..a
        };
        let board = Board::new(&[(1, a), (2, b)]);
        let mut p = board.publisher(1, 2, b);
        let mut out = Vec::new();
        board.frames(&mut out);
        assert!(out.is_empty(), "nothing before a position");
        let now = Instant::now();
        assert!(p.due(0.0, now));
        board.watched(true);
        let m = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            z: -2.0,
            ..Default::default()
        });
        p.publish(0.0, now, [&m], None);
        board.frames(&mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].id, 2);
        assert!((out[0].home[0] - 6.0).abs() < 1e-6, "{:?}", out[0].home);
        assert_eq!(out[0].pos, [0.0, 0.0, 2.0]);
        assert!(
            !p.due(0.01, now + PUBLISH_WALL_PERIOD),
            "50 Hz of simulated time"
        );
        assert!(!p.due(0.05, now), "and 100 Hz of wall time at most");
        assert!(p.due(0.05, now + PUBLISH_WALL_PERIOD));
        board.watched(false);
        assert!(
            !p.due(0.5, now + PUBLISH_WALL_PERIOD),
            "unwatched: once a second"
        );
        assert!(p.due(1.0, now + PUBLISH_WALL_PERIOD));
    }

    #[test]
    fn changed_lists_are_given_once() {
        let home = Home::default();
        let board = Board::new(&[(1, home), (2, home)]);
        let mut seen = Vec::new();
        assert_eq!(board.plans_since(&mut seen).len(), 0, "nothing changed yet");
        let mut p = board.publisher(0, 1, home);
        p.set_list(MavMissionType::MAV_MISSION_TYPE_RALLY, &[]);
        let changed = board.plans_since(&mut seen);
        assert_eq!(changed.len(), 1);
        assert_eq!(changed[0].id, 1);
        assert!(board.plans_since(&mut seen).is_empty());
        assert_eq!(board.plans_since(&mut vec![u64::MAX; 2]).len(), 2);
    }
}
