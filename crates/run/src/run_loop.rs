//! The generation loop of an optimization, knowing nothing of files: each generation it asks the
//! optimizer for candidates, evaluates them on the executor, tells the optimizer their costs and
//! updates the run's state, then hands the generation and the state to a [`RunRecorder`] (the run
//! directory, in `magevo optimize`), which records them and writes the checkpoint before the state
//! comes back to the loop. Progress goes to a [`RunObserver`]. The stop rules (budget, optimizer
//! criterion, target, cancellation, wall-clock limit) are checked before each generation.

use crate::checkpoint::{BestRecord, Checkpoint};
use crate::error::RunError;
use crate::executor::Executor;
use crate::experiment::{Experiment, X0Config};
use crate::multi_fidelity::{self, Candidate};
use crate::problem::{Evaluation, Problem};
use magevo_evolve::{Optimizer, Solver, X0};
use magevo_format::{EvaluationRecord, GenerationRow, HighFidelityCells, RunInfo};
use magevo_scenario::human_design;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum StopReason {
    /// The generation budget was used up.
    Generations,
    /// The optimizer's own termination criterion (its pycma name).
    Optimizer(String),
    /// The best fitness reached the target.
    Target,
    /// Cancelled (Ctrl-C); resumable.
    Cancelled,
    /// The wall-clock limit of this session was reached; resumable.
    WallLimit,
}

impl StopReason {
    /// The name written to run.json and the checkpoint.
    pub fn name(&self) -> String {
        match self {
            StopReason::Generations => "generations".into(),
            StopReason::Optimizer(r) => format!("optimizer:{r}"),
            StopReason::Target => "target".into(),
            StopReason::Cancelled => "cancelled".into(),
            StopReason::WallLimit => "wall-limit".into(),
        }
    }
    /// True when a later `--resume` can continue.
    pub fn resumable(&self) -> bool {
        matches!(self, StopReason::Cancelled | StopReason::WallLimit)
    }
}

/// Receives progress. All methods default to doing nothing.
pub trait RunObserver {
    /// Before the first generation of this session.
    fn on_start(&mut self, _info: &RunInfo, _generations_done: u64, _workers: usize) {}
    /// Before a generation is evaluated: its search candidates and, in a multi-fidelity run, the
    /// confirmations at the high fidelity evaluated in the same batch.
    fn on_generation_start(&mut self, _generation: u64, _candidates: usize, _confirmations: usize) {
    }
    /// After a generation was recorded.
    fn on_generation(&mut self, _row: &GenerationRow) {}
    /// After a generation of a multi-objective run was recorded: its front's size and
    /// hypervolume.
    fn on_mo_generation(
        &mut self,
        _generation: u64,
        _evaluations: u64,
        _front_size: usize,
        _hypervolume: Option<f64>,
    ) {
    }
    /// Something the user should know (a stale lock taken over, a safe configuration edit).
    fn on_note(&mut self, _note: &str) {}
}

/// A silent observer.
pub struct Quiet;
impl RunObserver for Quiet {}

/// What the loop carries from one generation to the next: the optimizer and the checkpoint's
/// counters (generations, evaluations, failures, wall time, the best design).
pub struct RunState {
    /// The optimizer, whose state is the run's.
    pub solver: Solver,
    /// The counters and the best, and what the recorder adds to them (file lengths, the solver as
    /// JSON) when it writes the checkpoint.
    pub checkpoint: Checkpoint,
}

/// One finished generation, as the loop hands it to the recorder.
pub struct GenerationRecord<'a> {
    /// Each candidate's record, in candidate order.
    pub evaluations: Vec<EvaluationRecord>,
    /// The generation's row of generations.csv.
    pub row: GenerationRow,
    /// The evaluation of the new best design when this generation improved it (the state's
    /// `checkpoint.best` is already the new best).
    pub new_best: Option<&'a Evaluation>,
    /// A multi-fidelity run's confirmations applied in this generation (of designs chosen
    /// before it), in the order submitted; empty otherwise.
    pub high_evaluations: Vec<EvaluationRecord>,
    /// The high-fidelity evaluation of a new best confirmed design (the state's
    /// `checkpoint.multi_fidelity` already names it).
    pub new_high_best: Option<&'a Evaluation>,
    /// A multi-fidelity run's columns of generations.csv; None in a single-fidelity run.
    pub high_cells: Option<HighFidelityCells>,
}

