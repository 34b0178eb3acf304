//! `verify`: re-simulates the best designs of a run at another fidelity (a 2D search checked in
//! 3D, say) and writes the comparison.

use crate::error::RunError;
use crate::executor::Executor;
use crate::optimize::resolved_experiment;
use crate::problem::{Evaluation, SimulationList};
use crate::rundir::{to_trajectory, RunPaths};
use magevo_format::{atomic_write, read_evaluations, write_trajectory};
use magevo_scenario::{human_design, Design, Scenario};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// Which of a run's designs a verification ranks. A study file reads it by [`Rank::name`], as
/// the command line does.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Deserialize)]
#[serde(try_from = "String")]
pub enum Rank {
    /// The search's own evaluations, by the fitness the search gave them (the confirmations of a
    /// multi-fidelity run left out, so that one fidelity is ranked).
    #[default]
    Search,
    /// A multi-fidelity run's confirmed designs, by their high-fidelity fitness: what its
    /// best.toml holds first. For a run whose high fidelity is a screen rather than the
    /// check's fidelity (a 2D check under perturbations, say), this is the design to check.
    Confirmed,
}

impl Rank {
    /// Its name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Rank::Search => "search",
            Rank::Confirmed => "confirmed",
        }
    }
}

impl TryFrom<String> for Rank {
    type Error = String;
    fn try_from(s: String) -> Result<Self, String> {
        s.parse()
    }
}

impl std::str::FromStr for Rank {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        [Rank::Search, Rank::Confirmed]
            .into_iter()
            .find(|r| r.name() == s)
            .ok_or_else(|| format!("unknown rank {s:?}: search or confirmed"))
    }
}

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
    /// Each particle sampling's fitness at the verification fidelity, when its scenario scores
    /// over several (`fitness.samplings` > 1).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub verify_sampling_fitness_mm: Vec<f64>,
    /// Each perturbation's fitness at the verification fidelity, in the order drawn, when its
    /// scenario scores robustly (`fitness.robust.perturbations` > 0); `verify_fitness_mm` is
    /// then their aggregate.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub verify_perturbation_fitness_mm: Vec<f64>,
    /// Wall time of the verification run, s.
    pub wall_s: f64,
    /// Per segment (y, z).
    pub magnetization: Vec<[f64; 2]>,
    /// The values of the run's searched scenario keys in this design (applied before the
    /// verification's own overrides).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub settings: BTreeMap<String, f64>,
}

/// What one run directory contributes to a verification: the designs chosen from its log, each
/// with the index of the scenario it is simulated in, and the run's verification scenario.
struct RunToVerify<'a> {
    run_dir: &'a Path,
    /// Index into the distinct scenarios: the run's scenario with the verification's overrides.
    scenario: usize,
    chosen: Vec<magevo_format::EvaluationRecord>,
    /// How `chosen` was ranked.
    rank: Rank,
    designs: Vec<(usize, Design)>,
    human_search_mm: f64,
}

/// How far a verification has come, for a progress display on another thread: `total` is set
/// once the designs are chosen, `done` counts finished simulations. Setting `cancel` stops the
/// simulations; the verification then returns an error and writes nothing.
#[derive(Debug, Default)]
pub struct VerifyProgress {
    pub total: AtomicUsize,
    pub done: AtomicUsize,
    pub cancel: Arc<AtomicBool>,
    /// Take over stale locks of the run directories (their holders were killed): see
    /// [`crate::lock`].
    pub take_over_lock: bool,
}

/// Re-simulates the `top` best distinct designs of `run_dir` by the search's ranking (and the
/// human design) with the scenario changed by `sets` (e.g. `dim=3`), writing `verify/` inside the
/// run directory (or `out`).
pub fn verify(
    run_dir: &Path,
    sets: &[String],
    top: usize,
    out: Option<&Path>,
    executor: &dyn Executor,
) -> Result<Vec<VerifiedDesign>, RunError> {
    let progress = VerifyProgress::default();
    let mut all = verify_runs(
        &[run_dir],
        sets,
        (top, Rank::Search),
        out,
        executor,
        &progress,
    )?;
    Ok(all.pop().unwrap_or_default())
}

