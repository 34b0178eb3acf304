//! The `simulate` job: one robot, and the files people look at.

use crate::error::RunError;
use crate::problem::{combine_samplings, simulate_robust, simulate_sampling, Evaluation};
use crate::rundir::{field_series, to_trajectory};
use magevo_format::{atomic_write, write_field, write_trajectory};
use magevo_mpm::CflReport;
use magevo_report::anim::{AnimFrame, AnimOptions, AnimWriter};
use magevo_report::vtk::{PointArray, VtkSeries};
use magevo_scenario::{Frame, Observer, Outcome, RunLimits, Scenario};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// What to write besides summary.json and trajectory.csv.
#[derive(Debug, Clone, Default)]
pub struct SimulateOptions {
    /// The output directory.
    pub out: PathBuf,
    /// Write animation.gif (and animation.mp4 when ffmpeg is on PATH) with a frame every this many
    /// steps.
    pub animation_every: Option<u64>,
    /// Write VTK particle files every this many steps, with particles.pvd.
    pub vtk_every: Option<u64>,
    /// Write field.csv and the field plot (field.png/.svg).
    pub field_plot: bool,
    /// A label of the design, written into summary.json.
    pub design_label: String,
    /// Threads of the one simulation (1: the calling thread). Results are bit-identical for every
    /// value; more than 1 pays in 3D, where a step is long enough to share (docs/performance.md).
    pub threads: usize,
}

/// What a simulate job produced.
#[derive(Debug, Clone)]
pub struct SimulateReport {
    /// The run's outcome.
    pub outcome: Outcome,
    /// The design's scores over the scenario's other particle samplings, when it has several.
    pub samplings: Option<SamplingScores>,
    /// The design's robust score over the scenario's perturbations (`fitness.robust`), when it
    /// has them: what `optimize` and `verify` record for it.
    pub robust: Option<Evaluation>,
    /// Every file written.
    pub files: Vec<PathBuf>,
    /// Things the user should know (an output that could not be made, say).
    pub notes: Vec<String>,
}

/// A design scored over its scenario's `fitness.samplings` particle samplings, as a search scores
/// it: the simulation with outputs is sampling 0, the others are simulated after it.
#[derive(Debug, Clone, PartialEq)]
pub struct SamplingScores {
    /// Each sampling's fitness in mm, sampling 0 first.
    pub fitness_mm: Vec<f64>,
    /// Each sampling's termination reason.
    pub reasons: Vec<String>,
    /// The fitness over all of them (their mean): what `optimize` records for this design.
    pub fitness_over_samplings_mm: f64,
}

/// Scores the design of `outcome` (sampling 0 of `scenario`) over the scenario's other particle
/// samplings, each on `threads` threads; None when it has one.
pub fn score_samplings(
    scenario: &Scenario,
    magnetization: &[[f64; 2]],
    outcome: &Outcome,
    cancel: &AtomicBool,
    threads: usize,
) -> Option<SamplingScores> {
    let samplings = scenario.config.fitness.samplings;
    if samplings <= 1 {
        return None;
    }
    let mut evals = vec![Evaluation::from_outcome(outcome.clone(), outcome.wall_s)];
    evals
        .extend((1..samplings).map(|k| {
            simulate_sampling(scenario, k, magnetization, Duration::MAX, cancel, threads)
        }));
    let reasons = evals.iter().map(|e| e.reason.clone()).collect();
    let combined = combine_samplings(evals, 0.0);
    Some(SamplingScores {
        fitness_mm: combined.sampling_fitness_mm,
        reasons,
        fitness_over_samplings_mm: combined.fitness,
    })
}

struct Outputs<'a> {
    anim_every: Option<u64>,
    vtk_every: Option<u64>,
    anim: Option<AnimWriter>,
    vtk: Option<VtkSeries>,
    notes: Vec<String>,
    progress: &'a mut dyn FnMut(u64, u64),
    on_start: &'a mut dyn FnMut(&CflReport, usize, u64),
}

