//! `magevo study --status`: each run's state (finished, stopped at generation g of G, not started,
//! held by host:pid), each check's state, and the time left: the runs' at their studies' measured
//! seconds per generation (or, for a study none of whose runs has done a generation, at the rate
//! of the runs with its preset and algorithm, per simulated second), the checks' at the measured
//! cost of the checks before them (see [`super::checks::Check::estimate_s`]).

use super::checks::{self, checks_of, Readiness};
use super::file::{Study, StudyRun};
use super::passes;
use crate::error::RunError;
use crate::experiment::{Experiment, ExperimentOverrides};
use crate::lock::{beside, holder_now, Holder, LOCK_FILE};
use magevo_format::RunInfo;
use std::collections::BTreeMap;
use std::path::Path;

/// What `--status` knows of one run.
struct RunView {
    /// (preset/algorithm, simulated seconds), when the experiment can be read.
    kind: Option<(String, f64)>,
    /// Generations done and their wall time over all sessions, s.
    done: u64,
    wall_s: f64,
    /// The generation budget, when known.
    budget: Option<u64>,
    finished: bool,
    /// Whether it has a run.json.
    started: bool,
}

/// Who holds a run or a check now: the study's lock beside it, or the directory's own.
fn holder(target: &std::path::Path) -> Option<Holder> {
    holder_now(&beside(target)).or_else(|| holder_now(&target.join(LOCK_FILE)))
}

fn held(target: &std::path::Path) -> String {
    holder(target).map_or_else(String::new, |h| {
        format!(", held by {}:{} ({})", h.host, h.pid, h.job)
    })
}

/// The experiment a run has (its resolved one) or will have (its entry's).
fn experiment_of(run: &StudyRun) -> Option<Experiment> {
    crate::optimize::resolved_experiment(&run.dir)
        .ok()
        .or_else(|| {
            Experiment::load(
                run.experiment.as_deref(),
                run.preset.as_deref(),
                &ExperimentOverrides {
                    algorithm: run.algorithm.clone(),
                    seed: Some(run.seed),
                    sets: run.sets.clone(),
                    ..Default::default()
                },
            )
            .ok()
        })
}

/// Generations done, the wall time they took and the best so far from a run's
/// `generations.csv`: a single-objective run's best distance, a multi-objective run's front
/// (its size and hypervolume). Nothing done yet: 0, 0 and "none".
fn progress(dir: &Path, info: Option<&RunInfo>) -> (u64, f64, String) {
    let path = dir.join(magevo_format::GENERATIONS_FILE);
    let none = (0, 0.0, "none".to_string());
    if info.is_some_and(RunInfo::is_multi_objective) {
        let rows = magevo_format::read_mo_generations(&path).ok();
        rows.as_ref().and_then(|r| r.last()).map_or(none, |r| {
            let hv = r
                .hypervolume
                .map_or_else(String::new, |h| format!(", hypervolume {h:.4}"));
            let best = format!("a front of {} designs{hv}", r.front_size);
            (r.generation + 1, r.wall_s, best)
        })
    } else {
        let rows = magevo_format::read_generations(&path).ok();
        rows.as_ref().and_then(|r| r.last()).map_or(none, |r| {
            let best = format!("{:.4} mm", r.best_so_far_mm);
            (r.generation + 1, r.wall_s, best)
        })
    }
}

/// The line of one run, and what the estimate needs of it.
fn run_line(run: &StudyRun) -> (String, RunView) {
    let exp = experiment_of(run);
    let kind = exp.as_ref().map(|e| {
        let duration = e.scenario.as_ref().map_or(1.0, |s| s.config.duration_s);
        (
            format!("{}/{}", e.config.preset, e.config.algorithm),
            duration,
        )
    });
    let info = magevo_format::read_run_info(&run.dir.join(magevo_format::RUN_INFO_FILE)).ok();
    let (done, wall_s, best) = progress(&run.dir, info.as_ref());
    let mut view = RunView {
        kind,
        done,
        wall_s,
        budget: info
            .as_ref()
            .map(|i| i.generations)
            .or(exp.as_ref().map(|e| e.config.generations)),
        finished: false,
        started: info.is_some(),
    };
    let state = match &info {
        None => "not started".to_string(),
        Some(i) if i.status == "finished" => {
            view.finished = true;
            let verified = if run.dir.join(magevo_format::VERIFY_FILE).is_file() {
                ", verified"
            } else {
                ""
            };
            format!("finished after {done} generations, best {best}{verified}")
        }
        Some(i) => format!(
            "{} at generation {done} of {}, best so far {best}",
            i.status, i.generations
        ),
    };
    (format!("{:<36} {state}{}", run.name, held(&run.dir)), view)
}

