//! Running one robot: building the simulation, stepping it under its field program, recording the
//! segment trajectory and applying the fitness rules (docs/model.md §4).

use crate::error::ScenarioError;
use crate::gait::{GaitMonitor, GaitReport};
use crate::robot::{build_particles, model_axes};
use crate::Scenario;
use magevo_mpm::{
    Boundary, CflReport, FixedRegion, LinearElastic, Material, NeoHookean, Real, SimParams,
    Simulation, StepKernel, Vector,
};
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Why a run ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "reason", rename_all = "kebab-case")]
pub enum Termination {
    /// The full duration was simulated; fitness is the displacement.
    Completed,
    /// The robot moved backward beyond the limit.
    Backward {
        /// Time of the check that fired, s.
        t_s: f64,
        /// Displacement at that time, mm.
        displacement_mm: f64,
    },
    /// The height rule fired.
    #[serde(rename = "height")]
    HeightExceeded {
        /// Time of the check that fired, s.
        t_s: f64,
        /// The segment that was too high.
        segment: usize,
        /// Its mean height, mm.
        z_mm: f64,
        /// The limit it exceeded, mm.
        limit_mm: f64,
    },
    /// The engine failed (NaN, inverted element, left the domain).
    SimulationFailed {
        /// Time of the failure, s.
        t_s: f64,
        /// The engine's message.
        error: String,
    },
    /// The wall-clock limit of this evaluation was reached.
    Timeout {
        /// Simulated time reached, s.
        t_s: f64,
        /// Wall time spent, s.
        wall_s: f64,
    },
    /// The no-flip rule fired (`fitness.gait.no_flip`): the end segments swapped their order
    /// along y.
    #[serde(rename = "flip")]
    Flipped {
        /// Time of the check that fired, s.
        t_s: f64,
        /// The back segment's mean y, mm.
        back_y_mm: f64,
        /// The front segment's mean y, mm.
        front_y_mm: f64,
    },
    /// The floor-contact rule fired (`fitness.gait.floor_contact`): the body did not touch the
    /// floor during a field cycle.
    #[serde(rename = "jump")]
    LeftFloor {
        /// Time of the check that fired, s.
        t_s: f64,
        /// The cycle without contact (0 is the first).
        cycle: u64,
        /// The lowest particle's lowest height in that cycle, mm.
        lowest_mm: f64,
        /// The height at or below which it would have touched, mm.
        contact_mm: f64,
    },
    /// The caller asked the run to stop.
    Cancelled {
        /// Simulated time reached, s.
        t_s: f64,
    },
}

impl Termination {
    /// The short name written in files: completed, backward, height, flip, jump,
    /// simulation-failed, timeout, cancelled.
    pub fn name(&self) -> &'static str {
        match self {
            Termination::Completed => "completed",
            Termination::Backward { .. } => "backward",
            Termination::HeightExceeded { .. } => "height",
            Termination::Flipped { .. } => "flip",
            Termination::LeftFloor { .. } => "jump",
            Termination::SimulationFailed { .. } => "simulation-failed",
            Termination::Timeout { .. } => "timeout",
            Termination::Cancelled { .. } => "cancelled",
        }
    }
}

/// One row of the trajectory: the mean position (x, y, z) of every segment, mm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryRow {
    /// Time, s.
    pub t_s: f64,
    /// Per segment (x, y, z) in mm; x = 0 in 2D.
    pub segments_mm: Vec<[f64; 3]>,
}

/// The result of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// The score: the displacement from `fitness.measure_from_s` to the end (each end averaged
    /// over `fitness.average_over_s` if that is set) if completed, penalty / t_stop otherwise (mm).
    pub fitness_mm: f64,
    /// Displacement along +y of the fitness segment from t = 0 to when the run ended, mm.
    pub distance_mm: f64,
    /// True unless the full duration was simulated.
    pub terminated_early: bool,
    /// Why the run ended.
    pub termination: Termination,
    /// The height rule that was applied, in words.
    pub height_rule: String,
    /// What the gait rules (`fitness.gait`) saw: the rules' excesses, the graded penalty.
    #[serde(default)]
    pub gait: GaitReport,
    /// Steps simulated.
    pub steps: u64,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Number of particles.
    pub particles: usize,
    /// Wall-clock time of the stepping, s.
    pub wall_s: f64,
    /// particles × steps / wall_s.
    pub particle_steps_per_s: f64,
    /// 2 or 3.
    pub dim: usize,
    /// Time step, s.
    pub dt_s: f64,
    /// The time-step safety figures.
    pub cfl: CflReport,
    /// Segment mean positions at the recording interval (and at the end).
    pub trajectory: Vec<TrajectoryRow>,
}

