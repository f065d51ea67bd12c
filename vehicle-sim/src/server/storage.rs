//! The data folder on the link's side ([`crate::store`]): what is loaded at start, what is
//! written when it changes, and the acknowledgments held until their write is on disk.

use crate::params::{Settings, PARAMS};
use crate::store::{self, format, Store, StoreError};
use mavlink::dialects::common::{MavMessage, MavMissionType, MISSION_ITEM_INT_DATA};
use protocol::link::Link;
use std::net::SocketAddr;
use std::path::Path;

/// The signing timestamp is kept this far ahead of the last one used (60 s), 10 µs.
pub const SIGNING_RESERVE: u64 = 60 * 100_000;

/// An acknowledgment waiting for its write: the generation, to whom (`None`: everyone), what.
pub type Held = (u64, Option<SocketAddr>, MavMessage);

/// What the data folder held at start.
#[derive(Debug, Default)]
pub struct Loaded {
    /// The settings with the stored parameters applied.
    pub settings: Option<Settings>,
    /// The three lists.
    pub mission: Vec<MISSION_ITEM_INT_DATA>,
    /// The geofence.
    pub fence: Vec<MISSION_ITEM_INT_DATA>,
    /// The rally points.
    pub rally: Vec<MISSION_ITEM_INT_DATA>,
    /// The signing timestamp kept.
    pub signing: Option<u64>,
}

impl Loaded {
    /// The one line that says what was restored from `dir` (`None`: nothing was), as PX4 says
    /// what it loads from its parameter file and dataman: the parameters that differ from
    /// `defaults`, the mission, the geofence's zones and the rally points.
    pub fn summary(
        &self,
        dir: &Path,
        defaults: &Settings,
        home: &crate::home::Home,
    ) -> Option<String> {
        let changed = self.settings.as_ref().map_or(0, |s| {
            (0..PARAMS.len())
                .filter(|&i| s.get(i) != defaults.get(i))
                .count()
        });
        let zones = crate::geofence::zones(&self.fence, home);
        let circles = zones
            .iter()
            .filter(|z| matches!(z, crate::geofence::Zone::Circle { .. }))
            .count();
        let polygons = zones.len() - circles;
        let rally = self.rally.len();
        if changed + self.mission.len() + zones.len() + rally == 0 {
            return None;
        }
        let plural =
            |n: usize, one: &str, many: &str| format!("{n} {}", if n == 1 { one } else { many });
        let fence = match (polygons, circles) {
            (0, 0) => "no fence".to_string(),
            (p, 0) => format!("fence of {}", plural(p, "polygon", "polygons")),
            (0, c) => format!("fence of {}", plural(c, "circle", "circles")),
            (p, c) => format!(
                "fence of {} and {}",
                plural(p, "polygon", "polygons"),
                plural(c, "circle", "circles")
            ),
        };
        Some(format!(
            "restored from {}: {}, mission of {}, {fence}, {} (vehicle-sim --reset starts afresh)",
            dir.display(),
            plural(changed, "changed parameter", "changed parameters"),
            plural(self.mission.len(), "item", "items"),
            plural(rally, "rally point", "rally points"),
        ))
    }
}

/// Reads `name` of `dir` with `parse`; a file that does not parse is an error, or, with
/// `reset`, moved aside (its defaults used).
fn load_one<T>(
    dir: &Path,
    name: &str,
    reset: bool,
    parse: impl FnOnce(&str, &str) -> Result<T, StoreError>,
) -> Result<Option<T>, StoreError> {
    let Some(text) = store::read(dir, name)? else {
        return Ok(None);
    };
    let path = dir.join(name).display().to_string();
    match parse(&path, &text) {
        Ok(v) => Ok(Some(v)),
        Err(e) if reset => {
            let to = store::set_aside(dir, name)?;
            tracing::warn!(
                "{e}; moved to {} and started from the defaults",
                to.display()
            );
            Ok(None)
        }
        Err(e) => Err(e),
    }
}

