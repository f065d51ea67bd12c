//! The main job: vehicle-sim and the offboard side by side in one process, as separate tasks
//! talking only through real UDP sockets on loopback and real MAVLink.

use crate::fly::{fly, FlightReport, FlyConfig};
use crate::FlyError;
use protocol::connection::Address;
use std::future::Future;
use vehicle_sim::{Config, Server};

/// Starts a vehicle on `127.0.0.1:0` (no default remotes), flies `config` against it (its
/// address is filled in), and stops the vehicle.
pub async fn fly_against_sim(
    mut config: FlyConfig,
    shutdown: impl Future,
) -> Result<FlightReport, FlyError> {
    let mut vehicle = Config::for_instance(0);
    vehicle.bind = "127.0.0.1:0".parse().expect("valid address");
    vehicle.remotes.clear();
    vehicle.lockstep = config.lockstep;
    vehicle.settings.simulation.lockstep_dt = config.controller.h;
    if let Some(a) = &config.airframe {
        vehicle.settings.airframe = a.clone();
    }
    vehicle.signing_key = config.signing_key.clone();
    let server = Server::bind(vehicle).await?;
    config.address = Address::UdpOut(server.local_addr());
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let sim = tokio::spawn(server.run(async move {
        let _ = stopped.await;
    }));
    let result = fly(config, shutdown).await;
    let _ = stop.send(());
    match sim.await {
        Ok(Ok(summary)) => tracing::info!(
            "vehicle-sim: {:.2} s simulated, {} frames in, {} setpoints accepted, {} rejected",
            summary.sim_time,
            summary.link.frames_in,
            summary.counters.setpoints_accepted,
            summary.counters.setpoints_rejected
        ),
        Ok(Err(e)) => tracing::warn!("vehicle-sim: {e}"),
        Err(e) => tracing::warn!("vehicle-sim task: {e}"),
    }
    result
}
