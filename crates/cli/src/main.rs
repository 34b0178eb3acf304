//! `magevo`: the command line. Arguments are validated into a configuration in one place per
//! subcommand, then handed to one library function; everything else lives in the crates.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use magevo_run::optimize::{RunObserver, StopReason};
use magevo_run::request::{
    DesignInput, OptimizeRequest, SimulateRequest, StudyRequest, VerifyRequest,
};
use magevo_run::{ExperimentOverrides, LocalExecutor};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

#[derive(Parser)]
#[command(
    name = "magevo",
    version,
    about = "Design small-scale magnetic soft robots by evolution (MPM + CMA-ES)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate one robot (the built-in walker with the human design by default, in 3D).
    Simulate(SimulateArgs),
    /// Optimize a design (CMA-ES on the walker in 2D, thesis settings, by default).
    Optimize(OptimizeArgs),
    /// Draw the figures and report.html from run directories.
    Report {
        /// Run directories.
        #[arg(required = true)]
        run_dirs: Vec<PathBuf>,
        /// Output directory (default: report/ next to the first run).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Re-simulate the best designs of runs at another fidelity (e.g. --dim 3).
    Verify(VerifyArgs),
    /// Run a study file's runs and checks, resumably (several processes may share it).
    Study(StudyArgs),
    /// Measure engine throughput; prints JSON.
    Bench {
        /// Multiply the number of steps (0.1 for a quick look).
        #[arg(long, default_value_t = 1.0)]
        scale: f64,
    },
}

#[derive(clap::Args)]
struct StudyArgs {
    /// The study file (results/study.toml is the committed study).
    file: PathBuf,
    /// Stop (resumably) after this many seconds of wall time; checks start only while the time
    /// left holds them.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    max_wall: Option<f64>,
    /// Only the runs whose STUDY/seedN name contains this text.
    #[arg(long)]
    filter: Option<String>,
    /// Print each run's and check's state and the time left; run nothing.
    #[arg(long)]
    status: bool,
    /// Print the run directories in study order, one per line; run nothing.
    #[arg(long, conflicts_with = "status")]
    list: bool,
    /// Parallel evaluations of each run and simulations of each check (0 = one per core).
    #[arg(long)]
    workers: Option<usize>,
    /// Take over a stale lock that names another host (its job is gone; see docs/run-directory.md).
    #[arg(long)]
    take_over_lock: bool,
}

#[derive(clap::Args)]
struct VerifyArgs {
    /// The run directories (the seeds of a study are checked in one parallel batch, the
    /// human design once).
    #[arg(required = true, num_args = 1..)]
    run_dirs: Vec<PathBuf>,
    /// Dimension of the check (default 3).
    #[arg(long, default_value_t = 3)]
    dim: usize,
    /// Number of best distinct designs to check.
    #[arg(long, default_value_t = 3)]
    top: usize,
    /// Which designs are ranked: `search` (the search's evaluations) or `confirmed` (a
    /// multi-fidelity run's confirmed designs, by their high-fidelity fitness).
    #[arg(long, default_value = "search")]
    rank: magevo_run::verify::Rank,
    /// Simulated time, s (default: the run's).
    #[arg(long)]
    duration: Option<f64>,
    /// Further scenario overrides.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Parallel simulations (0 = one per core).
    #[arg(long, default_value_t = 0)]
    workers: usize,
    /// Output directory (default: RUN_DIR/verify; one run directory only).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Take over a run directory's stale lock (its holder was killed; see docs/run-directory.md).
    #[arg(long)]
    take_over_lock: bool,
    /// No progress bar.
    #[arg(short, long)]
    quiet: bool,
}

