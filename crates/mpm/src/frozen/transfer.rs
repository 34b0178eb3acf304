//! Frozen copy of `crate::transfer` (see [`super`]). The three phases of one MLS-MPM step: particle-to-grid, grid update, grid-to-particle.
//!
//! Quadratic B-spline weights, APIC affine velocities, and the MLS-MPM force (Hu et al. 2018): the
//! stress enters the particle's affine momentum as A = −(4/dx²)·dt·V·P·Fᵀ + m·C, so a node at offset
//! d = x_i − x_p receives w·(m·v + A·d).

// The stencil loops index several per-axis arrays with one axis or offset variable.
#![allow(clippy::needless_range_loop)]

use super::grid::{node_vector, Grid, Node, MASS};
use crate::boundary::Boundary;
use crate::constitutive::hard_magnetic;
use crate::constitutive::{ConstitutiveModel, Material, NeoHookean};
use crate::error::SimError;
use crate::math::{det, Matrix, Position, Real, Vector};
use crate::particles::ParticleSet;
use node4::{add_offset, V4};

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
    // Axis by axis in separate loops over small arrays, so that LLVM runs each loop on all axes
    // at once (SSE2: two f64 or four f32 lanes).
    let mut xs = [0.0f64; D];
    let mut v = [0.0f64; D];
    for d in 0..D {
        xs[d] = x[d] * inv_dx;
        v[d] = xs[d] - 0.5;
    }
    let mut base = [0i64; D];
    if v.iter().all(|v| v.abs() < 1e9) {
        // The common case: a 32-bit truncation is exact, and vectorizes.
        let mut t = [0i32; D];
        for d in 0..D {
            // SAFETY: |v| < 1e9 (so not NaN) fits an i32.
            t[d] = unsafe { v[d].to_int_unchecked::<i32>() };
        }
        for d in 0..D {
            base[d] = (t[d] - ((t[d] as f64) > v[d]) as i32) as i64;
        }
    } else {
        for d in 0..D {
            base[d] = floor_i64(v[d]);
        }
    }
    let mut fx = Vector::<D>::zeros();
    for d in 0..D {
        fx[d] = (xs[d] - base[d] as f64) as Real;
    }
    let mut w = [[0.0 as Real; 3]; D];
    for d in 0..D {
        let f = fx[d];
        w[d][0] = 0.5 * (1.5 - f) * (1.5 - f);
        w[d][1] = 0.75 - (f - 1.0) * (f - 1.0);
        w[d][2] = 0.5 * (f - 0.5) * (f - 0.5);
    }
    Weights { base, fx, w }
}

/// Four-lane node arithmetic for the stencil loops.
///
/// On x86-64 with f32 this is one SSE register (part of the baseline, so no `target-cpu` is needed)
/// through `core::arch`; elsewhere, and with the `f64` feature, a plain array. Written on arrays,
/// LLVM split node vectors into 2 + 1 lanes where it saw that a lane was unused, and spent more
/// instructions on shuffles than on arithmetic; an explicit vector type keeps every node one load,
/// one multiply and one add. Lane-wise IEEE operations either way: the results are the same.
mod node4 {
    #[cfg(all(target_arch = "x86_64", target_feature = "sse", not(feature = "f64")))]
    pub use sse::V4;

    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse", not(feature = "f64"))))]
    pub use portable::V4;

    #[cfg(all(target_arch = "x86_64", target_feature = "sse", not(feature = "f64")))]
    mod sse {
        use crate::frozen::grid::Node;
        use core::arch::x86_64::{
            __m128, _mm_add_ps, _mm_loadu_ps, _mm_mul_ps, _mm_set1_ps, _mm_setzero_ps,
            _mm_storeu_ps,
        };

        /// A node-sized vector in an SSE register.
        #[derive(Clone, Copy)]
        pub struct V4(__m128);

