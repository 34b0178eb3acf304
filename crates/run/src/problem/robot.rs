//! [`RobotProblem`]: a vector decoded into a design (a magnetization, and the values of any
//! searched scenario keys) and simulated in the scenario; and the simulations every robot problem
//! shares ([`simulate_magnetization`] over the scenario's particle samplings).

use super::black_box::Problem;
use super::description::ProblemDescription;
use super::evaluation::Evaluation;
use magevo_evolve::Bounds;
use magevo_scenario::robust::{self, Aggregate};
use magevo_scenario::{DesignSpace, EngineOptions, NoObserver, RunLimits, Scenario};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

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
        simulate_magnetization(&self.scenario, magnetization, self.timeout, cancel, 1)
    }
}

/// Scores one magnetization in `scenario` over its `fitness.samplings` particle samplings, a
/// failure recorded in the [`Evaluation`]. With one sampling this is the one simulation; with
/// several, see [`combine_samplings`]. With `fitness.robust.perturbations` > 0, each of the
/// perturbed copies is scored so and the scores aggregated ([`simulate_robust`]). `timeout`
/// bounds them all.
pub fn simulate_magnetization(
    scenario: &Scenario,
    magnetization: &[[f64; 2]],
    timeout: Duration,
    cancel: &AtomicBool,
    threads: usize,
) -> Evaluation {
    if scenario.config.fitness.robust.enabled() {
        return simulate_robust(scenario, magnetization, timeout, cancel, threads);
    }
    let samplings = scenario.config.fitness.samplings;
    if samplings <= 1 {
        return simulate_one(scenario, magnetization, timeout, cancel, threads);
    }
    let start = Instant::now();
    let mut evals = Vec::with_capacity(samplings as usize);
    for k in 0..samplings {
        let left = timeout.saturating_sub(start.elapsed());
        let mut e = simulate_sampling(scenario, k, magnetization, left, cancel, threads);
        // A cancelled or timed-out sampling ends the evaluation: the rest could not count.
        if matches!(e.reason.as_str(), "cancelled" | "timeout") {
            e.wall_s = start.elapsed().as_secs_f64();
            return e;
        }
        evals.push(e);
    }
    combine_samplings(evals, start.elapsed().as_secs_f64())
}

/// Scores one magnetization over the K perturbed copies of `scenario` and of the design that
/// `fitness.robust` draws for it (the draws are seeded by the design itself, so the same design
/// scores alike on any thread, worker or resume): each copy scored as a design is without robust
/// scoring (over its samplings), then combined by [`combine_perturbations`].
pub fn simulate_robust(
    scenario: &Scenario,
    magnetization: &[[f64; 2]],
    timeout: Duration,
    cancel: &AtomicBool,
    threads: usize,
) -> Evaluation {
    let start = Instant::now();
    let robust = &scenario.config.fitness.robust;
    let design: Vec<f64> = magnetization.iter().flatten().copied().collect();
    let draws = robust.draw(magnetization.len(), robust.stream_seed(&design));
    let k_all = draws.len();
    let mut evals = Vec::with_capacity(k_all);
    for (k, p) in draws.iter().enumerate() {
        let left = timeout.saturating_sub(start.elapsed());
        let mut e = match p.scenario(scenario, k) {
            Ok(s) => {
                simulate_magnetization(&s, &p.magnetization(magnetization), left, cancel, threads)
            }
            Err(e) => set_up_failure(scenario, e.to_string(), Instant::now()),
        };
        if let Some(err) = e.error.take() {
            e.error = Some(format!("perturbation {k} of {k_all}: {err}"));
        }
        // A cancelled or timed-out copy ends the evaluation: the rest could not count.
        if matches!(e.reason.as_str(), "cancelled" | "timeout") {
            e.wall_s = start.elapsed().as_secs_f64();
            return e;
        }
        evals.push(e);
    }
    combine_perturbations(
        evals,
        robust.aggregate,
        robust.cvar_fraction,
        start.elapsed().as_secs_f64(),
    )
}