#[derive(clap::Args)]
struct SimulateArgs {
    /// A scenario file (default: the built-in walker).
    scenario: Option<PathBuf>,
    /// thesis (default), thesis-code or accurate (docs/keys.md).
    #[arg(long)]
    preset: Option<String>,
    /// A run directory of `optimize`: simulate in its scenario, its best design unless --design
    /// says otherwise.
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["scenario", "preset"])]
    run: Option<PathBuf>,
    /// human, a design file (best.toml), or comma-separated values y1,z1,y2,z2,...
    #[arg(long, allow_hyphen_values = true)]
    design: Option<String>,
    /// With --run: the design of the run's evaluation of this generation and index
    /// (evaluations.jsonl), decoded by the run's encoding, with its searched keys.
    // That it needs --run and excludes --design is checked by the request, for every front end.
    #[arg(long, value_name = "GEN:INDEX", value_parser = parse_evaluation)]
    evaluation: Option<(u64, usize)>,
    /// 2 or 3.
    #[arg(long)]
    dim: Option<usize>,
    /// Simulated time, s.
    #[arg(long)]
    duration: Option<f64>,
    /// Override any scenario key by its dotted path.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// Output directory.
    #[arg(long, default_value = "out/simulate")]
    out: PathBuf,
    /// Write animation.gif (and .mp4 with ffmpeg), a frame every this many ms of simulated time.
    #[arg(long, value_name = "MS", num_args = 0..=1, default_missing_value = "1")]
    animate: Option<f64>,
    /// Write VTK particle files (and particles.pvd) every this many ms of simulated time.
    #[arg(long, value_name = "MS", num_args = 0..=1, default_missing_value = "5")]
    vtk: Option<f64>,
    /// Write field.csv and the field plot.
    #[arg(long)]
    field_plot: bool,
    /// Threads of the simulation (default: one per core up to 4 in 3D, 1 in 2D; results are
    /// identical for every value).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=256))]
    threads: Option<u64>,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(clap::Args)]
struct OptimizeArgs {
    /// An experiment file (default: the built-in thesis study, one seed).
    experiment: Option<PathBuf>,
    /// cmaes or ga.
    #[arg(long)]
    algorithm: Option<String>,
    /// Master seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Generations.
    #[arg(long)]
    generations: Option<u64>,
    /// Candidates per generation.
    #[arg(long)]
    popsize: Option<usize>,
    /// thesis (default), thesis-code or accurate (docs/keys.md).
    #[arg(long)]
    preset: Option<String>,
    /// A test function instead of a robot: NAME:N, e.g. sphere:10.
    #[arg(long)]
    objective: Option<String>,
    /// Stop when the best fitness reaches this value (mm, or f for test functions).
    #[arg(long, allow_negative_numbers = true)]
    target: Option<f64>,
    /// Parallel evaluations (0 = one per core).
    #[arg(long)]
    workers: Option<usize>,
    /// Override any experiment key by its dotted path (scenario keys: scenario.KEY).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
    /// The run directory.
    #[arg(long, default_value = "out/optimize")]
    out: PathBuf,
    /// Continue the run in --out from its checkpoint.
    #[arg(long)]
    resume: bool,
    /// Take over the stale lock of --out (its holder was killed; see docs/run-directory.md).
    #[arg(long)]
    take_over_lock: bool,
    /// Stop (resumably) after this many seconds of wall time.
    #[arg(long, value_name = "S")]
    max_wall: Option<f64>,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(a) => simulate(a),
        Command::Optimize(a) => optimize(a),
        Command::Report { run_dirs, out } => report(run_dirs, out),
        Command::Verify(a) => verify(a),
        Command::Study(a) => study(a),
        Command::Bench { scale } => bench(scale),
    };
    if let Err(e) = result {
        eprintln!("error: {}", error_text(&e));
        // A job stopped by a signal exits as the shells' convention says (130, 143, 129).
        if magevo_run::signals::received().is_some() {
            std::process::exit(magevo_run::signals::exit_code());
        }
        std::process::exit(1);
    }
}

/// The error and its causes, each cause only if the message before it does not already say it
/// (the library errors name their cause in their own message).
fn error_text(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let msg = cause.to_string();
        if !text.contains(&msg) {
            if !text.is_empty() {
                text.push_str(": ");
            }
            text.push_str(&msg);
        }
    }
    text
}

/// The cancel flag that SIGINT, SIGTERM and SIGHUP set (a second one aborts): see
/// `magevo_run::signals`.
#[cfg(unix)]
fn cancel_flag() -> Arc<AtomicBool> {
    magevo_run::signals::cancel_flag()
}

#[cfg(not(unix))]
fn cancel_flag() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    // If the handler cannot be installed (already installed, no signals), Ctrl-C just kills.
    let _ = ctrlc::set_handler(move || {
        if f.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!("\ninterrupted: finishing cleanly (press Ctrl-C again to abort)");
    });
    flag
}

fn bar(len: u64, quiet: bool, template: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template(template)
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb
}

