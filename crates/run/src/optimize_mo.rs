//! A multi-objective optimization run (algorithm `nsga2` or `mo-cmaes`) on a test problem
//! (`objective = "zdt1:30"`) or on a robot with `objectives = [...]`, with its own run directory
//! files:
//!
//! - `generations.csv`: `generation,evaluations,front_size,hypervolume,failures,wall_s`, one row
//!   per generation (hypervolume of the current front at the reference point: 1.1 in every
//!   objective for the test problems unless the solver's options give another; for a robot each
//!   objective's `reference`);
//! - `front.csv`: the current front, one row per non-dominated design: the objectives (`f1..fm`
//!   for a test problem; a robot's objective columns, e.g. `distance_mm,directions`, in their own
//!   units and sense) then the genes `x1..xn`, rewritten after every generation;
//! - `front/NNN.toml` (robots): each front member as a design file in best.toml's format, so
//!   that `magevo simulate --design front/000.toml` runs it;
//! - `evaluations.jsonl`: one line per evaluation (`generation`, `index`, `design`, `objectives`;
//!   for a robot also `reason` and, for a failed one, `error`; its objectives are then null);
//! - `checkpoint.json`: the multi-objective solver's state and the files' lengths, as for the
//!   single-objective runs, so that `--resume` continues bit for bit;
//! - `config.resolved.toml` and `run.json` as for every run (a robot's also holds the human
//!   design's objective values, `human_objectives`).
//!
//! The test problems take microseconds, so they are evaluated in this process, in order; a
//! robot's simulations go to the executor ([`RobotObjectives::evaluate`]).

use crate::error::RunError;
use crate::executor::Executor;
use crate::experiment::{Experiment, X0Config};
pub use crate::problem::mo_test_function::{is_multi_objective_spec, parse_mo_objective};
use crate::problem::robot_objectives::{ObjectiveValues, RobotObjectives};
use crate::run_loop::{RunObserver, StopReason};
use crate::run_options::{OptimizeOptions, RunSummary};
use crate::rundir;
use crate::safefs::append_line;
use magevo_evolve::{Ask, Bounds, MoSolver, MoTestProblem, MultiObjectiveOptimizer, X0};
use magevo_format::{atomic_write, DesignFile, Front, MoGenerationRow, RunInfo};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::Instant;

/// Version of the multi-objective checkpoint format.
pub const MO_FORMAT: u32 = 1;

/// Header of a multi-objective run's generations.csv.
pub const GENERATIONS_HEADER: &str = magevo_format::MO_GENERATIONS_HEADER;

/// Everything needed to continue a multi-objective run exactly.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MoCheckpoint {
    /// [`MO_FORMAT`].
    pub multi_objective_format: u32,
    /// The solver's whole state as JSON ([`MoSolver::to_json`]).
    pub solver: String,
    /// Generations completed.
    pub generations_done: u64,
    /// Evaluations completed.
    pub evaluations: u64,
    /// Evaluations with a non-finite objective.
    pub failures: u64,
    /// Wall time of the run so far, s (summed over sessions).
    pub wall_s: f64,
    /// Byte length of generations.csv after the last completed generation.
    pub generations_bytes: u64,
    /// Byte length of evaluations.jsonl after the last completed generation.
    pub evaluations_bytes: u64,
    /// Why the run stopped, once it has finished.
    pub finished: Option<String>,
    /// [`crate::config_check::fingerprint`] of config.resolved.toml as the run wrote it, checked
    /// on resume as for the single-objective runs (absent in checkpoints written before it was
    /// recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config_hash: Option<String>,
    /// That file's text, so that an edit can be reported key by key.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config_resolved: Option<String>,
}

impl MoCheckpoint {
    fn record_config(&mut self, text: &str) {
        self.config_hash = Some(crate::config_check::fingerprint(text));
        self.config_resolved = Some(text.to_string());
    }

    fn save(&self, path: &Path) -> Result<(), RunError> {
        let text = serde_json::to_string(self).map_err(|e| RunError::Other(e.to_string()))?;
        atomic_write(path, text.as_bytes()).map_err(RunError::io(path))
    }

