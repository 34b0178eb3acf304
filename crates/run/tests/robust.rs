//! `fitness.robust`: a design scored over K seeded perturbations scores the aggregate of the K
//! perturbed copies simulated one by one, draws the same K for the same design whatever the
//! thread count or the order of a batch, and other K for another design or another seed.

use magevo_run::executor::{Executor, LocalExecutor};
use magevo_run::problem::{simulate_magnetization, Evaluation, SimulationList};
use magevo_scenario::robust::aggregate;
use magevo_scenario::{human_design, Aggregate, Scenario};
use std::sync::atomic::{AtomicBool, AtomicUsize};
use std::time::Duration;

/// The walker in 2D for 3 ms (about 4 300 steps) under `sets`.
fn walker(sets: &[&str]) -> Scenario {
    let mut all = vec!["dim=2".to_string(), "duration_s=0.003".to_string()];
    all.extend(sets.iter().map(|s| s.to_string()));
    Scenario::load(None, None, &all).unwrap()
}

fn score(s: &Scenario, m: &[[f64; 2]]) -> Evaluation {
    simulate_magnetization(s, m, Duration::from_secs(600), &AtomicBool::new(false), 1)
}

const ROBUST: [&str; 5] = [
    "fitness.robust.perturbations=4",
    "fitness.robust.angle_deg=5",
    "fitness.robust.magnitude_pct=10",
    "fitness.robust.peak_pct=10",
    "fitness.robust.sampling=true",
];

fn robust(extra: &[&str]) -> Scenario {
    let mut sets = ROBUST.to_vec();
    sets.extend_from_slice(extra);
    walker(&sets)
}

#[test]
fn a_robust_score_is_the_aggregate_of_its_perturbed_copies() {
    let human = human_design();
    for (name, agg) in [
        ("mean", Aggregate::Mean),
        ("worst", Aggregate::Worst),
        ("cvar", Aggregate::Cvar),
    ] {
        let key = format!("fitness.robust.aggregate=\"{name}\"");
        let s = robust(&[&key, "fitness.robust.cvar_fraction=0.5"]);
        let e = score(&s, &human);
        // The same K, drawn and simulated one by one, as a caller outside the run layer would.
        let r = &s.config.fitness.robust;
        let flat: Vec<f64> = human.iter().flatten().copied().collect();
        let draws = r.draw(9, r.stream_seed(&flat));
        let each: Vec<f64> = draws
            .iter()
            .enumerate()
            .map(|(k, p)| score(&p.scenario(&s, k).unwrap(), &p.magnetization(&human)).fitness)
            .collect();
        assert_eq!(e.perturbation_fitness_mm, each, "{name}");
        assert_eq!(e.fitness, aggregate(&each, agg, 0.5).unwrap(), "{name}");
        let distinct: std::collections::BTreeSet<u64> = each.iter().map(|f| f.to_bits()).collect();
        assert_eq!(distinct.len(), 4, "the copies differ: {each:?}");
    }
    let (mean, worst) = (
        score(&robust(&[]), &human).fitness,
        score(&robust(&["fitness.robust.aggregate=\"worst\""]), &human).fitness,
    );
    assert!(worst < mean, "{worst} {mean}");
    // Without the keys a design is scored as it is, with no perturbation record.
    let plain = score(&walker(&[]), &human);
    assert!(plain.perturbation_fitness_mm.is_empty());
    assert_ne!(plain.fitness, mean);
}

