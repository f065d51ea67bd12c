//! The mission protocol as PX4 speaks it (upload, download, clear, every bad-input class, a
//! lost request repeated, a silent upload given up), a mission flown in lockstep with every
//! item reached, and return to launch.

use anyhow::{bail, Result};
use mavlink::dialects::common::*;
use protocol::mode::FlightMode;
use tests::*;

use MavCmd::*;

/// MAVSDK's upload of four waypoints with a speed: each waypoint followed by DO_CHANGE_SPEED.
fn mavsdk_mission() -> Vec<MISSION_ITEM_INT_DATA> {
    let corners = [(5.0, 0.0), (5.0, 5.0), (0.0, 5.0), (0.0, 0.0)];
    let mut items = Vec::new();
    for (i, (n, e)) in corners.into_iter().enumerate() {
        let seq = 2 * i as u16;
        items.push(mission_item(
            seq,
            MAV_CMD_NAV_WAYPOINT,
            [0.0, 0.5, 0.0, f32::NAN],
            n,
            e,
            3.0,
        ));
        let mut speed = mission_item(
            seq + 1,
            MAV_CMD_DO_CHANGE_SPEED,
            [1.0, 2.0, -1.0, 0.0],
            0.0,
            0.0,
            f32::NAN,
        );
        (speed.x, speed.y, speed.frame) = (0, 0, MavFrame::MAV_FRAME_MISSION);
        items.push(speed);
    }
    items
}

