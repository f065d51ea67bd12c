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

/// One geofence shape: the zone the vehicle enforces.
pub use crate::geofence::Zone as FenceShape;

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
            .filter_map(|i| home.place(i).map(|[e, n]| [e, n, height(i, home)]))
            .collect();
    }

    /// The fence: the zones the vehicle enforces ([`crate::geofence::zones`]).
    pub fn set_fence(&mut self, items: &[MISSION_ITEM_INT_DATA], home: &Home) {
        self.fence = crate::geofence::zones(items, home);
    }

    /// Rally points.
    pub fn set_rally(&mut self, items: &[MISSION_ITEM_INT_DATA], home: &Home) {
        self.rally = items
            .iter()
            .filter(|i| i.command == MavCmd::MAV_CMD_NAV_RALLY_POINT)
            .filter_map(|i| home.place(i).map(|[e, n]| [e, n, height(i, home)]))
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
            x: protocol::frames::degrees_to_e7(lat),
            y: protocol::frames::degrees_to_e7(lon),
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
