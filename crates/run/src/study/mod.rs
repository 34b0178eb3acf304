//! `magevo study STUDY.toml`: a study's runs and checks, resumably, by one or several processes
//! (on one machine or several sharing the results folder).
//!
//! One call goes down the runs in study order. Each run is taken under the lock `<run>.lock`
//! beside its directory ([`crate::lock::acquire_beside`]): a run another process holds is skipped,
//! not waited on; under the lock, a finished run is left alone, a run with a checkpoint resumes and
//! a new one starts, exactly as `magevo optimize` with the same arguments would (the request is
//! the same [`OptimizeRequest`]), and each stops resumably at the time left of `--max-wall`. After
//! each run, and for every finished study before any run, the study's checks ([`checks`]) start
//! once their inputs have finished and while the time left holds them, under their own locks; a
//! failed check is recorded with its reason in the study state file and the study goes on. The
//! passes repeat until one takes no run, so that a run let go by its holder meanwhile is taken; a
//! run is taken at most once per call. [`status`] tells where everything stands.

pub mod checks;
pub mod file;
pub mod status;

use crate::error::RunError;
use crate::experiment::ExperimentOverrides;
use crate::lock::{acquire_beside, LockError, RunLock};
use crate::optimize::RunObserver;
use crate::request::{OptimizeRequest, StudyRequest};
use checks::{checks_of, Check, Readiness};
use file::{Study, StudyRun};
use magevo_format::{CheckRecord, StudyState};
use std::collections::BTreeSet;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// What one call did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StudyOutcome {
    /// Runs this call ran (started or resumed).
    pub runs: usize,
    /// Checks this call ran (done or failed).
    pub checks: usize,
    /// Checks that failed in this call.
    pub failed_checks: usize,
    /// Whether it stopped at its wall limit with work left.
    pub wall_limit: bool,
    /// Whether it was cancelled (Ctrl-C, SIGTERM).
    pub cancelled: bool,
}

/// Runs `request`'s study, telling `say` what it does, one line at a time.
pub fn run_study(
    request: &StudyRequest,
    cancel: Arc<AtomicBool>,
    say: &mut dyn FnMut(&str),
) -> Result<StudyOutcome, RunError> {
    let study = Study::load(&request.file)?;
    let mut job = Job {
        max_wall_s: request.max_wall()?,
        study: &study,
        request,
        start: Instant::now(),
        cancel,
        taken: BTreeSet::new(),
        tried_checks: BTreeSet::new(),
        outcome: StudyOutcome::default(),
        say,
    };
    job.work()?;
    let outcome = job.outcome.clone();
    if outcome == StudyOutcome::default() && !job.unfinished_work() {
        say(&format!(
            "{}: every run and check is done; nothing to do",
            request.file.display()
        ));
    }
    Ok(outcome)
}

/// Whether `run` passes `--filter`.
pub fn passes(filter: Option<&str>, run: &StudyRun) -> bool {
    filter.is_none_or(|f| run.name.contains(f))
}

/// One call's bookkeeping.
struct Job<'a> {
    study: &'a Study,
    request: &'a StudyRequest,
    max_wall_s: Option<f64>,
    start: Instant,
    cancel: Arc<AtomicBool>,
    /// The runs taken by this call (by index), each at most once.
    taken: BTreeSet<usize>,
    /// The checks this call has tried or found done.
    tried_checks: BTreeSet<String>,
    outcome: StudyOutcome,
    say: &'a mut dyn FnMut(&str),
}

/// How taking a run went.
enum Taken {
    /// It ran (to its end, its wall limit, or an error that was reported).
    Ran,
    /// Another process holds it, or it had just finished.
    Skipped,
}