/// A view of every particle at one instant, for animations and VTK files.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Time, s.
    pub t_s: f64,
    /// Steps done.
    pub step: u64,
    /// The field applied in the last step, (x, y, z) mT.
    pub field_mt: [f64; 3],
    /// Positions (x, y, z) in mm (x = 0 in 2D).
    pub positions_mm: Vec<[f32; 3]>,
    /// Velocities (x, y, z) in mm/s.
    pub velocity_mm_s: Vec<[f32; 3]>,
    /// det F per particle.
    pub j: Vec<f32>,
    /// Current magnetization direction F·B̃_r / |F·B̃_r| per particle (zero if non-magnetic).
    pub magnetization_dir: Vec<[f32; 3]>,
    /// Segment of each particle.
    pub segment: Vec<u32>,
    /// Mean position of each segment, mm.
    pub segments_mm: Vec<[f64; 3]>,
    /// Current mean magnetization direction of each segment (y, z).
    pub segment_magnetization: Vec<[f64; 2]>,
}

/// Receives what happens during a run. Every method has a default that does nothing.
pub trait Observer {
    /// Whether a frame is wanted after `step` steps (step 0 is the initial state). Default: never.
    fn wants_frame(&mut self, _step: u64) -> bool {
        false
    }
    /// A frame, at every step (0 included) for which `wants_frame` said yes.
    fn on_frame(&mut self, _frame: &Frame) {}
    /// Progress, at every trajectory record.
    fn on_progress(&mut self, _step: u64, _total: u64) {}
    /// The time-step figures, once before the first step.
    fn on_start(&mut self, _cfl: &CflReport, _particles: usize, _steps: u64) {}
}

/// An observer that observes nothing.
pub struct NoObserver;
impl Observer for NoObserver {}

/// How the engine executes a run; none of it changes the result (but the frozen kernel, a
/// benchmark baseline).
#[derive(Debug, Clone, Copy)]
pub struct EngineOptions {
    /// Threads of the one simulation (default 1: callers that run one simulation per core must
    /// not multiply that). Bit-identical results for every value.
    pub threads: usize,
    /// The step implementation (default the current one).
    pub kernel: StepKernel,
}

impl Default for EngineOptions {
    fn default() -> Self {
        Self {
            threads: 1,
            kernel: StepKernel::Current,
        }
    }
}

/// Limits of one run.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunLimits<'a> {
    /// Stop with `Termination::Timeout` after this much wall time.
    pub wall_timeout: Option<Duration>,
    /// Stop with `Termination::Cancelled` when this becomes true.
    pub cancel: Option<&'a AtomicBool>,
}

impl Scenario {
    /// The time step in s (fixed, or from the CFL number and the fastest wave speed).
    pub fn dt(&self) -> f64 {
        let c = &self.config;
        match c.time.cfl {
            Some(cfl) => {
                let speed = c
                    .materials
                    .iter()
                    .map(|m| ((m.bulk_modulus + 4.0 / 3.0 * m.shear_modulus) / m.density).sqrt())
                    .fold(0.0, f64::max);
                cfl * c.domain.dx_mm * 1e-3 / speed
            }
            None => c.time.dt_s,
        }
    }

    /// The step from which the fitness measures the distance walked (`fitness.measure_from_s`
    /// rounded up to a whole step, as [`Self::total_steps`]; 0 by default, and never more than
    /// `total_steps` for a validated scenario).
    pub fn measure_from_step(&self) -> u64 {
        ((self.config.fitness.measure_from_s / self.dt()) - 1e-9)
            .ceil()
            .max(0.0) as u64
    }

