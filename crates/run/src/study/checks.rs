//! The checks that follow a study's runs: the 3D verification of each study once all its seeds
//! have finished (the human design once per study), and the long simulations of `[[simulate]]`
//! (a named seed's best, or the study's winner, with the human design). A check's outputs are its
//! state: it is done when they are there. Its cost is estimated from the measured checks before it
//! (the study state file), so that it only starts while the time left holds it.

use super::file::{under, SimScenario, SimulationSpec, Study, StudyRun, VerifySpec};
use crate::error::RunError;
use crate::executor::LocalExecutor;
use crate::request::{DesignInput, SimulateRequest, VerifyRequest};
use magevo_format::{CheckRecord, StudyState, TRAJECTORY_FILE, VERIFY_FILE};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// The designs of a long simulation, by folder name.
pub const DESIGNS: [&str; 2] = ["best", "human"];

/// A check of one study.
#[derive(Debug, Clone, Copy)]
pub enum CheckKind<'a> {
    /// `[verify]`.
    Verify(&'a VerifySpec),
    /// One `[[simulate]]`.
    Simulate(&'a SimulationSpec),
}

/// One check of one study.
#[derive(Debug, Clone)]
pub struct Check<'a> {
    /// Its name in messages and in the state file: `verify cmaes-thesis`, `long-0.6s cmaes-no-height`.
    pub name: String,
    /// The study.
    pub study: &'a str,
    /// What it does.
    pub kind: CheckKind<'a>,
}

/// Where a check stands.
#[derive(Debug, Clone, PartialEq)]
pub enum Readiness {
    /// Runs it needs have not finished: this many.
    Waiting(usize),
    /// Its outputs are all there.
    Done,
    /// It can run: these run directories (verify) or this run's designs (simulate) are left.
    Ready(Vec<PathBuf>),
}

/// The checks of `study`, in order: the verification, then the simulations in file order.
pub fn checks_of<'a>(s: &'a Study, study: &'a str) -> Vec<Check<'a>> {
    let mut out = Vec::new();
    if let Some(v) = &s.verify {
        out.push(Check {
            name: format!("verify {study}"),
            study,
            kind: CheckKind::Verify(v),
        });
    }
    for sim in &s.simulations {
        if sim.study.as_deref().is_none_or(|st| st == study) {
            out.push(Check {
                name: format!("{} {study}", sim.folder),
                study,
                kind: CheckKind::Simulate(sim),
            });
        }
    }
    out
}

/// Whether the run in `dir` has finished (its run.json says so).
pub fn finished(dir: &Path) -> bool {
    magevo_format::read_run_info(&dir.join(magevo_format::RUN_INFO_FILE))
        .is_ok_and(|i| i.status == "finished")
}

/// The fitness in a run's best.toml.
fn best_fitness(dir: &Path) -> Option<f64> {
    magevo_format::read_design(&dir.join(magevo_format::BEST_FILE))
        .ok()?
        .fitness_mm
}

/// The run of `study` with the highest best fitness (the first of equals), once all have finished.
pub fn winner<'a>(s: &'a Study, study: &str) -> Option<&'a StudyRun> {
    let mut best: Option<(&StudyRun, f64)> = None;
    for r in s.runs_of(study) {
        if !finished(&r.dir) {
            return None;
        }
        let f = best_fitness(&r.dir).unwrap_or(f64::NEG_INFINITY);
        if best.is_none_or(|(_, b)| f > b) {
            best = Some((r, f));
        }
    }
    best.map(|(r, _)| r)
}

/// A design folder that holds a complete simulation.
fn simulated(dir: &Path) -> bool {
    dir.join("summary.json").is_file() && dir.join(TRAJECTORY_FILE).is_file()
}

