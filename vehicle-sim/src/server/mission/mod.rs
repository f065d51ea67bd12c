//! The mission protocol on the link: mission messages parsed into a [`MissionRequest`], run
//! through [`transfer`], and the vehicle's mission replaced when an upload
//! completes. Also MISSION_CURRENT and MISSION_ITEM_REACHED.

use super::sessions::PerPeer;
use super::Io;
pub mod legacy;
pub mod transfer;

use crate::home::Home;
use crate::mission::{step_of, Mission};
use crate::vehicle::Vehicle;
use mavlink::dialects::common::*;
use mavlink::MessageData;
use protocol::link::Link;
use protocol::link::Received;
use std::time::Instant;
use transfer::{ack, Out, Partner, Transfer};

/// A mission-protocol message addressed to us.
#[derive(Debug, Clone, PartialEq)]
pub enum MissionRequest {
    /// MISSION_COUNT: an upload begins.
    Count {
        /// Items to come.
        count: u16,
        /// Mission, fence or rally.
        mission_type: MavMissionType,
    },
    /// MISSION_ITEM_INT of an upload.
    Item(Box<MISSION_ITEM_INT_DATA>),
    /// The legacy MISSION_ITEM of an upload (latitude and longitude as f32 degrees).
    #[allow(deprecated)]
    LegacyItem(Box<MISSION_ITEM_DATA>),
    /// MISSION_REQUEST_LIST: a download begins.
    RequestList {
        /// Mission, fence or rally.
        mission_type: MavMissionType,
    },
    /// MISSION_REQUEST_INT (or the legacy MISSION_REQUEST) of a download.
    Request {
        /// Item wanted.
        seq: u16,
        /// MISSION_REQUEST_INT (false: MISSION_REQUEST, answered with MISSION_ITEM).
        int: bool,
    },
    /// MISSION_ACK from the partner.
    Ack {
        /// Its result.
        result: MavMissionResult,
    },
    /// MISSION_CLEAR_ALL.
    ClearAll {
        /// Mission, fence, rally or all.
        mission_type: MavMissionType,
    },
    /// MISSION_SET_CURRENT.
    SetCurrent {
        /// Item to fly next.
        seq: u16,
    },
}

impl MissionRequest {
    /// The mission request in `message` and its target (system, component), if it is one.
    pub fn parse(message: &MavMessage) -> Option<(Self, u8, u8)> {
        use MissionRequest::*;
        Some(match message {
            MavMessage::MISSION_COUNT(m) => (
                Count {
                    count: m.count,
                    mission_type: m.mission_type,
                },
                m.target_system,
                m.target_component,
            ),
            MavMessage::MISSION_ITEM_INT(m) => (
                Item(Box::new(m.clone())),
                m.target_system,
                m.target_component,
            ),
            MavMessage::MISSION_REQUEST_LIST(m) => (
                RequestList {
                    mission_type: m.mission_type,
                },
                m.target_system,
                m.target_component,
            ),
            #[allow(deprecated)]
            MavMessage::MISSION_ITEM(m) => (
                LegacyItem(Box::new(m.clone())),
                m.target_system,
                m.target_component,
            ),
            MavMessage::MISSION_REQUEST_INT(m) => (
                Request {
                    seq: m.seq,
                    int: true,
                },
                m.target_system,
                m.target_component,
            ),
            #[allow(deprecated)]
            MavMessage::MISSION_REQUEST(m) => (
                Request {
                    seq: m.seq,
                    int: false,
                },
                m.target_system,
                m.target_component,
            ),
            MavMessage::MISSION_ACK(m) => (
                Ack { result: m.mavtype },
                m.target_system,
                m.target_component,
            ),
            MavMessage::MISSION_CLEAR_ALL(m) => (
                ClearAll {
                    mission_type: m.mission_type,
                },
                m.target_system,
                m.target_component,
            ),
            // Superseded by DO_SET_MISSION_CURRENT, still sent by MAVSDK and QGroundControl.
            #[allow(deprecated)]
            MavMessage::MISSION_SET_CURRENT(m) => (
                SetCurrent { seq: m.seq },
                m.target_system,
                m.target_component,
            ),
            _ => return None,
        })
    }
}

