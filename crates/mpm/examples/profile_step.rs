//! A short, fixed run for instruction-count profiles (callgrind) and `perf stat`.
//!
//! `profile_step DIM STEPS [KERNEL] [THREADS] [SIMD]`: steps the walker-sized block (the same as
//! `walker_throughput`) for STEPS steps in DIM = 2 or 3 dimensions, after 20 warm-up steps, and
//! prints the particle-steps. KERNEL is `current` (default) or `frozen` (the frozen baseline step,
//! for before/after profiles from one binary); THREADS (default 1) the threads of the one
//! simulation; SIMD `detect` (default), `baseline` or `avx2` the instruction set of the hot loops.
//! For example:
//! `valgrind --tool=callgrind --toggle-collect='*try_step*' target/release/examples/profile_step 3 50`.
use magevo_mpm::*;

#[path = "support/block.rs"]
mod block;
use block::{block, simulation};

fn run<const D: usize>(
    ps: ParticleSet<D>,
    steps: usize,
    kernel: StepKernel,
    threads: usize,
    simd: Option<Simd>,
) {
    let n = ps.len();
    let mut sim = simulation(ps);
    sim.set_kernel(kernel).unwrap();
    sim.set_threads(threads).unwrap();
    if let Some(simd) = simd {
        sim.set_simd(simd).unwrap();
    }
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
    let kernel = match args.get(3).map_or("current", |s| s.as_str()) {
        "current" => StepKernel::Current,
        "frozen" => StepKernel::FrozenBaseline,
        k => panic!("KERNEL must be current or frozen, got {k}"),
    };
    let threads: usize = args.get(4).map_or(1, |s| s.parse().expect("THREADS"));
    let simd = match args.get(5).map_or("detect", |s| s.as_str()) {
        "detect" => None,
        "baseline" => Some(Simd::Baseline),
        "avx2" => Some(Simd::Avx2),
        s => panic!("SIMD must be detect, baseline or avx2, got {s}"),
    };
    match dim {
        2 => run(
            block::<2>([76, 9], [3.8e-3, 1.74e-3], [3.7e-3, 0.185e-3]),
            steps,
            kernel,
            threads,
            simd,
        ),
        3 => run(
            block::<3>(
                [15, 76, 9],
                [3.0e-3, 3.8e-3, 1.74e-3],
                [1.5e-3, 3.7e-3, 0.185e-3],
            ),
            steps,
            kernel,
            threads,
            simd,
        ),
        _ => panic!("DIM must be 2 or 3"),
    }
}
