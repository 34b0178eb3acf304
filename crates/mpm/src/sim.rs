//! The simulation: parameters, state, one step, snapshot and restore.

use crate::boundary::Boundary;
use crate::constitutive::{ConstitutiveModel, Material};
use crate::error::SimError;
use crate::grid::Grid;
use crate::math::{Matrix, Real, Vector, MU0};
use crate::particles::ParticleSet;
use crate::team::Team;
use crate::timestep::{self, CflReport};
use crate::transfer::{self, flip, Simd, StepContext};
use serde::{Deserialize, Serialize};

/// An axis-aligned box of grid nodes whose velocity is held at zero (a clamp), in m.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FixedRegion {
    /// Lower corner, m, one value per axis.
    pub min: Vec<f64>,
    /// Upper corner, m, one value per axis.
    pub max: Vec<f64>,
}

/// Everything that defines the numerical model apart from the particles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimParams {
    /// Grid spacing in m. The walker: 1e-4 (0.1 mm). Halving it quadruples (2D) or octuples (3D)
    /// the work per unit volume and halves the stable step.
    pub dx: f64,
    /// Number of grid nodes along each axis of the domain, which starts at the origin; node i sits
    /// at i·dx. The walker: 250 per axis (a 25 mm cube).
    pub domain_nodes: Vec<usize>,
    /// Time step in s. The walker: 7e-7. See [`Simulation::cfl_report`].
    pub dt: f64,
    /// Gravity in m/s², one value per axis. The walker: (0, 0, −9.81).
    pub gravity: Vec<f64>,
    /// Grid velocity damping γ in 1/s, applied as v ← v − γ·v·dt. The walker: 180. Larger values
    /// make the body sluggish; 0 disables damping.
    pub damping: f64,
    /// Wall and floor rules.
    pub boundary: Boundary,
    /// Clamped regions of the grid.
    #[serde(default)]
    pub fixed_regions: Vec<FixedRegion>,
    /// Largest accepted CFL number dt·c/dx (default 0.5). A larger step is refused before the run.
    #[serde(default = "default_max_cfl")]
    pub max_cfl: f64,
    /// A symmetry plane across the first axis at this coordinate in m, which must be a multiple of
    /// dx/2 (a node plane or the plane half-way between two). The particles are then one half of a
    /// body that is symmetric across it, with a field, gravity and remanence symmetric too; the
    /// other half is represented by mirroring the grid (see `docs/performance.md`), at about half
    /// the cost. The first component of gravity must be zero, and so must that of every field
    /// passed to [`Simulation::step`]. None (the default): no plane.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub symmetry_plane: Option<f64>,
    /// FLIP fraction α of the particle velocity update, 0 ≤ α ≤ 1 (default 0: APIC, the
    /// original's). APIC loses, at every transfer, the part of a particle's velocity that the
    /// grid's affine fields cannot hold: a fixed fraction per step, so the smaller the step, the
    /// more a run dissipates. With α the particle keeps that fraction of it (FLIP); α = 1 removes
    /// the per-step loss, any α < 1 loses 1 − α of it per step (a caller that wants the same loss
    /// per unit time for every step passes exp(−dt/τ), as the scenario's `physics.flip_time_s`
    /// does). The strain and the positions still follow the grid (APIC). It costs a second
    /// scatter and a second sum on grid-to-particle's stencil walk: 1.56× the instructions of a 2D
    /// step. See `transfer::flip` and
    /// docs/validation.md, "FLIP".
    #[serde(default, skip_serializing_if = "is_zero")]
    pub flip: f64,
    /// Update each particle's deformation gradient F from the B-spline's own velocity gradient
    /// Σ v_i ⊗ ∇w_i(x_p) instead of the affine matrix C of the transfer (default false: C, the
    /// original's MLS-MPM, which uses one matrix for both). C is a least-squares fit of the
    /// stencil's velocities and is what the transfer needs; as the strain rate it lets F drift
    /// from the particles' positions under cyclic bending, so that a strip bent and released keeps
    /// 8% of its arch per cycle at the walker's resolution, where the shape-function gradient keeps
    /// 0.4% (docs/validation.md, "A permanent set of the scheme"). Changes no other part of the
    /// step.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub f_from_shape_gradient: bool,
    /// A floor that acts on the particles rather than on the grid: a plane across the last axis at
    /// this height in m that no particle centre ends a step below (default None: only the grid
    /// floor, the original's). A particle that would is put back on the plane, its velocity into
    /// it removed and its tangential velocity treated by the floor rule `boundary.floor` with the
    /// normal velocity removed as the impulse, within the step (see
    /// `transfer::particle_floor`). The grid floor acts on every particle within 1.5 cells of its
    /// top node layer, a depth of the body that shrinks with dx; this floor acts on the particles
    /// that touch it, at every dx. It must lie at least (`boundary.low_layers` + 0.5)·dx above
    /// the domain's floor, out of the grid floor's reach, and below every particle at the start.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub particle_floor: Option<f64>,
    /// Shear viscosity η of the material in Pa·s, a Kelvin–Voigt term added to every particle's
    /// elastic stress: Cauchy stress 2η·D with D the symmetric part of the velocity gradient C
    /// (default 0: purely elastic, the original's). An elastic strip that lands on the floor
    /// rebounds from the compression wave through its thickness, and how much of that rebound the
    /// discretization keeps depends on dx and dt; a viscosity damps that wave (about 25 kHz in the
    /// walker) at a rate that does not depend on the resolution. Slow motion hardly feels it (the
    /// field's 10 Hz, η·ω/M ≈ 1e-4 at η = 1 Pa·s), fast motion does (the walker's flip at the
    /// field's snap loses 13% of its swing at 5 Pa·s; docs/validation.md, "The floor's reach",
    /// the landing). Stable for dt below about ρ·dx²/(4η), accurate well below it.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub viscosity: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn default_max_cfl() -> f64 {
    timestep::DEFAULT_MAX_CFL
}

