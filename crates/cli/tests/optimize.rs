//! `magevo optimize` end to end on a tiny budget: every file of the run directory (docs/model.md §7), the
//! GA, a test function with a target, `report` from the files alone, `verify`, and `simulate
//! --design best.toml`.

mod common;
use common::*;
use std::path::{Path, PathBuf};

const TINY: [&str; 8] = [
    "--generations",
    "2",
    "--popsize",
    "4",
    "--set",
    "scenario.duration_s=0.01",
    "--workers",
    "2",
];

/// Runs a tiny optimization into DIR/name and returns the run directory.
fn tiny_run(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let mut args = vec!["optimize", "-q"];
    args.extend_from_slice(&TINY);
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--out", s(&out)]);
    run_ok(dir, &args);
    out
}

/// `simulate --design RUN/best.toml` on the built-in walker in 2D for the tiny runs' 0.01 s, into
/// DIR/name; its summary.json.
fn simulate_best_2d(dir: &Path, run: &Path, name: &str) -> serde_json::Value {
    let sim = dir.join(name);
    let best = run.join("best.toml");
    run_ok(
        dir,
        &sim2d("0.01", &["--design", s(&best), "-q", "--out", s(&sim)]),
    );
    read_json(&sim.join("summary.json"))
}

fn read_jsonl(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("bad line {l}: {e}")))
        .collect()
}

fn check_run_dir(out: &Path, generations: usize, popsize: usize, dim_design: usize) {
    for f in [
        "generations.csv",
        "evaluations.jsonl",
        "best.toml",
        "checkpoint.json",
        "config.resolved.toml",
        "run.json",
    ] {
        assert_nonempty(&out.join(f));
    }
    let g = read_csv(&out.join("generations.csv"));
    assert_eq!(
        &g.header[..5],
        [
            "generation",
            "evaluations",
            "best_mm",
            "best_so_far_mm",
            "mean_mm"
        ]
    );
    g.col("wall_s");
    assert_eq!(g.rows.len(), generations, "{:?}", g.rows);
    let gens = g.f64s("generation");
    assert_eq!(gens, (0..generations).map(|i| i as f64).collect::<Vec<_>>());
    let evals = g.f64s("evaluations");
    for (i, e) in evals.iter().enumerate() {
        assert_eq!(*e, ((i + 1) * popsize) as f64, "cumulative evaluations");
    }
    let best = g.f64s("best_mm");
    let so_far = g.f64s("best_so_far_mm");
    let mean = g.f64s("mean_mm");
    for i in 0..generations {
        assert!(best[i] >= mean[i] - 1e-12, "best ≥ mean in generation {i}");
        let running = best[..=i].iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(so_far[i], running, "best_so_far is the running max");
    }
    let ev = read_jsonl(&out.join("evaluations.jsonl"));
    assert_eq!(ev.len(), generations * popsize);
    for (k, e) in ev.iter().enumerate() {
        for key in [
            "generation",
            "index",
            "design",
            "fitness_mm",
            "termination_reason",
            "wall_s",
        ] {
            assert!(e.get(key).is_some(), "evaluation lacks `{key}`: {e}");
        }
        assert_eq!(e["generation"].as_u64().unwrap() as usize, k / popsize);
        assert_eq!(e["index"].as_u64().unwrap() as usize, k % popsize);
        assert_eq!(e["design"].as_array().unwrap().len(), dim_design, "{e}");
    }
    // The best of the log is the best of generations.csv.
    let log_best = ev
        .iter()
        .filter_map(|e| e["fitness_mm"].as_f64())
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(log_best, *so_far.last().unwrap());
    let run = read_json(&out.join("run.json"));
    assert_eq!(run["status"], "finished", "{run:#}");
    let cp = read_json(&out.join("checkpoint.json"));
    assert!(cp.is_object());
}

