//! `bench`: engine throughput on the walker, one thread and one simulation per core, and whole
//! evaluations timed against a frozen copy of the step in the same run.

use crate::error::RunError;
use magevo_mpm::{Real, Simulation, StepKernel, Vector};
use magevo_scenario::{human_design, EngineOptions, NoObserver, RunLimits, Scenario};
use serde::Serialize;
use std::time::Instant;

/// One measured configuration.
#[derive(Debug, Clone, Serialize)]
pub struct BenchCase {
    /// "walker-3d" or "walker-2d".
    pub name: String,
    /// Particles per simulation.
    pub particles: usize,
    /// Steps per simulation.
    pub steps: u64,
    /// Simulations run at once.
    pub threads: usize,
    /// Wall time, s.
    pub wall_s: f64,
    /// particles × steps × threads / wall.
    pub particle_steps_per_s: f64,
    /// particle_steps_per_s / threads.
    pub per_thread: f64,
}

/// One whole evaluation as `optimize` makes it by default: the walker in 2D with the `thesis`
/// preset (lattice sampling), the human design, walking for the full duration, so the time spent
/// bent and in contact with the floor counts, not only the drop the step cases time.
#[derive(Debug, Clone, Serialize)]
pub struct EvaluationBench {
    /// Particles.
    pub particles: usize,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall time, s.
    pub wall_s: f64,
    /// particles × steps / wall.
    pub particle_steps_per_s: f64,
    /// Evaluations per hour with one per core (`cpus` / `wall_s` × 3600), ignoring the slowdown of
    /// running them together (see `scaling_2d`).
    pub evaluations_per_hour_all_cores: f64,
}

/// The whole report.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// Logical CPUs.
    pub cpus: usize,
    /// CPU model (from /proc/cpuinfo where available).
    pub cpu_model: String,
    /// The cases.
    pub cases: Vec<BenchCase>,
    /// All-core throughput / one-thread throughput, 3D.
    pub scaling_3d: f64,
    /// All-core throughput / one-thread throughput, 2D.
    pub scaling_2d: f64,
    /// One whole 2D evaluation, one thread.
    pub evaluation_2d: EvaluationBench,
    /// Windows of whole evaluations, each against the frozen baseline step run in the same call.
    pub versus_baseline: Vec<VersusBaseline>,
}

/// A window of the human design's evaluation (thesis preset, from t = 0: the drop, landing, the
/// first bends), run by the current engine and by [`StepKernel::FrozenBaseline`] (the step before
/// the whole-evaluation work: one thread, whole model) in the same call. The single-simulation
/// cases step the baseline and the contenders in turns of `TURN_STEPS` (200) steps and add up each
/// one's time, so that a change of load on a shared machine falls on all of them alike.
#[derive(Debug, Clone, Serialize)]
pub struct VersusBaseline {
    /// "2d-one-core", "3d-one-core", "3d-one-core-mirror", "3d-all-cores-mirror",
    /// "2d-study-all-cores".
    pub name: String,
    /// What the current engine ran: the model and threads.
    pub configuration: String,
    /// Simulated time of the window, s.
    pub sim_time_s: f64,
    /// Steps of the window.
    pub steps: u64,
    /// Particles of the current run (half the body with the mirror).
    pub particles: usize,
    /// Simulations run at once (one per core in the study case, else 1).
    pub simulations: usize,
    /// Threads per simulation.
    pub threads: usize,
    /// Wall time of the frozen baseline, s.
    pub baseline_wall_s: f64,
    /// Wall time of the current engine, s.
    pub wall_s: f64,
    /// baseline_wall_s / wall_s.
    pub speedup: f64,
    /// The whole 0.2 s evaluation's wall time at this window's rate, s (current engine).
    pub projected_evaluation_s: f64,
    /// Evaluations per hour at that rate with `simulations` at once (current engine).
    pub evaluations_per_hour: f64,
    /// Mean y of the particles at the end of the window, mm, current run and baseline: equal to
    /// the bit without the mirror, to round-off with it (which also moves the strip by up to
    /// dx/4 along x to centre it on the plane).
    pub mean_y_mm: [f64; 2],
}

/// Steps per turn of the interleaved single-simulation cases.
const TURN_STEPS: u64 = 200;

/// The thesis walker in `dim` D with `duration_s = sim_time` and `domain.mirror_x = mirror`.
fn thesis(dim: usize, sim_time: f64, mirror: &str) -> Result<Scenario, RunError> {
    Ok(Scenario::load(
        None,
        Some("thesis"),
        &[
            format!("dim={dim}"),
            format!("duration_s={sim_time}"),
            format!("domain.mirror_x={mirror}"),
        ],
    )?)
}