/// Seconds per generation, by study, and per generation and simulated second, by kind.
fn rates<'a>(
    study: &'a Study,
    views: &[RunView],
) -> (BTreeMap<&'a str, f64>, BTreeMap<String, f64>) {
    let mut by_study: BTreeMap<&str, (f64, u64)> = BTreeMap::new();
    let mut by_kind: BTreeMap<String, (f64, u64)> = BTreeMap::new();
    for (run, v) in study.runs.iter().zip(views) {
        if v.done == 0 {
            continue;
        }
        let s = by_study.entry(run.study.as_str()).or_default();
        s.0 += v.wall_s;
        s.1 += v.done;
        if let Some((kind, duration)) = &v.kind {
            let k = by_kind.entry(kind.clone()).or_default();
            k.0 += v.wall_s / duration;
            k.1 += v.done;
        }
    }
    let rate = |(w, n): (f64, u64)| w / n as f64;
    (
        by_study.into_iter().map(|(k, v)| (k, rate(v))).collect(),
        by_kind.into_iter().map(|(k, v)| (k, rate(v))).collect(),
    )
}

/// The runs' time left, s, and the line that says it.
fn runs_time_left(study: &Study, views: &[RunView], filter: Option<&str>) -> String {
    let (by_study, by_kind) = rates(study, views);
    let (mut left, mut own, mut kind, mut unknown) = (0.0, 0, 0, 0);
    for (run, v) in study.runs.iter().zip(views) {
        if v.finished || !passes(filter, run) {
            continue;
        }
        let Some(budget) = v.budget else {
            unknown += 1;
            continue;
        };
        let gens = budget.saturating_sub(v.done) as f64;
        if let Some(r) = by_study.get(run.study.as_str()) {
            left += gens * r;
            own += 1;
        } else if let Some((r, d)) = v
            .kind
            .as_ref()
            .and_then(|(k, d)| by_kind.get(k).map(|r| (r, d)))
        {
            left += gens * r * d;
            kind += 1;
        } else {
            unknown += 1;
        }
    }
    let mut line = if own + kind + unknown == 0 {
        "time left: none, every run has finished".to_string()
    } else if own + kind > 0 {
        format!(
            "time left: {} for {} runs ({own} at their study's measured seconds per \
             generation, {kind} at their preset's and algorithm's)",
            duration(left),
            own + kind
        )
    } else {
        "time left: no estimate yet".to_string()
    };
    if unknown > 0 {
        line.push_str(&format!(
            "; {unknown} runs of a preset and algorithm with no generation done not counted"
        ));
    }
    line
}

/// Seconds in words: hours, minutes or seconds.
fn duration(s: f64) -> String {
    if s >= 3600.0 {
        format!("{:.1} h", s / 3600.0)
    } else if s >= 60.0 {
        format!("{:.0} min", s / 60.0)
    } else {
        format!("{s:.0} s")
    }
}

/// The lines of `--status`.
pub fn status(
    study: &Study,
    filter: Option<&str>,
    workers: usize,
) -> Result<Vec<String>, RunError> {
    let mut lines = Vec::new();
    let mut views = Vec::new();
    for run in &study.runs {
        let (line, view) = run_line(run);
        if passes(filter, run) {
            lines.push(line);
        }
        views.push(view);
    }
    let state = magevo_format::read_study_state(&study.state_file())?;
    let cores = checks::cores(workers);
    let (mut checks_s, mut checks_left) = (0.0, 0);
    for st in study.studies() {
        if !study.runs_of(st).any(|r| passes(filter, r)) {
            continue;
        }
        for check in checks_of(study, st) {
            let text = match check.readiness(study) {
                Readiness::Done => "done".to_string(),
                Readiness::Waiting(n) => {
                    checks_left += 1;
                    let runs = if n == 1 { "run" } else { "runs" };
                    format!("waits for {n} {runs} to finish")
                }
                Readiness::Ready(todo) => {
                    checks_left += 1;
                    let s = check.estimate_s(study, &state, &todo, cores);
                    checks_s += s;
                    let failed = state
                        .checks
                        .get(&check.name)
                        .filter(|r| r.status == "failed")
                        .map_or_else(String::new, |r| format!(", failed before: {}", r.reason));
                    format!("to do (about {s:.0} s){failed}")
                }
            };
            let target = check.lock_target(study);
            lines.push(format!("check {:<30} {text}{}", check.name, held(&target)));
        }
    }
    let in_filter: Vec<&RunView> = study
        .runs
        .iter()
        .zip(&views)
        .filter(|(r, _)| passes(filter, r))
        .map(|(_, v)| v)
        .collect();
    let finished = in_filter.iter().filter(|v| v.finished).count();
    let started = in_filter
        .iter()
        .filter(|v| !v.finished && v.started)
        .count();
    lines.push(format!(
        "{finished} of {} runs finished, {started} started and not finished",
        in_filter.len()
    ));
    lines.push(runs_time_left(study, &views, filter));
    lines.push(format!(
        "checks: {checks_left} left, {} for those that can start now",
        duration(checks_s)
    ));
    Ok(lines)
}