#[test]
fn cmaes_end_to_end_and_downstream_commands() {
    let d = tmp();
    let out = tiny_run(d.path(), "cma", &[]);
    check_run_dir(&out, 2, 4, 18);
    let best_toml = std::fs::read_to_string(out.join("best.toml")).unwrap();
    assert!(best_toml.contains("magnetization"), "{best_toml}");
    let cfg = std::fs::read_to_string(out.join("config.resolved.toml")).unwrap();
    assert!(cfg.contains("algorithm = \"cmaes\""), "{cfg}");
    assert!(cfg.contains("duration_s = 0.01"), "{cfg}");
    // The solver table shows the σ0 and λ that ran (the top-level ones), not its own defaults.
    let cfg: toml::Table = cfg.parse().unwrap();
    assert_eq!(cfg["cmaes"]["sigma0"].as_float(), cfg["sigma0"].as_float());
    assert_eq!(cfg["cmaes"]["popsize"].as_integer(), Some(4));
    let run = read_json(&out.join("run.json"));
    assert_eq!(run["algorithm"], "cmaes");
    assert!(run["human_mm"].as_f64().is_some(), "{run:#}");
    // optimize searches in 2D by default (docs/model.md §7).
    assert_eq!(run["dim"], 2, "{run:#}");

    // simulate --design best.toml reproduces the best evaluation (same scenario, same design).
    let sum = simulate_best_2d(d.path(), &out, "sim_best");
    let g = read_csv(&out.join("generations.csv"));
    let best = *g.f64s("best_so_far_mm").last().unwrap();
    let f = sum["fitness_mm"].as_f64().unwrap();
    assert!(
        (f - best).abs() <= 1e-9 * best.abs().max(1.0),
        "simulate --design best.toml gives {f}, the run recorded {best}"
    );

    // report from a copy of the run directory alone.
    let copy = d.path().join("elsewhere").join("cma_copy");
    copy_dir(&out, &copy);
    let rep = d.path().join("rep");
    run_ok(d.path(), &["report", s(&copy), "--out", s(&rep)]);
    let html = std::fs::read_to_string(rep.join("report.html")).unwrap();
    assert!(
        html.contains("<html") || html.contains("<!DOCTYPE"),
        "not HTML"
    );
    let pngs: Vec<_> = std::fs::read_dir(&rep)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "png"))
        .collect();
    assert!(!pngs.is_empty(), "report wrote no PNG");
    for p in &pngs {
        assert!(
            std::fs::read(p).unwrap().starts_with(b"\x89PNG"),
            "{}",
            p.display()
        );
    }

    // verify in 3D, very short.
    let o = run_ok(
        d.path(),
        &[
            "verify",
            s(&out),
            "--dim",
            "3",
            "--top",
            "1",
            "--duration",
            "0.005",
        ],
    );
    let v = read_csv(&out.join("verify").join("verify.csv"));
    assert!(String::from_utf8_lossy(&o.stdout).contains("rank"));
    v.col("verify_fitness_mm");
    v.col("search_fitness_mm");
    // Rank 1 (the best design) and rank 0 (the human design).
    let ranks = v.f64s("rank");
    assert!(ranks.contains(&1.0) && ranks.contains(&0.0), "{ranks:?}");
    assert!(v.f64s("verify_fitness_mm").iter().all(|f| f.is_finite()));
    // Rank 1 is the run's best, with the fitness the search gave it.
    let r1 = ranks.iter().position(|r| *r == 1.0).unwrap();
    assert_eq!(v.f64s("search_fitness_mm")[r1], best);
    // Its 3D gait has x columns.
    let t = read_csv(&out.join("verify").join("rank1_trajectory.csv"));
    t.col("seg0_x_mm");
    assert_nonempty(&out.join("verify").join("verify.json"));
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        let dest = to.join(p.file_name().unwrap());
        if p.is_dir() {
            copy_dir(&p, &dest);
        } else {
            std::fs::copy(&p, &dest).unwrap();
        }
    }
}