    /// The steps each end of the measured distance is averaged over (`fitness.average_over_s`
    /// rounded to whole steps, at least one when it is set, 0 when it is not), cut so that the
    /// start's window ends within the run.
    pub fn average_steps(&self) -> u64 {
        let w = self.config.fitness.average_over_s;
        if w > 0.0 {
            let steps = ((w / self.dt()).round() as u64).max(1);
            steps.min(self.total_steps() - self.measure_from_step())
        } else {
            0
        }
    }

    /// Number of steps for the whole duration (rounded up).
    pub fn total_steps(&self) -> u64 {
        ((self.config.duration_s / self.dt()) - 1e-9)
            .ceil()
            .max(1.0) as u64
    }

    /// The symmetry plane across x that the model uses (`domain.mirror_x`), as (plane, shift) in
    /// mm: the plane's x, and how far the strip is moved along x to centre it there (0 unless
    /// "on" had to move it). None for the whole model; an error for "on" where the half model
    /// would not be the whole one.
    pub fn mirror_plane(&self, dim: usize) -> Result<Option<(f64, f64)>, ScenarioError> {
        let c = &self.config;
        let mode = c.domain.mirror_x.as_str();
        if dim != 3 || mode == "off" {
            return Ok(None);
        }
        let mut not_symmetric = Vec::new();
        if c.sampling.kind != "lattice" {
            not_symmetric.push(format!(
                "sampling.kind = \"{}\" (only a lattice is symmetric)",
                c.sampling.kind
            ));
        } else {
            let across = (c.robot.width_mm / c.domain.dx_mm
                * c.sampling.per_cell_per_axis.xyz()[0] as f64)
                .round()
                .max(1.0) as usize;
            if across % 2 == 1 {
                not_symmetric.push(format!(
                    "{across} particles across the width (odd: one row would lie on the plane)"
                ));
            }
        }
        if !c.field.lies_in_yz_plane() {
            not_symmetric.push("a field program with an x component".into());
        }
        if c.physics.gravity[0] != 0.0 {
            not_symmetric.push("gravity with an x component".into());
        }
        if !c.robot.clamps.is_empty() {
            not_symmetric.push("clamps (they are not mirrored)".into());
        }
        let centre = c.robot.origin_mm[0] + 0.5 * c.robot.width_mm;
        let half_dx = 0.5 * c.domain.dx_mm;
        let plane = (centre / half_dx).round() * half_dx;
        let shift = plane - centre;
        match mode {
            "on" if !not_symmetric.is_empty() => Err(ScenarioError::invalid(
                &self.source,
                "domain.mirror_x",
                "\"on\"".to_string(),
                format!(
                    "\"auto\" or \"off\" for this scenario, which is not symmetric across x: {}",
                    not_symmetric.join("; ")
                ),
            )),
            "on" => Ok(Some((plane, shift))),
            _ if not_symmetric.is_empty() && shift.abs() < 1e-9 => Ok(Some((plane, 0.0))),
            _ => Ok(None),
        }
    }