/// The complete state of a simulation: restoring it continues bit-identically.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot<const D: usize> {
    /// The numerical parameters.
    pub params: SimParams,
    /// The material table.
    pub materials: Vec<Material>,
    /// All particle state.
    pub particles: ParticleSet<D>,
    /// Steps completed.
    pub step: u64,
}

/// Which implementation of the step a [`Simulation`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StepKernel {
    /// The engine as it is (the default).
    #[default]
    Current,
    /// A frozen copy of the step as of commit 072b63f, before the work in docs/performance.md's
    /// "Whole evaluations" section, kept so that `magevo bench` can measure every speed-up against
    /// a baseline in the same run. Single-threaded, without a symmetry plane. Its results differ
    /// from the current step's only by what that work changed (nothing, so far, but the order of
    /// the error checks of grid-to-particle after a failure).
    FrozenBaseline,
}

/// An explicit MLS-MPM simulation in `D` dimensions (2 or 3).
///
/// By default a simulation runs on the calling thread, because callers that run many simulations
/// (an optimizer) already keep every core busy with one simulation each. [`Self::set_threads`]
/// spreads one simulation over several threads, for a job with fewer simulations than cores (a 3D
/// check). The results are bit-identical for every thread count: the particles are processed in
/// fixed chunks, and every grid node sums its particles' contributions in particle order.
#[derive(Debug, Clone)]
pub struct Simulation<const D: usize> {
    params: SimParams,
    materials: Vec<Material>,
    particles: ParticleSet<D>,
    grid: Grid<D>,
    step: u64,
    bounds: ([i64; D], [i64; D]),
    failed: Option<SimError>,
    domain_nodes: [i64; D],
    gravity: Vector<D>,
    fixed_regions: Vec<([f64; D], [f64; D])>,
    /// The symmetry plane as `k` (the plane is at k·dx/2).
    mirror: Option<i64>,
    /// The threads of this simulation (None: the calling thread only).
    team: Option<std::sync::Arc<Team>>,
    kernel: StepKernel,
    /// The instruction set of the current kernel's hot loops.
    simd: Simd,
    /// The frozen kernel's grid, while that kernel is selected.
    frozen_grid: Option<Box<crate::frozen::grid::Grid<D>>>,
}

