//! [`HumanReference`]: the human design in a run's scenario, the reference line of its figures.

use super::black_box::Problem;
use super::description::ProblemDescription;
use super::evaluation::Evaluation;
use super::robot::simulate_magnetization;
use crate::experiment::Experiment;
use magevo_evolve::Bounds;
use magevo_scenario::{human_design, Scenario};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// Evaluates the human design in a run's scenario whatever the candidate vector (it is not in
/// every encoding): the reference line of a run's figures.
pub struct HumanReference {
    /// The run's scenario.
    pub scenario: Scenario,
    /// Wall-clock limit of the evaluation.
    pub timeout: Duration,
}

impl HumanReference {
    /// The human reference of a robot experiment; None for a test function.
    pub fn of(exp: &Experiment) -> Option<Self> {
        Some(Self {
            scenario: exp.scenario.clone()?,
            timeout: Duration::from_secs_f64(exp.config.eval_timeout_s),
        })
    }
}

impl Problem for HumanReference {
    fn dimension(&self) -> usize {
        0
    }
    fn bounds(&self) -> Option<Bounds> {
        None
    }
    fn maximize(&self) -> bool {
        true
    }
    fn evaluate(&self, _x: &[f64], cancel: &AtomicBool) -> Evaluation {
        simulate_magnetization(&self.scenario, &human_design(), self.timeout, cancel, 1)
    }
    fn describe(&self) -> Option<ProblemDescription> {
        Some(ProblemDescription::Human {
            scenario: self.scenario.to_toml(),
            timeout_s: self.timeout.as_secs_f64(),
        })
    }
}
