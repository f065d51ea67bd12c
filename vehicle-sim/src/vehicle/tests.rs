//! The composed vehicle: the simulator flown by the flight stack, mode by mode, as a user of
//! PX4 SITL sees it.

use super::*;
use crate::failure::{Injection, Kind, Unit};
use crate::geofence::Geofence;
use plant::sensors::Sensor;
use protocol::setpoint::{AttitudeSetpoint, PositionSetpoint, RotorSetpoint};

fn run(v: &mut Vehicle, seconds: f64) {
    for _ in 0..(seconds * 1000.0).round() as usize {
        v.step(1e-3);
    }
}

#[test]
fn disarmed_on_the_ground_stays_put() {
    let mut v = Vehicle::new(Settings::default());
    run(&mut v, 1.0);
    assert!(v.landed() && !v.armed());
    assert_eq!(v.sim.truth().position, Vector3::zeros());
    assert_eq!(v.mode(), FlightMode::Loiter);
}

#[test]
fn offboard_needs_live_setpoints_and_falls_back_to_loiter() {
    let mut v = Vehicle::new(Settings::default());
    assert!(matches!(
        v.set_mode(FlightMode::Offboard),
        Err(Refusal::NotNow(_))
    ));
    v.arm().unwrap();
    let hover = Setpoint::Rotors(RotorSetpoint {
        normalized: [v.sim.airframe().hover_rotor_speed() * 1.05 / 1000.0; 4],
    });
    v.accept_setpoint(hover);
    v.set_mode(FlightMode::Offboard).unwrap();
    for _ in 0..100 {
        v.accept_setpoint(hover);
        run(&mut v, 0.01);
    }
    assert!(!v.landed(), "climbing on rotor setpoints");
    v.drain_events();
    // Stop streaming: LOITER after COM_OF_LOSS_T.
    run(&mut v, 0.99);
    assert_eq!(v.mode(), FlightMode::Offboard);
    run(&mut v, 0.02);
    assert_eq!(v.mode(), FlightMode::Loiter);
    let ev = v.drain_events();
    assert!(ev.contains(&Event::StateChanged));
    assert!(ev
        .iter()
        .any(|e| matches!(e, Event::Text(_, t) if t.contains("LOITER"))));
    let z = v.sim.truth().position.z;
    run(&mut v, 3.0);
    assert!(
        (v.sim.truth().position.z - z).abs() < 0.3,
        "holds, no fall: {} vs {z}",
        v.sim.truth().position.z
    );
}

#[test]
fn takeoff_loiter_land_disarm() {
    let mut v = Vehicle::new(Settings::default());
    assert!(v.takeoff(None).is_err(), "arm first");
    v.arm().unwrap();
    v.takeoff(None).unwrap();
    run(&mut v, 6.0);
    assert_eq!(v.mode(), FlightMode::Loiter);
    assert!(
        (v.sim.truth().position.z - 2.5).abs() < 0.15,
        "{}",
        v.sim.truth().position.z
    );
    assert!(v.disarm(false).is_err(), "no disarm in the air");
    v.set_mode(FlightMode::Land).unwrap();
    run(&mut v, 3.0);
    assert_eq!(v.landed_state(), MavLandedState::MAV_LANDED_STATE_LANDING);
    run(&mut v, 4.0);
    assert!(v.landed());
    assert!(!v.armed(), "disarmed after touchdown");
    assert!(v.sim.truth().position.z == 0.0);
}

#[test]
fn sihs_plant_takes_off_and_holds_its_altitude() {
    let settings = Settings {
        airframe: protocol::Airframe::named("px4-sih-quadx").unwrap(),
        ..Settings::default()
    };
    let mut v = Vehicle::new(settings);
    v.arm().unwrap();
    v.takeoff(None).unwrap();
    run(&mut v, 8.0);
    let p = v.sim.truth().position;
    assert_eq!(v.mode(), FlightMode::Loiter);
    assert!((p.z - 2.5).abs() < 0.15 && p.xy().norm() < 0.05, "{p}");
    assert!(v.sim.truth().body_rates.norm() < 0.01);
}