impl Observer for Outputs<'_> {
    fn wants_frame(&mut self, step: u64) -> bool {
        let due = |every: Option<u64>| every.is_some_and(|e| step.is_multiple_of(e));
        (self.anim.is_some() && due(self.anim_every)) || (self.vtk.is_some() && due(self.vtk_every))
    }
    fn on_start(&mut self, cfl: &CflReport, particles: usize, steps: u64) {
        (self.on_start)(cfl, particles, steps);
    }
    fn on_progress(&mut self, step: u64, total: u64) {
        (self.progress)(step, total);
    }
    fn on_frame(&mut self, f: &Frame) {
        if let (Some(e), Some(w)) = (self.anim_every, self.anim.as_mut()) {
            if f.step.is_multiple_of(e) {
                let frame = AnimFrame {
                    t_s: f.t_s,
                    particles_mm: f.positions_mm.iter().map(|p| [p[1], p[2]]).collect(),
                    particle_segment: f.segment.iter().map(|&s| s as u16).collect(),
                    segment_magnetization: f.segment_magnetization.clone(),
                    segment_centre_mm: f.segments_mm.iter().map(|p| [p[1], p[2]]).collect(),
                    field_mt: [f.field_mt[1], f.field_mt[2]],
                };
                if let Err(err) = w.push(&frame) {
                    self.notes.push(format!("animation stopped: {err}"));
                    self.anim = None;
                }
            }
        }
        if let (Some(e), Some(v)) = (self.vtk_every, self.vtk.as_mut()) {
            if f.step.is_multiple_of(e) {
                let segment: Vec<i32> = f.segment.iter().map(|&s| s as i32).collect();
                let arrays = [
                    PointArray::Vector {
                        name: "velocity_mm_s",
                        values: &f.velocity_mm_s,
                    },
                    PointArray::Scalar {
                        name: "J",
                        values: &f.j,
                    },
                    PointArray::Vector {
                        name: "magnetization_dir",
                        values: &f.magnetization_dir,
                    },
                    PointArray::Int {
                        name: "segment",
                        values: &segment,
                    },
                ];
                if let Err(err) = v.write_frame(f.t_s, &f.positions_mm, &arrays) {
                    self.notes.push(format!("VTK output stopped: {err}"));
                    self.vtk = None;
                }
            }
        }
    }
}

/// The animation's options for this scenario: defaults, with the floor where particles meet it.
fn anim_options(scenario: &Scenario) -> AnimOptions {
    let c = &scenario.config;
    AnimOptions {
        floor_mm: c.floor_z_mm(),
        ..AnimOptions::default()
    }
}

/// Runs one robot and writes summary.json, trajectory.csv, scenario.resolved.toml and the requested
/// extras into `opts.out`.
pub fn simulate(
    scenario: &Scenario,
    magnetization: &[[f64; 2]],
    opts: &SimulateOptions,
    cancel: &AtomicBool,
    progress: &mut dyn FnMut(u64, u64),
    on_start: &mut dyn FnMut(&CflReport, usize, u64),
) -> Result<SimulateReport, RunError> {
    let out = &opts.out;
    std::fs::create_dir_all(out).map_err(RunError::io(out))?;
    let mut files = Vec::new();
    let mut notes = Vec::new();
    let (anim, vtk) = open_frame_outputs(scenario, opts, &mut notes)?;
    let mut outputs = Outputs {
        anim_every: opts.animation_every,
        vtk_every: opts.vtk_every,
        anim,
        vtk,
        notes: Vec::new(),
        progress,
        on_start,
    };
    let limits = RunLimits {
        wall_timeout: None,
        cancel: Some(cancel),
    };
    let engine = magevo_scenario::EngineOptions {
        threads: opts.threads.max(1),
        ..Default::default()
    };
    let outcome = scenario.simulate_on(magnetization, limits, &mut outputs, engine)?;
    notes.append(&mut outputs.notes);
    finish_frame_outputs(&mut outputs, out, &mut files, &mut notes)?;
    let traj_path = out.join("trajectory.csv");
    write_trajectory(
        &traj_path,
        &to_trajectory(scenario.config.dim, &outcome.trajectory),
    )?;
    files.push(traj_path);
    if opts.field_plot {
        write_field_plot(scenario, out, &mut files, &mut notes)?;
    }
    let p = out.join(magevo_format::SCENARIO_RESOLVED_FILE);
    atomic_write(&p, scenario.to_toml().as_bytes()).map_err(RunError::io(&p))?;
    files.push(p);
    let threads = opts.threads.max(1);
    let samplings = score_samplings(scenario, magnetization, &outcome, cancel, threads);
    let summary = summary_json(
        scenario,
        magnetization,
        &outcome,
        samplings.as_ref(),
        &opts.design_label,
    );
    // The outputs above are the design as it is; a robust scenario's score over its perturbed
    // copies follows them in summary.json.
    let robust = scenario
        .config
        .fitness
        .robust
        .enabled()
        .then(|| simulate_robust(scenario, magnetization, Duration::MAX, cancel, threads));
    let summary = with_robust(summary, scenario, robust.as_ref());
    let p = out.join("summary.json");
    let text = serde_json::to_string_pretty(&summary).expect("summary serializes") + "\n";
    atomic_write(&p, text.as_bytes()).map_err(RunError::io(&p))?;
    files.push(p);
    Ok(SimulateReport {
        outcome,
        samplings,
        robust,
        files,
        notes,
    })
}