        impl V4 {
            /// All lanes zero.
            #[inline(always)]
            pub fn zero() -> Self {
                // SAFETY: the cfg above guarantees SSE.
                Self(unsafe { _mm_setzero_ps() })
            }
            /// All lanes `s`.
            #[inline(always)]
            pub fn splat(s: f32) -> Self {
                // SAFETY: the cfg above guarantees SSE.
                Self(unsafe { _mm_set1_ps(s) })
            }
            /// The lanes of `n`.
            #[inline(always)]
            pub fn load(n: &Node) -> Self {
                // SAFETY: `n` is four readable f32; the load has no alignment requirement.
                Self(unsafe { _mm_loadu_ps(n.as_ptr()) })
            }
            /// Writes the lanes to `n`.
            #[inline(always)]
            pub fn store(self, n: &mut Node) {
                // SAFETY: `n` is four writable f32; the store has no alignment requirement.
                unsafe { _mm_storeu_ps(n.as_mut_ptr(), self.0) }
            }
            /// Lane-wise sum.
            #[inline(always)]
            pub fn add(self, o: Self) -> Self {
                // SAFETY: the cfg above guarantees SSE.
                Self(unsafe { _mm_add_ps(self.0, o.0) })
            }
            /// Lane-wise product.
            #[inline(always)]
            pub fn mul(self, o: Self) -> Self {
                // SAFETY: the cfg above guarantees SSE.
                Self(unsafe { _mm_mul_ps(self.0, o.0) })
            }
            /// The lanes as an array.
            #[inline(always)]
            pub fn to_array(self) -> Node {
                let mut n = [0.0; 4];
                self.store(&mut n);
                n
            }
        }
    }

    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse", not(feature = "f64"))))]
    mod portable {
        use crate::frozen::grid::Node;
        use crate::math::Real;

        /// A node-sized vector as an array.
        #[derive(Clone, Copy)]
        pub struct V4(Node);

        impl V4 {
            /// All lanes zero.
            #[inline(always)]
            pub fn zero() -> Self {
                Self([0.0; 4])
            }
            /// All lanes `s`.
            #[inline(always)]
            pub fn splat(s: Real) -> Self {
                Self([s; 4])
            }
            /// The lanes of `n`.
            #[inline(always)]
            pub fn load(n: &Node) -> Self {
                Self(*n)
            }
            /// Writes the lanes to `n`.
            #[inline(always)]
            pub fn store(self, n: &mut Node) {
                *n = self.0;
            }
            /// Lane-wise sum.
            #[inline(always)]
            pub fn add(self, o: Self) -> Self {
                let (a, b) = (self.0, o.0);
                Self([a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]])
            }
            /// Lane-wise product.
            #[inline(always)]
            pub fn mul(self, o: Self) -> Self {
                let (a, b) = (self.0, o.0);
                Self([a[0] * b[0], a[1] * b[1], a[2] * b[2], a[3] * b[3]])
            }
            /// The lanes as an array.
            #[inline(always)]
            pub fn to_array(self) -> Node {
                self.0
            }
        }
    }

    /// `a + o·b` for a stencil offset `o` ∈ {0, 1, 2}; with the loops unrolled `o` is a constant,
    /// so the `o = 0` term (an add of ±0) and the `o = 1` product vanish, and `2·b` is `b + b`
    /// (exact). The sums are otherwise those of `a + b·o`, rounding included.
    #[inline(always)]
    pub fn add_offset(a: V4, b: V4, o: usize) -> V4 {
        match o {
            0 => a,
            1 => a.add(b),
            _ => a.add(b.add(b)),
        }
    }
}

/// Lane arrays: [`WIDTH`] particles' copies of one quantity, operated on lane by lane.
///
/// Every operation is a short loop over the lanes that LLVM turns into one SIMD instruction (four
/// f32 lanes fill an SSE register, the x86-64 baseline), so the per-particle stress runs on four
/// particles at once without target-specific code or `unsafe`.
pub(crate) mod lanes {
    use crate::math::Real;

    /// Particles per batch.
    pub const WIDTH: usize = 4;
    /// One quantity of [`WIDTH`] particles.
    pub type Lanes = [Real; WIDTH];
    /// A `D`×`D` matrix of lane arrays, `m[row][column]`.
    pub type LaneMatrix<const D: usize> = [[Lanes; D]; D];

