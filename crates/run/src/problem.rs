//! The black box an optimizer sees: a vector in, a fitness out.
//!
//! [`RobotProblem`] decodes the vector into a design (a magnetization, and the values of any
//! searched scenario keys) and simulates the scenario;
//! [`TestFunctionProblem`] evaluates a standard test function. Both report an [`Evaluation`],
//! whose failure cases carry their reason instead of aborting the run.

use crate::remote::ProblemDescription;
use magevo_evolve::{test_functions, Bounds};
use magevo_scenario::{
    DesignSpace, NoObserver, Outcome, RunLimits, Scenario, Termination, TrajectoryRow,
};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

/// The result of evaluating one candidate. Serializable, so remote workers can send it back.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Evaluation {
    /// Fitness in the problem's own units and sense (mm walked, higher is better, for a robot;
    /// f, lower is better, for a test function). Failures carry their penalty value.
    pub fitness: f64,
    /// Displacement of the robot, mm (= fitness for test functions).
    pub distance_mm: f64,
    /// "completed", "backward", "height", "simulation-failed", "timeout", "cancelled", "error".
    pub reason: String,
    /// True unless the evaluation ran to its end.
    pub terminated_early: bool,
    /// An error message when the evaluation failed.
    pub error: Option<String>,
    /// Wall time, s.
    pub wall_s: f64,
    /// The segment trajectory (robots only).
    pub trajectory: Option<Vec<TrajectoryRow>>,
    /// Each particle sampling's fitness when the scenario scores a design over several
    /// (`fitness.samplings` > 1), sampling 0 first; empty otherwise.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sampling_fitness_mm: Vec<f64>,
}

impl Evaluation {
    /// An evaluation that produced no result (a panic, a bad candidate, a lost cluster task):
    /// `reason` says how it ended, `error` why; no fitness (NaN, which the optimizers rank worst).
    pub fn without_result(reason: &str, error: String) -> Self {
        Self {
            fitness: f64::NAN,
            distance_mm: 0.0,
            reason: reason.into(),
            terminated_early: true,
            error: Some(error),
            wall_s: 0.0,
            trajectory: None,
            sampling_fitness_mm: Vec::new(),
        }
    }

    /// The evaluation of a simulation that ran (to its end or to a rule, a blow-up, a limit).
    pub fn from_outcome(o: Outcome, wall_s: f64) -> Self {
        Self {
            fitness: o.fitness_mm,
            distance_mm: o.distance_mm,
            reason: o.termination.name().to_string(),
            terminated_early: o.terminated_early,
            error: match &o.termination {
                Termination::SimulationFailed { error, .. } => Some(error.clone()),
                _ => None,
            },
            wall_s,
            trajectory: Some(o.trajectory),
            sampling_fitness_mm: Vec::new(),
        }
    }

    /// True when this evaluation is a failure (an error, a numerical blow-up, a timeout).
    pub fn failed(&self) -> bool {
        self.error.is_some()
            || matches!(
                self.reason.as_str(),
                "simulation-failed" | "timeout" | "error"
            )
    }
}

/// A black-box objective.
pub trait Problem: Sync {
    /// Number of reals.
    fn dimension(&self) -> usize;
    /// Box bounds, if the search space has them.
    fn bounds(&self) -> Option<Bounds>;
    /// A box for algorithms that need one (the GA) when the problem itself is unbounded.
    fn fallback_bounds(&self) -> Option<Bounds> {
        None
    }
    /// True when higher fitness is better (robots); the optimizers minimise −fitness then.
    fn maximize(&self) -> bool;
    /// Evaluates one candidate. Never panics on bad input: failures are in the [`Evaluation`].
    fn evaluate(&self, x: &[f64], cancel: &AtomicBool) -> Evaluation;
    /// The problem as data, for an executor that evaluates in other processes or on other
    /// machines; None when it cannot be sent (the executor then refuses it).
    fn describe(&self) -> Option<ProblemDescription> {
        None
    }
    /// The value the optimizer minimises.
    fn cost(&self, e: &Evaluation) -> f64 {
        let c = if self.maximize() {
            -e.fitness
        } else {
            e.fitness
        };
        if c.is_finite() {
            c
        } else {
            f64::INFINITY
        }
    }
}

/// A robot scenario searched through a design space.
pub struct RobotProblem {
    /// The scenario (its magnetization is replaced by each candidate's, and its searched keys by
    /// the candidate's values).
    pub scenario: Scenario,
    /// How a vector becomes a design.
    pub space: DesignSpace,
    /// Wall-clock limit of one evaluation.
    pub timeout: Duration,
}

