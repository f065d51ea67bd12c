//! The geofence as PX4 enforces it: the fence list's items (MISSION_ITEM_INT, degE7) as zones in
//! the local frame (ENU, m, from home), and whether a position breaches them. No I/O.
//!
//! PX4's rule (navigator `Geofence::isInsidePolygonOrCircle`): a position is inside when it is
//! inside every inclusion zone and outside every exclusion zone; an empty fence allows all.
//! `GF_MAX_HOR_DIST` and `GF_MAX_VER_DIST` (0: off) bound the distance from home and the height.

use crate::home::Home;
use mavlink::dialects::common::{MavCmd, MISSION_ITEM_INT_DATA};
use nalgebra::Vector3;
use serde::Serialize;

/// One geofence zone, ENU m from home.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "shape", rename_all = "lowercase")]
pub enum Zone {
    /// A polygon (east, north vertices).
    Polygon {
        /// Inclusion (stay inside) or exclusion (stay out).
        inclusion: bool,
        /// Vertices, m.
        points: Vec<[f64; 2]>,
    },
    /// A circle.
    Circle {
        /// Inclusion or exclusion.
        inclusion: bool,
        /// Centre (east, north), m.
        center: [f64; 2],
        /// Radius, m.
        radius: f64,
    },
}

impl Zone {
    fn inclusion(&self) -> bool {
        match self {
            Zone::Polygon { inclusion, .. } | Zone::Circle { inclusion, .. } => *inclusion,
        }
    }

    /// Whether (east, north) is inside the zone's shape (PNPOLY for polygons).
    fn covers(&self, p: [f64; 2]) -> bool {
        match self {
            Zone::Circle { center, radius, .. } => {
                (p[0] - center[0]).hypot(p[1] - center[1]) <= *radius
            }
            Zone::Polygon { points, .. } => {
                let mut inside = false;
                let n = points.len();
                for i in 0..n {
                    let (a, b) = (points[i], points[(i + n - 1) % n]);
                    if (a[1] > p[1]) != (b[1] > p[1])
                        && p[0] < (b[0] - a[0]) * (p[1] - a[1]) / (b[1] - a[1]) + a[0]
                    {
                        inside = !inside;
                    }
                }
                inside
            }
        }
    }
}

/// The zones of a fence list: polygons from consecutive vertices (each vertex's `param1` is its
/// polygon's vertex count, as MAVLink's fence protocol says), circles from `param1`'s radius.
pub fn zones(items: &[MISSION_ITEM_INT_DATA], home: &Home) -> Vec<Zone> {
    use MavCmd::*;
    let mut zones = Vec::new();
    let close = |zones: &mut Vec<Zone>, (inclusion, _, points): (bool, usize, Vec<[f64; 2]>)| {
        if points.len() >= 3 {
            zones.push(Zone::Polygon { inclusion, points });
        }
    };
    let mut open: Option<(bool, usize, Vec<[f64; 2]>)> = None;
    for i in items {
        let Some(p) = home.place(i) else { continue };
        let polygon = match i.command {
            MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION => Some(true),
            MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION => Some(false),
            _ => None,
        };
        if let Some(inclusion) = polygon {
            let count = if i.param1.is_finite() && i.param1 >= 3.0 {
                i.param1 as usize
            } else {
                3
            };
            let (inc, want, mut points) = match open.take() {
                Some(o) if o.0 == inclusion && o.2.len() < o.1 => o,
                Some(o) => {
                    close(&mut zones, o);
                    (inclusion, count, Vec::new())
                }
                None => (inclusion, count, Vec::new()),
            };
            points.push(p);
            open = Some((inc, want, points));
            continue;
        }
        if let Some(o) = open.take() {
            close(&mut zones, o);
        }
        let inclusion = match i.command {
            MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION => true,
            MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION => false,
            _ => continue,
        };
        if i.param1.is_finite() && i.param1 > 0.0 {
            zones.push(Zone::Circle {
                inclusion,
                center: p,
                radius: i.param1 as f64,
            });
        }
    }
    if let Some(o) = open.take() {
        close(&mut zones, o);
    }
    zones
}

