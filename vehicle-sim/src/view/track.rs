//! What the view shows of one vehicle, folded from the MAVLink messages it sends (and the
//! setpoints sent to it): the live view feeds it the very messages the streams send, a replay
//! feeds it a `.tlog`'s frames, so both show what a ground station would. No I/O, no clock.
//!
//! Frames: the view's positions are the paper's (ENU: east, north, up, m); attitude is as
//! ATTITUDE reports it (Z-Y-X Euler angles of FRD in NED, rad: `yaw` is the heading, clockwise
//! from north). Conversions go through `protocol::frames`.

use mavlink::dialects::common::*;
use nalgebra::Vector3;
use protocol::frames;
use protocol::mode::FlightMode;
use protocol::setpoint::{self, Setpoint};
use serde::Serialize;
use std::borrow::Cow;

/// One vehicle as the view shows it at one moment. Positions and angles are `f32`, as the
/// messages carry them, and are printed to 1 mm and 0.1 mrad (what a page can show; a third
/// of the bytes a browser is sent 25 times a second).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VehicleFrame {
    /// MAVLink system id.
    pub id: u8,
    /// The vehicle's own clock (`time_boot_ms` of its last position or attitude), s.
    pub t: f64,
    /// Position from its home, ENU, m (LOCAL_POSITION_NED).
    #[serde(serialize_with = "mm3")]
    pub pos: [f32; 3],
    /// Velocity, ENU, m/s.
    #[serde(serialize_with = "mm3")]
    pub vel: [f32; 3],
    /// Its home from the view's origin (east, north), m: where its local frame sits on the map.
    #[serde(serialize_with = "mm2")]
    pub home: [f32; 2],
    /// Roll, pitch, yaw (heading), rad (ATTITUDE).
    #[serde(serialize_with = "angle")]
    pub roll: f32,
    /// Pitch, rad.
    #[serde(serialize_with = "angle")]
    pub pitch: f32,
    /// Heading, rad, clockwise from north.
    #[serde(serialize_with = "angle")]
    pub yaw: f32,
    /// Flight mode (PX4's name; `custom N` for a mode PX4 does not have).
    pub mode: Cow<'static, str>,
    /// Armed (HEARTBEAT's safety-armed flag).
    pub armed: bool,
    /// Battery remaining, % (SYS_STATUS or BATTERY_STATUS; `None`: not reported).
    pub battery: Option<i8>,
    /// Battery voltage, V.
    #[serde(serialize_with = "volts")]
    pub voltage: Option<f32>,
    /// GPS fix type (GPS_RAW_INT: 0 none, 3 3D, ...).
    pub fix: u8,
    /// Satellites visible.
    pub sats: u8,
    /// The setpoint in force, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub setpoint: Option<SetpointView>,
    /// The position an offboard controller reports tracking (its POSITION_TARGET_LOCAL_NED),
    /// ENU, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference: Option<[f32; 3]>,
}

/// `x` rounded to `1 / scale` (its shortest decimal is then short).
fn rounded(x: f32, scale: f32) -> f32 {
    (x * scale).round() / scale
}

fn mm3<S: serde::Serializer>(v: &[f32; 3], s: S) -> Result<S::Ok, S::Error> {
    v.map(|x| rounded(x, 1e3)).serialize(s)
}

fn mm2<S: serde::Serializer>(v: &[f32; 2], s: S) -> Result<S::Ok, S::Error> {
    v.map(|x| rounded(x, 1e3)).serialize(s)
}

fn volts<S: serde::Serializer>(v: &Option<f32>, s: S) -> Result<S::Ok, S::Error> {
    v.map(|x| rounded(x, 1e3)).serialize(s)
}

fn angle<S: serde::Serializer>(v: &f32, s: S) -> Result<S::Ok, S::Error> {
    rounded(*v, 1e4).serialize(s)
}

/// A setpoint as the view shows it (ENU, SI units; `null` per ignored axis).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum SetpointView {
    /// Position and velocity targets, ENU.
    Position {
        /// m.
        pos: [Option<f64>; 3],
        /// m/s.
        vel: [Option<f64>; 3],
    },
    /// Attitude and collective thrust.
    Attitude {
        /// Commanded roll, pitch, yaw (FRD in NED), rad (`None`: rates only).
        euler: Option<[f64; 3]>,
        /// Thrust, fraction of the maximum.
        thrust: f64,
    },
    /// Rotor speeds, fraction of the maximum.
    Rotors {
        /// w_i / w_max, rotors 1..4.
        normalized: [f64; 4],
    },
}