#[test]
fn draws_depend_on_the_design_and_the_seed_not_on_threads_or_order() {
    let s = robust(&[]);
    let reseeded = robust(&["fitness.robust.seed=9"]);
    let human = human_design();
    let mut turned = human.clone();
    turned[0] = [0.0, 1.0];
    let list = SimulationList::new(
        vec![
            (s.clone(), Duration::from_secs(600)),
            (reseeded, Duration::from_secs(600)),
        ],
        vec![(0, human.clone()), (0, turned.clone()), (1, human.clone())],
    );
    let run = |workers: usize, order: &[usize]| -> Vec<Evaluation> {
        let ex = LocalExecutor::new(workers).unwrap();
        let candidates: Vec<Vec<f64>> = order.iter().map(|&i| vec![i as f64]).collect();
        let mut out = ex.evaluate(
            &list,
            &candidates,
            &AtomicBool::new(false),
            &AtomicUsize::new(0),
        );
        // Back in job order.
        let mut by_job = vec![None; order.len()];
        for (e, &i) in out.drain(..).zip(order) {
            by_job[i] = Some(e);
        }
        by_job.into_iter().map(Option::unwrap).collect()
    };
    let one = run(1, &[0, 1, 2]);
    let two = run(2, &[2, 0, 1]);
    for (a, b) in one.iter().zip(&two) {
        assert_eq!(a.fitness.to_bits(), b.fitness.to_bits());
        assert_eq!(a.perturbation_fitness_mm, b.perturbation_fitness_mm);
    }
    assert_eq!(
        one[0].perturbation_fitness_mm,
        score(&s, &human).perturbation_fitness_mm
    );
    // Another design or another seed: other draws.
    assert_ne!(
        one[0].perturbation_fitness_mm,
        one[2].perturbation_fitness_mm
    );
    assert_ne!(
        one[0].perturbation_fitness_mm,
        one[1].perturbation_fitness_mm
    );
}

/// A tiny robust search: 2D, 3 ms, 4 candidates, 1 generation, K = 3.
fn robust_search(dir: &std::path::Path) {
    use magevo_run::optimize::Quiet;
    use magevo_run::{optimize, Experiment, ExperimentOverrides, OptimizeOptions};
    let mut sets: Vec<String> = vec!["scenario.duration_s=0.003".into()];
    sets.extend(
        ROBUST[1..]
            .iter()
            .chain(&["fitness.robust.perturbations=3"])
            .map(|s| format!("scenario.{s}")),
    );
    let o = ExperimentOverrides {
        seed: Some(3),
        generations: Some(1),
        popsize: Some(4),
        sets,
        ..Default::default()
    };
    let exp = Experiment::load(None, None, &o).unwrap();
    let opts = OptimizeOptions {
        out: dir.to_path_buf(),
        ..Default::default()
    };
    optimize(&exp, &LocalExecutor::new(2).unwrap(), &opts, &mut Quiet).unwrap();
}

#[test]
fn verify_reproduces_a_robust_search_score_and_checks_it_on_fresh_draws() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    robust_search(&run);
    let log = std::fs::read_to_string(run.join("evaluations.jsonl")).unwrap();
    let first: serde_json::Value = serde_json::from_str(log.lines().next().unwrap()).unwrap();
    assert_eq!(
        first["perturbation_fitness_mm"].as_array().unwrap().len(),
        3,
        "{first}"
    );
    let ex = LocalExecutor::new(2).unwrap();
    let same = magevo_run::verify::verify(&run, &["dim=2".into()], 1, None, &ex).unwrap();
    let best = same.iter().find(|d| d.rank == 1).unwrap();
    assert_eq!(
        best.verify_fitness_mm.to_bits(),
        best.search_fitness_mm.to_bits()
    );
    assert_eq!(best.verify_perturbation_fitness_mm.len(), 3);
    let csv = std::fs::read_to_string(run.join("verify/verify.csv")).unwrap();
    assert!(
        csv.lines()
            .next()
            .unwrap()
            .ends_with("verify_perturbation2_fitness_mm"),
        "{csv}"
    );
    let fresh_dir = tmp.path().join("fresh");
    let fresh = magevo_run::verify::verify(
        &run,
        &["dim=2".into(), "fitness.robust.seed=1".into()],
        1,
        Some(&fresh_dir),
        &ex,
    )
    .unwrap();
    let best_fresh = fresh.iter().find(|d| d.rank == 1).unwrap();
    assert_ne!(
        best_fresh.verify_perturbation_fitness_mm,
        best.verify_perturbation_fitness_mm
    );
}