/// `--evaluation GEN:INDEX`, as evaluations.jsonl numbers them (from 0).
fn parse_evaluation(arg: &str) -> std::result::Result<(u64, usize), String> {
    let bad = || format!("{arg:?}: expected GEN:INDEX, two whole numbers from 0 (e.g. 11:3)");
    let (g, i) = arg.split_once(':').ok_or_else(bad)?;
    Ok((
        g.trim().parse().map_err(|_| bad())?,
        i.trim().parse().map_err(|_| bad())?,
    ))
}

impl SimulateArgs {
    fn request(&self) -> SimulateRequest {
        SimulateRequest {
            scenario_file: self.scenario.clone(),
            scenario: None,
            run: self.run.clone(),
            preset: self.preset.clone(),
            design: self.design.clone().map(DesignInput::Arg),
            evaluation: self.evaluation,
            dim: self.dim,
            duration_s: self.duration,
            sets: self.sets.clone(),
            animate_ms: self.animate,
            vtk_ms: self.vtk,
        }
    }
}

fn simulate(a: SimulateArgs) -> Result<()> {
    let plan = a.request().resolve()?;
    if !a.quiet && !plan.design_sets.is_empty() {
        eprintln!("the design file sets {}", plan.design_sets.join(", "));
    }
    let scenario = &plan.scenario;
    let opts = plan.options(&a.out, a.field_plot, a.threads.map(|t| t as usize));
    let pb = bar(
        scenario.total_steps(),
        a.quiet,
        "{spinner} {msg} [{bar:40}] {percent}% {elapsed_precise} ETA {eta}",
    );
    pb.set_message(format!("{}D {}", scenario.config.dim, scenario.config.name));
    let quiet = a.quiet;
    let mut on_start = |cfl: &magevo_run::CflReport, particles: usize, steps: u64| {
        if !quiet {
            eprintln!(
                "{particles} particles, {steps} steps of {:.3e} s; CFL dt·c/dx = {:.3} (limit {}), {:.2} cells across the thinnest extent",
                cfl.dt, cfl.cfl_number, cfl.max_cfl, cfl.cells_across_thinnest
            );
        }
    };
    let cancel = cancel_flag();
    let report = magevo_run::simulate::simulate(
        scenario,
        &plan.magnetization,
        &opts,
        &cancel,
        &mut |step, _| pb.set_position(step),
        &mut on_start,
    )?;
    pb.finish_and_clear();
    let o = &report.outcome;
    println!(
        "fitness {:.4} mm (distance {:.4} mm, {}), {} particles, {} steps, {:.1} s wall, {:.2} M particle-steps/s",
        o.fitness_mm,
        o.distance_mm,
        o.termination.name(),
        o.particles,
        o.steps,
        o.wall_s,
        o.particle_steps_per_s / 1e6
    );
    println!("height rule: {}", o.height_rule);
    if let Some(s) = &report.samplings {
        let each: Vec<String> = s
            .fitness_mm
            .iter()
            .zip(&s.reasons)
            .map(|(f, r)| format!("{f:.4} ({r})"))
            .collect();
        println!(
            "over {} particle samplings: fitness {:.4} mm (each: {})",
            each.len(),
            s.fitness_over_samplings_mm,
            each.join(", ")
        );
    }
    if let Some(r) = &report.robust {
        let each: Vec<String> = r
            .perturbation_fitness_mm
            .iter()
            .map(|f| format!("{f:.4}"))
            .collect();
        println!(
            "robust: fitness {:.4} mm over {} perturbations (worst ends {}; each: {})",
            r.fitness,
            each.len(),
            r.reason,
            each.join(", ")
        );
    }
    for n in &report.notes {
        eprintln!("note: {n}");
    }
    println!("wrote {}", a.out.display());
    Ok(())
}

struct Progress {
    pb: ProgressBar,
    best: f64,
    generations: u64,
}