/// The animation and VTK writers the options ask for; an animation that cannot be made is a
/// note, not an error.
#[allow(clippy::type_complexity)]
fn open_frame_outputs(
    scenario: &Scenario,
    opts: &SimulateOptions,
    notes: &mut Vec<String>,
) -> Result<(Option<AnimWriter>, Option<VtkSeries>), RunError> {
    let out = &opts.out;
    let anim = match opts.animation_every {
        Some(_) => match AnimWriter::new(&out.join("animation.gif"), &anim_options(scenario)) {
            Ok(w) => Some(w),
            Err(e) => {
                notes.push(format!("no animation: {e}"));
                None
            }
        },
        None => None,
    };
    let vtk = match opts.vtk_every {
        Some(_) => {
            Some(VtkSeries::create(&out.join("vtk"), "particles").map_err(RunError::io(out))?)
        }
        None => None,
    };
    Ok((anim, vtk))
}

/// Closes the animation (GIF, and MP4 where ffmpeg is) and the VTK series.
fn finish_frame_outputs(
    outputs: &mut Outputs,
    out: &Path,
    files: &mut Vec<PathBuf>,
    notes: &mut Vec<String>,
) -> Result<(), RunError> {
    if let Some(w) = outputs.anim.take() {
        match w.finish() {
            Ok(o) => {
                files.push(o.gif);
                files.extend(o.mp4);
                notes.extend(o.mp4_note);
            }
            Err(e) => notes.push(format!("animation failed: {e}")),
        }
    }
    if let Some(v) = outputs.vtk.take() {
        files.push(v.finish().map_err(RunError::io(out))?);
    }
    Ok(())
}

/// field.csv and the field plot (a plot that cannot be drawn is a note).
fn write_field_plot(
    scenario: &Scenario,
    out: &Path,
    files: &mut Vec<PathBuf>,
    notes: &mut Vec<String>,
) -> Result<(), RunError> {
    let series = field_series(scenario);
    let p = out.join("field.csv");
    write_field(&p, &series)?;
    files.push(p);
    match magevo_report::plot::field_components(&series, &out.join("field")) {
        Ok(pf) => {
            files.push(pf.png);
            files.push(pf.svg);
        }
        Err(e) => notes.push(format!("no field plot: {e}")),
    }
    Ok(())
}

/// The summary with a robust scenario's score over its perturbed copies, when it has one.
fn with_robust(
    mut summary: serde_json::Value,
    scenario: &Scenario,
    robust: Option<&Evaluation>,
) -> serde_json::Value {
    if let (Some(r), Some(m)) = (robust, summary.as_object_mut()) {
        let cfg = &scenario.config.fitness.robust;
        m.insert(
            "robust".into(),
            serde_json::json!({
                "perturbations": cfg.perturbations,
                "aggregate": cfg.aggregate,
                "fitness_mm": r.fitness,
                "perturbation_fitness_mm": r.perturbation_fitness_mm,
                "worst_reason": r.reason,
            }),
        );
    }
    summary
}