#[test]
fn ga_end_to_end() {
    let d = tmp();
    let out = tiny_run(d.path(), "ga", &["--algorithm", "ga"]);
    let cfg = std::fs::read_to_string(out.join("config.resolved.toml")).unwrap();
    assert!(cfg.contains("algorithm = \"ga\""), "{cfg}");
    assert_nonempty(&out.join("generations.csv"));
    assert_nonempty(&out.join("best.toml"));
    let g = read_csv(&out.join("generations.csv"));
    assert_eq!(g.rows.len(), 2);
    // The GA re-evaluates only changed individuals, so generation 1 may hold fewer than 4.
    let ev = read_jsonl(&out.join("evaluations.jsonl"));
    assert!(ev.len() >= 4 && ev.len() <= 8, "{} evaluations", ev.len());
    let evals = g.f64s("evaluations");
    assert_eq!(*evals.last().unwrap() as usize, ev.len());
    let run = read_json(&out.join("run.json"));
    assert_eq!(run["algorithm"], "ga");
    assert_eq!(run["status"], "finished");
}

#[test]
fn several_samplings_are_recorded_for_every_evaluation_and_the_check() {
    let d = tmp();
    let sets = [
        "--preset",
        "thesis-code",
        "--set",
        "scenario.fitness.samplings=2",
    ];
    let out = tiny_run(d.path(), "two", &sets);
    for e in read_jsonl(&out.join("evaluations.jsonl")) {
        let each: Vec<f64> = e["sampling_fitness_mm"]
            .as_array()
            .unwrap_or_else(|| panic!("no sampling_fitness_mm: {e}"))
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(each.len(), 2, "{e}");
        assert_eq!(e["fitness_mm"].as_f64().unwrap(), (each[0] + each[1]) / 2.0);
    }
    // The human reference is scored the same way: its two samplings' mean.
    let human = read_json(&out.join("run.json"))["human_mm"]
        .as_f64()
        .unwrap();
    let sim = d.path().join("human");
    let mut args = sim2d("0.01", &["--preset", "thesis-code", "--design", "human"]);
    args.extend(["--set", "fitness.samplings=2", "-q", "--out", s(&sim)]);
    run_ok(d.path(), &args);
    let sum = read_json(&sim.join("summary.json"));
    assert_eq!(sum["fitness_over_samplings_mm"].as_f64().unwrap(), human);
    // `verify` scores over the run's samplings too, and gives each one.
    run_ok(
        d.path(),
        &["verify", s(&out), "--dim", "2", "--top", "1", "-q"],
    );
    let v = read_json(&out.join("verify/verify.json"));
    assert_eq!(
        v["designs"][0]["verify_sampling_fitness_mm"]
            .as_array()
            .map(Vec::len),
        Some(2),
        "{v:#}"
    );
    // verify.csv gives each sampling's fitness too, and their mean is the combined score.
    let c = read_csv(&out.join("verify").join("verify.csv"));
    let (first, second) = (
        c.f64s("verify_sampling0_fitness_mm"),
        c.f64s("verify_sampling1_fitness_mm"),
    );
    for (i, combined) in c.f64s("verify_fitness_mm").into_iter().enumerate() {
        assert_eq!(combined, (first[i] + second[i]) / 2.0, "row {}", i + 1);
    }
}

#[test]
fn sphere_with_target_reports_evaluations_to_target() {
    let d = tmp();
    let out = d.path().join("sphere");
    let o = run_ok(
        d.path(),
        &[
            "optimize",
            "--objective",
            "sphere:4",
            "--target",
            "1e-3",
            "--generations",
            "500",
            "-q",
            "--out",
            s(&out),
        ],
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("target reached after"),
        "stdout should report evaluations to target:\n{stdout}"
    );
    let run = read_json(&out.join("run.json"));
    let n = run["evaluations_to_target"]
        .as_u64()
        .unwrap_or_else(|| panic!("run.json lacks evaluations_to_target: {run:#}"));
    assert_eq!(run["stop_reason"], "target", "{run:#}");
    let g = read_csv(&out.join("generations.csv"));
    let evals = g.f64s("evaluations");
    assert_eq!(
        *evals.last().unwrap() as u64,
        n,
        "the run stops at the target"
    );
    // Minimisation: best_so_far is at or below the target at the end, above it before.
    let so_far = g.f64s("best_so_far_mm");
    assert!(*so_far.last().unwrap() <= 1e-3, "{so_far:?}");
    assert!(so_far[..so_far.len() - 1].iter().all(|f| *f > 1e-3));
    assert!(
        g.rows.len() < 500,
        "it stopped on the target, not the budget"
    );
    assert!(stdout.contains(&n.to_string()), "{stdout}");
    let ev = read_jsonl(&out.join("evaluations.jsonl"));
    assert_eq!(ev.len() as u64, n);
    assert_eq!(ev[0]["design"].as_array().unwrap().len(), 4);
}

