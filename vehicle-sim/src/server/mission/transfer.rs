//! The MAVLink mission protocol's transfers as PX4 speaks them, without I/O (the caller passes
//! the wall-clock instant and sends what comes back):
//!
//! - upload: MISSION_COUNT -> MISSION_REQUEST_INT(0) -> MISSION_ITEM_INT(0) -> ... ->
//!   MISSION_ACK. An item that is not requested again within [`RETRY`] is requested again; a
//!   transfer silent for [`GIVE_UP`] is dropped. A bad item, an out-of-sequence item or a second
//!   MISSION_COUNT mid-upload ends it with the MISSION_ACK error, and the previous mission stays.
//! - download: MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT(i) ->
//!   MISSION_ITEM_INT(i) ... -> MISSION_ACK (MAVProxy never sends the last ACK: a download
//!   goes idle on the next request or after [`GIVE_UP`]).
//!
//! A partner speaking the legacy float messages (MISSION_ITEM, MISSION_REQUEST) is answered
//! in them, as PX4 does: the last of the two kinds heard sets which (`use_int`).
//!
//! Every reply is addressed to the partner's system and component (MAVProxy ignores 0/0).
//! Missions, geofences and rally points each have their own list (`mission_type`), transferred
//! the same way; one transfer is under way at a time.

use crate::mission::CAPACITY;
#[allow(deprecated)] // MISSION_REQUEST: the legacy request, still answered as PX4 does
use mavlink::dialects::common::MISSION_REQUEST_DATA;
use mavlink::dialects::common::{
    MavMessage, MavMissionResult, MavMissionType, MISSION_ACK_DATA, MISSION_COUNT_DATA,
    MISSION_ITEM_INT_DATA, MISSION_REQUEST_INT_DATA,
};
use std::net::SocketAddr;
use std::time::{Duration, Instant};

/// An item not received this long after its request is requested again.
pub const RETRY: Duration = Duration::from_millis(250);
/// A transfer silent this long is dropped.
pub const GIVE_UP: Duration = Duration::from_secs(5);

/// The other end of a transfer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Partner {
    /// Where it is.
    pub addr: SocketAddr,
    /// Its system id.
    pub system_id: u8,
    /// Its component id.
    pub component_id: u8,
}

/// What the caller must do.
// A handful per message, short-lived; boxing the reply would allocate for each.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Out {
    /// Send this to the partner.
    Reply(MavMessage),
    /// An upload completed with these items (already validated): make them the list of that
    /// type. Its MISSION_ACK follows.
    Upload(MavMissionType, Vec<MISSION_ITEM_INT_DATA>),
}

#[derive(Debug, Clone, PartialEq)]
enum State {
    Idle,
    Receiving {
        partner: Partner,
        kind: MavMissionType,
        count: u16,
        items: Vec<MISSION_ITEM_INT_DATA>,
        heard: Instant,
        requested: Instant,
    },
    Sending {
        partner: Partner,
        kind: MavMissionType,
        heard: Instant,
    },
}

/// Where the mission protocol stands with its partner.
#[derive(Debug, Clone, PartialEq)]
pub struct Transfer {
    state: State,
    /// The last completed upload (partner, type, count, when), to acknowledge a repeated last
    /// item whose ACK was lost.
    completed: Option<(Partner, MavMissionType, u16, Instant)>,
    /// Requests and items in the _INT messages (false: the legacy float ones).
    int: bool,
}

impl Default for Transfer {
    fn default() -> Self {
        Self {
            state: State::Idle,
            completed: None,
            int: true,
        }
    }
}

/// MISSION_ACK with `result` for `partner`.
pub fn ack(partner: &Partner, result: MavMissionResult, mission_type: MavMissionType) -> Out {
    Out::Reply(MavMessage::MISSION_ACK(MISSION_ACK_DATA {
        target_system: partner.system_id,
        target_component: partner.component_id,
        mavtype: result,
        mission_type,
        opaque_id: 0,
    }))
}

