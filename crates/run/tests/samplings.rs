//! `fitness.samplings`: a design scored over several particle samplings scores their mean, each
//! sampling being the scenario with the next random seed (random sampling) or the robot moved by
//! a fraction of a cell (lattice sampling); one sampling is the one simulation, as before.

use magevo_run::problem::{combine_samplings, simulate_magnetization, Evaluation};
use magevo_scenario::{human_design, Scenario};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// The walker in 2D for 3 ms (about 4 300 steps), `preset` under `sets`.
fn walker(preset: &str, sets: &[&str]) -> Scenario {
    let mut all = vec!["dim=2".to_string(), "duration_s=0.003".to_string()];
    all.extend(sets.iter().map(|s| s.to_string()));
    Scenario::load(None, Some(preset), &all).unwrap()
}

fn score(s: &Scenario) -> Evaluation {
    let cancel = AtomicBool::new(false);
    simulate_magnetization(s, &human_design(), Duration::from_secs(600), &cancel, 1)
}

#[test]
fn random_sampling_scores_the_mean_over_consecutive_seeds() {
    let three = score(&walker(
        "thesis-code",
        &["sampling.seed=5", "fitness.samplings=3"],
    ));
    let each: Vec<Evaluation> = (5..8)
        .map(|seed| score(&walker("thesis-code", &[&format!("sampling.seed={seed}")])))
        .collect();
    let d: Vec<f64> = each.iter().map(|e| e.distance_mm).collect();
    assert!(
        d[0] != d[1] && d[1] != d[2],
        "the samplings are not different: {d:?}"
    );
    let mean = |f: fn(&Evaluation) -> f64| each.iter().map(f).sum::<f64>() / 3.0;
    assert_eq!(three.fitness, mean(|e| e.fitness));
    assert_eq!(three.distance_mm, mean(|e| e.distance_mm));
    assert_eq!(three.reason, "completed");
    let fitness: Vec<f64> = each.iter().map(|e| e.fitness).collect();
    assert_eq!(three.sampling_fitness_mm, fitness);
    assert!(each[0].sampling_fitness_mm.is_empty());
    // The trajectory is sampling 0's, the scenario's own seed.
    assert_eq!(three.trajectory, each[0].trajectory);
}

#[test]
fn lattice_sampling_moves_the_robot_by_a_fraction_of_a_cell() {
    let base = walker("thesis", &[]);
    let two = score(&walker("thesis", &["fitness.samplings=2"]));
    let [x, y, z] = base.config.robot.origin_mm;
    let moved = walker(
        "thesis",
        &[&format!(
            "robot.origin_mm=[{x}, {}, {z}]",
            y + base.config.domain.dx_mm / 2.0
        )],
    );
    let a = score(&base);
    let b = score(&moved);
    assert!(a.distance_mm != b.distance_mm, "the shift changed nothing");
    assert_eq!(two.fitness, (a.fitness + b.fitness) / 2.0);
    // One sampling is the plain simulation, to the bit (all but its wall time).
    let one = score(&walker("thesis", &["fitness.samplings=1"]));
    assert_eq!(
        Evaluation {
            wall_s: a.wall_s,
            ..one
        },
        a
    );
}

#[test]
fn the_worst_sampling_names_the_reason_and_the_first_failure_the_error() {
    let ok = |f: f64| Evaluation {
        fitness: f,
        distance_mm: f,
        reason: "completed".into(),
        terminated_early: false,
        error: None,
        wall_s: 1.0,
        trajectory: Some(Vec::new()),
        sampling_fitness_mm: Vec::new(),
        perturbation_fitness_mm: Vec::new(),
    };
    let height = Evaluation {
        fitness: -20.0,
        distance_mm: 1.0,
        reason: "height".into(),
        terminated_early: true,
        ..ok(0.0)
    };
    let failed = Evaluation {
        fitness: -10.0,
        reason: "simulation-failed".into(),
        error: Some("sampling 2 of 3: NaN".into()),
        ..height.clone()
    };
    let c = combine_samplings(vec![ok(4.0), height, failed], 3.5);
    assert_eq!(c.fitness, (4.0 - 20.0 - 10.0) / 3.0);
    assert_eq!(c.distance_mm, (4.0 + 1.0 + 1.0) / 3.0);
    assert_eq!(c.reason, "height");
    assert!(c.terminated_early);
    assert_eq!(c.error.as_deref(), Some("sampling 2 of 3: NaN"));
    assert!(c.failed());
    assert_eq!(c.wall_s, 3.5);
    assert_eq!(c.sampling_fitness_mm, [4.0, -20.0, -10.0]);
    assert!(combine_samplings(Vec::new(), 0.0).failed());
}

#[test]
fn samplings_out_of_range_are_refused_with_the_key() {
    for bad in ["0", "65"] {
        let err = Scenario::load(None, None, &[format!("fitness.samplings={bad}")])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("fitness.samplings") && err.contains("1 to 64") && err.contains(bad),
            "{err}"
        );
    }
}