    /// Builds the engine for dimension `D` with the given per-segment magnetization.
    pub fn build<const D: usize>(
        &self,
        magnetization: &[[f64; 2]],
    ) -> Result<Simulation<D>, ScenarioError> {
        let c = &self.config;
        let axes = model_axes(D);
        let mm = 1e-3;
        let plane_stress = D == 2 && c.physics.plane == "stress";
        let materials: Vec<Material> = c
            .materials
            .iter()
            .map(|m| {
                let (shear, bulk) = (m.shear_modulus, m.bulk_modulus);
                let bulk = if plane_stress {
                    plane_stress_bulk_modulus(shear, bulk)
                } else {
                    bulk
                };
                if m.law == "linear-elastic" {
                    Material::LinearElastic(LinearElastic {
                        shear_modulus: shear,
                        bulk_modulus: bulk,
                    })
                } else {
                    Material::NeoHookean(NeoHookean::new(shear, bulk))
                }
            })
            .collect();
        let seg_materials: Vec<(u16, f64)> = (0..c.robot.segments)
            .map(|i| {
                let name = c
                    .robot
                    .segment_materials
                    .as_ref()
                    .map(|v| &v[i])
                    .unwrap_or(&c.robot.material);
                let idx = c
                    .materials
                    .iter()
                    .position(|m| &m.name == name)
                    .expect("validated: material exists");
                (idx as u16, c.materials[idx].density)
            })
            .collect();
        let clamps = c.robot.clamps.clone();
        let clamped = move |p: &[f64; 3]| {
            clamps.iter().any(|k| {
                axes.iter()
                    .all(|&a| p[a] >= k.min_mm[a] && p[a] <= k.max_mm[a])
            })
        };
        let mirror = self.mirror_plane(D)?;
        let mut robot = c.robot.clone();
        if let Some((_, shift)) = mirror {
            robot.origin_mm[0] += shift;
        }
        let particles = build_particles::<D>(
            &robot,
            &c.sampling,
            c.domain.dx_mm,
            &seg_materials,
            magnetization,
            &clamped,
        );
        let particles = match mirror {
            // The half above the plane; the lattice has no particle on it (an even count).
            Some((plane, _)) => particles.subset(|p| particles.x[p][0] > plane * mm),
            None => particles,
        };
        let params = SimParams {
            dx: c.domain.dx_mm * mm,
            domain_nodes: axes
                .iter()
                .map(|&a| (c.domain.size_mm[a] / c.domain.dx_mm).round() as usize)
                .collect(),
            dt: self.dt(),
            gravity: axes.iter().map(|&a| c.physics.gravity[a]).collect(),
            damping: c.physics.damping,
            boundary: Boundary { ..c.boundary },
            fixed_regions: c
                .robot
                .clamps
                .iter()
                .map(|k| FixedRegion {
                    min: axes.iter().map(|&a| k.min_mm[a] * mm).collect(),
                    max: axes.iter().map(|&a| k.max_mm[a] * mm).collect(),
                })
                .collect(),
            max_cfl: magevo_mpm::timestep::DEFAULT_MAX_CFL,
            symmetry_plane: mirror.map(|(plane, _)| plane * mm),
            flip: c.physics.flip_fraction(self.dt()),
            f_from_shape_gradient: c.physics.strain_update == "shape-gradient",
            particle_floor: c.physics.particle_floor_mm.map(|h| h * mm),
            viscosity: c.physics.viscosity_pa_s,
        };
        Simulation::new(params, materials, particles).map_err(|source| ScenarioError::Setup {
            file: self.source.clone(),
            source,
        })
    }

    /// Simulates the robot with `magnetization` (per segment (y, z) in units of |B_r|).
    ///
    /// Set-up problems are errors; anything that goes wrong once stepping has started (a numerical
    /// blow-up, a timeout) ends the run with a [`Termination`] and a penalised fitness.
    pub fn simulate(
        &self,
        magnetization: &[[f64; 2]],
        limits: RunLimits<'_>,
        observer: &mut dyn Observer,
    ) -> Result<Outcome, ScenarioError> {
        self.simulate_on(magnetization, limits, observer, EngineOptions::default())
    }

    /// [`Self::simulate`] with the engine's execution options (threads, kernel), which leave the
    /// result unchanged except for the frozen kernel (see [`magevo_mpm::StepKernel`]).
    pub fn simulate_on(
        &self,
        magnetization: &[[f64; 2]],
        limits: RunLimits<'_>,
        observer: &mut dyn Observer,
        engine: EngineOptions,
    ) -> Result<Outcome, ScenarioError> {
        if magnetization.len() != self.config.robot.segments {
            return Err(ScenarioError::invalid(
                &self.source,
                "robot.magnetization",
                format!("{} vectors", magnetization.len()),
                format!("one (y, z) per segment: {}", self.config.robot.segments),
            ));
        }
        match self.config.dim {
            2 => self.simulate_dim::<2>(magnetization, limits, observer, engine),
            _ => self.simulate_dim::<3>(magnetization, limits, observer, engine),
        }
    }

