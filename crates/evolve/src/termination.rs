//! Why an optimizer stopped. The CMA-ES criteria follow pycma 4.x (`cma.evolution_strategy._CMAStopDict`);
//! the GA uses only the budget and target criteria.

use serde::{Deserialize, Serialize};

/// A termination criterion that fired. Each variant says what it means and what to do about it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TerminationReason {
    /// `max_evaluations` reached (pycma `maxfevals`). The budget is spent; raise it to search longer.
    MaxEvaluations,
    /// `max_generations` reached (pycma `maxiter`). The budget is spent; raise it to search longer.
    MaxGenerations,
    /// The best fitness reached `ftarget` (best <= ftarget). Success.
    FTarget,
    /// Fitness values of the last generation and of the recent history all lie within `tolfun`
    /// (pycma `tolfun`, default 1e-11). Converged (possibly to a local optimum: consider restarts).
    TolFun,
    /// The best fitness of the last 10+ generations changed by less than `tolfunhist` (default 1e-12).
    /// Converged or stuck on a plateau; consider restarts.
    TolFunHist,
    /// All coordinate standard deviations and the evolution path are below `tolx` (default 1e-11).
    /// The distribution has collapsed to a point: converged.
    TolX,
    /// No improvement of the best and median fitness over `tolstagnation` generations (pycma's
    /// default `100 + 100 n^1.5 / popsize`). Stagnation: restart, perhaps with a larger population.
    TolStagnation,
    /// The condition number of the covariance matrix exceeds `tolconditioncov` (default 1e14).
    /// Numerically ill-conditioned; rescale the variables or restart.
    TolConditionCov,
    /// sigma / sigma0 exceeds `tolupsigma` (default 1e20) times the largest sqrt-eigenvalue of C:
    /// "creeping" behaviour, typically an ill-posed or unbounded problem, or a far too small sigma0.
    TolUpSigma,
}

impl TerminationReason {
    /// pycma's name of the criterion (`maxfevals`, `tolx`, ...).
    pub fn pycma_name(&self) -> &'static str {
        match self {
            Self::MaxEvaluations => "maxfevals",
            Self::MaxGenerations => "maxiter",
            Self::FTarget => "ftarget",
            Self::TolFun => "tolfun",
            Self::TolFunHist => "tolfunhist",
            Self::TolX => "tolx",
            Self::TolStagnation => "tolstagnation",
            Self::TolConditionCov => "tolconditioncov",
            Self::TolUpSigma => "tolupsigma",
        }
    }

    /// True for the criteria that signal convergence/stagnation rather than a spent budget or a
    /// reached target (these are the ones IPOP/BIPOP restart on, and the ones
    /// `no_convergence_stop` switches off).
    pub fn is_convergence(&self) -> bool {
        !matches!(
            self,
            Self::MaxEvaluations | Self::MaxGenerations | Self::FTarget
        )
    }
}
