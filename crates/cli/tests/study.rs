//! `magevo study`: the real binary on tiny studies in a temporary folder. A run interrupted by
//! `--max-wall` resumes to exactly what one uninterrupted `magevo optimize` with the same
//! arguments gives; `--status` tells each run's and check's state; the checks run once, after
//! their runs; two processes on one study never take the same run and together finish it; a run
//! another process holds is skipped; a failed check is recorded and the study goes on; a second
//! call on a finished study does nothing; a check by the confirmed ranking takes best.toml.

mod common;
use common::*;
use std::path::Path;

/// Two seeds of a tiny robot search (`gens` generations of 4), checked in 2D and simulated for
/// twice the window.
fn robot_study(seeds: &[u64], gens: u64) -> String {
    format!(
        r#"results = "res"

[[run]]
study = "walker"
preset = "thesis"
seeds = {seeds:?}
sets = ["generations={gens}", "popsize=4", "scenario.duration_s=0.002"]
label = "tiny"

[verify]
dim = 2
top = 1
sets = ["duration_s=0.002"]

[[simulate]]
folder = "long-4ms"
scenario = "run"
duration_s = 0.004
table = "long-4ms.csv"
table_at_s = [0.002, 0.004]
"#
    )
}

fn write_study(dir: &Path, text: &str) {
    std::fs::write(dir.join("study.toml"), text).unwrap();
}

fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A log's lines without their wall times, which differ between equal runs.
fn without_wall(path: &Path) -> Vec<String> {
    magevo_format::without_wall_times(&std::fs::read_to_string(path).unwrap())
}

#[test]
fn an_interrupted_study_resumes_to_what_optimize_gives_and_its_checks_run_once() {
    let d = tmp();
    write_study(d.path(), &robot_study(&[1, 2], 6));
    // A wall limit shorter than one run: seed 1 stops resumably, seed 2 is not started.
    let o = run_ok(
        d.path(),
        &["study", "study.toml", "--max-wall", "0.3", "--workers", "2"],
    );
    let out = stdout(&o);
    assert!(out.contains("start  res/walker/seed1"), "{}", text(&o));
    assert!(out.contains("wall limit reached"), "{}", text(&o));
    assert!(!d.path().join("res/walker/seed2").exists(), "{}", text(&o));
    let run_json = read_json(&d.path().join("res/walker/seed1/run.json"));
    assert_eq!(run_json["status"], "interrupted", "{run_json:#}");
    let status = stdout(&run_ok(d.path(), &["study", "study.toml", "--status"]));
    let line = |name: &str| {
        status
            .lines()
            .find(|l| l.starts_with(name))
            .unwrap_or_else(|| panic!("no line for {name} in:\n{status}"))
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" ")
    };
    assert!(
        line("walker/seed1").contains("interrupted at generation "),
        "{status}"
    );
    assert!(line("walker/seed1").contains(" of 6"), "{status}");
    assert_eq!(line("walker/seed2"), "walker/seed2 not started", "{status}");
    assert_eq!(
        line("check verify walker"),
        "check verify walker waits for 2 runs to finish"
    );
    assert!(
        status.contains("0 of 2 runs finished, 1 started and not finished"),
        "{status}"
    );
    assert!(status.contains("time left: "), "{status}");

    // The rest: seed 1 resumed, seed 2 started, then the checks, each once.
    let o = run_ok(d.path(), &["study", "study.toml", "--workers", "2"]);
    let out = stdout(&o);
    assert!(out.contains("resume res/walker/seed1"), "{}", text(&o));
    assert!(out.contains("start  res/walker/seed2"), "{}", text(&o));
    assert_eq!(
        out.matches("check  verify walker").count(),
        1,
        "{}",
        text(&o)
    );
    assert_eq!(
        out.matches("check  long-4ms walker").count(),
        1,
        "{}",
        text(&o)
    );
    for seed in [1, 2] {
        let v = read_json(
            &d.path()
                .join(format!("res/walker/seed{seed}/verify/verify.json")),
        );
        assert_eq!(v["designs"].as_array().unwrap().len(), 2, "{v:#}");
    }
    let table = read_csv(&d.path().join("res/long-4ms.csv"));
    assert_eq!(table.rows.len(), 1);
    assert_eq!(table.header[2], "best_mm_0.002s");
    let state = read_json(&d.path().join("res/study-state.json"));
    assert_eq!(
        state["checks"]["verify walker"]["status"], "done",
        "{state:#}"
    );
    assert_eq!(
        state["checks"]["long-4ms walker"]["status"], "done",
        "{state:#}"
    );

    // The same run by `magevo optimize`, uninterrupted: the same evaluations, to the bit.
    run_ok(
        d.path(),
        &[
            "optimize",
            "--preset",
            "thesis",
            "--seed",
            "1",
            "--set",
            "generations=6",
            "--set",
            "popsize=4",
            "--set",
            "scenario.duration_s=0.002",
            "--set",
            "label=\"tiny\"",
            "--out",
            "ref",
            "-q",
            "--workers",
            "2",
        ],
    );
    for f in ["evaluations.jsonl", "generations.csv"] {
        assert_eq!(
            without_wall(&d.path().join("res/walker/seed1").join(f)),
            without_wall(&d.path().join("ref").join(f)),
            "{f}"
        );
    }

    // A finished study: nothing to do, nothing written.
    let before = std::fs::read(d.path().join("res/study-state.json")).unwrap();
    let o = run_ok(d.path(), &["study", "study.toml"]);
    assert!(stdout(&o).contains("nothing to do"), "{}", text(&o));
    assert_eq!(
        std::fs::read(d.path().join("res/study-state.json")).unwrap(),
        before
    );
    let status = stdout(&run_ok(d.path(), &["study", "study.toml", "--status"]));
    assert!(status.contains("2 of 2 runs finished"), "{status}");
    assert!(status.contains("time left: none"), "{status}");
}