fn request(partner: &Partner, seq: u16, mission_type: MavMissionType, int: bool) -> Out {
    let (target_system, target_component) = (partner.system_id, partner.component_id);
    Out::Reply(if int {
        MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq,
            target_system,
            target_component,
            mission_type,
        })
    } else {
        #[allow(deprecated)]
        MavMessage::MISSION_REQUEST(MISSION_REQUEST_DATA {
            seq,
            target_system,
            target_component,
            mission_type,
        })
    })
}

/// The three lists a vehicle keeps: mission, geofence, rally points.
pub fn is_list(mission_type: MavMissionType) -> bool {
    use MavMissionType::*;
    matches!(
        mission_type,
        MAV_MISSION_TYPE_MISSION | MAV_MISSION_TYPE_FENCE | MAV_MISSION_TYPE_RALLY
    )
}

impl Transfer {
    /// Whether the partner just spoke the _INT messages (MISSION_ITEM_INT, MISSION_REQUEST_INT)
    /// or the legacy float ones: requests and downloaded items follow (PX4's `_int_mode`).
    pub fn use_int(&mut self, int: bool) {
        self.int = int;
    }

    /// An item of the upload under way that cannot be read (a legacy MISSION_ITEM whose
    /// position is not one): the upload ends with `result` at once, the list stays.
    pub fn refuse_item(
        &mut self,
        partner: Partner,
        mission_type: MavMissionType,
        result: MavMissionResult,
    ) -> Vec<Out> {
        match &self.state {
            State::Receiving {
                partner: p, kind, ..
            } if *p == partner && *kind == mission_type => {
                self.state = State::Idle;
                vec![ack(&partner, result, mission_type)]
            }
            _ => Vec::new(),
        }
    }

    /// The partner of a transfer under way.
    pub fn partner(&self) -> Option<Partner> {
        match &self.state {
            State::Idle => None,
            State::Receiving { partner, .. } | State::Sending { partner, .. } => Some(*partner),
        }
    }

    /// MISSION_COUNT: start an upload of `count` items.
    pub fn count(
        &mut self,
        partner: Partner,
        count: u16,
        mission_type: MavMissionType,
        now: Instant,
    ) -> Vec<Out> {
        use MavMissionResult::*;
        if !is_list(mission_type) {
            return vec![ack(&partner, MAV_MISSION_UNSUPPORTED, mission_type)];
        }
        if let State::Receiving {
            partner: p,
            kind,
            count: c,
            items,
            ..
        } = &self.state
        {
            if *p == partner && *c == count && *kind == mission_type && items.is_empty() {
                // The same MISSION_COUNT again before any item: our request was lost.
                self.touch(now);
                return vec![request(&partner, 0, mission_type, self.int)];
            }
            let kind = *kind;
            self.state = State::Idle;
            return vec![ack(&partner, MAV_MISSION_ERROR, kind)];
        }
        if count as usize > CAPACITY {
            return vec![ack(&partner, MAV_MISSION_NO_SPACE, mission_type)];
        }
        if count == 0 {
            self.completed = Some((partner, mission_type, 0, now));
            return vec![
                Out::Upload(mission_type, Vec::new()),
                ack(&partner, MAV_MISSION_ACCEPTED, mission_type),
            ];
        }
        self.state = State::Receiving {
            partner,
            kind: mission_type,
            count,
            items: Vec::with_capacity(count as usize),
            heard: now,
            requested: now,
        };
        vec![request(&partner, 0, mission_type, self.int)]
    }