/// Checks the numerical parameters of a simulation in `D` dimensions.
fn validate_params<const D: usize>(p: &SimParams) -> Result<(), SimError> {
    if !(p.dx.is_finite() && p.dx > 0.0) {
        return Err(SimError::invalid("dx", p.dx, "a finite length > 0 in m"));
    }
    if !(p.dt.is_finite() && p.dt > 0.0) {
        return Err(SimError::invalid("dt", p.dt, "a finite time > 0 in s"));
    }
    if !(p.damping.is_finite() && p.damping >= 0.0 && p.damping * p.dt < 1.0) {
        return Err(SimError::invalid(
            "damping",
            p.damping,
            "finite, >= 0 and < 1/dt (1/s)",
        ));
    }
    if p.domain_nodes.len() != D || p.domain_nodes.iter().any(|&n| n < 4) {
        return Err(SimError::invalid(
            "domain_nodes",
            format!("{:?}", p.domain_nodes),
            &format!("{D} values, each >= 4"),
        ));
    }
    if p.gravity.len() != D || !p.gravity.iter().all(|g| g.is_finite()) {
        return Err(SimError::invalid(
            "gravity",
            format!("{:?}", p.gravity),
            &format!("{D} finite values in m/s^2"),
        ));
    }
    for (name, rule) in [
        ("boundary.floor", p.boundary.floor),
        ("boundary.walls", p.boundary.walls),
    ] {
        rule.validate()
            .map_err(|e| SimError::invalid(name, format!("{rule:?}"), &e))?;
    }
    if p.boundary.low_layers == 0 {
        return Err(SimError::invalid("boundary.low_layers", 0, ">= 1"));
    }
    if let Some(h) = p.particle_floor {
        let lowest = (p.boundary.low_layers as f64 + 0.5) * p.dx;
        if !(h.is_finite() && h >= lowest) {
            return Err(SimError::invalid(
                "particle_floor",
                h,
                &format!(
                    "a height in m >= (boundary.low_layers + 0.5)·dx = {lowest:e}, out of the grid floor's reach"
                ),
            ));
        }
    }
    if !(p.viscosity.is_finite() && p.viscosity >= 0.0) {
        return Err(SimError::invalid(
            "viscosity",
            p.viscosity,
            "a finite viscosity in Pa·s >= 0",
        ));
    }
    if !(0.0..=1.0).contains(&p.flip) {
        return Err(SimError::invalid("flip", p.flip, "a fraction in [0, 1]"));
    }
    for (i, r) in p.fixed_regions.iter().enumerate() {
        if r.min.len() != D || r.max.len() != D {
            return Err(SimError::invalid(
                &format!("fixed_regions[{i}]"),
                format!("{r:?}"),
                &format!("min and max with {D} values each"),
            ));
        }
    }
    Ok(())
}

/// Checks that there is a material and that every one is valid for its law.
fn validate_materials<const D: usize>(materials: &[Material]) -> Result<(), SimError> {
    if materials.is_empty() {
        return Err(SimError::invalid(
            "materials",
            "[]",
            "at least one material",
        ));
    }
    for (i, m) in materials.iter().enumerate() {
        ConstitutiveModel::<D>::validate(m)
            .map_err(|e| SimError::invalid(&format!("materials[{i}]"), format!("{m:?}"), &e))?;
    }
    Ok(())
}

/// Checks that the particle set is non-empty and consistent, with known materials and positive
/// masses and volumes.
fn validate_particles<const D: usize>(
    particles: &ParticleSet<D>,
    materials: usize,
) -> Result<(), SimError> {
    if particles.is_empty() || !particles.consistent() {
        return Err(SimError::invalid(
            "particles",
            particles.len(),
            "a non-empty, consistent set",
        ));
    }
    for pi in 0..particles.len() {
        if particles.material[pi] as usize >= materials {
            return Err(SimError::invalid(
                &format!("particles.material[{pi}]"),
                particles.material[pi],
                &format!("an index < {}", materials),
            ));
        }
        if !(particles.mass[pi] > 0.0 && particles.volume[pi] > 0.0) {
            return Err(SimError::invalid(
                &format!("particle {pi} mass/volume"),
                format!("{}/{}", particles.mass[pi], particles.volume[pi]),
                "both > 0",
            ));
        }
    }
    Ok(())
}

