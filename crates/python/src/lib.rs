//! # magevo-python: the Rust core as the Python module `magevo._core`
//!
//! Nothing here is a second implementation: every function calls the same `magevo-run`,
//! `magevo-scenario`, `magevo-evolve` and `magevo-report` code as the CLI. The Python package
//! (`python/magevo`) wraps this module in a friendlier API (numpy arrays, keyword overrides,
//! pycma-style optimizer classes, the Ray executor).
//!
//! - Errors become `magevo.MagevoError` carrying the CLI's message (`{:#}` of the same error).
//! - Long calls (simulate, evaluate, optimize) release the GIL; they run on a helper thread while
//!   the calling thread waits, so Ctrl-C still stops them cleanly (it sets the cancel flag).
//! - [`PyExecutor`] is the cluster seam: a `magevo_run::Executor` whose `evaluate` hands each
//!   batch (a generation, or a verification's simulations) to a Python callable (the Ray
//!   dispatcher) with the problem described as data, and `evaluate_remote` is what each remote
//!   task calls.

use magevo_evolve::{
    Bounds, MoSolver, MoSolverConfig, MultiObjectiveOptimizer, Optimizer, RestartConfig, Solver,
    SolverConfig, X0,
};
use magevo_run::executor::{evaluate_guarded, Executor, LocalExecutor};
use magevo_run::optimize::{initial_point, problem_of, RunObserver, RunSummary};
use magevo_run::problem::HumanReference;
use magevo_run::problem::ProblemDescription;
use magevo_run::problem::{Evaluation, Problem};
use magevo_run::request::{DesignInput, OptimizeRequest, SimulateRequest, VerifyRequest};
use magevo_run::{Experiment, ExperimentOverrides, RunError};
use magevo_scenario::{human_design, NoObserver, RunLimits, Scenario, TrajectoryRow};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

create_exception!(
    _core,
    MagevoError,
    PyException,
    "An error of magevo; its message is the one the magevo CLI prints after `error: `."
);

/// The CLI prints `error: {e:#}` of an anyhow error; this is the part after `error: `.
fn cli_message(e: impl Into<anyhow::Error>) -> String {
    format!("{:#}", e.into())
}

fn err(e: impl Into<anyhow::Error>) -> PyErr {
    MagevoError::new_err(cli_message(e))
}

fn msg_err(m: impl Into<String>) -> PyErr {
    MagevoError::new_err(m.into())
}

/// Runs `f` on a helper thread with the GIL released, checking for Ctrl-C every 100 ms. On
/// KeyboardInterrupt it sets `cancel`, waits for `f` to wind down (every long job here watches the
/// flag) and re-raises the interrupt.
fn interruptible<T: Send>(
    py: Python<'_>,
    cancel: &Arc<AtomicBool>,
    f: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    struct Notify<'a>(&'a (Mutex<bool>, Condvar));
    impl Drop for Notify<'_> {
        fn drop(&mut self) {
            *self.0 .0.lock().unwrap_or_else(|p| p.into_inner()) = true;
            self.0 .1.notify_all();
        }
    }
    let finished = (Mutex::new(false), Condvar::new());
    let mut interrupted: Option<PyErr> = None;
    let value = std::thread::scope(|s| {
        let fin = &finished;
        let handle = s.spawn(move || {
            let _notify = Notify(fin);
            f()
        });
        loop {
            py.detach(|| {
                let done = fin.0.lock().unwrap_or_else(|p| p.into_inner());
                if !*done {
                    let _ = fin.1.wait_timeout(done, Duration::from_millis(100));
                }
            });
            if handle.is_finished() {
                return handle.join().ok();
            }
            if interrupted.is_none() {
                if let Err(e) = py.check_signals() {
                    cancel.store(true, Ordering::SeqCst);
                    interrupted = Some(e);
                }
            }
        }
    });
    if let Some(e) = interrupted {
        return Err(e);
    }
    value.ok_or_else(|| msg_err("the job panicked"))
}

// ------------------------------------------------------------------------------------------------
// Scenarios
// ------------------------------------------------------------------------------------------------

/// A validated scenario (the same layering as `magevo simulate`: preset, file, `--set`).
#[pyclass(name = "Scenario", module = "magevo._core", frozen)]
#[derive(Clone)]
struct PyScenario {
    inner: Scenario,
}

#[pymethods]
impl PyScenario {
    /// Loads a scenario file (None: the built-in walker), under `preset`, with `--set` overrides.
    #[staticmethod]
    #[pyo3(signature = (path=None, preset=None, sets=Vec::new()))]
    fn load(path: Option<PathBuf>, preset: Option<String>, sets: Vec<String>) -> PyResult<Self> {
        Scenario::load(path.as_deref(), preset.as_deref(), &sets)
            .map(|inner| Self { inner })
            .map_err(err)
    }

    /// Parses the text of a scenario file (`source` names it in error messages).
    #[staticmethod]
    #[pyo3(signature = (text, source="<string>".to_string(), preset=None, sets=Vec::new()))]
    fn from_toml(
        text: &str,
        source: String,
        preset: Option<String>,
        sets: Vec<String>,
    ) -> PyResult<Self> {
        let table = magevo_scenario::overrides::parse_table(text, &source).map_err(err)?;
        Scenario::from_layers(table, preset.as_deref(), &sets, &source)
            .map(|inner| Self { inner })
            .map_err(err)
    }

