//! Typed requests: what a front end (the `magevo` CLI, the Python module) asks of this crate, with
//! the rules that turn one into a job written once here: how the scenario's layers and the
//! design's searched keys are laid under the user's overrides, how milliseconds of simulated time
//! become steps, and what `--resume` reads and ignores. A front end parses its arguments into a
//! request and calls it; it decides nothing itself.

use crate::error::RunError;
use crate::executor::LocalExecutor;
use crate::experiment::{Experiment, ExperimentOverrides};
use crate::optimize::{resolved_experiment, OptimizeOptions};
use crate::simulate::{design_overrides, magnetization_from_values, parse_design, SimulateOptions};
use crate::verify::verification_overrides;
use magevo_scenario::overrides::set_real;
use magevo_scenario::Scenario;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

/// The design a simulation runs.
#[derive(Debug, Clone, PartialEq)]
pub enum DesignInput {
    /// A `--design` argument: "human", a design file (its `[settings]` come with it), or
    /// comma-separated values, two per segment.
    Arg(String),
    /// A design given as values (a Python `Design`): its magnetization, the values of the keys
    /// searched with it, and the label summary.json records.
    Given {
        /// Per segment (y, z), in units of |B_r|.
        magnetization: Vec<[f64; 2]>,
        /// The searched keys' values, laid under the request's own overrides.
        settings: Vec<(String, f64)>,
        /// The label of the design.
        label: String,
    },
}

/// `magevo simulate`: one robot.
#[derive(Debug, Clone, Default)]
pub struct SimulateRequest {
    /// A scenario file; with neither this nor `scenario`, the built-in walker.
    pub scenario_file: Option<PathBuf>,
    /// A scenario already built (a Python `Scenario`); wins over `scenario_file`.
    pub scenario: Option<Scenario>,
    /// A run directory of `magevo optimize`: its scenario, and its `best.toml` unless `design`
    /// names another.
    pub run: Option<PathBuf>,
    /// The preset under the file.
    pub preset: Option<String>,
    /// The design; None: the scenario's own magnetization (or the run's best).
    pub design: Option<DesignInput>,
    /// With `run`, instead of `design`: the design of the run's search evaluation of this
    /// (generation, index) in evaluations.jsonl, decoded by the run's encoding, with the values
    /// of its searched keys.
    pub evaluation: Option<(u64, usize)>,
    /// `--dim`
    pub dim: Option<usize>,
    /// `--duration`, s.
    pub duration_s: Option<f64>,
    /// `--set KEY=VALUE`, in order; they win over everything else.
    pub sets: Vec<String>,
    /// A frame of animation.gif every this many ms of simulated time.
    pub animate_ms: Option<f64>,
    /// VTK particle files every this many ms of simulated time.
    pub vtk_ms: Option<f64>,
}

/// A [`SimulateRequest`] resolved: everything the simulation needs, checked.
#[derive(Debug, Clone)]
pub struct SimulationPlan {
    /// The scenario with every layer applied.
    pub scenario: Scenario,
    /// The design's magnetization.
    pub magnetization: Vec<[f64; 2]>,
    /// The design's label in summary.json ("human", the design file, "vector", "scenario").
    pub design_label: String,
    /// The overrides the design carried (its searched keys), to tell the user.
    pub design_sets: Vec<String>,
    /// A frame every this many steps.
    pub animation_every: Option<u64>,
    /// VTK files every this many steps.
    pub vtk_every: Option<u64>,
}

impl SimulateRequest {
    /// The design: the one asked for (a design, or an evaluation of the run, given with its
    /// experiment), else the run's best design.
    fn design(&self, run: Option<&(&Path, Experiment)>) -> Result<Option<DesignInput>, RunError> {
        match (self.evaluation, run, &self.design) {
            (Some(_), _, Some(_)) => Err(RunError::Other(
                "--evaluation and --design both name the design; give one".into(),
            )),
            (Some(_), None, None) => Err(RunError::Other(
                "--evaluation names an evaluation of a run: give the run with --run".into(),
            )),
            (Some((generation, index)), Some((run, exp)), None) => {
                evaluation_design(run, exp, generation, index).map(Some)
            }
            (None, _, Some(d)) => Ok(Some(d.clone())),
            (None, run, None) => {
                Ok(run.map(|(r, _)| DesignInput::Arg(r.join("best.toml").display().to_string())))
            }
        }
    }