impl SetpointView {
    /// A validated setpoint (ENU/FLU) as shown.
    pub fn of(s: &Setpoint) -> Self {
        match s {
            Setpoint::Position(p) => SetpointView::Position {
                pos: p.position,
                vel: p.velocity,
            },
            Setpoint::Attitude(a) => SetpointView::Attitude {
                euler: a.attitude.map(|q| {
                    let e = frames::euler_zyx(&frames::attitude_enu_flu_to_ned_frd(&q));
                    [e.x, e.y, e.z]
                }),
                thrust: a.thrust,
            },
            Setpoint::Rotors(r) => SetpointView::Rotors {
                normalized: r.normalized,
            },
        }
    }
}

/// The fold: one vehicle's frame, updated message by message.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    frame: VehicleFrame,
    /// A LOCAL_POSITION_NED has been seen (before it, nothing is drawn).
    positioned: bool,
}

impl Track {
    /// Vehicle `id`, its home `home` (east, north) m from the view's origin.
    pub fn new(id: u8, home: [f32; 2]) -> Self {
        Self {
            frame: VehicleFrame {
                id,
                t: 0.0,
                pos: [0.0; 3],
                vel: [0.0; 3],
                home,
                roll: 0.0,
                pitch: 0.0,
                yaw: 0.0,
                mode: Cow::Borrowed("?"),
                armed: false,
                battery: None,
                voltage: None,
                fix: 0,
                sats: 0,
                setpoint: None,
                reference: None,
            },
            positioned: false,
        }
    }

    /// The frame so far (`None` before the vehicle's first position).
    pub fn frame(&self) -> Option<&VehicleFrame> {
        self.positioned.then_some(&self.frame)
    }

    /// Moves the vehicle's home on the map.
    pub fn set_home(&mut self, home: [f32; 2]) {
        self.frame.home = home;
    }

    /// A message the vehicle sent. Non-finite values are not taken (the field keeps its last
    /// value), so a damaged log cannot put NaN on the page.
    pub fn heard_from_vehicle(&mut self, m: &MavMessage) {
        let f = &mut self.frame;
        match m {
            MavMessage::HEARTBEAT(h) => {
                f.armed = h
                    .base_mode
                    .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
                f.mode = mode_name(h);
            }
            MavMessage::LOCAL_POSITION_NED(p) => {
                let pos = Vector3::new(p.x, p.y, p.z).cast::<f64>();
                let vel = Vector3::new(p.vx, p.vy, p.vz).cast::<f64>();
                if pos.iter().chain(vel.iter()).all(|v| v.is_finite()) {
                    f.pos = frames::ned_to_enu(&pos).cast::<f32>().into();
                    f.vel = frames::ned_to_enu(&vel).cast::<f32>().into();
                    f.t = p.time_boot_ms as f64 * 1e-3;
                    self.positioned = true;
                }
            }
            MavMessage::ATTITUDE(a) if [a.roll, a.pitch, a.yaw].iter().all(|v| v.is_finite()) => {
                (f.roll, f.pitch, f.yaw) = (a.roll, a.pitch, a.yaw);
            }
            MavMessage::SYS_STATUS(s) => {
                if s.battery_remaining >= 0 {
                    f.battery = Some(s.battery_remaining);
                }
                if s.voltage_battery != u16::MAX {
                    f.voltage = Some(s.voltage_battery as f32 * 1e-3);
                }
            }
            MavMessage::BATTERY_STATUS(b) if b.battery_remaining >= 0 => {
                f.battery = Some(b.battery_remaining);
            }
            MavMessage::GPS_RAW_INT(g) => {
                f.fix = g.fix_type as u8;
                f.sats = g.satellites_visible;
            }
            _ => {}
        }
    }

    /// A message sent to the vehicle: a setpoint, validated as the vehicle validates it (one
    /// it would refuse is not shown).
    pub fn sent_to_vehicle(&mut self, m: &MavMessage) {
        let parsed = match m {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(p) => {
                setpoint::position_from_mavlink(p).map(Setpoint::Position)
            }
            MavMessage::SET_ATTITUDE_TARGET(a) => {
                setpoint::attitude_from_mavlink(a).map(Setpoint::Attitude)
            }
            MavMessage::HIL_ACTUATOR_CONTROLS(r) => {
                setpoint::rotors_from_mavlink(r).map(Setpoint::Rotors)
            }
            _ => return,
        };
        if let Ok(s) = parsed {
            self.set_setpoint(Some(SetpointView::of(&s)));
        }
    }

    /// The setpoint in force, as the vehicle holds it (live).
    pub fn set_setpoint(&mut self, s: Option<SetpointView>) {
        self.frame.setpoint = s;
    }

    /// An offboard controller's POSITION_TARGET_LOCAL_NED: the position it tracks.
    pub fn reference(&mut self, p: &POSITION_TARGET_LOCAL_NED_DATA) {
        let ned = Vector3::new(p.x, p.y, p.z).cast::<f64>();
        if ned.iter().all(|v| v.is_finite()) {
            self.frame.reference = Some(frames::ned_to_enu(&ned).cast::<f32>().into());
        }
    }
}