/// One evaluation from the evaluations of a design's perturbed copies, in the order drawn: the
/// fitness is their aggregate (mean, worst or CVaR; each copy's fitness is kept in
/// `perturbation_fitness_mm`), the distance their mean; the reason is the worst copy's; the
/// error the first failed copy's; the trajectory copy 0's.
pub fn combine_perturbations(
    mut evals: Vec<Evaluation>,
    aggregate: Aggregate,
    cvar_fraction: f64,
    wall_s: f64,
) -> Evaluation {
    let each: Vec<f64> = evals.iter().map(|e| e.fitness).collect();
    let Some(fitness) = robust::aggregate(&each, aggregate, cvar_fraction) else {
        return Evaluation::without_result("error", "no perturbation was simulated".into());
    };
    let n = evals.len() as f64;
    let reason = evals
        .iter()
        .min_by(|a, b| a.fitness.total_cmp(&b.fitness))
        .map_or_else(String::new, |w| w.reason.clone());
    let distance_mm = evals.iter().map(|e| e.distance_mm).sum::<f64>() / n;
    let terminated_early = evals.iter().any(|e| e.terminated_early);
    let error = evals.iter().find_map(|e| e.error.clone());
    let first = evals.swap_remove(0);
    Evaluation {
        fitness,
        distance_mm,
        reason,
        terminated_early,
        error,
        wall_s,
        trajectory: first.trajectory,
        sampling_fitness_mm: Vec::new(),
        perturbation_fitness_mm: each,
    }
}

/// Simulates the `k`-th particle sampling of `scenario` ([`Scenario::sampling_variant`]); an
/// error names the sampling.
pub fn simulate_sampling(
    scenario: &Scenario,
    k: u32,
    magnetization: &[[f64; 2]],
    timeout: Duration,
    cancel: &AtomicBool,
    threads: usize,
) -> Evaluation {
    let samplings = scenario.config.fitness.samplings;
    let mut e = match scenario.sampling_variant(k) {
        Ok(v) => simulate_one(&v, magnetization, timeout, cancel, threads),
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
        perturbation_fitness_mm: Vec::new(),
    }
}

/// One simulation of one magnetization in `scenario`, a failure recorded in the [`Evaluation`].
fn simulate_one(
    scenario: &Scenario,
    magnetization: &[[f64; 2]],
    timeout: Duration,
    cancel: &AtomicBool,
    threads: usize,
) -> Evaluation {
    let start = Instant::now();
    let limits = RunLimits {
        wall_timeout: Some(timeout),
        cancel: Some(cancel),
    };
    let engine = EngineOptions {
        threads,
        ..Default::default()
    };
    match scenario.simulate_on(magnetization, limits, &mut NoObserver, engine) {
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
        perturbation_fitness_mm: Vec::new(),
    }
}

/// The box of a design space without one of its own: angles are periodic, so one full turn
/// covers every direction; a searched key's gene covers its range on [−1, 1].
fn periodic_box(space: &DesignSpace) -> Bounds {
    let angles = space.encoding.dimension(space.segments);
    let keys = space.search_keys.len();
    let pi = std::f64::consts::PI;
    let mut lower = vec![-pi; angles];
    let mut upper = vec![pi; angles];
    lower.extend(std::iter::repeat_n(-1.0, keys));
    upper.extend(std::iter::repeat_n(1.0, keys));
    Bounds { lower, upper }
}

/// The box a search that needs one draws its designs in (the multi-objective solvers draw
/// their first population uniformly in it): the design space's own bounds, else
/// [`RobotProblem`]'s fallback box.
pub fn search_box(space: &DesignSpace) -> Bounds {
    match space.bounds() {
        Some((lower, upper)) => Bounds { lower, upper },
        None => periodic_box(space),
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
        Some(periodic_box(&self.space))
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
            .with_reals(&design.settings, "the candidate's searched keys")
        {
            Ok(s) => simulate_magnetization(&s, &design.magnetization, self.timeout, cancel, 1),
            Err(e) => set_up_failure(&self.scenario, e.to_string(), start),
        }
    }
}