/// [`verify`] for several runs at once (the seeds of a study): every chosen design of every run is
/// simulated in one parallel batch, and the human design once per distinct verification scenario
/// rather than once per run. Each run gets its own `verify/` (`out` is allowed for one run only).
pub fn verify_runs(
    run_dirs: &[&Path],
    sets: &[String],
    (top, rank): (usize, Rank),
    out: Option<&Path>,
    executor: &dyn Executor,
    progress: &VerifyProgress,
) -> Result<Vec<Vec<VerifiedDesign>>, RunError> {
    if out.is_some() && run_dirs.len() > 1 {
        return Err(RunError::Other(
            "--out names one output directory; with several run directories each gets its own \
             verify/"
                .into(),
        ));
    }
    // Each run directory is locked for the whole check, so that no optimize writes it meanwhile
    // (and no second verify writes its verify/); the locks go when this function returns.
    let _locks = lock_runs(run_dirs, progress.take_over_lock)?;
    // Resolve everything before simulating anything, so that a bad run directory fails fast.
    let mut scenarios = Scenarios::default();
    let runs: Vec<RunToVerify> = run_dirs
        .iter()
        .map(|&run_dir| run_to_verify(run_dir, sets, (top, rank), &mut scenarios))
        .collect::<Result<_, _>>()?;
    let (jobs, human_job) = batch(&runs, &scenarios);
    let indices: Vec<Vec<f64>> = (0..jobs.len()).map(|i| vec![i as f64]).collect();
    progress.total.store(jobs.len(), Ordering::Relaxed);
    // A batch smaller than the workers shares them out: each 3D simulation on several threads.
    let all_3d = scenarios.list.iter().all(|(s, _)| s.config.dim == 3);
    let threads = if all_3d {
        executor.threads_per_simulation(jobs.len())
    } else {
        1
    };
    let problem = SimulationList::new(scenarios.list, jobs).with_threads(threads);
    let results = executor.evaluate(&problem, &indices, &progress.cancel, &progress.done);
    if progress.cancel.load(Ordering::SeqCst) {
        return Err(RunError::Other(
            "the verification was cancelled; nothing was written".into(),
        ));
    }
    let mut next = 0;
    let mut all = Vec::with_capacity(runs.len());
    for run in &runs {
        let dir = out
            .map(Path::to_path_buf)
            .unwrap_or_else(|| run.run_dir.join("verify"));
        let dim = problem.scenarios()[run.scenario].0.config.dim;
        let human = human_job.get(&run.scenario).map(|&h| &results[h]);
        let rows = write_run(run, &results[next..], human, &dir, (dim, threads), sets)?;
        next += run.chosen.len();
        all.push(rows);
    }
    Ok(all)
}

/// Takes the lock of every run directory, after checking that each is one.
fn lock_runs(
    run_dirs: &[&Path],
    take_over_lock: bool,
) -> Result<Vec<crate::lock::RunLock>, RunError> {
    let mut locks = Vec::with_capacity(run_dirs.len());
    for &run_dir in run_dirs {
        if !run_dir.is_dir() {
            return Err(RunError::File(magevo_format::FileError::NotRunDir {
                dir: run_dir.to_path_buf(),
                missing: "the directory itself".into(),
            }));
        }
        locks.push(crate::lock::acquire(run_dir, "verify", take_over_lock)?);
        crate::safefs::prepare_run_dir(run_dir)?;
        crate::rundir::require_run_files(run_dir)?;
    }
    Ok(locks)
}

