//! The three phases of one MLS-MPM step: particle-to-grid, grid update, grid-to-particle.
//!
//! Quadratic B-spline weights, APIC affine velocities, and the MLS-MPM force (Hu et al. 2018): the
//! stress enters the particle's affine momentum as A = −(4/dx²)·dt·V·P·Fᵀ + m·C, so a node at offset
//! d = x_i − x_p receives w·(m·v + A·d).

use crate::boundary::Boundary;
use crate::constitutive::hard_magnetic;
use crate::constitutive::{ConstitutiveModel, Material};
use crate::error::SimError;
use crate::grid::{node_vector, Grid, Node, MASS};
use crate::math::{det, Matrix, Position, Real, Vector};
use crate::particles::ParticleSet;

/// Quadratic B-spline weights of one particle.
#[derive(Debug, Clone, Copy)]
pub struct Weights<const D: usize> {
    /// Global index of the stencil's first node on each axis: ⌊x/dx − 0.5⌋.
    pub base: [i64; D],
    /// Position relative to the base node, in cells (in [0.5, 1.5)).
    pub fx: Vector<D>,
    /// Weight of stencil node 0, 1, 2 on each axis.
    pub w: [[Real; 3]; D],
}

/// ⌊v⌋ as an integer, without a call to `floor`.
///
/// Baseline x86-64 has no rounding instruction (SSE4.1), so `f64::floor` is a libm call of some
/// twenty instructions; truncation and one correction give the same integer for every finite value
/// that fits an `i64`, and the same saturated values as `v.floor() as i64` for NaN and ±∞.
#[inline(always)]
pub fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    t - ((t as f64) > v) as i64
}

/// Stencil base ⌊x/dx − 0.5⌋ of a position, per axis.
#[inline(always)]
pub fn stencil_base<const D: usize>(x: &Position<D>, inv_dx: f64) -> [i64; D] {
    let mut base = [0i64; D];
    for d in 0..D {
        base[d] = floor_i64(x[d] * inv_dx - 0.5);
    }
    base
}

/// Weights of the particle at `x`.
#[inline(always)]
pub fn weights<const D: usize>(x: &Position<D>, inv_dx: f64) -> Weights<D> {
    let mut base = [0i64; D];
    let mut fx = Vector::<D>::zeros();
    let mut w = [[0.0 as Real; 3]; D];
    for d in 0..D {
        let xs = x[d] * inv_dx;
        let b = floor_i64(xs - 0.5);
        base[d] = b;
        let f = (xs - b as f64) as Real;
        fx[d] = f;
        w[d][0] = 0.5 * (1.5 - f) * (1.5 - f);
        w[d][1] = 0.75 - (f - 1.0) * (f - 1.0);
        w[d][2] = 0.5 * (f - 0.5) * (f - 0.5);
    }
    Weights { base, fx, w }
}

/// Per-step constants shared by the three phases.
pub(crate) struct StepContext<const D: usize> {
    pub dx: Real,
    pub inv_dx: f64,
    pub dt: Real,
    /// The applied field divided by μ0, A/m.
    pub b_over_mu0: Vector<D>,
    pub gravity: Vector<D>,
    pub damping: Real,
    pub boundary: Boundary,
    pub domain_nodes: [i64; D],
    pub fixed_regions: Vec<([f64; D], [f64; D])>,
    pub step: u64,
    pub time: f64,
}

/// Lane-wise `a + b·s` on node-sized vectors; LLVM turns these into single SIMD operations.
#[inline(always)]
fn mul_add4(a: Node, b: Node, s: Real) -> Node {
    [
        a[0] + b[0] * s,
        a[1] + b[1] * s,
        a[2] + b[2] * s,
        a[3] + b[3] * s,
    ]
}

/// A `D`-vector padded to four lanes (velocity lanes first, lane 3 = `last`).
#[inline(always)]
fn pad4<const D: usize>(v: &Vector<D>, last: Real) -> Node {
    let mut n = [0.0; 4];
    for d in 0..D {
        n[d] = v[d];
    }
    n[MASS] = last;
    n
}

/// The per-axis stencil weights padded to three axes: a 2D stencil is a 3D one whose third axis has
/// a single node of weight 1, so one loop nest serves both dimensions.
#[inline(always)]
fn third_axis_weights<const D: usize>(w: &[[Real; 3]; D]) -> [Real; 3] {
    if D == 3 {
        w[D - 1]
    } else {
        [1.0, 0.0, 0.0]
    }
}

