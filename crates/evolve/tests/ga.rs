//! DEAP semantics of the GA and its (baseline) performance.

use magevo_evolve::test_functions::{by_name, sphere};
use magevo_evolve::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn ga(o: GaOptions, dim: usize, lo: f64, hi: f64, seed: u64) -> Ga {
    Ga::new(
        &o,
        dim,
        Some(Bounds::uniform(dim, lo, hi).unwrap()),
        X0::UniformInBounds,
        seed,
    )
    .unwrap()
}

fn gen(g: &mut Ga, f: fn(&[f64]) -> f64) -> GenerationReport {
    let a = g.ask().unwrap();
    let fit: Vec<f64> = a.candidates.iter().map(|x| f(x)).collect();
    g.tell(a.generation, &fit).unwrap()
}

#[test]
fn tournament_draws_aspirants_with_replacement() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let fit = [0.0, 1.0, 2.0];
    let trials = 27_000;
    let mut wins = [0usize; 3];
    for _ in 0..trials {
        wins[Ga::tournament(&mut rng, &fit, 3)] += 1;
    }
    // with replacement: P(worst wins) = (1/3)^3 = 1/27, P(best) = 1 - (2/3)^3 = 19/27
    assert!((wins[2] as f64 - 1000.0).abs() < 150.0, "{wins:?}");
    assert!((wins[0] as f64 - 19000.0).abs() < 400.0, "{wins:?}");
    // k larger than the population is fine (aspirants are drawn with replacement)
    let i = Ga::tournament(&mut rng, &[3.0, 1.0], 7);
    assert!(i < 2);
}

#[test]
fn cx_blend_formula_per_gene() {
    let alpha = 0.5;
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut copy = rng.clone();
    let x1 = vec![0.0, 1.0, -2.0, 0.5];
    let x2 = vec![1.0, 1.0, 4.0, -0.5];
    let (mut a, mut b) = (x1.clone(), x2.clone());
    Ga::blend(&mut rng, &mut a, &mut b, alpha);
    for i in 0..4 {
        let u: f64 = copy.gen();
        let g = (1.0 + 2.0 * alpha) * u - alpha;
        assert_eq!(a[i], (1.0 - g) * x1[i] + g * x2[i]);
        assert_eq!(b[i], g * x1[i] + (1.0 - g) * x2[i]);
    }
}

#[test]
fn genes_are_clipped_and_only_changed_individuals_reevaluated() {
    // huge steps: everything must still be clipped into the box
    let o = GaOptions {
        mutation: Mutation::Step {
            per_gene_probability: 1.0,
            step: 10.0,
        },
        ..Default::default()
    };
    let mut g = ga(o, 6, -1.0, 1.0, 2);
    let b = Bounds::uniform(6, -1.0, 1.0).unwrap();
    for _ in 0..10 {
        gen(&mut g, sphere);
        assert!(g.population().iter().all(|x| b.contains(x)));
    }
    // no crossover and no mutation: nothing changes, nothing is re-evaluated
    let o = GaOptions {
        crossover_probability: 0.0,
        mutation: Mutation::Step {
            per_gene_probability: 0.0,
            step: 0.1,
        },
        ..Default::default()
    };
    let mut g = ga(o, 4, -1.0, 1.0, 3);
    assert_eq!(g.ask().unwrap().candidates.len(), 12);
    gen(&mut g, sphere);
    for _ in 0..5 {
        assert_eq!(g.ask().unwrap().candidates.len(), 0);
        let r = gen(&mut g, sphere);
        assert_eq!(r.evaluations, 12);
    }
    // the code's mutation: about 20% of the individuals change (no crossover)
    let o = GaOptions {
        crossover_probability: 0.0,
        mutation: Mutation::thesis_code(),
        ..Default::default()
    };
    let mut g = ga(o, 18, -1.0, 1.0, 4);
    gen(&mut g, sphere);
    let mut changed = 0;
    let gens = 200;
    for _ in 0..gens {
        changed += g.ask().unwrap().candidates.len();
        gen(&mut g, sphere);
    }
    // P(an individual changes) = 0.2 * (1 - 0.8^18) ~ 0.1964
    let rate = changed as f64 / (gens * 12) as f64;
    assert!((rate - 0.1964).abs() < 0.03, "{rate}");
}

#[test]
fn elitism_keeps_the_best_and_report_covers_whole_population() {
    let o = GaOptions {
        elitism: 1,
        ..Default::default()
    };
    let mut g = ga(o, 5, -1.0, 1.0, 6);
    let mut last = f64::INFINITY;
    for _ in 0..30 {
        let r = gen(&mut g, sphere);
        assert!(
            r.best <= last,
            "elitism: best of population never gets worse"
        );
        assert_eq!(r.best, r.best_so_far);
        last = r.best;
        let fit: Vec<f64> = g.fitness().iter().map(|f| f.unwrap_or(0.0)).collect();
        assert_eq!(fit.len(), 12);
    }
}

#[test]
fn ga_improves_on_sphere() {
    // many seeds, allowed failures: after 60 generations the best is far better than generation 0's
    let mut failures = 0;
    for seed in 0..20 {
        let mut g = ga(GaOptions::default(), 10, -1.0, 1.0, seed);
        let first = gen(&mut g, sphere).best;
        let mut last = first;
        for _ in 0..60 {
            last = gen(&mut g, sphere).best_so_far;
        }
        if last > 0.3 * first {
            failures += 1;
        }
    }
    assert!(failures <= 2, "{failures}");
}

#[test]
fn ga_termination() {
    let o = GaOptions {
        max_generations: Some(10),
        ..Default::default()
    };
    let mut g = ga(o, 3, -1.0, 1.0, 1);
    while g.termination().is_none() {
        gen(&mut g, sphere);
    }
    assert_eq!(g.generation(), 10);
    assert_eq!(g.termination(), Some(TerminationReason::MaxGenerations));
}

/// Baseline numbers for docs/optimizers.md:
/// `cargo test -p magevo-evolve --release --test ga -- --ignored --nocapture`
#[test]
#[ignore]
fn ga_baseline_numbers() {
    for name in ["sphere", "elli", "rosen"] {
        let f = by_name(name).unwrap();
        for gens in [100u64, 1000] {
            let mut bests = vec![];
            for seed in 1..=11 {
                let mut g = ga(GaOptions::default(), 10, -5.0, 5.0, seed);
                let mut r = None;
                for _ in 0..gens {
                    r = Some(gen(&mut g, f));
                }
                let r = r.unwrap();
                bests.push((r.best_so_far, r.evaluations));
            }
            bests.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (m, _) = bests[5];
            let evals: Vec<u64> = bests.iter().map(|b| b.1).collect();
            println!("GA {name} gens={gens}: median best {m:.4e}, evaluations {evals:?}");
        }
    }
}
