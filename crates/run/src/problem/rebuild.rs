//! From a [`ProblemDescription`] back to the problem it describes (what a worker in another
//! process does before it evaluates the candidates it is sent).

use super::black_box::Problem;
use super::description::ProblemDescription;
use super::human::HumanReference;
use super::multi_fidelity::OwnedFidelityBatch;
use super::robot::RobotProblem;
use super::simulations::SimulationList;
use super::test_function::TestFunctionProblem;
use crate::error::RunError;
use magevo_scenario::overrides::parse_table;
use magevo_scenario::Scenario;
use std::time::Duration;

/// Rebuilds a scenario from its resolved TOML.
fn scenario_from_toml(text: &str) -> Result<Scenario, RunError> {
    let source = "the driver's scenario";
    Ok(Scenario::from_table(parse_table(text, source)?, source)?)
}

fn timeout(s: f64) -> Result<Duration, RunError> {
    Duration::try_from_secs_f64(s)
        .map_err(|_| RunError::Other(format!("an evaluation timeout must be >= 0 s, got {s}")))
}

impl ProblemDescription {
    /// The problem this describes.
    pub fn build(&self) -> Result<Box<dyn Problem + Send>, RunError> {
        Ok(match self {
            Self::Robot {
                scenario,
                space,
                timeout_s,
            } => Box::new(RobotProblem {
                scenario: scenario_from_toml(scenario)?,
                space: space.clone(),
                timeout: timeout(*timeout_s)?,
            }),
            Self::Human {
                scenario,
                timeout_s,
            } => Box::new(HumanReference {
                scenario: scenario_from_toml(scenario)?,
                timeout: timeout(*timeout_s)?,
            }),
            Self::Simulations {
                scenarios,
                jobs,
                threads,
            } => {
                let scenarios = scenarios
                    .iter()
                    .map(|(s, t)| Ok((scenario_from_toml(s)?, timeout(*t)?)))
                    .collect::<Result<Vec<_>, RunError>>()?;
                if let Some((i, _)) = jobs.iter().find(|(i, _)| *i >= scenarios.len()) {
                    return Err(RunError::Other(format!(
                        "a simulation job names scenario {i} of {}",
                        scenarios.len()
                    )));
                }
                Box::new(SimulationList::new(scenarios, jobs.clone()).with_threads(*threads))
            }
            Self::MultiFidelity { low, high } => Box::new(OwnedFidelityBatch {
                low: low.build()?,
                high: high.build()?,
            }),
            Self::TestFunction { spec } => {
                Box::new(TestFunctionProblem::new(spec).map_err(RunError::Other)?)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::{Experiment, ExperimentOverrides};
    use std::sync::atomic::AtomicBool;

    /// A problem rebuilt from its JSON description evaluates to the same bits as the original.
    #[test]
    fn described_problems_rebuild_to_the_same_results() {
        let o = ExperimentOverrides {
            sets: vec![
                "scenario.duration_s=0.003".into(),
                r#"search_keys=[{ key = "field.frequency_hz", lower = 5.0, upper = 30.0 }]"#.into(),
            ],
            ..Default::default()
        };
        let exp = Experiment::load(None, None, &o).unwrap();
        let robot = crate::optimize::problem_of(&exp).unwrap();
        let human = HumanReference::of(&exp).unwrap();
        let scenario = exp.scenario.clone().unwrap();
        let list = SimulationList::new(
            vec![(scenario, Duration::from_secs(60))],
            vec![(0, vec![[0.5, -0.5]; 9])],
        )
        .with_threads(2);
        let sphere = TestFunctionProblem::new("sphere:3").unwrap();
        let mut x: Vec<f64> = (0..18).map(|i| (i as f64 * 0.37).sin()).collect();
        x.push(0.3);
        let cases: [(&dyn Problem, Vec<f64>); 4] = [
            (robot.as_ref(), x),
            (&human, vec![]),
            (&list, vec![0.0]),
            (&sphere, vec![1.0, -2.0, 0.5]),
        ];
        let cancel = AtomicBool::new(false);
        for (p, x) in cases {
            let json = p.describe().unwrap().to_json();
            let rebuilt = ProblemDescription::from_json(&json)
                .unwrap()
                .build()
                .unwrap();
            let (mut a, mut b) = (p.evaluate(&x, &cancel), rebuilt.evaluate(&x, &cancel));
            (a.wall_s, b.wall_s) = (0.0, 0.0);
            assert_eq!(a, b, "{json}");
            assert_eq!(rebuilt.describe().unwrap().to_json(), json);
        }
        assert!(ProblemDescription::from_json("{\"problem\": \"robot\"}").is_err());
        let bad = ProblemDescription::Simulations {
            scenarios: vec![],
            jobs: vec![(0, vec![])],
            threads: 1,
        };
        assert!(bad.build().is_err());
    }
}