    fn load(path: &Path) -> Result<Self, RunError> {
        let text = std::fs::read_to_string(path).map_err(RunError::io(path))?;
        let c: MoCheckpoint = serde_json::from_str(&text).map_err(|e| RunError::Resume {
            dir: path.display().to_string(),
            reason: format!("not a multi-objective checkpoint: {e}"),
        })?;
        if c.multi_objective_format != MO_FORMAT {
            return Err(RunError::Resume {
                dir: path.display().to_string(),
                reason: format!(
                    "multi-objective checkpoint format {} is not {MO_FORMAT}",
                    c.multi_objective_format
                ),
            });
        }
        Ok(c)
    }
}

/// The path of front.csv in a run directory.
pub fn front_path(dir: &Path) -> PathBuf {
    dir.join(magevo_format::FRONT_FILE)
}

/// What a multi-objective run optimizes.
enum MoProblem {
    /// A test problem with `dim` variables.
    Test { problem: MoTestProblem, dim: usize },
    /// A robot's `objectives` (boxed: far larger than a test problem).
    Robot(Box<RobotObjectives>),
}

impl MoProblem {
    fn of(exp: &Experiment) -> Result<Self, RunError> {
        if let Some(r) = RobotObjectives::of(exp)? {
            return Ok(Self::Robot(Box::new(r)));
        }
        let spec = exp.config.objective.as_deref().unwrap_or_default();
        let (problem, dim) = parse_mo_objective(spec)
            .map_err(|e| RunError::invalid(&exp.source, "objective", spec, e))?;
        Ok(Self::Test { problem, dim })
    }

    fn dim(&self) -> usize {
        match self {
            Self::Test { dim, .. } => *dim,
            Self::Robot(r) => r.space.dimension(),
        }
    }

    fn objectives(&self) -> usize {
        match self {
            Self::Test { problem, .. } => problem.objectives(),
            Self::Robot(r) => r.objectives.len(),
        }
    }

    fn bounds(&self) -> Bounds {
        match self {
            Self::Test { problem, dim } => problem.bounds(*dim),
            Self::Robot(r) => crate::problem::robot::search_box(&r.space),
        }
    }
}

/// One generation evaluated: what the optimizer is told, the lines of evaluations.jsonl, and
/// how many candidates failed.
struct Evaluated {
    told: Vec<Vec<f64>>,
    lines: String,
    failed: u64,
}

fn evaluate_generation(
    problem: &MoProblem,
    ask: &Ask,
    executor: &dyn Executor,
    opts: &OptimizeOptions,
) -> Evaluated {
    let mut lines = String::new();
    let mut push = |line: serde_json::Value| {
        lines.push_str(&line.to_string());
        lines.push('\n');
    };
    let (told, failed) = match problem {
        MoProblem::Test { problem, .. } => {
            let told: Vec<Vec<f64>> = ask
                .candidates
                .iter()
                .map(|x| {
                    let f = problem.evaluate(x);
                    opts.evaluations_done.fetch_add(1, Ordering::Relaxed);
                    f
                })
                .collect();
            for (i, (x, f)) in ask.candidates.iter().zip(&told).enumerate() {
                push(serde_json::json!({
                    "generation": ask.generation, "index": i, "design": x, "objectives": f,
                }));
            }
            let failed = told.iter().filter(|f| f.iter().any(|v| !v.is_finite()));
            let failed = failed.count() as u64;
            (told, failed)
        }
        MoProblem::Robot(r) => {
            let values = r.evaluate(
                &ask.candidates,
                executor,
                &opts.cancel,
                &opts.evaluations_done,
            );
            for (i, (x, v)) in ask.candidates.iter().zip(&values).enumerate() {
                push(robot_line(ask.generation, i, x, v));
            }
            let failed = values.iter().filter(|v| v.values.is_none()).count() as u64;
            (values.iter().map(|v| r.minimised(v)).collect(), failed)
        }
    };
    Evaluated {
        told,
        lines,
        failed,
    }
}