/// The symmetry plane of `p` as `k` (the plane at k·dx/2), after checking it and what it forbids.
fn mirror_plane(p: &SimParams) -> Result<Option<i64>, SimError> {
    let Some(plane) = p.symmetry_plane else {
        return Ok(None);
    };
    let k = (2.0 * plane / p.dx).round();
    let domain = p.domain_nodes[0] as f64 - 1.0;
    if !(plane.is_finite() && (2.0 * plane / p.dx - k).abs() < 1e-6 && k > 0.0 && k < 2.0 * domain)
    {
        return Err(SimError::invalid(
            "symmetry_plane",
            plane,
            &format!("a multiple of dx/2 = {} m inside the domain", p.dx / 2.0),
        ));
    }
    if p.gravity[0] != 0.0 {
        return Err(SimError::invalid(
            "gravity",
            format!("{:?}", p.gravity),
            "no component along the first axis with a symmetry plane across it",
        ));
    }
    if !p.fixed_regions.is_empty() {
        return Err(SimError::invalid(
            "fixed_regions",
            format!("{:?}", p.fixed_regions),
            "none with a symmetry plane (clamps are not mirrored)",
        ));
    }
    Ok(Some(k as i64))
}

impl<const D: usize> Simulation<D> {
    /// Validates the parameters and particles and builds the simulation.
    pub fn new(
        params: SimParams,
        materials: Vec<Material>,
        particles: ParticleSet<D>,
    ) -> Result<Self, SimError> {
        Self::from_snapshot(Snapshot {
            params,
            materials,
            particles,
            step: 0,
        })
    }

    /// Rebuilds a simulation from a snapshot; stepping it continues exactly where it stopped.
    pub fn from_snapshot(mut s: Snapshot<D>) -> Result<Self, SimError> {
        if D != 2 && D != 3 {
            return Err(SimError::invalid("dimension", D, "2 or 3"));
        }
        validate_params::<D>(&s.params)?;
        validate_materials::<D>(&s.materials)?;
        if s.particles.f_lo.is_empty() {
            // A set built without the remainder of F (or an older snapshot): no remainder yet.
            s.particles.f_lo = vec![Matrix::zeros(); s.particles.len()];
        }
        validate_particles(&s.particles, s.materials.len())?;
        if let Some(h) = s.params.particle_floor {
            if let Some(i) = s.particles.x.iter().position(|x| x[D - 1] < h) {
                return Err(SimError::invalid(
                    &format!("particles.x[{i}]"),
                    format!("{:?}", s.particles.x[i].as_slice()),
                    &format!("a position on or above the particle floor at {h:e} m"),
                ));
            }
        }
        let p = &s.params;
        let mirror = mirror_plane(p)?;
        let domain_nodes: [i64; D] = std::array::from_fn(|d| p.domain_nodes[d] as i64);
        let gravity = Vector::<D>::from_fn(|d, _| p.gravity[d] as Real);
        let fixed_regions = p
            .fixed_regions
            .iter()
            .map(|r| {
                (
                    std::array::from_fn(|d| r.min[d]),
                    std::array::from_fn(|d| r.max[d]),
                )
            })
            .collect();
        let mut sim = Simulation {
            params: s.params,
            materials: s.materials,
            particles: s.particles,
            grid: Grid::default(),
            step: s.step,
            bounds: ([0; D], [0; D]),
            failed: None,
            domain_nodes,
            gravity,
            fixed_regions,
            mirror,
            team: None,
            kernel: StepKernel::Current,
            simd: Simd::detect(),
            frozen_grid: None,
        };
        sim.bounds = sim.particle_bounds()?;
        let report = sim.cfl_report();
        // The limit is compared with a relative slack of `timestep::CFL_ROUNDING`: a caller that
        // derives dt from a CFL number at the limit (the scenario's `time.cfl = 0.5`) computes the
        // wave speed from the material in f64, this report from the particles' f32 mass and volume,
        // and the two differ in the last bits (`time.cfl = 0.5` read as a hair above 0.5).
        if report.cfl_number > sim.params.max_cfl * (1.0 + timestep::CFL_ROUNDING) {
            return Err(SimError::invalid(
                "dt",
                sim.params.dt,
                &format!(
                    "a step with CFL number dt*c/dx <= {} (this dt gives {:.3}; stable dt <= {:.3e} s)",
                    sim.params.max_cfl, report.cfl_number, report.dt_max
                ),
            ));
        }
        if sim.params.viscosity > 0.0 {
            // The lightest particle diffuses the viscous stress fastest.
            let density = (0..sim.particles.len())
                .map(|p| (sim.particles.mass[p] / sim.particles.volume[p]) as f64)
                .fold(f64::INFINITY, f64::min);
            let limit = timestep::viscous_stable_dt(density, sim.params.dx, sim.params.viscosity);
            if sim.params.dt > limit {
                return Err(SimError::invalid(
                    "viscosity",
                    sim.params.viscosity,
                    &format!(
                        "a viscosity with dt <= rho*dx^2/(4*viscosity) = {limit:.3e} s (dt is {:e} s): \
                         a smaller viscosity or step",
                        sim.params.dt
                    ),
                ));
            }
        }
        Ok(sim)
    }