/// Where a run is kept: each generation is handed over with the state after it, to be recorded
/// and checkpointed before the loop goes on (`magevo optimize` keeps it in a run directory).
pub trait RunRecorder {
    /// Records one generation; `state` is the state after it, to be checkpointed.
    fn record_generation(
        &mut self,
        generation: &GenerationRecord,
        state: &mut RunState,
    ) -> Result<(), RunError>;
    /// Records the confirmations a multi-fidelity run ran after its last generation (`records`,
    /// and the evaluation of a new best confirmed design among them), with the state after them.
    fn record_confirmations(
        &mut self,
        records: &[EvaluationRecord],
        new_high_best: Option<&Evaluation>,
        state: &mut RunState,
    ) -> Result<(), RunError>;
    /// Records how the run stopped, with the final state. `evaluations_to_target` is this
    /// session's; the result is the run's (an earlier session may have reached the target).
    fn finish(
        &mut self,
        stop: &StopReason,
        state: &mut RunState,
        evaluations_to_target: Option<u64>,
    ) -> Result<Option<u64>, RunError>;
}

/// What stops a session besides the experiment's own rules.
pub struct SessionLimits<'a> {
    /// Set to stop after the current evaluations (Ctrl-C).
    pub cancel: &'a AtomicBool,
    /// Counts finished evaluations (for a progress bar).
    pub evaluations_done: &'a AtomicUsize,
    /// Stop, resumably, once this much wall time has passed in this session.
    pub max_wall: Option<Duration>,
    /// When the session started.
    pub start: Instant,
}

/// The first mean (CMA-ES) or the centre of the initial population, as the experiment asks for it.
/// "zero" and "human" name the magnetization; the searched keys start at the scenario's own
/// values, so that a search begins from the field (say) the scenario describes.
pub fn initial_point(exp: &Experiment, problem: &dyn Problem) -> Result<X0, RunError> {
    let n = problem.dimension();
    let f = &exp.source;
    let key_genes = scenario_key_genes(exp);
    let with_key_genes = |mut v: Vec<f64>| {
        v.extend_from_slice(&key_genes);
        X0::Point(v)
    };
    let magnetization_genes = n - key_genes.len();
    Ok(match &exp.config.x0 {
        X0Config::Point(v) => {
            if v.len() != n {
                return Err(RunError::invalid(
                    f,
                    "x0",
                    format!("{} values", v.len()),
                    format!("{n} values"),
                ));
            }
            X0::Point(v.clone())
        }
        X0Config::Named(name) => match name.as_str() {
            "random" if problem.bounds().is_some() => X0::UniformInBounds,
            "human" => X0::Point(human_start(exp, n)?),
            // Test functions start where Hansen's reference tests do: (3, ..., 3).
            _ if exp.config.objective.is_some() => X0::Point(vec![3.0; n]),
            _ => with_key_genes(vec![0.0; magnetization_genes]),
        },
    })
}

/// The searched keys' genes at the scenario's own values (none for a test function).
fn scenario_key_genes(exp: &Experiment) -> Vec<f64> {
    match &exp.scenario {
        Some(s) => exp
            .config
            .search_keys
            .iter()
            .map(|k| k.gene(s.config.real(&k.key).unwrap_or(k.lower)))
            .collect(),
        None => Vec::new(),
    }
}

/// The whole starting point of `x0 = "human"` for a problem of `n` genes: the human design's
/// genes, then the searched keys' at the scenario's values.
pub fn human_start(exp: &Experiment, n: usize) -> Result<Vec<f64>, RunError> {
    let keys = scenario_key_genes(exp);
    let mut genes = human_genes(exp, n.saturating_sub(keys.len()))?;
    genes.extend(keys);
    Ok(genes)
}

/// The human design in the experiment's encoding (`x0 = "human"`): its nine segments' genes, or
/// an error naming `x0` where the robot has another number of segments or the encoding cannot
/// express the design (a direction encoding of another magnitude, say).
fn human_genes(exp: &Experiment, magnetization_genes: usize) -> Result<Vec<f64>, RunError> {
    let human = human_design();
    let encoding = &exp.config.encoding;
    if encoding.dimension(human.len()) != magnetization_genes {
        return Err(RunError::invalid(
            &exp.source,
            "x0",
            "human",
            format!(
                "a robot of {} segments (the human design's), not {magnetization_genes} {} genes",
                human.len(),
                encoding.name()
            ),
        ));
    }
    encoding.encode(&human).map_err(|e| {
        RunError::invalid(
            &exp.source,
            "x0",
            "human",
            format!("a design the {} encoding can express: {e}", encoding.name()),
        )
    })
}