    /// All lanes `v`.
    #[inline(always)]
    pub fn splat(v: Real) -> Lanes {
        [v; WIDTH]
    }
    /// Lane-wise `f`.
    #[inline(always)]
    pub fn map(a: Lanes, f: impl Fn(Real) -> Real) -> Lanes {
        let mut r = a;
        for i in 0..WIDTH {
            r[i] = f(a[i]);
        }
        r
    }
    /// Lane-wise `a + b`.
    #[inline(always)]
    pub fn add(a: Lanes, b: Lanes) -> Lanes {
        let mut r = a;
        for i in 0..WIDTH {
            r[i] = a[i] + b[i];
        }
        r
    }
    /// Lane-wise `a − b`.
    #[inline(always)]
    pub fn sub(a: Lanes, b: Lanes) -> Lanes {
        let mut r = a;
        for i in 0..WIDTH {
            r[i] = a[i] - b[i];
        }
        r
    }
    /// Lane-wise `a·b`.
    #[inline(always)]
    pub fn mul(a: Lanes, b: Lanes) -> Lanes {
        let mut r = a;
        for i in 0..WIDTH {
            r[i] = a[i] * b[i];
        }
        r
    }
    /// Lane-wise `a / b`.
    #[inline(always)]
    pub fn div(a: Lanes, b: Lanes) -> Lanes {
        let mut r = a;
        for i in 0..WIDTH {
            r[i] = a[i] / b[i];
        }
        r
    }
    /// Lane-wise negation.
    #[inline(always)]
    pub fn neg(a: Lanes) -> Lanes {
        let mut r = a;
        for i in 0..WIDTH {
            r[i] = -a[i];
        }
        r
    }

    /// Determinant, with the operations of [`crate::math::det`].
    #[inline(always)]
    pub fn det<const D: usize>(m: &LaneMatrix<D>) -> Lanes {
        let e = |r: usize, c: usize| m[r][c];
        match D {
            2 => sub(mul(e(0, 0), e(1, 1)), mul(e(0, 1), e(1, 0))),
            _ => add(
                sub(
                    mul(e(0, 0), sub(mul(e(1, 1), e(2, 2)), mul(e(1, 2), e(2, 1)))),
                    mul(e(0, 1), sub(mul(e(1, 0), e(2, 2)), mul(e(1, 2), e(2, 0)))),
                ),
                mul(e(0, 2), sub(mul(e(1, 0), e(2, 1)), mul(e(1, 1), e(2, 0)))),
            ),
        }
    }

    /// Cofactor matrix, with the operations of [`crate::math::cofactor`].
    #[inline(always)]
    pub fn cofactor<const D: usize>(m: &LaneMatrix<D>) -> LaneMatrix<D> {
        let mut out = *m;
        for i in 0..D {
            for j in 0..D {
                out[i][j] = if D == 2 {
                    let v = m[1 - i][1 - j];
                    if i == j {
                        v
                    } else {
                        neg(v)
                    }
                } else {
                    let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
                    let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
                    sub(mul(m[i1][j1], m[i2][j2]), mul(m[i1][j2], m[i2][j1]))
                };
            }
        }
        out
    }
}

/// Per-step constants shared by the three phases.
pub(crate) struct StepContext<'a, const D: usize> {
    pub dx: Real,
    pub inv_dx: f64,
    pub dt: Real,
    /// The applied field divided by μ0, A/m.
    pub b_over_mu0: Vector<D>,
    pub gravity: Vector<D>,
    pub damping: Real,
    pub boundary: Boundary,
    pub domain_nodes: [i64; D],
    pub fixed_regions: &'a [([f64; D], [f64; D])],
    pub step: u64,
    pub time: f64,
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

/// Number of stencil nodes along the third (padded) axis: 3 in 3D, 1 in 2D.
#[inline(always)]
const fn third_axis_len(d: usize) -> usize {
    if d == 3 {
        3
    } else {
        1
    }
}

/// The strides of the stencil's first two axes. The last axis is contiguous, so in 2D the second
/// stride is the constant 1 (which saves the loops a register per row).
#[inline(always)]
fn stencil_strides<const D: usize>(grid: &Grid<D>) -> (usize, usize) {
    debug_assert!(grid.strides[D - 1] == 1 || grid.is_empty());
    if D == 2 {
        (grid.strides[0], 1)
    } else {
        (grid.strides[0], grid.strides[1])
    }
}