    /// The resolved scenario as TOML (loads back to the same scenario).
    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    /// Writes the resolved scenario file (atomically).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        magevo_format::atomic_write(&path, self.inner.to_toml().as_bytes())
            .map_err(|e| msg_err(format!("{}: {e}", path.display())))
    }

    /// The configuration as JSON.
    fn config_json(&self) -> String {
        serde_json::to_string(&self.inner.config).expect("a scenario serializes")
    }

    #[getter]
    fn source(&self) -> String {
        self.inner.source.clone()
    }
    #[getter]
    fn name(&self) -> String {
        self.inner.config.name.clone()
    }
    #[getter]
    fn dim(&self) -> usize {
        self.inner.config.dim
    }
    #[getter]
    fn segments(&self) -> usize {
        self.inner.config.robot.segments
    }
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.dt()
    }
    #[getter]
    fn total_steps(&self) -> u64 {
        self.inner.total_steps()
    }
    /// The scenario's own magnetization (per segment (y, z)).
    #[getter]
    fn magnetization(&self) -> Vec<[f64; 2]> {
        self.inner.config.robot.magnetization.clone()
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}, {}D, {} segments, source={:?})",
            self.inner.config.name,
            self.inner.config.dim,
            self.inner.config.robot.segments,
            self.inner.source
        )
    }
}

/// The human design of Hu et al. (per segment (y, z)).
#[pyfunction(name = "human_design")]
fn py_human_design() -> Vec<[f64; 2]> {
    human_design()
}

/// Packs a trajectory as (segments, bytes of rows × (1 + 3·segments) little-endian f64: t_s, then
/// x, y, z per segment).
fn trajectory_bytes(rows: &[TrajectoryRow]) -> (usize, Vec<u8>) {
    let segments = rows.first().map(|r| r.segments_mm.len()).unwrap_or(0);
    let mut out = Vec::with_capacity(rows.len() * (1 + 3 * segments) * 8);
    for r in rows {
        out.extend_from_slice(&r.t_s.to_le_bytes());
        for p in &r.segments_mm {
            for v in p {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
    (segments, out)
}

fn trajectory_from_bytes(segments: usize, b: &[u8]) -> PyResult<Vec<TrajectoryRow>> {
    let rows = b.chunks_exact((1 + 3 * segments) * 8);
    if !rows.remainder().is_empty() {
        return Err(msg_err("a trajectory of the wrong size came back"));
    }
    let f = |row: &[u8], i: usize| {
        f64::from_le_bytes(row[8 * i..8 * i + 8].try_into().expect("8 bytes"))
    };
    Ok(rows
        .map(|row| TrajectoryRow {
            t_s: f(row, 0),
            segments_mm: (0..segments)
                .map(|s| [f(row, 1 + 3 * s), f(row, 2 + 3 * s), f(row, 3 + 3 * s)])
                .collect(),
        })
        .collect())
}

/// Simulates one robot as `magevo simulate` does: the request's layers, design and frame
/// intervals are resolved by magevo-run ([`SimulateRequest`]). `design` is a `--design` argument;
/// a Python `Design` comes as `design_magnetization` and `design_settings` instead. With `out`,
/// writes the same files as `magevo simulate --out`.
/// Returns (summary JSON, segments, trajectory bytes, files written, notes).
#[pyfunction]
#[pyo3(signature = (scenario=None, scenario_file=None, preset=None, design=None, design_magnetization=None, design_settings=Vec::new(), dim=None, duration_s=None, sets=Vec::new(), out=None, animate_ms=None, vtk_ms=None, field_plot=false))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn simulate<'py>(
    py: Python<'py>,
    scenario: Option<&PyScenario>,
    scenario_file: Option<PathBuf>,
    preset: Option<String>,
    design: Option<String>,
    design_magnetization: Option<Vec<[f64; 2]>>,
    design_settings: Vec<(String, f64)>,
    dim: Option<usize>,
    duration_s: Option<f64>,
    sets: Vec<String>,
    out: Option<PathBuf>,
    animate_ms: Option<f64>,
    vtk_ms: Option<f64>,
    field_plot: bool,
) -> PyResult<(String, usize, Bound<'py, PyBytes>, Vec<String>, Vec<String>)> {
    let design = match (design, design_magnetization) {
        (Some(arg), _) => Some(DesignInput::Arg(arg)),
        (None, Some(magnetization)) => Some(DesignInput::Given {
            magnetization,
            settings: design_settings,
            label: "design".into(),
        }),
        (None, None) => None,
    };
    let request = SimulateRequest {
        scenario_file,
        scenario: scenario.map(|s| s.inner.clone()),
        run: None,
        preset,
        design,
        evaluation: None,
        dim,
        duration_s,
        sets,
        animate_ms,
        vtk_ms,
    };
    let plan = request.resolve().map_err(err)?;
    let (animation_every, vtk_every, design_label) = (
        plan.animation_every,
        plan.vtk_every,
        plan.design_label.clone(),
    );
    let magnetization = plan.magnetization;
    let cancel = Arc::new(AtomicBool::new(false));
    let s = &plan.scenario;
    let m = &magnetization;
    let c = &cancel;
    // One robot, as `magevo simulate`: a 3D model on the cores, a 2D one on one thread.
    let threads = magevo_run::request::default_threads(s.config.dim);
    let result = interruptible(py, &cancel, move || -> Result<_, RunError> {
        match out {
            Some(out) => {
                let opts = magevo_run::simulate::SimulateOptions {
                    out,
                    animation_every,
                    vtk_every,
                    field_plot,
                    design_label: design_label.clone(),
                    threads,
                };
                let r = magevo_run::simulate::simulate(
                    s,
                    m,
                    &opts,
                    c,
                    &mut |_, _| {},
                    &mut |_, _, _| {},
                )?;
                let summary = magevo_run::simulate::summary_json(
                    s,
                    m,
                    &r.outcome,
                    r.samplings.as_ref(),
                    &design_label,
                );
                let files = r.files.iter().map(|p| p.display().to_string()).collect();
                Ok((summary, r.outcome.trajectory, files, r.notes))
            }
            None => {
                let limits = RunLimits {
                    wall_timeout: None,
                    cancel: Some(c),
                };
                let engine = magevo_scenario::EngineOptions {
                    threads,
                    ..Default::default()
                };
                let o = s.simulate_on(m, limits, &mut NoObserver, engine)?;
                let samplings = magevo_run::simulate::score_samplings(s, m, &o, c, threads);
                let summary =
                    magevo_run::simulate::summary_json(s, m, &o, samplings.as_ref(), &design_label);
                Ok((summary, o.trajectory, Vec::new(), Vec::new()))
            }
        }
    })?;
    let (summary, traj, files, notes) = result.map_err(err)?;
    let (segments, bytes) = trajectory_bytes(&traj);
    Ok((
        summary.to_string(),
        segments,
        PyBytes::new(py, &bytes),
        files,
        notes,
    ))
}

// ------------------------------------------------------------------------------------------------
// Experiments and evaluations
// ------------------------------------------------------------------------------------------------

/// A resolved experiment (the same layering as `magevo optimize`).
#[pyclass(name = "Experiment", module = "magevo._core", frozen)]
#[derive(Clone)]
struct PyExperiment {
    inner: Experiment,
}

/// An evaluation as a plain tuple that pickles exactly (NaN and infinities included):
/// (fitness, distance_mm, reason, terminated_early, error, wall_s, segments, trajectory bytes|None,
/// each sampling's fitness).
fn eval_to_py<'py>(py: Python<'py>, e: &Evaluation) -> PyResult<Bound<'py, PyTuple>> {
    let (segments, traj) = match &e.trajectory {
        Some(t) => {
            let (s, b) = trajectory_bytes(t);
            (s, Some(PyBytes::new(py, &b)))
        }
        None => (0, None),
    };
    (
        e.fitness,
        e.distance_mm,
        e.reason.clone(),
        e.terminated_early,
        e.error.clone(),
        e.wall_s,
        segments,
        traj,
        e.sampling_fitness_mm.clone(),
        e.perturbation_fitness_mm.clone(),
    )
        .into_pyobject(py)
}

