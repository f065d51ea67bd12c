//! A vehicle's mission, geofence and rally points as the view draws them: the items of each
//! list (MISSION_ITEM_INT, latitude and longitude in degE7) placed in the vehicle's local frame
//! (ENU, m, from its home). No I/O.

use crate::home::Home;
use mavlink::dialects::common::*;
use serde::Serialize;

/// What the view draws of one vehicle's lists, ENU m from its home.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct PlanView {
    /// System id.
    pub id: u8,
    /// The mission's positions in order (east, north, up above home).
    pub mission: Vec<[f64; 3]>,
    /// Fence shapes.
    pub fence: Vec<FenceShape>,
    /// Rally points.
    pub rally: Vec<[f64; 3]>,
}

/// One geofence shape.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "shape", rename_all = "lowercase")]
pub enum FenceShape {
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

/// Whether an item's `x`/`y` are a latitude and longitude in degE7 (the `_INT` frames are
/// deprecated, but older ground stations still send them).
#[allow(deprecated)]
fn global(frame: MavFrame) -> bool {
    use MavFrame::*;
    matches!(
        frame,
        MAV_FRAME_GLOBAL
            | MAV_FRAME_GLOBAL_RELATIVE_ALT
            | MAV_FRAME_GLOBAL_INT
            | MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
            | MAV_FRAME_GLOBAL_TERRAIN_ALT
            | MAV_FRAME_GLOBAL_TERRAIN_ALT_INT
    )
}

/// (east, north) of an item from `home`, if it has a finite, non-zero position.
fn place(item: &MISSION_ITEM_INT_DATA, home: &Home) -> Option<[f64; 2]> {
    if !global(item.frame) || (item.x == 0 && item.y == 0) {
        return None;
    }
    let (north, east) = home.local(item.x as f64 * 1e-7, item.y as f64 * 1e-7);
    (north.is_finite() && east.is_finite()).then_some([east, north])
}

/// Height above home of an item, m (AMSL frames less home's altitude).
#[allow(deprecated)]
fn height(item: &MISSION_ITEM_INT_DATA, home: &Home) -> f64 {
    use MavFrame::*;
    let z = item.z as f64;
    let h = match item.frame {
        MAV_FRAME_GLOBAL | MAV_FRAME_GLOBAL_INT => z - home.altitude,
        _ => z,
    };
    if h.is_finite() {
        h
    } else {
        0.0
    }
}

impl PlanView {
    /// The mission's positioned items (waypoints, loiters, takeoff and land with a position).
    pub fn set_mission(&mut self, items: &[MISSION_ITEM_INT_DATA], home: &Home) {
        self.mission = items
            .iter()
            .filter_map(|i| place(i, home).map(|[e, n]| [e, n, height(i, home)]))
            .collect();
    }