    /// Stencil-base bounding box of the particles; an error if one is outside the domain.
    fn particle_bounds(&self) -> Result<([i64; D], [i64; D]), SimError> {
        let inv_dx = 1.0 / self.params.dx;
        let mut lo = [i64::MAX; D];
        let mut hi = [i64::MIN; D];
        for (pi, x) in self.particles.x.iter().enumerate() {
            if !x.iter().all(|c| c.is_finite()) {
                return Err(SimError::NonFinite {
                    step: self.step,
                    time: self.time(),
                    particle: pi,
                    quantity: "position",
                });
            }
            let base = transfer::stencil_base(x, inv_dx);
            for d in 0..D {
                if base[d] < 0 || base[d] + 2 > self.domain_nodes[d] - 1 {
                    return Err(SimError::LeftDomain {
                        step: self.step,
                        time: self.time(),
                        particle: pi,
                        position: x.iter().copied().collect(),
                    });
                }
                lo[d] = lo[d].min(base[d]);
                hi[d] = hi[d].max(base[d]);
            }
        }
        Ok((lo, hi))
    }

    /// Advances one time step under the applied uniform field `field` (T, one value per axis).
    ///
    /// On error the state is partly updated and the simulation refuses further steps.
    pub fn step(&mut self, field: &Vector<D>) -> Result<(), SimError> {
        if let Some(e) = &self.failed {
            return Err(SimError::AlreadyFailed(Box::new(e.clone())));
        }
        let result = self.try_step(field);
        if let Err(e) = &result {
            self.failed = Some(e.clone());
        }
        result
    }

    fn try_step(&mut self, field: &Vector<D>) -> Result<(), SimError> {
        if self.mirror.is_some() && field[0] != 0.0 {
            return Err(SimError::invalid(
                "field",
                format!("{:?}", field.as_slice()),
                "no component along the first axis with a symmetry plane across it",
            ));
        }
        if self.kernel == StepKernel::FrozenBaseline {
            return self.try_step_frozen(field);
        }
        let ctx = StepContext {
            dx: self.params.dx as Real,
            inv_dx: 1.0 / self.params.dx,
            dt: self.params.dt as Real,
            b_over_mu0: field * (1.0 / MU0) as Real,
            gravity: self.gravity,
            damping: self.params.damping as Real,
            boundary: self.params.boundary,
            domain_nodes: self.domain_nodes,
            fixed_regions: &self.fixed_regions,
            mirror: self.mirror,
            simd: self.simd,
            step: self.step,
            time: self.time(),
            f_from_shape_gradient: self.params.f_from_shape_gradient,
            viscosity: self.params.viscosity as Real,
        };
        let (lo, mut hi) = self.bounds;
        if let Some(k) = self.mirror {
            // Every node on the far side of the plane needs its image in the grid.
            hi[0] = hi[0].max(k - lo[0] - 2);
        }
        self.grid.fit(lo, hi);
        let team = self.team.as_deref();
        transfer::particle_to_grid(&ctx, &self.particles, &self.materials, &mut self.grid, team)?;
        let flip = self.params.flip as Real;
        if flip > 0.0 {
            flip::scatter_transferred(&ctx, &self.particles, &mut self.grid, team);
        }
        transfer::update_grid(&ctx, &mut self.grid);
        if flip > 0.0 {
            flip::increments(&ctx, &mut self.grid);
        }
        self.bounds =
            transfer::grid_to_particle(&ctx, &mut self.particles, &mut self.grid, team, flip)?;
        if let Some(height) = self.params.particle_floor {
            self.bounds = transfer::particle_floor(
                &ctx,
                height,
                &mut self.particles,
                &mut self.grid,
                self.bounds,
            )?;
        }
        self.step += 1;
        Ok(())
    }