impl Job<'_> {
    /// Seconds left of `--max-wall` (None: no limit).
    fn time_left(&self) -> Option<f64> {
        self.max_wall_s
            .map(|m| m - self.start.elapsed().as_secs_f64())
    }

    fn out_of_time(&self) -> bool {
        self.time_left().is_some_and(|t| t <= 0.0)
    }

    fn stopped(&self) -> bool {
        self.cancel.load(Ordering::SeqCst)
    }

    fn workers(&self) -> usize {
        self.request.workers.unwrap_or(0)
    }

    /// Passes down the list until one takes no run, then the checks of every study with a run
    /// in the filter.
    fn work(&mut self) -> Result<(), RunError> {
        let filter = self.request.filter.as_deref();
        'passes: loop {
            let mut took = false;
            for (i, run) in self.study.runs.iter().enumerate() {
                if !passes(filter, run) {
                    continue;
                }
                if self.stopped() {
                    self.outcome.cancelled = true;
                    return Ok(());
                }
                if self.out_of_time() {
                    (self.say)("wall limit reached");
                    self.outcome.wall_limit = true;
                    break 'passes;
                }
                // A study finished before this call whose checks had no room then is checked
                // now, before any run, rather than at the end, where there may again be no room.
                if checks::finished(&run.dir) {
                    self.study_checks(&run.study)?;
                    continue;
                }
                if self.taken.contains(&i) {
                    continue;
                }
                if let Taken::Ran = self.take_run(run)? {
                    self.taken.insert(i);
                    took = true;
                    if self.stopped() {
                        self.outcome.cancelled = true;
                        return Ok(());
                    }
                    self.study_checks(&run.study)?;
                }
            }
            if !took {
                break;
            }
        }
        for study in self.study.studies() {
            if self.stopped() {
                self.outcome.cancelled = true;
                return Ok(());
            }
            if self.study.runs_of(study).any(|r| passes(filter, r)) {
                self.study_checks(study)?;
            }
        }
        Ok(())
    }

    /// Whether something in the filter is left undone (for the "nothing to do" line).
    fn unfinished_work(&self) -> bool {
        let filter = self.request.filter.as_deref();
        let runs_left = self
            .study
            .runs
            .iter()
            .any(|r| passes(filter, r) && !checks::finished(&r.dir));
        runs_left
            || self.study.studies().into_iter().any(|st| {
                self.study.runs_of(st).any(|r| passes(filter, r))
                    && checks_of(self.study, st)
                        .iter()
                        .any(|c| c.readiness(self.study) != Readiness::Done)
            })
    }

    /// Takes the lock beside `target` for `job`, or says why not (None). A stale lock this host
    /// left (its holder is gone: the kernel lock is free and the process is not running here) is
    /// taken over; one naming another host only with `--take-over-lock`, since whether that job
    /// still runs cannot be seen from here.
    fn lock(&mut self, target: &std::path::Path, job: &str) -> Result<Option<RunLock>, RunError> {
        match acquire_beside(target, job, false) {
            Ok(l) => Ok(Some(l)),
            Err(LockError::Held { holder, .. }) => {
                let by = holder.map_or_else(|| "another job".into(), |h| h.describe());
                (self.say)(&format!("skip   {}: held by {by}", target.display()));
                Ok(None)
            }
            Err(LockError::Stale { holder, .. })
                if holder.host == crate::lock::host_name() || self.request.take_over_lock =>
            {
                let l = acquire_beside(target, job, true)?;
                (self.say)(&format!(
                    "note: {}: took over the stale lock of {}",
                    target.display(),
                    holder.describe()
                ));
                Ok(Some(l))
            }
            Err(LockError::Stale { holder, .. }) => {
                (self.say)(&format!(
                    "skip   {}: its lock names {} on another host, and is free here; if that \
                     job is gone, rerun with --take-over-lock",
                    target.display(),
                    holder.describe()
                ));
                Ok(None)
            }
            Err(e) => Err(e.into()),
        }
    }

    /// Resumes or starts `run` under its lock.
    fn take_run(&mut self, run: &StudyRun) -> Result<Taken, RunError> {
        let Some(_lock) = self.lock(&run.dir, "study")? else {
            return Ok(Taken::Skipped);
        };
        // Checked again under the lock: another process may have just finished it.
        if checks::finished(&run.dir) {
            return Ok(Taken::Skipped);
        }
        let request = self.optimize_request(run);
        (self.say)(&format!(
            "{} {}",
            if request.resume { "resume" } else { "start " },
            run.dir.display()
        ));
        self.outcome.runs += 1;
        match optimize(&request, self.cancel.clone(), self.say) {
            Ok(line) => (self.say)(&format!("       {}: {line}", run.name)),
            // Someone runs it by hand (`magevo optimize` takes the directory's own lock).
            Err(RunError::Lock(LockError::Held { holder, .. })) => {
                let by = holder.map_or_else(|| "another job".into(), |h| h.describe());
                (self.say)(&format!("skip   {}: held by {by}", run.dir.display()));
                self.outcome.runs -= 1;
                return Ok(Taken::Skipped);
            }
            Err(e) => (self.say)(&format!("failed {}: {e}", run.dir.display())),
        }
        Ok(Taken::Ran)
    }

    /// The request `magevo optimize` gets for `run`: a fresh start with the entry's arguments,
    /// or `--resume` (with `--take-over-lock`: this call holds `<run>.lock`, so a lock left
    /// inside the run can only be a killed job's).
    fn optimize_request(&self, run: &StudyRun) -> OptimizeRequest {
        let resume = crate::rundir::RunPaths::new(&run.dir).checkpoint.is_file();
        let max_wall_s = self.time_left().map(|t| t.max(0.0));
        if resume {
            return OptimizeRequest {
                overrides: ExperimentOverrides {
                    workers: self.request.workers,
                    ..Default::default()
                },
                out: run.dir.clone(),
                resume: true,
                max_wall_s,
                take_over_lock: true,
                ..Default::default()
            };
        }
        OptimizeRequest {
            experiment_file: run.experiment.clone(),
            preset: run.preset.clone(),
            overrides: ExperimentOverrides {
                algorithm: run.algorithm.clone(),
                seed: Some(run.seed),
                workers: self.request.workers,
                sets: run.sets.clone(),
                ..Default::default()
            },
            out: run.dir.clone(),
            max_wall_s,
            ..Default::default()
        }
    }

    /// The checks of `study` that can start, each at most once per call.
    fn study_checks(&mut self, study: &str) -> Result<(), RunError> {
        for check in checks_of(self.study, study) {
            if self.stopped() || self.tried_checks.contains(&check.name) {
                continue;
            }
            match check.readiness(self.study) {
                Readiness::Waiting(_) => {}
                Readiness::Done => {
                    self.tried_checks.insert(check.name.clone());
                }
                Readiness::Ready(_) => {
                    self.tried_checks.insert(check.name.clone());
                    self.run_check(&check)?;
                }
            }
        }
        Ok(())
    }

    /// Runs `check` under its lock if the time left holds it, and records how it went.
    fn run_check(&mut self, check: &Check) -> Result<(), RunError> {
        let Some(_lock) = self.lock(&check.lock_target(self.study), "study check")? else {
            return Ok(());
        };
        // Under the lock: another process may have just done it.
        let Readiness::Ready(todo) = check.readiness(self.study) else {
            return Ok(());
        };
        let state = magevo_format::read_study_state(&self.study.state_file())?;
        let cores = checks::cores(self.workers());
        let need = check.estimate_s(self.study, &state, &todo, cores);
        if self.time_left().is_some_and(|t| t < need) {
            (self.say)(&format!(
                "wall limit: {} waits (about {need:.0} s)",
                check.name
            ));
            self.outcome.wall_limit = true;
            return Ok(());
        }
        let names: Vec<String> = todo.iter().map(|p| p.display().to_string()).collect();
        (self.say)(&format!("check  {}: {}", check.name, names.join(" ")));
        let record = check.execute(self.study, &todo, self.workers(), &self.cancel);
        if self.stopped() && record.status != "done" {
            // Cut by Ctrl-C: not a failure of the check.
            return Ok(());
        }
        self.outcome.checks += 1;
        if record.status == "done" {
            (self.say)(&format!("done   {} ({:.1} s)", check.name, record.wall_s));
        } else {
            self.outcome.failed_checks += 1;
            (self.say)(&format!("failed {}: {}", check.name, record.reason));
        }
        record_check(self.study, &check.name, record)
    }
}

