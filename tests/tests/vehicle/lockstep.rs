//! Lockstep: one setpoint, one control period; identical runs are bit-identical; time stands
//! still without setpoints while HEARTBEAT goes on.

use anyhow::Result;
use mavlink::dialects::common::*;
use protocol::mode::FlightMode;
use tests::*;

/// Steps a lockstep vehicle with a fixed setpoint script; returns every ODOMETRY payload.
async fn lockstep_run() -> Result<Vec<Vec<u8>>> {
    let v = spawn_vehicle(|c| c.lockstep = true).await?;
    let mut g = Gcs::connect(v.addr).await?;
    g.arm().await?;
    // The first setpoint makes the stream live (and advances 10 ms); then OFFBOARD.
    g.send(&attitude_target(0.0, 0.0, 0.0, 0.5));
    assert_eq!(
        g.set_mode(FlightMode::Offboard).await?,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let mut out = Vec::new();
    for k in 0..300 {
        let thrust = if k < 150 { 0.5 } else { 0.36 };
        let roll = if k > 100 { 0.1 } else { 0.0 };
        g.send(&attitude_target(roll, 0.0, 0.0, thrust));
        // Each setpoint is answered with the state after one SIM_LOCKSTEP_DT.
        let expect_us = (k as u64 + 2) * 10_000;
        let odo = g
            .wait_for(2 * S, |m| match m {
                MavMessage::ODOMETRY(o) if o.time_usec >= expect_us => Some(o.clone()),
                _ => None,
            })
            .await?;
        assert_eq!(odo.time_usec, expect_us, "one control period per setpoint");
        let mut bytes = Vec::new();
        for x in [
            odo.x,
            odo.y,
            odo.z,
            odo.vx,
            odo.vy,
            odo.vz,
            odo.q[0],
            odo.q[1],
            odo.q[2],
            odo.q[3],
            odo.rollspeed,
            odo.pitchspeed,
            odo.yawspeed,
        ] {
            bytes.extend(x.to_le_bytes());
        }
        bytes.extend(odo.time_usec.to_le_bytes());
        out.push(bytes);
    }
    v.stop().await?;
    Ok(out)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn lockstep_runs_are_bit_identical() -> Result<()> {
    let a = lockstep_run().await?;
    let b = lockstep_run().await?;
    assert_eq!(a.len(), 300);
    assert_eq!(a, b);
    // And the vehicle did move (the comparison is not of two empty flights).
    let z = f32::from_le_bytes(a[149][8..12].try_into()?);
    assert!(z < -0.1, "climbed: NED z {z}");
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn lockstep_time_stands_still_without_setpoints() -> Result<()> {
    let v = spawn_vehicle(|c| c.lockstep = true).await?;
    let mut g = Gcs::connect(v.addr).await?;
    // Heartbeats keep coming on the wall clock.
    g.heartbeat().await?;
    g.heartbeat().await?;
    let summary = v.stop().await?;
    assert_eq!(summary.sim_time, 0.0);
    Ok(())
}
