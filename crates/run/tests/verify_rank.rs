//! `verify --rank confirmed`: a multi-fidelity run's check ranks its confirmed designs by their
//! high-fidelity fitness, so its first design is best.toml's, where the default ranking takes the
//! search's best (best-low.toml's). A run without confirmations is refused by name.

use magevo_run::optimize::Quiet;
use magevo_run::verify::{verify_runs, Rank, VerifyProgress};
use magevo_run::{optimize, Experiment, ExperimentOverrides, LocalExecutor, OptimizeOptions};
use std::path::Path;

/// The tiny robot searched in 2D for 3 ms and confirmed by a screen: two copies with the
/// magnetization turned by up to ±30°, scored by the worst. The two fidelities rank designs
/// differently, and a check in the screen's scenario repeats it to the bit.
fn run(dir: &Path, multi_fidelity: bool) {
    let mut sets = vec!["scenario.duration_s=0.003".to_string()];
    if multi_fidelity {
        sets.push(
            "multi_fidelity={ dim = 2, top = 2, radius = 0.0, scenario = { fitness = { robust = \
             { perturbations = 2, angle_deg = 30.0, aggregate = \"worst\" } } } }"
                .into(),
        );
    }
    let o = ExperimentOverrides {
        seed: Some(2),
        generations: Some(4),
        popsize: Some(4),
        sets,
        ..Default::default()
    };
    let exp = Experiment::load(None, None, &o).unwrap();
    let ex = LocalExecutor::new(2).unwrap();
    let opts = OptimizeOptions {
        out: dir.to_path_buf(),
        ..Default::default()
    };
    optimize(&exp, &ex, &opts, &mut Quiet).unwrap();
}

fn design(path: &Path) -> magevo_format::DesignFile {
    magevo_format::read_design(path).unwrap()
}

#[test]
fn confirmed_ranking_checks_what_best_toml_holds() {
    let d = tempfile::tempdir().unwrap();
    let mf = d.path().join("mf");
    run(&mf, true);
    let ex = LocalExecutor::new(2).unwrap();
    let sets = [
        "dim=2".to_string(),
        "fitness.robust={ perturbations = 2, angle_deg = 30.0, aggregate = \"worst\" }".to_string(),
    ];
    let check = |rank, out: &str| {
        let out = d.path().join(out);
        let rows = verify_runs(
            &[mf.as_path()],
            &sets,
            (2, rank),
            Some(&out),
            &ex,
            &VerifyProgress::default(),
        )
        .unwrap()
        .pop()
        .unwrap();
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("verify.json")).unwrap())
                .unwrap();
        (rows, json)
    };
    let best = design(&mf.join("best.toml"));
    let low = design(&mf.join("best-low.toml"));
    assert_ne!(
        best.magnetization, low.magnetization,
        "the two fidelities should prefer different designs here"
    );

    let (rows, json) = check(Rank::Confirmed, "confirmed");
    assert_eq!(json["rank"], "confirmed");
    assert_eq!(rows[0].rank, 1);
    assert_eq!(rows[0].magnetization, best.magnetization);
    // The check's scenario is the confirmations': the same fitness, to the bit.
    assert_eq!(rows[0].verify_fitness_mm, best.fitness_mm.unwrap());
    assert_eq!(rows.len(), 3, "two confirmed designs and the human design");
    assert!(rows[1].verify_fitness_mm <= rows[0].verify_fitness_mm);

    let (rows, json) = check(Rank::Search, "search");
    assert_eq!(json["rank"], "search");
    assert_eq!(rows[0].magnetization, low.magnetization);
    assert_eq!(rows[0].search_fitness_mm, low.fitness_mm.unwrap());
}

#[test]
fn confirmed_ranking_refuses_a_run_without_confirmations() {
    let d = tempfile::tempdir().unwrap();
    let single = d.path().join("single");
    run(&single, false);
    let ex = LocalExecutor::new(1).unwrap();
    let e = verify_runs(
        &[single.as_path()],
        &["dim=2".to_string()],
        (1, Rank::Confirmed),
        None,
        &ex,
        &VerifyProgress::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("no confirmed design") && e.contains("single"),
        "{e}"
    );
    assert!(!single.join("verify").exists(), "nothing written");
}

#[test]
fn a_rank_reads_back_from_its_name() {
    for r in [Rank::Search, Rank::Confirmed] {
        assert_eq!(r.name().parse::<Rank>(), Ok(r));
    }
    assert_eq!(
        "best".parse::<Rank>(),
        Err("unknown rank \"best\": search or confirmed".to_string())
    );
}