    /// [`Self::try_step`] with [`StepKernel::FrozenBaseline`].
    fn try_step_frozen(&mut self, field: &Vector<D>) -> Result<(), SimError> {
        use crate::frozen::transfer as frozen;
        let ctx = frozen::StepContext {
            dx: self.params.dx as Real,
            inv_dx: 1.0 / self.params.dx,
            dt: self.params.dt as Real,
            b_over_mu0: field * (1.0 / MU0) as Real,
            gravity: self.gravity,
            damping: self.params.damping as Real,
            boundary: self.params.boundary,
            domain_nodes: self.domain_nodes,
            fixed_regions: &self.fixed_regions,
            step: self.step,
            time: self.time(),
        };
        let grid = self.frozen_grid.get_or_insert_with(Default::default);
        grid.fit(self.bounds.0, self.bounds.1);
        frozen::particle_to_grid(&ctx, &self.particles, &self.materials, grid)?;
        frozen::update_grid(&ctx, grid);
        self.bounds = frozen::grid_to_particle(&ctx, &mut self.particles, grid)?;
        self.step += 1;
        Ok(())
    }

    /// Runs every following step on `threads` threads: the caller and a team of this simulation's own (1: on
    /// the calling thread, the default). The results are bit-identical for every value; more
    /// threads than the machine has cores only slow it down. Like the kernel and the instruction
    /// set, this is not part of a [`Snapshot`]: a restored simulation starts on one thread. An
    /// error for 0, with the frozen kernel (single-threaded), or if the threads cannot be started.
    pub fn set_threads(&mut self, threads: usize) -> Result<(), SimError> {
        if threads == 0 {
            return Err(SimError::invalid("threads", 0, ">= 1"));
        }
        if threads > 1 && self.kernel == StepKernel::FrozenBaseline {
            return Err(SimError::invalid(
                "threads",
                threads,
                "1 with the frozen baseline kernel (it is single-threaded)",
            ));
        }
        if threads == 1 {
            self.team = None;
            return Ok(());
        }
        if self.threads() == threads {
            return Ok(());
        }
        let team = Team::new(threads).map_err(|e| {
            SimError::invalid(
                "threads",
                threads,
                &format!("as many threads as could be started ({e})"),
            )
        })?;
        self.team = Some(std::sync::Arc::new(team));
        Ok(())
    }

    /// Selects the instruction set of the current kernel's hot loops (default:
    /// the widest this CPU has, see [`Simd`]); the results are the same bits either way. An error
    /// if this CPU lacks it.
    pub fn set_simd(&mut self, simd: Simd) -> Result<(), SimError> {
        if !simd.available() {
            return Err(SimError::invalid(
                "simd",
                format!("{simd:?}"),
                "an instruction set this CPU supports (see Simd::detect)",
            ));
        }
        self.simd = simd;
        Ok(())
    }

    /// The instruction set of the current kernel's hot loops.
    pub fn simd(&self) -> Simd {
        self.simd
    }

    /// Threads each step runs on (see [`Self::set_threads`]).
    pub fn threads(&self) -> usize {
        self.team.as_ref().map_or(1, |t| t.threads())
    }

    /// Selects the implementation of the following steps; see [`StepKernel`]. The frozen baseline
    /// refuses a symmetry plane and more than one thread.
    pub fn set_kernel(&mut self, kernel: StepKernel) -> Result<(), SimError> {
        if kernel == StepKernel::FrozenBaseline {
            if self.mirror.is_some() {
                return Err(SimError::invalid(
                    "kernel",
                    "frozen-baseline",
                    "the current kernel with a symmetry plane (the frozen one has none)",
                ));
            }
            if self.team.is_some() {
                return Err(SimError::invalid(
                    "kernel",
                    "frozen-baseline",
                    "the current kernel with more than one thread",
                ));
            }
            let b = &self.params.boundary;
            if b.floor.is_per_time() || b.walls.is_per_time() {
                return Err(SimError::invalid(
                    "kernel",
                    "frozen-baseline",
                    "the current kernel with a per-time wall rule (grip; the frozen one predates it)",
                ));
            }
            if self.params.flip != 0.0 {
                return Err(SimError::invalid(
                    "kernel",
                    "frozen-baseline",
                    "the current kernel with flip > 0 (the frozen one predates it)",
                ));
            }
            if self.params.f_from_shape_gradient {
                return Err(SimError::invalid(
                    "kernel",
                    "frozen-baseline",
                    "the current kernel with f_from_shape_gradient (the frozen one predates it)",
                ));
            }
            if self.params.particle_floor.is_some() {
                return Err(SimError::invalid(
                    "kernel",
                    "frozen-baseline",
                    "the current kernel with a particle floor (the frozen one predates it)",
                ));
            }
            if self.params.viscosity != 0.0 {
                return Err(SimError::invalid(
                    "kernel",
                    "frozen-baseline",
                    "the current kernel with a viscosity (the frozen one predates it)",
                ));
            }
        }
        // The kernels keep their weight caches in their own grids: start the new one afresh.
        self.grid = Grid::default();
        self.frozen_grid = None;
        self.kernel = kernel;
        Ok(())
    }

