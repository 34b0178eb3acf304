//! The checkpoint: solver + state, and how far the run's files had grown when it was written.
//!
//! Written atomically after every generation, after that generation's lines were appended. On
//! resume the CSV and JSONL files are cut back to the recorded lengths, so lines appended by a
//! generation that was interrupted (even by `kill -9`) are dropped and that generation is redone,
//! identically, from the restored optimizer state.

use crate::error::RunError;
use magevo_evolve::Solver;
use magevo_format::atomic_write;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Version of the checkpoint format.
pub const FORMAT: u32 = 1;

/// The best design found so far.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BestRecord {
    /// Fitness in the problem's units.
    pub fitness: f64,
    /// The design vector.
    pub x: Vec<f64>,
    /// Generation it was evaluated in.
    pub generation: u64,
    /// Index in that generation.
    pub index: usize,
}

/// Everything needed to continue a run exactly.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    /// [`FORMAT`].
    pub format: u32,
    /// The optimizer's whole state as JSON ([`Solver::to_json`]: floats round-trip exactly).
    pub solver: String,
    /// Generations completed.
    pub generations_done: u64,
    /// Evaluations completed.
    pub evaluations: u64,
    /// Failed evaluations so far.
    pub failures: u64,
    /// Wall time of the run so far, s (summed over sessions).
    pub wall_s: f64,
    /// The best design so far.
    pub best: Option<BestRecord>,
    /// Byte length of generations.csv after the last completed generation.
    pub generations_bytes: u64,
    /// Byte length of evaluations.jsonl after the last completed generation.
    pub evaluations_bytes: u64,
    /// Why the run stopped, once it has finished.
    pub finished: Option<String>,
    /// [`crate::config_check::fingerprint`] of config.resolved.toml as the run wrote it (absent in
    /// checkpoints written before it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config_hash: Option<String>,
    /// That file's text, so that an edit can be reported key by key.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config_resolved: Option<String>,
    /// A multi-fidelity run's pool, pending confirmations and confirmed designs (absent in a
    /// single-fidelity run, whose checkpoint is as before). `best` above is then the best at the
    /// search's (low) fidelity.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub multi_fidelity: Option<crate::multi_fidelity::MultiFidelityState>,
}

impl Checkpoint {
    /// Writes the checkpoint atomically.
    pub fn save(&self, path: &Path) -> Result<(), RunError> {
        let text = serde_json::to_string(self).map_err(|e| RunError::Other(e.to_string()))?;
        atomic_write(path, text.as_bytes()).map_err(RunError::io(path))
    }

    /// Reads a checkpoint.
    pub fn load(path: &Path) -> Result<Self, RunError> {
        let text = std::fs::read_to_string(path).map_err(RunError::io(path))?;
        let c: Checkpoint = serde_json::from_str(&text).map_err(|e| RunError::Resume {
            dir: path.display().to_string(),
            reason: format!("checkpoint does not parse: {e}"),
        })?;
        if c.format != FORMAT {
            return Err(RunError::Resume {
                dir: path.display().to_string(),
                reason: format!("checkpoint format {} is not {FORMAT}", c.format),
            });
        }
        Ok(c)
    }

    /// The optimizer state, its invariants checked (a damaged or edited state is refused by name).
    pub fn solver(&self) -> Result<Solver, RunError> {
        Solver::from_json_checked(&self.solver)
            .map_err(|e| RunError::Other(format!("checkpoint solver state: {e}")))
    }

    /// Records `text` as the run's config.resolved.toml.
    pub fn record_config(&mut self, text: &str) {
        self.config_hash = Some(crate::config_check::fingerprint(text));
        self.config_resolved = Some(text.to_string());
    }
}

/// Checks a checkpoint against the run it is to continue, before anything is cut back or
/// written: the optimizer's dimension is the problem's, the counters agree, the best record is
/// whole, and config.resolved.toml (`current`) is the one the run started with or differs only in
/// [`crate::config_check::SAFE_TO_CHANGE`] keys. Returns notes for the user (a safe edit, an old checkpoint).
pub fn check_resume(
    dir: &std::path::Path,
    checkpoint: &Checkpoint,
    solver: &magevo_evolve::Solver,
    problem_dimension: usize,
    current: &str,
) -> Result<Vec<String>, crate::error::RunError> {
    use magevo_evolve::Optimizer;
    let refuse = |reason: String| crate::error::RunError::Resume {
        dir: dir.display().to_string(),
        reason,
    };
    if solver.dimension() != problem_dimension {
        return Err(refuse(format!(
            "checkpoint.json: the optimizer searches {} dimensions, the experiment's problem has {}",
            solver.dimension(),
            problem_dimension
        )));
    }
    if solver.generation() != checkpoint.generations_done {
        return Err(refuse(format!(
            "checkpoint.json: `generations_done` = {} but the optimizer state is at generation {}",
            checkpoint.generations_done,
            solver.generation()
        )));
    }
    if checkpoint.failures > checkpoint.evaluations {
        return Err(refuse(format!(
            "checkpoint.json: `failures` = {} exceeds `evaluations` = {}",
            checkpoint.failures, checkpoint.evaluations
        )));
    }
    if !(checkpoint.wall_s.is_finite() && checkpoint.wall_s >= 0.0) {
        return Err(refuse(format!(
            "checkpoint.json: `wall_s` = {} must be a finite number >= 0",
            checkpoint.wall_s
        )));
    }
    if let Some(b) = &checkpoint.best {
        if b.x.len() != problem_dimension {
            return Err(refuse(format!(
                "checkpoint.json: `best.x` has {} values, the problem has {} dimensions",
                b.x.len(),
                problem_dimension
            )));
        }
        if let Some(i) = b.x.iter().position(|v| !v.is_finite()) {
            return Err(refuse(format!(
                "checkpoint.json: `best.x[{i}]` = {} is not finite",
                b.x[i]
            )));
        }
        if !b.fitness.is_finite() {
            return Err(refuse(format!(
                "checkpoint.json: `best.fitness` = {} is not finite",
                b.fitness
            )));
        }
    }
    crate::config_check::check_config(
        dir,
        checkpoint.config_resolved.as_deref(),
        checkpoint.config_hash.as_deref(),
        current,
    )
}
