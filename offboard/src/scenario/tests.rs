//! Scenario files: defaults, keys, errors with file, line and key, overrides.

use super::*;
use crate::controller::{Law, Saturation};

fn load(text: &str) -> Result<Scenario, ScenarioError> {
    Source::from_text("test.toml", text, Path::new(".")).scenario(&[])
}

#[test]
fn the_builtin_is_the_papers_section5() {
    let s = Source::paper().scenario(&[]).unwrap();
    assert_eq!(s.name, "paper-section5");
    assert_eq!(s.plant, Airframe::table1());
    assert_eq!(s.model, Airframe::table1());
    assert_eq!(
        s.controller,
        ControllerConfig {
            saturation: Saturation::Paper,
            ..ControllerConfig::proposed()
        }
    );
    assert_eq!(s.trajectory.name(), "rectangle");
    assert_eq!(
        (s.duration, s.physics_hz, s.seed, s.control_delay),
        (60.0, 1000.0, 0, 0)
    );
}

#[test]
fn an_empty_file_is_the_paper_with_guards() {
    let s = load("").unwrap();
    assert_eq!(s.controller, ControllerConfig::proposed());
    assert_eq!(s.name, "test");
}

#[test]
fn keys_set_the_experiment() {
    let s = load(
        r#"
        name = "x"
        duration = 20
        seed = 9
        [controller]
        law = "timescale"
        k3 = [4, 5, 6]
        f = 30
        saturation = "paper"
        [trajectory]
        kind = "circle"
        radius = 3.0
        period = 10.0
        [disturbance]
        wind = [2.0, 0.0, 0.0]
        drag = 0.2
        mass_error = 0.1
        control_delay = 2
        [disturbance.sensor_noise]
        position = 0.01
        "#,
    )
    .unwrap();
    assert_eq!(s.controller.law, Law::Timescale);
    assert_eq!(s.controller.k3, [4.0, 5.0, 6.0]);
    assert_eq!(s.controller.k4, [100.0; 3], "algorithm A's default");
    assert_eq!(s.controller.f, 30.0);
    assert_eq!(s.plant.wind, [2.0, 0.0, 0.0]);
    assert_eq!(s.plant.linear_drag, 0.2);
    assert!((s.model.mass - 1.1 * s.plant.mass).abs() < 1e-15);
    assert_eq!(s.plant.sensor_noise.position, 0.01);
    assert_eq!(s.control_delay, 2);
    assert_eq!((s.duration, s.seed), (20.0, 9));
}

#[test]
fn inline_airframe_and_airframe_file() {
    let inline = format!(
        "[airframe]\n{}",
        protocol::airframe::TABLE1_TOML
            .replace("mass = 0.468", "mass = 0.5")
            .replace("[sensor_noise]", "[airframe.sensor_noise]")
    );
    assert_eq!(load(&inline).unwrap().plant.mass, 0.5);
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let s = Source::from_text(
        "s.toml",
        "airframe = \"../plant/airframes/zuo-table1.toml\"",
        here,
    )
    .scenario(&[])
    .unwrap();
    assert_eq!(s.plant, Airframe::table1());
    let e = load("airframe = \"/no/such.toml\"").unwrap_err();
    assert_eq!((e.key.as_str(), e.line), ("airframe", Some(1)), "{e}");
}

#[test]
fn bad_files_are_refused_with_file_line_and_key() {
    let cases: [(&str, &str, usize); 9] = [
        ("duration = 60\nbogus = 1\n", "bogus", 2),
        ("[controller]\nf = \"ten\"\n", "controller.f", 2),
        ("[controller]\nk3 = [1, 2]\n", "controller.k3", 2),
        ("\n[controller]\nlaw = \"pid\"\n", "controller.law", 3),
        ("[controller]\n\nf = 0.5\n", "controller.f", 3),
        ("[controller]\nk2 = -1\n", "controller.k2", 2),
        ("physics_hz = 1050\n", "physics_hz", 1),
        (
            "[trajectory]\nkind = \"circle\"\nradius = -2\nperiod = 10\n",
            "trajectory.radius",
            3,
        ),
        ("[disturbance]\nwind = [3, 0, 0]\n", "disturbance.drag", 1),
    ];
    for (text, key, line) in cases {
        let e = load(text).unwrap_err();
        assert_eq!(e.key, key, "{text:?}: {e}");
        assert_eq!(e.file, "test.toml");
        if key != "disturbance.drag" {
            assert_eq!(e.line, Some(line), "{text:?}: {e}");
        }
        assert!(e.to_string().starts_with("test.toml:"), "{e}");
    }
    let e =
        load("[trajectory]\nkind = \"circle\"\nradius = 1\nperiod = 2\nradiuss = 3\n").unwrap_err();
    assert!(
        e.reason.contains("radiuss") && e.key.starts_with("trajectory"),
        "{e}"
    );
    let e = load("duration = [").unwrap_err();
    assert!(e.line == Some(1), "{e}");
    // Found by fuzzing (config_toml): an empty key was reported with an empty name.
    let e = load("'' = \"hover\"\nduration = 30.0\n").unwrap_err();
    assert_eq!(e.key, "\"\"", "{e}");
    assert_eq!(e.line, Some(1));
}

#[test]
fn overrides_replace_keys_and_are_named_when_they_break_it() {
    let src = Source::paper();
    let o: Override = "controller.f=3".parse().unwrap();
    let s = src.scenario(&[o]).unwrap();
    assert_eq!(s.controller.f, 3.0);
    let s = src
        .scenario(&[
            "controller.law=timescale".parse().unwrap(),
            "controller.k3=4".parse().unwrap(),
        ])
        .unwrap();
    assert_eq!(s.controller.law, Law::Timescale);
    assert_eq!(s.controller.k3, [4.0; 3]);
    let e = src
        .scenario(&["controller.f=0.1".parse().unwrap()])
        .unwrap_err();
    assert_eq!(e.key, "controller.f");
    assert_eq!(e.via.as_deref(), Some("--set controller.f=0.1"), "{e}");
    let e = src
        .scenario(&["controller.ff=3".parse().unwrap()])
        .unwrap_err();
    assert!(e.reason.contains("ff") && e.via.is_some(), "{e}");
    assert!("nothing".parse::<Override>().is_err());
    assert!("a..b=1".parse::<Override>().is_err());
}