    /// The complete state, for checkpoints.
    pub fn snapshot(&self) -> Snapshot<D> {
        Snapshot {
            params: self.params.clone(),
            materials: self.materials.clone(),
            particles: self.particles.clone(),
            step: self.step,
        }
    }

    /// Steps completed.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Simulated time in s (steps × dt, not a running sum).
    pub fn time(&self) -> f64 {
        self.step as f64 * self.params.dt
    }

    /// The particles.
    pub fn particles(&self) -> &ParticleSet<D> {
        &self.particles
    }

    /// The parameters.
    pub fn params(&self) -> &SimParams {
        &self.params
    }

    /// The material table.
    pub fn materials(&self) -> &[Material] {
        &self.materials
    }

    /// The grid as left by the last step (node velocities after the grid update).
    pub fn grid(&self) -> &Grid<D> {
        &self.grid
    }

    /// The time-step safety figures for the current particles.
    pub fn cfl_report(&self) -> CflReport {
        let dx = self.params.dx;
        let mut c_max: f64 = 0.0;
        let mut v_max: f64 = 0.0;
        let mut lo = [f64::MAX; D];
        let mut hi = [f64::MIN; D];
        for p in 0..self.particles.len() {
            let density = self.particles.mass[p] as f64 / self.particles.volume[p] as f64;
            let m = &self.materials[self.particles.material[p] as usize];
            c_max = c_max.max(timestep::wave_speed::<D>(m, density));
            v_max = v_max.max(self.particles.v[p].norm() as f64);
            for d in 0..D {
                lo[d] = lo[d].min(self.particles.x[p][d]);
                hi[d] = hi[d].max(self.particles.x[p][d]);
            }
        }
        let thinnest = (0..D).map(|d| hi[d] - lo[d]).fold(f64::MAX, f64::min);
        CflReport {
            wave_speed: c_max,
            dt: self.params.dt,
            cfl_number: self.params.dt * c_max / dx,
            dt_max: timestep::stable_dt(c_max, v_max, dx, self.params.max_cfl),
            max_cfl: self.params.max_cfl,
            cells_across_thinnest: thinnest / dx,
        }
    }

    /// Total angular momentum about the origin, Σ m x × v + the APIC spin term, in kg·m²/s.
    ///
    /// In 2D the result is the out-of-plane component in element 0. The APIC term Σ m (C·Dₚ)ᵀ
    /// with the quadratic-spline inertia Dₚ = dx²/4·I makes APIC conserve it exactly.
    pub fn angular_momentum(&self) -> [f64; 3] {
        let mut l = [0.0f64; 3];
        let d_p = self.params.dx * self.params.dx / 4.0;
        for p in 0..self.particles.len() {
            let m = self.particles.mass[p] as f64;
            let x = &self.particles.x[p];
            let v = self.particles.v[p].map(|c| c as f64);
            let c = self.particles.c[p].map(|c| c as f64);
            // Skew part of m·C·Dₚ contributes the particle's own spin.
            if D == 2 {
                l[0] += m * (x[0] * v[1] - x[1] * v[0]) + m * d_p * (c[(1, 0)] - c[(0, 1)]);
            } else {
                l[0] += m * (x[1] * v[2] - x[2] * v[1]) + m * d_p * (c[(2, 1)] - c[(1, 2)]);
                l[1] += m * (x[2] * v[0] - x[0] * v[2]) + m * d_p * (c[(0, 2)] - c[(2, 0)]);
                l[2] += m * (x[0] * v[1] - x[1] * v[0]) + m * d_p * (c[(1, 0)] - c[(0, 1)]);
            }
        }
        l
    }
}
