//! A run stopped after generation k, serialised to JSON, restored and continued gives the same
//! candidates, to the bit, as a run never stopped: CMA-ES, GA and Restarting.

use magevo_evolve::test_functions::{rastrigin, sphere};
use magevo_evolve::*;

fn bits(a: &Ask) -> Vec<Vec<u64>> {
    a.candidates
        .iter()
        .map(|x| x.iter().map(|v| v.to_bits()).collect())
        .collect()
}

fn step(s: &mut Solver, f: fn(&[f64]) -> f64) -> (Ask, GenerationReport) {
    let a = s.ask().unwrap();
    let fit: Vec<f64> = a.candidates.iter().map(|x| f(x)).collect();
    let r = s.tell(a.generation, &fit).unwrap();
    (a, r)
}

/// Run `total` generations; checkpoint after `k` (also once mid-generation, after ask) and
/// compare the continued copies with the never-stopped run.
fn check(mut s: Solver, f: fn(&[f64]) -> f64, k: usize, total: usize) {
    for _ in 0..k {
        step(&mut s, f);
    }
    let json = s.to_json();
    let mut restored = Solver::from_json(&json).unwrap();
    assert_eq!(restored.to_json(), json, "JSON round trip is not exact");
    // mid-generation checkpoint: ask, then serialise, then re-ask on the restored copy
    let a0 = s.ask().unwrap();
    let mut mid = Solver::from_json(&s.to_json()).unwrap();
    assert_eq!(bits(&mid.ask().unwrap()), bits(&a0));
    let mut restarts = 0;
    for _ in k..total {
        let (a1, r1) = step(&mut s, f);
        let (a2, r2) = step(&mut restored, f);
        let (a3, _) = step(&mut mid, f);
        assert_eq!(a1.generation, a2.generation);
        assert_eq!(bits(&a1), bits(&a2));
        assert_eq!(bits(&a1), bits(&a3));
        assert_eq!(r1.best_so_far.to_bits(), r2.best_so_far.to_bits());
        restarts += r1.restarted as usize;
    }
    assert_eq!(s.evaluations(), restored.evaluations());
    eprintln!("restarts after checkpoint: {restarts}");
}

#[test]
fn cmaes_checkpoint_is_bit_exact() {
    let s = Solver::new(
        &SolverConfig::Cmaes(CmaEsOptions::default()),
        &RestartConfig::None,
        6,
        Some(Bounds::uniform(6, -1.0, 1.0).unwrap()),
        X0::UniformInBounds,
        7,
    )
    .unwrap();
    check(s, sphere, 13, 40);
}

#[test]
fn ga_checkpoint_is_bit_exact() {
    let s = Solver::new(
        &SolverConfig::Ga(GaOptions::default()),
        &RestartConfig::None,
        18,
        Some(Bounds::uniform(18, -1.0, 1.0).unwrap()),
        X0::UniformInBounds,
        11,
    )
    .unwrap();
    check(s, sphere, 9, 30);
}

#[test]
fn restarting_checkpoint_is_bit_exact() {
    // IPOP with a short per-run budget so that restarts happen before and after the checkpoint
    let o = CmaEsOptions {
        max_generations: Some(8),
        ..Default::default()
    };
    let s = Solver::new(
        &SolverConfig::Cmaes(o),
        &RestartConfig::Ipop {
            max_restarts: 5,
            popsize_factor: 2.0,
            max_total_evaluations: None,
        },
        4,
        None,
        X0::Point(vec![2.0; 4]),
        3,
    )
    .unwrap();
    check(s, rastrigin, 12, 40);
    // the thesis's target rule with the GA, a target never reached
    let s = Solver::new(
        &SolverConfig::Ga(GaOptions::default()),
        &RestartConfig::Target {
            target: -1.0,
            by_generation: 5,
            max_restarts: 4,
            judge: TargetJudge::BestSoFar,
        },
        5,
        Some(Bounds::uniform(5, -1.0, 1.0).unwrap()),
        X0::UniformInBounds,
        5,
    )
    .unwrap();
    check(s, sphere, 7, 30);
    // BIPOP
    let o = CmaEsOptions {
        max_generations: Some(6),
        ..Default::default()
    };
    let s = Solver::new(
        &SolverConfig::Cmaes(o),
        &RestartConfig::Bipop {
            max_restarts: 6,
            max_total_evaluations: None,
        },
        3,
        Some(Bounds::uniform(3, -5.0, 5.0).unwrap()),
        X0::UniformInBounds,
        9,
    )
    .unwrap();
    check(s, rastrigin, 10, 40);
}