    /// The fence: polygons from consecutive vertices (each vertex's `param1` is its polygon's
    /// vertex count, as MAVLink's fence protocol says), circles from `param1`'s radius.
    pub fn set_fence(&mut self, items: &[MISSION_ITEM_INT_DATA], home: &Home) {
        use MavCmd::*;
        self.fence.clear();
        let mut open: Option<(bool, usize, Vec<[f64; 2]>)> = None;
        for i in items {
            let Some(p) = place(i, home) else { continue };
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
                        self.close(o);
                        (inclusion, count, Vec::new())
                    }
                    None => (inclusion, count, Vec::new()),
                };
                points.push(p);
                open = Some((inc, want, points));
                continue;
            }
            if let Some(o) = open.take() {
                self.close(o);
            }
            let inclusion = match i.command {
                MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION => true,
                MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION => false,
                _ => continue,
            };
            if i.param1.is_finite() && i.param1 > 0.0 {
                self.fence.push(FenceShape::Circle {
                    inclusion,
                    center: p,
                    radius: i.param1 as f64,
                });
            }
        }
        if let Some(o) = open.take() {
            self.close(o);
        }
    }

    fn close(&mut self, (inclusion, _, points): (bool, usize, Vec<[f64; 2]>)) {
        if points.len() >= 3 {
            self.fence.push(FenceShape::Polygon { inclusion, points });
        }
    }

    /// Rally points.
    pub fn set_rally(&mut self, items: &[MISSION_ITEM_INT_DATA], home: &Home) {
        self.rally = items
            .iter()
            .filter(|i| i.command == MavCmd::MAV_CMD_NAV_RALLY_POINT)
            .filter_map(|i| place(i, home).map(|[e, n]| [e, n, height(i, home)]))
            .collect();
    }

    /// The list of `kind`.
    pub fn set(&mut self, kind: MavMissionType, items: &[MISSION_ITEM_INT_DATA], home: &Home) {
        match kind {
            MavMissionType::MAV_MISSION_TYPE_MISSION => self.set_mission(items, home),
            MavMissionType::MAV_MISSION_TYPE_FENCE => self.set_fence(items, home),
            MavMissionType::MAV_MISSION_TYPE_RALLY => self.set_rally(items, home),
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn item(command: MavCmd, north: f64, east: f64, param1: f32) -> MISSION_ITEM_INT_DATA {
        let home = Home::default();
        let (lat, lon) = home.geodetic(north, east);
        MISSION_ITEM_INT_DATA {
            command,
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            x: (lat * 1e7).round() as i32,
            y: (lon * 1e7).round() as i32,
            z: 10.0,
            param1,
            ..Default::default()
        }
    }

    fn near(a: [f64; 2], b: [f64; 2]) -> bool {
        (a[0] - b[0]).abs() < 0.02 && (a[1] - b[1]).abs() < 0.02
    }

    #[test]
    fn mission_items_are_placed_east_north_up() {
        let home = Home::default();
        let mut p = PlanView::default();
        let mut takeoff = item(MavCmd::MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 0.0);
        (takeoff.x, takeoff.y) = (0, 0); // no position: not drawn
        let items = [
            takeoff,
            item(MavCmd::MAV_CMD_NAV_WAYPOINT, 10.0, 5.0, 0.0),
            item(MavCmd::MAV_CMD_NAV_WAYPOINT, -3.0, 0.0, 0.0),
        ];
        p.set(MavMissionType::MAV_MISSION_TYPE_MISSION, &items, &home);
        assert_eq!(p.mission.len(), 2);
        assert!(
            near([p.mission[0][0], p.mission[0][1]], [5.0, 10.0]),
            "{:?}",
            p.mission
        );
        assert_eq!(p.mission[0][2], 10.0);
        assert!(near([p.mission[1][0], p.mission[1][1]], [0.0, -3.0]));
    }

    #[test]
    fn fence_polygons_circles_and_rally_points() {
        use MavCmd::*;
        let home = Home::default();
        let mut p = PlanView::default();
        let fence = [
            item(MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 20.0, 20.0, 3.0),
            item(MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 20.0, -20.0, 3.0),
            item(MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, -20.0, 0.0, 3.0),
            item(MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 5.0, 5.0, 2.5),
            // A polygon of two vertices is no polygon: not drawn.
            item(MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, 1.0, 1.0, 3.0),
            item(MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, 2.0, 1.0, 3.0),
        ];
        p.set(MavMissionType::MAV_MISSION_TYPE_FENCE, &fence, &home);
        assert_eq!(p.fence.len(), 2, "{:?}", p.fence);
        let FenceShape::Polygon { inclusion, points } = &p.fence[0] else {
            panic!()
        };
        assert!(*inclusion && points.len() == 3 && near(points[1], [-20.0, 20.0]));
        let FenceShape::Circle {
            inclusion,
            center,
            radius,
        } = &p.fence[1]
        else {
            panic!()
        };
        assert!(!inclusion && near(*center, [5.0, 5.0]) && *radius == 2.5);
        p.set(
            MavMissionType::MAV_MISSION_TYPE_RALLY,
            &[item(MAV_CMD_NAV_RALLY_POINT, 0.0, 30.0, 0.0)],
            &home,
        );
        assert!(near([p.rally[0][0], p.rally[0][1]], [30.0, 0.0]));
    }
}