/// PX4's name of the HEARTBEAT's mode, or `custom N`.
fn mode_name(h: &HEARTBEAT_DATA) -> Cow<'static, str> {
    let px4 = h.autopilot == MavAutopilot::MAV_AUTOPILOT_PX4;
    match FlightMode::from_custom_mode(h.custom_mode).filter(|_| px4) {
        Some(m) => Cow::Borrowed(m.name()),
        None => Cow::Owned(format!("custom {}", h.custom_mode)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn local(x: f32, y: f32, z: f32) -> MavMessage {
        MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: 1500,
            x,
            y,
            z,
            vx: 1.0,
            vy: 0.0,
            vz: -0.5,
        })
    }

    #[test]
    fn positions_are_shown_east_north_up_from_ned() {
        let mut t = Track::new(3, [4.0, 0.0]);
        assert!(t.frame().is_none(), "nothing drawn before a position");
        // 1 m north, 2 m east, 3 m up.
        t.heard_from_vehicle(&local(1.0, 2.0, -3.0));
        let f = t.frame().unwrap();
        assert_eq!(f.pos, [2.0, 1.0, 3.0]);
        assert_eq!(f.vel, [0.0, 1.0, 0.5], "north 1 m/s, climbing 0.5 m/s");
        assert_eq!(f.t, 1.5);
        assert_eq!(f.home, [4.0, 0.0]);
    }

    #[test]
    fn printed_to_a_millimetre_and_without_what_is_absent() {
        let mut t = Track::new(1, [2.000_000_4, 0.0]);
        t.heard_from_vehicle(&local(1.234_567_8, -0.000_4, -3.0));
        let json = serde_json::to_string(t.frame().unwrap()).unwrap();
        assert!(json.contains(r#""pos":[-0.0,1.235,3.0]"#), "{json}");
        assert!(json.contains(r#""home":[2.0,0.0]"#), "{json}");
        assert!(
            !json.contains("setpoint") && !json.contains("reference"),
            "{json}"
        );
    }

    #[test]
    fn a_non_finite_position_keeps_the_last_one() {
        let mut t = Track::new(1, [0.0; 2]);
        t.heard_from_vehicle(&local(1.0, 2.0, -3.0));
        t.heard_from_vehicle(&local(f32::NAN, 0.0, 0.0));
        assert_eq!(t.frame().unwrap().pos, [2.0, 1.0, 3.0]);
    }

    #[test]
    fn heartbeat_gives_mode_and_arming() {
        let mut t = Track::new(1, [0.0; 2]);
        t.heard_from_vehicle(&local(0.0, 0.0, 0.0));
        t.heard_from_vehicle(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: FlightMode::Offboard.custom_mode(),
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
                | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        }));
        let f = t.frame().unwrap();
        assert_eq!(f.mode, "OFFBOARD");
        assert!(f.armed);
        t.heard_from_vehicle(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 4,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            ..Default::default()
        }));
        let f = t.frame().unwrap();
        assert_eq!(f.mode, "custom 4", "not PX4's numbering");
        assert!(!f.armed);
    }

    #[test]
    fn a_refused_setpoint_is_not_shown_and_a_good_one_is_in_enu() {
        let mut t = Track::new(1, [0.0; 2]);
        let mut sp = SET_POSITION_TARGET_LOCAL_NED_DATA {
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            // Position only (MAVSDK's 0x0DF8: bit 9, force, clear).
            type_mask: PositionTargetTypemask::from_bits_truncate(0x0DF8),
            x: 1.0,
            y: 2.0,
            z: -5.0,
            ..Default::default()
        };
        t.sent_to_vehicle(&MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp.clone()));
        let Some(SetpointView::Position { pos, .. }) = t.frame.setpoint else {
            panic!("{:?}", t.frame.setpoint)
        };
        assert_eq!(pos, [Some(2.0), Some(1.0), Some(5.0)]);
        sp.x = f32::NAN;
        t.set_setpoint(None);
        t.sent_to_vehicle(&MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp));
        assert_eq!(t.frame.setpoint, None, "NaN is refused, not shown");
    }

    #[test]
    fn the_reference_is_converted_and_nan_ignored() {
        let mut t = Track::new(1, [0.0; 2]);
        let mut p = POSITION_TARGET_LOCAL_NED_DATA {
            x: 3.0,
            y: -1.0,
            z: -2.0,
            ..Default::default()
        };
        t.reference(&p);
        assert_eq!(t.frame.reference, Some([-1.0, 3.0, 2.0]));
        p.z = f32::INFINITY;
        t.reference(&p);
        assert_eq!(t.frame.reference, Some([-1.0, 3.0, 2.0]));
    }
}