#[test]
fn attitude_setpoint_at_hover_thrust_hovers() {
    let mut v = Vehicle::new(Settings::default());
    v.arm().unwrap();
    let thrust = v.sim.airframe().weight() / v.sim.airframe().max_thrust();
    let sp = |t: f64| {
        Setpoint::Attitude(AttitudeSetpoint {
            attitude: Some(nalgebra::UnitQuaternion::identity()),
            body_rates: [None; 3],
            thrust: t,
        })
    };
    v.accept_setpoint(sp(thrust * 1.2));
    v.set_mode(FlightMode::Offboard).unwrap();
    for _ in 0..100 {
        v.accept_setpoint(sp(thrust * 1.2));
        run(&mut v, 0.01);
    }
    assert!(!v.landed());
    let vz = v.sim.truth().velocity.z;
    assert!(vz > 0.5, "climbing {vz}");
    for _ in 0..100 {
        v.accept_setpoint(sp(thrust));
        run(&mut v, 0.01);
    }
    assert!(
        (v.sim.truth().velocity.z - vz).abs() < 0.01,
        "thrust = weight: no more acceleration"
    );
    assert!(v.sim.truth().tilt() < 1e-3);
}

#[test]
fn arming_again_after_a_landing_does_not_disarm_at_once() {
    let mut v = Vehicle::new(Settings::default());
    v.arm().unwrap();
    v.takeoff(Some(1.0)).unwrap();
    run(&mut v, 4.0);
    v.set_mode(FlightMode::Land).unwrap();
    run(&mut v, 6.0);
    assert!(!v.armed() && v.landed());
    // Still in LAND, on the ground: arming holds until it has flown again.
    v.arm().unwrap();
    run(&mut v, 3.0);
    assert!(v.armed());
    v.takeoff(None).unwrap();
    run(&mut v, 5.0);
    assert!(!v.landed());
}

#[test]
fn a_drop_is_reported_and_disarms() {
    let mut v = Vehicle::new(Settings::default());
    v.arm().unwrap();
    v.takeoff(Some(5.0)).unwrap();
    run(&mut v, 8.0);
    v.disarm(true).unwrap();
    run(&mut v, 2.0);
    let ev = v.drain_events();
    assert!(ev.iter().any(|e| matches!(e, Event::Text(MavSeverity::MAV_SEVERITY_CRITICAL, t) if t.contains("impact"))), "{ev:?}");
    assert_eq!(v.sim.truth().position.z, 0.0);
}

fn hovering() -> Vehicle {
    let mut v = Vehicle::new(Settings::default());
    v.arm().unwrap();
    v.takeoff(None).unwrap();
    run(&mut v, 6.0);
    assert_eq!(v.mode(), FlightMode::Loiter);
    v
}

#[test]
fn reposition_flies_to_the_point_at_most_at_its_speed_and_turns_to_the_heading() {
    let mut v = hovering();
    v.reposition(Reposition {
        east_north: Some([-6.0, 8.0]),
        up: Some(5.0),
        yaw: Some(std::f64::consts::FRAC_PI_2),
        speed: Some(2.0),
    })
    .unwrap();
    let mut fastest: f64 = 0.0;
    for _ in 0..15 {
        run(&mut v, 1.0);
        fastest = fastest.max(v.sim.truth().velocity.xy().norm());
    }
    let p = v.sim.truth().position;
    assert!(
        (p - nalgebra::Vector3::new(-6.0, 8.0, 5.0)).norm() < 0.1,
        "{p}"
    );
    // The speed limit is on the velocity setpoint; the velocity loop overshoots it by ~10 %.
    assert!(
        fastest > 1.8 && fastest < 2.3,
        "2 m/s (sampled each second): {fastest}"
    );
    let yaw = v.sim.truth().euler().z;
    assert!(
        (yaw - std::f64::consts::FRAC_PI_2).abs() < 0.02,
        "facing north: {yaw}"
    );

    // HOLD selected again (MAVSDK does before each goto) keeps the point.
    v.set_mode(FlightMode::Loiter).unwrap();
    run(&mut v, 1.0);
    assert!((v.sim.truth().position - p).norm() < 0.05);
    // Only an altitude: the point held stays, the height changes.
    let only_up = Reposition {
        east_north: None,
        up: Some(3.0),
        yaw: None,
        speed: None,
    };
    v.reposition(only_up).unwrap();
    run(&mut v, 8.0);
    let q = v.sim.truth().position;
    assert!(
        (q - nalgebra::Vector3::new(-6.0, 8.0, 3.0)).norm() < 0.1,
        "{q}"
    );
}