/// Two items compared field by field, NaN equal to NaN.
fn same(a: &MISSION_ITEM_INT_DATA, b: &MISSION_ITEM_INT_DATA) -> bool {
    let p =
        |i: &MISSION_ITEM_INT_DATA| [i.param1, i.param2, i.param3, i.param4, i.z].map(f32::to_bits);
    p(a) == p(b) && (a.x, a.y, a.seq, a.command, a.frame) == (b.x, b.y, b.seq, b.command, b.frame)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn upload_download_and_clear_round_trip() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    let items = mavsdk_mission();
    assert_eq!(
        g.upload_mission(&items).await?,
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    let back = g.download_mission().await?;
    assert_eq!(back.len(), 8);
    for (a, b) in items.iter().zip(&back) {
        assert!(same(a, b), "returned as received: {a:?} vs {b:?}");
        assert_eq!(
            (b.target_system, b.target_component),
            (255, 190),
            "addressed to us"
        );
    }
    g.send(&MavMessage::MISSION_CLEAR_ALL(MISSION_CLEAR_ALL_DATA {
        target_system: 1,
        target_component: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
    }));
    let ack = g
        .wait_for(2 * S, |m| match m {
            MavMessage::MISSION_ACK(a) => Some(a.mavtype),
            _ => None,
        })
        .await?;
    assert_eq!(ack, MavMissionResult::MAV_MISSION_ACCEPTED);
    assert!(
        g.download_mission().await?.is_empty(),
        "cleared: MISSION_COUNT 0"
    );
    // MISSION_CURRENT is streamed and says there is no mission.
    let current = g
        .wait_for(3 * S, |m| match m {
            MavMessage::MISSION_CURRENT(c) => Some(c.clone()),
            _ => None,
        })
        .await?;
    assert_eq!(
        current.mission_state,
        MissionState::MISSION_STATE_NO_MISSION
    );
    v.stop().await?;
    Ok(())
}

/// One-item missions the vehicle must refuse, and the MISSION_ACK each gets.
fn bad_items() -> Vec<(&'static str, Vec<MISSION_ITEM_INT_DATA>, MavMissionResult)> {
    use MavMissionResult::*;
    let wp = |f: &dyn Fn(&mut MISSION_ITEM_INT_DATA)| {
        let mut i = mission_item(0, MAV_CMD_NAV_WAYPOINT, [0.0; 4], 1.0, 1.0, 3.0);
        f(&mut i);
        vec![i]
    };
    vec![
        (
            "NaN altitude",
            wp(&|i| i.z = f32::NAN),
            MAV_MISSION_INVALID_PARAM7,
        ),
        (
            "latitude 95",
            wp(&|i| i.x = 950_000_000),
            MAV_MISSION_INVALID_PARAM5_X,
        ),
        (
            "longitude 190",
            wp(&|i| i.y = 1_900_000_000),
            MAV_MISSION_INVALID_PARAM6_Y,
        ),
        (
            "NaN hold time",
            wp(&|i| i.param1 = f32::NAN),
            MAV_MISSION_INVALID_PARAM1,
        ),
        (
            "DO_SET_SERVO",
            wp(&|i| i.command = MAV_CMD_DO_SET_SERVO),
            MAV_MISSION_UNSUPPORTED,
        ),
        (
            "LOCAL_NED frame",
            wp(&|i| i.frame = MavFrame::MAV_FRAME_LOCAL_NED),
            MAV_MISSION_UNSUPPORTED_FRAME,
        ),
    ]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_uploads_are_refused_and_the_previous_mission_stays() -> Result<()> {
    use MavMissionResult::*;
    let (v, mut g) = vehicle_and_gcs().await?;
    let good = mavsdk_mission()[..2].to_vec();
    assert_eq!(g.upload_mission(&good).await?, MAV_MISSION_ACCEPTED);
    for (what, items, expect) in bad_items() {
        assert_eq!(g.upload_mission(&items).await?, expect, "{what}");
    }
    // Over the capacity.
    g.send(&mission_count(10_000));
    let ack = g.wait_for(2 * S, |m| match m {
        MavMessage::MISSION_ACK(a) => Some(a.mavtype),
        _ => None,
    });
    assert_eq!(ack.await?, MAV_MISSION_NO_SPACE);
    // Out of sequence: item 2 answers the request for item 0.
    g.send(&mission_count(3));
    g.wait_for(2 * S, |m| {
        matches!(m, MavMessage::MISSION_REQUEST_INT(r) if r.seq == 0).then_some(())
    })
    .await?;
    let mut late = mission_item(2, MAV_CMD_NAV_WAYPOINT, [0.0; 4], 1.0, 1.0, 3.0);
    late.seq = 2;
    g.send(&MavMessage::MISSION_ITEM_INT(late));
    let ack = g.wait_for(2 * S, |m| match m {
        MavMessage::MISSION_ACK(a) => Some(a.mavtype),
        _ => None,
    });
    assert_eq!(ack.await?, MAV_MISSION_INVALID_SEQUENCE);
    // A geofence upload whose item is a waypoint: refused as unsupported (for the fence list),
    // and a real fence vertex list is stored and served as its own list.
    let fence = MavMissionType::MAV_MISSION_TYPE_FENCE;
    let fence_ack = |m: &MavMessage| match m {
        MavMessage::MISSION_ACK(a) => Some((a.mavtype, a.mission_type)),
        _ => None,
    };
    let count = MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: 1,
        target_system: 1,
        target_component: 1,
        mission_type: fence,
        opaque_id: 0,
    });
    g.send(&count);
    let mut item = mission_item(0, MAV_CMD_NAV_WAYPOINT, [0.0; 4], 1.0, 1.0, 3.0);
    item.mission_type = fence;
    g.send(&MavMessage::MISSION_ITEM_INT(item.clone()));
    assert_eq!(
        g.wait_for(2 * S, fence_ack).await?,
        (MAV_MISSION_UNSUPPORTED, fence)
    );
    g.send(&count);
    item.command = MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION;
    item.param1 = 50.0; // radius, m
    g.send(&MavMessage::MISSION_ITEM_INT(item));
    assert_eq!(
        g.wait_for(2 * S, fence_ack).await?,
        (MAV_MISSION_ACCEPTED, fence)
    );
    g.send(&MavMessage::MISSION_REQUEST_LIST(
        MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: fence,
        },
    ));
    let n = g.wait_for(2 * S, |m| match m {
        MavMessage::MISSION_COUNT(c) if c.mission_type == fence => Some(c.count),
        _ => None,
    });
    assert_eq!(n.await?, 1, "the fence downloads as its own list");
    // Through all of it the good mission stayed.
    let back = g.download_mission().await?;
    assert_eq!(back.len(), 2);
    assert!(same(&back[0], &good[0]) && same(&back[1], &good[1]));
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_lost_request_is_repeated_and_a_silent_upload_given_up() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    let request = |seq: u16| {
        move |m: &MavMessage| {
            matches!(m, MavMessage::MISSION_REQUEST_INT(r) if r.seq == seq).then_some(())
        }
    };
    g.send(&mission_count(2));
    g.wait_for(2 * S, request(0)).await?;
    // We "lose" that request: the vehicle asks again about 250 ms later (of its own time,
    // read from ODOMETRY stamps between the two, whatever delays our reading).
    let t0 = g.vehicle_time().expect("ODOMETRY before the request");
    g.wait_for(2 * S, request(0)).await?;
    let gap = g.vehicle_time().expect("ODOMETRY") - t0;
    println!("re-requested {gap:.3} s of vehicle time later");
    // 250 ms, checked at the plant's 40 ms wake-ups; the clock is read to 10 ms.
    assert!((0.24..0.40).contains(&gap), "re-requested after {gap:.3} s");
    let items = mavsdk_mission();
    g.send(&MavMessage::MISSION_ITEM_INT(items[0].clone()));
    g.wait_for(2 * S, request(1)).await?;
    g.send(&MavMessage::MISSION_ITEM_INT(items[1].clone()));
    let ack = g.wait_for(2 * S, |m| match m {
        MavMessage::MISSION_ACK(a) => Some(a.mavtype),
        _ => None,
    });
    assert_eq!(ack.await?, MavMissionResult::MAV_MISSION_ACCEPTED);
    // A client that goes silent mid-upload: given up after 5 s.
    g.send(&mission_count(2));
    g.wait_for(2 * S, request(0)).await?;
    let t0 = g.vehicle_time().expect("ODOMETRY before the request");
    let ack = g.wait_for(8 * S, |m| match m {
        MavMessage::MISSION_ACK(a) => Some(a.mavtype),
        _ => None,
    });
    assert_eq!(
        ack.await?,
        MavMissionResult::MAV_MISSION_OPERATION_CANCELLED
    );
    let waited = g.vehicle_time().expect("ODOMETRY") - t0;
    println!("a silent upload given up {waited:.3} s of vehicle time after its first request");
    assert!(
        (4.95..5.1).contains(&waited),
        "gave up {waited:.3} s of vehicle time after the first request"
    );
    assert_eq!(
        g.download_mission().await?.len(),
        2,
        "the uploaded mission stayed"
    );
    v.stop().await?;
    Ok(())
}

