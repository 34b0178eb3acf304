//! Quick throughput probe: a walker-sized block stepping on the floor under a field.
//!
//! Prints the best and the median of several timed trials (the best is the least disturbed by
//! other work on a shared machine). `walker_throughput [TRIALS] [THREADS]`: TRIALS default 7;
//! with THREADS > 1, that many simulations also run at once, one per thread (the way the optimizer
//! uses the cores), and the aggregate rate is printed next to one thread's.
use magevo_mpm::*;

#[path = "support/block.rs"]
mod block;
use block::{block, simulation};
use std::time::Instant;

/// (best, median) particle-steps per second over `trials` runs of `steps` steps each.
fn run<const D: usize>(ps: ParticleSet<D>, steps: usize, trials: usize) -> (f64, f64) {
    let n = ps.len();
    let mut sim = simulation(ps);
    let mut b = Vector::<D>::zeros();
    b[0] = -0.005;
    for _ in 0..steps / 10 {
        sim.step(&b).unwrap();
    }
    let mut rates: Vec<f64> = (0..trials)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..steps {
                sim.step(&b).unwrap();
            }
            n as f64 * steps as f64 / t.elapsed().as_secs_f64()
        })
        .collect();
    rates.sort_by(|a, b| b.total_cmp(a));
    (rates[0], rates[rates.len() / 2])
}

/// Aggregate particle-steps per second of `threads` simulations of `ps` stepping at once
/// (best of `trials`), each with its own state; one simulation stays on one thread.
fn run_parallel<const D: usize>(
    ps: &ParticleSet<D>,
    steps: usize,
    trials: usize,
    threads: usize,
) -> f64 {
    let rates: Vec<(f64, f64)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| s.spawn(|| run(ps.clone(), steps, trials)))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    // Medians, summed: the threads ran side by side for most of their trials.
    rates.iter().map(|r| r.1).sum()
}

fn main() {
    let trials: usize = std::env::args()
        .nth(1)
        .map_or(7, |s| s.parse().expect("TRIALS"));
    let threads: usize = std::env::args()
        .nth(2)
        .map_or(1, |s| s.parse().expect("THREADS"));
    let p3 = block::<3>(
        [15, 76, 9],
        [3.0e-3, 3.8e-3, 1.74e-3],
        [1.5e-3, 3.7e-3, 0.185e-3],
    );
    let n3 = p3.len();
    let (best, median) = run(p3.clone(), 300, trials);
    println!(
        "3D particles {n3}: {:.2} M particle-steps/s (best of {trials}; median {:.2})",
        best / 1e6,
        median / 1e6
    );
    let p2 = block::<2>([76, 9], [3.8e-3, 1.74e-3], [3.7e-3, 0.185e-3]);
    let n2 = p2.len();
    let (best, median) = run(p2.clone(), 4000, trials);
    println!(
        "2D particles {n2}: {:.2} M particle-steps/s (best of {trials}; median {:.2})",
        best / 1e6,
        median / 1e6
    );
    if threads > 1 {
        let a3 = run_parallel(&p3, 300, trials, threads);
        let a2 = run_parallel(&p2, 4000, trials, threads);
        println!(
            "{threads} simulations at once (median, summed): 3D {:.2} M particle-steps/s, \
             2D {:.2} M particle-steps/s",
            a3 / 1e6,
            a2 / 1e6
        );
    }
}