type WireTuple = (
    f64,
    f64,
    String,
    bool,
    Option<String>,
    f64,
    usize,
    Option<Vec<u8>>,
    Vec<f64>,
    Vec<f64>,
);

fn eval_from_py(obj: &Bound<'_, PyAny>) -> PyResult<Evaluation> {
    let (
        fitness,
        distance_mm,
        reason,
        terminated_early,
        error,
        wall_s,
        segments,
        traj,
        sampling_fitness_mm,
        perturbation_fitness_mm,
    ): WireTuple = obj.extract()?;
    Ok(Evaluation {
        fitness,
        distance_mm,
        reason,
        terminated_early,
        error,
        wall_s,
        trajectory: match traj {
            Some(b) => Some(trajectory_from_bytes(segments, &b)?),
            None => None,
        },
        sampling_fitness_mm,
        perturbation_fitness_mm,
    })
}

fn human_problem(exp: &Experiment) -> PyResult<HumanReference> {
    HumanReference::of(exp).ok_or_else(|| msg_err("the human design needs a robot experiment"))
}

impl PyExperiment {
    fn design(&self, x: &[f64]) -> PyResult<magevo_scenario::Design> {
        self.inner
            .design_space()
            .ok_or_else(|| msg_err("a test-function experiment has no design to decode"))?
            .decode(x)
            .map_err(msg_err)
    }
}

#[pymethods]
impl PyExperiment {
    /// Loads an experiment file (None: the built-in study) as `magevo optimize` does.
    #[staticmethod]
    #[pyo3(signature = (path=None, preset=None, algorithm=None, seed=None, generations=None, popsize=None, objective=None, target=None, workers=None, sets=Vec::new()))]
    #[allow(clippy::too_many_arguments)]
    fn load(
        path: Option<PathBuf>,
        preset: Option<String>,
        algorithm: Option<String>,
        seed: Option<u64>,
        generations: Option<u64>,
        popsize: Option<usize>,
        objective: Option<String>,
        target: Option<f64>,
        workers: Option<usize>,
        sets: Vec<String>,
    ) -> PyResult<Self> {
        let o = ExperimentOverrides {
            algorithm,
            seed,
            generations,
            popsize,
            objective,
            target,
            workers,
            sets,
        };
        Experiment::load(path.as_deref(), preset.as_deref(), &o)
            .map(|inner| Self { inner })
            .map_err(err)
    }

    /// Parses the text of a `config.resolved.toml`.
    #[staticmethod]
    #[pyo3(signature = (text, source="<string>".to_string()))]
    fn from_resolved(text: &str, source: String) -> PyResult<Self> {
        Experiment::parse_resolved(text, &source)
            .map(|inner| Self { inner })
            .map_err(err)
    }

    /// Reads a `config.resolved.toml` file.
    #[staticmethod]
    fn load_resolved(path: PathBuf) -> PyResult<Self> {
        Experiment::load_resolved(&path)
            .map(|inner| Self { inner })
            .map_err(err)
    }

    /// The experiment a run directory holds (what `--resume` continues).
    #[staticmethod]
    fn of_run(dir: PathBuf) -> PyResult<Self> {
        magevo_run::optimize::resolved_experiment(&dir)
            .map(|inner| Self { inner })
            .map_err(err)
    }

    /// A copy with another generation budget (what `--resume --generations N` does).
    fn with_generations(&self, generations: u64) -> Self {
        let mut inner = self.inner.clone();
        inner.config.generations = generations;
        Self { inner }
    }

    /// The resolved experiment as TOML (`config.resolved.toml`).
    fn to_toml(&self) -> String {
        self.inner.to_toml()
    }