/// Checks one uploaded item of `kind`: a mission step we can fly, a fence vertex or circle,
/// a rally point (each with a finite position).
pub(super) fn validate(
    kind: MavMissionType,
    item: &MISSION_ITEM_INT_DATA,
    home: &crate::home::Home,
) -> Result<(), MavMissionResult> {
    use MavCmd::*;
    let fence = matches!(
        item.command,
        MAV_CMD_NAV_FENCE_RETURN_POINT
            | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
            | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
            | MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
            | MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
    );
    let finite = [item.param1, item.param2, item.param3, item.z]
        .iter()
        .all(|v| v.is_finite() || v.is_nan());
    match kind {
        MavMissionType::MAV_MISSION_TYPE_MISSION => step_of(item, home).map(|_| ()),
        MavMissionType::MAV_MISSION_TYPE_FENCE if fence && finite => Ok(()),
        MavMissionType::MAV_MISSION_TYPE_RALLY
            if item.command == MAV_CMD_NAV_RALLY_POINT && item.z.is_finite() =>
        {
            Ok(())
        }
        _ => Err(MavMissionResult::MAV_MISSION_UNSUPPORTED),
    }
}

fn partner_of(r: &Received) -> Partner {
    let (system_id, component_id) = r.sender();
    Partner {
        addr: r.from,
        system_id,
        component_id,
    }
}

/// The three lists the protocol serves (the mission's own items are the vehicle's) and the
/// transfers under way, one a peer.
#[derive(Debug, Default)]
pub struct Missions {
    /// Mission, fence and rally transfers, one a peer.
    transfers: PerPeer<Transfer>,
    /// The geofence's items, as uploaded (enforced by the vehicle's failsafe).
    fence: Vec<MISSION_ITEM_INT_DATA>,
    /// The rally points' items, as uploaded.
    rally: Vec<MISSION_ITEM_INT_DATA>,
}

impl Missions {
    /// The stored items of `kind` (mission, fence, rally; none for another type).
    pub fn list<'a>(
        &'a self,
        vehicle: &'a Vehicle,
        kind: MavMissionType,
    ) -> &'a [MISSION_ITEM_INT_DATA] {
        list(vehicle, &self.fence, &self.rally, kind)
    }

    /// The fence and rally items loaded from the data folder, given to `vehicle` to enforce.
    pub fn restore(
        &mut self,
        fence: Vec<MISSION_ITEM_INT_DATA>,
        rally: Vec<MISSION_ITEM_INT_DATA>,
        vehicle: &mut Vehicle,
        home: &Home,
    ) {
        (self.fence, self.rally) = (fence, rally);
        self.enforce(vehicle, home);
    }

    /// Carries out a mission request from the sender of `r` at `now` (the protocol timers'
    /// clock). `true` when a list changed.
    pub fn handle(
        &mut self,
        request: MissionRequest,
        r: &Received,
        now: Instant,
        io: &mut Io,
    ) -> bool {
        let partner = partner_of(r);
        let home = io.home;
        let transfer = self.transfers.of(partner.addr);
        let items = |kind| list(io.vehicle, &self.fence, &self.rally, kind);
        let outs = match request {
            MissionRequest::Count {
                count,
                mission_type,
            } => transfer.count(partner, count, mission_type, now),
            MissionRequest::Item(item) => {
                transfer.use_int(true);
                let kind = item.mission_type;
                transfer.item(partner, &item, now, |i| validate(kind, i, &home))
            }
            MissionRequest::LegacyItem(m) => {
                transfer.use_int(false);
                #[allow(deprecated)]
                let kind = m.mission_type;
                match legacy::item_int(&m) {
                    Ok(item) => transfer.item(partner, &item, now, |i| validate(kind, i, &home)),
                    Err(result) => transfer.refuse_item(partner, kind, result),
                }
            }
            MissionRequest::RequestList { mission_type } => {
                transfer.request_list(partner, mission_type, items(mission_type), now)
            }
            MissionRequest::Request { seq, int } => {
                transfer.use_int(int);
                let kind = transfer.sending();
                transfer.request(partner, seq, kind, items(kind), now)
            }
            MissionRequest::Ack { result } => transfer.partner_ack(partner, result, now),
            MissionRequest::ClearAll { mission_type } => clear_all(partner, mission_type),
            MissionRequest::SetCurrent { seq } => {
                if let Err(e) = io.vehicle.set_mission_current(seq as usize) {
                    io.say(MavSeverity::MAV_SEVERITY_WARNING, &e.to_string());
                }
                send_mission_current(io);
                Vec::new()
            }
        };
        self.carry_out(partner, outs, io)
    }

    /// Sends the replies; makes a completed upload the list of its type, stored: the
    /// MISSION_ACK of a stored change goes out once it is on disk ([`crate::store`]). `true`
    /// when a list changed.
    fn carry_out(&mut self, partner: Partner, outs: Vec<Out>, io: &mut Io) -> bool {
        let (mut stored, mut changed) = (None, false);
        for out in outs {
            match out {
                Out::Reply(m) => match (stored, &m) {
                    (Some(generation), MavMessage::MISSION_ACK(_)) => {
                        io.storage
                            .after_saved(generation, Some(partner.addr), m, io.link);
                    }
                    _ => io.link.send_to(partner.addr, &m),
                },
                Out::Upload(kind, items) => {
                    if self.replace_list(kind, items, io) {
                        changed = true;
                        let items = list(io.vehicle, &self.fence, &self.rally, kind);
                        stored = io.storage.save_list(kind, items);
                    }
                }
            }
        }
        changed
    }

    /// Makes `items` the list of `kind`; false if refused (the list stays).
    fn replace_list(
        &mut self,
        kind: MavMissionType,
        items: Vec<MISSION_ITEM_INT_DATA>,
        io: &mut Io,
    ) -> bool {
        let n = items.len();
        match kind {
            MavMissionType::MAV_MISSION_TYPE_MISSION => {
                match Mission::from_items(items, &io.home) {
                    Ok(mission) => io.vehicle.set_mission(mission),
                    // Each item was validated as it came; this cannot fail, but if it did the
                    // previous mission would stay.
                    Err(e) => {
                        tracing::warn!("uploaded mission refused: {e:?}");
                        return false;
                    }
                }
            }
            MavMissionType::MAV_MISSION_TYPE_FENCE => self.fence = items,
            MavMissionType::MAV_MISSION_TYPE_RALLY => self.rally = items,
            _ => return false,
        }
        self.enforce(io.vehicle, &io.home);
        if n > 0 {
            let what = match kind {
                MavMissionType::MAV_MISSION_TYPE_MISSION => "Mission",
                MavMissionType::MAV_MISSION_TYPE_FENCE => "Geofence",
                _ => "Rally points",
            };
            io.say(
                MavSeverity::MAV_SEVERITY_INFO,
                &format!("{what} uploaded: {n} items"),
            );
        }
        true
    }

    /// Gives `vehicle` the fence to enforce and the rally points a return may land at.
    fn enforce(&self, vehicle: &mut Vehicle, home: &Home) {
        let fence = crate::geofence::Geofence {
            zones: crate::geofence::zones(&self.fence, home),
        };
        let rally = self
            .rally
            .iter()
            .filter(|i| i.command == MavCmd::MAV_CMD_NAV_RALLY_POINT)
            .filter_map(|i| home.place(i))
            .collect();
        vehicle.set_fence_and_rally(fence, rally);
    }

    /// Timers of the transfers under way at `now` (simulated time in real time, the wall clock
    /// in lockstep). `true` when a list changed.
    pub fn tick(&mut self, now: Instant, io: &mut Io) -> bool {
        let mut due = Vec::new();
        for (_, t) in self.transfers.iter_mut() {
            if let Some(partner) = t.partner() {
                due.push((partner, t.tick(now)));
            }
        }
        let mut changed = false;
        for (partner, outs) in due {
            changed |= self.carry_out(partner, outs, io);
        }
        changed
    }
}

