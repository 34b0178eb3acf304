//! The three phases of one MLS-MPM step: particle-to-grid, grid update, grid-to-particle.
//!
//! Quadratic B-spline weights, APIC affine velocities, and the MLS-MPM force (Hu et al. 2018): the
//! stress enters the particle's affine momentum as A = −(4/dx²)·dt·V·P·Fᵀ + m·C, so a node at offset
//! d = x_i − x_p receives w·(m·v + A·d).

// The stencil loops index several per-axis arrays with one axis or offset variable.
#![allow(clippy::needless_range_loop)]

use crate::boundary::Boundary;
use crate::constitutive::hard_magnetic;
use crate::constitutive::{ConstitutiveModel, Material, NeoHookean};
use crate::error::SimError;
use crate::grid::{node_vector, Grid, Node, MASS};
use crate::math::{det, Matrix, Position, Real, Vector};
use crate::particles::ParticleSet;
use crate::team::Team;
use node4::{add_offset, splat_lane, V4};

#[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
mod finish8;
pub(crate) mod flip;
#[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
mod gather8;
#[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
mod momenta8;

/// Quadratic B-spline weights of one particle.
///
/// `repr(C)`, the weights first: the lane forms (`gather8`, `finish8`) write a particle's weights
/// and fx as one run of f32 (8 in 2D, 12 in 3D), then its base.
#[derive(Debug, Clone, Copy)]
#[repr(C)]
pub struct Weights<const D: usize> {
    /// Weight of stencil node 0, 1, 2 on each axis.
    pub w: [[Real; 3]; D],
    /// Position relative to the base node, in cells (in [0.5, 1.5)).
    pub fx: Vector<D>,
    /// Global index of the stencil's first node on each axis: ⌊x/dx − 0.5⌋.
    pub base: [i64; D],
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
    weights_in_range(x, inv_dx).0
}

/// [`weights`], and whether |x/dx − 0.5| < 10⁹ on every axis, which implies a finite `x` (so that
/// grid-to-particle need not test it again).
///
/// Written lane by lane on arrays of four (the axes, padded: in 3D one AVX register of f64, then
/// one SSE register of f32), so that every step below is one SIMD instruction for all axes rather
/// than the scalar code and lane shuffles LLVM made of per-axis arrays of three. Each lane does the
/// operations of the scalar formulas in the same order, so the results are the same bits.
#[inline(always)]
fn weights_in_range<const D: usize>(x: &Position<D>, inv_dx: f64) -> (Weights<D>, bool) {
    // The f64 lanes worked on: the axes, and in 3D a fourth, unused one, to fill an AVX register.
    let n = if D == 3 { 4 } else { D };
    let mut xs = [0.0f64; 4];
    let mut v = [0.0f64; 4];
    for d in 0..n {
        xs[d] = (if d < D { x[d] } else { 0.0 }) * inv_dx;
        v[d] = xs[d] - 0.5;
    }
    // Every lane tested, without a branch per axis.
    let mut in_range = true;
    for d in 0..n {
        in_range &= v[d].abs() < 1e9;
    }
    // ⌊v⌋ per lane, as an f64 (exact: an integer below 2⁵³) and as the base index.
    let mut fl = [0.0f64; 4];
    let mut base = [0i64; D];
    if in_range {
        // The common case: a 32-bit truncation is exact, and vectorizes.
        for d in 0..n {
            // SAFETY: |v| < 1e9 (so not NaN) fits an i32.
            let t = unsafe { v[d].to_int_unchecked::<i32>() } as f64;
            fl[d] = if t > v[d] { t - 1.0 } else { t };
        }
        for d in 0..D {
            // SAFETY: ⌊v⌋ with |v| < 1e9 fits an i32.
            base[d] = unsafe { fl[d].to_int_unchecked::<i32>() } as i64;
        }
    } else {
        for d in 0..D {
            base[d] = floor_i64(v[d]);
            fl[d] = base[d] as f64;
        }
    }
    let mut f = [0.0 as Real; 4];
    for d in 0..4 {
        f[d] = (xs[d] - fl[d]) as Real;
    }
    // The three weights of every axis at once (lanes beyond D are discarded).
    let (mut w0, mut w1, mut w2) = ([0.0 as Real; 4], [0.0 as Real; 4], [0.0 as Real; 4]);
    for d in 0..4 {
        let f = f[d];
        w0[d] = 0.5 * (1.5 - f) * (1.5 - f);
        w1[d] = 0.75 - (f - 1.0) * (f - 1.0);
        w2[d] = 0.5 * (f - 0.5) * (f - 0.5);
    }
    let fx = Vector::<D>::from_fn(|d, _| f[d]);
    let w = std::array::from_fn(|d| [w0[d], w1[d], w2[d]]);
    (Weights { base, fx, w }, in_range)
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
        use crate::grid::Node;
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
            /// Bit l set where lane l is finite: one mask, compare and move for all lanes.
            #[inline(always)]
            pub fn finite_lanes(self) -> i32 {
                use core::arch::x86_64::{
                    _mm_and_ps, _mm_castsi128_ps, _mm_cmplt_ps, _mm_movemask_ps, _mm_set1_epi32,
                };
                // SAFETY: the cfg above guarantees SSE (and SSE2, part of x86-64).
                unsafe {
                    let abs = _mm_and_ps(self.0, _mm_castsi128_ps(_mm_set1_epi32(0x7fff_ffff)));
                    // |v| < ∞ is false for ±∞ and for NaN.
                    _mm_movemask_ps(_mm_cmplt_ps(abs, _mm_set1_ps(f32::INFINITY)))
                }
            }
            /// All lanes equal to lane `K / 85` of `self` (`K` as the SSE shuffle's immediate).
            #[inline(always)]
            pub fn lane<const K: i32>(self) -> Self {
                use core::arch::x86_64::_mm_shuffle_ps;
                // SAFETY: the cfg above guarantees SSE.
                Self(unsafe { _mm_shuffle_ps::<K>(self.0, self.0) })
            }
            /// Lanes 0 and 1 of `self`, twice: (a, b, a, b).
            #[inline(always)]
            pub fn low_pair_twice(self) -> Self {
                use core::arch::x86_64::_mm_movelh_ps;
                // SAFETY: the cfg above guarantees SSE.
                Self(unsafe { _mm_movelh_ps(self.0, self.0) })
            }
            /// `i`, unchanged, but only once `self` is computed: an empty `asm!` that LLVM must
            /// treat as a function of both (see `velocity_and_gradient`).
            #[inline(always)]
            pub fn then(self, mut i: usize) -> usize {
                // SAFETY: an empty instruction sequence; it reads the register and returns `i`.
                unsafe {
                    core::arch::asm!("/* {0} {1} */", inout(reg) i, in(xmm_reg) self.0,
                        options(pure, nomem, nostack, preserves_flags));
                }
                i
            }
            /// The SSE register, for the 8-lane scatter (`wide`).
            #[inline(always)]
            pub fn raw(self) -> __m128 {
                self.0
            }
        }
    }

    #[cfg(not(all(target_arch = "x86_64", target_feature = "sse", not(feature = "f64"))))]
    mod portable {
        use crate::grid::Node;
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
            /// All lanes equal to lane `K / 85` of `self` (`K` as the SSE shuffle's immediate).
            #[inline(always)]
            pub fn lane<const K: i32>(self) -> Self {
                Self([self.0[(K / 85) as usize]; 4])
            }
            /// Bit l set where lane l is finite.
            #[inline(always)]
            pub fn finite_lanes(self) -> i32 {
                let mut m = 0;
                for l in 0..4 {
                    m |= (self.0[l].is_finite() as i32) << l;
                }
                m
            }
            /// Lanes 0 and 1 of `self`, twice: (a, b, a, b).
            #[inline(always)]
            pub fn low_pair_twice(self) -> Self {
                Self([self.0[0], self.0[1], self.0[0], self.0[1]])
            }
            /// `i` (the ordering hint of the SSE form has no portable equivalent).
            #[inline(always)]
            pub fn then(self, i: usize) -> usize {
                i
            }
        }
    }

    /// All lanes equal to lane `i` ∈ {0, 1, 2} of `v` (a stencil offset: with the loops unrolled
    /// `i` is a constant, so this is one shuffle).
    #[inline(always)]
    pub fn splat_lane(v: V4, i: usize) -> V4 {
        match i {
            0 => v.lane::<0>(),
            1 => v.lane::<85>(),
            _ => v.lane::<170>(),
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

/// The 3D scatter two nodes per instruction (AVX, 8 f32 lanes), for the AVX2 variants.
///
/// The last axis is contiguous, so stencil nodes k = 0 and 1 of a row are one 32-byte load and
/// store; node 2 stays a 16-byte one. (The same for the gather gave no fewer instructions: there
/// LLVM already folds each node's load into its multiply; measured, not kept.) Every lane gets exactly the operations of the 4-lane code (the same
/// products w_ij·w_k, the same sums in the same order, no fused multiply-add), so the results
/// are the same bits (tested by `the_wide_instruction_set_gives_the_baseline_bits`); only the
/// instruction count falls.
mod wide {
    use super::{Simd, V4};
    use crate::grid::Node;
    use crate::math::Real;

    /// True where the 8-lane stencil applies: 3D, f32, and a CPU with AVX2 (`simd`).
    #[inline(always)]
    pub fn usable<const D: usize>(simd: Simd) -> bool {
        cfg!(all(target_arch = "x86_64", not(feature = "f64"))) && D == 3 && simd == Simd::Avx2
    }

    /// Adds one stencil plane of a particle's scatter to `plane` (3 rows of 3 nodes, rows `s1`
    /// apart): node (jj, k) receives w_i·w1[jj]·wk[k]·(vi + jj·c1 + k·c2), as in `scatter_body`.
    ///
    /// # Safety
    /// The CPU must have AVX (`usable` true), and `plane` at least `2·s1 + 3` nodes.
    #[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn scatter_plane(
        plane: &mut [Node],
        s1: usize,
        wi: Real,
        w1: &[Real; 3],
        wk: &[Real; 3],
        vi: V4,
        c1: V4,
        c2: V4,
    ) {
        use super::add_offset;
        use core::arch::x86_64::*;
        assert!(plane.len() >= 2 * s1 + 3);
        let c2r = c2.raw();
        let c2x2 = _mm_add_ps(c2r, c2r);
        let wk01 = _mm256_set_m128(_mm_set1_ps(wk[1]), _mm_set1_ps(wk[0]));
        let wk2 = _mm_set1_ps(wk[2]);
        for jj in 0..3 {
            let wij = wi * w1[jj];
            let vij = add_offset(vi, c1, jj).raw();
            // k = 0: vij; k = 1: vij + c2; k = 2: vij + (c2 + c2), as `add_offset`.
            let val01 = _mm256_set_m128(_mm_add_ps(vij, c2r), vij);
            let val2 = _mm_add_ps(vij, c2x2);
            // One broadcast of w_ij for both products.
            let bw = _mm256_set1_ps(wij);
            let w01 = _mm256_mul_ps(bw, wk01);
            let w2 = _mm_mul_ps(_mm256_castps256_ps128(bw), wk2);
            // SAFETY: nodes jj·s1 .. jj·s1 + 3 lie in `plane` (asserted above); a node is 4 f32.
            let at = plane.as_mut_ptr().add(jj * s1) as *mut f32;
            let n01 = _mm256_loadu_ps(at);
            _mm256_storeu_ps(at, _mm256_add_ps(n01, _mm256_mul_ps(val01, w01)));
            let n2 = _mm_loadu_ps(at.add(8));
            _mm_storeu_ps(at.add(8), _mm_add_ps(n2, _mm_mul_ps(val2, w2)));
        }
    }

    /// Never called (`usable` is false without x86-64 and f32).
    #[cfg(not(all(target_arch = "x86_64", not(feature = "f64"))))]
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn scatter_plane(
        _: &mut [Node],
        _: usize,
        _: Real,
        _: &[Real; 3],
        _: &[Real; 3],
        _: V4,
        _: V4,
        _: V4,
    ) {
        unreachable!("the 8-lane stencil needs x86-64 and f32")
    }
}

/// Lane arrays: [`lanes::WIDTH`] particles' copies of one quantity, operated on lane by lane.
///
/// Every operation is a short loop over the lanes that LLVM turns into SIMD instructions, so the
/// per-particle stress runs on [`lanes::WIDTH`] particles at once without target-specific code or `unsafe`.
/// Eight f32 lanes fill an AVX register (one instruction per operation on the AVX2 path, two on the
/// SSE2 baseline). Each lane does its own particle's operations and the batches are fixed by
/// particle index, so the width changes no result for a body of neo-Hookean particles; a batch that
/// holds another law takes the scalar form of every law for all its particles (the same law, to
/// round-off), so in a body of mixed laws the width decides which particles round which way.
pub(crate) mod lanes {
    use crate::math::Real;

    /// Particles per batch.
    pub const WIDTH: usize = 8;
    /// One quantity of [`WIDTH`] particles.
    pub type Lanes<const W: usize = WIDTH> = [Real; W];
    /// A `D`×`D` matrix of lane arrays, `m[row][column]`.
    pub type LaneMatrix<const D: usize, const W: usize = WIDTH> = [[Lanes<W>; D]; D];

    /// All lanes `v`.
    #[inline(always)]
    pub fn splat<const W: usize>(v: Real) -> Lanes<W> {
        [v; W]
    }
    /// Lane-wise `f`.
    #[inline(always)]
    pub fn map<const W: usize>(a: Lanes<W>, f: impl Fn(Real) -> Real) -> Lanes<W> {
        let mut r = a;
        for i in 0..W {
            r[i] = f(a[i]);
        }
        r
    }
    /// Lane-wise `a + b`.
    #[inline(always)]
    pub fn add<const W: usize>(a: Lanes<W>, b: Lanes<W>) -> Lanes<W> {
        let mut r = a;
        for i in 0..W {
            r[i] = a[i] + b[i];
        }
        r
    }
    /// Lane-wise `a − b`.
    #[inline(always)]
    pub fn sub<const W: usize>(a: Lanes<W>, b: Lanes<W>) -> Lanes<W> {
        let mut r = a;
        for i in 0..W {
            r[i] = a[i] - b[i];
        }
        r
    }
    /// Lane-wise `a·b`.
    #[inline(always)]
    pub fn mul<const W: usize>(a: Lanes<W>, b: Lanes<W>) -> Lanes<W> {
        let mut r = a;
        for i in 0..W {
            r[i] = a[i] * b[i];
        }
        r
    }
    /// Lane-wise `a / b`.
    #[inline(always)]
    pub fn div<const W: usize>(a: Lanes<W>, b: Lanes<W>) -> Lanes<W> {
        let mut r = a;
        for i in 0..W {
            r[i] = a[i] / b[i];
        }
        r
    }
    /// Lane-wise negation.
    #[inline(always)]
    pub fn neg<const W: usize>(a: Lanes<W>) -> Lanes<W> {
        let mut r = a;
        for i in 0..W {
            r[i] = -a[i];
        }
        r
    }

    /// Determinant, with the operations of [`crate::math::det`].
    #[inline(always)]
    pub fn det<const D: usize, const W: usize>(m: &LaneMatrix<D, W>) -> Lanes<W> {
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
    pub fn cofactor<const D: usize, const W: usize>(m: &LaneMatrix<D, W>) -> LaneMatrix<D, W> {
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

/// Which instruction set the hot loops of the step are compiled for.
///
/// The same source is compiled twice: for the x86-64 baseline (SSE2) and, on x86-64, for AVX2 with
/// FMA, chosen at run time from what the CPU reports. Rust never contracts a multiply and an add
/// into a fused multiply-add on its own, and every operation is the same IEEE operation in either
/// encoding, so both give the same bits (tested); AVX2 only lets LLVM use three-operand forms,
/// wider shuffles and fewer moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Simd {
    /// SSE2, the x86-64 baseline (or whatever the target has elsewhere).
    Baseline,
    /// AVX2 and FMA (x86-64 only).
    Avx2,
}

impl Simd {
    /// The widest level this CPU supports.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                return Simd::Avx2;
            }
        }
        Simd::Baseline
    }

    /// True when this CPU can run `self`.
    pub fn available(self) -> bool {
        self == Simd::Baseline || Simd::detect() == Simd::Avx2
    }
}

