//! The run directory as the optimize loop's [`RunRecorder`]: opened under its lock, laid out for
//! a fresh run or cut back to its checkpoint for a resumed one, then given each generation to
//! append to `evaluations.jsonl` and `generations.csv`, rewrite `best.toml` and the best gait when
//! the best improved, and write `checkpoint.json` atomically; `run.json` says how it ended.

use crate::checkpoint::{BestRecord, Checkpoint, FORMAT};
use crate::error::RunError;
use crate::executor::Executor;
use crate::experiment::Experiment;
use crate::lock::RunLock;
use crate::problem::{Evaluation, Problem};
use crate::run_loop::{
    new_solver, GenerationRecord, RunObserver, RunRecorder, RunState, StopReason,
};
use crate::rundir::{self, RunPaths};
use magevo_format::{EvaluationRecord, RunInfo};
use std::path::Path;

/// An open run directory, held under its lock while the run lasts.
pub struct RunDirectory<'a> {
    exp: &'a Experiment,
    paths: RunPaths,
    info: RunInfo,
    _lock: RunLock,
}

impl<'a> RunDirectory<'a> {
    /// Takes the directory's lock (one writer per run directory), refuses links in it and removes
    /// the temporaries an interrupted job left, then lays out a fresh run or checks and cuts back
    /// a resumed one. Returns the directory and the state the loop starts from.
    pub fn open(
        exp: &'a Experiment,
        problem: &dyn Problem,
        executor: &dyn Executor,
        out: &Path,
        resume: bool,
        take_over_lock: bool,
        observer: &mut dyn RunObserver,
    ) -> Result<(Self, RunState), RunError> {
        let paths = RunPaths::new(out);
        let job = if resume {
            "optimize --resume"
        } else {
            "optimize"
        };
        let lock = crate::lock::acquire(out, job, take_over_lock)?;
        if let Some(h) = &lock.taken_over {
            observer.on_note(&format!("took over the stale lock of {}", h.describe()));
        }
        let removed = crate::safefs::prepare_run_dir(out)?;
        if removed > 0 {
            observer.on_note(&format!(
                "removed {removed} temporary file(s) left by an interrupted job"
            ));
        }
        let state = if resume {
            let (state, notes) = resume_state(&paths, problem)?;
            for n in notes {
                observer.on_note(&n);
            }
            state
        } else {
            fresh_state(exp, problem, executor, &paths)?
        };
        let mut info = magevo_format::read_run_info(&paths.run_json)?;
        info.status = "running".into();
        info.generations = exp.config.generations;
        magevo_format::write_run_info(&paths.run_json, &info)?;
        let dir = Self {
            exp,
            paths,
            info,
            _lock: lock,
        };
        Ok((dir, state))
    }

    /// run.json as this session started it.
    pub fn info(&self) -> &RunInfo {
        &self.info
    }

    /// A multi-fidelity run's best.toml and gait, when a confirmation improved the best.
    fn write_high_best(&self, e: Option<&Evaluation>, state: &RunState) -> Result<(), RunError> {
        let (Some(e), Some(c)) = (
            e,
            state
                .checkpoint
                .multi_fidelity
                .as_ref()
                .and_then(|m| m.best_confirmed()),
        ) else {
            return Ok(());
        };
        let best = BestRecord {
            fitness: c.high_fitness.unwrap_or(f64::NAN),
            x: c.candidate.x.clone(),
            generation: c.candidate.generation,
            index: c.candidate.index,
        };
        rundir::write_fidelity_best(self.exp, &self.paths, &best, e, true)
    }

    /// The checkpoint, with the files' lengths and the solver as they are now.
    fn save_checkpoint(&self, state: &mut RunState) -> Result<(), RunError> {
        let cp = &mut state.checkpoint;
        cp.generations_bytes = rundir::file_len(&self.paths.generations)?;
        cp.evaluations_bytes = rundir::file_len(&self.paths.evaluations)?;
        cp.solver = state.solver.to_json();
        cp.save(&self.paths.checkpoint)
    }
}

