//! vehicle-sim's ingress: the input is one UDP datagram (after a first byte that picks how many
//! physics steps follow), fed to a fresh vehicle through the real intake and dispatch
//! (`Server::ingest`: scanner, signing off, decoder, parse, apply, answers), then stepped.
//!
//! Invariants, not just "no panic": the vehicle's state stays finite; exactly one COMMAND_ACK
//! goes out per command for us; a datagram whose setpoints were all rejected leaves the previous
//! setpoint in force.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

fn runtime() -> &'static tokio::runtime::Runtime {
    static RT: OnceLock<tokio::runtime::Runtime> = OnceLock::new();
    RT.get_or_init(|| {
        tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap()
    })
}

fuzz_target!(|data: &[u8]| {
    let Some((&steps, datagram)) = data.split_first() else {
        return;
    };
    let rt = runtime();
    let _in = rt.enter();
    let mut config = vehicle_sim::Config::for_instance(0);
    config.bind = "127.0.0.1:0".parse().unwrap();
    config.remotes.clear();
    let mut server = rt.block_on(vehicle_sim::Server::bind(config)).unwrap();
    let from = "127.0.0.1:9".parse().unwrap();
    let before = server.counters();
    let setpoint = server.vehicle().setpoint().map(|s| s.0);
    server.ingest(datagram, from, (steps % 64) as usize);
    let after = server.counters();
    let v = server.vehicle();
    assert!(v.sim.truth().is_finite(), "non-finite state: {:?}", v.sim.truth());
    assert_eq!(
        after.acks_sent - before.acks_sent,
        after.commands - before.commands,
        "one COMMAND_ACK per command"
    );
    if after.setpoints_rejected > before.setpoints_rejected
        && after.setpoints_accepted == before.setpoints_accepted
    {
        assert_eq!(v.setpoint().map(|s| s.0), setpoint, "a rejected setpoint changed nothing");
    }
});