    /// Lays the layers, reads the design and converts the frame intervals. The layers, lowest
    /// first: the scenario (the run's, the given one, or preset under file), the design's searched
    /// keys, `--dim`, `--duration`, then `--set`, which wins.
    pub fn resolve(&self) -> Result<SimulationPlan, RunError> {
        // A run's experiment is read once: it gives the scenario and decodes an evaluation.
        let run = match &self.run {
            Some(r) => Some((r.as_path(), run_experiment(r)?)),
            None => None,
        };
        let design = self.design(run.as_ref())?;
        // A design found with searched scenario keys (the field's frequency, say) is simulated
        // with their values, unless a flag or `--set` names the key again.
        let design_sets = match &design {
            Some(DesignInput::Arg(arg)) => design_overrides(arg)?,
            Some(DesignInput::Given { settings, .. }) => {
                settings.iter().map(|(k, v)| set_real(k, *v)).collect()
            }
            None => Vec::new(),
        };
        let mut sets = design_sets.clone();
        if let Some(d) = self.dim {
            sets.push(format!("dim={d}"));
        }
        if let Some(t) = self.duration_s {
            sets.push(set_real("duration_s", t));
        }
        sets.extend(self.sets.iter().cloned());
        let scenario = self.scenario_with(&sets, run.as_ref())?;
        let segments = scenario.config.robot.segments;
        let (magnetization, design_label) = match design {
            Some(DesignInput::Arg(arg)) => parse_design(&arg, segments)?,
            Some(DesignInput::Given {
                magnetization,
                label,
                ..
            }) => {
                let values: Vec<f64> = magnetization.iter().flatten().copied().collect();
                (magnetization_from_values(&values, segments)?, label)
            }
            None => (
                scenario.config.robot.magnetization.clone(),
                "scenario".to_string(),
            ),
        };
        let dt = scenario.dt();
        Ok(SimulationPlan {
            animation_every: self.animate_ms.map(|ms| steps_of_ms(ms, dt)).transpose()?,
            vtk_every: self.vtk_ms.map(|ms| steps_of_ms(ms, dt)).transpose()?,
            scenario,
            magnetization,
            design_label,
            design_sets,
        })
    }

    /// The scenario with `sets` applied over its own layers (a run's, given with its experiment).
    fn scenario_with(
        &self,
        sets: &[String],
        run: Option<&(&Path, Experiment)>,
    ) -> Result<Scenario, RunError> {
        if let Some((run, exp)) = run {
            let Some(scenario) = &exp.scenario else {
                return Err(RunError::Other(format!(
                    "--run {}: a test-function run has no robot to simulate",
                    run.display()
                )));
            };
            let source = format!("{} (simulate)", run.display());
            return Ok(scenario.with_overrides(sets, &source)?);
        }
        match &self.scenario {
            Some(s) if sets.is_empty() && self.preset.is_none() => Ok(s.clone()),
            // A built scenario is complete: its table lies over the defaults as a file would.
            Some(s) => Ok(Scenario::from_layers(s.table(), None, sets, &s.source)?),
            None => Ok(Scenario::load(
                self.scenario_file.as_deref(),
                self.preset.as_deref(),
                sets,
            )?),
        }
    }
}

impl SimulationPlan {
    /// The options of a simulation that writes its files into `out` (the field plot with
    /// `field_plot`), stepped on `threads` threads (None: [`default_threads`]).
    pub fn options(&self, out: &Path, field_plot: bool, threads: Option<usize>) -> SimulateOptions {
        let threads = threads.unwrap_or_else(|| default_threads(self.scenario.config.dim));
        SimulateOptions {
            out: out.to_path_buf(),
            animation_every: self.animation_every,
            vtk_every: self.vtk_every,
            field_plot,
            design_label: self.design_label.clone(),
            threads,
        }
    }
}