/// The optimizer a fresh run of `exp` starts with: its first point, its bounds (the GA's box when
/// the problem has none) and its master seed.
pub fn new_solver(exp: &Experiment, problem: &dyn Problem) -> Result<Solver, RunError> {
    let x0 = initial_point(exp, problem)?;
    let bounds = match problem.bounds() {
        None if exp.config.algorithm == "ga" => problem.fallback_bounds(),
        b => b,
    };
    Ok(Solver::new(
        &exp.solver_config(),
        &exp.restart_config(problem.maximize()),
        problem.dimension(),
        bounds,
        x0,
        exp.config.seed,
    )?)
}

/// True when `fitness` reaches the experiment's target, in the problem's sense.
fn reaches_target(exp: &Experiment, maximize: bool, best: Option<&BestRecord>) -> bool {
    match (exp.config.target, best) {
        (Some(t), Some(b)) => (maximize && b.fitness >= t) || (!maximize && b.fitness <= t),
        _ => false,
    }
}

/// Why the run stops before its next generation, if it does.
fn stop_before_generation(
    exp: &Experiment,
    maximize: bool,
    state: &RunState,
    limits: &SessionLimits,
) -> Option<StopReason> {
    let cp = &state.checkpoint;
    if cp.generations_done >= exp.config.generations {
        return Some(StopReason::Generations);
    }
    if reaches_target(exp, maximize, cp.best.as_ref()) {
        return Some(StopReason::Target);
    }
    if let Some(r) = state.solver.termination() {
        return Some(StopReason::Optimizer(r.pycma_name().to_string()));
    }
    if limits.cancel.load(Ordering::Relaxed) {
        return Some(StopReason::Cancelled);
    }
    if limits.max_wall.is_some_and(|m| limits.start.elapsed() >= m) {
        return Some(StopReason::WallLimit);
    }
    None
}

