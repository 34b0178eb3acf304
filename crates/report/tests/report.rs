use magevo_format::*;
use magevo_report::*;
use std::path::{Path, PathBuf};

fn human() -> Vec<[f64; 2]> {
    let s = 0.707;
    vec![
        [s, s],
        [0.0, 1.0],
        [-s, s],
        [-1.0, 0.0],
        [-s, -s],
        [0.0, -1.0],
        [s, -s],
        [1.0, 0.0],
        [s, s],
    ]
}

fn gait(scale: f64) -> Trajectory {
    let t_s: Vec<f64> = (0..=20).map(|k| k as f64 * 0.01).collect();
    let pos_mm = t_s
        .iter()
        .map(|t| {
            (0..9)
                .map(|i| {
                    let u = (i as f64 + 0.5) / 9.0;
                    let arch = (t * 10.0 * std::f64::consts::TAU).sin().max(0.0) * 0.4;
                    [
                        0.0,
                        3.855 + 3.7 * u + t * 10.0 * scale,
                        0.09 + arch * (u * std::f64::consts::PI).sin(),
                    ]
                })
                .collect()
        })
        .collect();
    Trajectory {
        dim: 2,
        segments: 9,
        t_s,
        pos_mm,
    }
}

fn make_run(
    dir: &Path,
    label: &str,
    algorithm: &str,
    seed: u64,
    scale: f64,
    with_optional: bool,
) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let info = RunInfo {
        label: label.into(),
        algorithm: algorithm.into(),
        preset: "thesis".into(),
        seed,
        encoding: "direct".into(),
        dim: 2,
        segments: 9,
        popsize: 12,
        generations: 10,
        human_mm: Some(2.63),
        human_magnetization: human(),
        status: "finished".into(),
        extra: Default::default(),
    };
    write_run_info(&dir.join(RUN_INFO_FILE), &info).unwrap();
    let mut best = 0.0f64;
    let rows: Vec<GenerationRow> = (0..10)
        .map(|g| {
            let b = scale * (1.5 + 0.2 * g as f64 + 0.1 * ((g + seed) as f64).sin());
            best = best.max(b);
            GenerationRow {
                generation: g,
                evaluations: (g + 1) * 12,
                best_mm: b,
                best_so_far_mm: best,
                mean_mm: b * 0.6,
                sigma: (algorithm == "cmaes").then_some(0.5),
                restart: 0,
                failures: g / 4,
                wall_s: 30.0 * (g + 1) as f64,
            }
        })
        .collect();
    write_generations(&dir.join(GENERATIONS_FILE), &rows).unwrap();
    if with_optional {
        let design = DesignFile {
            fitness_mm: Some(best),
            encoding: "direct".into(),
            vector: vec![0.3; 18],
            magnetization: (0..9)
                .map(|i| [0.1 * i as f64 - 0.4, 0.8 - 0.15 * i as f64])
                .collect(),
            source: None,
            // One searched scenario key, shown beside the design in the figures.
            settings: [("field.frequency_hz".to_string(), 18.25)].into(),
        };
        write_design(&dir.join(BEST_FILE), &design).unwrap();
        let t: Vec<f64> = (0..300).map(|k| k as f64 * 0.002).collect();
        let b = t
            .iter()
            .map(|t| [0.0, -8.0 * ((t % 0.1) * 10.0), -3.0 * ((t % 0.1) * 10.0)])
            .collect();
        write_field(&dir.join(FIELD_FILE), &FieldSeries { t_s: t, b_mt: b }).unwrap();
        std::fs::create_dir_all(dir.join("gait")).unwrap();
        write_trajectory(&dir.join(BEST_GAIT_FILE), &gait(scale)).unwrap();
        write_trajectory(&dir.join(HUMAN_GAIT_FILE), &gait(0.7)).unwrap();
    }
    dir.to_path_buf()
}