/// Threads of a lone simulation (`simulate` without `--threads`): in 3D one per core, at most
/// [`MAX_DEFAULT_THREADS`](crate::executor::MAX_DEFAULT_THREADS), since a 3D step is long enough
/// for its phases to be shared (the walker's half strip: 1.4x on two cores, docs/performance.md);
/// in 2D one, whose ~10 µs steps lose more to the hand-offs than they gain. Results are the same
/// for any count.
pub fn default_threads(dim: usize) -> usize {
    if dim == 3 {
        std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .min(crate::executor::MAX_DEFAULT_THREADS)
    } else {
        1
    }
}

/// Milliseconds of simulated time as a whole number of steps of `dt` (at least one).
pub fn steps_of_ms(ms: f64, dt: f64) -> Result<u64, RunError> {
    if !(ms.is_finite() && ms > 0.0) {
        return Err(RunError::Other(format!(
            "frame intervals must be > 0 ms, got {ms}"
        )));
    }
    Ok(((ms * 1e-3 / dt).round() as u64).max(1))
}

/// The experiment of a `--run` directory.
fn run_experiment(run: &Path) -> Result<Experiment, RunError> {
    if !run.join("config.resolved.toml").is_file() {
        return Err(RunError::Other(format!(
            "--run {}: not a run directory of `magevo optimize` (no config.resolved.toml)",
            run.display()
        )));
    }
    resolved_experiment(run)
}

/// The design of the search evaluation (`generation`, `index`) of `run`, whose experiment is
/// `exp` (a multi-fidelity run's confirmation, which shares them, is passed over), decoded by the
/// run's design space: its magnetization and the values of its searched keys, labelled as
/// best.toml's source is.
fn evaluation_design(
    run: &Path,
    exp: &Experiment,
    generation: u64,
    index: usize,
) -> Result<DesignInput, RunError> {
    let Some(space) = exp.design_space() else {
        return Err(RunError::Other(format!(
            "--run {}: a test-function run has no design to simulate",
            run.display()
        )));
    };
    let log = magevo_format::read_evaluations(&run.join(magevo_format::EVALUATIONS_FILE))?;
    let search = || log.records.iter().filter(|r| !r.is_high_fidelity());
    let Some(record) = search().find(|r| r.generation == generation && r.index == index) else {
        let last = search().map(|r| r.generation).max();
        return Err(RunError::invalid(
            "--evaluation",
            "generation:index",
            format!("{generation}:{index}"),
            match last {
                Some(g) => format!(
                    "an evaluation in {}/evaluations.jsonl (generations 0 to {g})",
                    run.display()
                ),
                None => format!("an evaluation, but {} has none yet", run.display()),
            },
        ));
    };
    let design = space.decode(&record.design).map_err(|reason| {
        RunError::Other(format!(
            "--evaluation {generation}:{index}: the design of {} does not decode: {reason}",
            run.display()
        ))
    })?;
    Ok(DesignInput::Given {
        magnetization: design.magnetization,
        settings: design.settings,
        label: format!("{} generation {generation} index {index}", run.display()),
    })
}

/// `magevo optimize`: one run, fresh or resumed.
#[derive(Debug, Clone, Default)]
pub struct OptimizeRequest {
    /// An experiment file; with neither this nor `experiment`, the built-in study.
    pub experiment_file: Option<PathBuf>,
    /// An experiment already resolved (a Python `Experiment`), used as it is; wins over
    /// `experiment_file`.
    pub experiment: Option<Experiment>,
    /// The preset under the file.
    pub preset: Option<String>,
    /// The flags over the file. On resume only `generations` (and `workers`) count.
    pub overrides: ExperimentOverrides,
    /// The run directory.
    pub out: PathBuf,
    /// Continue the run in `out` from its checkpoint.
    pub resume: bool,
    /// Stop, resumably, after this many seconds of wall time.
    pub max_wall_s: Option<f64>,
    /// Take over the run directory's lock from a writer that is gone (`--take-over-lock`).
    pub take_over_lock: bool,
}

