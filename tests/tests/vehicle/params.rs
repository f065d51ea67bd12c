//! The PARAM protocol: list, read by name, set, refusals that echo the old value.

use anyhow::Result;
use mavlink::dialects::common::*;
use protocol::Airframe;
use tests::*;
use tokio::time::timeout;

/// PARAM_REQUEST_LIST, then every PARAM_VALUE until each index has come: the count and the
/// (name, value) of each index.
async fn read_the_whole_list(
    g: &mut Gcs,
) -> Result<(u16, std::collections::BTreeMap<u16, (String, f32)>)> {
    g.send(&MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 1,
    }));
    let mut seen = std::collections::BTreeMap::new();
    let mut count = 0;
    timeout(5 * S, async {
        loop {
            let p = g
                .wait_for(2 * S, |m| match m {
                    MavMessage::PARAM_VALUE(p) => Some(p.clone()),
                    _ => None,
                })
                .await?;
            count = p.param_count;
            seen.insert(
                p.param_index,
                (
                    p.param_id
                        .to_str()
                        .unwrap_or("")
                        .trim_end_matches('\0')
                        .to_string(),
                    p.param_value,
                ),
            );
            if seen.len() == count as usize {
                return anyhow::Ok(());
            }
        }
    })
    .await??;
    Ok((count, seen))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn parameter_list_read_and_set() -> Result<()> {
    let (v, mut g) = vehicle_and_gcs().await?;
    let (count, seen) = read_the_whole_list(&mut g).await?;
    assert!(count > 40);
    assert_eq!(
        seen.keys().copied().collect::<Vec<_>>(),
        (0..count).collect::<Vec<_>>(),
        "indices 0..count, each once"
    );
    let names: Vec<&str> = seen.values().map(|(n, _)| n.as_str()).collect();
    for n in [
        "SIM_MASS",
        "SIM_KF",
        "SIM_KM",
        "SIM_W_MAX",
        "COM_OF_LOSS_T",
        "MC_ROLL_P",
        "MPC_XY_P",
        "SIM_PHYS_HZ",
    ] {
        assert!(names.contains(&n), "{n}");
    }
    let mass = seen.values().find(|(n, _)| n == "SIM_MASS").unwrap().1;
    assert_eq!(mass, Airframe::table1().mass as f32);

    let set = param_set;
    let value_of = |name: &'static str| {
        move |m: &MavMessage| match m {
            MavMessage::PARAM_VALUE(p)
                if p.param_id.to_str().unwrap_or("").trim_end_matches('\0') == name =>
            {
                Some(p.param_value)
            }
            _ => None,
        }
    };
    g.send(&set("COM_OF_LOSS_T", 0.5));
    assert_eq!(g.wait_for(2 * S, value_of("COM_OF_LOSS_T")).await?, 0.5);
    // Non-finite and out of range: refused, old value echoed.
    g.send(&set("COM_OF_LOSS_T", f32::NAN));
    assert_eq!(g.wait_for(2 * S, value_of("COM_OF_LOSS_T")).await?, 0.5);
    g.send(&set("COM_OF_LOSS_T", 1e6));
    assert_eq!(g.wait_for(2 * S, value_of("COM_OF_LOSS_T")).await?, 0.5);
    // Read-only.
    g.send(&set("SIM_PHYS_HZ", 50.0));
    assert_eq!(g.wait_for(2 * S, value_of("SIM_PHYS_HZ")).await?, 1000.0);
    // Read by name.
    g.send(&MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        param_index: -1,
        target_system: 1,
        target_component: 1,
        param_id: "SIM_IZZ".into(),
    }));
    assert_eq!(
        g.wait_for(2 * S, value_of("SIM_IZZ")).await?,
        Airframe::table1().inertia[2] as f32
    );
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_extended_parameter_protocol_is_not_served_as_by_px4s_autopilot() -> Result<()> {
    // PX4's autopilot serves PARAM_EXT_* to no one (MAVSDK's get/set_param_custom time out on
    // PX4 SIH too): the plain PARAM protocol is the one, and a PARAM_EXT_SET changes nothing.
    let (v, mut g) = vehicle_and_gcs().await?;
    let (_, before) = read_the_whole_list(&mut g).await?;
    let mut id = [0u8; 16];
    id[..13].copy_from_slice(b"MPC_XY_CRUISE");
    let mut value = [0u8; 128];
    value[..4].copy_from_slice(&9.0f32.to_le_bytes());
    g.send(&MavMessage::PARAM_EXT_SET(PARAM_EXT_SET_DATA {
        target_system: 1,
        target_component: 1,
        param_id: id.into(),
        param_value: value.into(),
        param_type: MavParamExtType::MAV_PARAM_EXT_TYPE_REAL32,
    }));
    g.send(&MavMessage::PARAM_EXT_REQUEST_READ(
        PARAM_EXT_REQUEST_READ_DATA {
            target_system: 1,
            target_component: 1,
            param_id: id.into(),
            param_index: -1,
        },
    ));
    let answer = g
        .wait_for(S, |m| {
            matches!(
                m,
                MavMessage::PARAM_EXT_VALUE(_) | MavMessage::PARAM_EXT_ACK(_)
            )
            .then_some(())
        })
        .await;
    assert!(answer.is_err(), "no PARAM_EXT answer");
    let (_, after) = read_the_whole_list(&mut g).await?;
    assert_eq!(before, after, "nothing changed");
    v.stop().await?;
    Ok(())
}
