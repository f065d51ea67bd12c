//! Plant benchmarks: one RK4 step of eqs. (1)-(7) (the rate is 1 / its time).

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use nalgebra::{Vector3, Vector4};
use plant::Plant;
use protocol::Airframe;

fn rk4_step(c: &mut Criterion) {
    let a = Airframe::table1();
    let w = Vector4::new(630.0, 610.0, 625.0, 615.0);
    let mut plant = Plant::new(a);
    plant.state.body_rates = Vector3::new(0.1, -0.2, 0.05);
    c.bench_function("plant/rk4_step_1ms", |b| {
        b.iter(|| {
            plant.step(black_box(&w), black_box(1e-3));
        })
    });
}

fn vehicle_step(c: &mut Criterion) {
    // One physics step with the onboard loops: hovering in LOITER after a takeoff.
    let mut v = vehicle_sim::vehicle::Vehicle::new(vehicle_sim::params::Settings::default());
    v.arm().unwrap();
    v.takeoff(Some(2.0)).unwrap();
    for _ in 0..5000 {
        v.step(1e-3);
    }
    c.bench_function("vehicle/step_1ms_loiter", |b| {
        b.iter(|| v.step(black_box(1e-3)))
    });
}

criterion_group!(benches, rk4_step, vehicle_step);
criterion_main!(benches);
