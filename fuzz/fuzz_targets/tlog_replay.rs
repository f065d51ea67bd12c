//! `vehicle-sim view FILE.tlog` on any bytes: a replay or a clear error, never a panic; a
//! replay's timeline runs forward and holds nothing non-finite for the page to draw.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(r) = vehicle_sim::view::replay::from_tlog(data) else {
        return;
    };
    assert!(!r.frames.is_empty());
    assert!(r.frames.windows(2).all(|w| w[0].t <= w[1].t), "time runs forward");
    for f in &r.frames {
        for v in &f.vehicles {
            let numbers = v.pos.iter().chain(&v.vel).chain(&v.home).chain([&v.roll, &v.pitch, &v.yaw]);
            assert!(numbers.into_iter().all(|x| x.is_finite()), "{v:?}");
        }
    }
    serde_json::to_string(&r).expect("a replay serialises");
});
