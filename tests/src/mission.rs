//! The mission protocol as a ground station speaks it: uploading a list (answering each
//! MISSION_REQUEST_INT) and downloading the mission.

use crate::{mission_count, Gcs, S};
use anyhow::{anyhow, Result};
use mavlink::dialects::common::*;

impl Gcs {
    /// Uploads `items` by the mission protocol (answering each MISSION_REQUEST_INT) and returns
    /// the vehicle's MISSION_ACK result.
    pub async fn upload_mission(
        &mut self,
        items: &[MISSION_ITEM_INT_DATA],
    ) -> Result<MavMissionResult> {
        self.send(&mission_count(items.len() as u16));
        self.answer_upload(items).await
    }

    /// Uploads `items` as the list `kind` (mission, fence, rally) and returns the vehicle's
    /// MISSION_ACK result.
    pub async fn upload_list(
        &mut self,
        kind: MavMissionType,
        items: &[MISSION_ITEM_INT_DATA],
    ) -> Result<MavMissionResult> {
        self.send(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: items.len() as u16,
            target_system: 1,
            target_component: 1,
            mission_type: kind,
            opaque_id: 0,
        }));
        self.answer_upload(items).await
    }

    /// Answers each MISSION_REQUEST_INT of an upload under way with its item of `items`, until
    /// the vehicle's MISSION_ACK, whose result it returns.
    pub async fn answer_upload(
        &mut self,
        items: &[MISSION_ITEM_INT_DATA],
    ) -> Result<MavMissionResult> {
        loop {
            let reply = self
                .wait_for(2 * S, |m| match m {
                    MavMessage::MISSION_REQUEST_INT(r) => Some(Ok(r.seq)),
                    MavMessage::MISSION_ACK(a) => Some(Err(a.mavtype)),
                    _ => None,
                })
                .await?;
            match reply {
                Ok(seq) => {
                    let item = items
                        .get(seq as usize)
                        .ok_or_else(|| anyhow!("item {seq} requested of {}", items.len()))?;
                    self.send(&MavMessage::MISSION_ITEM_INT(item.clone()));
                }
                Err(result) => return Ok(result),
            }
        }
    }

    /// Downloads the vehicle's mission (and sends the final MISSION_ACK).
    pub async fn download_mission(&mut self) -> Result<Vec<MISSION_ITEM_INT_DATA>> {
        self.send(&MavMessage::MISSION_REQUEST_LIST(
            MISSION_REQUEST_LIST_DATA {
                target_system: 1,
                target_component: 1,
                mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            },
        ));
        let count = self
            .wait_for(2 * S, |m| match m {
                MavMessage::MISSION_COUNT(c) => Some(c.count),
                _ => None,
            })
            .await?;
        let mut items = Vec::new();
        for seq in 0..count {
            self.send(&MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq,
                target_system: 1,
                target_component: 1,
                mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            }));
            let item = self
                .wait_for(2 * S, |m| match m {
                    MavMessage::MISSION_ITEM_INT(i) if i.seq == seq => Some(i.clone()),
                    _ => None,
                })
                .await?;
            items.push(item);
        }
        self.send(&MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: 1,
            target_component: 1,
            mavtype: MavMissionResult::MAV_MISSION_ACCEPTED,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            opaque_id: 0,
        }));
        Ok(items)
    }
}