#[test]
fn report_from_two_groups() {
    let tmp = tempfile::tempdir().unwrap();
    let keep = std::env::var_os("MAGEVO_KEEP_PLOTS").map(PathBuf::from);
    let root = keep.as_deref().unwrap_or(tmp.path());
    let runs = vec![
        make_run(&root.join("cma1"), "CMA-ES (thesis)", "cmaes", 1, 1.4, true),
        make_run(&root.join("cma2"), "CMA-ES (thesis)", "cmaes", 2, 1.2, true),
        make_run(&root.join("ga1"), "GA (thesis)", "ga", 1, 0.9, false),
        make_run(&root.join("ga2"), "GA <baseline>", "ga", 2, 0.8, false),
    ];
    // cma2 is still running: the group's table says how many seeds are finished.
    let mut info = read_run_info(&runs[1].join(RUN_INFO_FILE)).unwrap();
    info.status = "running".into();
    write_run_info(&runs[1].join(RUN_INFO_FILE), &info).unwrap();
    // cma1 was verified in 3D (the file `magevo verify` writes).
    std::fs::create_dir_all(runs[0].join("verify")).unwrap();
    std::fs::write(
        runs[0].join(VERIFY_FILE),
        r#"{"run_dir": "cma1", "overrides": ["dim=3"], "dim": 3, "designs": [
            {"rank": 1, "generation": 4, "index": 2, "search_fitness_mm": 4.5,
             "verify_fitness_mm": 3.0, "verify_distance_mm": 3.0, "verify_reason": "completed",
             "wall_s": 1.0, "magnetization": []},
            {"rank": 0, "generation": 0, "index": 0, "search_fitness_mm": 2.63,
             "verify_fitness_mm": null, "verify_distance_mm": 2.4, "verify_reason": "height",
             "wall_s": 1.0, "magnetization": []}]}"#,
    )
    .unwrap();
    let out = root.join("report");
    let s = build_report(&runs, &out).unwrap();
    assert_eq!(s.html, out.join("report.html"));
    assert_eq!(s.groups.len(), 3);
    let g = &s.groups[0];
    assert_eq!(g.label, "CMA-ES (thesis)");
    assert_eq!(g.seeds, vec![1, 2]);
    assert_eq!(g.finished, 1);
    assert_eq!(g.best_seed, Some(1));
    assert_eq!(g.evaluations, 240);
    assert_eq!(g.failures, 4);
    assert_eq!(g.wall_s, 600.0);
    assert_eq!(g.seeds_beating_human, 2);
    assert!(g.worst_last_best_mm.unwrap() < g.best_mm.unwrap());
    // The same numbers as Markdown, one row per group and one per run.
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains(&format!(
        "| CMA-ES (thesis) | 2 (1 finished) | {:.3} | 1 |",
        g.best_mm.unwrap()
    )));
    // The mean of best counts cma2's best so far; beside it, the mean of the finished cma1 alone.
    let cma1_last = g.best_mm.unwrap();
    assert_eq!(g.mean_finished_best_mm, Some(cma1_last));
    assert!(g.mean_last_best_mm.unwrap() < cma1_last);
    let mean_cell = format!(
        "| {:.3} (finished: {cma1_last:.3}) |",
        g.mean_last_best_mm.unwrap()
    );
    assert!(md.contains(&mean_cell), "{md}");
    // cma2 is unfinished, so the count is one so far.
    assert!(md.contains("| 2 of 2 so far |"), "{md}");
    // The verification row: a null (non-finite) fitness is shown as a dash, not as garbage; a
    // check that broke a rule says which and how far it had walked, and no ratio is given.
    assert!(
        md.contains(
            "| CMA-ES (thesis) | dim=3 | 4.500 | 3.000 | 2.630 | – (height rule after 2.400 mm) | – |"
        ),
        "{md}"
    );
    assert_eq!(md.matches("| finished |").count(), 3, "{md}");
    assert_eq!(md.matches("| running |").count(), 1, "{md}");
    let pct = g.best_over_human_pct.unwrap();
    assert!((pct - 100.0 * g.best_mm.unwrap() / 2.63).abs() < 1e-9);
    let html = std::fs::read_to_string(&s.html).unwrap();
    assert!(html.contains("<table class=\"summary\">"));
    assert!(
        html.contains("<th>seeds beating human</th>") && html.contains("<td>2 of 2 so far</td>")
    );
    assert!(html.contains("CMA-ES (thesis)") && html.contains("GA &lt;baseline&gt;"));
    assert!(html.contains(&format!("{:.3}", g.best_mm.unwrap())));
    assert!(html.contains("2.630"));
    let imgs = html.matches("src=\"data:image/png;base64,").count();
    // 3 fitness + compare + designs + the CMA-ES seeds' designs + field + 1 gait (only the CMA-ES
    // runs have gait files)
    assert_eq!(imgs, 8, "{imgs} images");
    assert_eq!(s.figures.len(), 8);
    assert!(out.join("designs_cma_es_thesis.png").exists());
    let designs = std::fs::read_to_string(out.join("designs.svg")).unwrap();
    assert!(
        designs.contains("at field.frequency_hz = 18.25"),
        "the searched key's value is not shown"
    );
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("at field.frequency_hz = 18.25 |"), "{md}");
    assert!(md.contains("| GA (thesis) | 1 |"), "{md}");
    // A group with every seed finished has its final count.
    let ga = md
        .lines()
        .find(|l| l.starts_with("| GA (thesis) | 1 |"))
        .unwrap();
    assert!(ga.contains(" of 1 |") && !ga.contains("so far"), "{ga}");
    assert!(!ga.contains("finished:"), "{ga}");
    assert_eq!(s.groups[1].mean_finished_best_mm, None);
    // Regression: against a penalised human design the ratio was a negative percentage.
    let ga2 = &runs[3];
    let mut info = read_run_info(&ga2.join(RUN_INFO_FILE)).unwrap();
    info.human_mm = Some(-27.47);
    write_run_info(&ga2.join(RUN_INFO_FILE), &info).unwrap();
    let s2 = build_report(std::slice::from_ref(ga2), &root.join("report-penalised")).unwrap();
    assert_eq!(s2.groups[0].human_mm, Some(-27.47));
    assert_eq!(s2.groups[0].best_over_human_pct, None);
    for f in &s.figures {
        assert!(f.png.starts_with(&out) && f.png.exists() && f.svg.exists());
    }
    // Missing optional files are noted, not fatal.
    assert!(
        s.notes
            .iter()
            .any(|n| n.contains("GA (thesis)") && n.contains("best.toml")),
        "{:?}",
        s.notes
    );
    assert!(html.contains("Skipped"));
    assert!(html.contains("Verification at another fidelity"));
}