#[test]
fn a_disarmed_vehicle_enters_hold_and_keeps_no_reposition_point() {
    let mut v = Vehicle::new(Settings::default());
    v.set_mode(FlightMode::Land).unwrap();
    let r = Reposition {
        east_north: Some([50.0, 50.0]),
        up: Some(10.0),
        yaw: None,
        speed: None,
    };
    v.reposition(r).unwrap();
    assert_eq!(v.mode(), FlightMode::Loiter);
    v.arm().unwrap();
    run(&mut v, 3.0);
    let p = v.sim.truth().position;
    assert!(
        p.norm() < 0.01,
        "armed in HOLD on the ground, it stays: {p}"
    );
}

#[test]
fn orbit_circles_the_centre_clockwise_at_its_radius_and_speed_facing_it() {
    let mut v = hovering();
    let none = OrbitRequest {
        radius: None,
        velocity: None,
        yaw_behaviour: None,
        center: None,
        up: None,
    };
    assert!(
        Vehicle::new(Settings::default()).orbit(none).is_err(),
        "not flying"
    );
    let r = OrbitRequest {
        radius: Some(5.0),
        velocity: Some(2.0),
        yaw_behaviour: Some(0),
        center: Some([3.0, 0.0]),
        up: Some(4.0),
    };
    v.orbit(r).unwrap();
    assert_eq!(v.mode(), FlightMode::Orbit);
    run(&mut v, 20.0);
    let mut angle_before = None;
    for _ in 0..20 {
        run(&mut v, 0.25);
        let s = *v.sim.truth();
        let (dx, dy) = (s.position.x - 3.0, s.position.y);
        let d = dx.hypot(dy);
        assert!((d - 5.0).abs() < 0.3, "on the circle: {d}");
        assert!(
            (s.position.z - 4.0).abs() < 0.1,
            "at its height: {}",
            s.position.z
        );
        let speed = s.velocity.xy().norm();
        assert!((speed - 2.0).abs() < 0.3, "at its speed: {speed}");
        let facing = (-dy).atan2(-dx);
        let yaw_error = protocol::frames::wrap_pi(s.euler().z - facing);
        assert!(yaw_error.abs() < 0.15, "facing the centre: {yaw_error}");
        let angle = dy.atan2(dx);
        if let Some(before) = angle_before {
            assert!(
                protocol::frames::wrap_pi(angle - before) < 0.0,
                "clockwise from above"
            );
        }
        angle_before = Some(angle);
    }
    // Radius out of PX4's range: refused, the orbit stays.
    let far = OrbitRequest {
        radius: Some(2000.0),
        ..r
    };
    assert!(v.orbit(far).is_err());
    assert_eq!(v.stack.navigator().orbit_in_force().unwrap().radius, 5.0);
}

#[test]
fn follow_target_keeps_behind_a_walking_target_at_its_distance_and_height() {
    use crate::vehicle::follow::Report;
    let mut v = hovering();
    assert!(matches!(
        Vehicle::new(Settings::default()).set_mode(FlightMode::FollowTarget),
        Err(Refusal::NotNow(_))
    ));
    v.set_mode(FlightMode::FollowTarget).unwrap();
    // Walking north at 1.5 m/s from 10 m north of home, reported at 1 Hz.
    let mut t = v.time();
    let start = t;
    while t - start < 40.0 {
        let north = 10.0 + 1.5 * (t - start);
        v.follow_target(Report {
            position: nalgebra::Vector3::new(0.0, north, 0.0),
            velocity: nalgebra::Vector3::new(0.0, 1.5, 0.0),
        });
        run(&mut v, 1.0);
        t = v.time();
    }
    let target_north = 10.0 + 1.5 * (t - start);
    let p = v.sim.truth().position;
    assert!(
        (target_north - p.y - 8.0).abs() < 0.5,
        "8 m behind: {p} vs {target_north}"
    );
    assert!(p.x.abs() < 0.5 && (p.z - 8.0).abs() < 0.3, "{p}");
    let yaw = v.sim.truth().euler().z;
    assert!(
        (yaw - std::f64::consts::FRAC_PI_2).abs() < 0.1,
        "facing it (north): {yaw}"
    );
    // Reports stop: after 3 s the target is lost and the vehicle holds.
    run(&mut v, 5.0);
    let held = v.sim.truth().position;
    run(&mut v, 3.0);
    assert!((v.sim.truth().position - held).norm() < 0.3);
    assert_eq!(v.mode(), FlightMode::FollowTarget);
}

