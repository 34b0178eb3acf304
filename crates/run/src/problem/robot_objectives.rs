//! [`RobotObjectives`]: a robot experiment's `objectives = [...]` as an objective vector per
//! candidate. The simulated objectives are evaluations of ordinary [`RobotProblem`]s on the
//! executor (so a cluster executor runs them as it runs a single-objective search): `distance`
//! the scenario with robust scoring off, `robust` the scenario as configured; the others are
//! measures of the decoded design ([`magevo_scenario::objectives`]). A candidate whose
//! simulation failed (an error, a blow-up, a timeout, no result) has no values: the optimizer is
//! told the worst value, +inf, for every objective, and the reason is recorded.

use super::black_box::Problem;
use super::evaluation::Evaluation;
use super::human::HumanReference;
use super::robot::RobotProblem;
use crate::error::RunError;
use crate::executor::Executor;
use crate::experiment::Experiment;
use magevo_scenario::objectives::{peak_field_key, Measure, Objective};
use magevo_scenario::{human_design, Design, DesignSpace, Scenario};
use std::sync::atomic::{AtomicBool, AtomicUsize};
use std::time::Duration;

/// One candidate's objective values and how its simulations ended.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectiveValues {
    /// Per objective, in the objectives' own units and sense; None when the candidate failed.
    pub values: Option<Vec<f64>>,
    /// How the simulation ended ("completed", "backward", ..., the first simulated objective's;
    /// "not-simulated" when no objective needs a simulation).
    pub reason: String,
    /// Why the candidate failed, when it did.
    pub error: Option<String>,
}

/// The objectives of a robot experiment and the problems that simulate them.
pub struct RobotObjectives {
    /// The checked objectives, in the file's order.
    pub objectives: Vec<Objective>,
    /// How a vector becomes a design.
    pub space: DesignSpace,
    /// The scenario with robust scoring off, for `distance`.
    pub nominal: Option<RobotProblem>,
    /// The scenario as configured (robust scoring on), for `robust`.
    pub robust: Option<RobotProblem>,
    /// The field's peak key (for `peak_field`).
    pub peak_key: Option<&'static str>,
}

impl RobotObjectives {
    /// The objectives of `exp`; None unless it is a robot experiment with `objectives`.
    pub fn of(exp: &Experiment) -> Result<Option<Self>, RunError> {
        let Some(objectives) = exp.robot_objectives()? else {
            return Ok(None);
        };
        let scenario = exp.scenario.clone().expect("a robot experiment");
        let space = exp.design_space().expect("a robot experiment");
        let timeout = Duration::from_secs_f64(exp.config.eval_timeout_s);
        let wants = |m: fn(&Measure) -> bool| objectives.iter().any(|o| m(&o.measure));
        let problem = |scenario: Scenario| RobotProblem {
            scenario,
            space: space.clone(),
            timeout,
        };
        let mut plain = scenario.clone();
        plain.config.fitness.robust.perturbations = 0;
        if scenario.config.fitness.robust.enabled() && !wants(|m| matches!(m, Measure::Robust)) {
            return Err(RunError::invalid(
                &exp.source,
                "objectives",
                "no `robust` entry",
                format!(
                    "a `robust` objective while scenario.fitness.robust.perturbations = {} (the \
                     distance objective is the unperturbed design's): add {{ name = \"robust\", \
                     sense = \"max\" }} or set the perturbations to 0",
                    scenario.config.fitness.robust.perturbations
                ),
            ));
        }
        Ok(Some(Self {
            nominal: wants(|m| matches!(m, Measure::Distance)).then(|| problem(plain)),
            robust: wants(|m| matches!(m, Measure::Robust)).then(|| problem(scenario.clone())),
            peak_key: peak_field_key(&scenario.config.field),
            objectives,
            space,
        }))
    }

    /// The front.csv columns, e.g. `distance_mm`, `directions`.
    pub fn columns(&self) -> Vec<String> {
        self.objectives.iter().map(|o| o.column.clone()).collect()
    }

    /// What the optimizer is told: each value minimised ([`Objective::minimised`]), +inf for
    /// every objective of a failed candidate. A candidate that broke a gait rule (its reason
    /// neither "completed" nor "not-simulated") keeps its penalised distance but is told the worst
    /// value of every objective measured on the design alone (directions, levels, volume, peak
    /// field): otherwise a flip with fewer directions than any walker is never dominated and sits
    /// on the front at its penalty. So every design that completed dominates every one that broke
    /// a rule, and the penalty still orders those among themselves, as Deb's constraint
    /// domination does. evaluations.jsonl keeps the measured values.
    pub fn minimised(&self, v: &ObjectiveValues) -> Vec<f64> {
        let broke_rule = !matches!(v.reason.as_str(), "completed" | "not-simulated");
        match &v.values {
            Some(values) => self
                .objectives
                .iter()
                .zip(values)
                .map(|(o, x)| {
                    if broke_rule && !o.simulated() {
                        f64::INFINITY
                    } else {
                        o.minimised(*x)
                    }
                })
                .collect(),
            None => vec![f64::INFINITY; self.objectives.len()],
        }
    }

