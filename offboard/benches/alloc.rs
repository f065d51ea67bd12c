//! Allocations per lockstep control period of a whole flight (the offboard's loop: telemetry
//! in, the laws, the setpoint out; and the in-process vehicle answering it), counted by a
//! counting global allocator (dhat): a flight with a 40 s trajectory against one with a 10 s
//! trajectory, the same climb and landing, so the difference is what 3,000 control periods
//! allocate. Expected: 0.

#[global_allocator]
static ALLOC: dhat::Alloc = dhat::Alloc;

use offboard::fly::FlyConfig;
use protocol::connection::Address;

fn flight_blocks(rt: &tokio::runtime::Runtime, duration: f64) -> (u64, usize) {
    let mut cfg = FlyConfig::new(Address::UdpOut("127.0.0.1:9".parse().unwrap()));
    cfg.lockstep = true;
    cfg.duration = Some(duration);
    let before = dhat::HeapStats::get().total_blocks;
    let r = rt
        .block_on(offboard::demo::fly_against_sim(
            cfg,
            std::future::pending::<()>(),
        ))
        .unwrap();
    assert!(r.landed);
    (
        dhat::HeapStats::get().total_blocks - before,
        r.samples.len(),
    )
}

fn main() {
    let _profiler = dhat::Profiler::builder().testing().build();
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    let (short, long) = if std::env::args().any(|a| a == "--bench") {
        (10.0, 40.0)
    } else {
        (2.0, 4.0)
    };
    let (a, na) = flight_blocks(&rt, short);
    let (b, nb) = flight_blocks(&rt, long);
    let periods = nb - na;
    println!(
        "alloc/lockstep_control_period: a {short} s flight allocates {a} blocks, a {long} s one {b}: {} allocations in the {periods} extra control periods ({:.4} a period)",
        b as i64 - a as i64,
        (b as f64 - a as f64) / periods.max(1) as f64
    );
}