impl RunRecorder for RunDirectory<'_> {
    fn record_generation(
        &mut self,
        generation: &GenerationRecord,
        state: &mut RunState,
    ) -> Result<(), RunError> {
        let paths = &self.paths;
        // The search's records first, then the confirmations applied in this generation.
        let lines: Vec<String> = generation
            .evaluations
            .iter()
            .chain(&generation.high_evaluations)
            .map(|r| r.to_json_line())
            .collect();
        if !lines.is_empty() {
            crate::safefs::append_line(&paths.evaluations, &lines.join("\n"))?;
        }
        let line = match &generation.high_cells {
            Some(cells) => cells.csv_line(&generation.row),
            None => generation.row.to_csv_line(),
        };
        crate::safefs::append_line(&paths.generations, &line)?;
        if let (Some(e), Some(best)) = (generation.new_best, &state.checkpoint.best) {
            if state.checkpoint.multi_fidelity.is_some() {
                rundir::write_fidelity_best(self.exp, paths, best, e, false)?;
            } else {
                rundir::write_best(self.exp, paths, best, e)?;
            }
        }
        self.write_high_best(generation.new_high_best, state)?;
        self.save_checkpoint(state)
    }

    fn record_confirmations(
        &mut self,
        records: &[EvaluationRecord],
        new_high_best: Option<&Evaluation>,
        state: &mut RunState,
    ) -> Result<(), RunError> {
        let lines: Vec<String> = records.iter().map(|r| r.to_json_line()).collect();
        if !lines.is_empty() {
            crate::safefs::append_line(&self.paths.evaluations, &lines.join("\n"))?;
        }
        self.write_high_best(new_high_best, state)?;
        self.save_checkpoint(state)
    }

    fn finish(
        &mut self,
        stop: &StopReason,
        state: &mut RunState,
        evaluations_to_target: Option<u64>,
    ) -> Result<Option<u64>, RunError> {
        let cp = &mut state.checkpoint;
        cp.solver = state.solver.to_json();
        cp.save(&self.paths.checkpoint)?;
        let info = &mut self.info;
        info.status = if stop.resumable() {
            "interrupted".into()
        } else {
            "finished".into()
        };
        let extra = &mut info.extra;
        extra.insert("stop_reason".into(), serde_json::Value::String(stop.name()));
        extra.insert(
            "generations_done".into(),
            serde_json::json!(cp.generations_done),
        );
        extra.insert("evaluations".into(), serde_json::json!(cp.evaluations));
        extra.insert("failures".into(), serde_json::json!(cp.failures));
        extra.insert("wall_s".into(), serde_json::json!(cp.wall_s));
        let to_target = evaluations_to_target
            .or_else(|| extra.get("evaluations_to_target").and_then(|v| v.as_u64()));
        if let Some(n) = to_target {
            extra.insert("evaluations_to_target".into(), serde_json::json!(n));
        }
        if let Some(b) = &cp.best {
            extra.insert("best_fitness".into(), serde_json::json!(b.fitness));
        }
        if let Some(m) = &cp.multi_fidelity {
            extra.insert(
                "high_evaluations".into(),
                serde_json::json!(m.high_evaluations),
            );
            extra.insert("high_failures".into(), serde_json::json!(m.high_failures));
            if let Some(f) = m.best_confirmed().and_then(|c| c.high_fitness) {
                extra.insert("high_best_fitness".into(), serde_json::json!(f));
            }
        }
        magevo_format::write_run_info(&self.paths.run_json, &self.info)?;
        Ok(to_target)
    }
}

fn fresh_state(
    exp: &Experiment,
    problem: &dyn Problem,
    executor: &dyn Executor,
    paths: &RunPaths,
) -> Result<RunState, RunError> {
    if paths.checkpoint.exists() {
        return Err(RunError::Other(format!(
            "{} already holds a run (checkpoint.json); continue it with --resume or choose another --out",
            paths.dir.display()
        )));
    }
    std::fs::create_dir_all(&paths.dir).map_err(RunError::io(&paths.dir))?;
    let solver = new_solver(exp, problem)?;
    rundir::initialise(exp, executor, paths)?;
    let checkpoint = Checkpoint {
        format: FORMAT,
        solver: solver.to_json(),
        generations_done: 0,
        evaluations: 0,
        failures: 0,
        wall_s: 0.0,
        best: None,
        generations_bytes: rundir::file_len(&paths.generations)?,
        evaluations_bytes: 0,
        finished: None,
        config_hash: None,
        config_resolved: None,
        multi_fidelity: exp
            .config
            .multi_fidelity
            .as_ref()
            .map(|_| Default::default()),
    };
    let mut checkpoint = checkpoint;
    // initialise wrote exactly this text as config.resolved.toml.
    checkpoint.record_config(&exp.to_toml());
    checkpoint.save(&paths.checkpoint)?;
    Ok(RunState { solver, checkpoint })
}

fn resume_state(
    paths: &RunPaths,
    problem: &dyn Problem,
) -> Result<(RunState, Vec<String>), RunError> {
    let dir = paths.dir.display().to_string();
    if !paths.checkpoint.exists() {
        return Err(RunError::Resume {
            dir,
            reason: "no checkpoint.json: nothing to resume".into(),
        });
    }
    let mut checkpoint = Checkpoint::load(&paths.checkpoint)?;
    // Everything is checked before any file is cut back.
    let solver = checkpoint.solver().map_err(|e| RunError::Resume {
        dir: dir.clone(),
        reason: e.to_string(),
    })?;
    let current = std::fs::read_to_string(&paths.config).map_err(RunError::io(&paths.config))?;
    let notes = crate::checkpoint::check_resume(
        &paths.dir,
        &checkpoint,
        &solver,
        problem.dimension(),
        &current,
    )?;
    checkpoint.record_config(&current);
    rundir::truncate_to(&paths.generations, checkpoint.generations_bytes)?;
    rundir::truncate_to(&paths.evaluations, checkpoint.evaluations_bytes)?;
    Ok((RunState { solver, checkpoint }, notes))
}
