//! [`SimulationList`]: a batch of (scenario, magnetization) simulations as one problem, so that an
//! executor runs them in parallel (what `verify` does); candidate `[i]` is the i-th job.

use super::black_box::Problem;
use super::description::ProblemDescription;
use super::evaluation::Evaluation;
use super::robot::simulate_magnetization;
use magevo_evolve::Bounds;
use magevo_scenario::Scenario;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// Evaluates the i-th of a list of (scenario, magnetization) jobs (the candidate vector is `[i]`).
pub struct SimulationList {
    scenarios: Vec<(Scenario, Duration)>,
    jobs: Vec<(usize, Vec<[f64; 2]>)>,
    threads: usize,
}

impl SimulationList {
    /// Every job's scenario index must be in `scenarios`. Each simulation runs on one thread.
    pub fn new(scenarios: Vec<(Scenario, Duration)>, jobs: Vec<(usize, Vec<[f64; 2]>)>) -> Self {
        Self {
            scenarios,
            jobs,
            threads: 1,
        }
    }

    /// Each simulation on `threads` threads (at least 1), for a batch with fewer jobs than the
    /// executor has workers; the results are the same for any count.
    pub fn with_threads(mut self, threads: usize) -> Self {
        self.threads = threads.max(1);
        self
    }

    /// The distinct scenarios, each with its evaluation timeout.
    pub fn scenarios(&self) -> &[(Scenario, Duration)] {
        &self.scenarios
    }
}

impl Problem for SimulationList {
    fn dimension(&self) -> usize {
        1
    }
    fn bounds(&self) -> Option<Bounds> {
        None
    }
    fn maximize(&self) -> bool {
        true
    }
    fn evaluate(&self, x: &[f64], cancel: &AtomicBool) -> Evaluation {
        let job = x.first().map(|i| *i as usize);
        let Some((scenario, magnetization)) = job.and_then(|i| self.jobs.get(i)) else {
            return Evaluation::without_result(
                "error",
                format!("no simulation job {x:?} of {}", self.jobs.len()),
            );
        };
        let (scenario, timeout) = &self.scenarios[*scenario];
        simulate_magnetization(scenario, magnetization, *timeout, cancel, self.threads)
    }
    fn describe(&self) -> Option<ProblemDescription> {
        Some(ProblemDescription::Simulations {
            scenarios: self
                .scenarios
                .iter()
                .map(|(s, t)| (s.to_toml(), t.as_secs_f64()))
                .collect(),
            jobs: self.jobs.clone(),
            threads: self.threads,
        })
    }
}