    fn simulate_dim<const D: usize>(
        &self,
        magnetization: &[[f64; 2]],
        limits: RunLimits<'_>,
        observer: &mut dyn Observer,
        engine: EngineOptions,
    ) -> Result<Outcome, ScenarioError> {
        let mut sim = self.build::<D>(magnetization)?;
        let setup = |source| ScenarioError::Setup {
            file: self.source.clone(),
            source,
        };
        sim.set_threads(engine.threads).map_err(setup)?;
        sim.set_kernel(engine.kernel).map_err(setup)?;
        let cfl = sim.cfl_report();
        observer.on_start(&cfl, sim.particles().len(), self.total_steps());
        let mut rec = Recording::new(self, &sim);
        if observer.wants_frame(0) {
            observer.on_frame(&make_frame(
                &sim,
                rec.axes,
                [0.0; 3],
                &rec.initial,
                rec.segments,
            ));
        }
        let start = Instant::now();
        let (termination, step) = self.step_all(&mut sim, &mut rec, limits, observer, start);
        let wall_s = start.elapsed().as_secs_f64();
        Ok(self.outcome(&sim, rec, termination, step, wall_s, cfl))
    }

    /// Steps until the run's end or a stop rule; returns how it ended and the steps taken.
    fn step_all<const D: usize>(
        &self,
        sim: &mut Simulation<D>,
        rec: &mut Recording,
        limits: RunLimits<'_>,
        observer: &mut dyn Observer,
        start: Instant,
    ) -> (Termination, u64) {
        let c = &self.config;
        let axes = rec.axes;
        let dt = sim.params().dt;
        let total = self.total_steps();
        let (check_every, record_every) =
            (c.fitness.check_every_steps, c.output.record_every_steps);
        let mut step = 0u64;
        while step < total {
            let field_mt = c.field.at_step(step, dt);
            let b = Vector::<D>::from_fn(|d, _| (field_mt[axes[d]] * 1e-3) as Real);
            if let Err(e) = sim.step(&b) {
                let failed = Termination::SimulationFailed {
                    t_s: sim.time(),
                    error: e.to_string(),
                };
                return (failed, step);
            }
            step += 1;
            let at_check =
                step.is_multiple_of(check_every) || (c.fitness.check_final_step && step == total);
            let at_record = step.is_multiple_of(record_every) || step == total;
            let at_frame = observer.wants_frame(step);
            let at_from = step == rec.from_step;
            if at_check || at_record || at_frame || at_from {
                rec.last = rec.means.compute(sim, axes);
            }
            if at_from {
                rec.from.clone_from(&rec.last);
            }
            rec.windows.add(step, sim);
            if at_record {
                rec.trajectory.push(TrajectoryRow {
                    t_s: sim.time(),
                    segments_mm: rec.last.clone(),
                });
                observer.on_progress(step, total);
            }
            if at_frame {
                observer.on_frame(&make_frame(sim, axes, field_mt, &rec.last, rec.segments));
            }
            if at_check {
                let lowest = rec.gait.needs_lowest().then(|| lowest_mm(sim));
                let t = rec
                    .gait
                    .check(&rec.initial, &rec.last, rec.fit_seg, sim.time(), lowest);
                if let Some(t) = t {
                    return (t, step);
                }
            }
            if step.is_multiple_of(512) {
                if let Some(t) = limit_reached(&limits, start, sim.time()) {
                    return (t, step);
                }
            }
        }
        (Termination::Completed, step)
    }

