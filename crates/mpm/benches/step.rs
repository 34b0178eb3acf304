//! One step of the walker-sized block (the `walker_throughput` example's bodies) in 2D and 3D.
//!
//! `cargo bench -p magevo-mpm --bench step`; the throughput is reported in particle-steps per second
//! (criterion's "elements"). The block falls under gravity in a uniform field while the benchmark
//! steps it, so every iteration is a real step of a live simulation.
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use magevo_mpm::*;

#[path = "../examples/support/block.rs"]
mod block;
use block::{block, simulation};
use std::time::Duration;

fn bench_step<const D: usize>(c: &mut Criterion, name: &str, ps: ParticleSet<D>) {
    let n = ps.len() as u64;
    let mut sim = simulation(ps);
    let mut field = Vector::<D>::zeros();
    field[0] = -0.005;
    for _ in 0..20 {
        sim.step(&field).unwrap();
    }
    let mut group = c.benchmark_group("step");
    group.throughput(Throughput::Elements(n));
    group.bench_function(name, |b| b.iter(|| sim.step(&field).unwrap()));
    group.finish();
}

fn step(c: &mut Criterion) {
    bench_step::<3>(
        c,
        "3d_walker_block_10260",
        block(
            [15, 76, 9],
            [3.0e-3, 3.8e-3, 1.74e-3],
            [1.5e-3, 3.7e-3, 0.185e-3],
        ),
    );
    bench_step::<2>(
        c,
        "2d_walker_block_684",
        block([76, 9], [3.8e-3, 1.74e-3], [3.7e-3, 0.185e-3]),
    );
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    targets = step
}
criterion_main!(benches);