impl RunObserver for Progress {
    fn on_start(&mut self, info: &magevo_format::RunInfo, done: u64, workers: usize) {
        self.pb.set_length(self.generations);
        self.pb.set_position(done);
        if let Some(h) = info.human_mm {
            self.pb.println(format!("human design: {h:.4}"));
        }
        self.pb.println(format!(
            "{} seed {} on {workers} workers",
            info.label, info.seed
        ));
    }
    fn on_generation_start(&mut self, generation: u64, candidates: usize, confirmations: usize) {
        let high = if confirmations > 0 {
            format!(" and confirming {confirmations} at the high fidelity")
        } else {
            String::new()
        };
        self.pb.set_message(format!(
            "gen {generation}: evaluating {candidates}{high}, best so far {:.4}",
            self.best
        ));
    }
    fn on_mo_generation(
        &mut self,
        generation: u64,
        evaluations: u64,
        front: usize,
        hv: Option<f64>,
    ) {
        self.pb.set_position(generation + 1);
        let hv = hv.map_or_else(String::new, |h| format!(", hypervolume {h:.6}"));
        self.pb.println(format!(
            "gen {generation:>4}: {evaluations:>6} evaluations, front of {front}{hv}"
        ));
    }
    fn on_note(&mut self, note: &str) {
        // A hidden bar (--quiet) prints nothing, but a note must be seen.
        if self.pb.is_hidden() {
            eprintln!("note: {note}");
        } else {
            self.pb.println(format!("note: {note}"));
        }
    }
    fn on_generation(&mut self, row: &magevo_format::GenerationRow) {
        self.best = row.best_so_far_mm;
        self.pb.set_position(row.generation + 1);
        self.pb.println(format!(
            "gen {:>4}: {:>6} evaluations, best {:.4}, best so far {:.4}",
            row.generation, row.evaluations, row.best_mm, row.best_so_far_mm
        ));
    }
}

impl OptimizeArgs {
    fn request(&self) -> OptimizeRequest {
        OptimizeRequest {
            experiment_file: self.experiment.clone(),
            experiment: None,
            preset: self.preset.clone(),
            overrides: ExperimentOverrides {
                algorithm: self.algorithm.clone(),
                seed: self.seed,
                generations: self.generations,
                popsize: self.popsize,
                objective: self.objective.clone(),
                target: self.target,
                workers: self.workers,
                sets: self.sets.clone(),
            },
            out: self.out.clone(),
            resume: self.resume,
            max_wall_s: self.max_wall,
            take_over_lock: self.take_over_lock,
        }
    }
}

fn optimize(a: OptimizeArgs) -> Result<()> {
    let request = a.request();
    let exp = request.experiment()?;
    let ignored = request.ignored_on_resume();
    if !ignored.is_empty() {
        eprintln!(
            "note: --resume continues {}/config.resolved.toml; ignored: {}",
            a.out.display(),
            ignored.join(", ")
        );
    }
    let executor = request.local_executor(&exp)?;
    let opts = request.options(cancel_flag())?;
    let pb = bar(
        exp.config.generations,
        a.quiet,
        "{spinner} [{bar:30}] {pos}/{len} gen, {prefix} {elapsed_precise} ETA {eta} {msg}",
    );
    let mut progress = Progress {
        pb,
        best: f64::NAN,
        generations: exp.config.generations,
    };
    // The bar's prefix counts simulations as they finish inside a generation (a multi-fidelity
    // run's confirmations among them); a ticker refreshes it.
    let ticking = Arc::new(AtomicBool::new(true));
    let ticker = {
        let (pb, evals, ticking) = (
            progress.pb.clone(),
            opts.evaluations_done.clone(),
            ticking.clone(),
        );
        std::thread::spawn(move || {
            while ticking.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(500));
                pb.set_prefix(format!("{} simulations", evals.load(Ordering::Relaxed)));
                pb.tick();
            }
        })
    };
    let summary = magevo_run::optimize(&exp, &executor, &opts, &mut progress);
    ticking.store(false, Ordering::Relaxed);
    let _ = ticker.join();
    let summary = summary.with_context(|| format!("run {}", a.out.display()))?;
    progress.pb.finish_and_clear();
    let best = if exp.is_multi_objective() {
        format!(
            "front in {}",
            magevo_run::optimize_mo::front_path(&a.out).display()
        )
    } else {
        let search = summary
            .best
            .as_ref()
            .map(|b| format!("{:.4}", b.fitness))
            .unwrap_or_else(|| "none".into());
        // A multi-fidelity run's best.toml is its best confirmed design: name both figures.
        match (&exp.config.multi_fidelity, summary.best_confirmed) {
            (Some(_), Some(f)) => {
                format!("{f:.4} confirmed at the high fidelity ({search} in the search)")
            }
            (Some(_), None) => format!("{search} in the search, none confirmed yet"),
            (None, _) => search,
        }
    };
    println!(
        "{}: {} generations, {} evaluations ({} failed), best {best}, {:.1} s wall",
        summary.stop.name(),
        summary.generations,
        summary.evaluations,
        summary.failures,
        summary.wall_s
    );
    if let Some(n) = summary.evaluations_to_target {
        println!("target reached after {n} evaluations");
    }
    if summary.stop.resumable() {
        println!(
            "resume with: magevo optimize --out {} --resume",
            a.out.display()
        );
    }
    if matches!(summary.stop, StopReason::Cancelled) {
        std::process::exit(magevo_run::signals::exit_code());
    }
    println!("wrote {}", a.out.display());
    Ok(())
}