/// Defines `$name(simd, args…)`, which runs `$body(args…)` compiled for the baseline or, where
/// `simd` says so, for AVX2 + FMA. `$body` must be `#[inline(always)]`, so that each variant gets
/// its own copy compiled with its own target features.
macro_rules! simd_variants {
    ($(#[$doc:meta])* fn $name:ident / $avx2:ident = $body:ident<$(const $c:ident: usize),*>($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)?) => {
        $(#[$doc])*
        #[inline(never)]
        // The instruction set comes on top of the body's own arguments.
        #[allow(clippy::too_many_arguments)]
        fn $name<$(const $c: usize),*>(simd: Simd, $($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            if simd == Simd::Avx2 {
                // SAFETY: `Simd::Avx2` is only selected where `Simd::detect` found AVX2 and FMA.
                return unsafe { $avx2($($arg),*) };
            }
            let _ = simd;
            $body($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        #[inline(never)]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $avx2<$(const $c: usize),*>($($arg: $ty),*) $(-> $ret)? {
            $body($($arg),*)
        }
    };
}

simd_variants! {
    /// [`particle_momenta_body`] for the chosen instruction set.
    fn particle_momenta / particle_momenta_avx2 = particle_momenta_body<const D: usize>(
        ctx: &StepContext<'_, D>,
        particles: &ParticleSet<D>,
        materials: &[Material],
        wts: &[Weights<D>],
        range: std::ops::Range<usize>,
        out: &mut [ParticleMomentum],
    ) -> Result<(), SimError>
}

simd_variants! {
    /// [`scatter_body`] for the chosen instruction set.
    fn scatter / scatter_avx2 = scatter_body<const D: usize>(
        momenta: &[ParticleMomentum],
        range: std::ops::Range<usize>,
        grid: &mut Grid<D>,
        wide: bool,
    )
}

simd_variants! {
    /// [`scatter_planes_body`] for the chosen instruction set.
    fn scatter_planes / scatter_planes_avx2 = scatter_planes_body<const D: usize>(
        momenta: &[ParticleMomentum],
        wts: &[Weights<D>],
        lo: &[i64; D],
        strides: &[usize; D],
        nodes: &mut [Node],
        planes: std::ops::Range<i64>,
        wide: bool,
    )
}

simd_variants! {
    /// [`gather_chunk_body`] for the chosen instruction set.
    fn gather_chunk / gather_chunk_avx2 = gather_chunk_body<const D: usize>(
        ctx: &StepContext<'_, D>,
        nodes: &[Node],
        lo_g: &[i64; D],
        strides: &[usize; D],
        chunk: GatherChunk<'_, D>,
    ) -> Result<Bounds<D>, SimError>
}

simd_variants! {
    /// [`gather_chunk_options_body`] for the chosen instruction set.
    fn gather_chunk_options / gather_chunk_options_avx2 = gather_chunk_options_body<const D: usize>(
        ctx: &StepContext<'_, D>,
        nodes: &[Node],
        lo_g: &[i64; D],
        strides: &[usize; D],
        chunk: GatherChunk<'_, D>,
        flip: Option<FlipGather<'_>>,
    ) -> Result<Bounds<D>, SimError>
}

/// The FLIP part of grid-to-particle ([`crate::SimParams::flip`] > 0, see `flip`): the fraction
/// α of the particle's own velocity kept, and each node's velocity increment over the grid update.
#[derive(Clone, Copy)]
pub(crate) struct FlipGather<'a> {
    pub alpha: Real,
    pub increments: &'a [Node],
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
    /// A symmetry plane across the first axis at `k·dx/2`, as `k`: node i is the mirror image
    /// of node k − i (see [`fold_mirror`]).
    pub mirror: Option<i64>,
    /// The instruction set of the hot loops.
    pub simd: Simd,
    pub step: u64,
    pub time: f64,
    /// F from the shape functions' velocity gradient instead of C ([`crate::SimParams`]).
    pub f_from_shape_gradient: bool,
    /// The material's viscosity η in Pa·s ([`crate::SimParams::viscosity`]).
    pub viscosity: Real,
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

/// The second axis' three weights in lanes 0–2 of one vector, by one load: lane 3 is the next
/// value of the structure (`Weights` is `repr(C)`, so the four values from `w[1][0]` lie inside
/// it) and is never used.
#[inline(always)]
fn second_axis_weights<const D: usize>(wts: &Weights<D>) -> V4 {
    const { assert!(std::mem::offset_of!(Weights<2>, w) == 0) };
    debug_assert!(std::mem::size_of::<Weights<D>>() >= 7 * std::mem::size_of::<Real>());
    // SAFETY: w[1][0] is the fourth value of the structure, which holds at least seven (D ≥ 2:
    // six weights and fx), so the four from it are inside; any bits are a valid f32/f64.
    // The pointer comes from the whole structure, so the read may cover fx too.
    V4::load(unsafe { &*((wts as *const Weights<D> as *const Real).add(3) as *const [Real; 4]) })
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
///
/// With a team of threads the momenta of all particles are evaluated first, in fixed chunks, and then
/// each thread adds them to its own slab of node planes along the first axis (see
/// [`slab_bounds`]). Either way every node receives its particles' contributions in particle
/// order, with the same values, so the grid is bit-identical for every thread count.
pub(crate) fn particle_to_grid<const D: usize>(
    ctx: &StepContext<'_, D>,
    particles: &ParticleSet<D>,
    materials: &[Material],
    grid: &mut Grid<D>,
    team: Option<&Team>,
) -> Result<(), SimError> {
    let n = particles.len();
    if !grid.weights_valid || grid.weights.len() != n {
        // First step (or after a restore): no grid-to-particle has left the weights yet.
        grid.weights.clear();
        grid.weights
            .extend(particles.x.iter().map(|x| weights(x, ctx.inv_dx)));
        grid.weights_valid = true;
    }
    scatter_momenta(ctx, n, grid, team, |wts, range, out| {
        particle_momenta(ctx.simd, ctx, particles, materials, wts, range, out)
    })
}

/// Evaluates the [`ParticleMomentum`] of all `n` particles with `momenta_of` (given the weights,
/// a range of particles and its slice of the scratch buffer) and adds them to `grid.nodes`: in
/// chunks of [`MOMENTUM_CHUNK`], each scattered while still in L1, or with a team all at once in
/// chunks of [`TEAM_MOMENTUM_CHUNK`] and then scattered by slabs. Either way every node receives
/// its particles' contributions in particle order. On an error the first failing chunk's is
/// returned, as the serial loop meets it.
fn scatter_momenta<const D: usize>(
    ctx: &StepContext<'_, D>,
    n: usize,
    grid: &mut Grid<D>,
    team: Option<&Team>,
    momenta_of: impl Fn(&[Weights<D>], std::ops::Range<usize>, &mut [ParticleMomentum]) -> Result<(), SimError>
        + Sync,
) -> Result<(), SimError> {
    let mut momenta = std::mem::take(&mut grid.momenta);
    let result = match team {
        None => {
            momenta.resize(MOMENTUM_CHUNK, [[0.0; 4]; 4]);
            let mut result = Ok(());
            for start in (0..n).step_by(MOMENTUM_CHUNK) {
                let range = start..n.min(start + MOMENTUM_CHUNK);
                let out = &mut momenta[..range.len()];
                result = momenta_of(&grid.weights, range.clone(), out);
                if result.is_err() {
                    break;
                }
                scatter(ctx.simd, out, range, grid, wide::usable::<D>(ctx.simd));
            }
            result
        }
        Some(team) => {
            momenta.resize(n, [[0.0; 4]; 4]);
            let wts = &grid.weights;
            let chunks: Vec<&mut [ParticleMomentum]> =
                momenta.chunks_mut(TEAM_MOMENTUM_CHUNK).collect();
            let results = team.map(chunks, |ci, out| {
                let start = ci * TEAM_MOMENTUM_CHUNK;
                momenta_of(wts, start..start + out.len(), out)
            });
            match results.into_iter().find(|r| r.is_err()) {
                Some(e) => e,
                None => {
                    scatter_slabs(ctx.simd, &momenta, grid, team);
                    Ok(())
                }
            }
        }
    };
    grid.momenta = momenta;
    result
}

/// The node planes (global indices along the first axis) of each of `parts` slabs that together
/// cover the grid, chosen so that each slab receives about the same number of (particle, stencil
/// plane) contributions. Only the balance depends on the thread count, never the sums.
fn slab_bounds<const D: usize>(grid: &Grid<D>, parts: usize) -> Vec<std::ops::Range<i64>> {
    let planes = grid.dims[0];
    // Particles whose stencil starts at each plane; a plane receives from the stencils starting
    // at it and at the two planes before it.
    let mut starts = vec![0usize; planes];
    for w in &grid.weights {
        starts[(w.base[0] - grid.lo[0]) as usize] += 1;
    }
    let mut load = vec![0usize; planes];
    for g in 0..planes {
        load[g] = starts[g]
            + if g >= 1 { starts[g - 1] } else { 0 }
            + if g >= 2 { starts[g - 2] } else { 0 };
    }
    let total: usize = load.iter().sum();
    let mut bounds = Vec::with_capacity(parts);
    let mut begin = 0usize;
    let mut acc = 0usize;
    for g in 0..planes {
        acc += load[g];
        let target = total * (bounds.len() + 1) / parts;
        if acc >= target && bounds.len() + 1 < parts && g + 1 < planes {
            bounds.push(begin..g + 1);
            begin = g + 1;
        }
    }
    bounds.push(begin..planes);
    bounds
        .into_iter()
        .map(|r| grid.lo[0] + r.start as i64..grid.lo[0] + r.end as i64)
        .collect()
}

/// The threaded second half of P2G: each thread scans every particle in order and adds the part
/// of its stencil that falls in the thread's slab of node planes, a disjoint piece of the node
/// array (the first axis has the largest stride).
#[inline(never)]
fn scatter_slabs<const D: usize>(
    simd: Simd,
    momenta: &[ParticleMomentum],
    grid: &mut Grid<D>,
    team: &Team,
) {
    let slabs = slab_bounds(grid, team.threads());
    let count = grid.len();
    let s0 = grid.strides[0];
    let (lo, strides) = (grid.lo, grid.strides);
    let wts = &grid.weights[..];
    let mut rest = &mut grid.nodes[..count];
    let mut pieces = Vec::with_capacity(slabs.len());
    for slab in &slabs {
        let (piece, tail) = rest.split_at_mut((slab.end - slab.start) as usize * s0);
        pieces.push((piece, slab.clone()));
        rest = tail;
    }
    team.map(pieces, |_, (nodes, slab)| {
        let wide = wide::usable::<D>(simd);
        scatter_planes(simd, momenta, wts, &lo, &strides, nodes, slab, wide);
    });
}

/// Particles per chunk of particle-to-grid (a multiple of [`lanes::WIDTH`]).
const MOMENTUM_CHUNK: usize = 64;

/// Particles per chunk of the stress on a team: larger, to hand out fewer pieces. Any multiple of
/// [`lanes::WIDTH`] gives the same batches, so the same bits as [`MOMENTUM_CHUNK`].
const TEAM_MOMENTUM_CHUNK: usize = 256;

/// The four node-sized vectors a particle scatters: `[q, c0, c1, c2]`, where the node at stencil
/// offset o receives w·(q + o₀·c0 + o₁·c1 + o₂·c2) (c2 = 0 in 2D). Lane 3 of q is the mass.
pub type ParticleMomentum = [Node; 4];

/// Stress and affine momentum of each particle (the first half of particle-to-grid).
///
/// Neo-Hookean particles go [`lanes::WIDTH`] at a time through the lane form of the law (a last,
/// partial batch repeats its last particle in the spare lanes and discards them); a batch with
/// another law or an inverted particle takes the scalar path, which also reports the error.
#[inline(always)]
fn particle_momenta_body<const D: usize>(
    ctx: &StepContext<'_, D>,
    particles: &ParticleSet<D>,
    materials: &[Material],
    wts: &[Weights<D>],
    range: std::ops::Range<usize>,
    out: &mut [ParticleMomentum],
) -> Result<(), SimError> {
    // The viscous stress in a loop of its own, so that the elastic one keeps its instructions
    // (a test of the viscosity inside it cost 3–8% of the pass: measured).
    if ctx.viscosity > 0.0 {
        momenta_batches::<D, true>(ctx, particles, materials, wts, range, out)
    } else {
        momenta_batches::<D, false>(ctx, particles, materials, wts, range, out)
    }
}

/// [`particle_momenta_body`] with the viscous stress where `VISCOUS`.
#[inline(always)]
fn momenta_batches<const D: usize, const VISCOUS: bool>(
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
    let wide_path =
        cfg!(all(target_arch = "x86_64", not(feature = "f64"))) && ctx.simd == Simd::Avx2;
    let out = &mut out[..n - first];
    let bm = ctx.b_over_mu0;
    let mut p = first;
    while p < n {
        let used = (n - p).min(WIDTH);
        let idx: [usize; WIDTH] = std::array::from_fn(|l| p + l.min(used - 1));
        let mut g = lanes::splat(0.0);
        let mut k = lanes::splat(0.0);
        let mut neo = true;
        // A body is mostly one material: look it up once for the batch where every lane shares it.
        let first_material = mat[idx[0]];
        if idx.iter().all(|&i| mat[i] == first_material) {
            match &materials[first_material as usize] {
                Material::NeoHookean(m) => {
                    g = lanes::splat(m.shear_modulus as Real);
                    k = lanes::splat(m.bulk_modulus as Real);
                }
                _ => neo = false,
            }
        } else {
            for l in 0..WIDTH {
                match &materials[mat[idx[l]] as usize] {
                    Material::NeoHookean(m) => {
                        g[l] = m.shear_modulus as Real;
                        k[l] = m.bulk_modulus as Real;
                    }
                    _ => neo = false,
                }
            }
        }
        let zero = lanes::splat(0.0);
        // A full batch on the AVX2 path moves its particles' data as whole registers
        // (`momenta8`); the arithmetic is the same.
        let wide = wide_path && used == WIDTH;
        let mut f: LaneMatrix<D> = [[zero; D]; D];
        if wide {
            #[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
            // SAFETY: AVX2 and FMA are present (`wide_path`), and eight particles.
            {
                f = unsafe { momenta8::load_matrices(&fs[p..p + WIDTH]) };
            }
        } else {
            for r in 0..D {
                for c in 0..D {
                    for l in 0..WIDTH {
                        f[r][c][l] = fs[idx[l]][(r, c)];
                    }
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
        // The batch's C, gathered once where the wide loads apply or the viscous stress reads
        // its transpose too; otherwise each entry is gathered where it is used (gathering it up
        // front cost 3% of the pass).
        let mut cm: Option<LaneMatrix<D>> = None;
        if wide {
            #[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
            // SAFETY: as for F above.
            unsafe {
                let r = p..p + WIDTH;
                br = momenta8::load_vectors(&rem[r.clone()]);
                v = momenta8::load_vectors(&vs[r.clone()]);
                let fx = momenta8::load_fx(&wts[r.clone()]);
                for d in 0..D {
                    fxdx[d] = lanes::mul(fx[d], lanes::splat(ctx.dx));
                }
                mass = momenta8::load_lanes(&masses[r.clone()]);
                vscale = lanes::mul(
                    lanes::splat(stress_scale),
                    momenta8::load_lanes(&volumes[r.clone()]),
                );
                cm = Some(momenta8::load_matrices(&cs[r]));
            }
        } else {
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
            if VISCOUS {
                cm = Some(std::array::from_fn(|r| {
                    std::array::from_fn(|c| std::array::from_fn(|l| cs[idx[l]][(r, c)]))
                }));
            }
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
        // A = stress(r, c)·scale·V + C(r, c)·m; the two forms of C in two loops, so that each
        // loop is plain (one loop with a choice in it was not unrolled in 3D: measured).
        let stress = |r: usize, c: usize| {
            let mut s = lanes::mul(pe[r][0], f[c][0]);
            for m in 1..D {
                s = lanes::add(s, lanes::mul(pe[r][m], f[c][m]));
            }
            lanes::add(s, lanes::neg(lanes::mul(lanes::splat(bm[r]), fbr[c])))
        };
        if let Some(cm) = &cm {
            for r in 0..D {
                for c in 0..D {
                    let a = lanes::mul(stress(r, c), vscale);
                    affine[r][c] = lanes::add(a, lanes::mul(cm[r][c], mass));
                }
            }
        } else {
            for r in 0..D {
                for c in 0..D {
                    let mut cc = zero;
                    for l in 0..WIDTH {
                        cc[l] = cs[idx[l]][(r, c)];
                    }
                    let a = lanes::mul(stress(r, c), vscale);
                    affine[r][c] = lanes::add(a, lanes::mul(cc, mass));
                }
            }
        }
        if let (true, Some(cm)) = (VISCOUS, &cm) {
            // Kirchhoff's viscous stress J·η·(C + Cᵀ), times the same scale.
            viscous_affine(
                &mut affine,
                cm,
                lanes::mul(j, lanes::splat(ctx.viscosity)),
                vscale,
            );
        }
        lane_momenta(
            &affine,
            &v,
            &fxdx,
            mass,
            ctx.dx,
            wide,
            &mut out[p - first..p - first + used],
        );
        p += used;
    }
    Ok(())
}

/// Adds (J·η·(C + Cᵀ))·(scale·V) to each lane's affine momentum A (`cm` the lanes' C, `jeta` =
/// J·η per lane, `vscale` = scale·V), the viscous part of [`particle_momenta_body`].
#[inline(always)]
fn viscous_affine<const D: usize>(
    affine: &mut lanes::LaneMatrix<D>,
    cm: &lanes::LaneMatrix<D>,
    jeta: lanes::Lanes,
    vscale: lanes::Lanes,
) {
    for r in 0..D {
        for c in 0..D {
            let v = lanes::mul(lanes::mul(lanes::add(cm[r][c], cm[c][r]), jeta), vscale);
            affine[r][c] = lanes::add(affine[r][c], v);
        }
    }
}

/// The [`ParticleMomentum`] of each used lane (`out.len()` of them) from its affine momentum A,
/// velocity v, mass and fx·dx: q = m·v − A·(fx·dx), and column d of A times dx; where `wide` (a
/// full batch on the AVX2 path) stored as whole registers by `momenta8`.
#[inline(always)]
fn lane_momenta<const D: usize>(
    affine: &lanes::LaneMatrix<D>,
    v: &[lanes::Lanes; D],
    fxdx: &[lanes::Lanes; D],
    mass: lanes::Lanes,
    dx: Real,
    wide: bool,
    out: &mut [ParticleMomentum],
) {
    let zero = lanes::splat(0.0);
    let mut q = [zero; D];
    for r in 0..D {
        let mut s = lanes::mul(affine[r][0], fxdx[0]);
        for c in 1..D {
            s = lanes::add(s, lanes::mul(affine[r][c], fxdx[c]));
        }
        q[r] = lanes::sub(lanes::mul(v[r], mass), s);
    }
    let dx = lanes::splat(dx);
    let mut col = [[zero; D]; D];
    for c in 0..D {
        for r in 0..D {
            col[c][r] = lanes::mul(affine[r][c], dx);
        }
    }
    if wide {
        #[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
        // SAFETY: `wide` only for a full batch on the AVX2 path.
        unsafe {
            momenta8::store_momenta(&q, &col, &mass, out)
        };
        return;
    }
    // At most WIDTH lanes, which LLVM then knows: no bounds checks on the lane arrays.
    let used = out.len().min(lanes::WIDTH);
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
        out[l] = m;
    }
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
    let mut stress_ft = p_el * f.transpose()
        + hard_magnetic::stress_times_ft(&ctx.b_over_mu0, f, &particles.remanence[p]);
    if ctx.viscosity > 0.0 {
        let c = &particles.c[p];
        stress_ft += (c + c.transpose()) * (j * ctx.viscosity);
    }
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
#[inline(always)]
fn scatter_body<const D: usize>(
    momenta: &[ParticleMomentum],
    range: std::ops::Range<usize>,
    grid: &mut Grid<D>,
    wide: bool,
) {
    debug_assert!(grid.strides[D - 1] == 1 || grid.is_empty());
    let count = grid.len();
    let Grid {
        nodes,
        weights,
        lo,
        strides,
        ..
    } = grid;
    let mut sink = NodeSink {
        nodes: &mut nodes[..count],
        lo: *lo,
        strides: *strides,
    };
    let n = range.len();
    scatter_into(&mut sink, &weights[range], &momenta[..n], wide);
}

/// The grid's nodes and layout, for the scatter of particle momenta into it.
pub(crate) struct NodeSink<'a, const D: usize> {
    pub nodes: &'a mut [Node],
    pub lo: [i64; D],
    pub strides: [usize; D],
}

/// Adds the momenta of consecutive particles (`momenta`, with their weights `all_wts`) to the
/// nodes of `sink`, particle by particle (the body of [`scatter_body`]).
#[inline(always)]
fn scatter_into<const D: usize>(
    sink: &mut NodeSink<'_, D>,
    all_wts: &[Weights<D>],
    momenta: &[ParticleMomentum],
    wide: bool,
) {
    let nk = third_axis_len(D);
    let s0 = sink.strides[0];
    // The last axis is contiguous: in 2D the second stride is the constant 1.
    let s1 = if D == 2 { 1 } else { sink.strides[1] };
    let span = 2 * s0 + 2 * s1 + nk;
    let n = momenta.len();
    let (all_wts, momenta) = (&all_wts[..n], &momenta[..n]);
    let (lo, strides) = (sink.lo, sink.strides);
    let nodes = &mut *sink.nodes;
    for p in 0..n {
        let wts = &all_wts[p];
        let [q, c0, c1, c2] = momenta[p].map(|v| V4::load(&v));
        let wk = third_axis_weights(&wts.w);
        let block = stencil_block_mut(nodes, grid_index(&wts.base, &lo, &strides), span);
        // In 2D a plane's three products w_i·w_j in one multiply, as in grid-to-particle.
        let w1 = second_axis_weights(wts);
        for i in 0..3 {
            let wi = wts.w[0][i];
            let wplane = V4::splat(wi).mul(w1);
            let vi = add_offset(q, c0, i);
            if wide {
                let plane = &mut block[i * s0..i * s0 + 2 * s1 + nk];
                // SAFETY: `wide` only where `wide::usable` found AVX (so D = 3, f32, x86-64).
                unsafe { wide::scatter_plane(plane, s1, wi, &wts.w[1], &wk, vi, c1, c2) };
                continue;
            }
            for jj in 0..3 {
                let wij = wi * wts.w[1][jj];
                let vij = add_offset(vi, c1, jj);
                for k in 0..nk {
                    let val = add_offset(vij, c2, k);
                    let w = if D == 3 {
                        V4::splat(wij * wk[k])
                    } else {
                        splat_lane(wplane, jj)
                    };
                    let at = i * s0 + jj * s1 + k;
                    debug_assert!(at < block.len());
                    // SAFETY: at ≤ 2·s0 + 2·s1 + nk − 1 = span − 1 < block.len() = span.
                    let node = unsafe { block.get_unchecked_mut(at) };
                    V4::load(node).add(val.mul(w)).store(node);
                }
            }
        }
    }
}

/// [`scatter`] for the node planes `planes` (global indices along the first axis) only: `nodes` holds exactly those
/// planes of the grid whose first node is `lo` and whose strides are `strides`.
#[inline(always)]
fn scatter_planes_body<const D: usize>(
    momenta: &[ParticleMomentum],
    wts: &[Weights<D>],
    lo: &[i64; D],
    strides: &[usize; D],
    nodes: &mut [Node],
    planes: std::ops::Range<i64>,
    wide: bool,
) {
    let nk = third_axis_len(D);
    let s0 = strides[0];
    let s1 = if D == 2 { 1 } else { strides[1] };
    debug_assert!(strides[D - 1] == 1);
    // One stencil plane: 3 rows of nk nodes.
    let span = 2 * s1 + nk;
    let n = wts.len();
    let momenta = &momenta[..n];
    for p in 0..n {
        let wts = &wts[p];
        let first = wts.base[0];
        if first + 2 < planes.start || first >= planes.end {
            continue;
        }
        let [q, c0, c1, c2] = momenta[p].map(|v| V4::load(&v));
        let wk = third_axis_weights(&wts.w);
        // Offset of the stencil's first row within a plane.
        let mut in_plane = 0usize;
        for d in 1..D {
            in_plane += (wts.base[d] - lo[d]) as usize * strides[d];
        }
        for i in 0..3 {
            let plane = first + i as i64;
            if plane < planes.start || plane >= planes.end {
                continue;
            }
            let origin = (plane - planes.start) as usize * s0 + in_plane;
            let block = stencil_block_mut(nodes, origin, span);
            let wi = wts.w[0][i];
            let vi = add_offset(q, c0, i);
            if wide {
                // SAFETY: `wide` only where `wide::usable` found AVX (so D = 3, f32, x86-64).
                unsafe { wide::scatter_plane(block, s1, wi, &wts.w[1], &wk, vi, c1, c2) };
                continue;
            }
            for jj in 0..3 {
                let wij = wi * wts.w[1][jj];
                let vij = add_offset(vi, c1, jj);
                for k in 0..nk {
                    let val = add_offset(vij, c2, k);
                    let w = if D == 3 { wij * wk[k] } else { wij };
                    let at = jj * s1 + k;
                    debug_assert!(at < block.len());
                    // SAFETY: at ≤ 2·s1 + nk − 1 = span − 1 < block.len() = span.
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

/// The image of node contents under the mirror across the first axis: the first component of the
/// momentum (or velocity) changes sign, the others and the mass stay.
#[inline(always)]
fn mirrored(n: &Node) -> Node {
    [-n[0], n[1], n[2], n[3]]
}

/// Adds to every node on the simulated side of the symmetry plane what the mirror image of the
/// simulated particles would have given it: the mirror image of the node that is its mirror image.
///
/// The particles of a body symmetric across the plane `k·dx/2` are simulated on one side only.
/// A mirrored particle gives node i exactly the mirror image of what the particle gives node
/// k − i, so after the scatter, node i (2i > k) receives the mirror of node k − i, and a node on
/// the plane (2i = k) its own mirror (mass doubled, first momentum component cancelled). Nodes
/// with 2i < k are left as they are: [`fill_mirror`] overwrites them after the update.
fn fold_mirror<const D: usize>(grid: &mut Grid<D>, k: i64) {
    let s0 = grid.strides[0];
    let lo0 = grid.lo[0];
    let planes = grid.dims[0] as i64;
    for g in lo0..lo0 + planes {
        let image = k - g;
        if image < g {
            break;
        }
        if image >= lo0 + planes {
            continue;
        }
        let (src, dst) = ((g - lo0) as usize * s0, (image - lo0) as usize * s0);
        for j in 0..s0 {
            let from = mirrored(&grid.nodes[src + j]);
            let to = &mut grid.nodes[dst + j];
            for l in 0..4 {
                to[l] += from[l];
            }
        }
    }
}

/// Sets every node on the far side of the symmetry plane (see [`fold_mirror`]) to the mirror image
/// of its image node, so that grid-to-particle reads the velocity field of the whole body.
fn fill_mirror<const D: usize>(grid: &mut Grid<D>, k: i64) {
    let s0 = grid.strides[0];
    let lo0 = grid.lo[0];
    let planes = grid.dims[0] as i64;
    for g in lo0..lo0 + planes {
        let image = k - g;
        if image <= g {
            break;
        }
        let dst = (g - lo0) as usize * s0;
        // The simulation fits the grid so that every image plane is in it.
        debug_assert!(image < lo0 + planes);
        let src = (image - lo0) as usize * s0;
        for j in 0..s0 {
            grid.nodes[dst + j] = mirrored(&grid.nodes[src + j]);
        }
    }
}

/// Grid update: momentum to velocity, damping, gravity, fixed regions and wall rules.
pub(crate) fn update_grid<const D: usize>(ctx: &StepContext<'_, D>, grid: &mut Grid<D>) {
    if let Some(k) = ctx.mirror {
        fold_mirror(grid, k);
        update_nodes(ctx, grid);
        fill_mirror(grid, k);
    } else {
        update_nodes(ctx, grid);
    }
}

/// [`update_grid`] without the symmetry plane.
fn update_nodes<const D: usize>(ctx: &StepContext<'_, D>, grid: &mut Grid<D>) {
    let damp = 1.0 - ctx.damping * ctx.dt;
    let gdt = ctx.gravity * ctx.dt;
    let dims = grid.dims;
    let lo = grid.lo;
    let count = grid.len();
    let mut g = lo;
    let low_layers = ctx.boundary.low_layers as i64;
    let (floor_kept, walls_kept) = (
        ctx.boundary.floor.kept_over(ctx.dt),
        ctx.boundary.walls.kept_over(ctx.dt),
    );
    for i in 0..count {
        let node = &mut grid.nodes[i];
        if node[MASS] > 0.0 {
            let mut v = node_vector::<D>(node) / node[MASS];
            // The original's order: damping, then gravity.
            v -= v * (1.0 - damp);
            v += gdt;
            for d in 0..D {
                let (rule, kept) = if d == D - 1 {
                    (&ctx.boundary.floor, floor_kept)
                } else {
                    (&ctx.boundary.walls, walls_kept)
                };
                if g[d] < low_layers && v[d] < 0.0 {
                    rule.apply_over(&mut v, d, kept);
                }
                if g[d] >= ctx.domain_nodes[d] - 1 && v[d] > 0.0 {
                    ctx.boundary.walls.apply_over(&mut v, d, walls_kept);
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

/// Particles per chunk of grid-to-particle. Fixed, not derived from the thread count: the chunks
/// are the unit of the threaded pass and of its error rule (see [`grid_to_particle`]).
const GATHER_CHUNK: usize = 256;

/// One chunk of the particle arrays, for [`gather_chunk`].
struct GatherChunk<'a, const D: usize> {
    /// Index of the chunk's first particle.
    start: usize,
    x: &'a mut [Position<D>],
    v: &'a mut [Vector<D>],
    c: &'a mut [Matrix<D>],
    f: &'a mut [Matrix<D>],
    f_lo: &'a mut [Matrix<D>],
    fixed: &'a [bool],
    wts: &'a mut [Weights<D>],
}

/// The particle state grid-to-particle writes, of a run of consecutive particles: what the lane
/// forms (`gather8`, `finish8`) take for a chunk or a batch.
#[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
pub(crate) struct ParticleSlices<'a, const D: usize> {
    pub x: &'a mut [Position<D>],
    pub v: &'a mut [Vector<D>],
    pub c: &'a mut [Matrix<D>],
    pub f: &'a mut [Matrix<D>],
    pub f_lo: &'a mut [Matrix<D>],
    pub wts: &'a mut [Weights<D>],
}

#[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
impl<const D: usize> ParticleSlices<'_, D> {
    /// The particles `r` of these.
    #[inline(always)]
    pub fn range(&mut self, r: std::ops::Range<usize>) -> ParticleSlices<'_, D> {
        ParticleSlices {
            x: &mut self.x[r.clone()],
            v: &mut self.v[r.clone()],
            c: &mut self.c[r.clone()],
            f: &mut self.f[r.clone()],
            f_lo: &mut self.f_lo[r.clone()],
            wts: &mut self.wts[r],
        }
    }
}

/// Stencil-base bounding box of a set of particles, as (lowest, highest) per axis.
type Bounds<const D: usize> = ([i64; D], [i64; D]);

/// Grid-to-particle: gathers velocity and its gradient, updates C, F and x, and returns the bounding
/// box of the particles' new stencil bases for the next step's grid.
///
/// The particles go in fixed chunks of [`GATHER_CHUNK`], serially or one chunk per task on the
/// team. Each particle's update reads only the grid and its own state, so the results do not
/// depend on the thread count. On an error a chunk stops at the failing particle while the other
/// chunks complete, and the error reported is the first failing chunk's: the state left behind is
/// then the same for every thread count too.
#[inline(never)]
pub(crate) fn grid_to_particle<const D: usize>(
    ctx: &StepContext<'_, D>,
    particles: &mut ParticleSet<D>,
    grid: &mut Grid<D>,
    team: Option<&Team>,
    flip_alpha: Real,
) -> Result<Bounds<D>, SimError> {
    let count = grid.len();
    let (lo_g, strides) = (grid.lo, grid.strides);
    // Until this pass completes, the weights are partly those of the new positions.
    grid.weights_valid = false;
    let Grid {
        nodes,
        weights: all_wts,
        flip,
        ..
    } = grid;
    let nodes = &nodes[..count];
    let flip = (flip_alpha > 0.0).then(|| FlipGather {
        alpha: flip_alpha,
        increments: &flip[..count],
    });
    let n = particles.len();
    let ParticleSet {
        x,
        v,
        c,
        f,
        f_lo,
        fixed,
        ..
    } = particles;
    let c_ = GATHER_CHUNK;
    let mut lo = [i64::MAX; D];
    let mut hi = [i64::MIN; D];
    let mut merge = |(l, h): Bounds<D>| {
        for d in 0..D {
            lo[d] = lo[d].min(l[d]);
            hi[d] = hi[d].max(h[d]);
        }
    };
    let options = flip.is_some() || ctx.f_from_shape_gradient;
    let gather = |chunk: GatherChunk<'_, D>| {
        if options {
            gather_chunk_options(ctx.simd, ctx, nodes, &lo_g, &strides, chunk, flip)
        } else {
            gather_chunk(ctx.simd, ctx, nodes, &lo_g, &strides, chunk)
        }
    };
    let Some(team) = team else {
        // The same chunks, one after the other; every chunk runs even after an error.
        let mut first_error = None;
        for start in (0..n).step_by(c_) {
            let end = n.min(start + c_);
            let chunk = GatherChunk {
                start,
                x: &mut x[start..end],
                v: &mut v[start..end],
                c: &mut c[start..end],
                f: &mut f[start..end],
                f_lo: &mut f_lo[start..end],
                fixed: &fixed[start..end],
                wts: &mut all_wts[start..end],
            };
            match gather(chunk) {
                Ok(b) => merge(b),
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        if let Some(e) = first_error {
            return Err(e);
        }
        grid.weights_valid = true;
        return Ok((lo, hi));
    };
    let chunks: Vec<GatherChunk<'_, D>> = x[..n]
        .chunks_mut(c_)
        .zip(v[..n].chunks_mut(c_))
        .zip(c[..n].chunks_mut(c_))
        .zip(f[..n].chunks_mut(c_))
        .zip(f_lo[..n].chunks_mut(c_))
        .zip(fixed[..n].chunks(c_))
        .zip(all_wts[..n].chunks_mut(c_))
        .enumerate()
        .map(
            |(i, ((((((x, v), c), f), f_lo), fixed), wts))| GatherChunk {
                start: i * c_,
                x,
                v,
                c,
                f,
                f_lo,
                fixed,
                wts,
            },
        )
        .collect();
    let results = team.map(chunks, |_, chunk| gather(chunk));
    for r in results {
        merge(r?);
    }
    grid.weights_valid = true;
    Ok((lo, hi))
}

/// [`grid_to_particle`] for one chunk of particles.
#[inline(always)]
fn gather_chunk_body<const D: usize>(
    ctx: &StepContext<'_, D>,
    nodes: &[Node],
    lo_g: &[i64; D],
    strides: &[usize; D],
    chunk: GatherChunk<'_, D>,
) -> Result<Bounds<D>, SimError> {
    gather_particles::<D, false, false>(ctx, nodes, lo_g, strides, chunk, 0.0, &[])
}

/// [`grid_to_particle`] for one chunk of particles with FLIP or F from the shape functions'
/// gradient: functions of their own, so that the original's loop has no trace of the options (a
/// branch on the strain update inside it cost 6% of the pass, a match of four loops in one function
/// 1.6%: measured).
#[inline(always)]
fn gather_chunk_options_body<const D: usize>(
    ctx: &StepContext<'_, D>,
    nodes: &[Node],
    lo_g: &[i64; D],
    strides: &[usize; D],
    chunk: GatherChunk<'_, D>,
    flip: Option<FlipGather<'_>>,
) -> Result<Bounds<D>, SimError> {
    let (a, inc) = flip.map_or((0.0, &[][..]), |f| (f.alpha, f.increments));
    match (flip.is_some(), ctx.f_from_shape_gradient) {
        (false, true) => {
            gather_particles::<D, false, true>(ctx, nodes, lo_g, strides, chunk, a, inc)
        }
        (true, false) => {
            gather_particles::<D, true, false>(ctx, nodes, lo_g, strides, chunk, a, inc)
        }
        (true, true) => gather_particles::<D, true, true>(ctx, nodes, lo_g, strides, chunk, a, inc),
        // Not called without an option (`grid_to_particle` takes `gather_chunk` then).
        (false, false) => gather_chunk_body(ctx, nodes, lo_g, strides, chunk),
    }
}

/// [`gather_chunk_body`] with FLIP's blend (α, the node increments) where `FLIP`, and F from the
/// shape functions' gradient where `SHAPE`.
#[inline(always)]
fn gather_particles<const D: usize, const FLIP: bool, const SHAPE: bool>(
    ctx: &StepContext<'_, D>,
    nodes: &[Node],
    lo_g: &[i64; D],
    strides: &[usize; D],
    chunk: GatherChunk<'_, D>,
    alpha: Real,
    increments: &[Node],
) -> Result<Bounds<D>, SimError> {
    let nk = third_axis_len(D);
    let s0 = strides[0];
    let s1 = if D == 2 { 1 } else { strides[1] };
    let span = 2 * s0 + 2 * s1 + nk;
    let mut lo = [i64::MAX; D];
    let mut hi = [i64::MIN; D];
    // The first stencil base per axis that leaves the domain (see the test below).
    let base_limit: [u64; D] = std::array::from_fn(|d| (ctx.domain_nodes[d] - 2).max(0) as u64);
    let GatherChunk {
        start,
        x: xs,
        v: vs,
        c: cs,
        f: fs,
        f_lo: flo,
        fixed,
        wts: all_wts,
    } = chunk;
    let n = xs.len();
    let (vs, cs, fs, flo, fixed, all_wts) = (
        &mut vs[..n],
        &mut cs[..n],
        &mut fs[..n],
        &mut flo[..n],
        &fixed[..n],
        &mut all_wts[..n],
    );
    let grid_part = 1.0 - alpha;
    // The particles `$r` for the lane forms.
    #[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
    macro_rules! slices {
        ($r:expr) => {
            ParticleSlices {
                x: &mut xs[$r],
                v: &mut vs[$r],
                c: &mut cs[$r],
                f: &mut fs[$r],
                f_lo: &mut flo[$r],
                wts: &mut all_wts[$r],
            }
        };
    }
    // One particle, as every particle went before the lane form.
    macro_rules! gather_one {
        ($p:expr) => {{
            let p = $p;
            let wts = all_wts[p];
            let origin = grid_index(&wts.base, lo_g, strides);
            let block = stencil_block(nodes, origin, span);
            let inc_block = if FLIP {
                stencil_block(increments, origin, span)
            } else {
                &[]
            };
            let (vp, b, inc, mut vp_finite) =
                velocity_and_gradient::<D, FLIP>(ctx, block, inc_block, &wts, s0, s1);
            if fixed[p] {
                vs[p] = Vector::zeros();
                cs[p] = Matrix::zeros();
            } else {
                let c = b * (4.0 / (ctx.dx * ctx.dx));
                let strain_rate = if SHAPE {
                    shape_gradient(block, &wts, s0, s1, ctx.dx)
                } else {
                    c
                };
                (fs[p], flo[p]) = updated_f(fs[p], flo[p], &strain_rate, ctx.dt);
                cs[p] = c;
                vs[p] = if FLIP {
                    // v_p ← (1 − α)·Σ w·v_i + α·(v_p + Σ w·Δ_i); C, F and x from the grid (APIC).
                    let blended = vp * grid_part + (vs[p] + inc) * alpha;
                    vp_finite &= blended.iter().all(|c| c.is_finite());
                    blended
                } else {
                    vp
                };
                let x = &mut xs[p];
                for d in 0..D {
                    x[d] += (ctx.dt * vp[d]) as f64;
                }
            }
            let x = &xs[p];
            let (next, in_range) = weights_in_range(x, ctx.inv_dx);
            check_finite(ctx, x, in_range, vp_finite, start + p)?;
            all_wts[p] = next;
            // In range, base + 2 cannot overflow, and base ∉ [0, n − 3] is one unsigned comparison
            // per axis, base ≥ max(n − 2, 0) as u64 (a negative base wraps to a large one); otherwise
            // the full test decides.
            // (In 3D as one vector test of all axes, in 2D one branch per axis: the fewer instructions
            // for each, measured.)
            let outside = if D == 3 {
                let mut outside = false;
                for d in 0..D {
                    outside |= next.base[d] as u64 >= base_limit[d];
                }
                outside
            } else {
                (0..D).any(|d| next.base[d] as u64 >= base_limit[d])
            };
            if !in_range || outside {
                check_in_domain(ctx, x, &next.base, start + p)?;
            }
            for d in 0..D {
                lo[d] = lo[d].min(next.base[d]);
                hi[d] = hi[d].max(next.base[d]);
            }
        }};
    }
    // 2D on the AVX2 path: eight particles at a time in lanes where they can (`gather8`), the
    // loop below for the rest of each batch that cannot.
    #[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
    let lanes = (D == 2 && !FLIP && ctx.simd == Simd::Avx2)
        .then(|| gather8::Consts {
            inv_dx: ctx.inv_dx,
            dx: ctx.dx,
            dt: ctx.dt,
            lo: [lo_g[0], lo_g[D - 1]],
            dims: [nodes.len() / s0.max(1), s0],
            base_limit: [base_limit[0], base_limit[D - 1]],
        })
        .filter(|k| nodes.len() == k.dims[0] * k.dims[1] && k.fits());
    // 3D on the AVX2 path: the stencil sums per particle, the rest eight at a time (`finish8`).
    #[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
    let lanes3 = (D == 3 && !FLIP && ctx.simd == Simd::Avx2)
        .then(|| finish8::Consts {
            inv_dx: ctx.inv_dx,
            dx: ctx.dx,
            dt: ctx.dt,
            base_limit: std::array::from_fn(|d| base_limit[d.min(D - 1)]),
        })
        .filter(finish8::Consts::fits);
    // A clamped particle takes the loop below; the test per batch only where the chunk has one.
    #[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
    let any_fixed =
        (lanes.is_some() || lanes3.is_some()) && fixed.iter().fold(false, |a, &b| a | b);
    #[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
    // SAFETY: AVX2 and FMA are present (`Simd::Avx2` is only chosen where detected).
    let mut lane_bounds =
        (lanes.is_some() || lanes3.is_some()).then(|| unsafe { gather8::LaneBounds::new() });
    let mut p = 0;
    while p < n {
        #[allow(unused_mut)]
        let mut end = n;
        #[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
        if let (Some(k), Some(lb)) = (&lanes, &mut lane_bounds) {
            // SAFETY: AVX2 and FMA are present and `k.fits()`.
            p = unsafe { gather8::run::<D, SHAPE>(k, nodes, slices!(..), fixed, any_fixed, p, lb) };
            // The batch it stopped at (or the last, partial one) goes through the loop below.
            end = n.min(p + gather8::WIDTH);
        }
        #[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
        if let (Some(k), Some(lb)) = (&lanes3, &mut lane_bounds) {
            let grid = (nodes, lo_g, strides);
            // SAFETY: AVX2 and FMA are present and `k.fits()`.
            p = unsafe { finish8::run::<D, SHAPE>(k, grid, slices!(..), fixed, any_fixed, p, lb) };
            end = n.min(p + finish8::WIDTH);
        }
        for p in p..end {
            gather_one!(p);
        }
        p = end;
    }
    #[cfg(all(target_arch = "x86_64", not(feature = "f64")))]
    if let Some(lb) = &lane_bounds {
        // SAFETY: as above.
        unsafe { lb.merge_into(&mut lo, &mut hi) };
    }
    Ok((lo, hi))
}

/// The floor that acts on the particles (`SimParams::particle_floor`), after grid-to-particle: each
/// particle whose centre ended the step below the plane at `height` is put back on it, and its
/// motion over the step corrected as if the floor rule had acted during it. The normal velocity
/// that would have kept it on the plane is v_z + δ/dt (δ its depth below the plane); it keeps the
/// larger of that and 0 (an inelastic contact), and the change J is the normal impulse per unit
/// mass, which the rule turns into the tangential correction (Coulomb friction: the tangential
/// speed reduced by μ·J). The tangential position is corrected by the step's share of that change,
/// so that a sticking particle does not slide for one step before it sticks. Its cached weights and
/// the bounds follow the new position. Serial and in particle order: the same for every thread
/// count. With FLIP the correction is applied to the blended velocity.
pub(crate) fn particle_floor<const D: usize>(
    ctx: &StepContext<'_, D>,
    height: f64,
    particles: &mut ParticleSet<D>,
    grid: &mut Grid<D>,
    (mut lo, mut hi): Bounds<D>,
) -> Result<Bounds<D>, SimError> {
    let z = D - 1;
    let rule = ctx.boundary.floor;
    let kept = rule.kept_over(ctx.dt);
    let dt = ctx.dt;
    let ParticleSet { x, v, fixed, .. } = particles;
    for p in 0..x.len() {
        if x[p][z] >= height || fixed[p] {
            continue;
        }
        let depth = height - x[p][z];
        let normal = (v[p][z] + (depth / dt as f64) as Real).max(0.0);
        let impulse = normal - v[p][z];
        // The rule, applied to the velocity as if it moved into the floor at the impulse's speed,
        // removes that normal part and treats the tangential part.
        let mut w = v[p];
        w[z] = -impulse;
        rule.apply_over(&mut w, z, kept);
        for d in 0..z {
            x[p][d] -= (dt * (v[p][d] - w[d])) as f64;
        }
        x[p][z] = height;
        w[z] = normal;
        v[p] = w;
        let (wts, in_range) = weights_in_range(&x[p], ctx.inv_dx);
        check_finite(ctx, &x[p], in_range, w.iter().all(|c| c.is_finite()), p)?;
        check_in_domain(ctx, &x[p], &wts.base, p)?;
        for d in 0..D {
            lo[d] = lo[d].min(wts.base[d]);
            hi[d] = hi[d].max(wts.base[d]);
        }
        grid.weights[p] = wts;
    }
    Ok((lo, hi))
}

/// The particle's new velocity v_p = Σ w·v_i and B = Σ w·v_i·(x_i − x_p)ᵀ from the nodes of its
/// stencil (`block`, whose first two axes have strides `s0` and `s1`), where `FLIP` the sum of the
/// weighted increments Σ w·Δ_i of `inc_block` (the same stencil of FLIP's nodes, summed node by
/// node in stencil order; zero otherwise), and whether v_p is finite (tested on its vector
/// register, for [`check_finite`]).
#[inline(always)]
fn velocity_and_gradient<const D: usize, const FLIP: bool>(
    ctx: &StepContext<'_, D>,
    block: &[Node],
    inc_block: &[Node],
    wts: &Weights<D>,
    s0: usize,
    s1: usize,
) -> (Vector<D>, Matrix<D>, Vector<D>, bool) {
    let (vp, t, inc) = stencil_sums::<D, FLIP>(block, inc_block, wts, s0, s1);
    let vp_finite = vp.finite_lanes() & ((1 << D) - 1) == (1 << D) - 1;
    let vp = vp.to_array();
    let t = t.map(V4::to_array);
    let vp = Vector::<D>::from_fn(|d, _| vp[d]);
    let inc = inc.to_array();
    let inc = Vector::<D>::from_fn(|d, _| inc[d]);
    let mut b = Matrix::<D>::zeros();
    for d in 0..D {
        for r in 0..D {
            b[(r, d)] = (t[d][r] - vp[r] * wts.fx[d]) * ctx.dx;
        }
    }
    (vp, b, inc, vp_finite)
}

/// The sums of [`velocity_and_gradient`] over the stencil: v_p = Σ w·v_i, t_d = Σ w·v_i·o_d per
/// axis d (o the node's offset in the stencil), and where `FLIP` Σ w·Δ_i, as node vectors.
#[inline(always)]
fn stencil_sums<const D: usize, const FLIP: bool>(
    block: &[Node],
    inc_block: &[Node],
    wts: &Weights<D>,
    s0: usize,
    s1: usize,
) -> (V4, [V4; 3], V4) {
    let nk = third_axis_len(D);
    let wk = third_axis_weights(&wts.w);
    let wk4 = V4::load(&[wk[0], wk[1], wk[2], 0.0]);
    // v_p = Σ w·v_i, and t_d = Σ w·v_i·o_d per axis, summed inside out so each node costs one
    // product and two sums; then B = Σ w·v_i·(o − fx)ᵀ·dx = dx·(t_d − v_p·fx_d) column by column.
    // The o = 0 terms of t_d add nothing and are left out (see `add_offset`).
    let mut vp = V4::zero();
    let mut t = [V4::zero(); 3];
    let mut inc = V4::zero();
    // In 3D each row's node loads wait (`V4::then`, an empty `asm!`) for the previous row's sums
    // into t_2: left free, LLVM computed all 27 node products before the sums and spilled most of
    // them to the stack. An ordering hint only: the arithmetic is unchanged. (In 2D, with one node
    // per row and no spills, the same hint cost instructions: measured.)
    // In 2D the three products w_i·w_j of a plane in one multiply, each node's splat from it.
    let w1 = second_axis_weights(wts);
    for i in 0..3 {
        let mut si = V4::zero();
        let wplane = V4::splat(wts.w[0][i]).mul(w1);
        for jj in 0..3 {
            let wij = wts.w[0][i] * wts.w[1][jj];
            let wrow = V4::splat(wij).mul(wk4);
            let mut sij = V4::zero();
            let row = i * s0 + jj * s1;
            let row = if D == 3 && i + jj > 0 {
                t[2].then(row)
            } else {
                row
            };
            for k in 0..nk {
                let at = row + k;
                debug_assert!(at < block.len());
                // SAFETY: at ≤ 2·s0 + 2·s1 + nk − 1 = span − 1 < block.len() = span.
                let node = V4::load(unsafe { block.get_unchecked(at) });
                let w = if D == 3 {
                    splat_lane(wrow, k)
                } else {
                    splat_lane(wplane, jj)
                };
                let wv = node.mul(w);
                if FLIP {
                    debug_assert!(at < inc_block.len());
                    // SAFETY: as above; `inc_block` has the same span.
                    inc = inc.add(V4::load(unsafe { inc_block.get_unchecked(at) }).mul(w));
                }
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
    (vp, t, inc)
}

/// ∂w/∂x of the quadratic spline at the particle, (fx − 1.5, −2·(fx − 1), fx − 0.5)/dx for the
/// three nodes of each axis.
#[inline(always)]
fn shape_derivatives<const D: usize>(wts: &Weights<D>, dx: Real) -> [[Real; 3]; D] {
    std::array::from_fn(|d| {
        let f = wts.fx[d];
        [(f - 1.5) / dx, -2.0 * (f - 1.0) / dx, (f - 0.5) / dx]
    })
}

/// Σ v_i ⊗ ∇w_i(x_p) over the particle's stencil (`block`, strides `s0` and `s1` as in
/// [`velocity_and_gradient`]): the velocity gradient of the B-spline interpolation itself, with
/// ∂w/∂x of the quadratic spline (fx − 1.5, −2·(fx − 1), fx − 0.5)/dx for the three nodes of an
/// axis. Only [`crate::SimParams::f_from_shape_gradient`] uses it.
///
/// In 3D factored by axes on the node vectors, column c = Σ_i u_i Σ_j u_j Σ_k u_k·v_ijk with u the
/// derivative on axis c and the weights on the others: a stencil row's two sums over k (weights
/// and derivatives of the third axis) serve all three columns, so a node costs two products and
/// two sums instead of a gradient of its own per column. In 2D the four entries fit one vector, and
/// every entry keeps the order of operations of the scalar sum.
#[inline(always)]
fn shape_gradient<const D: usize>(
    block: &[Node],
    wts: &Weights<D>,
    s0: usize,
    s1: usize,
    dx: Real,
) -> Matrix<D> {
    let dw = shape_derivatives(wts, dx);
    let w = &wts.w;
    if D == 2 {
        // The four entries in one vector, column by column: (v_0, v_1, v_0, v_1) times
        // (∂w/∂x_0, ∂w/∂x_0, ∂w/∂x_1, ∂w/∂x_1), each derivative the product of a first-axis and a
        // second-axis factor (∂w_i·w_j, w_i·∂w_j) as in the scalar sum it replaced: the same bits.
        let first: [V4; 3] =
            std::array::from_fn(|i| V4::load(&[dw[0][i], dw[0][i], w[0][i], w[0][i]]));
        let second: [V4; 3] =
            std::array::from_fn(|j| V4::load(&[w[1][j], w[1][j], dw[1][j], dw[1][j]]));
        let mut g = V4::zero();
        for i in 0..3 {
            for j in 0..3 {
                debug_assert!(i * s0 + j < block.len());
                // SAFETY: i·s0 + j ≤ 2·s0 + 2 < span = block.len() (2D: s1 = 1, one node per k).
                let v = V4::load(unsafe { block.get_unchecked(i * s0 + j) });
                g = g.add(v.low_pair_twice().mul(first[i].mul(second[j])));
            }
        }
        let g = g.to_array();
        return Matrix::<D>::from_fn(|r, c| g[r + 2 * c]);
    }
    let g = shape_gradient_columns(block, wts, &dw, s0, s1).map(V4::to_array);
    Matrix::<D>::from_fn(|r, c| g[c][r])
}

/// The 3D [`shape_gradient`] as its three columns (node vectors), given the derivatives `dw`.
#[inline(always)]
fn shape_gradient_columns<const D: usize>(
    block: &[Node],
    wts: &Weights<D>,
    dw: &[[Real; 3]; D],
    s0: usize,
    s1: usize,
) -> [V4; 3] {
    let w = &wts.w;
    let wk: [V4; 3] = std::array::from_fn(|k| V4::splat(w[2][k]));
    let dwk: [V4; 3] = std::array::from_fn(|k| V4::splat(dw[2][k]));
    let mut g = [V4::zero(); 3];
    for i in 0..3 {
        // The sums over the plane i: the second axis's weights for columns 0 and 2, its
        // derivatives for column 1.
        let (mut p0, mut p1, mut p2) = (V4::zero(), V4::zero(), V4::zero());
        for j in 0..3 {
            let row = i * s0 + j * s1;
            debug_assert!(row + 2 < block.len());
            let (mut a, mut b) = (V4::zero(), V4::zero());
            for k in 0..3 {
                // SAFETY: row + k ≤ 2·s0 + 2·s1 + 2 < span = block.len(), as in
                // `velocity_and_gradient`.
                let node = V4::load(unsafe { block.get_unchecked(row + k) });
                a = a.add(node.mul(wk[k]));
                b = b.add(node.mul(dwk[k]));
            }
            let (wj, dwj) = (V4::splat(w[1][j]), V4::splat(dw[1][j]));
            p0 = p0.add(a.mul(wj));
            p1 = p1.add(a.mul(dwj));
            p2 = p2.add(b.mul(wj));
        }
        let (wi, dwi) = (V4::splat(w[0][i]), V4::splat(dw[0][i]));
        g[0] = g[0].add(p0.mul(dwi));
        g[1] = g[1].add(p1.mul(wi));
        g[2] = g[2].add(p2.mul(wi));
    }
    g
}

/// F ← F + (dt·C)·F as a compensated sum (Fast2Sum, entry by entry): returns the rounded sum and
/// what the rounding lost added to the old remainder `lo`, so an increment below half an ulp of F
/// accumulates instead of vanishing (see `ParticleSet::f_lo`). Exact when |f| ≥ |increment|
/// entrywise; otherwise (a large step of a small entry) the remainder is merely rounded, as a plain
/// sum would be.
#[inline(always)]
fn updated_f<const D: usize>(
    f: Matrix<D>,
    mut lo: Matrix<D>,
    c: &Matrix<D>,
    dt: Real,
) -> (Matrix<D>, Matrix<D>) {
    let inc = (c * dt) * f;
    let mut s = f;
    // Element by element over the D² entries (one SSE register in 2D).
    for k in 0..D * D {
        let y = inc[k] + lo[k];
        s[k] = f[k] + y;
        lo[k] = y - (s[k] - f[k]);
    }
    (s, lo)
}

/// The error for a non-finite position `x` or velocity of `particle` after its update; `x_finite`
/// says that `x` is already known to be finite (see [`weights_in_range`]), `vp_finite` whether the
/// velocity is.
#[inline(always)]
fn check_finite<const D: usize>(
    ctx: &StepContext<'_, D>,
    x: &Position<D>,
    x_finite: bool,
    vp_finite: bool,
    particle: usize,
) -> Result<(), SimError> {
    if !(x_finite || x.iter().all(|c| c.is_finite())) || !vp_finite {
        return Err(SimError::NonFinite {
            step: ctx.step,
            time: ctx.time,
            particle,
            quantity: "velocity",
        });
    }
    Ok(())
}

/// The error for a particle at `x` whose stencil (base node `base`) leaves the domain.
#[inline(always)]
fn check_in_domain<const D: usize>(
    ctx: &StepContext<'_, D>,
    x: &Position<D>,
    base: &[i64; D],
    particle: usize,
) -> Result<(), SimError> {
    for d in 0..D {
        if base[d] < 0 || base[d] + 2 > ctx.domain_nodes[d] - 1 {
            return Err(SimError::LeftDomain {
                step: ctx.step,
                time: ctx.time,
                particle,
                position: x.iter().copied().collect(),
            });
        }
    }
    Ok(())
}