/// One contender of [`race`]: (mirror_x, engine).
type Contender = (&'static str, EngineOptions);

/// Steps the human design's simulation of every contender through the window, in turns; returns
/// each one's (summed wall time, particles, mean y in mm).
fn race<const D: usize>(
    sim_time: f64,
    contenders: &[Contender],
) -> Result<Vec<(f64, usize, f64)>, RunError> {
    let axes = magevo_scenario::robot::model_axes(D);
    let mut sims = Vec::new();
    let mut scenario = None;
    for (mirror, engine) in contenders {
        let s = thesis(D, sim_time, mirror)?;
        let mut sim: Simulation<D> = s.build(&human_design())?;
        let fail = |e: magevo_mpm::SimError| RunError::Other(format!("benchmark set-up: {e}"));
        sim.set_threads(engine.threads).map_err(fail)?;
        sim.set_kernel(engine.kernel).map_err(fail)?;
        sims.push(sim);
        scenario = Some(s);
    }
    let scenario = scenario.expect("at least one contender");
    let (dt, total) = (scenario.dt(), scenario.total_steps());
    let mut walls = vec![0.0f64; sims.len()];
    let mut done = 0u64;
    while done < total {
        let end = total.min(done + TURN_STEPS);
        for (sim, wall) in sims.iter_mut().zip(&mut walls) {
            let start = Instant::now();
            for s in done..end {
                let b = scenario.config.field.at_step(s, dt);
                let v = Vector::<D>::from_fn(|d, _| (b[axes[d]] * 1e-3) as Real);
                sim.step(&v)
                    .map_err(|e| RunError::Other(format!("benchmark simulation failed: {e}")))?;
            }
            *wall += start.elapsed().as_secs_f64();
        }
        done = end;
    }
    let y = axes.iter().position(|&a| a == 1).expect("y is simulated");
    Ok(sims
        .iter()
        .zip(walls)
        .map(|(sim, wall)| {
            let mean_y = sim.particles().mean_position(|_| true).expect("particles")[y] * 1e3;
            (wall, sim.particles().len(), mean_y)
        })
        .collect())
}

/// `simulations` whole-evaluation windows at once (thesis preset, 2D, one thread each), the
/// slowest one's wall time.
fn at_once(
    sim_time: f64,
    simulations: usize,
    engine: EngineOptions,
) -> Result<(f64, f64), RunError> {
    let scenario = thesis(2, sim_time, "off")?;
    let run = || {
        scenario.simulate_on(
            &human_design(),
            RunLimits::default(),
            &mut NoObserver,
            engine,
        )
    };
    let start = Instant::now();
    let outcomes: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..simulations).map(|_| s.spawn(run)).collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("benchmark thread panicked"))
            .collect()
    });
    let wall = start.elapsed().as_secs_f64();
    let mut distance = 0.0;
    for o in outcomes {
        distance = o?.distance_mm;
    }
    Ok((wall, distance))
}

/// The whole-evaluation cases: 2D windows of `0.04·scale` s, 3D of `0.004·scale` s (both at most
/// the whole evaluation).
fn versus_baseline(scale: f64, cpus: usize) -> Result<Vec<VersusBaseline>, RunError> {
    let full = Scenario::load(None, Some("thesis"), &[])?.config.duration_s;
    let t2 = (0.04 * scale).min(full);
    let t3 = (0.004 * scale).min(full);
    let baseline = EngineOptions {
        threads: 1,
        kernel: StepKernel::FrozenBaseline,
    };
    let current = |threads| EngineOptions {
        threads,
        kernel: StepKernel::Current,
    };
    let steps = |t: f64| -> Result<u64, RunError> { Ok(thesis(2, t, "off")?.total_steps()) };
    let case = |name: &str,
                dim: usize,
                t: f64,
                mirror: bool,
                simulations: usize,
                threads: usize,
                base: (f64, f64),
                now: (f64, usize, f64)|
     -> Result<VersusBaseline, RunError> {
        let projected = now.0 * full / t;
        Ok(VersusBaseline {
            name: name.into(),
            configuration: format!(
                "{dim}D, {}, {threads} thread(s) per simulation",
                if mirror {
                    "half the strip against the mirror plane (domain.mirror_x = \"on\", as the default \"auto\" does for this walker)"
                } else {
                    "whole strip"
                }
            ),
            sim_time_s: t,
            steps: steps(t)?,
            particles: now.1,
            simulations,
            threads,
            baseline_wall_s: base.0,
            wall_s: now.0,
            speedup: base.0 / now.0,
            projected_evaluation_s: projected,
            evaluations_per_hour: simulations as f64 * 3600.0 / projected,
            mean_y_mm: [now.2, base.1],
        })
    };
    let mut out = Vec::new();
    let r2 = race::<2>(t2, &[("off", baseline), ("off", current(1))])?;
    out.push(case(
        "2d-one-core",
        2,
        t2,
        false,
        1,
        1,
        (r2[0].0, r2[0].2),
        r2[1],
    )?);
    let r3 = race::<3>(
        t3,
        &[
            ("off", baseline),
            ("off", current(1)),
            ("on", current(1)),
            ("on", current(cpus)),
        ],
    )?;
    let base3 = (r3[0].0, r3[0].2);
    out.push(case("3d-one-core", 3, t3, false, 1, 1, base3, r3[1])?);
    out.push(case("3d-one-core-mirror", 3, t3, true, 1, 1, base3, r3[2])?);
    out.push(case(
        "3d-all-cores-mirror",
        3,
        t3,
        true,
        1,
        cpus,
        base3,
        r3[3],
    )?);
    // A study: one evaluation per core. Alternated three times, the fastest of each kept (the
    // least disturbed by other work).
    let (mut base, mut now) = ((f64::MAX, 0.0), (f64::MAX, 0.0));
    for _ in 0..3 {
        let b = at_once(t2, cpus, baseline)?;
        let c = at_once(t2, cpus, current(1))?;
        if b.0 < base.0 {
            base = b;
        }
        if c.0 < now.0 {
            now = c;
        }
    }
    let particles = r2[1].1;
    let mut study = case(
        "2d-study-all-cores",
        2,
        t2,
        false,
        cpus,
        1,
        (base.0, r2[0].2),
        (now.0, particles, r2[1].2),
    )?;
    study
        .configuration
        .push_str(", one simulation per core, fastest of three alternations");
    out.push(study);
    Ok(out)
}