/// Runs one optimization as `magevo optimize` does and says how it ended, in one line.
fn optimize(
    request: &OptimizeRequest,
    cancel: Arc<AtomicBool>,
    say: &mut dyn FnMut(&str),
) -> Result<String, RunError> {
    let exp = request.experiment()?;
    let executor = request.local_executor(&exp)?;
    let opts = request.options(cancel)?;
    let mut notes = Notes { say };
    // `optimize` hands a multi-objective experiment to its own loop.
    let summary = crate::optimize::optimize(&exp, &executor, &opts, &mut notes)?;
    // A multi-objective run has a front, not a best.
    let best = if exp.is_multi_objective() {
        let front = crate::optimize_mo::front_path(&request.out);
        format!("front in {}", front.display())
    } else {
        let best = summary.best.as_ref();
        format!(
            "best {}",
            best.map_or_else(|| "none".into(), |b| format!("{:.4}", b.fitness))
        )
    };
    let mut line = format!(
        "{}: {} generations, {} evaluations ({} failed), {best}, {:.1} s wall",
        summary.stop.name(),
        summary.generations,
        summary.evaluations,
        summary.failures,
        summary.wall_s
    );
    if summary.stop.resumable() {
        line.push_str(" (resumable)");
    }
    Ok(line)
}

/// The run's notes (a stale lock taken over, say), passed on; nothing per generation.
struct Notes<'a, 'b> {
    say: &'a mut (dyn FnMut(&str) + 'b),
}

impl RunObserver for Notes<'_, '_> {
    fn on_note(&mut self, note: &str) {
        (self.say)(&format!("note: {note}"));
    }
}

/// Writes `record` for check `name` into the study state file, under the file's lock (waited for
/// up to a minute: another process writes it only for an instant).
fn record_check(study: &Study, name: &str, record: CheckRecord) -> Result<(), RunError> {
    let path = study.state_file();
    let start = Instant::now();
    let _lock = loop {
        match acquire_beside(&path, "study state", false) {
            Ok(l) => break l,
            Err(LockError::Stale { .. }) => break acquire_beside(&path, "study state", true)?,
            Err(LockError::Held { .. }) if start.elapsed().as_secs() < 60 => {
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
            Err(e) => return Err(e.into()),
        }
    };
    let mut state: StudyState = magevo_format::read_study_state(&path)?;
    state.checks.insert(name.to_string(), record);
    Ok(magevo_format::write_study_state(&path, &state)?)
}