impl OptimizeRequest {
    /// The experiment to run. A resumed run continues its own `config.resolved.toml`, with only
    /// the generation budget changed if one is given (see [`OptimizeRequest::ignored_on_resume`]).
    pub fn experiment(&self) -> Result<Experiment, RunError> {
        if self.resume {
            let mut e = resolved_experiment(&self.out)?;
            if let Some(g) = self.overrides.generations {
                e.config.generations = g;
            }
            return Ok(e);
        }
        match &self.experiment {
            Some(e) => Ok(e.clone()),
            None => Experiment::load(
                self.experiment_file.as_deref(),
                self.preset.as_deref(),
                &self.overrides,
            ),
        }
    }

    /// The settings given that a resumed run does not use, by their flag names (empty unless
    /// resuming).
    pub fn ignored_on_resume(&self) -> Vec<&'static str> {
        if !self.resume {
            return Vec::new();
        }
        let o = &self.overrides;
        [
            (
                self.experiment_file.is_some() || self.experiment.is_some(),
                "EXPERIMENT",
            ),
            (o.algorithm.is_some(), "--algorithm"),
            (o.seed.is_some(), "--seed"),
            (o.popsize.is_some(), "--popsize"),
            (self.preset.is_some(), "--preset"),
            (o.objective.is_some(), "--objective"),
            (o.target.is_some(), "--target"),
            (!o.sets.is_empty(), "--set"),
        ]
        .into_iter()
        .filter_map(|(given, name)| given.then_some(name))
        .collect()
    }

    /// Parallel evaluations: the flag's, else the experiment's `workers` (0: one per core).
    pub fn workers(&self, exp: &Experiment) -> usize {
        self.overrides.workers.unwrap_or(exp.config.workers)
    }

    /// The local executor of `workers` threads.
    pub fn local_executor(&self, exp: &Experiment) -> Result<LocalExecutor, RunError> {
        LocalExecutor::new(self.workers(exp)).map_err(RunError::Other)
    }

    /// The run's options, stopped by `cancel`.
    pub fn options(&self, cancel: Arc<AtomicBool>) -> Result<OptimizeOptions, RunError> {
        let max_wall = match self.max_wall_s {
            Some(s) if s.is_finite() && s >= 0.0 => Some(Duration::from_secs_f64(s)),
            Some(s) => {
                return Err(RunError::Other(format!(
                    "--max-wall must be >= 0 s, got {s}"
                )))
            }
            None => None,
        };
        Ok(OptimizeOptions {
            out: self.out.clone(),
            resume: self.resume,
            cancel,
            evaluations_done: Default::default(),
            max_wall,
            take_over_lock: self.take_over_lock,
        })
    }
}

/// `magevo verify`: runs' best designs simulated again at another fidelity.
#[derive(Debug, Clone)]
pub struct VerifyRequest {
    /// The run directories (the seeds of a study).
    pub run_dirs: Vec<PathBuf>,
    /// The dimension of the check.
    pub dim: usize,
    /// Best distinct designs per run.
    pub top: usize,
    /// Which designs are ranked: the search's evaluations, or a multi-fidelity run's confirmed
    /// designs.
    pub rank: crate::verify::Rank,
    /// Simulated time, s (default: the run's).
    pub duration_s: Option<f64>,
    /// `--set KEY=VALUE` over the run's scenario, in order.
    pub sets: Vec<String>,
    /// Where to write, for one run (default: each run's `verify/`).
    pub out: Option<PathBuf>,
    /// Parallel simulations on the local executor (0: one per core).
    pub workers: usize,
}

impl VerifyRequest {
    /// The scenario overrides of the check: `dim`, the duration, then `sets`.
    pub fn overrides(&self) -> Vec<String> {
        verification_overrides(self.dim, self.duration_s, &self.sets)
    }

    /// The run directories as paths.
    pub fn dirs(&self) -> Vec<&Path> {
        self.run_dirs.iter().map(PathBuf::as_path).collect()
    }
}

