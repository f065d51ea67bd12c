//! The airframe and scenario TOML loaders: any text loads or is refused with a key; an accepted
//! airframe validates, an accepted scenario's controller validates and its numbers are finite.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(a) = protocol::Airframe::from_toml(text) {
        a.validate().expect("a loaded airframe is valid");
        assert!(a.hover_rotor_speed() < a.rotor_speed_max);
    }
    let src = offboard::scenario::Source::from_text("fuzz.toml", text, std::path::Path::new("/nonexistent"));
    match src.scenario(&[]) {
        Ok(s) => {
            s.controller.validate().expect("a loaded controller is valid");
            assert!(s.duration.is_finite() && s.duration > 0.0);
            assert!(s.physics_hz.is_finite() && s.model.mass.is_finite());
            let r = s.trajectory.sample(s.duration * 0.5);
            let _ = r;
        }
        Err(e) => assert!(!e.key.is_empty(), "a refusal names a key: {e}"),
    }
});