/// The nodes of the stencil whose base node has linear index `origin`, as one slice running from
/// the base node to the stencil's last node (offset `2·s0 + 2·s1 + nk − 1`).
///
/// Checking the whole stencil once here is what lets the unrolled loops below index it without a
/// check per node (see the `SAFETY` notes there). Panics if the stencil leaves the grid, which
/// the fitted grid rules out.
#[inline(always)]
fn stencil_block(nodes: &[Node], origin: usize, span: usize) -> &[Node] {
    &nodes[origin..origin + span]
}

/// Mutable [`stencil_block`].
#[inline(always)]
fn stencil_block_mut(nodes: &mut [Node], origin: usize, span: usize) -> &mut [Node] {
    &mut nodes[origin..origin + span]
}

/// Particle-to-grid: scatters mass and momentum (including the stress impulse) to the grid.
///
/// Two passes: [`particle_momenta`] evaluates the stress and the affine momentum of every particle
/// into the grid's scratch buffer, then [`scatter`] adds them to the stencil nodes. Split, each
/// loop keeps its working set in registers (the fused loop spilled), and each can be profiled.
pub(crate) fn particle_to_grid<const D: usize>(
    ctx: &StepContext<'_, D>,
    particles: &ParticleSet<D>,
    materials: &[Material],
    grid: &mut Grid<D>,
) -> Result<(), SimError> {
    let n = particles.len();
    if !grid.weights_valid || grid.weights.len() != n {
        // First step (or after a restore): no grid-to-particle has left the weights yet.
        grid.weights.clear();
        grid.weights
            .extend(particles.x.iter().map(|x| weights(x, ctx.inv_dx)));
        grid.weights_valid = true;
    }
    // Chunks of particles: the momenta of a chunk are scattered while they are still in L1.
    let mut momenta = std::mem::take(&mut grid.momenta);
    momenta.resize(MOMENTUM_CHUNK, [[0.0; 4]; 4]);
    let mut result = Ok(());
    for start in (0..n).step_by(MOMENTUM_CHUNK) {
        let range = start..n.min(start + MOMENTUM_CHUNK);
        let out = &mut momenta[..range.len()];
        result = particle_momenta(ctx, particles, materials, &grid.weights, range.clone(), out);
        if result.is_err() {
            break;
        }
        scatter(out, range, grid);
    }
    grid.momenta = momenta;
    result
}

/// Particles per chunk of particle-to-grid (a multiple of [`lanes::WIDTH`]).
const MOMENTUM_CHUNK: usize = 64;

/// The four node-sized vectors a particle scatters: `[q, c0, c1, c2]`, where the node at stencil
/// offset o receives w·(q + o₀·c0 + o₁·c1 + o₂·c2) (c2 = 0 in 2D). Lane 3 of q is the mass.
pub type ParticleMomentum = [Node; 4];