    /// The outcome of a run stepped `step` times that ended with `termination`: the gait rules'
    /// end-of-run verdict, the last positions of a run that stopped early, and its fitness.
    fn outcome<const D: usize>(
        &self,
        sim: &Simulation<D>,
        mut rec: Recording,
        mut termination: Termination,
        step: u64,
        wall_s: f64,
        cfl: CflReport,
    ) -> Outcome {
        let c = &self.config;
        let dt = sim.params().dt;
        if matches!(termination, Termination::Completed) {
            let lowest = rec.gait.needs_lowest().then(|| lowest_mm(sim));
            if let Some(t) = rec.gait.finish(sim.time(), dt, lowest) {
                termination = t;
            }
        }
        if !matches!(termination, Termination::Completed) {
            rec.last = rec.means.compute(sim, rec.axes);
            if rec.trajectory.last().map(|r| r.t_s) != Some(sim.time()) {
                rec.trajectory.push(TrajectoryRow {
                    t_s: sim.time(),
                    segments_mm: rec.last.clone(),
                });
            }
        }
        let fit_seg = rec.fit_seg;
        let distance_mm = rec.last[fit_seg][1] - rec.initial[fit_seg][1];
        let terminated_early = !matches!(termination, Termination::Completed);
        let fitness_mm = if terminated_early {
            // docs/model.md §4: penalty / t_stop, so a robot that fails sooner scores worse.
            c.fitness.penalty_mm_s / sim.time().max(dt)
        } else {
            // The graded rules' penalty: exactly 0 under the thesis's stop rules, and x − 0 is x
            // to the last bit, so those runs score as before.
            rec.windows
                .walked(&rec.initial, &rec.from, &rec.last, fit_seg)
                - rec.gait.penalty_mm()
        };
        let n_particles = sim.particles().len();
        Outcome {
            fitness_mm,
            distance_mm: if distance_mm.is_finite() {
                distance_mm
            } else {
                0.0
            },
            terminated_early,
            termination,
            height_rule: c.fitness.height_rule.describe(),
            gait: rec.gait.report(),
            steps: step,
            sim_time_s: sim.time(),
            particles: n_particles,
            wall_s,
            particle_steps_per_s: n_particles as f64 * step as f64 / wall_s.max(1e-9),
            dim: D,
            dt_s: dt,
            cfl,
            trajectory: rec.trajectory,
        }
    }
}

/// The wall-time limit or a cancel, checked every 512 steps.
fn limit_reached(limits: &RunLimits<'_>, start: Instant, t_s: f64) -> Option<Termination> {
    if let Some(limit) = limits.wall_timeout {
        if start.elapsed() > limit {
            return Some(Termination::Timeout {
                t_s,
                wall_s: start.elapsed().as_secs_f64(),
            });
        }
    }
    if limits.cancel.is_some_and(|f| f.load(Ordering::Relaxed)) {
        return Some(Termination::Cancelled { t_s });
    }
    None
}

/// What a run records as it steps: the segment means (initial, at the fitness's start, last),
/// the trajectory, the averaged ends and the gait rules' state.
struct Recording {
    axes: &'static [usize],
    segments: usize,
    /// The segment the fitness follows.
    fit_seg: usize,
    /// The fitness measures from the first step at or after `fitness.measure_from_s`.
    from_step: u64,
    means: SegmentMeans,
    initial: Vec<[f64; 3]>,
    from: Vec<[f64; 3]>,
    last: Vec<[f64; 3]>,
    trajectory: Vec<TrajectoryRow>,
    windows: EndWindows,
    gait: GaitMonitor,
}

impl Recording {
    fn new<const D: usize>(s: &Scenario, sim: &Simulation<D>) -> Self {
        let c = &s.config;
        let axes = model_axes(D);
        let segments = c.robot.segments;
        let fit_seg = c.fitness.segment.unwrap_or(segments / 2);
        let mut means = SegmentMeans::new(
            sim.particles().group.iter().map(|&g| g as usize).collect(),
            segments,
        );
        let initial = means.compute(sim, axes);
        let from_step = s.measure_from_step();
        let windows = EndWindows::new(
            from_step,
            s.average_steps(),
            s.total_steps(),
            axes,
            &means,
            fit_seg,
        );
        Self {
            axes,
            segments,
            fit_seg,
            from_step,
            from: initial.clone(),
            last: initial.clone(),
            trajectory: vec![TrajectoryRow {
                t_s: 0.0,
                segments_mm: initial.clone(),
            }],
            initial,
            means,
            windows,
            gait: GaitMonitor::new(c),
        }
    }
}

/// With `fitness.average_over_s`, each end of the fitness is the mean of the fitness segment's y
/// over a window of `avg` steps: the start's from `from_step` on (none from a start at rest), the
/// end's over the last steps of the run.
struct EndWindows {
    avg: u64,
    start_window: std::ops::Range<u64>,
    end_window: std::ops::Range<u64>,
    y_axis: usize,
    /// The fitness segment's particles, once, so that each averaged step sums only those.
    fit_particles: Vec<usize>,
    start_sum: f64,
    end_sum: f64,
}