    /// Writes the resolved experiment (atomically).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        magevo_format::atomic_write(&path, self.inner.to_toml().as_bytes())
            .map_err(|e| msg_err(format!("{}: {e}", path.display())))
    }

    /// The configuration as JSON.
    fn config_json(&self) -> String {
        serde_json::to_string(&self.inner.config).expect("an experiment serializes")
    }

    #[getter]
    fn label(&self) -> String {
        self.inner.label()
    }
    #[getter]
    fn source(&self) -> String {
        self.inner.source.clone()
    }
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.config.seed
    }
    #[getter]
    fn generations(&self) -> u64 {
        self.inner.config.generations
    }
    #[getter]
    fn popsize(&self) -> usize {
        self.inner.config.popsize
    }
    #[getter]
    fn algorithm(&self) -> String {
        self.inner.config.algorithm.clone()
    }
    #[getter]
    fn workers(&self) -> usize {
        self.inner.config.workers
    }
    #[getter]
    fn scenario(&self) -> Option<PyScenario> {
        self.inner
            .scenario
            .clone()
            .map(|inner| PyScenario { inner })
    }
    /// Number of reals in a design vector.
    #[getter]
    fn dimension(&self) -> PyResult<usize> {
        Ok(problem_of(&self.inner).map_err(err)?.dimension())
    }
    /// (lower, upper), or None.
    #[getter]
    fn bounds(&self) -> PyResult<Option<(Vec<f64>, Vec<f64>)>> {
        Ok(problem_of(&self.inner)
            .map_err(err)?
            .bounds()
            .map(|b| (b.lower, b.upper)))
    }
    /// True when higher fitness is better (robots).
    #[getter]
    fn maximize(&self) -> PyResult<bool> {
        Ok(problem_of(&self.inner).map_err(err)?.maximize())
    }

    /// Decodes a design vector into per-segment (y, z) magnetizations (robots only). The values
    /// of searched scenario keys, if any, are in `decode_settings`.
    fn decode(&self, x: Vec<f64>) -> PyResult<Vec<[f64; 2]>> {
        Ok(self.design(&x)?.magnetization)
    }

    /// The values of the experiment's searched scenario keys in a design vector, as
    /// (key, value) pairs in the order of `search_keys` (empty when none are searched).
    fn decode_settings(&self, x: Vec<f64>) -> PyResult<Vec<(String, f64)>> {
        Ok(self.design(&x)?.settings)
    }

    /// Evaluates one design vector (the run's problem, panics caught). Returns the wire tuple.
    fn evaluate<'py>(&self, py: Python<'py>, x: Vec<f64>) -> PyResult<Bound<'py, PyTuple>> {
        let problem = problem_of(&self.inner).map_err(err)?;
        let cancel = Arc::new(AtomicBool::new(false));
        let p = problem.as_ref();
        let c = &cancel;
        let e = interruptible(py, &cancel, move || evaluate_guarded(p, &x, c))?;
        eval_to_py(py, &e)
    }

    /// The run's problem as the JSON a cluster executor sends (see `_core.evaluate_remote`).
    fn problem_description(&self) -> PyResult<String> {
        let problem = problem_of(&self.inner).map_err(err)?;
        Ok(problem
            .describe()
            .ok_or_else(|| msg_err("this problem cannot be described"))?
            .to_json())
    }

    /// Evaluates the human design in this experiment's scenario.
    fn evaluate_human<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let problem = human_problem(&self.inner)?;
        let cancel = Arc::new(AtomicBool::new(false));
        let p = &problem;
        let c = &cancel;
        let e = interruptible(py, &cancel, move || evaluate_guarded(p, &[], c))?;
        eval_to_py(py, &e)
    }

    /// Evaluates many vectors on the local executor (`workers` threads, 0 = one per core), in
    /// order. Returns a list of wire tuples.
    #[pyo3(signature = (xs, workers=0))]
    fn evaluate_many<'py>(
        &self,
        py: Python<'py>,
        xs: Vec<Vec<f64>>,
        workers: usize,
    ) -> PyResult<Vec<Bound<'py, PyTuple>>> {
        let problem = problem_of(&self.inner).map_err(err)?;
        let executor = LocalExecutor::new(workers).map_err(msg_err)?;
        let cancel = Arc::new(AtomicBool::new(false));
        let (p, c, ex, xs_ref) = (problem.as_ref(), &cancel, &executor, &xs);
        let done = AtomicUsize::new(0);
        let d = &done;
        let results = interruptible(py, &cancel, move || ex.evaluate(p, xs_ref, c, d))?;
        results.iter().map(|e| eval_to_py(py, e)).collect()
    }

    fn __repr__(&self) -> String {
        format!(
            "Experiment({:?}, seed={}, generations={}, popsize={}, source={:?})",
            self.inner.label(),
            self.inner.config.seed,
            self.inner.config.generations,
            self.inner.config.popsize,
            self.inner.source
        )
    }
}

/// The last problem a worker process rebuilt (a batch's tasks share one description).
static REMOTE: Mutex<Option<(String, Arc<dyn Problem + Send>)>> = Mutex::new(None);

/// What a remote task calls: evaluates `x` in the problem given by `description` (the JSON of a
/// `magevo_run::problem::ProblemDescription`, as the driver's executor sent it). Returns the wire
/// tuple. The GIL is released while it runs.
#[pyfunction]
fn evaluate_remote<'py>(
    py: Python<'py>,
    description: &str,
    x: Vec<f64>,
) -> PyResult<Bound<'py, PyTuple>> {
    let problem = {
        let mut cache = REMOTE.lock().unwrap_or_else(|p| p.into_inner());
        match cache.as_ref() {
            Some((text, p)) if text == description => p.clone(),
            _ => {
                let p: Arc<dyn Problem + Send> = ProblemDescription::from_json(description)
                    .and_then(|d| d.build())
                    .map_err(err)?
                    .into();
                *cache = Some((description.to_string(), p.clone()));
                p
            }
        }
    };
    let p = problem.as_ref();
    let e = py.detach(move || evaluate_guarded(p, &x, &AtomicBool::new(false)));
    eval_to_py(py, &e)
}

// ------------------------------------------------------------------------------------------------
// Optimization runs
// ------------------------------------------------------------------------------------------------

/// A cancel flag a Python dispatcher can poll (`is_set()`).
#[pyclass(name = "CancelFlag", module = "magevo._core", frozen)]
struct CancelFlag(Arc<AtomicBool>);