/// The stored parameters of `dir` applied to `base`, each checked as PARAM_SET checks it
/// (`None`: no file).
pub fn load_params(
    dir: &Path,
    base: &Settings,
    reset: bool,
) -> Result<Option<Settings>, StoreError> {
    load_one(dir, store::PARAMS, reset, |file, text| {
        let mut s = base.clone();
        for (name, value, line) in format::parse_params(file, text)? {
            s.set(&name, value).map_err(|e| StoreError::Bad {
                file: file.to_string(),
                line,
                why: e.to_string(),
            })?;
        }
        Ok(s)
    })
}

/// Everything kept in `dir`, checked: each parameter as PARAM_SET would check it, each item as
/// an upload would.
pub fn load(
    dir: &Path,
    base: &Settings,
    home: &crate::home::Home,
    reset: bool,
) -> Result<Loaded, StoreError> {
    let settings = load_params(dir, base, reset)?;
    let list = |name: &str, kind: MavMissionType| {
        load_one(dir, name, reset, |file, text| {
            let items = format::parse_plan(file, text, kind)?;
            for (i, it) in items.iter().enumerate() {
                super::mission::validate(kind, it, home).map_err(|r| StoreError::Bad {
                    file: file.to_string(),
                    line: i + 2,
                    why: format!("item {i} refused: {r:?}"),
                })?;
            }
            Ok(items)
        })
        .map(Option::unwrap_or_default)
    };
    Ok(Loaded {
        settings,
        mission: list(store::MISSION, MavMissionType::MAV_MISSION_TYPE_MISSION)?,
        fence: list(store::FENCE, MavMissionType::MAV_MISSION_TYPE_FENCE)?,
        rally: list(store::RALLY, MavMissionType::MAV_MISSION_TYPE_RALLY)?,
        signing: load_one(dir, store::SIGNING, reset, store::parse_signing)?,
    })
}

/// The text of `signing.toml` for `timestamp`.
pub fn signing_text(timestamp: u64) -> String {
    format!("# No signed frame of this vehicle is stamped at or below this after a restart (10 us since 2015).\ntimestamp = {timestamp}\n")
}

/// The data folder's writer, the defaults, and the acknowledgments held until on disk.
#[derive(Debug)]
pub struct Storage {
    /// The data folder's writer (`None`: keep nothing).
    store: Option<Store>,
    /// The settings before anything stored was applied: what "changed" is measured from, and
    /// what PREFLIGHT_STORAGE resets to.
    defaults: Settings,
    /// Acknowledgments waiting for their write.
    held: Vec<Held>,
    /// The signing timestamp on disk.
    signing_reserved: u64,
}

impl Storage {
    /// The data folder of `config` opened (none: nothing kept), and what it held, checked
    /// against `defaults`.
    pub fn open(config: &crate::Config, defaults: Settings) -> Result<(Self, Loaded), StoreError> {
        let (store, loaded) = match &config.data_dir {
            Some(dir) => {
                let loaded = load(dir, &defaults, &config.home, config.reset_bad_data)?;
                let store = Store::open_slow(dir, config.data_write_delay)?;
                (Some(store), loaded)
            }
            None => (None, Loaded::default()),
        };
        let storage = Self {
            store,
            defaults,
            held: Vec::new(),
            signing_reserved: 0,
        };
        Ok((storage, loaded))
    }

    /// The settings before anything stored was applied.
    pub fn defaults(&self) -> &Settings {
        &self.defaults
    }

    /// The data folder, if there is one.
    pub fn dir(&self) -> Option<&Path> {
        self.store.as_ref().map(|s| s.dir())
    }

    /// Signing with a data folder: our timestamps continue after the kept one, and a new one,
    /// [`SIGNING_RESERVE`] ahead, is on disk before the first frame goes out.
    pub fn start_signing(&mut self, link: &mut Link, kept: Option<u64>) -> Result<(), StoreError> {
        let (Some(store), Some(_)) = (&self.store, link.signing_last_sent()) else {
            return Ok(());
        };
        let kept = kept.unwrap_or(0);
        link.restore_signing(kept);
        let reserved = kept.max(protocol::signing::wall_timestamp()) + SIGNING_RESERVE;
        store::write_atomic(store.dir(), store::SIGNING, &signing_text(reserved))?;
        self.signing_reserved = reserved;
        Ok(())
    }

