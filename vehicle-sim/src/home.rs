//! Home: where the local origin is on the Earth, and the flat-Earth map between local
//! north/east offsets (m) and latitude/longitude (deg) that GLOBAL_POSITION_INT, GPS_RAW_INT,
//! HOME_POSITION and mission items use.

use mavlink::dialects::common::{MavFrame, MISSION_ITEM_INT_DATA};
use protocol::frames;

/// Where the local origin is on the Earth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Home {
    /// deg.
    pub latitude: f64,
    /// deg.
    pub longitude: f64,
    /// m above mean sea level.
    pub altitude: f64,
}

impl Default for Home {
    /// PX4 SITL's default home (Zurich).
    fn default() -> Self {
        Self {
            latitude: 47.397742,
            longitude: 8.545594,
            altitude: 488.0,
        }
    }
}

impl Home {
    /// Latitude and longitude (deg) of a local NED offset (m), flat-Earth.
    pub fn geodetic(&self, north: f64, east: f64) -> (f64, f64) {
        frames::north_east_to_geodetic(self.latitude, self.longitude, north, east)
    }

    /// MAVLink's integer position of a local NED offset `p` (m): (lat degE7, lon degE7,
    /// altitude mm above mean sea level).
    pub fn global_int(&self, p: &nalgebra::Vector3<f64>) -> (i32, i32, i32) {
        let (lat, lon) = self.geodetic(p.x, p.y);
        (
            frames::degrees_to_e7(lat),
            frames::degrees_to_e7(lon),
            frames::metres_to_mm(self.altitude - p.z),
        )
    }

    /// MAVLink's integer position of home itself: (lat degE7, lon degE7, altitude mm above
    /// mean sea level).
    pub fn origin_int(&self) -> (i32, i32, i32) {
        (
            frames::degrees_to_e7(self.latitude),
            frames::degrees_to_e7(self.longitude),
            frames::metres_to_mm(self.altitude),
        )
    }

    /// The local NED offset (north, east), m, of a latitude and longitude (deg): the inverse
    /// of [`Home::geodetic`].
    pub fn local(&self, latitude: f64, longitude: f64) -> (f64, f64) {
        frames::geodetic_to_north_east(self.latitude, self.longitude, latitude, longitude)
    }

    /// The local ENU offset `[east, north]`, m, of a latitude and longitude (deg), through
    /// `protocol::frames`.
    pub fn enu(&self, latitude: f64, longitude: f64) -> [f64; 2] {
        let (north, east) = self.local(latitude, longitude);
        frames::north_east_to_enu(north, east)
    }

    /// (east, north), m, of a mission, fence or rally item, if it has a finite, non-zero
    /// position in a global frame.
    pub fn place(&self, item: &MISSION_ITEM_INT_DATA) -> Option<[f64; 2]> {
        if !is_global(item.frame) || (item.x == 0 && item.y == 0) {
            return None;
        }
        let p = self.enu(frames::e7_to_degrees(item.x), frames::e7_to_degrees(item.y));
        p.iter().all(|x| x.is_finite()).then_some(p)
    }
}

/// Whether an item's `x`/`y` are a latitude and longitude (degE7 in the _INT messages, degrees
/// in MISSION_ITEM); the `_INT` frames are deprecated, but older ground stations still send them.
#[allow(deprecated)]
pub fn is_global(frame: MavFrame) -> bool {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geodetic_offsets() {
        let h = Home::default();
        let (lat, lon) = h.geodetic(111.32, 0.0);
        assert!((lat - h.latitude - 0.001).abs() < 2e-6, "{lat}");
        assert_eq!(lon, h.longitude);
        let (_, lon) = h.geodetic(0.0, 100.0);
        assert!(lon > h.longitude);
    }

    #[test]
    fn local_inverts_geodetic() {
        let h = Home::default();
        let (lat, lon) = h.geodetic(-250.0, 1234.5);
        let (n, e) = h.local(lat, lon);
        assert!(
            (n + 250.0).abs() < 1e-6 && (e - 1234.5).abs() < 1e-6,
            "{n} {e}"
        );
    }
}