#[test]
fn bench_prints_json_cases() {
    let d = tmp();
    let o = run_ok(d.path(), &["bench", "--scale", "0.01"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("bench output is not JSON: {e}\n{}", text(&o)));
    let cases = v["cases"].as_array().expect("cases array");
    assert!(!cases.is_empty());
    for c in cases {
        assert!(c["name"].is_string(), "{c}");
        for k in ["particles", "steps", "threads"] {
            assert!(c[k].as_u64().is_some_and(|n| n > 0), "{k}: {c}");
        }
        for k in ["wall_s", "particle_steps_per_s"] {
            assert!(c[k].as_f64().is_some_and(|x| x > 0.0), "{k}: {c}");
        }
    }
    let names: Vec<&str> = cases.iter().map(|c| c["name"].as_str().unwrap()).collect();
    assert!(names.iter().any(|n| n.contains("3d")), "{names:?}");
    assert!(names.iter().any(|n| n.contains("2d")), "{names:?}");
    assert!(v["cpus"].as_u64().is_some_and(|n| n > 0));
    // One whole evaluation (scaled: 1% of 0.2 s), so the walk counts and not only the drop.
    let e = &v["evaluation_2d"];
    assert_eq!(e["particles"].as_u64(), Some(288), "{e}");
    assert!(
        (e["sim_time_s"].as_f64().unwrap() - 0.002).abs() < 1e-5,
        "{e}"
    );
    assert!(
        e["evaluations_per_hour_all_cores"]
            .as_f64()
            .is_some_and(|x| x > 0.0),
        "{e}"
    );
}

#[test]
fn bench_rejects_a_bad_scale() {
    let d = tmp();
    let err = run_err(d.path(), &["bench", "--scale", "0"]);
    assert!(err.contains("--scale"), "{err}");
}

/// Bug: `--target -1000` is refused by the argument parser ("unexpected argument '-1' found");
/// a robot's fitness can be negative (penalties are −3 mm·s / t), so a negative target is
/// meaningful. Only `--target=-1000` works.
#[test]
fn issue_negative_target() {
    let d = tmp();
    let out = d.path().join("t");
    run_ok(
        d.path(),
        &[
            "optimize",
            "--objective",
            "sphere:2",
            "--generations",
            "3",
            "--target",
            "-1",
            "-q",
            "--out",
            s(&out),
        ],
    );
}

#[test]
fn robot_target_stops_the_run_when_reached() {
    // Maximisation: any fitness is ≥ −1e6, so the target is reached in generation 0.
    let d = tmp();
    let out = d.path().join("t");
    let o = run_ok(
        d.path(),
        &[
            "optimize",
            "--generations",
            "5",
            "--popsize",
            "4",
            "--workers",
            "2",
            "--set",
            "scenario.duration_s=0.005",
            "--target=-1e6",
            "-q",
            "--out",
            s(&out),
        ],
    );
    let g = read_csv(&out.join("generations.csv"));
    assert_eq!(g.rows.len(), 1, "{}", text(&o));
    let run = read_json(&out.join("run.json"));
    assert_eq!(run["stop_reason"], "target", "{run:#}");
    assert_eq!(run["evaluations_to_target"], 4, "{run:#}");
}

/// `verify` over the seeds of a study: one batch, each run's own verify/, and one simulation of the
/// human design shared by both (the same row in each). `--out` with several runs is refused.
#[test]
fn verify_several_runs_shares_the_human() {
    let d = tmp();
    let a = tiny_run(d.path(), "seed1", &["--seed", "1"]);
    let b = tiny_run(d.path(), "seed2", &["--seed", "2"]);
    let o = run_ok(
        d.path(),
        &[
            "verify",
            s(&a),
            s(&b),
            "--dim",
            "2",
            "--top",
            "2",
            "--duration",
            "0.005",
        ],
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("seed1") && stdout.contains("seed2"),
        "{stdout}"
    );
    let human = |run: &Path| {
        let v = read_csv(&run.join("verify").join("verify.csv"));
        assert_eq!(v.f64s("rank"), vec![1.0, 2.0, 0.0]);
        assert_nonempty(&run.join("verify").join("rank2_trajectory.csv"));
        assert_nonempty(&run.join("verify").join("human_trajectory.csv"));
        let (f, w) = (v.f64s("verify_fitness_mm"), v.f64s("wall_s"));
        (f[2], w[2])
    };
    // Bit-identical human rows, wall time included: one simulation, written twice.
    assert_eq!(human(&a), human(&b));
    let err = run_err(
        d.path(),
        &["verify", s(&a), s(&b), "--out", s(&d.path().join("v"))],
    );
    assert!(err.contains("--out"), "{err}");
}

/// A 3D check smaller than the pool shares the workers out: two simulations (the best and the
/// human design) on four workers run on two threads each, and verify.json says so; a 2D check
/// keeps one thread per simulation.
#[test]
fn verify_in_3d_shares_the_workers_among_a_small_batch() {
    let d = tmp();
    let run = tiny_run(d.path(), "seed1", &["--seed", "1"]);
    let check = |dim: &str, workers: &str| {
        run_ok(
            d.path(),
            &[
                "verify",
                s(&run),
                "--dim",
                dim,
                "--top",
                "1",
                "--duration",
                "0.001",
                "--workers",
                workers,
                "-q",
            ],
        );
        read_json(&run.join("verify").join("verify.json"))["threads_per_simulation"]
            .as_u64()
            .unwrap()
    };
    assert_eq!(check("3", "4"), 2);
    assert_eq!(check("3", "2"), 1);
    assert_eq!(check("2", "4"), 1);
}

/// A scenario key searched with the magnetization (`search_keys`): one more gene, a value in range
/// per candidate, the best's value in best.toml, which `simulate --design` applies (reproducing the
/// run's fitness) and `verify` records.
#[test]
fn field_frequency_searched_with_the_magnetization() {
    let d = tmp();
    let exp = write(
        d.path(),
        "cofield.toml",
        "[[search_keys]]\nkey = \"field.frequency_hz\"\nlower = 5.0\nupper = 30.0\n",
    );
    let out = tiny_run(d.path(), "cofield", &[s(&exp)]);
    check_run_dir(&out, 2, 4, 19);
    let run = read_json(&out.join("run.json"));
    assert!(
        run["label"]
            .as_str()
            .unwrap()
            .contains("field.frequency_hz"),
        "{run:#}"
    );
    let cfg = std::fs::read_to_string(out.join("config.resolved.toml")).unwrap();
    assert!(cfg.contains("search_keys"), "{cfg}");
    // The gene maps onto [5, 30] Hz; CMA-ES starts it at the scenario's own 10 Hz (gene -0.6).
    let genes: Vec<f64> = read_jsonl(&out.join("evaluations.jsonl"))
        .iter()
        .map(|e| e["design"][18].as_f64().unwrap())
        .collect();
    assert!(genes.iter().any(|g| (g + 0.6).abs() > 1e-6), "{genes:?}");
    let best: toml::Table = std::fs::read_to_string(out.join("best.toml"))
        .unwrap()
        .parse()
        .unwrap();
    let hz = best["settings"]["field.frequency_hz"].as_float().unwrap();
    assert!((5.0..=30.0).contains(&hz), "{best:#?}");
    let gene = best["vector"].as_array().unwrap()[18].as_float().unwrap();
    let expected = 5.0 + 12.5 * (gene + 1.0);
    assert!(
        gene.abs() > 1.0 || (hz - expected).abs() < 1e-9,
        "{hz} vs {expected}"
    );
    // The best's own field is recorded (six cycles at its frequency) and drawn by the report
    // beside the scenario's.
    let field = read_csv(&out.join("gait").join("best_field.csv"));
    let span = *field.f64s("t_s").last().unwrap();
    assert!((span - 6.0 / hz).abs() < 1e-3 * span, "{span} s at {hz} Hz");
    let rep = d.path().join("rep");
    run_ok(d.path(), &["report", s(&out), "--out", s(&rep)]);
    let html = std::fs::read_to_string(rep.join("report.html")).unwrap();
    assert!(
        html.contains("the best design's field"),
        "no best field figure"
    );
    assert!(
        std::fs::read_dir(&rep).unwrap().any(|e| e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .starts_with("field_best_")),
        "no field_best_ image"
    );

    // simulate --design best.toml runs at the design's frequency and reproduces the fitness.
    let sim = d.path().join("sim_best");
    let o = run_ok(
        d.path(),
        &sim2d(
            "0.01",
            &["--design", s(&out.join("best.toml")), "--out", s(&sim)],
        ),
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("field.frequency_hz="), "{stderr}");
    let g = read_csv(&out.join("generations.csv"));
    let run_best = *g.f64s("best_so_far_mm").last().unwrap();
    let f = read_json(&sim.join("summary.json"))["fitness_mm"]
        .as_f64()
        .unwrap();
    assert_eq!(f, run_best, "simulate --design best.toml vs the run's best");
    // simulate records the scenario it ran; simulating that file with the same magnetization
    // (given as plain values, which carry no settings) runs at the design's frequency again.
    let resolved: toml::Table = std::fs::read_to_string(sim.join("scenario.resolved.toml"))
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(resolved["field"]["frequency_hz"].as_float(), Some(hz));
    let values: Vec<String> = best["magnetization"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|m| {
            m.as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_float().unwrap().to_string())
        })
        .collect();
    let values = values.join(",");
    let again = d.path().join("sim_again");
    run_ok(
        d.path(),
        &[
            "simulate",
            s(&sim.join("scenario.resolved.toml")),
            "--design",
            &values,
            "-q",
            "--out",
            s(&again),
        ],
    );
    let f2 = read_json(&again.join("summary.json"))["fitness_mm"].as_f64();
    assert_eq!(f2, Some(run_best), "simulate of scenario.resolved.toml");

    // verify records the design's frequency beside its fitness.
    run_ok(
        d.path(),
        &[
            "verify",
            s(&out),
            "--dim",
            "2",
            "--top",
            "1",
            "--duration",
            "0.01",
        ],
    );
    let v = read_json(&out.join("verify").join("verify.json"));
    let rank1 = &v["designs"][0];
    assert_eq!(rank1["rank"], 1, "{v:#}");
    assert_eq!(rank1["settings"]["field.frequency_hz"].as_f64(), Some(hz));
    assert_eq!(rank1["verify_fitness_mm"].as_f64(), Some(run_best));
    // verify.csv carries it too, as a column named by the key; the human design leaves it empty.
    let c = read_csv(&out.join("verify").join("verify.csv"));
    let col = c.col("field.frequency_hz");
    let rank = c.col("rank");
    let by_rank = |r: &str| c.rows.iter().find(|row| row[rank] == r).unwrap()[col].clone();
    assert_eq!(by_rank("1").parse::<f64>().ok(), Some(hz), "{:?}", c.rows);
    assert_eq!(by_rank("0"), "", "{:?}", c.rows);

    // simulate --evaluation GEN:INDEX decodes any evaluation of the run by its encoding, the
    // frequency gene included, and reproduces the fitness evaluations.jsonl recorded for it.
    for e in read_jsonl(&out.join("evaluations.jsonl")).iter().take(3) {
        let (g, i) = (
            e["generation"].as_u64().unwrap(),
            e["index"].as_u64().unwrap(),
        );
        let sim = d.path().join(format!("sim_eval_{g}_{i}"));
        let which = format!("{g}:{i}");
        run_ok(
            d.path(),
            &[
                "simulate",
                "--run",
                s(&out),
                "--evaluation",
                &which,
                "-q",
                "--out",
                s(&sim),
            ],
        );
        let sum = read_json(&sim.join("summary.json"));
        assert_eq!(sum["fitness_mm"], e["fitness_mm"], "{which}: {sum:#}");
        let label = format!("generation {g} index {i}");
        assert!(sum["design"].as_str().unwrap().ends_with(&label), "{sum:#}");
        let resolved: toml::Table = std::fs::read_to_string(sim.join("scenario.resolved.toml"))
            .unwrap()
            .parse()
            .unwrap();
        // A gene beyond [-1, 1] folds back into the range (design.rs); one inside maps linearly.
        let gene = e["design"][18].as_f64().unwrap();
        let f = resolved["field"]["frequency_hz"].as_float().unwrap();
        assert!((5.0..=30.0).contains(&f), "{which}: {f} Hz");
        assert!(
            gene.abs() > 1.0 || (f - (5.0 + 12.5 * (gene + 1.0))).abs() < 1e-9,
            "{which}: {f} Hz"
        );
    }
    // An evaluation the run does not have, and one named without its run or beside a design.
    let err = run_err(
        d.path(),
        &["simulate", "--run", s(&out), "--evaluation", "999:0", "-q"],
    );
    assert_contains_all(
        &err,
        &[
            "--evaluation",
            "999:0",
            "evaluations.jsonl",
            "generations 0 to",
        ],
    );
    let err = run_err(d.path(), &["simulate", "--evaluation", "0:0", "-q"]);
    assert_contains_all(&err, &["--run"]);
    let err = run_err(
        d.path(),
        &[
            "simulate",
            "--run",
            s(&out),
            "--evaluation",
            "0:0",
            "--design",
            "human",
            "-q",
        ],
    );
    assert_contains_all(&err, &["--evaluation", "--design"]);
    let err = run_err(
        d.path(),
        &["simulate", "--run", s(&out), "--evaluation", "0-0", "-q"],
    );
    assert_contains_all(&err, &["GEN:INDEX", "0-0"]);
}