#[test]
fn posctl_flies_the_sticks_and_holds_where_they_centre() {
    use crate::vehicle::manual::Sticks;
    let mut v = hovering();
    v.set_mode(FlightMode::Position).unwrap();
    let yaw = v.sim.truth().euler().z;
    let start = v.sim.truth().position;
    let centred = Sticks {
        x: 0.0,
        y: 0.0,
        z: 0.5,
        r: 0.0,
    };
    let sticks = |v: &mut Vehicle, s: Sticks, seconds: f64| {
        for _ in 0..(seconds * 20.0) as usize {
            v.manual_control(s);
            run(v, 0.05);
        }
    };
    // Half forward for 4 s: along the heading towards 2.3 m/s (the deadzone out, (0.5 -
    // 0.1) / 0.9 = 0.444, then the expo: 0.4 x 0.444 + 0.6 x 0.444^3 = 0.230 of 10 m/s),
    // built as an acceleration against the drag (time constant 1.7 s): 2.1 m/s at 4 s.
    sticks(&mut v, Sticks { x: 0.5, ..centred }, 4.0);
    let moved = v.sim.truth().position - start;
    let along = moved.x * yaw.cos() + moved.y * yaw.sin();
    let speed = v.sim.truth().velocity.xy().norm();
    assert!(
        along > 5.0 && (speed - 2.30).abs() < 0.3,
        "{moved} at {speed} m/s"
    );
    assert!((moved.z).abs() < 0.3, "the height held: {moved}");
    // Centred: it stops and holds.
    sticks(&mut v, centred, 4.0);
    let stopped = v.sim.truth().position;
    sticks(&mut v, centred, 2.0);
    assert!((v.sim.truth().position - stopped).norm() < 0.2);
    // Full throttle climbs at MPC_Z_VEL_MAX_UP; sticks lost (none for 0.5 s): hold.
    sticks(&mut v, Sticks { z: 1.0, ..centred }, 3.0);
    assert!((v.sim.truth().velocity.z - v.settings.position.z_vel_max_up).abs() < 0.3);
    run(&mut v, 4.0);
    assert!(
        v.sim.truth().velocity.norm() < 0.2,
        "{}",
        v.sim.truth().velocity
    );
}

fn hovering_with(settings: Settings) -> Vehicle {
    let mut v = Vehicle::new(settings);
    v.arm().unwrap();
    v.takeoff(None).unwrap();
    run(&mut v, 6.0);
    v
}

/// Flies east at 2 m/s in OFFBOARD (setpoints kept live) for `seconds`.
fn fly_east(v: &mut Vehicle, seconds: f64) {
    let east = PositionSetpoint {
        position: [None, None, Some(2.5)],
        velocity: [Some(2.0), Some(0.0), None],
        acceleration: [None; 3],
        yaw: None,
        yaw_rate: None,
    };
    v.accept_setpoint(Setpoint::Position(east));
    v.set_mode(FlightMode::Offboard).unwrap();
    for _ in 0..(seconds * 10.0) as usize {
        if v.mode() == FlightMode::Offboard {
            v.accept_setpoint(Setpoint::Position(east));
        }
        run(v, 0.1);
    }
}

#[test]
fn a_breach_holds_by_default_with_px4s_words_once() {
    let mut v = hovering_with(Settings::default());
    v.stack.set_geofence(Geofence::square(8.0));
    v.drain_events();
    fly_east(&mut v, 8.0);
    assert_eq!(v.mode(), FlightMode::Loiter, "GF_ACTION 2: HOLD");
    let x = v.sim.truth().position.x;
    assert!(
        (x - 8.0).abs() < 1.0,
        "holding where it crossed the fence: {x}"
    );
    let events = v.drain_events();
    let texts: Vec<_> = events
        .iter()
        .filter(|e| matches!(e, Event::Text(_, t) if t.starts_with("Geofence")))
        .collect();
    assert_eq!(texts.len(), 1, "{texts:?}");
}