    /// Keeps the stored signing timestamp [`SIGNING_RESERVE`] ahead of `link`'s last one (half
    /// of it used: a new one written, long before it is reached).
    pub fn renew_signing_reserve(&mut self, link: &Link) {
        let Some(last) = link.signing_last_sent() else {
            return;
        };
        if last + SIGNING_RESERVE / 2 < self.signing_reserved {
            return;
        }
        if let Some(store) = &mut self.store {
            self.signing_reserved = last + SIGNING_RESERVE;
            store.write(store::SIGNING, signing_text(self.signing_reserved));
        }
    }

    /// Writes the parameters of `settings` that differ from the defaults; the generation to
    /// wait for.
    pub fn save_params(&mut self, settings: &Settings) -> Option<u64> {
        let store = self.store.as_mut()?;
        let changed: Vec<(&str, f64)> = PARAMS
            .iter()
            .enumerate()
            .filter_map(|(i, p)| {
                let v = settings.get(i)?;
                (self.defaults.get(i) != Some(v)).then_some((p.name, v))
            })
            .collect();
        Some(store.write(store::PARAMS, format::params_text(&changed)))
    }

    /// Writes `items` as the list of `kind` (mission, fence or rally); the generation to wait
    /// for.
    pub fn save_list(
        &mut self,
        kind: MavMissionType,
        items: &[MISSION_ITEM_INT_DATA],
    ) -> Option<u64> {
        let name = match kind {
            MavMissionType::MAV_MISSION_TYPE_MISSION => store::MISSION,
            MavMissionType::MAV_MISSION_TYPE_FENCE => store::FENCE,
            MavMissionType::MAV_MISSION_TYPE_RALLY => store::RALLY,
            _ => return None,
        };
        let text = format::plan_text(items);
        Some(self.store.as_mut()?.write(name, text))
    }

    /// Sends `m` on `link` (to `to`, or everyone) once generation `generation` is on disk: now
    /// if it is.
    pub fn after_saved(
        &mut self,
        generation: u64,
        to: Option<SocketAddr>,
        m: MavMessage,
        link: &mut Link,
    ) {
        if self.store.as_ref().is_none_or(|s| s.is_durable(generation)) {
            send_held(link, to, &m);
        } else {
            self.held.push((generation, to, m));
        }
    }

    /// The writer reported `generation` on disk (or failed: `error`): the acknowledgments it
    /// held go out (after a failure, with a warning: the change holds until the restart).
    pub fn on_saved(&mut self, generation: u64, error: Option<String>, link: &mut Link) {
        let Some(store) = &mut self.store else {
            return;
        };
        let durable = store.landed(generation);
        if let Some(e) = error {
            let text = format!("Storage: {e}");
            let text: String = text.chars().take(50).collect();
            super::say(
                link,
                mavlink::dialects::common::MavSeverity::MAV_SEVERITY_ERROR,
                &text,
            );
        }
        let held = std::mem::take(&mut self.held);
        for (g, to, m) in held {
            if g <= durable {
                send_held(link, to, &m);
            } else {
                self.held.push((g, to, m));
            }
        }
    }

    /// The next report of the writer thread (never, without a store or once it is gone).
    pub async fn next_saved(&mut self) -> (u64, Option<String>) {
        match &mut self.store {
            Some(s) => match s.saved.recv().await {
                Some(r) => r,
                None => std::future::pending().await,
            },
            None => std::future::pending().await,
        }
    }
}

fn send_held(link: &mut Link, to: Option<SocketAddr>, m: &MavMessage) {
    match to {
        Some(a) => link.send_to(a, m),
        None => link.send(m),
    }
}