/// Runs generations until a stop rule holds; returns why it stopped and the evaluations after
/// which this session reached the target, if it did. A multi-fidelity run (`[multi_fidelity]`)
/// confirms its chosen designs with the next generation's batch, and those still waiting when
/// the run ends for good in one last batch ([`crate::multi_fidelity`]).
pub fn run_generations(
    exp: &Experiment,
    problem: &dyn Problem,
    executor: &dyn Executor,
    limits: &SessionLimits,
    state: &mut RunState,
    recorder: &mut dyn RunRecorder,
    observer: &mut dyn RunObserver,
) -> Result<(StopReason, Option<u64>), RunError> {
    let maximize = problem.maximize();
    let wall_before = state.checkpoint.wall_s;
    let high =
        multi_fidelity::high_problem(exp).filter(|_| state.checkpoint.multi_fidelity.is_some());
    let mf = exp.config.multi_fidelity.as_ref();
    let mut evaluations_to_target = None;
    let mut stop = loop {
        if let Some(stop) = stop_before_generation(exp, maximize, state, limits) {
            break stop;
        }
        let ask = state.solver.ask()?;
        let pending = state
            .checkpoint
            .multi_fidelity
            .as_ref()
            .map(|m| m.pending.clone())
            .unwrap_or_default();
        observer.on_generation_start(ask.generation, ask.candidates.len(), pending.len());
        let (results, high_results) = evaluate(
            problem,
            high.as_ref().map(|h| h as &dyn Problem),
            executor,
            limits,
            &ask.candidates,
            &pending,
        );
        if limits.cancel.load(Ordering::Relaxed) {
            // Interrupted evaluations are not results: drop the generation, keep the checkpoint.
            break StopReason::Cancelled;
        }
        // The confirmations of the generation before are applied first, so that what they found
        // corrects this generation's fitness before the optimizer is told it.
        let confirmations = confirm(state, &pending, &high_results);
        let corrections: Vec<f64> = match (&state.checkpoint.multi_fidelity, mf) {
            (Some(m), Some(c)) => ask
                .candidates
                .iter()
                .map(|x| m.correction(c.radius, x))
                .collect(),
            _ => Vec::new(),
        };
        let costs = corrected_costs(problem, &results, &corrections);
        let report = state.solver.tell(ask.generation, &costs)?;
        let restart = report.restart.unwrap_or(0);
        let improved = best_of_generation(maximize, state.checkpoint.best.as_ref(), &results);
        let cp = &mut state.checkpoint;
        cp.evaluations += results.len() as u64;
        cp.failures += results.iter().filter(|e| e.failed()).count() as u64;
        cp.generations_done += 1;
        cp.wall_s = wall_before + limits.start.elapsed().as_secs_f64();
        let natural = |cost: f64| if maximize { -cost } else { cost };
        let row = GenerationRow {
            generation: ask.generation,
            evaluations: cp.evaluations,
            best_mm: natural(report.best),
            best_so_far_mm: natural(report.best_so_far),
            mean_mm: natural(report.mean),
            sigma: report.sigma,
            restart,
            failures: cp.failures,
            wall_s: cp.wall_s,
        };
        if let Some(i) = improved {
            cp.best = Some(BestRecord {
                fitness: results[i].fitness,
                x: ask.candidates[i].clone(),
                generation: ask.generation,
                index: i,
            });
        }
        if evaluations_to_target.is_none() && reaches_target(exp, maximize, cp.best.as_ref()) {
            evaluations_to_target = Some(cp.evaluations);
        }
        let mut evaluations: Vec<EvaluationRecord> = ask
            .candidates
            .iter()
            .zip(&results)
            .enumerate()
            .map(|(i, (x, e))| evaluation_record(ask.generation, i, restart, x, e))
            .collect();
        if let (Some(m), Some(c)) = (&mut cp.multi_fidelity, mf) {
            for (r, k) in evaluations.iter_mut().zip(&corrections) {
                r.fidelity = Some(magevo_format::FIDELITY_LOW.into());
                r.correction_mm = Some(*k).filter(|k| *k > 0.0);
            }
            let offered = pool_candidates(&ask, &results, &costs, restart, natural);
            m.offer(offered, c.top);
            if cp.generations_done.is_multiple_of(c.every) {
                m.choose();
            }
        }
        let high_cells = cp.multi_fidelity.as_ref().map(high_fidelity_cells);
        let generation = GenerationRecord {
            evaluations,
            row,
            new_best: improved.map(|i| &results[i]),
            high_evaluations: confirmations.records,
            new_high_best: confirmations.new_best.map(|i| &high_results[i]),
            high_cells,
        };
        recorder.record_generation(&generation, state)?;
        observer.on_generation(&generation.row);
    };
    if let (false, Some(h)) = (stop.resumable(), &high) {
        stop = confirm_the_rest(problem, h, executor, limits, state, recorder, observer)?
            .unwrap_or(stop);
    }
    state.checkpoint.wall_s = wall_before + limits.start.elapsed().as_secs_f64();
    if !stop.resumable() {
        state.checkpoint.finished = Some(stop.name());
    }
    Ok((stop, evaluations_to_target))
}

/// The confirmations a generation applied: their records and the index of a new best among them.
struct Confirmations {
    records: Vec<EvaluationRecord>,
    new_best: Option<usize>,
}

/// Applies the results of the pending confirmations to the multi-fidelity state (nothing in a
/// single-fidelity run).
fn confirm(state: &mut RunState, pending: &[Candidate], results: &[Evaluation]) -> Confirmations {
    let Some(m) = &mut state.checkpoint.multi_fidelity else {
        return Confirmations {
            records: Vec::new(),
            new_best: None,
        };
    };
    let new_best = m.apply_confirmations(results);
    let records = pending
        .iter()
        .zip(results)
        .map(|(c, e)| {
            let mut r = evaluation_record(c.generation, c.index, c.restart, &c.x, e);
            r.fidelity = Some(magevo_format::FIDELITY_HIGH.into());
            r
        })
        .collect();
    Confirmations { records, new_best }
}

/// The run ends for good: the designs still chosen or in the pool are confirmed in one last
/// batch, so that the last generations are checked too. Returns `Cancelled` when that batch was
/// interrupted (its results dropped; a resume runs it again).
fn confirm_the_rest(
    problem: &dyn Problem,
    high: &dyn Problem,
    executor: &dyn Executor,
    limits: &SessionLimits,
    state: &mut RunState,
    recorder: &mut dyn RunRecorder,
    observer: &mut dyn RunObserver,
) -> Result<Option<StopReason>, RunError> {
    let Some(m) = &mut state.checkpoint.multi_fidelity else {
        return Ok(None);
    };
    m.choose();
    let pending = m.pending.clone();
    if pending.is_empty() {
        return Ok(None);
    }
    let (_, results) = multi_fidelity::evaluate_together(
        executor,
        problem,
        high,
        &[],
        &pending,
        limits.cancel,
        limits.evaluations_done,
    );
    if limits.cancel.load(Ordering::Relaxed) {
        return Ok(Some(StopReason::Cancelled));
    }
    let confirmations = confirm(state, &pending, &results);
    observer.on_note(&format!(
        "confirmed the last {} design(s) at the high fidelity",
        pending.len()
    ));
    recorder.record_confirmations(
        &confirmations.records,
        confirmations.new_best.map(|i| &results[i]),
        state,
    )?;
    Ok(None)
}

