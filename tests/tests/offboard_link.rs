//! The offboard controller flying vehicle-sim through loopback UDP only, and the failures a
//! user meets (no heartbeat, refusal, telemetry lost, Ctrl-C).

use anyhow::Result;
use mavlink::dialects::common::*;
use offboard::client::ClientError;
use offboard::controller::ControllerConfig;
use offboard::fly::{fly, FlyConfig, SetpointKind};
use offboard::reproduce::{paper_cases, simulate};
use offboard::FlyError;
use protocol::connection::Address;
use protocol::link::{Link, LinkConfig};
use protocol::mode::FlightMode;
use protocol::VehicleState;
use std::time::Duration;
use tests::*;
use tokio::time::{timeout, Instant};

fn lockstep_config(v: &TestVehicle, kind: SetpointKind) -> FlyConfig {
    let mut c = FlyConfig::new(Address::UdpOut(v.addr));
    c.setpoint = kind;
    c.lockstep = true;
    c
}

async fn lockstep_vehicle() -> Result<TestVehicle> {
    spawn_vehicle(|c| c.lockstep = true).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn short_lockstep_flight_tracks_and_lands() -> Result<()> {
    let v = lockstep_vehicle().await?;
    let mut c = lockstep_config(&v, SetpointKind::RotorSpeed);
    c.duration = Some(25.0);
    let r = fly_within(c, 120 * S).await??;
    assert!(r.landed, "landed and disarmed");
    assert!(r.figures.stable);
    assert_eq!(r.samples.len(), 2500);
    assert!(r.figures.pos_rms_m < 0.3, "{}", r.figures.pos_rms_m);
    assert!(r.figures.pos_max_m < 0.7, "{}", r.figures.pos_max_m);
    assert!(r.figures.tilt_max_deg < 25.0);
    let s = v.stop().await?;
    assert_eq!(
        s.counters.setpoints_rejected, 0,
        "every setpoint sent was valid"
    );
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn over_the_link_matches_the_in_process_reproduction_within_2_percent() -> Result<()> {
    let v = lockstep_vehicle().await?;
    let r = fly_within(lockstep_config(&v, SetpointKind::RotorSpeed), 300 * S).await??;
    v.stop().await?;
    let p = simulate(&paper_cases(&[])?[0])?.figures;
    let close = |a: f64, b: f64| ((a - b) / b).abs() < 0.02;
    println!(
        "link: rms {:.5} max {:.5} tau {:?}; in-process: rms {:.5} max {:.5} tau {:?}",
        r.figures.pos_rms_m,
        r.figures.pos_max_m,
        r.figures.tau_peak_nm,
        p.pos_rms_m,
        p.pos_max_m,
        p.tau_peak_nm
    );
    assert!(
        close(r.figures.pos_rms_m, p.pos_rms_m),
        "{} vs {}",
        r.figures.pos_rms_m,
        p.pos_rms_m
    );
    assert!(
        close(r.figures.pos_max_m, p.pos_max_m),
        "{} vs {}",
        r.figures.pos_max_m,
        p.pos_max_m
    );
    for i in 0..3 {
        assert!(
            close(r.figures.tau_peak_nm[i], p.tau_peak_nm[i]),
            "tau[{i}] {:?} vs {:?}",
            r.figures.tau_peak_nm,
            p.tau_peak_nm
        );
    }
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn attitude_setpoint_flight_completes_the_rectangle() -> Result<()> {
    let v = lockstep_vehicle().await?;
    let r = fly_within(lockstep_config(&v, SetpointKind::Attitude), 300 * S).await??;
    assert!(r.landed && r.figures.stable);
    assert_eq!(r.samples.len(), 6000);
    assert!(r.figures.pos_rms_m < 0.3, "{}", r.figures.pos_rms_m);
    // The torques reported are the vehicle's own (from its rotor speeds), not zero.
    assert!(r.figures.tau_peak_nm[0] > 1e-3);
    let s = v.stop().await?;
    assert_eq!(s.counters.setpoints_rejected, 0);
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn timescale_with_the_proposed_gains_diverges_and_hands_over_to_loiter() -> Result<()> {
    let v = lockstep_vehicle().await?;
    let mut c = lockstep_config(&v, SetpointKind::RotorSpeed);
    c.controller = ControllerConfig::algorithm_a_proposed_gains();
    // High enough that the divergence rule, not the ground, ends the flight (as in free space).
    c.altitude = 20.0;
    let r = fly_within(c, 300 * S).await??;
    let (t, why) = r.divergence.expect("diverges over the link too");
    println!("diverged at {t:.2} s: {why}");
    assert!(t > 5.0 && t < 60.0);
    assert!(!r.figures.stable);
    // The vehicle now flies on its own failsafe: LOITER.
    let mut g = Gcs::connect(v.addr).await?;
    let hb = g.heartbeat().await?;
    assert_eq!(hb.custom_mode, FlightMode::Loiter.custom_mode(), "LOITER");
    let s = v.stop().await?;
    assert_eq!(
        s.counters.setpoints_rejected, 0,
        "no non-finite or out-of-range setpoint crossed the wire"
    );
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ctrl_c_in_flight_lands_and_reports_it() -> Result<()> {
    let v = lockstep_vehicle().await?;
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    tokio::spawn(async move {
        tokio::time::sleep(Duration::from_millis(300)).await;
        let _ = tx.send(());
    });
    // A long flight, so that Ctrl-C comes in the middle of it.
    let mut c = lockstep_config(&v, SetpointKind::RotorSpeed);
    c.duration = Some(3000.0);
    let r = timeout(
        120 * S,
        fly(c, async {
            let _ = rx.await;
        }),
    )
    .await?;
    assert!(
        matches!(r, Err(FlyError::Interrupted { landed: true })),
        "{:?}",
        r.as_ref().map(|r| r.samples.len())
    );
    let mut g = Gcs::connect(v.addr).await?;
    let hb = g.heartbeat().await?;
    assert!(
        !hb.base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
        "disarmed after landing"
    );
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn no_heartbeat_is_a_clear_error_not_a_hang() -> Result<()> {
    // A socket that never answers.
    let silent = std::net::UdpSocket::bind("127.0.0.1:0")?;
    let mut c = FlyConfig::new(Address::UdpOut(silent.local_addr()?));
    c.heartbeat_timeout = Duration::from_millis(700);
    let t0 = Instant::now();
    let e = fly_within(c, 5 * S).await?.unwrap_err();
    assert!(t0.elapsed() < Duration::from_secs(3));
    assert!(
        matches!(e, FlyError::Client(ClientError::NoHeartbeat { .. })),
        "{e}"
    );
    assert!(e.to_string().contains("no HEARTBEAT"), "{e}");
    Ok(())
}

/// A scripted autopilot: heartbeats, answers commands as `answer` says, streams ODOMETRY
/// for `odometry_for` of wall time. Returns the commands it received.
async fn fake_autopilot(
    answer: fn(MavCmd) -> (MavResult, Option<&'static str>),
    odometry_for: Duration,
    nan_after: Option<Duration>,
) -> Result<(
    std::net::SocketAddr,
    tokio::task::JoinHandle<Vec<COMMAND_LONG_DATA>>,
)> {
    let mut link = Link::bind(LinkConfig::loopback(1, 1)).await?;
    let addr = link.local_addr();
    let handle = tokio::spawn(async move {
        let start = Instant::now();
        let mut got = Vec::new();
        let mut tick = tokio::time::interval(Duration::from_millis(10));
        let mut last_hb = Instant::now() - Duration::from_secs(2);
        while start.elapsed() < Duration::from_secs(8) {
            tokio::select! {
                frames = link.recv() => {
                    for r in frames {
                        if let MavMessage::COMMAND_LONG(c) = r.message {
                            let (result, text) = answer(c.command);
                            if let Some(t) = text {
                                link.send(&MavMessage::STATUSTEXT(STATUSTEXT_DATA { severity: MavSeverity::MAV_SEVERITY_WARNING, text: t.into(), id: 0, chunk_seq: 0 }));
                            }
                            link.send(&MavMessage::COMMAND_ACK(COMMAND_ACK_DATA { command: c.command, result, progress: 0, result_param2: 0, target_system: 255, target_component: 191 }));
                            got.push(c);
                        }
                    }
                }
                _ = tick.tick() => {
                    if last_hb.elapsed() > Duration::from_millis(500) {
                        last_hb = Instant::now();
                        link.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                            custom_mode: FlightMode::Offboard.custom_mode(),
                            mavtype: MavType::MAV_TYPE_QUADROTOR,
                            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
                            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
                            system_status: MavState::MAV_STATE_ACTIVE,
                            mavlink_version: 3,
                        }));
                    }
                    if start.elapsed() < odometry_for {
                        let nan = nan_after.is_some_and(|d| start.elapsed() > d);
                        let mut odometry = protocol::state::to_odometry(&VehicleState {
                            time: start.elapsed().as_secs_f64(),
                            ..VehicleState::default()
                        });
                        if nan {
                            odometry.z = f32::NAN;
                        }
                        link.send(&MavMessage::ODOMETRY(odometry));
                    }
                }
            }
        }
        got
    });
    Ok((addr, handle))
}

fn real_time_config(addr: std::net::SocketAddr) -> FlyConfig {
    let mut c = FlyConfig::new(Address::UdpOut(addr));
    c.airframe = Some(protocol::Airframe::table1());
    c
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn arming_refused_reports_the_vehicles_reason() -> Result<()> {
    let (addr, fake) = fake_autopilot(
        |cmd| match cmd {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => (
                MavResult::MAV_RESULT_DENIED,
                Some("Arming denied: battery too low"),
            ),
            _ => (MavResult::MAV_RESULT_ACCEPTED, None),
        },
        Duration::from_secs(8),
        None,
    )
    .await?;
    let e = fly_within(real_time_config(addr), 10 * S)
        .await?
        .unwrap_err();
    assert!(
        matches!(e, FlyError::Client(ClientError::Refused { .. })),
        "{e}"
    );
    let text = e.to_string();
    assert!(
        text.contains("arming") && text.contains("battery too low") && text.contains("DENIED"),
        "{text}"
    );
    fake.abort();
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn telemetry_lost_in_flight_stops_and_asks_for_loiter() -> Result<()> {
    let (addr, fake) = fake_autopilot(
        |_| (MavResult::MAV_RESULT_ACCEPTED, None),
        Duration::from_secs(3),
        None,
    )
    .await?;
    let e = fly_within(real_time_config(addr), 10 * S)
        .await?
        .unwrap_err();
    assert!(matches!(e, FlyError::TelemetryLost { .. }), "{e}");
    let got = fake.await?;
    let last = got.last().expect("commands");
    assert_eq!(last.command, MavCmd::MAV_CMD_DO_SET_MODE);
    let (main, sub) = FlightMode::Loiter.px4();
    assert_eq!(
        (last.param2, last.param3),
        (main as f32, sub as f32),
        "asked for AUTO.LOITER"
    );
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn non_finite_telemetry_in_flight_is_never_acted_on() -> Result<()> {
    let (addr, fake) = fake_autopilot(
        |_| (MavResult::MAV_RESULT_ACCEPTED, None),
        Duration::from_secs(8),
        Some(Duration::from_secs(2)),
    )
    .await?;
    let e = fly_within(real_time_config(addr), 10 * S)
        .await?
        .unwrap_err();
    assert!(
        matches!(e, FlyError::TelemetryLost { .. }),
        "NaN telemetry is unusable, then lost: {e}"
    );
    let got = fake.await?;
    let (main, sub) = FlightMode::Loiter.px4();
    assert_eq!(
        got.last().map(|c| (c.param2, c.param3)),
        Some((main as f32, sub as f32))
    );
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_scenario_flies_over_the_link_with_its_disturbances_set_on_the_vehicle() -> Result<()> {
    use offboard::scenario::{Override, Source};
    let file =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/windy-rectangle.toml");
    let scenario = Source::read(&file)?.scenario(&[
        Override::new("duration", 20.0),
        Override::new("disturbance.control_delay", 1),
    ])?;
    let v = lockstep_vehicle().await?;
    let mut c = lockstep_config(&v, SetpointKind::RotorSpeed);
    c.apply_scenario(&scenario, true);
    assert_eq!(c.vehicle_params.len(), 13);
    let r = fly_within(c, 120 * S).await??;
    assert!(r.landed && r.figures.stable);
    assert_eq!(r.samples.len(), 2000);
    // The PD law has no integral: 4 m/s of wind on 0.1 N s/m drag and a model 10 % light leave
    // c w / (m_model K2) = 0.95 m downwind (east) and g (1 / 0.9 - 1) / K2 = 1.09 m of sag.
    let late = &r.samples[1000..];
    let mean = |f: &dyn Fn(&offboard::report::Sample) -> f64| {
        late.iter().map(f).sum::<f64>() / late.len() as f64
    };
    let east = mean(&|s| s.position.x - s.position_command.x);
    let sag = mean(&|s| s.position_command.z - s.position.z);
    assert!((0.6..1.3).contains(&east), "downwind {east} m");
    assert!((0.9..1.3).contains(&sag), "sag {sag} m");
    let mut g = Gcs::connect(v.addr).await?;
    g.send(&MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        param_index: -1,
        target_system: 1,
        target_component: 1,
        param_id: "SIM_WIND_E".into(),
    }));
    let wind = g
        .wait_for(2 * S, |m| match m {
            MavMessage::PARAM_VALUE(p) => Some(p.param_value),
            _ => None,
        })
        .await?;
    assert_eq!(wind, 4.0, "the scenario's wind was set on the vehicle");
    v.stop().await?;
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_scenarios_failure_is_injected_at_its_time_and_the_vehicle_acts_on_it() -> Result<()> {
    use offboard::scenario::{Override, Source};
    // The battery forced empty 5 s into the rectangle: COM_LOW_BAT_ACT 3 (SITL's) lands the
    // vehicle, which leaves OFFBOARD, and the flight ends saying so.
    let text = "duration = 20.0\n[[failure]]\nat = 5.0\nunit = \"battery\"\ntype = \"off\"\n";
    let dir = std::env::temp_dir().join(format!("scenario-failure-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let file = dir.join("battery.toml");
    std::fs::write(&file, text)?;
    let scenario = Source::read(&file)?.scenario(&[Override::new("duration", 20.0)])?;
    assert_eq!(scenario.failures.len(), 1);
    let v = lockstep_vehicle().await?;
    let mut c = lockstep_config(&v, SetpointKind::RotorSpeed);
    c.apply_scenario(&scenario, true);
    let e = fly_within(c, 120 * S).await?.unwrap_err();
    assert!(e.to_string().contains("left OFFBOARD"), "{e}");
    let _ = std::fs::remove_dir_all(dir);
    Ok(())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_iris_flies_from_its_file_and_without_it_the_offboard_says_why() -> Result<()> {
    // PX4's Iris places its rotors one by one (the rear arms are shorter): its parameters
    // cannot carry the positions, so the offboard asks for the file, and flies with it.
    let iris = protocol::Airframe::named("px4-none-iris").unwrap();
    let v = spawn_vehicle(|c| {
        c.lockstep = true;
        c.settings.airframe = iris.clone();
    })
    .await?;
    let mut c = lockstep_config(&v, SetpointKind::RotorSpeed);
    c.duration = Some(2.0);
    match fly_within(c, 60 * S).await? {
        Err(FlyError::Client(e @ ClientError::PlacedRotors)) => {
            assert_eq!(e.exit_code(), 3);
            assert!(e.to_string().contains("--airframe"), "{e}");
        }
        other => panic!("flew without the rotors' positions: {other:?}"),
    }
    let mut c = lockstep_config(&v, SetpointKind::RotorSpeed);
    c.airframe = Some(iris);
    c.duration = Some(25.0);
    let r = fly_within(c, 120 * S).await??;
    v.stop().await?;
    println!(
        "iris: rms {:.4} m, max {:.4} m, tilt {:.1} deg",
        r.figures.pos_rms_m, r.figures.pos_max_m, r.figures.tilt_max_deg
    );
    assert!(r.landed && r.figures.stable);
    // The paper's gains, tuned for Table 1's 0.468 kg, on a 1.535 kg Iris: 0.38 m here.
    assert!(r.figures.pos_rms_m < 0.5, "{}", r.figures.pos_rms_m);
    Ok(())
}

/// Arming requests the fake autopilot of the next test has answered.
static ARM_ASKED: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn arming_temporarily_rejected_is_asked_again_until_the_vehicle_is_ready() -> Result<()> {
    // PX4 a few seconds after start: "Preflight Fail: heading estimate not stable" and
    // TEMPORARILY_REJECTED, until its estimator converges.
    use std::sync::atomic::Ordering;
    let (addr, fake) = fake_autopilot(
        |cmd| match cmd {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM
                if ARM_ASKED.fetch_add(1, Ordering::SeqCst) < 2 =>
            {
                (
                    MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
                    Some("Preflight Fail: heading estimate not stable"),
                )
            }
            _ => (MavResult::MAV_RESULT_ACCEPTED, None),
        },
        Duration::from_secs(5),
        None,
    )
    .await?;
    let e = fly_within(real_time_config(addr), 15 * S)
        .await?
        .unwrap_err();
    // Armed on the third request, it flew until the fake's telemetry ended.
    assert!(matches!(e, FlyError::TelemetryLost { .. }), "{e}");
    let got = fake.await?;
    let arms: Vec<_> = got
        .iter()
        .filter(|c| c.command == MavCmd::MAV_CMD_COMPONENT_ARM_DISARM && c.param1 == 1.0)
        .collect();
    assert!(arms.len() >= 3, "{} arming requests", arms.len());
    assert!(got.iter().any(|c| c.command == MavCmd::MAV_CMD_DO_SET_MODE));
    Ok(())
}