/// The `top` best distinct designs of a run (by `rank`, failures left out), each with the
/// index of its verification scenario in `scenarios`.
fn run_to_verify<'a>(
    run_dir: &'a Path,
    sets: &[String],
    (top, rank): (usize, Rank),
    scenarios: &mut Scenarios,
) -> Result<RunToVerify<'a>, RunError> {
    let exp = resolved_experiment(run_dir)?;
    let (Some(base), Some(space)) = (&exp.scenario, exp.design_space()) else {
        return Err(RunError::Other(format!(
            "{} is a test-function run; there is nothing to verify",
            run_dir.display()
        )));
    };
    let timeout = Duration::from_secs_f64(exp.config.eval_timeout_s);
    let source = format!("{} (verify)", run_dir.display());
    let scenario = scenarios.index(base.with_overrides(sets, &source)?, timeout);
    let paths = RunPaths::new(run_dir);
    let chosen = best_distinct(read_evaluations(&paths.evaluations)?.records, (top, rank));
    if rank == Rank::Confirmed && chosen.is_empty() {
        return Err(RunError::Other(format!(
            "{}: no confirmed design to rank (--rank confirmed takes a multi-fidelity run's \
             confirmations, and this run has none that succeeded); --rank search ranks its \
             search",
            run_dir.display()
        )));
    }
    let mut designs = Vec::with_capacity(chosen.len());
    for r in &chosen {
        let design = space.decode(&r.design).map_err(RunError::Other)?;
        // A design's searched keys lie under the verification's overrides, which win.
        let index = if design.settings.is_empty() {
            scenario
        } else {
            let layers: Vec<String> = design
                .overrides()
                .into_iter()
                .chain(sets.iter().cloned())
                .collect();
            scenarios.index(base.with_overrides(&layers, &source)?, timeout)
        };
        designs.push((index, design));
    }
    Ok(RunToVerify {
        run_dir,
        scenario,
        chosen,
        rank,
        designs,
        human_search_mm: magevo_format::read_run_info(&paths.run_json)
            .ok()
            .and_then(|i| i.human_mm)
            .unwrap_or(f64::NAN),
    })
}

/// The search records of the `top` best distinct designs, best first, failures left out. By
/// `Rank::Search` a record ranks by its own fitness, and a multi-fidelity run's confirmations are
/// left out, so that verify ranks one fidelity. By `Rank::Confirmed` each confirmation that
/// succeeded ranks the search evaluation it confirmed (the same `generation` and `index`) by its
/// high-fidelity fitness, so a row's search fitness stays the search's. Of equal fitnesses the
/// earlier record comes first.
fn best_distinct(
    records: Vec<magevo_format::EvaluationRecord>,
    (top, rank): (usize, Rank),
) -> Vec<magevo_format::EvaluationRecord> {
    let succeeded =
        |r: &magevo_format::EvaluationRecord| r.fitness_mm.is_finite() && r.error.is_none();
    let (high, low): (Vec<_>, Vec<_>) = records
        .into_iter()
        .partition(magevo_format::EvaluationRecord::is_high_fidelity);
    // (the fitness it ranks by, the search record)
    let mut ranked: Vec<(f64, magevo_format::EvaluationRecord)> = match rank {
        Rank::Search => low
            .into_iter()
            .filter(succeeded)
            .map(|r| (r.fitness_mm, r))
            .collect(),
        Rank::Confirmed => high
            .iter()
            .filter(|h| succeeded(h))
            .filter_map(|h| {
                low.iter()
                    .find(|l| l.generation == h.generation && l.index == h.index)
                    .map(|l| (h.fitness_mm, l.clone()))
            })
            .collect(),
    };
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut chosen: Vec<magevo_format::EvaluationRecord> = Vec::new();
    for (_, r) in ranked {
        if chosen.len() >= top {
            break;
        }
        if !chosen.iter().any(|c| c.design == r.design) {
            chosen.push(r);
        }
    }
    chosen
}