impl Check<'_> {
    /// The run a simulation check simulates, once its inputs have finished.
    pub fn target<'s>(&self, s: &'s Study) -> Result<&'s StudyRun, usize> {
        let unfinished = || s.runs_of(self.study).filter(|r| !finished(&r.dir)).count();
        let CheckKind::Simulate(sim) = self.kind else {
            return Err(unfinished());
        };
        match sim.seed {
            Some(seed) => {
                let r = s
                    .runs_of(self.study)
                    .find(|r| r.seed == seed)
                    .expect("the study file checks the seed");
                if finished(&r.dir) {
                    Ok(r)
                } else {
                    Err(1)
                }
            }
            None => winner(s, self.study).ok_or_else(unfinished),
        }
    }

    /// Where the check stands now.
    pub fn readiness(&self, s: &Study) -> Readiness {
        match self.kind {
            CheckKind::Verify(_) => {
                let waiting = s.runs_of(self.study).filter(|r| !finished(&r.dir)).count();
                if waiting > 0 {
                    return Readiness::Waiting(waiting);
                }
                let todo: Vec<PathBuf> = s
                    .runs_of(self.study)
                    .filter(|r| !r.dir.join(VERIFY_FILE).is_file())
                    .map(|r| r.dir.clone())
                    .collect();
                if todo.is_empty() {
                    Readiness::Done
                } else {
                    Readiness::Ready(todo)
                }
            }
            CheckKind::Simulate(sim) => match self.target(s) {
                Err(n) => Readiness::Waiting(n),
                Ok(run) => {
                    let todo: Vec<PathBuf> = DESIGNS
                        .iter()
                        .map(|d| run.dir.join(&sim.folder).join(d))
                        .filter(|d| !simulated(d))
                        .collect();
                    if todo.is_empty() {
                        Readiness::Done
                    } else {
                        Readiness::Ready(todo)
                    }
                }
            },
        }
    }

    /// The lock a check runs under (beside what it writes).
    pub fn lock_target(&self, s: &Study) -> PathBuf {
        match self.kind {
            CheckKind::Verify(_) => under(&s.results, &format!("{}/verify", self.study)),
            CheckKind::Simulate(sim) => match self.target(s) {
                Ok(run) => run.dir.join(&sim.folder),
                Err(_) => under(&s.results, &format!("{}/{}", self.study, sim.folder)),
            },
        }
    }

    /// The state file's `kind`.
    fn kind_name(&self) -> &'static str {
        match self.kind {
            CheckKind::Verify(_) => "verify",
            CheckKind::Simulate(_) => "simulate",
        }
    }

    /// The work of the check with `todo` left, in the unit of [`CheckRecord::work`], on `cores`.
    pub fn work(&self, todo: &[PathBuf], cores: usize) -> f64 {
        match self.kind {
            CheckKind::Verify(_) => {
                // The runs' best designs and the human design, `cores` at once, each as long as
                // the runs' simulated time.
                let rounds = (todo.len() + 1).div_ceil(cores.max(1));
                rounds as f64 * run_duration_s(todo.first().map(PathBuf::as_path))
            }
            CheckKind::Simulate(sim) => sim.duration_s,
        }
    }

    /// The estimated wall time of the check with `todo` left: its work at the measured cost of
    /// the checks of its kind in `state`, with a quarter more; before any is measured, a
    /// verification goes by the designs' wall time in the study's verify.json files, and without
    /// those by half an hour, a simulation by ten minutes.
    pub fn estimate_s(&self, s: &Study, state: &StudyState, todo: &[PathBuf], cores: usize) -> f64 {
        let (wall, work) = state
            .checks
            .values()
            .filter(|c| c.kind == self.kind_name() && c.status == "done" && c.work > 0.0)
            .fold((0.0, 0.0), |(w, k), c| (w + c.wall_s, k + c.work));
        let work_here = self.work(todo, cores);
        if work > 0.0 {
            return 1.25 * work_here * wall / work;
        }
        match self.kind {
            CheckKind::Verify(_) => match verify_json_cost(s) {
                Some(per_work) => 1.25 * work_here * per_work,
                None => 1800.0,
            },
            CheckKind::Simulate(_) => 600.0,
        }
    }

    /// Runs the check on what is left (`todo`), `workers` simulations at once (0: one per core).
    /// Returns the record of how it went (a failure with its reason is a record, not an error).
    pub fn execute(
        &self,
        s: &Study,
        todo: &[PathBuf],
        workers: usize,
        cancel: &Arc<AtomicBool>,
    ) -> CheckRecord {
        let start = std::time::Instant::now();
        let cores = cores(workers);
        let result = match self.kind {
            CheckKind::Verify(v) => verify(v, todo, workers, cancel),
            CheckKind::Simulate(sim) => simulate(sim, todo, cancel),
        };
        let result = result.and_then(|()| match self.kind {
            CheckKind::Simulate(sim) if sim.table.is_some() => write_table(s, sim),
            _ => Ok(()),
        });
        let (status, reason) = match result {
            Ok(()) => ("done", String::new()),
            Err(e) => ("failed", e.to_string()),
        };
        CheckRecord {
            kind: self.kind_name().into(),
            status: status.into(),
            reason,
            wall_s: start.elapsed().as_secs_f64(),
            work: self.work(todo, cores),
            ended_unix_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
        }
    }
}

