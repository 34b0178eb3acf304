//! A short, fixed run for instruction-count profiles (callgrind) and `perf stat`.
//!
//! `profile_step DIM STEPS`: steps the walker-sized block (the same as `walker_throughput`) for
//! STEPS steps in DIM = 2 or 3 dimensions, after 20 warm-up steps, and prints the particle-steps.
//! For example:
//! `valgrind --tool=callgrind --toggle-collect='*try_step*' target/release/examples/profile_step 3 50`.
use magevo_mpm::*;

#[path = "support/block.rs"]
mod block;
use block::block;

fn run<const D: usize>(ps: ParticleSet<D>, steps: usize) {
    let mut gravity = vec![0.0; D];
    gravity[D - 1] = -9.81;
    let params = SimParams {
        dx: 1e-4,
        domain_nodes: vec![250; D],
        dt: 7e-7,
        gravity,
        damping: 180.0,
        boundary: Boundary::default(),
        fixed_regions: vec![],
        max_cfl: 0.5,
    };
    let mat = Material::NeoHookean(NeoHookean::new(28166.0, 20.0 * 28166.0));
    let n = ps.len();
    let mut sim = Simulation::new(params, vec![mat], ps).unwrap();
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