#[pymethods]
impl CancelFlag {
    fn is_set(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
    fn set(&self) {
        self.0.store(true, Ordering::SeqCst)
    }
}

/// An executor whose `evaluate` calls a Python callable
/// `dispatch(description, candidates, cancel_flag) -> list of wire tuples in candidate order`
/// (the Ray dispatcher; `description` is the problem as JSON, see `evaluate_remote`), or None
/// when it saw the cancel flag (the batch is dropped, the run stops resumably). A dispatch that raises stops the run resumably (as Ctrl-C does) and the error is
/// raised once the run directory is consistent.
pub struct PyExecutor {
    dispatch: Py<PyAny>,
    workers: usize,
    cancel: Arc<AtomicBool>,
    error: Mutex<Option<PyErr>>,
}

fn placeholder(msg: &str) -> Evaluation {
    Evaluation::without_result("cancelled", msg.to_string())
}

impl Executor for PyExecutor {
    fn evaluate(
        &self,
        problem: &dyn Problem,
        candidates: &[Vec<f64>],
        cancel: &AtomicBool,
        done: &AtomicUsize,
    ) -> Vec<Evaluation> {
        let failed = |cancel: &AtomicBool| {
            cancel.store(true, Ordering::SeqCst);
            self.cancel.store(true, Ordering::SeqCst);
            candidates
                .iter()
                .map(|_| placeholder("the cluster executor failed"))
                .collect()
        };
        if self.error.lock().map(|e| e.is_some()).unwrap_or(true) {
            return failed(cancel);
        }
        let result: PyResult<Option<Vec<Evaluation>>> = Python::attach(|py| {
            let description = problem
                .describe()
                .ok_or_else(|| msg_err("this problem cannot be evaluated on a cluster"))?
                .to_json();
            let flag = Py::new(py, CancelFlag(self.cancel.clone()))?;
            let list = self
                .dispatch
                .call1(py, (description, candidates.to_vec(), flag))?
                .into_bound(py);
            if list.is_none() {
                // The dispatcher saw the cancel flag and dropped the generation.
                return Ok(None);
            }
            let mut out = Vec::with_capacity(candidates.len());
            for item in list.try_iter()? {
                out.push(eval_from_py(&item?)?);
            }
            if out.len() != candidates.len() {
                return Err(msg_err(format!(
                    "the dispatcher returned {} results for {} candidates",
                    out.len(),
                    candidates.len()
                )));
            }
            Ok(Some(out))
        });
        match result {
            Ok(Some(v)) => {
                done.fetch_add(v.len(), Ordering::Relaxed);
                v
            }
            Ok(None) => {
                cancel.store(true, Ordering::SeqCst);
                candidates
                    .iter()
                    .map(|_| placeholder("cancelled"))
                    .collect()
            }
            Err(e) => {
                if let Ok(mut slot) = self.error.lock() {
                    slot.get_or_insert(e);
                }
                failed(cancel)
            }
        }
    }
    fn workers(&self) -> usize {
        self.workers
    }
}

/// Forwards progress to a Python callable `progress(event, data)`: ("start", (label, seed,
/// generations_done, workers, human_mm)) and ("generation", dict of the generations.csv row).
struct PyProgress(Option<Py<PyAny>>);

impl PyProgress {
    fn send(&self, f: impl for<'py> FnOnce(Python<'py>) -> PyResult<(String, Bound<'py, PyAny>)>) {
        if let Some(cb) = &self.0 {
            Python::attach(|py| {
                let r = f(py).and_then(|(event, data)| cb.call1(py, (event, data)));
                if let Err(e) = r {
                    e.print(py);
                }
            });
        }
    }
}

impl RunObserver for PyProgress {
    fn on_start(&mut self, info: &magevo_format::RunInfo, done: u64, workers: usize) {
        let (label, seed, human) = (info.label.clone(), info.seed, info.human_mm);
        self.send(move |py| {
            let data = (label, seed, done, workers, human).into_pyobject(py)?;
            Ok(("start".to_string(), data.into_any()))
        });
    }
    fn on_generation(&mut self, row: &magevo_format::GenerationRow) {
        let row = row.clone();
        self.send(move |py| {
            let d = PyDict::new(py);
            d.set_item("generation", row.generation)?;
            d.set_item("evaluations", row.evaluations)?;
            d.set_item("best_mm", row.best_mm)?;
            d.set_item("best_so_far_mm", row.best_so_far_mm)?;
            d.set_item("mean_mm", row.mean_mm)?;
            d.set_item("sigma", row.sigma)?;
            d.set_item("restart", row.restart)?;
            d.set_item("failures", row.failures)?;
            d.set_item("wall_s", row.wall_s)?;
            Ok(("generation".to_string(), d.into_any()))
        });
    }
    fn on_mo_generation(
        &mut self,
        generation: u64,
        evaluations: u64,
        front_size: usize,
        hypervolume: Option<f64>,
    ) {
        self.send(move |py| {
            let d = PyDict::new(py);
            d.set_item("generation", generation)?;
            d.set_item("evaluations", evaluations)?;
            d.set_item("front_size", front_size)?;
            d.set_item("hypervolume", hypervolume)?;
            Ok(("mo_generation".to_string(), d.into_any()))
        });
    }
}

fn summary_dict<'py>(py: Python<'py>, s: &RunSummary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("stop", s.stop.name())?;
    d.set_item("resumable", s.stop.resumable())?;
    d.set_item("generations", s.generations)?;
    d.set_item("evaluations", s.evaluations)?;
    d.set_item("failures", s.failures)?;
    match &s.best {
        Some(b) => {
            let best = PyDict::new(py);
            best.set_item("fitness", b.fitness)?;
            best.set_item("x", b.x.clone())?;
            best.set_item("generation", b.generation)?;
            best.set_item("index", b.index)?;
            d.set_item("best", best)?;
        }
        None => d.set_item("best", py.None())?,
    }
    d.set_item("best_confirmed", s.best_confirmed)?;
    d.set_item("evaluations_to_target", s.evaluations_to_target)?;
    d.set_item("wall_s", s.wall_s)?;
    Ok(d)
}