/// Simulations at once for `workers` (0: one per core).
pub fn cores(workers: usize) -> usize {
    if workers > 0 {
        workers
    } else {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    }
}

/// A run's simulated time, s (the presets' 0.2 s when it cannot be read).
fn run_duration_s(dir: Option<&Path>) -> f64 {
    dir.and_then(|d| crate::optimize::resolved_experiment(d).ok())
        .and_then(|e| e.scenario)
        .map_or(0.2, |s| s.config.duration_s)
}

/// The measured seconds of one verified design per simulated second, from the verify.json files
/// of the study's runs (each design's `wall_s` over its run's simulated time).
fn verify_json_cost(s: &Study) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for r in &s.runs {
        let Ok(text) = std::fs::read_to_string(r.dir.join(VERIFY_FILE)) else {
            continue;
        };
        let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
            continue;
        };
        let duration = run_duration_s(Some(&r.dir));
        for d in v["designs"].as_array().into_iter().flatten() {
            if let Some(w) = d["wall_s"].as_f64() {
                sum += w / duration;
                n += 1;
            }
        }
    }
    (n > 0).then(|| sum / n as f64)
}

fn verify(
    v: &VerifySpec,
    todo: &[PathBuf],
    workers: usize,
    cancel: &Arc<AtomicBool>,
) -> Result<(), RunError> {
    let request = VerifyRequest {
        run_dirs: todo.to_vec(),
        dim: v.dim,
        top: v.top,
        rank: v.rank,
        duration_s: None,
        sets: v.sets.clone(),
        out: None,
        workers,
    };
    let executor = LocalExecutor::new(request.workers).map_err(RunError::Other)?;
    // The study holds the check's lock, so a lock left in a finished run is a killed check's.
    let progress = crate::verify::VerifyProgress {
        cancel: cancel.clone(),
        take_over_lock: true,
        ..Default::default()
    };
    crate::verify::verify_runs(
        &request.dirs(),
        &request.overrides(),
        (request.top, request.rank),
        None,
        &executor,
        &progress,
    )?;
    Ok(())
}

/// The request that simulates design folder `out` (`RUN/<folder>/best` or `.../human`).
pub fn simulate_request(sim: &SimulationSpec, out: &Path) -> SimulateRequest {
    let run = out
        .parent()
        .and_then(Path::parent)
        .expect("a design folder lies in RUN/<folder>/");
    let human = out.file_name().is_some_and(|n| n == "human");
    let (run, design) = match (sim.scenario, human) {
        (SimScenario::Run, true) => (Some(run), Some(DesignInput::Arg("human".into()))),
        (SimScenario::Run, false) => (Some(run), None),
        (SimScenario::Default, true) => (None, Some(DesignInput::Arg("human".into()))),
        (SimScenario::Default, false) => (
            None,
            Some(DesignInput::Arg(
                run.join(magevo_format::BEST_FILE).display().to_string(),
            )),
        ),
    };
    SimulateRequest {
        run: run.map(Path::to_path_buf),
        design,
        dim: sim.dim,
        duration_s: Some(sim.duration_s),
        sets: sim.sets.clone(),
        animate_ms: sim.animate_ms,
        ..Default::default()
    }
}

