//! A short, fixed run for instruction-count profiles (callgrind) and `perf stat`.
//!
//! `profile_step DIM STEPS`: steps the walker-sized block (the same as `walker_throughput`) for
//! STEPS steps in DIM = 2 or 3 dimensions, after 20 warm-up steps, and prints the particle-steps.
//! For example:
//! `valgrind --tool=callgrind --toggle-collect='*try_step*' target/release/examples/profile_step 3 50`.
use magevo_mpm::*;

#[path = "support/block.rs"]
mod block;
use block::{block, simulation};

fn run<const D: usize>(ps: ParticleSet<D>, steps: usize) {
    let n = ps.len();
    let mut sim = simulation(ps);
    let mut b = Vector::<D>::zeros();
    b[0] = -0.005;
    for _ in 0..20 {
        sim.step(&b).unwrap();
    }
    for _ in 0..steps {
        sim.step(&b).unwrap();
    }
    println!(
        "{D}D: {n} particles x {steps} steps = {} particle-steps",
        n * steps
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dim: usize = args.get(1).map_or(3, |s| s.parse().expect("DIM"));
    let steps: usize = args.get(2).map_or(100, |s| s.parse().expect("STEPS"));
    match dim {
        2 => run(
            block::<2>([76, 9], [3.8e-3, 1.74e-3], [3.7e-3, 0.185e-3]),
            steps,
        ),
        3 => run(
            block::<3>(
                [15, 76, 9],
                [3.0e-3, 3.8e-3, 1.74e-3],
                [1.5e-3, 3.7e-3, 0.185e-3],
            ),
            steps,
        ),
        _ => panic!("DIM must be 2 or 3"),
    }
}