/// A robot candidate's line of evaluations.jsonl.
fn robot_line(generation: u64, index: usize, x: &[f64], v: &ObjectiveValues) -> serde_json::Value {
    let mut line = serde_json::json!({
        "generation": generation, "index": index, "design": x, "objectives": v.values,
        "reason": v.reason,
    });
    if let Some(e) = &v.error {
        line["error"] = serde_json::json!(e);
    }
    line
}

/// Runs (or resumes) one multi-objective optimization into `opts.out`; a robot's simulations
/// run on `executor`.
pub fn optimize_multi(
    exp: &Experiment,
    executor: &dyn Executor,
    opts: &OptimizeOptions,
    observer: &mut dyn RunObserver,
) -> Result<RunSummary, RunError> {
    let session_start = Instant::now();
    let problem = MoProblem::of(exp)?;
    // One writer per run directory, and nothing in it followed through a link (as for the
    // single-objective runs).
    let job = if opts.resume {
        "optimize --resume"
    } else {
        "optimize"
    };
    let lock = crate::lock::acquire(&opts.out, job, opts.take_over_lock)?;
    if let Some(h) = &lock.taken_over {
        observer.on_note(&format!("took over the stale lock of {}", h.describe()));
    }
    let removed = crate::safefs::prepare_run_dir(&opts.out)?;
    if removed > 0 {
        observer.on_note(&format!(
            "removed {removed} temporary file(s) left by an interrupted job"
        ));
    }
    let paths = rundir::RunPaths::new(&opts.out);
    let (mut solver, mut cp) = if opts.resume {
        let (solver, cp, notes) = resume(&paths)?;
        for note in notes {
            observer.on_note(&note);
        }
        (solver, cp)
    } else {
        fresh(exp, &problem, executor, &paths)?
    };
    if opts.resume && cp.generations_done > 0 {
        // front.csv may be a generation ahead of the checkpoint if the run was killed between
        // the two writes: rewrite it from the restored state.
        write_front(exp, &paths, &solver, &problem, cp.generations_done - 1)?;
    }
    let mut info = magevo_format::read_run_info(&paths.run_json)?;
    info.status = "running".into();
    info.generations = exp.config.generations;
    magevo_format::write_run_info(&paths.run_json, &info)?;
    observer.on_start(&info, cp.generations_done, executor.workers());
    let wall_before = cp.wall_s;
    let mut last_hypervolume = None;
    let stop = loop {
        if cp.generations_done >= exp.config.generations {
            break StopReason::Generations;
        }
        if let Some(r) = solver.termination() {
            break StopReason::Optimizer(r.pycma_name().to_string());
        }
        if opts.cancel.load(Ordering::Relaxed) {
            break StopReason::Cancelled;
        }
        if opts.max_wall.is_some_and(|m| session_start.elapsed() >= m) {
            break StopReason::WallLimit;
        }
        let ask = solver.ask()?;
        observer.on_generation_start(ask.generation, ask.candidates.len(), 0);
        let e = evaluate_generation(&problem, &ask, executor, opts);
        // A robot generation interrupted (Ctrl-C, a failed cluster executor) is dropped whole:
        // its cancelled simulations could not count, and the resumed run asks it again.
        if matches!(problem, MoProblem::Robot(_)) && opts.cancel.load(Ordering::Relaxed) {
            break StopReason::Cancelled;
        }
        let report = solver.tell(ask.generation, &e.told)?;
        cp.evaluations += e.told.len() as u64;
        cp.failures += e.failed;
        cp.generations_done += 1;
        cp.wall_s = wall_before + session_start.elapsed().as_secs_f64();
        if !e.lines.is_empty() {
            append_line(&paths.evaluations, e.lines.trim_end_matches('\n'))?;
        }
        let row = MoGenerationRow {
            generation: ask.generation,
            evaluations: cp.evaluations,
            front_size: report.front_size,
            hypervolume: report.hypervolume,
            failures: cp.failures,
            wall_s: cp.wall_s,
        };
        append_line(&paths.generations, &row.to_csv_line())?;
        write_front(exp, &paths, &solver, &problem, ask.generation)?;
        last_hypervolume = report.hypervolume;
        cp.generations_bytes = rundir::file_len(&paths.generations)?;
        cp.evaluations_bytes = rundir::file_len(&paths.evaluations)?;
        cp.solver = solver.to_json();
        cp.save(&paths.checkpoint)?;
        observer.on_mo_generation(
            ask.generation,
            cp.evaluations,
            report.front_size,
            report.hypervolume,
        );
    };
    finish(
        &paths,
        &mut info,
        &solver,
        &mut cp,
        &stop,
        wall_before,
        session_start,
        last_hypervolume,
    )?;
    drop(lock);
    Ok(RunSummary {
        stop,
        generations: cp.generations_done,
        evaluations: cp.evaluations,
        failures: cp.failures,
        best: None,
        best_confirmed: None,
        evaluations_to_target: None,
        wall_s: cp.wall_s,
    })
}