/// The designs left, side by side (one thread each: a simulation gives the same bits on any).
fn simulate(
    sim: &SimulationSpec,
    todo: &[PathBuf],
    cancel: &Arc<AtomicBool>,
) -> Result<(), RunError> {
    let results: Vec<Result<(), RunError>> = std::thread::scope(|scope| {
        let handles: Vec<_> = todo
            .iter()
            .map(|out| {
                scope.spawn(move || {
                    let plan = simulate_request(sim, out).resolve()?;
                    crate::simulate::simulate(
                        &plan.scenario,
                        &plan.magnetization,
                        &plan.options(out, false, Some(1)),
                        cancel,
                        &mut |_, _| {},
                        &mut |_, _, _| {},
                    )
                    .map(|_| ())
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(RunError::Other("a simulation panicked".into())))
            })
            .collect()
    });
    let errors: Vec<String> = todo
        .iter()
        .zip(results)
        .filter_map(|(out, r)| r.err().map(|e| format!("{}: {e}", out.display())))
        .collect();
    if errors.is_empty() {
        Ok(())
    } else {
        Err(RunError::Other(errors.join("; ")))
    }
}

/// The central segment's move along +y from the first sample to the one nearest `t`, mm.
fn distance_at(traj: &magevo_format::Trajectory, t: f64) -> Option<f64> {
    let c = traj.segments / 2;
    let y0 = traj.pos_mm.first()?.get(c)?[1];
    let mut nearest: Option<(f64, f64)> = None;
    for (ti, p) in traj.t_s.iter().zip(&traj.pos_mm) {
        let gap = (ti - t).abs();
        if nearest.is_none_or(|(g, _)| gap < g) {
            nearest = Some((gap, p.get(c)?[1]));
        }
    }
    nearest.map(|(_, y)| y - y0)
}

/// Rewrites `sim.table`: one row per study whose simulated run has both designs simulated, the
/// central segment's distance at each of `table_at_s` for the best design, then the human one.
fn write_table(s: &Study, sim: &SimulationSpec) -> Result<(), RunError> {
    let Some(path) = &sim.table else {
        return Ok(());
    };
    let mut text = String::from("study,run");
    for d in DESIGNS {
        for t in &sim.table_at_s {
            text.push_str(&format!(",{d}_mm_{t}s"));
        }
    }
    text.push('\n');
    for study in s.studies() {
        if sim.study.as_deref().is_some_and(|st| st != study) {
            continue;
        }
        let check = Check {
            name: String::new(),
            study,
            kind: CheckKind::Simulate(sim),
        };
        let Ok(run) = check.target(s) else { continue };
        let mut row = format!("{study},seed{}", run.seed);
        let mut complete = true;
        for d in DESIGNS {
            let file = run.dir.join(&sim.folder).join(d).join(TRAJECTORY_FILE);
            let Ok(traj) = magevo_format::read_trajectory(&file) else {
                complete = false;
                break;
            };
            for &t in &sim.table_at_s {
                let mm = distance_at(&traj, t).unwrap_or(f64::NAN);
                row.push_str(&format!(",{mm:.3}"));
            }
        }
        if complete {
            text.push_str(&row);
            text.push('\n');
        }
    }
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(RunError::io(parent))?;
    }
    magevo_format::atomic_write(path, text.as_bytes()).map_err(RunError::io(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The committed study's distance table, rebuilt from its run directories, is the committed
    /// long-1.2s/studies.csv (which scripts/walks-on.sh wrote before the study was a file).
    #[test]
    fn the_committed_distance_table_is_rebuilt_to_the_byte() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../results");
        let Ok(mut study) = Study::load(&root.join("study.toml")) else {
            eprintln!("no committed study here: nothing to compare");
            return;
        };
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("studies.csv");
        let i = study
            .simulations
            .iter()
            .position(|s| s.table.is_some())
            .expect("the study has a table");
        let committed = study.simulations[i].table.replace(out.clone()).unwrap();
        write_table(&study, &study.simulations[i]).unwrap();
        assert_eq!(
            std::fs::read_to_string(&out).unwrap(),
            std::fs::read_to_string(committed).unwrap()
        );
    }
}