#[test]
fn report_minimal_run_and_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let r = make_run(&tmp.path().join("only"), "GA", "ga", 7, 1.0, false);
    let s = build_report(std::slice::from_ref(&r), &tmp.path().join("out")).unwrap();
    assert_eq!(s.groups.len(), 1);
    assert!(s.notes.iter().any(|n| n.contains("field.csv")));
    // Not a run dir: names the path and the missing file.
    let bogus = tmp.path().join("bogus");
    std::fs::create_dir_all(&bogus).unwrap();
    let e = build_report(&[r, bogus.clone()], &tmp.path().join("out2"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&bogus.display().to_string()) && e.contains("run.json"),
        "{e}"
    );
    assert!(matches!(
        build_report(&[], tmp.path()),
        Err(ReportError::NoRuns)
    ));
}

/// A run's designs simulated past the fitness window (`long-*/`) get a filmstrip and a
/// displacement figure each: here a design that jumps 2 mm and stays beside a human design that
/// walks on.
#[test]
fn report_draws_longer_simulations() {
    let tmp = tempfile::tempdir().unwrap();
    let run = make_run(&tmp.path().join("nh"), "CMA-ES (nh)", "cmaes", 1, 1.0, true);
    let without = build_report(std::slice::from_ref(&run), &tmp.path().join("out0")).unwrap();
    let mut flip = gait(0.0);
    for (t, row) in flip.t_s.iter().zip(flip.pos_mm.iter_mut()) {
        for p in row.iter_mut() {
            p[1] += (t / 0.05).min(1.0) * 2.0;
        }
    }
    for (design, traj) in [("best", &flip), ("human", &gait(0.7))] {
        let dir = run.join("long-0.6s").join(design);
        std::fs::create_dir_all(&dir).unwrap();
        write_trajectory(&dir.join(TRAJECTORY_FILE), traj).unwrap();
    }
    // The human design's folder says what field it ran under (a 20 Hz sawtooth, so that the
    // 0.2 s trajectory holds the two windows of its steady speed); the best design's does not.
    std::fs::write(
        run.join("long-0.6s/human").join(SCENARIO_RESOLVED_FILE),
        "[field]\nprogram = \"thesis\"\nfrequency_hz = 20.0\n",
    )
    .unwrap();
    // A design folder whose simulation has not written its trajectory is left out.
    std::fs::create_dir_all(run.join("long-0.6s/pending")).unwrap();
    let out = tmp.path().join("out");
    let s = build_report(std::slice::from_ref(&run), &out).unwrap();
    assert_eq!(s.figures.len(), without.figures.len() + 2);
    let html = std::fs::read_to_string(&s.html).unwrap();
    assert!(html.contains("<h2>Longer simulations</h2>"), "no section");
    assert!(html.contains("CMA-ES (nh) seed 1, 0.6s: gait snapshots over the whole simulation"));
    let base = s
        .figures
        .iter()
        .find(|f| f.png.to_string_lossy().ends_with("_0_6s_displacement.png"))
        .expect("the displacement figure");
    let svg = std::fs::read_to_string(&base.svg).unwrap();
    // The end of each line: the best design's 2 mm jump, the human design's 0.7 × 2 mm walk.
    assert!(svg.contains("best design (2.000 mm at the end)"), "{svg}");
    assert!(svg.contains("human design (1.400 mm at the end)"));
    assert!(!svg.contains("pending"));
    // The table, in report.html and summary.md: the distance at a third, two thirds and the end
    // (0.2 s here), at the samples nearest those times, and the steady speed where the field's
    // period is known: the human design's 0.7 × 10 mm/s. The flip is done by the first third.
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    let row = |design: &str, cells: &str| {
        format!(
            "| {} | CMA-ES (nh) | 0.6s | {design} | {cells} |",
            run.display()
        )
    };
    for (design, cells) in [
        (
            "best",
            "2.000 at 0.07 s | 2.000 at 0.13 s | 2.000 at 0.20 s | –",
        ),
        (
            "human",
            "0.490 at 0.07 s | 0.910 at 0.13 s | 1.400 at 0.20 s | 7.00",
        ),
    ] {
        assert!(md.contains(&row(design, cells)), "{md}");
    }
    assert!(
        html.contains("<td>human</td><td>0.490 at 0.07 s</td><td>0.910 at 0.13 s</td>"),
        "{html}"
    );
    assert!(!md.contains("pending"));
    for text in [&md, &html] {
        assert!(text.contains("Speed: the change of the central segment's mean position"));
    }
    // A trajectory there that does not parse is an error naming the file.
    let bad = run.join("long-0.6s/best").join(TRAJECTORY_FILE);
    std::fs::write(&bad, "t_s,seg0_y_mm,seg0_z_mm\n0,x,1\n").unwrap();
    let e = build_report(&[run], &tmp.path().join("out2"))
        .unwrap_err()
        .to_string();
    assert!(e.contains(&bad.display().to_string()), "{e}");
}

