//! Controller benchmarks: one update of the whole law (9)-(22) with the mixer inverse, and the
//! whole 60 s `proposed` case of Section 5 (6,000 updates, 60,000 RK4 steps).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use nalgebra::{UnitQuaternion, Vector3};
use offboard::controller::{Controller, ControllerConfig};
use offboard::reproduce::{paper_cases, simulate};
use offboard::trajectory::{Rectangle, Trajectory};
use protocol::{Airframe, VehicleState};

fn controller_update(c: &mut Criterion) {
    let a = Airframe::table1();
    let mut ctrl = Controller::new(ControllerConfig::proposed(), &a).unwrap();
    let state = VehicleState {
        position: Vector3::new(10.2, 0.3, -0.1),
        velocity: Vector3::new(0.9, 0.1, 0.0),
        attitude: UnitQuaternion::from_euler_angles(0.02, 0.05, 0.01),
        body_rates: Vector3::new(0.1, -0.05, 0.01),
        ..Default::default()
    };
    let r = Rectangle { altitude: 0.0 }.sample(10.0);
    c.bench_function("controller/update", |b| {
        b.iter(|| ctrl.update(black_box(&state), black_box(&r)).unwrap())
    });
}

fn proposed_case(c: &mut Criterion) {
    let case = paper_cases(&[]).unwrap().remove(0);
    let mut g = c.benchmark_group("reproduce");
    g.sample_size(20);
    g.bench_function("proposed_60s", |b| {
        b.iter(|| simulate(black_box(&case)).unwrap())
    });
    g.finish();
}

fn lockstep_flight_over_udp(c: &mut Criterion) {
    // The whole flight of `demo` (climb, 60 s rectangle, land) against vehicle-sim over loopback
    // UDP in lockstep, rotor-speed setpoints; a fresh vehicle each time.
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let mut g = c.benchmark_group("fly");
    g.sample_size(10);
    g.bench_function("lockstep_udp_rectangle_60s", |b| {
        b.iter(|| {
            rt.block_on(async {
                let mut cfg = offboard::fly::FlyConfig::new(protocol::connection::Address::UdpOut(
                    "127.0.0.1:9".parse().unwrap(),
                ));
                cfg.lockstep = true;
                let r = offboard::demo::fly_against_sim(cfg, std::future::pending::<()>())
                    .await
                    .unwrap();
                assert!(r.landed);
                r.figures.pos_rms_m
            })
        })
    });
    g.finish();
}

/// One offboard flying a swarm: `vehicle_sim::swarm` hosts 10 lockstep vehicles in this
/// process and `fly_many` flies the whole flight (climb, 60 s rectangle, land) on all ten at
/// once, each its own task and link; every flight must land with the single flight's figures.
fn lockstep_swarm(c: &mut Criterion) {
    use offboard::fly::{fly_many, FlyConfig};
    use protocol::connection::Address;
    use vehicle_sim::swarm::{Plan, Swarm};
    const N: u16 = 10;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let mut g = c.benchmark_group("swarm");
    g.sample_size(10);
    g.throughput(criterion::Throughput::Elements(N as u64));
    g.bench_function("offboard_10_lockstep_flights", |b| {
        b.iter(|| {
            rt.block_on(async {
                let mut first = vehicle_sim::Config::for_instance(0);
                first.bind = "127.0.0.1:0".parse().unwrap();
                first.lockstep = true;
                let plan = Plan {
                    first,
                    count: N,
                    remote_base: None,
                    shared_remotes: Vec::new(),
                    spacing: 2.0,
                };
                let swarm = Swarm::bind(plan.configs().unwrap()).await.unwrap();
                let configs: Vec<_> = swarm
                    .local_addrs()
                    .into_iter()
                    .map(|a| {
                        let mut c = FlyConfig::new(Address::UdpOut(a));
                        c.lockstep = true;
                        c
                    })
                    .collect();
                let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
                let vehicles = tokio::spawn(swarm.run(async move {
                    let _ = stopped.await;
                }));
                let results = fly_many(configs, std::future::pending::<()>()).await;
                let _ = stop.send(());
                vehicles.await.unwrap().unwrap();
                for r in &results {
                    let r = r.as_ref().unwrap();
                    assert!(r.landed);
                    assert_eq!(
                        r.figures.pos_rms_m,
                        results[0].as_ref().unwrap().figures.pos_rms_m
                    );
                }
            })
        })
    });
    g.finish();
}

/// Sweep throughput: the paper's scenario over `controller.f` (8 cases x 60 s, 6,000 control
/// periods and 60,000 RK4 steps each) on one thread and on one per core. Criterion reports the
/// time of the whole sweep and its throughput in simulated vehicle-seconds per wall second
/// ("elem/s": 8 cases x 60 s = 480 vehicle-seconds a sweep).
fn sweep_throughput(c: &mut Criterion) {
    use offboard::scenario::Source;
    use offboard::sweep::Sweep;
    let sweep = Sweep {
        source: Source::paper(),
        fixed: Vec::new(),
        axes: vec!["controller.f=2,3,5,8,10,15,20,30".parse().unwrap()],
    };
    let all = sweep.indices(None);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut g = c.benchmark_group("sweep");
    g.sample_size(10);
    let vehicle_seconds = all.len() as u64 * 60;
    g.throughput(criterion::Throughput::Elements(vehicle_seconds));
    for (name, threads) in [("8_cases_1_thread", 1), ("8_cases_all_cores", cores)] {
        g.bench_function(name, |b| {
            b.iter(|| sweep.run(black_box(&all), threads, &|| {}).unwrap())
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    controller_update,
    proposed_case,
    lockstep_flight_over_udp,
    lockstep_swarm,
    sweep_throughput
);
criterion_main!(benches);
