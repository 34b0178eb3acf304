//! The black box an optimizer sees: a vector in, a fitness out.
//!
//! [`RobotProblem`] decodes the vector into a magnetization and simulates the scenario;
//! [`TestFunctionProblem`] evaluates a standard test function. Both report an [`Evaluation`],
//! whose failure cases carry their reason instead of aborting the run.

use magevo_evolve::{test_functions, Bounds};
use magevo_scenario::{Encoding, NoObserver, RunLimits, Scenario, TrajectoryRow};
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
}

impl Evaluation {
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

/// A robot scenario searched through a design encoding.
pub struct RobotProblem {
    /// The scenario (its magnetization is replaced by each candidate's).
    pub scenario: Scenario,
    /// How a vector becomes a design.
    pub encoding: Encoding,
    /// Wall-clock limit of one evaluation.
    pub timeout: Duration,
}

impl RobotProblem {
    /// Simulates one magnetization (used for the human reference and by `verify`).
    pub fn simulate_design(&self, magnetization: &[[f64; 2]], cancel: &AtomicBool) -> Evaluation {
        let start = Instant::now();
        let limits = RunLimits {
            wall_timeout: Some(self.timeout),
            cancel: Some(cancel),
        };
        match self
            .scenario
            .simulate(magnetization, limits, &mut NoObserver)
        {
            Ok(o) => Evaluation {
                fitness: o.fitness_mm,
                distance_mm: o.distance_mm,
                reason: o.termination.name().to_string(),
                terminated_early: o.terminated_early,
                error: match &o.termination {
                    magevo_scenario::Termination::SimulationFailed { error, .. } => {
                        Some(error.clone())
                    }
                    _ => None,
                },
                wall_s: start.elapsed().as_secs_f64(),
                trajectory: Some(o.trajectory),
            },
            Err(e) => self.failure(e.to_string(), start),
        }
    }

    fn failure(&self, error: String, start: Instant) -> Evaluation {
        // A set-up failure scores like a blow-up in the very first step: the worst penalty.
        let dt = self.scenario.dt();
        Evaluation {
            fitness: self.scenario.config.fitness.penalty_mm_s / dt,
            distance_mm: 0.0,
            reason: "error".into(),
            terminated_early: true,
            error: Some(error),
            wall_s: start.elapsed().as_secs_f64(),
            trajectory: None,
        }
    }
}

impl Problem for RobotProblem {
    fn dimension(&self) -> usize {
        self.encoding.dimension(self.scenario.config.robot.segments)
    }
    fn bounds(&self) -> Option<Bounds> {
        self.encoding
            .bounds(self.scenario.config.robot.segments)
            .map(|(lower, upper)| Bounds { lower, upper })
    }
    fn fallback_bounds(&self) -> Option<Bounds> {
        // Angles are periodic: one full turn covers every direction.
        let n = self.dimension();
        let pi = std::f64::consts::PI;
        Some(Bounds {
            lower: vec![-pi; n],
            upper: vec![pi; n],
        })
    }
    fn maximize(&self) -> bool {
        true
    }
    fn evaluate(&self, x: &[f64], cancel: &AtomicBool) -> Evaluation {
        match self.encoding.decode(x, self.scenario.config.robot.segments) {
            Ok(m) => self.simulate_design(&m, cancel),
            Err(e) => self.failure(e, Instant::now()),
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
        }
    }
}