#[test]
fn a_robust_check_shows_its_aggregate_with_the_range_of_its_perturbations() {
    let tmp = tempfile::tempdir().unwrap();
    let run = make_run(
        &tmp.path().join("cma1"),
        "CMA-ES (thesis)",
        "cmaes",
        1,
        1.4,
        true,
    );
    std::fs::create_dir_all(run.join("verify")).unwrap();
    std::fs::write(
        run.join(VERIFY_FILE),
        r#"{"run_dir": "cma1", "overrides": ["dim=3", "fitness.robust.perturbations=3"], "dim": 3,
           "designs": [
            {"rank": 1, "generation": 4, "index": 2, "search_fitness_mm": 4.5,
             "verify_fitness_mm": 3.0, "verify_distance_mm": 3.0, "verify_reason": "completed",
             "verify_perturbation_fitness_mm": [2.0, 4.0, 3.0],
             "wall_s": 1.0, "magnetization": []},
            {"rank": 0, "generation": 0, "index": 0, "search_fitness_mm": 2.63,
             "verify_fitness_mm": 2.5, "verify_distance_mm": 2.5, "verify_reason": "completed",
             "wall_s": 1.0, "magnetization": []}]}"#,
    )
    .unwrap();
    build_report(std::slice::from_ref(&run), &tmp.path().join("report")).unwrap();
    let md = std::fs::read_to_string(tmp.path().join("report/summary.md")).unwrap();
    assert!(
        md.contains("| 3.000 over 3 perturbations (2.000 to 4.000) | 2.630 | 2.500 |"),
        "{md}"
    );
}