/// Stress and affine momentum of each particle (the first half of particle-to-grid).
///
/// Neo-Hookean particles go [`lanes::WIDTH`] at a time through the lane form of the law (a last,
/// partial batch repeats its last particle in the spare lanes and discards them); a batch with
/// another law or an inverted particle takes the scalar path, which also reports the error.
#[inline(never)]
fn particle_momenta<const D: usize>(
    ctx: &StepContext<'_, D>,
    particles: &ParticleSet<D>,
    materials: &[Material],
    wts: &[Weights<D>],
    range: std::ops::Range<usize>,
    out: &mut [ParticleMomentum],
) -> Result<(), SimError> {
    use lanes::{LaneMatrix, WIDTH};
    let stress_scale = -4.0 / (ctx.dx * ctx.dx) * ctx.dt;
    let n = range.end;
    let (wts, vs, cs, fs) = (
        &wts[..n],
        &particles.v[..n],
        &particles.c[..n],
        &particles.f[..n],
    );
    let (masses, volumes, rem, mat) = (
        &particles.mass[..n],
        &particles.volume[..n],
        &particles.remanence[..n],
        &particles.material[..n],
    );
    let first = range.start;
    let out = &mut out[..n - first];
    let bm = ctx.b_over_mu0;
    let mut p = first;
    while p < n {
        let used = (n - p).min(WIDTH);
        let idx: [usize; WIDTH] = std::array::from_fn(|l| p + l.min(used - 1));
        let mut g = lanes::splat(0.0);
        let mut k = lanes::splat(0.0);
        let mut neo = true;
        for l in 0..WIDTH {
            match &materials[mat[idx[l]] as usize] {
                Material::NeoHookean(m) => {
                    g[l] = m.shear_modulus as Real;
                    k[l] = m.bulk_modulus as Real;
                }
                _ => neo = false,
            }
        }
        let zero = lanes::splat(0.0);
        let mut f: LaneMatrix<D> = [[zero; D]; D];
        for r in 0..D {
            for c in 0..D {
                for l in 0..WIDTH {
                    f[r][c][l] = fs[idx[l]][(r, c)];
                }
            }
        }
        let j = lanes::det(&f);
        if !neo || !j.iter().all(|&j| j > 0.0) {
            for q in p..p + used {
                out[q - first] = particle_momentum(ctx, particles, materials, &wts[q], q)?;
            }
            p += used;
            continue;
        }
        let pe = NeoHookean::first_piola_lanes::<D, WIDTH>(g, k, &f, j);
        let mut br = [zero; D];
        let mut v = [zero; D];
        let mut fxdx = [zero; D];
        let mut mass = zero;
        let mut vscale = zero;
        for l in 0..WIDTH {
            let i = idx[l];
            for d in 0..D {
                br[d][l] = rem[i][d];
                v[d][l] = vs[i][d];
                fxdx[d][l] = wts[i].fx[d] * ctx.dx;
            }
            mass[l] = masses[i];
            vscale[l] = stress_scale * volumes[i];
        }
        // F·B̃_r, then A = (P·Fᵀ − (B/μ0) ⊗ (F·B̃_r))·(scale·V) + m·C.
        let mut fbr = [zero; D];
        for r in 0..D {
            let mut s = lanes::mul(f[r][0], br[0]);
            for m in 1..D {
                s = lanes::add(s, lanes::mul(f[r][m], br[m]));
            }
            fbr[r] = s;
        }
        let mut affine: LaneMatrix<D> = [[zero; D]; D];
        for r in 0..D {
            for c in 0..D {
                let mut s = lanes::mul(pe[r][0], f[c][0]);
                for m in 1..D {
                    s = lanes::add(s, lanes::mul(pe[r][m], f[c][m]));
                }
                let s = lanes::add(s, lanes::neg(lanes::mul(lanes::splat(bm[r]), fbr[c])));
                let mut cc = zero;
                for l in 0..WIDTH {
                    cc[l] = cs[idx[l]][(r, c)];
                }
                affine[r][c] = lanes::add(lanes::mul(s, vscale), lanes::mul(cc, mass));
            }
        }
        // q = m·v − A·(fx·dx); column d of A times dx.
        let mut q = [zero; D];
        for r in 0..D {
            let mut s = lanes::mul(affine[r][0], fxdx[0]);
            for c in 1..D {
                s = lanes::add(s, lanes::mul(affine[r][c], fxdx[c]));
            }
            q[r] = lanes::sub(lanes::mul(v[r], mass), s);
        }
        let dx = lanes::splat(ctx.dx);
        let mut col = [[zero; D]; D];
        for c in 0..D {
            for r in 0..D {
                col[c][r] = lanes::mul(affine[r][c], dx);
            }
        }
        for l in 0..used {
            let mut m = [[0.0; 4]; 4];
            for d in 0..D {
                m[0][d] = q[d][l];
                m[1][d] = col[0][d][l];
                m[2][d] = col[1][d][l];
                if D == 3 {
                    m[3][d] = col[D - 1][d][l];
                }
            }
            m[0][MASS] = mass[l];
            out[p - first + l] = m;
        }
        p += used;
    }
    Ok(())
}