/// Which of the fence's limits a position is past (PX4's three triggers).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Breach {
    /// Outside an inclusion zone or inside an exclusion zone.
    Fence,
    /// Farther from home than `GF_MAX_HOR_DIST`.
    Distance,
    /// Higher above home than `GF_MAX_VER_DIST`.
    Altitude,
}

impl Breach {
    /// PX4's STATUSTEXT for it (commander's geofence check, CRITICAL).
    pub fn text(self) -> &'static str {
        match self {
            Breach::Fence => "Geofence: approaching or outside geofence",
            Breach::Distance => "Geofence: exceeding maximum distance to Home",
            Breach::Altitude => "Geofence: exceeding maximum altitude above Home",
        }
    }
}

/// The fence a vehicle enforces.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Geofence {
    /// The uploaded zones.
    pub zones: Vec<Zone>,
}

impl Geofence {
    /// An inclusion square of half-side `half` m centred on home (for tests).
    #[cfg(test)]
    pub fn square(half: f64) -> Self {
        Geofence {
            zones: vec![Zone::Polygon {
                inclusion: true,
                points: vec![[-half, -half], [half, -half], [half, half], [-half, half]],
            }],
        }
    }

    /// The first limit `position` (ENU m from home) is past, if any: `max_distance` and
    /// `max_height` in m (0 or less: off).
    pub fn breach(
        &self,
        position: &Vector3<f64>,
        max_distance: f64,
        max_height: f64,
    ) -> Option<Breach> {
        let p = [position.x, position.y];
        if max_height > 0.0 && position.z > max_height {
            return Some(Breach::Altitude);
        }
        if max_distance > 0.0 && position.xy().norm() > max_distance {
            return Some(Breach::Distance);
        }
        self.zones
            .iter()
            .any(|z| z.covers(p) != z.inclusion())
            .then_some(Breach::Fence)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(inclusion: bool, half: f64) -> Zone {
        Zone::Polygon {
            inclusion,
            points: vec![[-half, -half], [half, -half], [half, half], [-half, half]],
        }
    }

    #[test]
    fn inside_every_inclusion_and_outside_every_exclusion_as_px4() {
        let f = Geofence {
            zones: vec![
                square(true, 10.0),
                Zone::Circle {
                    inclusion: false,
                    center: [5.0, 5.0],
                    radius: 2.0,
                },
            ],
        };
        let at = |e, n| f.breach(&Vector3::new(e, n, 3.0), 0.0, 0.0);
        assert_eq!(at(0.0, 0.0), None);
        assert_eq!(at(9.9, -9.9), None);
        assert_eq!(at(10.1, 0.0), Some(Breach::Fence), "out of the square");
        assert_eq!(at(5.5, 5.5), Some(Breach::Fence), "in the excluded circle");
        // Two inclusion zones: inside both (PX4 ANDs them), not either.
        let two = Geofence {
            zones: vec![square(true, 10.0), square(true, 3.0)],
        };
        assert!(two.breach(&Vector3::new(5.0, 0.0, 1.0), 0.0, 0.0).is_some());
        assert!(Geofence::default()
            .breach(&Vector3::new(1e4, 0.0, 1e3), 0.0, 0.0)
            .is_none());
    }

    #[test]
    fn distance_and_height_limits_when_set() {
        let f = Geofence::default();
        let p = Vector3::new(30.0, 40.0, 20.0);
        assert_eq!(f.breach(&p, 49.0, 0.0), Some(Breach::Distance));
        assert_eq!(f.breach(&p, 51.0, 0.0), None);
        assert_eq!(f.breach(&p, 0.0, 19.0), Some(Breach::Altitude));
    }
}
