//! Stochastic comparison with pycma 4.x (numbers from `python3 tools/pycma/measure.py`):
//! n = 10, x0 = (3, ..., 3), σ0 = 1, stop at f < 1e-8; medians over seeds within 15% of
//! pycma's, with an allowed failure count. Plus one fixed-seed golden test.

use magevo_evolve::test_functions::by_name;
use magevo_evolve::{CmaEs, CmaEsOptions, Optimizer, X0};

/// (evaluations, reached f < 1e-8)
fn run(name: &str, seed: u64) -> (u64, bool) {
    let f = by_name(name).unwrap();
    let opts = CmaEsOptions {
        ftarget: Some(1e-8),
        ..Default::default()
    };
    let mut es = CmaEs::new(&opts, 10, None, X0::Point(vec![3.0; 10]), seed).unwrap();
    while es.termination().is_none() {
        let a = es.ask().unwrap();
        let fit: Vec<f64> = a.candidates.iter().map(|x| f(x)).collect();
        es.tell(a.generation, &fit).unwrap();
    }
    (es.evaluations(), es.best().unwrap().1 < 1e-8)
}

fn median(mut v: Vec<u64>) -> f64 {
    v.sort();
    let k = v.len();
    if k % 2 == 1 {
        v[k / 2] as f64
    } else {
        (v[k / 2 - 1] + v[k / 2]) as f64 / 2.0
    }
}

fn check(name: &str, pycma_median: f64, seeds: u64, allowed_failures: usize) {
    let mut evals = Vec::new();
    let mut failures = 0;
    for seed in 1..=seeds {
        let (e, ok) = run(name, seed);
        if ok {
            evals.push(e);
        } else {
            failures += 1;
        }
    }
    let m = median(evals.clone());
    eprintln!("{name}: median {m} (pycma {pycma_median}), failures {failures}, evals {evals:?}");
    assert!(failures <= allowed_failures, "{name}: {failures} failures");
    let rel = (m - pycma_median).abs() / pycma_median;
    assert!(
        rel <= 0.15,
        "{name}: median {m} vs pycma {pycma_median} ({:.1}%)",
        rel * 100.0
    );
}

#[test]
fn sphere_matches_pycma() {
    check("sphere", 1500.0, 11, 0);
}

#[test]
fn ellipsoid_matches_pycma() {
    check("elli", 4140.0, 11, 0);
}

#[test]
fn rosenbrock_matches_pycma() {
    // pycma itself fails 1 of 21 seeds (local optimum near (-1, 1, ..., 1))
    check("rosen", 5425.0, 11, 2);
}

/// Fixed-seed golden test: seed 1 on the 10-D sphere needs exactly this many evaluations.
#[test]
fn golden_sphere_seed_1() {
    assert_eq!(run("sphere", 1), (1450, true));
}

/// The table of docs/optimizers.md (21 seeds):
/// `cargo test -p magevo-evolve --release --test pycma_comparison -- --ignored --nocapture`
#[test]
#[ignore]
fn table_21_seeds() {
    for name in ["sphere", "elli", "rosen"] {
        let mut evals = vec![];
        let mut fails = 0;
        for seed in 1..=21 {
            let (e, ok) = run(name, seed);
            if ok {
                evals.push(e)
            } else {
                fails += 1
            }
        }
        println!(
            "TABLE {name}: median {} failures {fails} evals {evals:?}",
            median(evals.clone())
        );
    }
}