impl RobotProblem {
    /// Simulates one magnetization in the problem's own scenario (the human reference).
    pub fn simulate_design(&self, magnetization: &[[f64; 2]], cancel: &AtomicBool) -> Evaluation {
        simulate_magnetization(&self.scenario, magnetization, self.timeout, cancel)
    }
}

/// Scores one magnetization in `scenario` over its `fitness.samplings` particle samplings, a
/// failure recorded in the [`Evaluation`]. With one sampling this is the one simulation; with
/// several, see [`combine_samplings`]. `timeout` bounds them all.
pub fn simulate_magnetization(
    scenario: &Scenario,
    magnetization: &[[f64; 2]],
    timeout: Duration,
    cancel: &AtomicBool,
) -> Evaluation {
    let samplings = scenario.config.fitness.samplings;
    if samplings <= 1 {
        return simulate_one(scenario, magnetization, timeout, cancel);
    }
    let start = Instant::now();
    let mut evals = Vec::with_capacity(samplings as usize);
    for k in 0..samplings {
        let left = timeout.saturating_sub(start.elapsed());
        let mut e = simulate_sampling(scenario, k, magnetization, left, cancel);
        // A cancelled or timed-out sampling ends the evaluation: the rest could not count.
        if matches!(e.reason.as_str(), "cancelled" | "timeout") {
            e.wall_s = start.elapsed().as_secs_f64();
            return e;
        }
        evals.push(e);
    }
    combine_samplings(evals, start.elapsed().as_secs_f64())
}

/// Simulates the `k`-th particle sampling of `scenario` ([`Scenario::sampling_variant`]); an
/// error names the sampling.
pub fn simulate_sampling(
    scenario: &Scenario,
    k: u32,
    magnetization: &[[f64; 2]],
    timeout: Duration,
    cancel: &AtomicBool,
) -> Evaluation {
    let samplings = scenario.config.fitness.samplings;
    let mut e = match scenario.sampling_variant(k) {
        Ok(v) => simulate_one(&v, magnetization, timeout, cancel),
        Err(e) => set_up_failure(scenario, e.to_string(), Instant::now()),
    };
    if let Some(err) = e.error.take() {
        e.error = Some(format!("sampling {k} of {samplings}: {err}"));
    }
    e
}

/// One evaluation from the evaluations of a design's samplings, sampling 0 first: the fitness
/// and distance are their means (each sampling's fitness is kept in `sampling_fitness_mm`); the reason is the worst sampling's (a design that breaks a rule
/// in one sampling is reported as breaking it); the error is the first failed sampling's; the
/// trajectory is sampling 0's.
pub fn combine_samplings(mut evals: Vec<Evaluation>, wall_s: f64) -> Evaluation {
    if evals.is_empty() {
        return Evaluation::without_result("error", "no sampling was simulated".into());
    }
    let n = evals.len() as f64;
    let reason = evals
        .iter()
        .min_by(|a, b| a.fitness.total_cmp(&b.fitness))
        .map_or_else(String::new, |w| w.reason.clone());
    let fitness = evals.iter().map(|e| e.fitness).sum::<f64>() / n;
    let distance_mm = evals.iter().map(|e| e.distance_mm).sum::<f64>() / n;
    let terminated_early = evals.iter().any(|e| e.terminated_early);
    let error = evals.iter().find_map(|e| e.error.clone());
    let sampling_fitness_mm = evals.iter().map(|e| e.fitness).collect();
    let trajectory = evals.swap_remove(0).trajectory;
    Evaluation {
        fitness,
        distance_mm,
        reason,
        terminated_early,
        error,
        wall_s,
        trajectory,
        sampling_fitness_mm,
    }
}

/// One simulation of one magnetization in `scenario`, a failure recorded in the [`Evaluation`].
fn simulate_one(
    scenario: &Scenario,
    magnetization: &[[f64; 2]],
    timeout: Duration,
    cancel: &AtomicBool,
) -> Evaluation {
    let start = Instant::now();
    let limits = RunLimits {
        wall_timeout: Some(timeout),
        cancel: Some(cancel),
    };
    match scenario.simulate(magnetization, limits, &mut NoObserver) {
        Ok(o) => Evaluation::from_outcome(o, start.elapsed().as_secs_f64()),
        Err(e) => set_up_failure(scenario, e.to_string(), start),
    }
}

