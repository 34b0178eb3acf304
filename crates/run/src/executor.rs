//! Executors: where a generation's evaluations run.
//!
//! The local executor runs one evaluation per worker thread and returns the results in candidate
//! order, so the number of threads never changes a result. A cluster executor implements the same
//! trait (the Python package drives Ray through the same ask/tell seam).

use crate::problem::{Evaluation, Problem};
use rayon::prelude::*;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Runs a batch of evaluations.
pub trait Executor {
    /// Evaluates every candidate; the result at index i belongs to candidate i. `done` is
    /// incremented as evaluations finish (for progress bars).
    fn evaluate(
        &self,
        problem: &dyn Problem,
        candidates: &[Vec<f64>],
        cancel: &AtomicBool,
        done: &AtomicUsize,
    ) -> Vec<Evaluation>;
    /// Number of evaluations that run at once.
    fn workers(&self) -> usize;
    /// Threads each of a batch of `jobs` 3D simulations may take, so that a batch smaller than
    /// the workers still uses them (a `verify` of one design). 1 unless the executor knows its
    /// workers are this machine's cores.
    fn threads_per_simulation(&self, _jobs: usize) -> usize {
        1
    }
}

/// The most threads one simulation takes by default (a lone `simulate`, a small `verify` batch):
/// two were measured to pay on the walker's half strip (docs/performance.md); more were not
/// measured here.
pub const MAX_DEFAULT_THREADS: usize = 4;

/// Evaluations on a local thread pool, one simulation per thread.
pub struct LocalExecutor {
    pool: rayon::ThreadPool,
}

/// The most local workers: 4 per core this machine reports, and at least 64. Each worker is a
/// thread running one simulation; past the cores they only share them, and a typo (100000) would
/// otherwise spend minutes starting threads before the first evaluation.
pub fn max_workers() -> usize {
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    (4 * cores).max(64)
}

impl LocalExecutor {
    /// A pool of `workers` threads (0 = one per core), at most [`max_workers`].
    pub fn new(workers: usize) -> Result<Self, String> {
        let cores = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1);
        let n = if workers == 0 { cores } else { workers };
        if n > max_workers() {
            return Err(format!(
                "workers = {n} (--workers or the experiment's `workers`): at most {} here (4 per \
                 core, {cores} cores, and at least 64); more threads only share the same cores",
                max_workers()
            ));
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .thread_name(|i| format!("magevo-worker-{i}"))
            .build()
            .map(|pool| Self { pool })
            .map_err(|e| format!("cannot start {n} worker threads: {e}"))
    }
}

/// Evaluates one candidate, turning a panic into a recorded failure.
pub fn evaluate_guarded(problem: &dyn Problem, x: &[f64], cancel: &AtomicBool) -> Evaluation {
    match catch_unwind(AssertUnwindSafe(|| problem.evaluate(x, cancel))) {
        Ok(e) => e,
        Err(payload) => {
            let msg = payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            Evaluation::without_result("error", format!("the evaluation panicked: {msg}"))
        }
    }
}

impl Executor for LocalExecutor {
    fn evaluate(
        &self,
        problem: &dyn Problem,
        candidates: &[Vec<f64>],
        cancel: &AtomicBool,
        done: &AtomicUsize,
    ) -> Vec<Evaluation> {
        self.pool.install(|| {
            candidates
                .par_iter()
                .with_max_len(1)
                .map(|x| {
                    let e = evaluate_guarded(problem, x, cancel);
                    done.fetch_add(1, Ordering::Relaxed);
                    e
                })
                .collect()
        })
    }
    fn workers(&self) -> usize {
        self.pool.current_num_threads()
    }
    /// The workers shared among the jobs, at most [`MAX_DEFAULT_THREADS`] each: the local pool's
    /// workers are this machine's threads.
    fn threads_per_simulation(&self, jobs: usize) -> usize {
        (self.workers() / jobs.max(1)).clamp(1, MAX_DEFAULT_THREADS)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_batch_smaller_than_the_pool_shares_its_workers_out() {
        let pool = LocalExecutor::new(8).unwrap();
        let shares: Vec<usize> = [1, 2, 3, 8, 20]
            .iter()
            .map(|&jobs| pool.threads_per_simulation(jobs))
            .collect();
        // At most MAX_DEFAULT_THREADS each, at least one.
        assert_eq!(shares, [4, 4, 2, 1, 1]);
        assert_eq!(LocalExecutor::new(2).unwrap().threads_per_simulation(2), 1);
    }
}