#[test]
fn two_processes_share_a_study_and_never_take_the_same_run() {
    let d = tmp();
    write_study(d.path(), &robot_study(&[1, 2, 3, 4], 3));
    let spawn = || {
        cmd(d.path(), &["study", "study.toml", "--workers", "1"])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn(), spawn());
    let outs: Vec<_> = [a, b].map(|c| c.wait_with_output().unwrap()).into();
    let mut all = String::new();
    for o in &outs {
        assert!(o.status.success(), "{}", text(o));
        all.push_str(&stdout(o));
    }
    for seed in 1..=4 {
        let started = all
            .matches(&format!("start  res/walker/seed{seed}\n"))
            .count();
        assert_eq!(started, 1, "seed {seed} started {started} times:\n{all}");
        // Each evaluation once: 3 generations of 4.
        let evals = std::fs::read_to_string(
            d.path()
                .join(format!("res/walker/seed{seed}/evaluations.jsonl")),
        )
        .unwrap();
        assert_eq!(evals.lines().count(), 12, "seed {seed}");
        let info = read_json(&d.path().join(format!("res/walker/seed{seed}/run.json")));
        assert_eq!(info["status"], "finished");
    }
    assert_eq!(all.matches("check  verify walker").count(), 1, "{all}");
    assert_eq!(all.matches("check  long-4ms walker").count(), 1, "{all}");
}

#[test]
fn a_held_run_is_skipped_and_a_failed_check_is_recorded() {
    let d = tmp();
    // A test-function study first (its 2D check fails: no robot), then a robot study.
    let text_file = format!(
        r#"[[run]]
study = "sphere"
seeds = [1]
sets = ['objective="sphere:3"', "generations=2", "popsize=4"]

{}"#,
        robot_study(&[1], 2).replace("results = \"res\"\n", "")
    );
    write_study(d.path(), &text_file);
    // Another process holds walker/seed1 (its study lock).
    let held =
        magevo_run::lock::acquire_beside(&d.path().join("walker/seed1"), "test", false).unwrap();
    let o = run(d.path(), &["study", "study.toml"]);
    assert!(
        !o.status.success(),
        "a failed check must say so\n{}",
        text(&o)
    );
    let out = stdout(&o);
    assert!(out.contains("failed verify sphere"), "{}", text(&o));
    assert!(
        out.contains("skip   walker/seed1: held by test"),
        "{}",
        text(&o)
    );
    let status = stdout(&run_ok(d.path(), &["study", "study.toml", "--status"]));
    let host = magevo_run::lock::host_name();
    assert!(
        status.contains(&format!("held by {host}:{}", std::process::id())),
        "{status}"
    );
    assert!(status.contains("failed before: "), "{status}");
    assert!(
        status.contains("waits for 1 run to finish"),
        "one run, in the singular: {status}"
    );
    let state = read_json(&d.path().join("study-state.json"));
    let rec = &state["checks"]["verify sphere"];
    assert_eq!(rec["status"], "failed", "{state:#}");
    assert!(!rec["reason"].as_str().unwrap().is_empty(), "{state:#}");
    drop(held);
    // Let go: the next call takes it (the sphere check is tried again and fails again).
    let o = run(d.path(), &["study", "study.toml"]);
    assert!(stdout(&o).contains("start  walker/seed1"), "{}", text(&o));
    let info = read_json(&d.path().join("walker/seed1/run.json"));
    assert_eq!(info["status"], "finished");
}

