//! The mission protocol on the link: mission messages parsed into a [`MissionRequest`], run
//! through [`transfer`], and the vehicle's mission replaced when an upload
//! completes. Also MISSION_CURRENT and MISSION_ITEM_REACHED.

use super::Server;
pub mod transfer;

use crate::mission::{step_of, Mission};
use mavlink::dialects::common::*;
use mavlink::MessageData;
use protocol::link::Received;
use std::time::Instant;
use transfer::{ack, Out, Partner};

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
    /// MISSION_REQUEST_LIST: a download begins.
    RequestList {
        /// Mission, fence or rally.
        mission_type: MavMissionType,
    },
    /// MISSION_REQUEST_INT (or MISSION_REQUEST) of a download.
    Request {
        /// Item wanted.
        seq: u16,
    },
    /// MISSION_ACK from the partner.
    Ack,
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
            MavMessage::MISSION_REQUEST_INT(m) => {
                (Request { seq: m.seq }, m.target_system, m.target_component)
            }
            #[allow(deprecated)]
            MavMessage::MISSION_REQUEST(m) => {
                (Request { seq: m.seq }, m.target_system, m.target_component)
            }
            MavMessage::MISSION_ACK(m) => (Ack, m.target_system, m.target_component),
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

fn partner_of(r: &Received) -> Partner {
    let (system_id, component_id) = r.sender();
    Partner {
        addr: r.from,
        system_id,
        component_id,
    }
}

impl Server {
    /// Carries out a mission request from the sender of `r`.
    pub(super) fn handle_mission(&mut self, request: MissionRequest, r: &Received) {
        let partner = partner_of(r);
        let now = Instant::now();
        let home = self.home;
        let outs = match request {
            MissionRequest::Count {
                count,
                mission_type,
            } => self.transfer.count(partner, count, mission_type, now),
            MissionRequest::Item(item) => self
                .transfer
                .item(partner, &item, now, |i| step_of(i, &home).map(|_| ())),
            MissionRequest::RequestList { mission_type } => {
                let items = &self.vehicle.mission().items;
                self.transfer
                    .request_list(partner, mission_type, items, now)
            }
            MissionRequest::Request { seq } => {
                let items = &self.vehicle.mission().items;
                self.transfer.request(partner, seq, items, now)
            }
            MissionRequest::Ack => {
                self.transfer.partner_ack(partner);
                Vec::new()
            }
            MissionRequest::ClearAll { mission_type } => self.clear_all(partner, mission_type),
            MissionRequest::SetCurrent { seq } => {
                if let Err(e) = self.vehicle.set_mission_current(seq as usize) {
                    self.status_text(MavSeverity::MAV_SEVERITY_WARNING, &e.to_string());
                }
                self.send_mission_current();
                Vec::new()
            }
        };
        self.carry_out(partner, outs);
        self.flush_events();
    }

    fn clear_all(&mut self, partner: Partner, mission_type: MavMissionType) -> Vec<Out> {
        use MavMissionType::*;
        if matches!(
            mission_type,
            MAV_MISSION_TYPE_MISSION | MAV_MISSION_TYPE_ALL
        ) {
            self.vehicle.set_mission(Mission::default());
        }
        vec![ack(
            &partner,
            MavMissionResult::MAV_MISSION_ACCEPTED,
            mission_type,
        )]
    }

    /// Sends the replies; makes a completed upload the mission.
    pub(super) fn carry_out(&mut self, partner: Partner, outs: Vec<Out>) {
        for out in outs {
            match out {
                Out::Reply(m) => self.link.send_to(partner.addr, &m),
                Out::Upload(items) => match Mission::from_items(items, &self.home) {
                    Ok(mission) => {
                        let n = mission.len();
                        self.vehicle.set_mission(mission);
                        self.status_text(
                            MavSeverity::MAV_SEVERITY_INFO,
                            &format!("Mission uploaded: {n} items"),
                        );
                    }
                    // Each item was validated as it came; this cannot fail, but if it did the
                    // previous mission would stay.
                    Err(e) => tracing::warn!("uploaded mission refused: {e:?}"),
                },
            }
        }
    }

    /// Timers of a transfer under way (wall clock: lockstep time may stand still).
    pub(super) fn mission_tick(&mut self) {
        if let Some(partner) = self.transfer.partner() {
            let outs = self.transfer.tick(Instant::now());
            self.carry_out(partner, outs);
        }
    }

    /// MISSION_CURRENT to everyone, now.
    pub(super) fn send_mission_current(&mut self) {
        if let Some(m) = self.build(MISSION_CURRENT_DATA::ID) {
            self.link.send(&m);
        }
    }

    /// MISSION_ITEM_REACHED for `seq` to everyone.
    pub(super) fn send_item_reached(&mut self, seq: u16) {
        self.link.send(&MavMessage::MISSION_ITEM_REACHED(
            MISSION_ITEM_REACHED_DATA { seq },
        ));
    }
}