/// The stored items of `kind`, borrowed field by field so a transfer can be borrowed beside
/// them.
fn list<'a>(
    vehicle: &'a Vehicle,
    fence: &'a [MISSION_ITEM_INT_DATA],
    rally: &'a [MISSION_ITEM_INT_DATA],
    kind: MavMissionType,
) -> &'a [MISSION_ITEM_INT_DATA] {
    match kind {
        MavMissionType::MAV_MISSION_TYPE_MISSION => &vehicle.mission().items,
        MavMissionType::MAV_MISSION_TYPE_FENCE => fence,
        MavMissionType::MAV_MISSION_TYPE_RALLY => rally,
        _ => &[],
    }
}

fn clear_all(partner: Partner, mission_type: MavMissionType) -> Vec<Out> {
    use MavMissionType::*;
    let all = mission_type == MAV_MISSION_TYPE_ALL;
    let mut outs = Vec::new();
    for kind in [
        MAV_MISSION_TYPE_MISSION,
        MAV_MISSION_TYPE_FENCE,
        MAV_MISSION_TYPE_RALLY,
    ] {
        if all || kind == mission_type {
            outs.push(Out::Upload(kind, Vec::new()));
        }
    }
    outs.push(ack(
        &partner,
        MavMissionResult::MAV_MISSION_ACCEPTED,
        mission_type,
    ));
    outs
}

/// MISSION_CURRENT to everyone, now.
pub fn send_mission_current(io: &mut Io) {
    if let Some(m) = io.build(MISSION_CURRENT_DATA::ID) {
        io.link.send(&m);
    }
}

/// MISSION_ITEM_REACHED for `seq` to everyone.
pub fn send_item_reached(link: &mut Link, seq: u16) {
    link.send(&MavMessage::MISSION_ITEM_REACHED(
        MISSION_ITEM_REACHED_DATA { seq },
    ));
}