/// A multi-fidelity run (evaluations.jsonl with confirmations) gets its section, figure and
/// table; a report of single-fidelity runs has none.
#[test]
fn a_multi_fidelity_run_gets_its_confirmations_drawn() {
    let tmp = tempfile::tempdir().unwrap();
    let run = make_run(
        &tmp.path().join("mf"),
        "CMA-ES (thesis)",
        "cmaes",
        1,
        1.0,
        true,
    );
    let record = |generation: u64, index: usize, fitness: f64, fidelity: &str| EvaluationRecord {
        generation,
        index,
        restart: 0,
        design: vec![index as f64 / 10.0; 18],
        fitness_mm: fitness,
        distance_mm: fitness,
        termination_reason: "completed".into(),
        terminated_early: false,
        wall_s: 1.0,
        error: None,
        sampling_fitness_mm: vec![],
        perturbation_fitness_mm: vec![],
        fidelity: Some(fidelity.into()),
        correction_mm: None,
    };
    let mut records: Vec<EvaluationRecord> = (0..12)
        .map(|i| record(0, i, 1.0 + i as f64 / 10.0, "low"))
        .collect();
    records.extend((0..12).map(|i| record(1, i, 1.5 + i as f64 / 20.0, "low")));
    records.push(record(0, 11, 1.7, "high"));
    records.push(record(1, 11, 1.9, "high"));
    write_evaluations(&run.join(EVALUATIONS_FILE), &records).unwrap();
    let out = tmp.path().join("report");
    build_report(&[run], &out).unwrap();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("Multi-fidelity: confirmations"), "no section");
    assert!(
        html.contains("<td>1.900</td>"),
        "the best confirmed fitness is in the table"
    );
    let figure: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with("multi_fidelity_") && n.ends_with(".png"))
        .collect();
    assert_eq!(figure.len(), 1, "{figure:?}");

    let single = make_run(
        &tmp.path().join("sf"),
        "CMA-ES (thesis)",
        "cmaes",
        2,
        1.0,
        true,
    );
    let out = tmp.path().join("report-sf");
    build_report(&[single], &out).unwrap();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(!html.contains("Multi-fidelity"));
}

/// Regression: a multi-fidelity run's summary took the larger of the search's best (2D) and
/// best.toml's fitness (the best confirmed in 3D) and set it beside the human design's 2D
/// fitness. Its numbers are now the search's, with a note pointing to the confirmed best.
#[test]
fn a_multi_fidelity_run_s_summary_stays_at_the_search_fidelity() {
    let tmp = tempfile::tempdir().unwrap();
    let run = make_run(&tmp.path().join("mf"), "MF", "cmaes", 1, 1.0, true);
    let rows = read_generations(&run.join(GENERATIONS_FILE)).unwrap();
    let search_best = rows.last().unwrap().best_so_far_mm;
    let mut info = read_run_info(&run.join(RUN_INFO_FILE)).unwrap();
    info.extra.insert("high_fidelity_dim".into(), 3.into());
    write_run_info(&run.join(RUN_INFO_FILE), &info).unwrap();
    let mut best = read_design(&run.join(BEST_FILE)).unwrap();
    best.fitness_mm = Some(search_best + 1.0);
    write_design(&run.join(BEST_FILE), &best).unwrap();
    let summary = build_report(&[run], &tmp.path().join("report")).unwrap();
    assert_eq!(summary.groups[0].best_mm, Some(search_best));
    assert!(
        summary
            .notes
            .iter()
            .any(|n| n.contains("search's fidelity")),
        "{:?}",
        summary.notes
    );
}