/// Runs (or resumes) one optimization into `out`, exactly as `magevo optimize` does. With
/// `dispatch`, each generation's evaluations go to that Python callable (see [`PyExecutor`]);
/// without, to the local executor with `workers` threads (default: the experiment's).
/// For a resume, pass the run's own experiment (`Experiment.of_run`). Returns the run summary.
#[pyfunction]
#[pyo3(signature = (experiment, out, resume=false, generations=None, workers=None, max_wall_s=None, dispatch=None, dispatch_workers=1, progress=None))]
#[allow(clippy::too_many_arguments)]
fn optimize<'py>(
    py: Python<'py>,
    experiment: Option<&PyExperiment>,
    out: PathBuf,
    resume: bool,
    generations: Option<u64>,
    workers: Option<usize>,
    max_wall_s: Option<f64>,
    dispatch: Option<Py<PyAny>>,
    dispatch_workers: usize,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let request = OptimizeRequest {
        experiment: experiment.map(|e| e.inner.clone()),
        overrides: ExperimentOverrides {
            generations,
            workers,
            ..Default::default()
        },
        out: out.clone(),
        resume,
        max_wall_s,
        ..Default::default()
    };
    let exp = &request.experiment().map_err(err)?;
    let opts = request
        .options(Arc::new(AtomicBool::new(false)))
        .map_err(err)?;
    let ex = AnyExecutor::new(
        dispatch,
        dispatch_workers,
        request.workers(exp),
        &opts.cancel,
    )?;
    let o = &opts;
    let executor = ex.get();
    let result = interruptible(py, &opts.cancel, move || {
        let mut observer = PyProgress(progress);
        magevo_run::optimize(exp, executor, o, &mut observer)
    })?;
    // A dispatcher failure stopped the run resumably: report it now that the files are consistent.
    ex.raise_error()?;
    let summary = result.map_err(|e| {
        msg_err(cli_message(
            anyhow::Error::from(e).context(format!("run {}", out.display())),
        ))
    })?;
    let d = summary_dict(py, &summary)?;
    d.set_item("multi_objective", exp.is_multi_objective())?;
    Ok(d)
}

/// The local executor, or a [`PyExecutor`] when a dispatcher is given.
enum AnyExecutor {
    Local(LocalExecutor),
    Remote(PyExecutor),
}

impl AnyExecutor {
    fn new(
        dispatch: Option<Py<PyAny>>,
        dispatch_workers: usize,
        workers: usize,
        cancel: &Arc<AtomicBool>,
    ) -> PyResult<Self> {
        Ok(match dispatch {
            Some(d) => Self::Remote(PyExecutor {
                dispatch: d,
                workers: dispatch_workers.max(1),
                cancel: cancel.clone(),
                error: Mutex::new(None),
            }),
            None => Self::Local(LocalExecutor::new(workers).map_err(msg_err)?),
        })
    }

    fn get(&self) -> &(dyn Executor + Sync) {
        match self {
            Self::Local(l) => l,
            Self::Remote(r) => r,
        }
    }

    /// The error a dispatcher raised, if it did.
    fn raise_error(&self) -> PyResult<()> {
        match self {
            Self::Remote(r) => match r.error.lock().ok().and_then(|mut s| s.take()) {
                Some(e) => Err(e),
                None => Ok(()),
            },
            Self::Local(_) => Ok(()),
        }
    }
}

/// Draws the report of run directories into `out` (default: `report/` beside the first), exactly
/// as `magevo report` does. Returns (report.html, the PNG figures, notes on what was left out).
#[pyfunction]
#[pyo3(signature = (run_dirs, out=None))]
fn report(
    py: Python<'_>,
    run_dirs: Vec<PathBuf>,
    out: Option<PathBuf>,
) -> PyResult<(PathBuf, Vec<PathBuf>, Vec<String>)> {
    let out = out.unwrap_or_else(|| magevo_report::default_out_dir(&run_dirs));
    let s = py
        .detach(|| magevo_report::build_report(&run_dirs, &out))
        .map_err(|e| msg_err(cli_message(e)))?;
    Ok((
        s.html,
        s.figures.into_iter().map(|f| f.png).collect(),
        s.notes,
    ))
}

/// Re-simulates the `top` best distinct designs of each run directory (and the human design) at
/// another fidelity, exactly as `magevo verify` does: the scenario with `dim`, the duration if
/// given and `sets` applied, one parallel batch, `verify/` written into each run directory. With
/// `dispatch`, the batch goes to that Python callable (see [`PyExecutor`]); without, to `workers`
/// local threads (0: one per core); `rank` is `"search"` or `"confirmed"`, as `--rank`. Returns
/// the table `magevo verify` prints.
#[pyfunction]
#[pyo3(signature = (run_dirs, dim=3, top=1, duration_s=None, sets=Vec::new(), workers=0, dispatch=None, dispatch_workers=1, rank="search"))]
#[allow(clippy::too_many_arguments)]
fn verify(
    py: Python<'_>,
    run_dirs: Vec<PathBuf>,
    dim: usize,
    top: usize,
    duration_s: Option<f64>,
    sets: Vec<String>,
    workers: usize,
    dispatch: Option<Py<PyAny>>,
    dispatch_workers: usize,
    rank: &str,
) -> PyResult<String> {
    let request = VerifyRequest {
        run_dirs,
        dim,
        top,
        rank: rank.parse().map_err(msg_err)?,
        duration_s,
        sets,
        out: None,
        workers,
    };
    let sets = request.overrides();
    let progress = magevo_run::verify::VerifyProgress::default();
    let ex = AnyExecutor::new(dispatch, dispatch_workers, workers, &progress.cancel)?;
    let dirs = request.dirs();
    let executor = ex.get();
    let (d, s, p) = (&dirs, &sets, &progress);
    let result = interruptible(py, &progress.cancel, move || {
        magevo_run::verify::verify_runs(d, s, (top, request.rank), None, executor, p)
    })?;
    ex.raise_error()?;
    let all = result.map_err(|e| msg_err(cli_message(e)))?;
    Ok(dirs
        .iter()
        .zip(&all)
        .map(|(dir, rows)| magevo_run::verify::format_table(dir, rows))
        .collect())
}

