//! What one optimization run is given beyond its experiment ([`OptimizeOptions`]) and what it
//! reports ([`RunSummary`]): shared by the single-objective run (`optimize`) and the
//! multi-objective one (`optimize_mo`), which sit above this module.

use crate::checkpoint::BestRecord;
use crate::run_loop::StopReason;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize};
use std::sync::Arc;
use std::time::Duration;

/// Options of one run, beyond the experiment.
#[derive(Clone, Default)]
pub struct OptimizeOptions {
    /// The run directory.
    pub out: PathBuf,
    /// Continue from the run directory's checkpoint.
    pub resume: bool,
    /// Set to stop after the current evaluations (Ctrl-C).
    pub cancel: Arc<AtomicBool>,
    /// Counts finished simulations, a multi-fidelity run's confirmations included (for a
    /// progress bar).
    pub evaluations_done: Arc<AtomicUsize>,
    /// Stop, resumably, once this much wall time has passed in this session.
    pub max_wall: Option<Duration>,
    /// Take over a stale lock of the run directory (its holder was killed): see [`crate::lock`].
    pub take_over_lock: bool,
}

/// What a finished (or stopped) run reports.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// Why it stopped.
    pub stop: StopReason,
    /// Generations completed.
    pub generations: u64,
    /// Evaluations completed.
    pub evaluations: u64,
    /// Failed evaluations.
    pub failures: u64,
    /// The best design and its fitness at the search's fidelity.
    pub best: Option<BestRecord>,
    /// A multi-fidelity run's best high-fidelity fitness (the design in best.toml); None without
    /// `[multi_fidelity]` or before a confirmation succeeded.
    pub best_confirmed: Option<f64>,
    /// Evaluations when the target was first reached (test functions), if it was.
    pub evaluations_to_target: Option<u64>,
    /// Wall time of the whole run, s.
    pub wall_s: f64,
}