/// One batch: each run's designs, then the human design once per verification scenario (runs
/// whose verification scenarios are the same share it) that has the human's segments. Returns
/// the jobs and, per scenario, the index of its human job.
#[allow(clippy::type_complexity)]
fn batch(
    runs: &[RunToVerify],
    scenarios: &Scenarios,
) -> (Vec<(usize, Vec<[f64; 2]>)>, BTreeMap<usize, usize>) {
    let mut jobs: Vec<(usize, Vec<[f64; 2]>)> = runs
        .iter()
        .flat_map(|r| r.designs.iter().map(|(i, d)| (*i, d.magnetization.clone())))
        .collect();
    let mut human_job: BTreeMap<usize, usize> = BTreeMap::new();
    for run in runs {
        let segments = scenarios.list[run.scenario].0.config.robot.segments;
        if segments == human_design().len() && !human_job.contains_key(&run.scenario) {
            jobs.push((run.scenario, human_design()));
            human_job.insert(run.scenario, jobs.len() - 1);
        }
    }
    (jobs, human_job)
}

/// Writes one run's verification into `dir`: the trajectories, verify.csv and verify.json.
/// `results` starts at the run's first design; `human` is the human design's evaluation.
fn write_run(
    run: &RunToVerify,
    results: &[Evaluation],
    human: Option<&Evaluation>,
    dir: &Path,
    (dim, threads): (usize, usize),
    sets: &[String],
) -> Result<Vec<VerifiedDesign>, RunError> {
    std::fs::create_dir_all(dir).map_err(RunError::io(dir))?;
    let mut rows = Vec::new();
    for (k, c) in run.chosen.iter().enumerate() {
        let e = &results[k];
        if let Some(t) = &e.trajectory {
            let p = dir.join(format!("rank{}_trajectory.csv", k + 1));
            write_trajectory(&p, &to_trajectory(dim, t))?;
        }
        rows.push(verified(
            k + 1,
            c.generation,
            c.index,
            c.fitness_mm,
            e,
            &run.designs[k].1,
        ));
    }
    if let Some(e) = human {
        if let Some(t) = &e.trajectory {
            write_trajectory(&dir.join("human_trajectory.csv"), &to_trajectory(dim, t))?;
        }
        let human = Design {
            magnetization: human_design(),
            settings: Vec::new(),
        };
        rows.push(verified(0, 0, 0, run.human_search_mm, e, &human));
    }
    write_verification(dir, run, sets, (dim, threads), &rows)?;
    Ok(rows)
}

/// The scenario overrides of a verification: `dim`, then the duration if given, then `sets`
/// (which win).
pub fn verification_overrides(dim: usize, duration_s: Option<f64>, sets: &[String]) -> Vec<String> {
    let mut all = vec![format!("dim={dim}")];
    if let Some(d) = duration_s {
        all.push(format!("duration_s={d:?}"));
    }
    all.extend(sets.iter().cloned());
    all
}

/// The comparison table `magevo verify` prints for one run.
pub fn format_table(run_dir: &Path, rows: &[VerifiedDesign]) -> String {
    let mut t = format!(
        "{}\nrank  search_mm  verify_mm  reason\n",
        run_dir.display()
    );
    for r in rows {
        t.push_str(&format!(
            "{:>4}  {:>9.4}  {:>9.4}  {}\n",
            r.rank, r.search_fitness_mm, r.verify_fitness_mm, r.verify_reason
        ));
    }
    t
}

fn verified(
    rank: usize,
    generation: u64,
    index: usize,
    search_fitness_mm: f64,
    e: &Evaluation,
    design: &Design,
) -> VerifiedDesign {
    VerifiedDesign {
        rank,
        generation,
        index,
        search_fitness_mm,
        verify_fitness_mm: e.fitness,
        verify_distance_mm: e.distance_mm,
        verify_reason: e.reason.clone(),
        verify_sampling_fitness_mm: e.sampling_fitness_mm.clone(),
        verify_perturbation_fitness_mm: e.perturbation_fitness_mm.clone(),
        wall_s: e.wall_s,
        magnetization: design.magnetization.clone(),
        settings: design.settings.iter().cloned().collect(),
    }
}