/// `magevo study STUDY.toml`: the runs and checks of a study file, resumably (see
/// [`crate::study`]).
#[derive(Debug, Clone, Default)]
pub struct StudyRequest {
    /// The study file.
    pub file: PathBuf,
    /// Stop, resumably, after this many seconds of wall time; the checks start only while the
    /// time left holds them.
    pub max_wall_s: Option<f64>,
    /// Only the runs whose `<study>/seed<N>` name contains this text.
    pub filter: Option<String>,
    /// Parallel evaluations of each run and simulations of each check (default: the
    /// experiment's `workers`; 0: one per core).
    pub workers: Option<usize>,
    /// Take over a stale lock that names another host (see [`crate::study`]).
    pub take_over_lock: bool,
}

impl StudyRequest {
    /// `--max-wall` in seconds, checked.
    pub fn max_wall(&self) -> Result<Option<f64>, RunError> {
        match self.max_wall_s {
            Some(s) if !(s.is_finite() && s >= 0.0) => Err(RunError::Other(format!(
                "--max-wall must be >= 0 s, got {s}"
            ))),
            m => Ok(m),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lone_3d_simulation_takes_the_cores_and_a_2d_one_takes_one() {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        assert_eq!(default_threads(2), 1);
        let most = crate::executor::MAX_DEFAULT_THREADS;
        assert_eq!(default_threads(3), cores.clamp(1, most));
    }

    #[test]
    fn frame_intervals_round_to_whole_steps_of_at_least_one() {
        assert_eq!(steps_of_ms(1.0, 1e-5).unwrap(), 100);
        assert_eq!(steps_of_ms(0.001, 1e-5).unwrap(), 1);
        assert_eq!(steps_of_ms(0.015, 1e-5).unwrap(), 2);
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let e = steps_of_ms(bad, 1e-5).unwrap_err().to_string();
            assert!(e.contains("> 0 ms"), "{e}");
        }
    }

    /// The user's `--set` wins over `--duration`, which wins over the scenario; `--dim` applies.
    #[test]
    fn the_layers_lie_in_order() {
        let r = SimulateRequest {
            dim: Some(2),
            duration_s: Some(0.004),
            sets: vec!["duration_s=0.002".into()],
            animate_ms: Some(1.0),
            ..Default::default()
        };
        let plan = r.resolve().unwrap();
        assert_eq!(plan.scenario.config.dim, 2);
        assert_eq!(plan.scenario.config.duration_s, 0.002);
        assert_eq!(plan.design_label, "scenario");
        let expected = steps_of_ms(1.0, plan.scenario.dt()).unwrap();
        assert_eq!(plan.animation_every, Some(expected));
        let given = SimulateRequest {
            scenario: Some(plan.scenario.clone()),
            design: Some(DesignInput::Given {
                magnetization: vec![[0.5, 0.5]; 9],
                settings: vec![("field.frequency_hz".into(), 12.5)],
                label: "design".into(),
            }),
            ..Default::default()
        };
        let p = given.resolve().unwrap();
        assert_eq!(p.design_sets, vec!["field.frequency_hz=12.5".to_string()]);
        assert_eq!(p.scenario.config.duration_s, 0.002);
        let short = SimulateRequest {
            design: Some(DesignInput::Given {
                magnetization: vec![[0.5, 0.5]; 3],
                settings: vec![],
                label: "design".into(),
            }),
            ..Default::default()
        };
        let e = short.resolve().unwrap_err().to_string();
        assert!(e.contains("18 finite values"), "{e}");
    }

    #[test]
    fn a_resumed_run_names_what_it_ignores() {
        let r = OptimizeRequest {
            resume: true,
            preset: Some("thesis".into()),
            overrides: ExperimentOverrides {
                seed: Some(3),
                generations: Some(5),
                sets: vec!["popsize=4".into()],
                ..Default::default()
            },
            ..Default::default()
        };
        assert_eq!(r.ignored_on_resume(), vec!["--seed", "--preset", "--set"]);
        let fresh = OptimizeRequest {
            resume: false,
            ..r.clone()
        };
        assert!(fresh.ignored_on_resume().is_empty());
        assert!(r.options(Arc::default()).is_ok());
        let bad = OptimizeRequest {
            max_wall_s: Some(-1.0),
            ..r
        };
        let Err(e) = bad.options(Arc::default()) else {
            panic!("a negative --max-wall was accepted");
        };
        assert!(e.to_string().contains("--max-wall"), "{e}");
    }
}
