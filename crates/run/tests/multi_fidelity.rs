//! Multi-fidelity runs (`[multi_fidelity]`, docs/multi-fidelity.md) on a tiny robot: searched in
//! 2D for a few steps, confirmed in 3D for fewer. An interrupted and resumed run gives the same
//! files as one never stopped, on other worker counts; each confirmation is recorded once, and
//! best.toml is the best confirmed design. A single-fidelity run's files keep their old form.

use magevo_format::GenerationRow;
use magevo_run::checkpoint::Checkpoint;
use magevo_run::optimize::{Quiet, RunObserver, RunSummary};
use magevo_run::{optimize, Experiment, ExperimentOverrides, LocalExecutor, OptimizeOptions};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The tiny robot, searched in 2D and confirmed in 3D for a third of its steps; a wide radius, so
/// that any shortfall in 3D corrects every later candidate and the correction's path is run.
fn experiment(generations: u64, extra: &[&str]) -> Experiment {
    let mut sets: Vec<String> = [
        "scenario.duration_s=0.003",
        "multi_fidelity.top=1",
        "multi_fidelity.radius=100.0",
        "multi_fidelity.scenario={ duration_s = 0.001 }",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    sets.extend(extra.iter().map(|s| s.to_string()));
    let o = ExperimentOverrides {
        seed: Some(3),
        generations: Some(generations),
        popsize: Some(4),
        sets,
        ..Default::default()
    };
    Experiment::load(None, None, &o).unwrap()
}

/// Cancels the run once generation `after` is recorded (as Ctrl-C would).
struct StopAfter {
    after: u64,
    cancel: Arc<AtomicBool>,
}

impl RunObserver for StopAfter {
    fn on_generation(&mut self, row: &GenerationRow) {
        if row.generation == self.after {
            self.cancel.store(true, Ordering::Relaxed);
        }
    }
}

fn run(
    exp: &Experiment,
    dir: &Path,
    resume: bool,
    workers: usize,
    stop_after: Option<u64>,
) -> RunSummary {
    let ex = LocalExecutor::new(workers).unwrap();
    let cancel = Arc::new(AtomicBool::new(false));
    let opts = OptimizeOptions {
        out: dir.to_path_buf(),
        resume,
        cancel: cancel.clone(),
        ..Default::default()
    };
    match stop_after {
        Some(after) => optimize(exp, &ex, &opts, &mut StopAfter { after, cancel }),
        None => optimize(exp, &ex, &opts, &mut Quiet),
    }
    .unwrap()
}

/// Records what each generation's start announces.
#[derive(Default)]
struct Starts(Vec<(u64, usize, usize)>);

impl RunObserver for Starts {
    fn on_generation_start(&mut self, generation: u64, candidates: usize, confirmations: usize) {
        self.0.push((generation, candidates, confirmations));
    }
}

/// The progress message names the confirmations that share a generation's batch: none with the
/// first generation, then the previous generation's `top`.
#[test]
fn a_generation_start_announces_the_confirmations_in_its_batch() {
    let tmp = tempfile::tempdir().unwrap();
    let ex = LocalExecutor::new(2).unwrap();
    let opts = OptimizeOptions {
        out: tmp.path().join("run"),
        ..Default::default()
    };
    let mut starts = Starts::default();
    optimize(&experiment(3, &[]), &ex, &opts, &mut starts).unwrap();
    assert_eq!(starts.0, vec![(0, 4, 0), (1, 4, 1), (2, 4, 1)]);
}

/// A log's lines without their wall times, which differ between equal runs.
fn without_wall(path: &Path) -> Vec<String> {
    magevo_format::without_wall_times(&std::fs::read_to_string(path).unwrap())
}

fn without_source(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with("source"))
        .map(str::to_string)
        .collect()
}