/// Particle-to-grid: scatters mass and momentum (including the stress impulse) to the grid.
pub(crate) fn particle_to_grid<const D: usize>(
    ctx: &StepContext<D>,
    particles: &ParticleSet<D>,
    materials: &[Material],
    grid: &mut Grid<D>,
) -> Result<(), SimError> {
    let nk = if D == 3 { 3 } else { 1 };
    let stress_scale = -4.0 / (ctx.dx * ctx.dx) * ctx.dt;
    let (s0, s1) = (grid.strides[0], grid.strides[1]);
    for p in 0..particles.len() {
        let f = &particles.f[p];
        let j = det(f);
        if !(j > 0.0) {
            return Err(if j.is_finite() {
                SimError::Inverted {
                    step: ctx.step,
                    time: ctx.time,
                    particle: p,
                    det: j as f64,
                }
            } else {
                SimError::NonFinite {
                    step: ctx.step,
                    time: ctx.time,
                    particle: p,
                    quantity: "deformation gradient",
                }
            });
        }
        let material = &materials[particles.material[p] as usize];
        let p_el = ConstitutiveModel::<D>::first_piola(material, f, j);
        let stress_ft = p_el * f.transpose()
            + hard_magnetic::stress_times_ft(&ctx.b_over_mu0, f, &particles.remanence[p]);
        let mass = particles.mass[p];
        let affine = stress_ft * (stress_scale * particles.volume[p]) + particles.c[p] * mass;
        let wts = weights(&particles.x[p], ctx.inv_dx);
        // A node at offset o receives w·(m·v + A·(o − fx)·dx): fold the −fx part into the
        // particle's momentum once, and add dx·o_d·A[:, d] axis by axis inside the loop nest.
        let q = pad4(&(particles.v[p] * mass - affine * (wts.fx * ctx.dx)), mass);
        let c0 = pad4(&(affine.column(0) * ctx.dx), 0.0);
        let c1 = pad4(&(affine.column(1) * ctx.dx), 0.0);
        let c2 = if D == 3 {
            pad4(&(affine.column(D - 1) * ctx.dx), 0.0)
        } else {
            [0.0; 4]
        };
        let wk = third_axis_weights(&wts.w);
        let origin = grid.index(&wts.base);
        for i in 0..3 {
            let wi = wts.w[0][i];
            let vi = mul_add4(q, c0, i as Real);
            for jj in 0..3 {
                let wij = wi * wts.w[1][jj];
                let vij = mul_add4(vi, c1, jj as Real);
                let start = origin + i * s0 + jj * s1;
                let row = &mut grid.nodes[start..start + nk];
                for (k, node) in row.iter_mut().enumerate() {
                    let val = mul_add4(vij, c2, k as Real);
                    *node = mul_add4(*node, val, wij * wk[k]);
                }
            }
        }
    }
    Ok(())
}

/// Grid update: momentum to velocity, damping, gravity, fixed regions and wall rules.
pub(crate) fn update_grid<const D: usize>(ctx: &StepContext<D>, grid: &mut Grid<D>) {
    let damp = 1.0 - ctx.damping * ctx.dt;
    let gdt = ctx.gravity * ctx.dt;
    let dims = grid.dims;
    let lo = grid.lo;
    let count = grid.len();
    let mut g = lo;
    let low_layers = ctx.boundary.low_layers as i64;
    for i in 0..count {
        let node = &mut grid.nodes[i];
        if node[MASS] > 0.0 {
            let mut v = node_vector::<D>(node) / node[MASS];
            // The original's order: damping, then gravity.
            v -= v * (1.0 - damp);
            v += gdt;
            for d in 0..D {
                let rule = if d == D - 1 {
                    &ctx.boundary.floor
                } else {
                    &ctx.boundary.walls
                };
                if g[d] < low_layers && v[d] < 0.0 {
                    rule.apply(&mut v, d);
                }
                if g[d] >= ctx.domain_nodes[d] - 1 && v[d] > 0.0 {
                    ctx.boundary.walls.apply(&mut v, d);
                }
            }
            if !ctx.fixed_regions.is_empty() {
                let pos: [f64; D] = std::array::from_fn(|d| g[d] as f64 * ctx.dx as f64);
                if ctx
                    .fixed_regions
                    .iter()
                    .any(|(a, b)| (0..D).all(|d| pos[d] >= a[d] && pos[d] <= b[d]))
                {
                    v = Vector::zeros();
                }
            }
            for d in 0..D {
                node[d] = v[d];
            }
        }
        // Advance the global index (last axis fastest).
        let mut d = D - 1;
        loop {
            g[d] += 1;
            if g[d] < lo[d] + dims[d] as i64 || d == 0 {
                break;
            }
            g[d] = lo[d];
            d -= 1;
        }
    }
}