/// Evaluates a generation's candidates, and in a multi-fidelity run (`high`) the pending
/// confirmations with them in one executor call.
fn evaluate(
    problem: &dyn Problem,
    high: Option<&dyn Problem>,
    executor: &dyn Executor,
    limits: &SessionLimits,
    candidates: &[Vec<f64>],
    pending: &[Candidate],
) -> (Vec<Evaluation>, Vec<Evaluation>) {
    let (cancel, done) = (limits.cancel, limits.evaluations_done);
    match high {
        None => (
            executor.evaluate(problem, candidates, cancel, done),
            Vec::new(),
        ),
        Some(h) => multi_fidelity::evaluate_together(
            executor, problem, h, candidates, pending, cancel, done,
        ),
    }
}

/// The costs the optimizer is told: each evaluation's, plus its multi-fidelity correction
/// (`corrections` is empty in a single-fidelity run).
fn corrected_costs(problem: &dyn Problem, results: &[Evaluation], corrections: &[f64]) -> Vec<f64> {
    results
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let c = problem.cost(e);
            match corrections.get(i) {
                // A correction lowers the fitness, so it raises the minimised cost.
                Some(&k) if k > 0.0 && c.is_finite() => c + k,
                _ => c,
            }
        })
        .collect()
}

/// A generation's candidates as the multi-fidelity pool takes them: the failed ones left out,
/// each with its low-fidelity and its told fitness.
fn pool_candidates(
    ask: &magevo_evolve::Ask,
    results: &[Evaluation],
    costs: &[f64],
    restart: u32,
    natural: impl Fn(f64) -> f64,
) -> Vec<Candidate> {
    let generation = ask.generation;
    ask.candidates
        .iter()
        .zip(results)
        .zip(costs)
        .enumerate()
        .filter(|(_, ((_, e), _))| !e.failed() && e.fitness.is_finite())
        .map(|(i, ((x, e), &c))| Candidate {
            x: x.clone(),
            generation,
            index: i,
            restart,
            low_fitness: e.fitness,
            told_fitness: natural(c),
        })
        .collect()
}

/// The high-fidelity columns of generations.csv.
fn high_fidelity_cells(m: &multi_fidelity::MultiFidelityState) -> HighFidelityCells {
    HighFidelityCells {
        high_evaluations: m.high_evaluations,
        high_best_so_far_mm: m.best_confirmed().and_then(|c| c.high_fitness),
    }
}

/// The index of the generation's best evaluation if it beats `best` (failures and non-finite
/// fitness never do; the first of equals wins).
fn best_of_generation(
    maximize: bool,
    best: Option<&BestRecord>,
    results: &[Evaluation],
) -> Option<usize> {
    let better = |f: f64, g: f64| if maximize { f > g } else { f < g };
    let mut improved: Option<usize> = None;
    for (i, e) in results.iter().enumerate() {
        let current = improved
            .map(|j| results[j].fitness)
            .or(best.map(|b| b.fitness));
        if e.fitness.is_finite() && !e.failed() && current.is_none_or(|c| better(e.fitness, c)) {
            improved = Some(i);
        }
    }
    improved
}

/// The record of one evaluation in evaluations.jsonl.
fn evaluation_record(
    generation: u64,
    index: usize,
    restart: u32,
    x: &[f64],
    e: &Evaluation,
) -> EvaluationRecord {
    EvaluationRecord {
        generation,
        index,
        restart,
        design: x.to_vec(),
        fitness_mm: e.fitness,
        distance_mm: e.distance_mm,
        termination_reason: e.reason.clone(),
        terminated_early: e.terminated_early,
        wall_s: e.wall_s,
        error: e.error.clone(),
        sampling_fitness_mm: e.sampling_fitness_mm.clone(),
        perturbation_fitness_mm: e.perturbation_fitness_mm.clone(),
        fidelity: None,
        correction_mm: None,
    }
}