/// [`particle_momenta`] of one particle, through the material's scalar law.
#[inline(never)]
#[allow(clippy::neg_cmp_op_on_partial_ord)] // a NaN determinant must take the error path
fn particle_momentum<const D: usize>(
    ctx: &StepContext<'_, D>,
    particles: &ParticleSet<D>,
    materials: &[Material],
    wts: &Weights<D>,
    p: usize,
) -> Result<ParticleMomentum, SimError> {
    let stress_scale = -4.0 / (ctx.dx * ctx.dx) * ctx.dt;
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
    let fx = wts.fx;
    // A node at offset o receives w·(m·v + A·(o − fx)·dx): fold the −fx part into the
    // particle's momentum once, and add dx·o_d·A[:, d] axis by axis inside the loop nest.
    let q = pad4(&(particles.v[p] * mass - affine * (fx * ctx.dx)), mass);
    let c0 = pad4(&(affine.column(0) * ctx.dx), 0.0);
    let c1 = pad4(&(affine.column(1) * ctx.dx), 0.0);
    let c2 = if D == 3 {
        pad4(&(affine.column(D - 1) * ctx.dx), 0.0)
    } else {
        [0.0; 4]
    };
    Ok([q, c0, c1, c2])
}

/// Adds each particle's momentum and mass to its stencil nodes (the second half of P2G).
#[inline(never)]
fn scatter<const D: usize>(
    momenta: &[ParticleMomentum],
    range: std::ops::Range<usize>,
    grid: &mut Grid<D>,
) {
    let nk = third_axis_len(D);
    let (s0, s1) = stencil_strides(grid);
    let span = 2 * s0 + 2 * s1 + nk;
    let count = grid.len();
    let nodes = &mut grid.nodes[..count];
    let n = range.len();
    let (all_wts, momenta) = (&grid.weights[range], &momenta[..n]);
    for p in 0..n {
        let wts = &all_wts[p];
        let [q, c0, c1, c2] = momenta[p].map(|v| V4::load(&v));
        let wk = third_axis_weights(&wts.w);
        let block = stencil_block_mut(nodes, grid_index(&wts.base, &grid.lo, &grid.strides), span);
        for i in 0..3 {
            let wi = wts.w[0][i];
            let vi = add_offset(q, c0, i);
            for jj in 0..3 {
                let wij = wi * wts.w[1][jj];
                let vij = add_offset(vi, c1, jj);
                for k in 0..nk {
                    let val = add_offset(vij, c2, k);
                    let w = if D == 3 { wij * wk[k] } else { wij };
                    let at = i * s0 + jj * s1 + k;
                    debug_assert!(at < block.len());
                    // SAFETY: at ≤ 2·s0 + 2·s1 + nk − 1 = span − 1 < block.len() = span.
                    let node = unsafe { block.get_unchecked_mut(at) };
                    V4::load(node).add(val.mul(V4::splat(w))).store(node);
                }
            }
        }
    }
}

/// Linear index of global node `g` in a block starting at `lo` with `strides`, as
/// [`Grid::index`] (repeated here so the borrow of the nodes and of the layout can be split).
#[inline(always)]
fn grid_index<const D: usize>(g: &[i64; D], lo: &[i64; D], strides: &[usize; D]) -> usize {
    let mut i = 0usize;
    for d in 0..D {
        i += (g[d] - lo[d]) as usize * strides[d];
    }
    i
}

