//! `verify`: re-simulates the best designs of a run at another fidelity (a 2D search checked in
//! 3D, say) and writes the comparison.

use crate::error::RunError;
use crate::executor::Executor;
use crate::optimize::resolved_experiment;
use crate::problem::{Evaluation, Problem, RobotProblem};
use crate::rundir::{to_trajectory, RunPaths};
use magevo_report::files::{atomic_write, read_evaluations, write_trajectory};
use magevo_scenario::{human_design, Scenario};
use serde::Serialize;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize};
use std::time::Duration;

/// One verified design.
#[derive(Debug, Clone, Serialize)]
pub struct VerifiedDesign {
    /// 1 for the best design of the run; 0 for the human design.
    pub rank: usize,
    /// Where it was found.
    pub generation: u64,
    /// Index in its generation.
    pub index: usize,
    /// Fitness in the run's own fidelity, mm.
    pub search_fitness_mm: f64,
    /// Fitness at the verification fidelity, mm.
    pub verify_fitness_mm: f64,
    /// Displacement at the verification fidelity, mm.
    pub verify_distance_mm: f64,
    /// How the verification run ended.
    pub verify_reason: String,
    /// Wall time of the verification run, s.
    pub wall_s: f64,
    /// Per segment (y, z).
    pub magnetization: Vec<[f64; 2]>,
}

/// Re-simulates the `top` best distinct designs of `run_dir` (and the human design) with the
/// scenario changed by `sets` (e.g. `dim=3`), writing `verify/` inside the run directory (or `out`).
pub fn verify(
    run_dir: &Path,
    sets: &[String],
    top: usize,
    out: Option<&Path>,
    executor: &dyn Executor,
) -> Result<Vec<VerifiedDesign>, RunError> {
    let exp = resolved_experiment(run_dir)?;
    let base = exp.scenario.clone().ok_or_else(|| {
        RunError::Other(format!(
            "{} is a test-function run; there is nothing to verify",
            run_dir.display()
        ))
    })?;
    let table = toml::Value::try_from(&base.config)
        .ok()
        .and_then(|v| v.as_table().cloned())
        .unwrap_or_default();
    let scenario = Scenario::from_layers(
        table,
        None,
        sets,
        &format!("{} (verify)", run_dir.display()),
    )?;
    let paths = RunPaths::new(run_dir);
    let log = read_evaluations(&paths.evaluations)?;
    let mut records: Vec<_> = log
        .records
        .into_iter()
        .filter(|r| r.fitness_mm.is_finite() && r.error.is_none())
        .collect();
    records.sort_by(|a, b| b.fitness_mm.total_cmp(&a.fitness_mm));
    let mut chosen: Vec<_> = Vec::new();
    for r in records {
        if chosen.len() >= top {
            break;
        }
        if !chosen
            .iter()
            .any(|c: &magevo_report::files::EvaluationRecord| c.design == r.design)
        {
            chosen.push(r);
        }
    }
    let segments = scenario.config.robot.segments;
    let mut designs: Vec<Vec<[f64; 2]>> = Vec::new();
    for r in &chosen {
        designs.push(
            exp.config
                .encoding
                .decode(&r.design, segments)
                .map_err(RunError::Other)?,
        );
    }
    let with_human = segments == human_design().len();
    if with_human {
        designs.push(human_design());
    }
    let problem = DesignList {
        robot: RobotProblem {
            scenario: scenario.clone(),
            encoding: exp.config.encoding.clone(),
            timeout: Duration::from_secs_f64(exp.config.eval_timeout_s),
        },
        designs: designs.clone(),
    };
    let indices: Vec<Vec<f64>> = (0..designs.len()).map(|i| vec![i as f64]).collect();
    let results = executor.evaluate(
        &problem,
        &indices,
        &AtomicBool::new(false),
        &AtomicUsize::new(0),
    );
    let dir = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| run_dir.join("verify"));
    std::fs::create_dir_all(&dir).map_err(RunError::io(&dir))?;
    let mut rows = Vec::new();
    for (i, e) in results.iter().enumerate() {
        let human = with_human && i == designs.len() - 1;
        let (rank, generation, index, search) = if human {
            let h = magevo_report::files::read_run_info(&paths.run_json)
                .ok()
                .and_then(|i| i.human_mm)
                .unwrap_or(f64::NAN);
            (0, 0, 0, h)
        } else {
            (
                i + 1,
                chosen[i].generation,
                chosen[i].index,
                chosen[i].fitness_mm,
            )
        };
        if let Some(t) = &e.trajectory {
            let name = if human {
                "human_trajectory.csv".to_string()
            } else {
                format!("rank{}_trajectory.csv", i + 1)
            };
            write_trajectory(&dir.join(name), &to_trajectory(scenario.config.dim, t))?;
        }
        rows.push(VerifiedDesign {
            rank,
            generation,
            index,
            search_fitness_mm: search,
            verify_fitness_mm: e.fitness,
            verify_distance_mm: e.distance_mm,
            verify_reason: e.reason.clone(),
            wall_s: e.wall_s,
            magnetization: designs[i].clone(),
        });
    }
    let mut csv = String::from("rank,generation,index,search_fitness_mm,verify_fitness_mm,verify_distance_mm,verify_reason,wall_s\n");
    for r in &rows {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{}\n",
            r.rank,
            r.generation,
            r.index,
            r.search_fitness_mm,
            r.verify_fitness_mm,
            r.verify_distance_mm,
            r.verify_reason,
            r.wall_s
        ));
    }
    let p = dir.join("verify.csv");
    atomic_write(&p, csv.as_bytes()).map_err(RunError::io(&p))?;
    let summary = serde_json::json!({
        "run_dir": run_dir.display().to_string(),
        "overrides": sets,
        "dim": scenario.config.dim,
        "designs": rows,
    });
    let p = dir.join("verify.json");
    atomic_write(
        &p,
        (serde_json::to_string_pretty(&summary).expect("serializes") + "\n").as_bytes(),
    )
    .map_err(RunError::io(&p))?;
    Ok(rows)
}

/// Evaluates the i-th of a list of designs ("candidate" = [i]).
struct DesignList {
    robot: RobotProblem,
    designs: Vec<Vec<[f64; 2]>>,
}

impl Problem for DesignList {
    fn dimension(&self) -> usize {
        1
    }
    fn bounds(&self) -> Option<magevo_evolve::Bounds> {
        None
    }
    fn maximize(&self) -> bool {
        true
    }
    fn evaluate(&self, x: &[f64], cancel: &AtomicBool) -> Evaluation {
        self.robot
            .simulate_design(&self.designs[x[0] as usize], cancel)
    }
}