/// The summary of a run as JSON (the docs/model.md §7 keys first; with several particle samplings, each
/// one's fitness and reason and the fitness over them after them).
pub fn summary_json(
    scenario: &Scenario,
    magnetization: &[[f64; 2]],
    o: &Outcome,
    samplings: Option<&SamplingScores>,
    design: &str,
) -> serde_json::Value {
    let mut summary = serde_json::json!({
        "fitness_mm": o.fitness_mm,
        "distance_mm": o.distance_mm,
        "terminated_early": o.terminated_early,
        "termination_reason": o.termination.name(),
        "termination": o.termination,
        "gait": o.gait,
        "sim_time_s": o.sim_time_s,
        "steps": o.steps,
        "particles": o.particles,
        "wall_s": o.wall_s,
        "particle_steps_per_s": o.particle_steps_per_s,
        "dim": o.dim,
        "dt_s": o.dt_s,
        "cfl": o.cfl,
        "height_rule": o.height_rule,
        "field_program": scenario.config.field.name(),
        "sampling": scenario.config.sampling.kind,
        "sampling_seed": scenario.config.sampling.seed,
        "scenario": scenario.config.name,
        "scenario_source": scenario.source,
        "design": design,
        "magnetization": magnetization,
    });
    if let Some(s) = samplings {
        let extra = serde_json::json!({
            "samplings": s.fitness_mm.len(),
            "sampling_fitness_mm": s.fitness_mm,
            "sampling_termination_reasons": s.reasons,
            "fitness_over_samplings_mm": s.fitness_over_samplings_mm,
        });
        if let (Some(m), serde_json::Value::Object(e)) = (summary.as_object_mut(), extra) {
            m.extend(e);
        }
    }
    summary
}

/// The scenario overrides a `--design` argument carries: the `[settings]` of a design file (the
/// values of the keys searched with it), as `key=value`; none for "human" or a list of values.
/// They belong under the user's own `--set`s, which win.
pub fn design_overrides(arg: &str) -> Result<Vec<String>, RunError> {
    let path = Path::new(arg);
    if arg == "human" || !path.is_file() {
        return Ok(Vec::new());
    }
    let d = magevo_format::read_design(path)?;
    Ok(d.settings
        .iter()
        .map(|(k, v)| magevo_scenario::overrides::set_real(k, *v))
        .collect())
}

/// Reads a `--design` argument: "human", a design file, or comma-separated values
/// (2 per segment: y1,z1,y2,z2,...).
pub fn parse_design(arg: &str, segments: usize) -> Result<(Vec<[f64; 2]>, String), RunError> {
    if arg == "human" {
        return Ok((magevo_scenario::human_design(), "human".into()));
    }
    let path = Path::new(arg);
    if path.is_file() {
        let d = magevo_format::read_design(path)?;
        if d.magnetization.len() != segments {
            return Err(RunError::invalid(
                arg,
                "magnetization",
                format!("{} segments", d.magnetization.len()),
                format!("{segments} segments, as the scenario's robot"),
            ));
        }
        return Ok((d.magnetization, arg.to_string()));
    }
    // Each value is checked by itself, so that the message names the one that is wrong: its
    // position, and which segment and component it sets.
    let items: Vec<&str> = arg.split(',').map(str::trim).collect();
    let which = |i: usize| {
        format!(
            "value {} of {} (segment {}, {})",
            i + 1,
            items.len(),
            i / 2 + 1,
            if i.is_multiple_of(2) { "y" } else { "z" }
        )
    };
    let mut v = Vec::with_capacity(items.len());
    for (i, item) in items.iter().enumerate() {
        match item.parse::<f64>() {
            Ok(x) if x.is_finite() => v.push(x),
            Ok(x) => {
                return Err(RunError::invalid(
                    "--design",
                    &which(i),
                    x,
                    "a finite number",
                ))
            }
            Err(_) if i == 0 && items.len() == 1 => {
                return Err(RunError::invalid(
                    "--design",
                    "design",
                    arg,
                    "\"human\", an existing design file, or comma-separated numbers",
                ))
            }
            Err(_) => return Err(RunError::invalid("--design", &which(i), item, "a number")),
        }
    }
    Ok((magnetization_from_values(&v, segments)?, "vector".into()))
}

/// A magnetization from its values, (y, z) per segment: `2 * segments` finite numbers.
pub fn magnetization_from_values(
    values: &[f64],
    segments: usize,
) -> Result<Vec<[f64; 2]>, RunError> {
    if values.len() == 2 * segments && values.iter().all(|x| x.is_finite()) {
        Ok(values.chunks(2).map(|c| [c[0], c[1]]).collect())
    } else {
        Err(RunError::invalid(
            "--design",
            "design",
            format!("{} values", values.len()),
            format!("{} finite values (y, z per segment)", 2 * segments),
        ))
    }
}
