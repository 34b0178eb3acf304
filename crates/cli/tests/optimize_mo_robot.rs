//! Multi-objective robot searches (`objectives = [...]`): the example experiment end to end
//! (front.csv, front/NNN.toml accepted by `simulate --design`, hypervolume per generation, a
//! resumed run equal to an uninterrupted one), the design-only objectives under MO-CMA-ES,
//! failed simulations recorded and penalised, and an error per mistake in the objectives.

mod common;
use common::*;
use std::path::Path;

fn example() -> String {
    examples_dir()
        .join("experiment-mo.toml")
        .display()
        .to_string()
}

fn read_jsonl(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The example at CI size: 8 designs, `generations` generations, 5 ms of walking.
fn example_run(d: &Path, out: &Path, generations: &str, resume: bool) {
    let ex = example();
    let mut args = vec!["optimize", "-q", "--workers", "2", "--out", s(out)];
    args.extend(["--generations", generations]);
    if resume {
        args.push("--resume");
    } else {
        args.extend([ex.as_str(), "--set", "scenario.duration_s=0.005"]);
    }
    run_ok(d, &args);
}

#[test]
fn example_front_designs_simulate_and_resume_is_identical() {
    let dir = tmp();
    let d = dir.path();
    let full = d.join("full");
    example_run(d, &full, "3", false);
    let split = d.join("split");
    example_run(d, &split, "1", false);
    example_run(d, &split, "3", true);
    for f in ["front.csv", "evaluations.jsonl"] {
        assert_eq!(
            std::fs::read_to_string(full.join(f)).unwrap(),
            std::fs::read_to_string(split.join(f)).unwrap(),
            "{f} differs after resume"
        );
    }
    let g = read_csv(&full.join("generations.csv"));
    let hv = g.f64s("hypervolume");
    assert_eq!(hv.len(), 3);
    assert_eq!(
        read_csv(&split.join("generations.csv")).f64s("hypervolume"),
        hv
    );
    // NSGA-II keeps the best front it has seen: the hypervolume never falls.
    assert!(hv.windows(2).all(|w| w[1] >= w[0]), "{hv:?}");
    let front = read_csv(&full.join("front.csv"));
    assert_eq!(&front.header[..3], ["distance_mm", "directions", "x1"]);
    assert_eq!(front.header.len(), 2 + 9);
    assert_eq!(front.rows.len() as f64, g.f64s("front_size")[2]);
    // One design file per row, and no other.
    let files = std::fs::read_dir(full.join("front")).unwrap().count();
    assert_eq!(files, front.rows.len());
    let info = read_json(&full.join("run.json"));
    assert_eq!(info["objective_columns"][1], "directions");
    assert_eq!(info["objective_references"][1], 10.0);
    assert!(info["human_objectives"][0].as_f64().is_some());
    assert_eq!(info["human_objectives"][1], 8.0, "{info:#}");
    for (k, row) in front.rows.iter().enumerate() {
        let distance: f64 = row[0].parse().unwrap();
        let directions: f64 = row[1].parse().unwrap();
        assert!((1.0..=9.0).contains(&directions) && directions.fract() == 0.0);
        let design = full.join("front").join(format!("{k:03}.toml"));
        let sim = d.join(format!("sim{k}"));
        run_ok(
            d,
            &[
                "simulate",
                "--run",
                s(&full),
                "--design",
                s(&design),
                "-q",
                "--out",
                s(&sim),
            ],
        );
        // The design file reproduces the distance the search recorded, bit for bit.
        let sum = read_json(&sim.join("summary.json"));
        assert_eq!(
            sum["fitness_mm"].as_f64().unwrap(),
            distance,
            "front member {k}"
        );
    }
    // Every evaluation is recorded with its objective values and how it ended.
    let evals = read_jsonl(&full.join("evaluations.jsonl"));
    assert_eq!(evals.len(), 24);
    assert!(evals.iter().all(|e| e["reason"] == "completed"));
    // The report draws the front with the human design marked, and the hypervolume.
    let report = d.join("report");
    run_ok(d, &["report", s(&full), "--out", s(&report)]);
    for f in [
        "front_0.png",
        "front_0.svg",
        "hypervolume.png",
        "report.html",
    ] {
        assert_nonempty(&report.join(f));
    }
    let summary = std::fs::read_to_string(report.join("summary.md")).unwrap();
    assert_contains_all(&summary, &["distance_mm", "front/000.toml", "human design"]);
    // A single-objective run is not drawn in the same report.
    let sphere = d.join("sphere");
    run_ok(
        d,
        &[
            "optimize",
            "-q",
            "--objective",
            "sphere:2",
            "--generations",
            "1",
            "--out",
            s(&sphere),
        ],
    );
    let e = run_err(d, &["report", s(&full), s(&sphere), "--out", s(&report)]);
    assert_contains_all(&e, &["multi-objective", "separately"]);
}

#[test]
fn design_objectives_under_mo_cmaes() {
    let dir = tmp();
    let d = dir.path();
    let out = d.join("levels");
    run_ok(
        d,
        &[
            "optimize",
            "-q",
            "--algorithm",
            "mo-cmaes",
            "--popsize",
            "6",
            "--generations",
            "4",
            "--set",
            r#"encoding={ encoding = "direction-levels", levels = [0.25, 0.5, 1.0] }"#,
            "--set",
            r#"objectives=[{ name = "levels", sense = "min" }, { name = "volume", sense = "max", min_magnitude = 0.3 }]"#,
            "--out",
            s(&out),
        ],
    );
    let front = read_csv(&out.join("front.csv"));
    assert_eq!(&front.header[..2], ["levels", "volume_fraction"]);
    for row in &front.rows {
        let levels: f64 = row[0].parse().unwrap();
        let volume: f64 = row[1].parse().unwrap();
        assert!((1.0..=3.0).contains(&levels), "{row:?}");
        assert!((0.0..=1.0).contains(&volume), "{row:?}");
    }
    // Nothing was simulated: the measures are the designs'.
    let evals = read_jsonl(&out.join("evaluations.jsonl"));
    assert!(evals.iter().all(|e| e["reason"] == "not-simulated"));
    assert_eq!(read_csv(&out.join("generations.csv")).rows.len(), 4);
}

/// Regression: `x0 = "human"` was accepted and ignored by the multi-objective solvers, whose
/// first population was then wholly random.
#[test]
fn x0_human_is_the_first_member_of_the_first_population() {
    let dir = tmp();
    let d = dir.path();
    let objectives = r#"objectives=[{ name = "directions", sense = "min" }, { name = "volume", sense = "max" }]"#;
    let args = |magnitude: &'static str, out: &'static str| {
        vec![
            "optimize",
            "-q",
            "--algorithm",
            "nsga2",
            "--popsize",
            "4",
            "--generations",
            "1",
            "--set",
            "x0=human",
            "--set",
            magnitude,
            "--set",
            objectives,
            "--out",
            out,
        ]
    };
    run_ok(
        d,
        &args(
            r#"encoding={ encoding = "direction", magnitude = 1.0 }"#,
            "human",
        ),
    );
    let first = &read_jsonl(&d.join("human/evaluations.jsonl"))[0];
    let angles: Vec<f64> = first["design"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap().to_degrees())
        .collect();
    let human = [45.0, 90.0, 135.0, 180.0, -135.0, -90.0, -45.0, 0.0, 45.0];
    assert!(
        angles.iter().zip(human).all(|(a, h)| (a - h).abs() < 0.01),
        "{angles:?}"
    );
    assert_eq!(first["objectives"][0], 8.0, "{first}");
    let err = run_err(
        d,
        &args(
            r#"encoding={ encoding = "direction", magnitude = 0.5 }"#,
            "half",
        ),
    );
    assert!(
        err.contains("`x0` = human") && err.contains("magnitude 0.5"),
        "{err}"
    );
}

#[test]
fn failed_simulations_are_recorded_and_penalised() {
    let dir = tmp();
    let d = dir.path();
    let out = d.join("timeouts");
    let ex = example();
    run_ok(
        d,
        &[
            "optimize",
            &ex,
            "-q",
            "--generations",
            "2",
            "--popsize",
            "4",
            "--set",
            "scenario.duration_s=0.005",
            "--set",
            "eval_timeout_s=1e-6",
            "--out",
            s(&out),
        ],
    );
    let evals = read_jsonl(&out.join("evaluations.jsonl"));
    assert_eq!(evals.len(), 8);
    for e in &evals {
        assert_eq!(e["reason"], "timeout", "{e}");
        assert!(e["error"].as_str().is_some(), "{e}");
        assert!(e["objectives"].is_null(), "{e}");
    }
    let g = read_csv(&out.join("generations.csv"));
    assert_eq!(g.f64s("failures"), [4.0, 8.0]);
    let info = read_json(&out.join("run.json"));
    assert_eq!(info["status"], "finished");
}

#[test]
fn each_mistake_in_the_objectives_names_its_key() {
    let dir = tmp();
    let d = dir.path();
    let out = d.join("bad");
    let ex = example();
    let bad = |sets: &[&str]| {
        let mut args = vec!["optimize", ex.as_str(), "-q", "--out", s(&out)];
        for x in sets {
            args.extend(["--set", x]);
        }
        run_err(d, &args)
    };
    let with = |o: &str| format!(r#"objectives=[{{ name = "distance", sense = "max" }}, {o}]"#);
    let e = bad(&[&with(r#"{ name = "directions", sense = "down" }"#)]);
    assert_contains_all(&e, &["objectives[1].sense", "down", "\"max\" or \"min\""]);
    let e = bad(&[&with(r#"{ name = "speed", sense = "max" }"#)]);
    assert_contains_all(
        &e,
        &[
            "objectives[1].name",
            "speed",
            "distance, directions, levels",
        ],
    );
    let e = bad(&[&with(
        r#"{ name = "volume", sense = "min", tolerance_deg = 5 }"#,
    )]);
    assert_contains_all(
        &e,
        &["objectives[1].tolerance_deg", "min_magnitude, reference"],
    );
    let e = bad(&[&with(
        r#"{ name = "directions", sense = "min", tolerance_deg = 0 }"#,
    )]);
    assert_contains_all(&e, &["objectives[1].tolerance_deg", "(0, 180]"]);
    let e = bad(&[&with(r#"{ name = "distance", sense = "min" }"#)]);
    assert_contains_all(&e, &["objectives[1]", "reference"]);
    let e = bad(&[&with(r#"{ name = "robust", sense = "max" }"#)]);
    assert_contains_all(&e, &["objectives[1].name", "fitness.robust.perturbations"]);
    let e = bad(&[&with(r#"{ name = "peak_field", sense = "min" }"#)]);
    assert_contains_all(&e, &["objectives[1].name", "field.b_max_mt", "search_keys"]);
    let e = bad(&[r#"objectives=[{ name = "distance", sense = "max" }]"#]);
    assert_contains_all(&e, &["objectives", "1 entries", "2 or 3"]);
    let e = bad(&[&with(
        r#"{ name = "directions", sense = "min", colour = 1 }"#,
    )]);
    assert_contains_all(&e, &["colour"]);
    let e = bad(&["algorithm=cmaes"]);
    assert_contains_all(&e, &["algorithm", "lists `objectives`"]);
    let e = bad(&["nsga2.reference_point=[0.0, 10.0]"]);
    assert_contains_all(&e, &["nsga2.reference_point", "`reference`"]);
    let e = bad(&[
        "scenario.fitness.robust.perturbations=2",
        "scenario.fitness.robust.angle_deg=5",
    ]);
    assert_contains_all(&e, &["objectives", "robust"]);
}

#[test]
fn three_objectives_distance_robustness_and_peak_field() {
    let dir = tmp();
    let d = dir.path();
    let out = d.join("three");
    let ex = example();
    run_ok(
        d,
        &[
            "optimize",
            &ex,
            "-q",
            "--generations",
            "1",
            "--popsize",
            "4",
            "--set",
            "scenario.duration_s=0.005",
            "--set",
            "scenario.fitness.robust.perturbations=2",
            "--set",
            "scenario.fitness.robust.angle_deg=5",
            "--set",
            r#"search_keys=[{ key = "field.b_max_mt", lower = 4.0, upper = 12.0 }]"#,
            "--set",
            r#"objectives=[{ name = "distance", sense = "max" }, { name = "robust", sense = "max" }, { name = "peak_field", sense = "min" }]"#,
            "--out",
            s(&out),
        ],
    );
    let front = read_csv(&out.join("front.csv"));
    assert_eq!(
        &front.header[..4],
        ["distance_mm", "robust_mm", "peak_field_mt", "x1"]
    );
    for row in &front.rows {
        let peak: f64 = row[2].parse().unwrap();
        assert!((4.0..=12.0).contains(&peak), "{row:?}");
    }
    // The human design at the scenario's own peak, 8 mT; the reference 0.8 mT past the range.
    let info = read_json(&out.join("run.json"));
    assert_eq!(info["human_objectives"][2], 8.0, "{info:#}");
    assert_eq!(info["objective_references"][2], 12.8);
    // A front member's file carries its peak, which `simulate --design` applies.
    let design = std::fs::read_to_string(out.join("front").join("000.toml")).unwrap();
    assert!(design.contains("field.b_max_mt"), "{design}");
}