#[test]
fn an_interrupted_multi_fidelity_run_resumes_to_the_same_files() {
    let tmp = tempfile::tempdir().unwrap();
    let (straight, stopped) = (tmp.path().join("straight"), tmp.path().join("stopped"));
    let exp = experiment(3, &[]);
    let summary = run(&exp, &straight, false, 2, None);
    // Stopped after generation 1 (its choice pending), resumed on another number of workers.
    run(&exp, &stopped, false, 1, Some(1));
    let cp = Checkpoint::load(&stopped.join("checkpoint.json")).unwrap();
    assert_eq!(cp.generations_done, 2);
    assert_eq!(cp.multi_fidelity.as_ref().unwrap().pending.len(), 1);
    let resumed = magevo_run::optimize::resolved_experiment(&stopped).unwrap();
    run(&resumed, &stopped, true, 3, None);
    for file in ["generations.csv", "evaluations.jsonl"] {
        assert_eq!(
            without_wall(&straight.join(file)),
            without_wall(&stopped.join(file)),
            "{file} differs after resume"
        );
    }
    for file in ["best.toml", "best-low.toml"] {
        assert_eq!(
            without_source(&straight.join(file)),
            without_source(&stopped.join(file)),
            "{file} differs after resume"
        );
    }
    let a = Checkpoint::load(&straight.join("checkpoint.json")).unwrap();
    let b = Checkpoint::load(&stopped.join("checkpoint.json")).unwrap();
    assert_eq!(a.multi_fidelity, b.multi_fidelity);
    assert_eq!(a.solver, b.solver);

    // Three generations, top = 1: generations 0 and 1 confirmed with the next batch, generation
    // 2's after the last; each design once, each the best told design of its generation.
    let log = magevo_format::read_evaluations(&straight.join("evaluations.jsonl")).unwrap();
    let (high, low): (Vec<_>, Vec<_>) = log.records.iter().partition(|r| r.is_high_fidelity());
    assert_eq!((low.len(), high.len()), (12, 3));
    assert!(low.iter().all(|r| r.fidelity.as_deref() == Some("low")));
    for (g, h) in high.iter().enumerate() {
        assert_eq!(h.generation, g as u64);
        let twin = low
            .iter()
            .find(|r| r.generation == h.generation && r.index == h.index)
            .unwrap();
        assert_eq!(twin.design, h.design);
        assert_eq!(high.iter().filter(|o| o.design == h.design).count(), 1);
    }
    // The confirmation of generation g is recorded after generation g + 1's search.
    let lines: Vec<String> = without_wall(&straight.join("evaluations.jsonl"));
    assert!([8, 13, 14].iter().all(|&i| lines[i].contains("\"high\"")));
    let confirmed_best = high
        .iter()
        .filter(|r| r.error.is_none() && r.fitness_mm.is_finite())
        .map(|r| r.fitness_mm)
        .fold(f64::NEG_INFINITY, f64::max);
    let best = magevo_format::read_design(&straight.join("best.toml")).unwrap();
    assert_eq!(best.fitness_mm, Some(confirmed_best));
    // What the run reports as its outcome is the confirmed best, not the search's.
    assert_eq!(summary.best_confirmed, Some(confirmed_best));
    let low_best = low
        .iter()
        .map(|r| r.fitness_mm)
        .fold(f64::NEG_INFINITY, f64::max);
    let best_low = magevo_format::read_design(&straight.join("best-low.toml")).unwrap();
    assert_eq!(best_low.fitness_mm, Some(low_best));
    // The 3D gait of the confirmed best, the 2D gait of the search's best.
    let gait = magevo_format::read_trajectory(&straight.join("gait/best_trajectory.csv")).unwrap();
    assert_eq!(gait.dim, 3);
    let gait =
        magevo_format::read_trajectory(&straight.join("gait/best_low_trajectory.csv")).unwrap();
    assert_eq!(gait.dim, 2);
    let cells = magevo_format::read_high_fidelity_columns(&straight.join("generations.csv"))
        .unwrap()
        .unwrap();
    // Generation 0 has nothing confirmed yet; generation 2 has applied generation 1's choice.
    assert_eq!(
        cells.iter().map(|c| c.high_evaluations).collect::<Vec<_>>(),
        [0, 1, 2]
    );
    let info = magevo_format::read_run_info(&straight.join("run.json")).unwrap();
    assert_eq!(info.extra["high_evaluations"], 3);
    assert_eq!(info.extra["high_fidelity_dim"], 3);
}

#[test]
fn a_single_fidelity_run_writes_no_multi_fidelity_fields() {
    let tmp = tempfile::tempdir().unwrap();
    let o = ExperimentOverrides {
        generations: Some(2),
        popsize: Some(4),
        objective: Some("sphere:3".into()),
        ..Default::default()
    };
    let exp = Experiment::load(None, None, &o).unwrap();
    assert!(!exp.to_toml().contains("multi_fidelity"));
    run(&exp, tmp.path(), false, 1, None);
    let text = std::fs::read_to_string(tmp.path().join("evaluations.jsonl")).unwrap();
    assert!(!text.contains("fidelity") && !text.contains("correction_mm"));
    let csv = std::fs::read_to_string(tmp.path().join("generations.csv")).unwrap();
    assert_eq!(
        csv.lines().next(),
        Some(GenerationRow::csv_header().as_str())
    );
    let cp = std::fs::read_to_string(tmp.path().join("checkpoint.json")).unwrap();
    assert!(!cp.contains("multi_fidelity"));
    assert!(!tmp.path().join("best-low.toml").exists());
}