/// Writes `verify.csv` and `verify.json` into `dir`, each atomically.
fn write_verification(
    dir: &Path,
    run: &RunToVerify,
    sets: &[String],
    (dim, threads): (usize, usize),
    rows: &[VerifiedDesign],
) -> Result<(), RunError> {
    // One column per searched scenario key, after the fixed ones, so a co-designed best's
    // settings sit beside its fitness; the human design leaves them empty.
    let keys: std::collections::BTreeSet<&str> = rows
        .iter()
        .flat_map(|r| r.settings.keys().map(String::as_str))
        .collect();
    // Then one column per particle sampling when the scenario scores over several, so the
    // spread behind each combined score can be read without verify.json.
    let samplings = rows
        .iter()
        .map(|r| r.verify_sampling_fitness_mm.len())
        .max()
        .unwrap_or(0);
    // And one per perturbation when it scores robustly: the spread behind the aggregate.
    let perturbations = rows
        .iter()
        .map(|r| r.verify_perturbation_fitness_mm.len())
        .max()
        .unwrap_or(0);
    let mut csv = String::from(
        "rank,generation,index,search_fitness_mm,verify_fitness_mm,verify_distance_mm,verify_reason,wall_s",
    );
    for k in &keys {
        csv.push(',');
        csv.push_str(k);
    }
    for i in 0..samplings {
        csv.push_str(&format!(",verify_sampling{i}_fitness_mm"));
    }
    for i in 0..perturbations {
        csv.push_str(&format!(",verify_perturbation{i}_fitness_mm"));
    }
    csv.push('\n');
    for r in rows {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{}",
            r.rank,
            r.generation,
            r.index,
            r.search_fitness_mm,
            r.verify_fitness_mm,
            r.verify_distance_mm,
            r.verify_reason,
            r.wall_s
        ));
        for k in &keys {
            csv.push(',');
            if let Some(v) = r.settings.get(*k) {
                csv.push_str(&v.to_string());
            }
        }
        for i in 0..samplings {
            csv.push(',');
            if let Some(v) = r.verify_sampling_fitness_mm.get(i) {
                csv.push_str(&v.to_string());
            }
        }
        for i in 0..perturbations {
            csv.push(',');
            if let Some(v) = r.verify_perturbation_fitness_mm.get(i) {
                csv.push_str(&v.to_string());
            }
        }
        csv.push('\n');
    }
    let p = dir.join("verify.csv");
    atomic_write(&p, csv.as_bytes()).map_err(RunError::io(&p))?;
    let summary = serde_json::json!({
        "run_dir": run.run_dir.display().to_string(),
        "rank": run.rank.name(),
        "overrides": sets,
        "dim": dim,
        "threads_per_simulation": threads,
        "designs": rows,
    });
    let p = dir.join("verify.json");
    atomic_write(
        &p,
        (serde_json::to_string_pretty(&summary).expect("serializes") + "\n").as_bytes(),
    )
    .map_err(RunError::io(&p))?;
    Ok(())
}

/// The distinct scenarios of a verification, each with its evaluation timeout: designs and runs
/// that share a scenario refer to one entry.
#[derive(Default)]
struct Scenarios {
    list: Vec<(Scenario, Duration)>,
}

impl Scenarios {
    /// The index of `scenario`, added if it is new.
    fn index(&mut self, scenario: Scenario, timeout: Duration) -> usize {
        match self
            .list
            .iter()
            .position(|(s, _)| s.config == scenario.config)
        {
            Some(i) => i,
            None => {
                self.list.push((scenario, timeout));
                self.list.len() - 1
            }
        }
    }
}