/// A set-up failure scores like a blow-up in the very first step: the worst penalty.
fn set_up_failure(scenario: &Scenario, error: String, start: Instant) -> Evaluation {
    Evaluation {
        fitness: scenario.config.fitness.penalty_mm_s / scenario.dt(),
        distance_mm: 0.0,
        reason: "error".into(),
        terminated_early: true,
        error: Some(error),
        wall_s: start.elapsed().as_secs_f64(),
        trajectory: None,
        sampling_fitness_mm: Vec::new(),
    }
}

impl Problem for RobotProblem {
    fn dimension(&self) -> usize {
        self.space.dimension()
    }
    fn bounds(&self) -> Option<Bounds> {
        self.space
            .bounds()
            .map(|(lower, upper)| Bounds { lower, upper })
    }
    fn fallback_bounds(&self) -> Option<Bounds> {
        // Angles are periodic: one full turn covers every direction; a searched key's gene
        // covers its range on [−1, 1].
        let angles = self.space.encoding.dimension(self.space.segments);
        let keys = self.space.search_keys.len();
        let pi = std::f64::consts::PI;
        let mut lower = vec![-pi; angles];
        let mut upper = vec![pi; angles];
        lower.extend(std::iter::repeat_n(-1.0, keys));
        upper.extend(std::iter::repeat_n(1.0, keys));
        Some(Bounds { lower, upper })
    }
    fn maximize(&self) -> bool {
        true
    }
    fn describe(&self) -> Option<ProblemDescription> {
        Some(ProblemDescription::Robot {
            scenario: self.scenario.to_toml(),
            space: self.space.clone(),
            timeout_s: self.timeout.as_secs_f64(),
        })
    }
    fn evaluate(&self, x: &[f64], cancel: &AtomicBool) -> Evaluation {
        let start = Instant::now();
        let design = match self.space.decode(x) {
            Ok(d) => d,
            Err(e) => return set_up_failure(&self.scenario, e, start),
        };
        if design.settings.is_empty() {
            return self.simulate_design(&design.magnetization, cancel);
        }
        match self
            .scenario
            .with_overrides(&design.overrides(), "the candidate's searched keys")
        {
            Ok(s) => simulate_magnetization(&s, &design.magnetization, self.timeout, cancel),
            Err(e) => set_up_failure(&self.scenario, e.to_string(), start),
        }
    }
}

/// Parses "NAME:N" into a test function name and a dimension.
pub fn parse_objective(spec: &str) -> Result<(String, usize), String> {
    let (name, n) = spec
        .split_once(':')
        .ok_or_else(|| format!("expected NAME:N such as sphere:10, got {spec:?}"))?;
    let n: usize = n
        .parse()
        .map_err(|_| format!("the dimension after ':' must be a whole number, got {n:?}"))?;
    if n == 0 || n > 10_000 {
        return Err(format!(
            "the dimension must be between 1 and 10000, got {n}"
        ));
    }
    test_functions::by_name(name).map_err(|e| e.to_string())?;
    Ok((name.to_string(), n))
}

/// A standard test function (minimised).
pub struct TestFunctionProblem {
    /// Its name.
    pub name: String,
    /// Its dimension.
    pub n: usize,
    f: test_functions::TestFunction,
}

impl TestFunctionProblem {
    /// From "NAME:N".
    pub fn new(spec: &str) -> Result<Self, String> {
        let (name, n) = parse_objective(spec)?;
        let f = test_functions::by_name(&name).map_err(|e| e.to_string())?;
        Ok(Self { name, n, f })
    }
}

impl Problem for TestFunctionProblem {
    fn dimension(&self) -> usize {
        self.n
    }
    fn bounds(&self) -> Option<Bounds> {
        None
    }
    fn fallback_bounds(&self) -> Option<Bounds> {
        // The usual domain of the standard test functions (as in BBOB).
        Some(Bounds {
            lower: vec![-5.0; self.n],
            upper: vec![5.0; self.n],
        })
    }
    fn maximize(&self) -> bool {
        false
    }
    fn describe(&self) -> Option<ProblemDescription> {
        Some(ProblemDescription::TestFunction {
            spec: format!("{}:{}", self.name, self.n),
        })
    }
    fn evaluate(&self, x: &[f64], _cancel: &AtomicBool) -> Evaluation {
        let start = Instant::now();
        let v = (self.f)(x);
        Evaluation {
            fitness: v,
            distance_mm: v,
            reason: "completed".into(),
            terminated_early: false,
            error: (!v.is_finite()).then(|| "the function value is not finite".to_string()),
            wall_s: start.elapsed().as_secs_f64(),
            trajectory: None,
            sampling_fitness_mm: Vec::new(),
        }
    }
}