#[test]
fn bad_multi_fidelity_keys_are_refused_by_name() {
    let load = |sets: &[&str], objective: Option<&str>| {
        let o = ExperimentOverrides {
            sets: sets.iter().map(|s| s.to_string()).collect(),
            objective: objective.map(str::to_string),
            ..Default::default()
        };
        Experiment::load(None, None, &o).unwrap_err().to_string()
    };
    for (sets, objective, names) in [
        (&["multi_fidelity.top=0"][..], None, "multi_fidelity.top"),
        (&["multi_fidelity.top=13"][..], None, "multi_fidelity.top"),
        (
            &["multi_fidelity.every=0"][..],
            None,
            "multi_fidelity.every",
        ),
        (
            &["multi_fidelity.radius=-1.0"][..],
            None,
            "multi_fidelity.radius",
        ),
        (&["multi_fidelity.dim=4"][..], None, "multi_fidelity.dim"),
        (
            &["multi_fidelity.preset=\"fine\""][..],
            None,
            "multi_fidelity.preset",
        ),
        (&["multi_fidelity.colour=1"][..], None, "colour"),
        (
            &["multi_fidelity.scenario={ duration_s = -1.0 }"][..],
            None,
            "multi_fidelity.scenario",
        ),
        (
            &["multi_fidelity.scenario={ robot = { segments = 5 } }"][..],
            None,
            "multi_fidelity.scenario",
        ),
        (
            &["multi_fidelity.top=1"][..],
            Some("sphere:3"),
            "multi_fidelity",
        ),
        (
            &["multi_fidelity.top=1", "algorithm=\"nsga2\""][..],
            Some("zdt1:5"),
            "a single-objective search",
        ),
    ] {
        let e = load(sets, objective);
        assert!(e.contains(names), "{sets:?}: {e}");
    }
}

/// `multi_fidelity.preset` lays the preset's scenario keys over the search's, under
/// `multi_fidelity.scenario`, and leaves the search's own scenario alone.
#[test]
fn the_high_fidelity_takes_its_preset_then_its_scenario_keys() {
    let exp = experiment(
        1,
        &[
            "multi_fidelity.preset=\"accurate\"",
            "multi_fidelity.scenario={ boundary = { floor = { rule = \"friction\", mu = 0.5 } } }",
        ],
    );
    let low = &exp.scenario.as_ref().unwrap().config;
    let high = &exp.high_fidelity.as_ref().unwrap().config;
    assert_eq!((low.dim, high.dim), (2, 3));
    let resolved = |c: &magevo_scenario::ScenarioConfig, key: &str| {
        let t = toml::Table::try_from(c).unwrap();
        key.split('.')
            .try_fold(&toml::Value::Table(t.clone()), |v, k| v.get(k))
            .cloned()
    };
    let rows = "sampling.per_cell_per_axis";
    assert_eq!(resolved(high, rows).unwrap().to_string(), "[2, 2, 8]");
    assert_ne!(resolved(low, rows), resolved(high, rows));
    assert_eq!(
        resolved(high, "fitness.check_final_step")
            .unwrap()
            .as_bool(),
        Some(true)
    );
    assert_eq!(
        resolved(high, "boundary.floor.mu").unwrap().as_float(),
        Some(0.5),
        "multi_fidelity.scenario comes after the preset"
    );
    assert_eq!(
        resolved(low, "boundary.floor.rule").unwrap().as_str(),
        Some("stick")
    );
}

/// The batch a cluster worker rebuilds from its description gives the same bits at both
/// fidelities.
#[test]
fn a_described_batch_rebuilds_to_the_same_results() {
    use magevo_run::problem::{FidelityBatch, Problem, ProblemDescription};
    let exp = experiment(1, &[]);
    let low = magevo_run::optimize::problem_of(&exp).unwrap();
    let high = magevo_run::multi_fidelity::high_problem(&exp).unwrap();
    let batch = FidelityBatch {
        low: low.as_ref(),
        high: &high,
    };
    let json = batch.describe().unwrap().to_json();
    let rebuilt = ProblemDescription::from_json(&json)
        .unwrap()
        .build()
        .unwrap();
    let x: Vec<f64> = (0..18).map(|i| (i as f64 * 0.37).sin()).collect();
    let cancel = AtomicBool::new(false);
    for tag in [false, true] {
        let job = FidelityBatch::job(&x, tag);
        let (mut a, mut b) = (
            batch.evaluate(&job, &cancel),
            rebuilt.evaluate(&job, &cancel),
        );
        (a.wall_s, b.wall_s) = (0.0, 0.0);
        assert_eq!(a, b);
        assert!(!a.failed(), "{a:?}");
    }
    let bad = batch.evaluate(&[7.0], &cancel);
    assert!(bad.failed());
}