impl EndWindows {
    fn new(
        from_step: u64,
        avg: u64,
        total: u64,
        axes: &[usize],
        means: &SegmentMeans,
        fit_seg: usize,
    ) -> Self {
        let start_window = if from_step > 0 && avg > 0 {
            from_step..from_step + avg
        } else {
            0..0
        };
        Self {
            avg,
            start_window,
            end_window: total - avg + 1..total + 1,
            y_axis: axes
                .iter()
                .position(|&a| a == 1)
                .expect("y is a simulated axis"),
            fit_particles: if avg > 0 {
                means.members(fit_seg)
            } else {
                Vec::new()
            },
            start_sum: 0.0,
            end_sum: 0.0,
        }
    }

    /// Adds step `step`'s y to the windows it lies in.
    fn add<const D: usize>(&mut self, step: u64, sim: &Simulation<D>) {
        let in_start = self.start_window.contains(&step);
        let in_end = self.end_window.contains(&step);
        if self.avg > 0 && (in_start || in_end) {
            let y = SegmentMeans::mean_along(sim, self.y_axis, &self.fit_particles);
            if in_start {
                self.start_sum += y;
            }
            if in_end {
                self.end_sum += y;
            }
        }
    }

    /// The distance walked along y: between the averaged ends, or from `from` to `last`.
    fn walked(
        &self,
        initial: &[[f64; 3]],
        from: &[[f64; 3]],
        last: &[[f64; 3]],
        fit_seg: usize,
    ) -> f64 {
        if self.avg > 0 {
            let start = if self.start_window.is_empty() {
                initial[fit_seg][1]
            } else {
                self.start_sum / self.avg as f64
            };
            self.end_sum / self.avg as f64 - start
        } else {
            last[fit_seg][1] - from[fit_seg][1]
        }
    }
}

/// The lowest particle's height above z = 0, mm (the floor's side is the last axis's low side).
fn lowest_mm<const D: usize>(sim: &Simulation<D>) -> f64 {
    sim.particles()
        .x
        .iter()
        .fold(f64::INFINITY, |m, x| m.min(x[D - 1]))
        * 1e3
}

/// Per-segment mean positions, with the particle → segment map computed once.
struct SegmentMeans {
    group: Vec<usize>,
    counts: Vec<f64>,
}

impl SegmentMeans {
    fn new(group: Vec<usize>, segments: usize) -> Self {
        let mut counts = vec![0.0; segments];
        for &g in &group {
            counts[g] += 1.0;
        }
        Self { group, counts }
    }

    fn compute<const D: usize>(&mut self, sim: &Simulation<D>, axes: &[usize]) -> Vec<[f64; 3]> {
        let mut sums = vec![[0.0f64; 3]; self.counts.len()];
        for (x, &g) in sim.particles().x.iter().zip(&self.group) {
            for d in 0..D {
                sums[g][axes[d]] += x[d];
            }
        }
        let mut means: Vec<[f64; 3]> = sums
            .iter()
            .zip(&self.counts)
            .map(|(s, &n)| s.map(|v| v / n.max(1.0) * 1e3))
            .collect();
        if let Some(plane) = sim.params().symmetry_plane {
            // Half a body symmetric across the plane: the whole body's x mean is the plane's.
            for m in &mut means {
                m[0] = plane * 1e3;
            }
        }
        means
    }

    /// The particles of segment `seg`, in particle order.
    fn members(&self, seg: usize) -> Vec<usize> {
        (0..self.group.len())
            .filter(|&i| self.group[i] == seg)
            .collect()
    }

    /// The mean position of a segment's `members` (from [`Self::members`]) along the simulation
    /// axis `axis`, mm: the same sum in the same order as [`Self::compute`], for one coordinate
    /// of one segment, as the fitness averages need it at every step of their windows.
    fn mean_along<const D: usize>(sim: &Simulation<D>, axis: usize, members: &[usize]) -> f64 {
        let x = &sim.particles().x;
        let sum: f64 = members.iter().fold(0.0, |s, &i| s + x[i][axis]);
        sum / (members.len() as f64).max(1.0) * 1e3
    }
}