/// The last checkpoint and run.json of a session: how it stopped, the counts, the front.
#[allow(clippy::too_many_arguments)]
fn finish(
    paths: &rundir::RunPaths,
    info: &mut RunInfo,
    solver: &MoSolver,
    cp: &mut MoCheckpoint,
    stop: &StopReason,
    wall_before: f64,
    session_start: Instant,
    last_hypervolume: Option<f64>,
) -> Result<(), RunError> {
    cp.wall_s = wall_before + session_start.elapsed().as_secs_f64();
    if !stop.resumable() {
        cp.finished = Some(stop.name());
    }
    cp.solver = solver.to_json();
    cp.save(&paths.checkpoint)?;
    info.status = if stop.resumable() {
        "interrupted".into()
    } else {
        "finished".into()
    };
    let extra = &mut info.extra;
    extra.insert("stop_reason".into(), serde_json::json!(stop.name()));
    extra.insert(
        "generations_done".into(),
        serde_json::json!(cp.generations_done),
    );
    extra.insert("evaluations".into(), serde_json::json!(cp.evaluations));
    extra.insert("failures".into(), serde_json::json!(cp.failures));
    extra.insert("wall_s".into(), serde_json::json!(cp.wall_s));
    let front = solver.front();
    extra.insert("front_size".into(), serde_json::json!(front.len()));
    if let Some(h) = last_hypervolume {
        extra.insert("hypervolume".into(), serde_json::json!(h));
    }
    magevo_format::write_run_info(&paths.run_json, info)?;
    Ok(())
}

/// Rewrites front.csv (one row per non-dominated design, sorted by the first objective, best
/// first) and, for a robot, `front/NNN.toml` in the same order.
fn write_front(
    exp: &Experiment,
    paths: &rundir::RunPaths,
    solver: &MoSolver,
    problem: &MoProblem,
    generation: u64,
) -> Result<(), RunError> {
    let mut members = solver.front();
    members.sort_by(|a, b| a.objectives[0].total_cmp(&b.objectives[0]));
    let path = front_path(&paths.dir);
    let front = match problem {
        MoProblem::Test { dim, .. } => Front {
            objectives: (1..=solver.objectives()).map(|k| format!("f{k}")).collect(),
            genes: *dim,
            rows: members
                .iter()
                .map(|m| (m.objectives.clone(), m.x.clone()))
                .collect(),
        },
        MoProblem::Robot(r) => Front {
            objectives: r.columns(),
            genes: r.space.dimension(),
            rows: members
                .iter()
                .map(|m| (r.from_minimised(&m.objectives), m.x.clone()))
                .collect(),
        },
    };
    if let MoProblem::Robot(r) = problem {
        write_front_designs(exp, paths, r, &front, generation)?;
    }
    magevo_format::write_front(&path, &front)?;
    Ok(())
}