fn report(run_dirs: Vec<PathBuf>, out: Option<PathBuf>) -> Result<()> {
    let out = out.unwrap_or_else(|| magevo_report::default_out_dir(&run_dirs));
    let s = magevo_report::build_report(&run_dirs, &out)?;
    for n in &s.notes {
        eprintln!("note: {n}");
    }
    println!("wrote {} ({} figures)", s.html.display(), s.figures.len());
    Ok(())
}

fn verify(a: VerifyArgs) -> Result<()> {
    let request = VerifyRequest {
        run_dirs: a.run_dirs.clone(),
        dim: a.dim,
        top: a.top,
        rank: a.rank,
        duration_s: a.duration,
        sets: a.sets.clone(),
        out: a.out.clone(),
        workers: a.workers,
    };
    let sets = request.overrides();
    let executor = LocalExecutor::new(request.workers).map_err(anyhow::Error::msg)?;
    let dirs = request.dirs();
    // A 3D check takes minutes per simulation: show how many are done from a second thread.
    let progress = magevo_run::verify::VerifyProgress {
        cancel: cancel_flag(),
        take_over_lock: a.take_over_lock,
        ..Default::default()
    };
    let pb = bar(
        0,
        a.quiet,
        "{elapsed_precise} [{bar:30}] {pos}/{len} simulations",
    );
    let finished = AtomicBool::new(false);
    let all = std::thread::scope(|scope| {
        scope.spawn(|| {
            while !finished.load(Ordering::Relaxed) {
                pb.set_length(progress.total.load(Ordering::Relaxed) as u64);
                pb.set_position(progress.done.load(Ordering::Relaxed) as u64);
                std::thread::sleep(std::time::Duration::from_millis(200));
            }
        });
        let r = magevo_run::verify::verify_runs(
            &dirs,
            &sets,
            (request.top, request.rank),
            request.out.as_deref(),
            &executor,
            &progress,
        );
        finished.store(true, Ordering::Relaxed);
        r
    })?;
    pb.finish_and_clear();
    for (dir, rows) in dirs.iter().zip(&all) {
        print!("{}", magevo_run::verify::format_table(dir, rows));
    }
    Ok(())
}

fn study(a: StudyArgs) -> Result<()> {
    let request = StudyRequest {
        file: a.file,
        max_wall_s: a.max_wall,
        filter: a.filter,
        workers: a.workers,
        take_over_lock: a.take_over_lock,
    };
    if a.list {
        let study = magevo_run::study::file::Study::load(&request.file)?;
        for run in &study.runs {
            if magevo_run::study::passes(request.filter.as_deref(), run) {
                println!("{}", run.dir.display());
            }
        }
        return Ok(());
    }
    if a.status {
        let study = magevo_run::study::file::Study::load(&request.file)?;
        let lines = magevo_run::study::status::status(
            &study,
            request.filter.as_deref(),
            request.workers.unwrap_or(0),
        )?;
        for line in lines {
            println!("{line}");
        }
        return Ok(());
    }
    let outcome =
        magevo_run::study::run_study(&request, cancel_flag(), &mut |line| println!("{line}"))?;
    if outcome.cancelled {
        std::process::exit(magevo_run::signals::exit_code());
    }
    if outcome.failed_checks > 0 {
        bail!(
            "{} check(s) failed (their reasons are above and in {}); the rest went on",
            outcome.failed_checks,
            magevo_format::STUDY_STATE_FILE
        );
    }
    Ok(())
}

fn bench(scale: f64) -> Result<()> {
    if !(scale.is_finite() && scale > 0.0) {
        bail!("--scale must be > 0, got {scale}");
    }
    let r = magevo_run::bench::bench(scale)?;
    println!("{}", serde_json::to_string_pretty(&r)?);
    Ok(())
}
