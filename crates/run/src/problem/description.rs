//! Problems as data: a [`ProblemDescription`] is everything a worker in another process (or on
//! another machine) needs to rebuild the very problem the driver evaluates, so that a cluster
//! executor can send one description per batch and candidates as plain vectors. Scenarios travel
//! as their resolved TOML, whose reals print exactly, so a rebuilt problem gives the same bits.
//! Each problem describes itself ([`super::Problem::describe`]); `rebuild` turns a description back
//! into its problem.

use crate::error::RunError;
use magevo_scenario::DesignSpace;
use serde::{Deserialize, Serialize};

/// A problem described as data (JSON on the wire).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "problem", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ProblemDescription {
    /// A robot searched through a design space ([`super::RobotProblem`]).
    Robot {
        /// The scenario's resolved TOML.
        scenario: String,
        /// How a vector becomes a design.
        space: DesignSpace,
        /// Wall-clock limit of one evaluation, s.
        timeout_s: f64,
    },
    /// The human design in a scenario, whatever the candidate ([`super::HumanReference`]).
    Human {
        /// The scenario's resolved TOML.
        scenario: String,
        /// Wall-clock limit of the evaluation, s.
        timeout_s: f64,
    },
    /// A list of simulations: candidate `[i]` simulates the i-th job, a magnetization in one of
    /// the scenarios (what `verify` runs).
    Simulations {
        /// Each scenario's resolved TOML and its evaluation timeout in s.
        scenarios: Vec<(String, f64)>,
        /// (index into `scenarios`, per-segment magnetization) per job.
        jobs: Vec<(usize, Vec<[f64; 2]>)>,
        /// Threads of each simulation (results are the same for any count); 1 if absent.
        #[serde(default = "one_thread")]
        threads: usize,
    },
    /// A multi-fidelity run's batch ([`super::multi_fidelity::FidelityBatch`]): a candidate's
    /// leading gene picks the problem, the rest is the design.
    MultiFidelity {
        /// The search's problem.
        low: Box<ProblemDescription>,
        /// The confirmations' problem.
        high: Box<ProblemDescription>,
    },
    /// A standard test function, "NAME:N".
    TestFunction {
        /// The objective, e.g. "sphere:10".
        spec: String,
    },
}

impl ProblemDescription {
    /// As JSON (what a cluster executor sends).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a problem description serializes")
    }

    /// From JSON.
    pub fn from_json(text: &str) -> Result<Self, RunError> {
        serde_json::from_str(text)
            .map_err(|e| RunError::Other(format!("not a problem description: {e}")))
    }
}

fn one_thread() -> usize {
    1
}