/// `simulate --run RUN_DIR` simulates in the run's own scenario (here the published code's
/// preset at 15 Hz, which the built-in walker is not) and its best design, so it reproduces the
/// run's best fitness; `--design human` swaps the design only. Without the run's scenario the
/// same design scores otherwise.
#[test]
fn simulate_run_uses_the_run_scenario_and_best_design() {
    let d = tmp();
    let out = tiny_run(
        d.path(),
        "code15",
        &[
            "--preset",
            "thesis-code",
            "--set",
            "scenario.field.frequency_hz=15",
        ],
    );
    let best = *read_csv(&out.join("generations.csv"))
        .f64s("best_so_far_mm")
        .last()
        .unwrap();
    let sim = d.path().join("sim_run");
    run_ok(
        d.path(),
        &["simulate", "--run", s(&out), "-q", "--out", s(&sim)],
    );
    let sum = read_json(&sim.join("summary.json"));
    assert_eq!(sum["fitness_mm"].as_f64().unwrap(), best, "{sum:#}");
    let resolved = std::fs::read_to_string(sim.join("scenario.resolved.toml")).unwrap();
    assert!(resolved.contains("frequency_hz = 15.0"), "{resolved}");
    assert!(resolved.contains("dim = 2"), "{resolved}");

    // The built-in walker at the same dimension and duration scores the same design otherwise.
    assert_ne!(
        simulate_best_2d(d.path(), &out, "sim_plain")["fitness_mm"],
        sum["fitness_mm"]
    );

    let human = d.path().join("sim_human");
    run_ok(
        d.path(),
        &[
            "simulate",
            "--run",
            s(&out),
            "--design",
            "human",
            "-q",
            "--out",
            s(&human),
        ],
    );
    let h = std::fs::read_to_string(human.join("scenario.resolved.toml")).unwrap();
    assert_eq!(
        h, resolved,
        "the human design is simulated in the run's scenario"
    );

    let err = run_err(
        d.path(),
        &["simulate", "--run", s(&out), "--preset", "thesis", "-q"],
    );
    assert_contains_all(&err, &["--run", "--preset"]);
    let err = run_err(
        d.path(),
        &[
            "simulate",
            "--run",
            s(d.path()),
            "-q",
            "--out",
            s(&d.path().join("x")),
        ],
    );
    assert_contains_all(
        &err,
        &[s(d.path()), "not a run directory", "config.resolved.toml"],
    );
}