fn make_frame<const D: usize>(
    sim: &Simulation<D>,
    axes: &[usize],
    field_mt: [f64; 3],
    segments_mm: &[[f64; 3]],
    segments: usize,
) -> Frame {
    let p = sim.particles();
    let lift = |v: &dyn Fn(usize) -> f64| -> [f32; 3] {
        let mut out = [0.0f32; 3];
        for d in 0..D {
            out[axes[d]] = v(d) as f32;
        }
        out
    };
    let mut seg_mag = vec![[0.0f64; 2]; segments];
    let mut dirs = Vec::with_capacity(p.len());
    for i in 0..p.len() {
        let m = p.f[i] * p.remanence[i];
        let norm = m.norm();
        let dir = if norm > 0.0 { m / norm } else { m };
        let d3 = lift(&|d| dir[d] as f64);
        seg_mag[p.group[i] as usize][0] += d3[1] as f64;
        seg_mag[p.group[i] as usize][1] += d3[2] as f64;
        dirs.push(d3);
    }
    for m in &mut seg_mag {
        let n = (m[0] * m[0] + m[1] * m[1]).sqrt();
        if n > 0.0 {
            *m = [m[0] / n, m[1] / n];
        }
    }
    let mut frame = Frame {
        t_s: sim.time(),
        step: sim.steps(),
        field_mt,
        positions_mm: p.x.iter().map(|x| lift(&|d| x[d] * 1e3)).collect(),
        velocity_mm_s: p.v.iter().map(|v| lift(&|d| v[d] as f64 * 1e3)).collect(),
        j: p.f
            .iter()
            .map(|f| magevo_mpm::math::det(f) as f32)
            .collect(),
        magnetization_dir: dirs,
        segment: p.group.clone(),
        segments_mm: segments_mm.to_vec(),
        segment_magnetization: seg_mag,
    };
    if let Some(plane) = sim.params().symmetry_plane {
        // Show the whole body: the simulated half and its mirror image.
        let plane_mm = (plane * 1e3) as f32;
        let n = frame.positions_mm.len();
        for i in 0..n {
            let [x, y, z] = frame.positions_mm[i];
            frame.positions_mm.push([2.0 * plane_mm - x, y, z]);
            let [vx, vy, vz] = frame.velocity_mm_s[i];
            frame.velocity_mm_s.push([-vx, vy, vz]);
            let [mx, my, mz] = frame.magnetization_dir[i];
            frame.magnetization_dir.push([-mx, my, mz]);
            frame.j.push(frame.j[i]);
            frame.segment.push(frame.segment[i]);
        }
    }
    frame
}

/// The bulk modulus that makes the plane-strain model respond as plane stress at small strain
/// (`physics.plane = "stress"`): plane stress is plane strain with λ' = 2λG/(λ + 2G), the shear
/// modulus G unchanged, so K' = λ' + 2G/3 with λ = K − 2G/3.
fn plane_stress_bulk_modulus(shear: f64, bulk: f64) -> f64 {
    let lambda = bulk - 2.0 * shear / 3.0;
    2.0 * lambda * shear / (lambda + 2.0 * shear) + 2.0 * shear / 3.0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression (found by the CLI tests): with an animation every 7 steps and VTK every 11, frames
    /// were built every gcd(7, 11) = 1 steps. Now the observer is asked step by step.
    #[test]
    fn frames_are_built_only_when_wanted() {
        struct Counter(Vec<u64>);
        impl Observer for Counter {
            fn wants_frame(&mut self, step: u64) -> bool {
                step.is_multiple_of(7) || step.is_multiple_of(11)
            }
            fn on_frame(&mut self, f: &Frame) {
                self.0.push(f.step);
            }
        }
        let s = Scenario::load(None, None, &["dim=2".into(), "duration_s=2.1e-5".into()]).unwrap();
        let mut c = Counter(Vec::new());
        s.simulate(&crate::human_design(), RunLimits::default(), &mut c)
            .unwrap();
        assert_eq!(c.0, vec![0, 7, 11, 14, 21, 22, 28]);
    }
}