    /// MISSION_ITEM_INT: the next item of an upload, checked by `validate`.
    pub fn item(
        &mut self,
        partner: Partner,
        item: &MISSION_ITEM_INT_DATA,
        now: Instant,
        validate: impl Fn(&MISSION_ITEM_INT_DATA) -> Result<(), MavMissionResult>,
    ) -> Vec<Out> {
        use MavMissionResult::*;
        let State::Receiving {
            partner: p,
            kind,
            count,
            items,
            heard,
            requested,
        } = &mut self.state
        else {
            return self.repeated_last_item(partner, item, now);
        };
        let kind = *kind;
        if *p != partner || item.mission_type != kind {
            return Vec::new();
        }
        let next = items.len() as u16;
        if item.seq < next {
            // A retransmission of one we have: ask again for the one we need.
            *heard = now;
            *requested = now;
            return vec![request(&partner, next, kind, self.int)];
        }
        if item.seq > next {
            self.state = State::Idle;
            return vec![ack(&partner, MAV_MISSION_INVALID_SEQUENCE, kind)];
        }
        if let Err(result) = validate(item) {
            self.state = State::Idle;
            return vec![ack(&partner, result, kind)];
        }
        items.push(item.clone());
        *heard = now;
        *requested = now;
        if items.len() < *count as usize {
            return vec![request(&partner, next + 1, kind, self.int)];
        }
        let items = std::mem::take(items);
        self.completed = Some((partner, kind, items.len() as u16, now));
        self.state = State::Idle;
        vec![
            Out::Upload(kind, items),
            ack(&partner, MAV_MISSION_ACCEPTED, kind),
        ]
    }

    /// The last item of a finished upload again (its ACK was lost): acknowledge again.
    fn repeated_last_item(
        &self,
        partner: Partner,
        item: &MISSION_ITEM_INT_DATA,
        now: Instant,
    ) -> Vec<Out> {
        match self.completed {
            Some((p, kind, n, at))
                if p == partner
                    && kind == item.mission_type
                    && item.seq + 1 == n
                    && now - at < GIVE_UP =>
            {
                vec![ack(&partner, MavMissionResult::MAV_MISSION_ACCEPTED, kind)]
            }
            _ => Vec::new(),
        }
    }