/// Grid update: momentum to velocity, damping, gravity, fixed regions and wall rules.
pub(crate) fn update_grid<const D: usize>(ctx: &StepContext<'_, D>, grid: &mut Grid<D>) {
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
#[inline(never)]
pub(crate) fn grid_to_particle<const D: usize>(
    ctx: &StepContext<'_, D>,
    particles: &mut ParticleSet<D>,
    grid: &mut Grid<D>,
) -> Result<([i64; D], [i64; D]), SimError> {
    let nk = third_axis_len(D);
    let (s0, s1) = stencil_strides(grid);
    let span = 2 * s0 + 2 * s1 + nk;
    let count = grid.len();
    let (lo_g, strides) = (grid.lo, grid.strides);
    // Until this pass completes, the weights are partly those of the new positions.
    grid.weights_valid = false;
    let Grid {
        nodes,
        weights: all_wts,
        ..
    } = grid;
    let nodes = &nodes[..count];
    let c_scale = 4.0 / (ctx.dx * ctx.dx);
    let mut lo = [i64::MAX; D];
    let mut hi = [i64::MIN; D];
    let dt = ctx.dt;
    let n = particles.len();
    let ParticleSet {
        x: xs,
        v: vs,
        c: cs,
        f: fs,
        f_lo: flo,
        fixed,
        ..
    } = particles;
    let (xs, vs, cs, fs, flo, fixed) = (
        &mut xs[..n],
        &mut vs[..n],
        &mut cs[..n],
        &mut fs[..n],
        &mut flo[..n],
        &fixed[..n],
    );
    let all_wts = &mut all_wts[..n];
    for p in 0..n {
        let wts = all_wts[p];
        let wk = third_axis_weights(&wts.w);
        let block = stencil_block(nodes, grid_index(&wts.base, &lo_g, &strides), span);
        // v_p = Σ w·v_i, and t_d = Σ w·v_i·o_d per axis, summed inside out so each node costs one
        // product and two sums; then B = Σ w·v_i·(o − fx)ᵀ·dx = dx·(t_d − v_p·fx_d) column by column.
        // The o = 0 terms of t_d add nothing and are left out (see `add_offset4`).
        let mut vp = V4::zero();
        let mut t = [V4::zero(); 3];
        for i in 0..3 {
            let mut si = V4::zero();
            for jj in 0..3 {
                let wij = wts.w[0][i] * wts.w[1][jj];
                let mut sij = V4::zero();
                for k in 0..nk {
                    let at = i * s0 + jj * s1 + k;
                    debug_assert!(at < block.len());
                    // SAFETY: at ≤ 2·s0 + 2·s1 + nk − 1 = span − 1 < block.len() = span.
                    let node = V4::load(unsafe { block.get_unchecked(at) });
                    let w = if D == 3 { wij * wk[k] } else { wij };
                    let wv = node.mul(V4::splat(w));
                    sij = if k == 0 { wv } else { sij.add(wv) };
                    if D == 3 {
                        t[2] = add_offset(t[2], wv, k);
                    }
                }
                si = if jj == 0 { sij } else { si.add(sij) };
                t[1] = add_offset(t[1], sij, jj);
            }
            vp = if i == 0 { si } else { vp.add(si) };
            t[0] = add_offset(t[0], si, i);
        }
        let vp = vp.to_array();
        let t = t.map(V4::to_array);
        let vp = Vector::<D>::from_fn(|d, _| vp[d]);
        let mut b = Matrix::<D>::zeros();
        for d in 0..D {
            for r in 0..D {
                b[(r, d)] = (t[d][r] - vp[r] * wts.fx[d]) * ctx.dx;
            }
        }
        if fixed[p] {
            vs[p] = Vector::zeros();
            cs[p] = Matrix::zeros();
        } else {
            let c = b * c_scale;
            // F ← F + (dt·C)·F as a compensated sum (Fast2Sum, entry by entry): `f` becomes the
            // rounded sum and `f_lo` keeps what the rounding lost, so an increment below half an
            // ulp of F accumulates instead of vanishing (see `ParticleSet::f_lo`). Exact when
            // |f| ≥ |increment| entrywise; otherwise (a large step of a small entry) the
            // remainder is merely rounded, as a plain sum would be.
            let f = fs[p];
            let inc = (c * dt) * f;
            let (mut s, mut lo) = (f, flo[p]);
            // Element by element over the D² entries (one SSE register in 2D).
            for k in 0..D * D {
                let y = inc[k] + lo[k];
                s[k] = f[k] + y;
                lo[k] = y - (s[k] - f[k]);
            }
            fs[p] = s;
            flo[p] = lo;
            cs[p] = c;
            vs[p] = vp;
            let x = &mut xs[p];
            for d in 0..D {
                x[d] += (dt * vp[d]) as f64;
            }
        }
        let x = &xs[p];
        if !x.iter().all(|c| c.is_finite()) || !vp.iter().all(|c| c.is_finite()) {
            return Err(SimError::NonFinite {
                step: ctx.step,
                time: ctx.time,
                particle: p,
                quantity: "velocity",
            });
        }
        let next = weights(x, ctx.inv_dx);
        let base = next.base;
        all_wts[p] = next;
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
    grid.weights_valid = true;
    Ok((lo, hi))
}