/// `front/NNN.toml`: each member as a design file (best.toml's format: `simulate --design`
/// runs it), its objective values in `source`; files of a larger earlier front are removed.
fn write_front_designs(
    exp: &Experiment,
    paths: &rundir::RunPaths,
    r: &RobotObjectives,
    front: &Front,
    generation: u64,
) -> Result<(), RunError> {
    let dir = paths.dir.join(magevo_format::FRONT_DIR);
    std::fs::create_dir_all(&dir).map_err(RunError::io(&dir))?;
    let distance = r.objectives.iter().position(|o| o.name == "distance");
    for (k, (values, x)) in front.rows.iter().enumerate() {
        let decoded = r.space.decode(x).map_err(|reason| {
            RunError::Other(format!("front member {k} cannot be decoded: {reason}"))
        })?;
        let described: Vec<String> = front
            .objectives
            .iter()
            .zip(values)
            .map(|(c, v)| format!("{c} = {v}"))
            .collect();
        let design = DesignFile {
            fitness_mm: distance.map(|i| values[i]).filter(|v| v.is_finite()),
            encoding: exp.config.encoding.name().into(),
            vector: x.clone(),
            magnetization: decoded.magnetization,
            settings: decoded.settings.into_iter().collect(),
            source: Some(format!(
                "{} front member {k} after generation {generation}: {}",
                paths.dir.display(),
                described.join(", ")
            )),
        };
        magevo_format::write_design(&magevo_format::front_design_path(&paths.dir, k), &design)?;
    }
    for entry in std::fs::read_dir(&dir).map_err(RunError::io(&dir))? {
        let p = entry.map_err(RunError::io(&dir))?.path();
        let stale = p
            .file_stem()
            .and_then(|s| s.to_str())
            .and_then(|s| s.parse::<usize>().ok())
            .is_some_and(|k| k >= front.rows.len());
        if stale && p.extension().is_some_and(|e| e == "toml") {
            std::fs::remove_file(&p).map_err(RunError::io(&p))?;
        }
    }
    Ok(())
}

fn fresh(
    exp: &Experiment,
    problem: &MoProblem,
    executor: &dyn Executor,
    paths: &rundir::RunPaths,
) -> Result<(MoSolver, MoCheckpoint), RunError> {
    let dim = problem.dim();
    if paths.checkpoint.exists() {
        return Err(RunError::Other(format!(
            "{} already holds a run (checkpoint.json); continue it with --resume or choose another --out",
            paths.dir.display()
        )));
    }
    std::fs::create_dir_all(&paths.dir).map_err(RunError::io(&paths.dir))?;
    let x0 = match &exp.config.x0 {
        X0Config::Point(v) => {
            if v.len() != dim {
                return Err(RunError::invalid(
                    &exp.source,
                    "x0",
                    format!("{} values", v.len()),
                    format!("{dim} values"),
                ));
            }
            X0::Point(v.clone())
        }
        // The human design is the first population's first member; otherwise the
        // multi-objective solvers draw their whole first population in the box.
        X0Config::Named(name) if name == "human" => {
            X0::Point(crate::run_loop::human_start(exp, dim)?)
        }
        X0Config::Named(_) => X0::UniformInBounds,
    };
    let solver = MoSolver::new(
        &exp.mo_solver_config(),
        dim,
        problem.objectives(),
        Some(problem.bounds()),
        x0,
        exp.config.seed,
    )?;
    let c = &exp.config;
    let config = exp.to_toml();
    atomic_write(&paths.config, config.as_bytes()).map_err(RunError::io(&paths.config))?;
    atomic_write(
        &paths.generations,
        format!("{GENERATIONS_HEADER}\n").as_bytes(),
    )
    .map_err(RunError::io(&paths.generations))?;
    atomic_write(&paths.evaluations, b"").map_err(RunError::io(&paths.evaluations))?;
    let _ = std::fs::remove_file(front_path(&paths.dir));
    let _ = std::fs::remove_dir_all(paths.dir.join(magevo_format::FRONT_DIR));
    let mut extra = serde_json::Map::new();
    extra.insert("source".into(), serde_json::json!(exp.source));
    extra.insert("objective".into(), serde_json::json!(c.objective));
    extra.insert("objectives".into(), serde_json::json!(problem.objectives()));
    extra.insert("multi_objective".into(), serde_json::json!(true));
    let reference = match exp.mo_solver_config() {
        magevo_evolve::MoSolverConfig::Nsga2(o) => o.reference_point,
        magevo_evolve::MoSolverConfig::MoCmaes(o) => o.reference_point,
    };
    extra.insert("hypervolume_reference".into(), serde_json::json!(reference));
    let mut info = RunInfo {
        label: exp.label(),
        algorithm: c.algorithm.clone(),
        preset: c.preset.clone(),
        seed: c.seed,
        encoding: "none".into(),
        dim: 0,
        segments: 0,
        popsize: c.popsize,
        generations: c.generations,
        human_mm: None,
        human_magnetization: Vec::new(),
        status: "created".into(),
        extra,
    };
    if let MoProblem::Robot(r) = problem {
        describe_robot(exp, r, executor, &mut info);
    }
    magevo_format::write_run_info(&paths.run_json, &info)?;
    let mut cp = MoCheckpoint {
        multi_objective_format: MO_FORMAT,
        solver: solver.to_json(),
        generations_done: 0,
        evaluations: 0,
        failures: 0,
        wall_s: 0.0,
        generations_bytes: rundir::file_len(&paths.generations)?,
        evaluations_bytes: 0,
        finished: None,
        config_hash: None,
        config_resolved: None,
    };
    cp.record_config(&config);
    cp.save(&paths.checkpoint)?;
    Ok((solver, cp))
}