fn evaluation_2d(scale: f64, cpus: usize) -> Result<EvaluationBench, RunError> {
    let scenario = Scenario::load(None, Some("thesis"), &["dim=2".to_string()])?;
    let duration = scenario.config.duration_s * scale.min(1.0);
    let scenario = Scenario::load(
        None,
        Some("thesis"),
        &["dim=2".to_string(), format!("duration_s={duration}")],
    )?;
    let o = scenario.simulate(
        &human_design(),
        magevo_scenario::RunLimits::default(),
        &mut magevo_scenario::NoObserver,
    )?;
    Ok(EvaluationBench {
        particles: o.particles,
        steps: o.steps,
        sim_time_s: o.sim_time_s,
        wall_s: o.wall_s,
        particle_steps_per_s: o.particle_steps_per_s,
        evaluations_per_hour_all_cores: cpus as f64 / o.wall_s * 3600.0,
    })
}

fn walker(dim: usize) -> Result<Scenario, RunError> {
    // The docs/model.md §1 walker: random particles at 1e13 per m³ (10 260 in 3D), the original's field.
    Ok(Scenario::load(
        None,
        Some("thesis-code"),
        &[format!("dim={dim}")],
    )?)
}

fn run_steps<const D: usize>(scenario: &Scenario, steps: u64) -> Result<(usize, f64), RunError> {
    let mut sim: Simulation<D> = scenario.build(&human_design())?;
    let axes = magevo_scenario::robot::model_axes(D);
    let dt = scenario.dt();
    let n = sim.particles().len();
    let start = Instant::now();
    for s in 0..steps {
        let b = scenario.config.field.at_step(s, dt);
        let v = Vector::<D>::from_fn(|d, _| (b[axes[d]] * 1e-3) as Real);
        sim.step(&v)
            .map_err(|e| RunError::Other(format!("benchmark simulation failed: {e}")))?;
    }
    Ok((n, start.elapsed().as_secs_f64()))
}

fn case(name: &str, dim: usize, steps: u64, threads: usize) -> Result<BenchCase, RunError> {
    let scenario = walker(dim)?;
    let start = Instant::now();
    let results: Vec<Result<(usize, f64), RunError>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                let sc = &scenario;
                s.spawn(move || {
                    if dim == 2 {
                        run_steps::<2>(sc, steps)
                    } else {
                        run_steps::<3>(sc, steps)
                    }
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("benchmark thread panicked"))
            .collect()
    });
    let wall = start.elapsed().as_secs_f64();
    let mut particles = 0;
    for r in results {
        particles = r?.0;
    }
    let total = (particles as f64) * steps as f64 * threads as f64 / wall;
    Ok(BenchCase {
        name: name.into(),
        particles,
        steps,
        threads,
        wall_s: wall,
        particle_steps_per_s: total,
        per_thread: total / threads as f64,
    })
}

/// Runs the benchmark. `scale` multiplies the step counts (1.0: 3000 steps in 3D, 30 000 in 2D,
/// and the whole 0.2 s of the 2D evaluation; above 1 the evaluation stays whole) and the windows
/// of [`VersusBaseline`] (1.0: 0.04 s in 2D, 0.004 s in 3D; 5 and 50 make them whole).
pub fn bench(scale: f64) -> Result<BenchReport, RunError> {
    let cpus = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let s3 = ((3000.0 * scale) as u64).max(10);
    let s2 = ((30000.0 * scale) as u64).max(10);
    let one3 = case("walker-3d", 3, s3, 1)?;
    let all3 = case("walker-3d", 3, s3, cpus)?;
    let one2 = case("walker-2d", 2, s2, 1)?;
    let all2 = case("walker-2d", 2, s2, cpus)?;
    let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    Ok(BenchReport {
        cpus,
        cpu_model,
        scaling_3d: all3.particle_steps_per_s / one3.particle_steps_per_s,
        scaling_2d: all2.particle_steps_per_s / one2.particle_steps_per_s,
        cases: vec![one3, all3, one2, all2],
        evaluation_2d: evaluation_2d(scale, cpus)?,
        versus_baseline: versus_baseline(scale, cpus)?,
    })
}