#[test]
fn a_bad_study_file_is_refused_naming_the_key() {
    let d = tmp();
    for (body, expect) in [
        ("[[run]]\nstudy = \"a\"\nseeds = [1]\nseed = 2\n", "unknown field `seed`"),
        ("[[run]]\nstudy = \"../a\"\nseeds = [1]\n", "run[0].study"),
        ("[[run]]\nstudy = \"a\"\nseeds = []\n", "run[0].seeds"),
        ("[[run]]\nstudy = \"a\"\nseeds = [1, 1]\n", "run[0].seeds"),
        ("[[run]]\nstudy = \"a\"\nseeds = [1]\nexperiment = \"nowhere.toml\"\n", "run[0].experiment"),
        (
            "[[run]]\nstudy = \"a\"\nseeds = [1]\n[[simulate]]\nfolder = \"x\"\nduration_s = 1.0\n",
            "simulate[0].folder",
        ),
        (
            "[[run]]\nstudy = \"a\"\nseeds = [1]\n[[simulate]]\nfolder = \"long-x\"\nstudy = \"b\"\nduration_s = 1.0\n",
            "simulate[0].study",
        ),
        (
            "[[run]]\nstudy = \"a\"\nseeds = [1]\n[[simulate]]\nfolder = \"long-x\"\nduration_s = 0.0\n",
            "simulate[0].duration_s",
        ),
        (
            "[[run]]\nstudy = \"a\"\nseeds = [1]\n[verify]\nrank = \"best\"\n",
            "unknown rank \"best\": search or confirmed",
        ),
    ] {
        write_study(d.path(), body);
        let e = run_err(d.path(), &["study", "study.toml"]);
        assert!(e.contains("study.toml") && e.contains(expect), "{body}\n{e}");
    }
    let e = run_err(d.path(), &["study", "nowhere.toml"]);
    assert!(e.contains("nowhere.toml"), "{e}");
    write_study(d.path(), "[[run]]\nstudy = \"a\"\nseeds = [1]\n");
    let e = run_err(d.path(), &["study", "study.toml", "--max-wall", "-1"]);
    assert!(e.contains("--max-wall"), "{e}");
}

/// Regression: `--status` read a multi-objective run's generations.csv as a single-objective one,
/// failed, and said "generation 0, best none" of a run in progress or finished; the line of a
/// finished run said "best none" where it has a front.
#[test]
fn status_tells_a_multi_objective_run_by_its_front() {
    let d = tmp();
    write_study(
        d.path(),
        r#"[[run]]
study = "zdt"
algorithm = "nsga2"
seeds = [1]
sets = ['objective="zdt1:6"', "generations=3", "popsize=8"]
"#,
    );
    let ran = stdout(&run_ok(d.path(), &["study", "study.toml"]));
    assert!(
        ran.contains("24 evaluations (0 failed), front in "),
        "{ran}"
    );
    let status = stdout(&run_ok(d.path(), &["study", "study.toml", "--status"]));
    let front = magevo_format::read_mo_generations(&d.path().join("zdt/seed1/generations.csv"))
        .unwrap()
        .pop()
        .unwrap();
    let hv = front.hypervolume.expect("zdt1 has a reference point");
    assert!(
        status.contains(&format!(
            "finished after 3 generations, best a front of {} designs, hypervolume {hv:.4}",
            front.front_size
        )),
        "{status}"
    );
}

/// `[verify] rank = "confirmed"` reaches the check: a multi-fidelity run's study check takes
/// best.toml's design (the best confirmed), not the search's best, and says so in verify.json.
#[test]
fn a_study_check_by_the_confirmed_ranking_takes_best_toml() {
    let d = tmp();
    write_study(
        d.path(),
        r#"[[run]]
study = "screened"
preset = "thesis"
seeds = [2]
sets = [
  "generations=4",
  "popsize=4",
  "scenario.duration_s=0.003",
  'multi_fidelity={ dim = 2, top = 2, radius = 0.0, scenario = { fitness = { robust = { perturbations = 2, angle_deg = 30.0, aggregate = "worst" } } } }',
]

[verify]
dim = 2
top = 1
rank = "confirmed"
sets = ["duration_s=0.003"]
"#,
    );
    run_ok(d.path(), &["study", "study.toml", "--workers", "2"]);
    let run = d.path().join("screened/seed2");
    let best = magevo_format::read_design(&run.join("best.toml")).unwrap();
    let low = magevo_format::read_design(&run.join("best-low.toml")).unwrap();
    assert_ne!(
        best.magnetization, low.magnetization,
        "the two fidelities should prefer different designs here"
    );
    let v = read_json(&run.join("verify/verify.json"));
    assert_eq!(v["rank"], "confirmed", "{v:#}");
    let first = v["designs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["rank"] == 1)
        .unwrap();
    let m: Vec<[f64; 2]> = serde_json::from_value(first["magnetization"].clone()).unwrap();
    assert_eq!(m, best.magnetization, "{v:#}");
}