/// A robot run's run.json: the robot, its objectives (columns, senses, references in their own
/// units and sense) and the human design's objective values, simulated once.
fn describe_robot(
    exp: &Experiment,
    r: &RobotObjectives,
    executor: &dyn Executor,
    info: &mut RunInfo,
) {
    let scenario = exp.scenario.as_ref().expect("a robot experiment");
    info.encoding = exp.config.encoding.name().into();
    info.dim = scenario.config.dim;
    info.segments = r.space.segments;
    let extra = &mut info.extra;
    extra.insert("objective_columns".into(), serde_json::json!(r.columns()));
    let senses: Vec<&str> = r
        .objectives
        .iter()
        .map(|o| match o.sense {
            magevo_scenario::objectives::Sense::Max => "max",
            magevo_scenario::objectives::Sense::Min => "min",
        })
        .collect();
    extra.insert("objective_senses".into(), serde_json::json!(senses));
    let references: Vec<f64> = r.objectives.iter().map(|o| o.reference).collect();
    extra.insert("objective_references".into(), serde_json::json!(references));
    if let Some((human, distance)) = r.human(exp, executor) {
        info.human_mm = distance.filter(|d| d.is_finite());
        info.human_magnetization = magevo_scenario::human_design();
        extra.insert("human_objectives".into(), serde_json::json!(human.values));
        extra.insert("human_reason".into(), serde_json::json!(human.reason));
    }
}

fn resume(paths: &rundir::RunPaths) -> Result<(MoSolver, MoCheckpoint, Vec<String>), RunError> {
    let dir = paths.dir.display().to_string();
    if !paths.checkpoint.exists() {
        return Err(RunError::Resume {
            dir,
            reason: "no checkpoint.json: nothing to resume".into(),
        });
    }
    let mut cp = MoCheckpoint::load(&paths.checkpoint)?;
    // Everything is checked before any file is cut back.
    let solver = MoSolver::from_json_checked(&cp.solver).map_err(|e| RunError::Resume {
        dir,
        reason: format!("the solver state does not parse: {e}"),
    })?;
    let current = std::fs::read_to_string(&paths.config).map_err(RunError::io(&paths.config))?;
    let notes = crate::config_check::check_config(
        &paths.dir,
        cp.config_resolved.as_deref(),
        cp.config_hash.as_deref(),
        &current,
    )?;
    cp.record_config(&current);
    rundir::truncate_to(&paths.generations, cp.generations_bytes)?;
    rundir::truncate_to(&paths.evaluations, cp.evaluations_bytes)?;
    Ok((solver, cp, notes))
}
