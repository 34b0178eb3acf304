//! Determinism (issue 2): the same simulation run on several threads at once gives particle state
//! bit-identical to a serial run (one simulation is single-threaded; nothing global is shared).

mod common;
use common::*;
use magevo_mpm::*;

fn run(seed: u64, steps: usize) -> ParticleSet<2> {
    let (params, mats, ps) = small_strip_2d(seed);
    let mut sim = Simulation::new(params, mats, ps).unwrap();
    for _ in 0..steps {
        let t = sim.time();
        sim.step(&walker_field_2d(t + 0.05)).unwrap();
    }
    sim.particles().clone()
}

#[test]
fn concurrent_runs_match_serial_run() {
    let steps = 2000;
    let serial: Vec<ParticleSet<2>> = (0..2).map(|s| run(s, steps)).collect();
    // Four threads: two copies of each of two different simulations, all at once.
    let concurrent: Vec<ParticleSet<2>> = std::thread::scope(|sc| {
        let handles: Vec<_> = (0..4u64)
            .map(|k| sc.spawn(move || run(k % 2, steps)))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (k, ps) in concurrent.iter().enumerate() {
        assert!(
            bit_identical(ps, &serial[k % 2]),
            "thread {k} differs from the serial run of seed {}",
            k % 2
        );
    }
    assert!(
        !bit_identical(&serial[0], &serial[1]),
        "the two seeds should differ"
    );
    println!(
        "determinism: 4 concurrent runs of {steps} steps match the serial runs (hashes {:016x}, {:016x})",
        fnv1a_positions(&serial[0]),
        fnv1a_positions(&serial[1])
    );
}