// ------------------------------------------------------------------------------------------------
// Optimizers (ask/tell)
// ------------------------------------------------------------------------------------------------

/// Any magevo optimizer (CMA-ES, GA, with restarts) driven by ask/tell. Minimises.
#[pyclass(name = "Solver", module = "magevo._core")]
struct PySolver {
    inner: Solver,
}

fn report_dict<'py>(
    py: Python<'py>,
    r: &magevo_evolve::GenerationReport,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("generation", r.generation)?;
    d.set_item("evaluations", r.evaluations)?;
    d.set_item("best", r.best)?;
    d.set_item("best_x", r.best_x.clone())?;
    d.set_item("mean", r.mean)?;
    d.set_item("best_so_far", r.best_so_far)?;
    d.set_item("best_so_far_x", r.best_so_far_x.clone())?;
    d.set_item("sigma", r.sigma)?;
    d.set_item("restart", r.restart)?;
    d.set_item("restarted", r.restarted)?;
    Ok(d)
}

#[pymethods]
impl PySolver {
    /// `config_json`: a SolverConfig as JSON (`{"algorithm": "cmaes", ...CmaEsOptions}` or
    /// `{"algorithm": "ga", ...GaOptions}`); `restart_json`: a RestartConfig
    /// (`{"strategy": "ipop", ...}`) or None; `x0`: a point, or None for uniform in the bounds.
    #[new]
    #[pyo3(signature = (config_json, dim, x0=None, lower=None, upper=None, seed=1, restart_json=None))]
    fn new(
        config_json: &str,
        dim: usize,
        x0: Option<Vec<f64>>,
        lower: Option<Vec<f64>>,
        upper: Option<Vec<f64>>,
        seed: u64,
        restart_json: Option<&str>,
    ) -> PyResult<Self> {
        let config: SolverConfig = serde_json::from_str(config_json)
            .map_err(|e| msg_err(format!("optimizer options: {e}")))?;
        let restart: RestartConfig = match restart_json {
            Some(r) => {
                serde_json::from_str(r).map_err(|e| msg_err(format!("restart options: {e}")))?
            }
            None => RestartConfig::None,
        };
        let bounds = match (lower, upper) {
            (Some(l), Some(u)) => Some(Bounds::new(l, u).map_err(err)?),
            (None, None) => None,
            _ => return Err(msg_err("give both lower and upper bounds, or neither")),
        };
        let x0 = match x0 {
            Some(x) => X0::Point(x),
            None => X0::UniformInBounds,
        };
        Solver::new(&config, &restart, dim, bounds, x0, seed)
            .map(|inner| Self { inner })
            .map_err(|e| msg_err(format!("optimizer: {e}")))
    }

    /// The solver a run of `experiment` starts with (same options, x0, bounds and seed).
    #[staticmethod]
    fn from_experiment(experiment: &PyExperiment) -> PyResult<Self> {
        let exp = &experiment.inner;
        let problem = problem_of(exp).map_err(err)?;
        let x0 = initial_point(exp, problem.as_ref()).map_err(err)?;
        Solver::new(
            &exp.solver_config(),
            &exp.restart_config(problem.maximize()),
            problem.dimension(),
            problem.bounds(),
            x0,
            exp.config.seed,
        )
        .map(|inner| Self { inner })
        .map_err(|e| err(RunError::from(e)))
    }

    /// The pending generation: (generation number, candidates). Idempotent until `tell`.
    fn ask(&mut self) -> PyResult<(u64, Vec<Vec<f64>>)> {
        let a = self
            .inner
            .ask()
            .map_err(|e| msg_err(format!("optimizer: {e}")))?;
        Ok((a.generation, a.candidates))
    }

    /// Fitness values (to minimise) of the pending generation, in ask order.
    fn tell<'py>(
        &mut self,
        py: Python<'py>,
        generation: u64,
        fitness: Vec<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let r = self
            .inner
            .tell(generation, &fitness)
            .map_err(|e| msg_err(format!("optimizer: {e}")))?;
        report_dict(py, &r)
    }

    /// (pycma name, description) once the optimizer wants to stop, else None.
    fn termination(&self) -> Option<(String, String)> {
        self.inner
            .termination()
            .map(|r| (r.pycma_name().to_string(), format!("{r:?}")))
    }

    /// (x, f) of the best so far, or None.
    fn best(&self) -> Option<(Vec<f64>, f64)> {
        self.inner.best().map(|(x, f)| (x.to_vec(), f))
    }

    #[getter]
    fn generation(&self) -> u64 {
        self.inner.generation()
    }
    #[getter]
    fn evaluations(&self) -> u64 {
        self.inner.evaluations()
    }
    /// The whole state as JSON (a checkpoint; `from_json` continues bit for bit).
    fn to_json(&self) -> String {
        self.inner.to_json()
    }
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        Solver::from_json(text)
            .map(|inner| Self { inner })
            .map_err(|e| msg_err(format!("optimizer state: {e}")))
    }
}

/// A multi-objective optimizer (NSGA-II, MO-CMA-ES) driven by ask/tell. Every objective is
/// minimised.
#[pyclass(name = "MoSolver", module = "magevo._core")]
struct PyMoSolver {
    inner: MoSolver,
}