#[test]
fn gf_action_return_lands_at_the_closest_rally_point_and_none_ignores_the_fence() {
    let mut s = Settings::default();
    s.safety.geofence_action = 3.0;
    let mut v = hovering_with(s.clone());
    v.stack.set_geofence(Geofence::square(8.0));
    v.stack.set_rally(vec![[12.0, 3.0], [-40.0, 0.0]]);
    fly_east(&mut v, 8.0);
    assert_eq!(v.mode(), FlightMode::ReturnToLaunch);
    run(&mut v, 40.0);
    let p = v.sim.truth().position;
    assert!(v.landed(), "landed");
    assert!(
        (p.x - 12.0).hypot(p.y - 3.0) < 1.0,
        "at the rally point closer than home: {p}"
    );

    s.safety.geofence_action = 0.0;
    let mut v = hovering_with(s);
    v.stack.set_geofence(Geofence::square(8.0));
    fly_east(&mut v, 8.0);
    assert_eq!(v.mode(), FlightMode::Offboard, "GF_ACTION 0: nothing");
    assert!(v.sim.truth().position.x > 12.0);
}

fn injection(unit: Unit, kind: Kind, instance: u8) -> Injection {
    Injection {
        unit,
        kind,
        instance,
    }
}

#[test]
fn a_motor_off_stops_only_under_ca_failure_mode_as_px4() {
    // PX4 SITL: CA_FAILURE_MODE 0 (its default) acknowledges the failure and flies on.
    let mut v = hovering_with(Settings::default());
    v.inject_failure(injection(Unit::Motor, Kind::Off, 1))
        .unwrap();
    run(&mut v, 3.0);
    assert!((v.sim.truth().position.z - 2.5).abs() < 0.2 && v.armed());
    // With the allocator acting on failures the motor stops: a quadrotor falls.
    v.settings.safety.motor_failure_mode = 1.0;
    run(&mut v, 0.01);
    assert_eq!(v.rotor_command()[0], 0.0);
    run(&mut v, 3.0);
    assert!(
        v.landed() || v.sim.truth().position.z < 1.0,
        "{}",
        v.sim.truth().position
    );
    // OK brings it back.
    v.inject_failure(injection(Unit::Motor, Kind::Ok, 0))
        .unwrap();
    assert_eq!(v.motor_failures().stopped(1.0), 0);
}

#[test]
fn an_empty_battery_lands_at_the_emergency_level_as_px4_sitl() {
    // COM_LOW_BAT_ACT 3 (SITL's default): emergency => land.
    let mut v = hovering_with(Settings::default());
    assert_eq!(v.settings.low_battery_action, 3.0);
    v.inject_failure(injection(Unit::Battery, Kind::Off, 0))
        .unwrap();
    run(&mut v, 0.1);
    assert_eq!(v.mode(), FlightMode::Land);
    assert!(v
        .drain_events()
        .iter()
        .any(|e| matches!(e, Event::Text(_, t) if t.starts_with("Emergency battery"))));
}

#[test]
fn failure_injection_is_denied_when_disabled_and_a_failed_sensor_blocks_arming() {
    let mut settings = Settings::default();
    settings.safety.failure_injection = 0.0;
    let mut v = Vehicle::new(settings);
    assert!(matches!(
        v.inject_failure(injection(Unit::Sensor(Sensor::Gps), Kind::Off, 0)),
        Err(Some(Refusal::Denied(_)))
    ));
    assert_eq!(*v.sensor_faults(), plant::sensors::Faults::default());
    v.settings.safety.failure_injection = 1.0;
    assert_eq!(
        v.inject_failure(injection(Unit::Sensor(Sensor::Baro), Kind::Wrong, 0)),
        Err(None)
    );
    v.inject_failure(injection(Unit::Sensor(Sensor::Gyro), Kind::Stuck, 0))
        .unwrap();
    assert!(matches!(v.arm(), Err(Refusal::NotNow(t)) if t.contains("gyro")));
    v.inject_failure(injection(Unit::Sensor(Sensor::Gyro), Kind::Ok, 0))
        .unwrap();
    v.arm().unwrap();
}