    /// MISSION_REQUEST_LIST: start a download of `list`, the items of `mission_type`.
    pub fn request_list(
        &mut self,
        partner: Partner,
        mission_type: MavMissionType,
        list: &[MISSION_ITEM_INT_DATA],
        now: Instant,
    ) -> Vec<Out> {
        let count = list.len() as u16;
        if count > 0 {
            self.state = State::Sending {
                partner,
                kind: mission_type,
                heard: now,
            };
        }
        vec![Out::Reply(MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count,
            target_system: partner.system_id,
            target_component: partner.component_id,
            mission_type,
            opaque_id: 0,
        }))]
    }

    /// The list being downloaded (the mission when none is).
    pub fn sending(&self) -> MavMissionType {
        match &self.state {
            State::Sending { kind, .. } => *kind,
            _ => MavMissionType::MAV_MISSION_TYPE_MISSION,
        }
    }

    /// MISSION_REQUEST_INT (or the legacy MISSION_REQUEST): item `seq` of `list` (of
    /// `mission_type`), as stored.
    pub fn request(
        &mut self,
        partner: Partner,
        seq: u16,
        mission_type: MavMissionType,
        list: &[MISSION_ITEM_INT_DATA],
        now: Instant,
    ) -> Vec<Out> {
        let Some(stored) = list.get(seq as usize) else {
            return vec![ack(
                &partner,
                MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
                mission_type,
            )];
        };
        if let State::Sending { heard, .. } = &mut self.state {
            *heard = now;
        }
        let mut item = stored.clone();
        item.seq = seq;
        item.target_system = partner.system_id;
        item.target_component = partner.component_id;
        item.mission_type = mission_type;
        if self.int {
            return vec![Out::Reply(MavMessage::MISSION_ITEM_INT(item))];
        }
        #[allow(deprecated)]
        let legacy = MavMessage::MISSION_ITEM(super::legacy::item_float(&item));
        vec![Out::Reply(legacy)]
    }

    /// MISSION_ACK from the partner: its download is done, or it cancelled its upload; during
    /// an upload, UNSUPPORTED says it does not speak the messages we requested in, and the
    /// item is requested again in the other kind (PX4 does the same).
    pub fn partner_ack(
        &mut self,
        partner: Partner,
        result: MavMissionResult,
        now: Instant,
    ) -> Vec<Out> {
        match &mut self.state {
            State::Receiving {
                partner: p,
                kind,
                items,
                heard,
                requested,
                ..
            } if *p == partner && result == MavMissionResult::MAV_MISSION_UNSUPPORTED => {
                self.int = !self.int;
                (*heard, *requested) = (now, now);
                vec![request(&partner, items.len() as u16, *kind, self.int)]
            }
            State::Sending { partner: p, .. } | State::Receiving { partner: p, .. }
                if *p == partner =>
            {
                self.state = State::Idle;
                Vec::new()
            }
            _ => Vec::new(),
        }
    }

    /// Timers: requests an overdue item again; drops a silent transfer.
    pub fn tick(&mut self, now: Instant) -> Vec<Out> {
        let int = self.int;
        match &mut self.state {
            State::Idle => Vec::new(),
            State::Sending { heard, .. } => {
                if now - *heard > GIVE_UP {
                    self.state = State::Idle;
                }
                Vec::new()
            }
            State::Receiving {
                partner,
                kind,
                items,
                heard,
                requested,
                ..
            } => {
                let (partner, kind) = (*partner, *kind);
                if now - *heard > GIVE_UP {
                    tracing::info!("mission upload from {} given up: silent", partner.addr);
                    self.state = State::Idle;
                    return vec![ack(
                        &partner,
                        MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
                        kind,
                    )];
                }
                if now - *requested >= RETRY {
                    *requested = now;
                    return vec![request(&partner, items.len() as u16, kind, int)];
                }
                Vec::new()
            }
        }
    }

    fn touch(&mut self, now: Instant) {
        if let State::Receiving {
            heard, requested, ..
        } = &mut self.state
        {
            *heard = now;
            *requested = now;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::tests::waypoint;

    const MISSION: MavMissionType = MavMissionType::MAV_MISSION_TYPE_MISSION;
    const FENCE: MavMissionType = MavMissionType::MAV_MISSION_TYPE_FENCE;

    fn partner() -> Partner {
        Partner {
            addr: "127.0.0.1:14540".parse().unwrap(),
            system_id: 245,
            component_id: 190,
        }
    }

    fn ok(_: &MISSION_ITEM_INT_DATA) -> Result<(), MavMissionResult> {
        Ok(())
    }

    fn requested(out: &[Out]) -> Option<u16> {
        out.iter().find_map(|o| match o {
            Out::Reply(MavMessage::MISSION_REQUEST_INT(r)) => {
                assert_eq!((r.target_system, r.target_component), (245, 190));
                Some(r.seq)
            }
            _ => None,
        })
    }

    fn acked(out: &[Out]) -> Option<MavMissionResult> {
        out.iter().find_map(|o| match o {
            Out::Reply(MavMessage::MISSION_ACK(a)) => Some(a.mavtype),
            _ => None,
        })
    }

    #[test]
    fn an_upload_requests_each_item_then_accepts() {
        let mut t = Transfer::default();
        let now = Instant::now();
        assert_eq!(requested(&t.count(partner(), 3, MISSION, now)), Some(0));
        for seq in 0..3u16 {
            let out = t.item(partner(), &waypoint(seq, 0.0, 0.0, 5.0), now, ok);
            if seq < 2 {
                assert_eq!(requested(&out), Some(seq + 1));
            } else {
                assert!(matches!(&out[0], Out::Upload(MISSION, items) if items.len() == 3));
                assert_eq!(acked(&out), Some(MavMissionResult::MAV_MISSION_ACCEPTED));
            }
        }
        // The final ACK was lost and the item comes again: acknowledged again.
        let again = t.item(partner(), &waypoint(2, 0.0, 0.0, 5.0), now, ok);
        assert_eq!(acked(&again), Some(MavMissionResult::MAV_MISSION_ACCEPTED));
    }

    #[test]
    fn a_lost_item_is_requested_again_and_a_silent_upload_given_up() {
        let mut t = Transfer::default();
        let t0 = Instant::now();
        t.count(partner(), 2, MISSION, t0);
        assert!(t.tick(t0 + Duration::from_millis(100)).is_empty());
        assert_eq!(requested(&t.tick(t0 + RETRY)), Some(0), "re-requested");
        let out = t.tick(t0 + GIVE_UP + Duration::from_millis(1));
        assert_eq!(
            acked(&out),
            Some(MavMissionResult::MAV_MISSION_OPERATION_CANCELLED)
        );
        assert_eq!(t.partner(), None, "the transfer is over");
    }

    #[test]
    fn bad_uploads_end_with_the_right_error() {
        use MavMissionResult::*;
        let now = Instant::now();
        let mut t = Transfer::default();
        t.count(partner(), 3, MISSION, now);
        let out = t.item(partner(), &waypoint(1, 0.0, 0.0, 5.0), now, ok);
        assert_eq!(acked(&out), Some(MAV_MISSION_INVALID_SEQUENCE));
        let mut t = Transfer::default();
        t.count(partner(), 3, MISSION, now);
        let out = t.item(partner(), &waypoint(0, 0.0, 0.0, 5.0), now, |_| {
            Err(MAV_MISSION_INVALID_PARAM7)
        });
        assert_eq!(acked(&out), Some(MAV_MISSION_INVALID_PARAM7));
        assert!(
            !out.iter().any(|o| matches!(o, Out::Upload(..))),
            "nothing committed"
        );
        let out = Transfer::default().count(partner(), 10_000, MISSION, now);
        assert_eq!(acked(&out), Some(MAV_MISSION_NO_SPACE));
        let all = MavMissionType::MAV_MISSION_TYPE_ALL;
        let out = Transfer::default().count(partner(), 2, all, now);
        assert_eq!(
            acked(&out),
            Some(MAV_MISSION_UNSUPPORTED),
            "ALL is no list to upload"
        );
        // A second MISSION_COUNT mid-upload.
        let mut t = Transfer::default();
        t.count(partner(), 3, MISSION, now);
        t.item(partner(), &waypoint(0, 0.0, 0.0, 5.0), now, ok);
        assert_eq!(
            acked(&t.count(partner(), 3, MISSION, now)),
            Some(MAV_MISSION_ERROR)
        );
    }

    #[test]
    fn a_download_returns_items_as_stored_to_the_partner() {
        let now = Instant::now();
        let mission = vec![waypoint(0, 1.0, 2.0, 3.0), waypoint(1, 4.0, 5.0, 6.0)];
        let mut t = Transfer::default();
        let out = t.request_list(partner(), MISSION, &mission, now);
        assert!(
            matches!(&out[0], Out::Reply(MavMessage::MISSION_COUNT(c)) if c.count == 2 && c.target_system == 245)
        );
        let out = t.request(partner(), 1, MISSION, &mission, now);
        let Out::Reply(MavMessage::MISSION_ITEM_INT(i)) = &out[0] else {
            panic!("{out:?}")
        };
        assert_eq!((i.seq, i.x, i.y, i.z), (1, mission[1].x, mission[1].y, 6.0));
        assert!(i.param4.is_nan(), "params returned as received");
        assert_eq!(
            acked(&t.request(partner(), 7, MISSION, &mission, now)),
            Some(MavMissionResult::MAV_MISSION_INVALID_SEQUENCE)
        );
        let out = t.request_list(partner(), FENCE, &[], now);
        assert!(matches!(&out[0], Out::Reply(MavMessage::MISSION_COUNT(c)) if c.count == 0));
    }

    #[test]
    fn a_fence_uploads_and_downloads_as_its_own_list() {
        let now = Instant::now();
        let mut t = Transfer::default();
        let out = t.count(partner(), 2, FENCE, now);
        let Out::Reply(MavMessage::MISSION_REQUEST_INT(r)) = &out[0] else {
            panic!("{out:?}")
        };
        assert_eq!((r.seq, r.mission_type), (0, FENCE));
        let mut v = waypoint(0, 1.0, 2.0, 0.0);
        v.mission_type = MISSION;
        assert!(
            t.item(partner(), &v, now, ok).is_empty(),
            "a mission item mid-fence"
        );
        v.mission_type = FENCE;
        t.item(partner(), &v, now, ok);
        v.seq = 1;
        let out = t.item(partner(), &v, now, ok);
        assert!(matches!(&out[0], Out::Upload(FENCE, items) if items.len() == 2));
        let Out::Reply(MavMessage::MISSION_ACK(a)) = &out[1] else {
            panic!("{out:?}")
        };
        assert_eq!(a.mission_type, FENCE);
        let fence = vec![v.clone(), v];
        t.request_list(partner(), FENCE, &fence, now);
        assert_eq!(t.sending(), FENCE);
        let out = t.request(partner(), 0, FENCE, &fence, now);
        assert!(
            matches!(&out[0], Out::Reply(MavMessage::MISSION_ITEM_INT(i)) if i.mission_type == FENCE)
        );
    }

    #[test]
    #[allow(deprecated)]
    fn a_legacy_partner_is_answered_in_the_legacy_messages_and_a_bad_item_ends_at_once() {
        let legacy_requested = |out: &[Out]| {
            out.iter().find_map(|o| match o {
                Out::Reply(MavMessage::MISSION_REQUEST(r)) => Some(r.seq),
                _ => None,
            })
        };
        let mut t = Transfer::default();
        let now = Instant::now();
        assert_eq!(requested(&t.count(partner(), 3, MISSION, now)), Some(0));
        // It answers with a float MISSION_ITEM: the next requests are MISSION_REQUEST.
        t.use_int(false);
        let out = t.item(partner(), &waypoint(0, 0.0, 0.0, 5.0), now, ok);
        assert_eq!(legacy_requested(&out), Some(1));
        assert_eq!(requested(&out), None);
        let later = now + RETRY;
        assert_eq!(
            legacy_requested(&t.tick(later)),
            Some(1),
            "asked again the same way"
        );
        // Item 1 has no position: the upload ends with that error now, not after GIVE_UP.
        let out = t.refuse_item(
            partner(),
            MISSION,
            MavMissionResult::MAV_MISSION_INVALID_PARAM5_X,
        );
        assert_eq!(
            acked(&out),
            Some(MavMissionResult::MAV_MISSION_INVALID_PARAM5_X)
        );
        assert!(t.partner().is_none(), "idle");
        assert!(t.tick(later + GIVE_UP).is_empty(), "nothing more is asked");
        // A download with MISSION_REQUEST is answered with MISSION_ITEM in degrees.
        let list = [waypoint(0, 0.0, 0.0, 5.0)];
        t.request_list(partner(), MISSION, &list, now);
        let out = t.request(partner(), 0, MISSION, &list, now);
        assert!(
            matches!(&out[0], Out::Reply(MavMessage::MISSION_ITEM(i)) if i.seq == 0 && i.z == 5.0),
            "{out:?}"
        );
        t.use_int(true);
        let out = t.request(partner(), 0, MISSION, &list, now);
        assert!(matches!(
            &out[0],
            Out::Reply(MavMessage::MISSION_ITEM_INT(_))
        ));

        // A partner that answers MISSION_REQUEST_INT with UNSUPPORTED is asked in the other kind.
        let mut t = Transfer::default();
        t.count(partner(), 2, MISSION, now);
        let out = t.partner_ack(partner(), MavMissionResult::MAV_MISSION_UNSUPPORTED, now);
        assert_eq!(legacy_requested(&out), Some(0));
        let out = t.partner_ack(
            partner(),
            MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
            now,
        );
        assert!(out.is_empty() && t.partner().is_none(), "cancelled");
    }
}
