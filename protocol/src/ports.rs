//! PX4 SITL's UDP port rule, written once: instance `i` of a simulated vehicle listens on
//! `14580 + i` and streams to an offboard program on `14540 + i` and to the ground station on
//! `14550` (shared by every instance).

use std::net::SocketAddr;

/// A vehicle instance's own port, less its instance number (PX4 SITL: `14580 + i`).
pub const VEHICLE_BASE: u16 = 14580;
/// An offboard program's port for instance `i`, less `i` (MAVSDK's default `udpin` 14540).
pub const OFFBOARD_BASE: u16 = 14540;
/// The ground station's port, one for every instance (QGroundControl, MAVProxy).
pub const GCS: u16 = 14550;

/// Where instance `i` binds by default: every interface, its vehicle port.
pub fn vehicle_bind(i: u8) -> SocketAddr {
    SocketAddr::from(([0, 0, 0, 0], VEHICLE_BASE + u16::from(i)))
}

/// Where instance `i` streams by default: its offboard program and the ground station, on
/// loopback.
pub fn vehicle_remotes(i: u8) -> [SocketAddr; 2] {
    [
        SocketAddr::from(([127, 0, 0, 1], OFFBOARD_BASE + u16::from(i))),
        SocketAddr::from(([127, 0, 0, 1], GCS)),
    ]
}

/// The address `offboard fly` connects to by default: instance 0 on loopback.
pub const DEFAULT_VEHICLE_ADDRESS: &str = "udpout:127.0.0.1:14580";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instance_ports_follow_px4_sitl() {
        assert_eq!(vehicle_bind(2).port(), 14582);
        let [o, g] = vehicle_remotes(7);
        assert_eq!((o.port(), g.port()), (14547, 14550));
        assert!(o.ip().is_loopback() && g.ip().is_loopback());
        assert_eq!(
            DEFAULT_VEHICLE_ADDRESS,
            format!("udpout:127.0.0.1:{}", VEHICLE_BASE)
        );
    }
}
