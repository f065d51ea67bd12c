//! Lockstep through a link that loses, duplicates and reorders datagrams: the flight is the
//! clean one, bit for bit. A lost setpoint (the vehicle never stepped) and a lost answer (it
//! stepped, and must not step again) are both resent until answered; a resent or duplicated
//! setpoint never steps the physics twice, and a late or duplicated answer never stands for the
//! next step's. Asserts no timing: how fast it recovers is the `lossy` benchmark's. (The whole
//! flight over 5 % loss and 1 % duplicates is `hostile.rs`'s, and through the real binaries
//! `binaries.rs`'s.)

use anyhow::Result;
use offboard::fly::{FlightReport, FlyConfig};
use proptest::prelude::*;
use protocol::connection::Address;
use std::sync::OnceLock;
use std::time::Duration;
use tests::impair::{proxy, Impairment};
use tests::*;

/// Seconds of the rectangle each flight flies (after its climb).
const DURATION: f64 = 2.0;

/// One short lockstep flight, through a proxy impairing both ways with `link` if given.
async fn flight(link: Option<(Impairment, Impairment, u64)>) -> Result<FlightReport> {
    let v = spawn_vehicle(|c| c.lockstep = true).await?;
    let p = match link {
        Some((up, down, seed)) => Some(proxy(v.addr, up, down, seed).await?),
        None => None,
    };
    let to = p.as_ref().map_or(v.addr, |p| p.addr);
    let mut c = FlyConfig::new(Address::UdpOut(to));
    c.lockstep = true;
    c.duration = Some(DURATION);
    let r = fly_within(c, 300 * S).await??;
    v.stop().await?;
    Ok(r)
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

/// The flight over a clean link, flown once for every case.
fn clean() -> &'static FlightReport {
    static CLEAN: OnceLock<FlightReport> = OnceLock::new();
    CLEAN.get_or_init(|| runtime().block_on(flight(None)).unwrap())
}

fn impairment() -> impl Strategy<Value = Impairment> {
    (
        0.0..0.25f64,
        0.0..0.2f64,
        prop_oneof![Just(0u64), 0..1500u64],
    )
        .prop_map(|(drop, duplicate, jitter_us)| Impairment {
            drop,
            duplicate,
            delay: Duration::ZERO,
            jitter: Duration::from_micros(jitter_us),
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, ..ProptestConfig::default() })]

    #[test]
    fn loss_duplication_and_reordering_leave_the_flight_bit_identical(
        up in impairment(),
        down in impairment(),
        seed in any::<u64>(),
    ) {
        let clean = clean();
        let r = runtime().block_on(flight(Some((up, down, seed)))).unwrap();
        println!(
            "up {up:?}, down {down:?}: {} resends, {} duplicates",
            r.resends, r.duplicates
        );
        prop_assert!(r.landed);
        prop_assert_eq!(&r.figures, &clean.figures);
        prop_assert_eq!(r.samples.len(), clean.samples.len());
        prop_assert!(r.samples == clean.samples, "the samples differ");
    }
}
