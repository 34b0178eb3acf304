//! The FLIP part of the particle velocity update ([`crate::SimParams::flip`]).
//!
//! APIC, the original's transfer (α = 0), gives each particle the updated grid's velocity Σ w·v_i.
//! What of a particle's velocity the grid's affine fields cannot hold is lost at every transfer: a
//! fixed fraction per step, so a run dissipates more the smaller its step (the free bending
//! vibration of docs/validation.md, "The step"). With α > 0 the particle keeps α of what the grid
//! did not change, as in FLIP:
//!
//!   v_p ← (1 − α)·Σ w·v_i + α·(v_p + Σ w·(v_i − v̂_i)),
//!
//! where v̂_i is the node's velocity from the transferred momentum alone, before the stress,
//! gravity, damping and the walls act. C, F and the position still come from the updated grid
//! (APIC), so the transfer of the affine field and the strain update are unchanged: this is the
//! "AFLIP" blend of Fei et al., *Revisiting integration in the material point method*, ACM ToG
//! 40(4), 2021. α = 1 removes the per-step loss (and the filtering that comes with it, so noise
//! the grid cannot see builds up); a fixed α < 1 loses 1 − α of the unresolved part per step, so
//! results depend on dt again, and α = exp(−dt/τ) loses it at the rate 1/τ for every dt.
//!
//! Two passes besides the APIC step, each per particle or per node in a fixed order (so the bits
//! do not depend on the thread count): [`scatter_transferred`] after particle-to-grid and
//! [`increments`] after the grid update; grid-to-particle then gathers Σ w·Δ_i on the stencil walk
//! it makes anyway and blends (`transfer::FlipGather`).

use super::{
    fill_mirror, fold_mirror, pad4, scatter_momenta, ParticleMomentum, StepContext, Weights,
};
use crate::grid::{Grid, MASS};
use crate::particles::ParticleSet;
use crate::team::Team;

/// Scatters every particle's transferred momentum m·(v_p + C_p·(x_i − x_p)) and mass, without the
/// stress, into `grid.flip` (the same stencils, chunks and order as the momentum of
/// particle-to-grid, whose weights must be valid), and folds it across a symmetry plane.
pub(crate) fn scatter_transferred<const D: usize>(
    ctx: &StepContext<'_, D>,
    particles: &ParticleSet<D>,
    grid: &mut Grid<D>,
    team: Option<&Team>,
) {
    let count = grid.len();
    // The scatter writes `grid.nodes`: lend it the FLIP nodes for the pass.
    std::mem::swap(&mut grid.nodes, &mut grid.flip);
    if grid.nodes.len() < count {
        grid.nodes.resize(count, [0.0; 4]);
    }
    grid.nodes[..count].fill([0.0; 4]);
    let scattered = scatter_momenta(ctx, particles.len(), grid, team, |wts, range, out| {
        transferred_momenta(ctx, particles, wts, range, out);
        Ok(())
    });
    debug_assert!(scattered.is_ok(), "the transferred momenta cannot fail");
    if let Some(k) = ctx.mirror {
        fold_mirror(grid, k);
    }
    std::mem::swap(&mut grid.nodes, &mut grid.flip);
}

/// The [`ParticleMomentum`] of particles `range` without the stress: q = m·v − m·C·(fx·dx) and the
/// columns of m·C times dx, the form particle-to-grid uses.
fn transferred_momenta<const D: usize>(
    ctx: &StepContext<'_, D>,
    particles: &ParticleSet<D>,
    wts: &[Weights<D>],
    range: std::ops::Range<usize>,
    out: &mut [ParticleMomentum],
) {
    for (o, p) in out.iter_mut().zip(range) {
        let mass = particles.mass[p];
        let affine = particles.c[p] * mass;
        let q = pad4(
            &(particles.v[p] * mass - affine * (wts[p].fx * ctx.dx)),
            mass,
        );
        let mut m = [q, [0.0; 4], [0.0; 4], [0.0; 4]];
        for d in 0..D {
            m[1 + d] = pad4(&(affine.column(d) * ctx.dx), 0.0);
        }
        *o = m;
    }
}

/// After the grid update: turns each node of `grid.flip` into the FLIP increment v_i − v̂_i (zero
/// where there is no mass), and mirrors it across a symmetry plane as the velocities are.
pub(crate) fn increments<const D: usize>(ctx: &StepContext<'_, D>, grid: &mut Grid<D>) {
    let count = grid.len();
    for (f, v) in grid.flip[..count].iter_mut().zip(&grid.nodes[..count]) {
        let m = f[MASS];
        if m > 0.0 {
            for d in 0..D {
                f[d] = v[d] - f[d] / m;
            }
        } else {
            *f = [0.0; 4];
        }
    }
    if let Some(k) = ctx.mirror {
        std::mem::swap(&mut grid.nodes, &mut grid.flip);
        fill_mirror(grid, k);
        std::mem::swap(&mut grid.nodes, &mut grid.flip);
    }
}