#[pymethods]
impl PyMoSolver {
    /// `config_json`: a MoSolverConfig as JSON (`{"algorithm": "nsga2", ...Nsga2Options}` or
    /// `{"algorithm": "mo-cmaes", ...MoCmaEsOptions}`); the bounds are required (the first
    /// population is drawn in them unless `x0` is given).
    #[new]
    #[pyo3(signature = (config_json, dim, objectives, lower, upper, seed=1, x0=None))]
    fn new(
        config_json: &str,
        dim: usize,
        objectives: usize,
        lower: Vec<f64>,
        upper: Vec<f64>,
        seed: u64,
        x0: Option<Vec<f64>>,
    ) -> PyResult<Self> {
        let config: MoSolverConfig = serde_json::from_str(config_json)
            .map_err(|e| msg_err(format!("optimizer options: {e}")))?;
        let bounds = Bounds::new(lower, upper).map_err(err)?;
        let x0 = x0.map_or(X0::UniformInBounds, X0::Point);
        MoSolver::new(&config, dim, objectives, Some(bounds), x0, seed)
            .map(|inner| Self { inner })
            .map_err(|e| msg_err(format!("optimizer: {e}")))
    }

    /// The pending generation: (generation number, candidates). Idempotent until `tell`.
    fn ask(&mut self) -> PyResult<(u64, Vec<Vec<f64>>)> {
        let a = self
            .inner
            .ask()
            .map_err(|e| msg_err(format!("optimizer: {e}")))?;
        Ok((a.generation, a.candidates))
    }

    /// One objective vector (minimised) per candidate of the pending generation, in ask order;
    /// non-finite values count as +inf. Returns the generation report.
    fn tell<'py>(
        &mut self,
        py: Python<'py>,
        generation: u64,
        objectives: Vec<Vec<f64>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let r = self
            .inner
            .tell(generation, &objectives)
            .map_err(|e| msg_err(format!("optimizer: {e}")))?;
        let d = PyDict::new(py);
        d.set_item("generation", r.generation)?;
        d.set_item("evaluations", r.evaluations)?;
        d.set_item("front_size", r.front_size)?;
        d.set_item("hypervolume", r.hypervolume)?;
        d.set_item("ideal", r.ideal)?;
        d.set_item("nadir", r.nadir)?;
        Ok(d)
    }

    /// The non-dominated members of the population: [(x, objectives)].
    fn front(&self) -> Vec<(Vec<f64>, Vec<f64>)> {
        self.inner
            .front()
            .into_iter()
            .map(|m| (m.x, m.objectives))
            .collect()
    }

    /// (name, description) once the budget is spent, else None.
    fn termination(&self) -> Option<(String, String)> {
        self.inner
            .termination()
            .map(|r| (r.pycma_name().to_string(), format!("{r:?}")))
    }

    #[getter]
    fn generation(&self) -> u64 {
        self.inner.generation()
    }
    #[getter]
    fn evaluations(&self) -> u64 {
        self.inner.evaluations()
    }
    #[getter]
    fn objectives(&self) -> usize {
        self.inner.objectives()
    }
    /// The whole state as JSON (`from_json` continues bit for bit).
    fn to_json(&self) -> String {
        self.inner.to_json()
    }
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        MoSolver::from_json_checked(text)
            .map(|inner| Self { inner })
            .map_err(|e| msg_err(format!("optimizer state: {e}")))
    }
}

/// A front's objective columns, objective rows and gene rows.
type FrontColumns = (Vec<String>, Vec<Vec<f64>>, Vec<Vec<f64>>);

/// A multi-objective run's front.csv: (objective columns, objective rows, gene rows), through
/// magevo_format's reader.
#[pyfunction]
fn read_front(path: PathBuf) -> PyResult<FrontColumns> {
    let f = magevo_format::read_front(&path).map_err(err)?;
    let (objectives, genes) = f.rows.into_iter().unzip();
    Ok((f.objectives, objectives, genes))
}

// ------------------------------------------------------------------------------------------------
// Design files
// ------------------------------------------------------------------------------------------------

/// Reads a design file (best.toml) as JSON of its fields.
#[pyfunction]
fn read_design(path: PathBuf) -> PyResult<String> {
    let d = magevo_format::read_design(&path).map_err(err)?;
    Ok(serde_json::to_string(&d).expect("a design serializes"))
}

/// Parses the text of a design file (`path` names it in errors) as JSON of its fields.
#[pyfunction]
#[pyo3(signature = (text, path="<string>".to_string()))]
fn parse_design(text: &str, path: String) -> PyResult<String> {
    let d = magevo_format::parse_design(Path::new(&path), text).map_err(err)?;
    Ok(serde_json::to_string(&d).expect("a design serializes"))
}

/// Writes a design file from JSON of its fields (fitness_mm, encoding, vector, magnetization,
/// source), in the CLI's format.
#[pyfunction]
fn write_design(path: PathBuf, design_json: &str) -> PyResult<()> {
    let d: magevo_format::DesignFile =
        serde_json::from_str(design_json).map_err(|e| msg_err(format!("design: {e}")))?;
    magevo_format::write_design(&path, &d).map_err(err)
}

/// The `magevo._core` extension module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("MagevoError", m.py().get_type::<MagevoError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<PyScenario>()?;
    m.add_class::<PyExperiment>()?;
    m.add_class::<PySolver>()?;
    m.add_class::<PyMoSolver>()?;
    m.add_function(wrap_pyfunction!(read_front, m)?)?;
    m.add_class::<CancelFlag>()?;
    m.add_function(wrap_pyfunction!(py_human_design, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate_remote, m)?)?;
    m.add_function(wrap_pyfunction!(verify, m)?)?;
    m.add_function(wrap_pyfunction!(report, m)?)?;
    m.add_function(wrap_pyfunction!(optimize, m)?)?;
    m.add_function(wrap_pyfunction!(read_design, m)?)?;
    m.add_function(wrap_pyfunction!(parse_design, m)?)?;
    m.add_function(wrap_pyfunction!(write_design, m)?)?;
    Ok(())
}