/// Grid-to-particle: gathers velocity and its gradient, updates C, F and x, and returns the bounding
/// box of the particles' new stencil bases for the next step's grid.
pub(crate) fn grid_to_particle<const D: usize>(
    ctx: &StepContext<D>,
    particles: &mut ParticleSet<D>,
    grid: &Grid<D>,
) -> Result<([i64; D], [i64; D]), SimError> {
    let nk = if D == 3 { 3 } else { 1 };
    let (s0, s1) = (grid.strides[0], grid.strides[1]);
    let c_scale = 4.0 / (ctx.dx * ctx.dx);
    let mut lo = [i64::MAX; D];
    let mut hi = [i64::MIN; D];
    let dt = ctx.dt;
    for p in 0..particles.len() {
        let wts = weights(&particles.x[p], ctx.inv_dx);
        let wk = third_axis_weights(&wts.w);
        let origin = grid.index(&wts.base);
        // v_p = Σ w·v_i, and t_d = Σ w·v_i·o_d per axis, summed inside out so each node costs one
        // product and two sums; then B = Σ w·v_i·(o − fx)ᵀ·dx = dx·(t_d − v_p·fx_d) column by column.
        let mut vp = [0.0; 4];
        let mut t = [[0.0; 4]; 3];
        for i in 0..3 {
            let mut si = [0.0; 4];
            for jj in 0..3 {
                let wij = wts.w[0][i] * wts.w[1][jj];
                let start = origin + i * s0 + jj * s1;
                let row = &grid.nodes[start..start + nk];
                let mut sij = [0.0; 4];
                for (k, node) in row.iter().enumerate() {
                    let wv = mul_add4([0.0; 4], *node, wij * wk[k]);
                    sij = mul_add4(sij, wv, 1.0);
                    t[2] = mul_add4(t[2], wv, k as Real);
                }
                si = mul_add4(si, sij, 1.0);
                t[1] = mul_add4(t[1], sij, jj as Real);
            }
            vp = mul_add4(vp, si, 1.0);
            t[0] = mul_add4(t[0], si, i as Real);
        }
        let vp = Vector::<D>::from_fn(|d, _| vp[d]);
        let mut b = Matrix::<D>::zeros();
        for d in 0..D {
            for r in 0..D {
                b[(r, d)] = (t[d][r] - vp[r] * wts.fx[d]) * ctx.dx;
            }
        }
        if particles.fixed[p] {
            particles.v[p] = Vector::zeros();
            particles.c[p] = Matrix::zeros();
        } else {
            let c = b * c_scale;
            particles.f[p] = (Matrix::<D>::identity() + c * dt) * particles.f[p];
            particles.c[p] = c;
            particles.v[p] = vp;
            let x = &mut particles.x[p];
            for d in 0..D {
                x[d] += (dt * vp[d]) as f64;
            }
        }
        let x = &particles.x[p];
        if !x.iter().all(|c| c.is_finite()) || !vp.iter().all(|c| c.is_finite()) {
            return Err(SimError::NonFinite {
                step: ctx.step,
                time: ctx.time,
                particle: p,
                quantity: "velocity",
            });
        }
        let base = stencil_base(x, ctx.inv_dx);
        for d in 0..D {
            if base[d] < 0 || base[d] + 2 > ctx.domain_nodes[d] - 1 {
                return Err(SimError::LeftDomain {
                    step: ctx.step,
                    time: ctx.time,
                    particle: p,
                    position: x.iter().copied().collect(),
                });
            }
            lo[d] = lo[d].min(base[d]);
            hi[d] = hi[d].max(base[d]);
        }
    }
    Ok((lo, hi))
}