    /// The objective values of a front member from what the optimizer was told.
    pub fn from_minimised(&self, minimised: &[f64]) -> Vec<f64> {
        self.objectives
            .iter()
            .zip(minimised)
            .map(|(o, x)| o.minimised(*x))
            .collect()
    }

    /// Evaluates a generation: the simulations on `executor` (candidate order), then each
    /// candidate's vector.
    pub fn evaluate(
        &self,
        candidates: &[Vec<f64>],
        executor: &dyn Executor,
        cancel: &AtomicBool,
        done: &AtomicUsize,
    ) -> Vec<ObjectiveValues> {
        let run = |p: &Option<RobotProblem>| {
            p.as_ref()
                .map(|p| executor.evaluate(p as &dyn Problem, candidates, cancel, done))
        };
        let nominal = run(&self.nominal);
        let robust = run(&self.robust);
        candidates
            .iter()
            .enumerate()
            .map(|(i, x)| {
                let design = self.space.decode(x);
                self.values(
                    design,
                    nominal.as_ref().map(|e| &e[i]),
                    robust.as_ref().map(|e| &e[i]),
                )
            })
            .collect()
    }

    /// The human design's objective values in the run's scenario (the searched keys at the
    /// scenario's own values), when the robot has the human design's 9 segments.
    pub fn human(
        &self,
        exp: &Experiment,
        executor: &dyn Executor,
    ) -> Option<(ObjectiveValues, Option<f64>)> {
        if self.space.segments != human_design().len() {
            return None;
        }
        let scenario = exp.scenario.as_ref()?;
        let settings = self
            .space
            .search_keys
            .iter()
            .map(|k| {
                (
                    k.key.clone(),
                    scenario.config.real(&k.key).unwrap_or(f64::NAN),
                )
            })
            .collect();
        let design = Design {
            magnetization: human_design(),
            settings,
        };
        let cancel = AtomicBool::new(false);
        let done = AtomicUsize::new(0);
        let run = |p: &Option<RobotProblem>| {
            p.as_ref().map(|p| {
                let human = HumanReference {
                    scenario: p.scenario.clone(),
                    timeout: p.timeout,
                };
                executor
                    .evaluate(&human, &[vec![]], &cancel, &done)
                    .swap_remove(0)
            })
        };
        let (nominal, robust) = (run(&self.nominal), run(&self.robust));
        let distance = nominal.as_ref().map(|e| e.fitness);
        Some((
            self.values(Ok(design), nominal.as_ref(), robust.as_ref()),
            distance,
        ))
    }

    fn values(
        &self,
        design: Result<Design, String>,
        nominal: Option<&Evaluation>,
        robust: Option<&Evaluation>,
    ) -> ObjectiveValues {
        let reason = nominal
            .or(robust)
            .map_or_else(|| "not-simulated".to_string(), |e| e.reason.clone());
        let design = match design {
            Ok(d) => d,
            Err(e) => {
                return ObjectiveValues {
                    values: None,
                    reason: "error".into(),
                    error: Some(e),
                }
            }
        };
        let failed = [nominal, robust]
            .into_iter()
            .flatten()
            .find(|e| e.failed() || !e.fitness.is_finite());
        if let Some(e) = failed {
            return ObjectiveValues {
                values: None,
                reason: e.reason.clone(),
                error: Some(
                    e.error
                        .clone()
                        .unwrap_or_else(|| format!("no fitness ({})", e.reason)),
                ),
            };
        }
        let values = self
            .objectives
            .iter()
            .map(|o| match o.measure {
                Measure::Distance => nominal.map_or(f64::NAN, |e| e.fitness),
                Measure::Robust => robust.map_or(f64::NAN, |e| e.fitness),
                _ => o.design_value(&design, self.peak_key).unwrap_or(f64::NAN),
            })
            .collect();
        ObjectiveValues {
            values: Some(values),
            reason,
            error: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::ExperimentOverrides;

    /// Regression: a design that flipped, with 3 directions where every walker had 4 or more,
    /// was told its penalty and its 3 directions, was never dominated, and sat on the front.
    #[test]
    fn a_rule_breaker_is_dominated_by_every_design_that_completed() {
        let o = ExperimentOverrides {
            sets: vec![
                "algorithm=\"nsga2\"".into(),
                "encoding={ encoding = \"direction\" }".into(),
                "objectives=[{ name = \"distance\", sense = \"max\" }, { name = \"directions\", sense = \"min\" }]".into(),
            ],
            ..Default::default()
        };
        let exp = Experiment::load(None, None, &o).unwrap();
        let r = RobotObjectives::of(&exp).unwrap().unwrap();
        let told = |distance: f64, directions: f64, reason: &str| {
            r.minimised(&ObjectiveValues {
                values: Some(vec![distance, directions]),
                reason: reason.into(),
                error: None,
            })
        };
        assert_eq!(told(0.5, 4.0, "completed"), vec![-0.5, 4.0]);
        assert_eq!(told(-41.2, 3.0, "backward"), vec![41.2, f64::INFINITY]);
        assert_eq!(told(-28.6, 3.0, "height"), vec![28.6, f64::INFINITY]);
        // Among rule breakers the penalty still orders them.
        let (a, b) = (told(-28.6, 3.0, "height"), told(-41.2, 2.0, "flip"));
        assert!(a[0] < b[0] && a[1] == b[1]);
    }
}