/// What a lockstep flight showed.
#[derive(Default, Debug)]
struct Flight {
    reached: Vec<u16>,
    armed: bool,
    position: Option<LOCAL_POSITION_NED_DATA>,
    max_up: f32,
    last_current: Option<MISSION_CURRENT_DATA>,
}

/// Steps a lockstep vehicle (any valid setpoint advances it one period) until `done` or
/// `sim_seconds` of simulated time, recording what it says.
async fn step_until(
    g: &mut Gcs,
    sim_seconds: f64,
    done: impl Fn(&Flight) -> bool,
) -> Result<Flight> {
    let mut f = Flight {
        armed: true,
        ..Flight::default()
    };
    let mut last_us = 0u64;
    let end_us = (sim_seconds * 1e6) as u64;
    while last_us < end_us {
        g.send(&attitude_target(0.0, 0.0, 0.0, 0.0));
        loop {
            let r = g.next(2 * S).await?;
            match r.message {
                MavMessage::ODOMETRY(o) if o.time_usec > last_us => {
                    last_us = o.time_usec;
                    break;
                }
                MavMessage::MISSION_ITEM_REACHED(m) => f.reached.push(m.seq),
                MavMessage::MISSION_CURRENT(c) => f.last_current = Some(c),
                MavMessage::HEARTBEAT(h) => {
                    f.armed = h
                        .base_mode
                        .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
                }
                MavMessage::LOCAL_POSITION_NED(p) => {
                    f.max_up = f.max_up.max(-p.z);
                    f.position = Some(p);
                }
                _ => {}
            }
        }
        if done(&f) {
            return Ok(f);
        }
    }
    bail!("not done within {sim_seconds} s of simulated time: {f:?}")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mission_is_flown_in_lockstep_with_every_item_reached() -> Result<()> {
    let v = spawn_vehicle(|c| c.lockstep = true).await?;
    let mut g = Gcs::connect(v.addr).await?;
    let here = |seq, cmd, p: [f32; 4]| {
        let mut i = mission_item(seq, cmd, p, 0.0, 0.0, 0.0);
        (i.x, i.y) = (0, 0); // no position: where the vehicle is
        i
    };
    let items = vec![
        mission_item(
            0,
            MAV_CMD_NAV_TAKEOFF,
            [0.0, 0.0, 0.0, f32::NAN],
            0.0,
            0.0,
            3.0,
        ),
        mission_item(
            1,
            MAV_CMD_NAV_WAYPOINT,
            [1.0, 0.5, 0.0, f32::NAN],
            10.0,
            0.0,
            3.0,
        ),
        here(2, MAV_CMD_DO_CHANGE_SPEED, [1.0, 2.0, -1.0, 0.0]),
        mission_item(
            3,
            MAV_CMD_NAV_WAYPOINT,
            [0.0, 0.5, 0.0, f32::NAN],
            10.0,
            10.0,
            4.0,
        ),
        here(4, MAV_CMD_NAV_LOITER_TIME, [1.0, 0.0, 0.0, 0.0]),
        here(5, MAV_CMD_NAV_LAND, [0.0; 4]),
    ];
    assert_eq!(
        g.upload_mission(&items).await?,
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    g.arm().await?;
    assert_eq!(
        g.set_mode(FlightMode::Mission).await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let f = step_until(&mut g, 120.0, |f| !f.armed).await?;
    assert_eq!(
        f.reached,
        vec![0, 1, 2, 3, 4, 5],
        "every item reached, in order"
    );
    let p = f.position.expect("positions");
    assert!(
        (p.x - 10.0).abs() < 0.7 && (p.y - 10.0).abs() < 0.7 && p.z.abs() < 0.05,
        "landed at the last waypoint: {p:?}"
    );
    assert!(
        (f.max_up - 4.0).abs() < 0.3,
        "flew at the waypoints' altitude: {}",
        f.max_up
    );
    let c = f.last_current.expect("MISSION_CURRENT");
    assert_eq!(c.mission_state, MissionState::MISSION_STATE_COMPLETE);
    assert_eq!(c.total, 6);
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn return_to_launch_climbs_flies_home_lands_and_disarms() -> Result<()> {
    let v = spawn_vehicle(|c| c.lockstep = true).await?;
    let mut g = Gcs::connect(v.addr).await?;
    assert_eq!(
        g.set_mode(FlightMode::ReturnToLaunch).await?,
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        "not flying"
    );
    let out = [mission_item(
        0,
        MAV_CMD_NAV_WAYPOINT,
        [30.0, 0.5, 0.0, f32::NAN],
        20.0,
        -5.0,
        4.0,
    )];
    assert_eq!(
        g.upload_mission(&out).await?,
        MavMissionResult::MAV_MISSION_ACCEPTED
    );
    g.arm().await?;
    assert_eq!(
        g.set_mode(FlightMode::Mission).await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    // Out at the waypoint (it holds there 30 s), then home: MAVSDK's DO_SET_MODE(129, 4, 5).
    step_until(&mut g, 60.0, |f| f.reached.contains(&0)).await?;
    let rtl = g
        .command(MAV_CMD_DO_SET_MODE, [129.0, 4.0, 5.0, 0.0, 0.0, 0.0, 0.0])
        .await?;
    assert_eq!(rtl, MavResult::MAV_RESULT_ACCEPTED);
    let hb = g.heartbeat().await?;
    assert_eq!(hb.custom_mode, FlightMode::ReturnToLaunch.custom_mode());
    let f = step_until(&mut g, 120.0, |f| !f.armed).await?;
    assert!(
        f.max_up > 9.7,
        "climbed to RTL_RETURN_ALT (10 m): {}",
        f.max_up
    );
    let p = f.position.expect("positions");
    assert!(
        p.x.hypot(p.y) < 1.0 && p.z.abs() < 0.05,
        "home, on the ground: {p:?}"
    );
    v.stop().await?;
    Ok(())
}

/// The fence list the vehicle serves (MISSION_REQUEST_LIST of MAV_MISSION_TYPE_FENCE), counted.
async fn fence_count(g: &mut Gcs) -> Result<u16> {
    g.send(&MavMessage::MISSION_REQUEST_LIST(
        MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_FENCE,
        },
    ));
    g.wait_for(2 * S, |m| match m {
        MavMessage::MISSION_COUNT(c)
            if c.mission_type == MavMissionType::MAV_MISSION_TYPE_FENCE =>
        {
            Some(c.count)
        }
        _ => None,
    })
    .await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mission_and_a_fence_uploaded_at_once_by_two_stations_both_succeed() -> Result<()> {
    // PX4 keeps a transfer for each MAVLink link: one station's mission upload under way does
    // not stop another's fence upload.
    let (v, mut a) = vehicle_and_gcs().await?;
    let mut b = Gcs::connect(v.addr).await?;
    let mission = mavsdk_mission();
    a.send(&mission_count(mission.len() as u16));
    let first = a
        .wait_for(2 * S, |m| match m {
            MavMessage::MISSION_REQUEST_INT(r) => Some(r.seq),
            _ => None,
        })
        .await?;
    assert_eq!(first, 0);
    // With the mission upload half begun, the other station uploads a fence whole.
    let mut circle = mission_item(
        0,
        MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
        [50.0, 0.0, 0.0, 0.0],
        0.0,
        0.0,
        0.0,
    );
    circle.mission_type = MavMissionType::MAV_MISSION_TYPE_FENCE;
    let fence = b
        .upload_list(MavMissionType::MAV_MISSION_TYPE_FENCE, &[circle])
        .await?;
    assert_eq!(fence, MavMissionResult::MAV_MISSION_ACCEPTED, "the fence");
    // The first station goes on where it was.
    a.send(&MavMessage::MISSION_ITEM_INT(mission[0].clone()));
    let result = a.answer_upload(&mission).await?;
    assert_eq!(
        result,
        MavMissionResult::MAV_MISSION_ACCEPTED,
        "the mission"
    );
    let back = b.download_mission().await?;
    assert_eq!(back.len(), mission.len());
    for (x, y) in mission.iter().zip(&back) {
        assert!(same(x, y), "{x:?} vs {y:?}");
    }
    assert_eq!(fence_count(&mut a).await?, 1, "the fence kept");
    v.stop().await?;
    Ok(())
}
