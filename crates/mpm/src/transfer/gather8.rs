//! Grid-to-particle of eight 2D particles at once, one particle per AVX lane (the AVX2 path).
//!
//! The per-particle gather (`gather_particles`) spends most of its instructions outside the
//! stencil: on the F update, the position update, the next step's weights and the tests, each a
//! handful of scalars per particle that fill a quarter of an SSE register at best. Here the eight
//! particles of a batch are transposed into lanes (x, F and its remainder in, v, C, F, x and the
//! weights out), the nine stencil nodes are fetched with AVX2 gathers, and every operation runs on
//! all eight particles at once.
//!
//! Each lane does its particle's operations of the scalar path in the same order, with the same
//! IEEE operations and no fused multiply-add, so the results are the same bits
//! (`the_wide_instruction_set_gives_the_baseline_bits`, the golden hashes). The current stencil
//! weights are recomputed from x rather than read from the cache: the cache always holds
//! `weights_in_range(x)` of the particle's current position (G2P and the particle floor write
//! both together; a fresh grid recomputes it), and recomputing in lanes costs fewer instructions
//! than transposing the cached structures.
//!
//! A batch is all-or-nothing: everything is computed in registers and tested first (finite
//! velocity, positions in range, stencils inside the grid and the domain), and only then stored.
//! A batch that fails a test, or holds a clamped particle, is left untouched for the scalar path,
//! which then produces the same state and the same error as it always did.

use super::{ParticleSlices, Weights};
use crate::grid::Node;
use crate::math::Matrix;
use core::arch::x86_64::*;

/// Particles per batch.
pub(super) const WIDTH: usize = 8;

/// Lane l of a batch's f32 registers holds particle `LANE_PARTICLE[l]`: the order the in-half
/// transposes produce. Every quantity uses it, so it is invisible outside this file.
const LANE_PARTICLE: [usize; WIDTH] = [0, 2, 4, 6, 1, 3, 5, 7];

/// What every batch of a chunk shares.
pub(super) struct Consts {
    pub inv_dx: f64,
    pub dx: f32,
    pub dt: f32,
    /// The grid's lowest node and its number of nodes per axis (the first axis' stride is
    /// `dims[1]`, the second's 1).
    pub lo: [i64; 2],
    pub dims: [usize; 2],
    /// The first stencil base per axis that leaves the domain, max(n − 2, 0).
    pub base_limit: [u64; 2],
}

impl Consts {
    /// True where the lane form can index this grid: node indices times four (the f32 gathers'
    /// offsets) and the grid's offsets fit an i32, and a stencil fits the grid.
    pub fn fits(&self) -> bool {
        let small = |v: i64| v.abs() < (1 << 28);
        self.dims.iter().all(|&n| n >= 3)
            && self.dims[0].saturating_mul(self.dims[1]) < (1 << 28)
            && small(self.lo[0])
            && small(self.lo[1])
            && self.base_limit.iter().all(|&b| b < (1 << 31))
    }
}

/// The smallest and largest stencil base per axis of the batches done so far, in lanes (the
/// third axis unused in 2D).
pub(super) struct LaneBounds {
    pub lo: [__m256i; 3],
    pub hi: [__m256i; 3],
}

impl LaneBounds {
    /// No particle yet.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn new() -> Self {
        Self {
            lo: [_mm256_set1_epi32(i32::MAX); 3],
            hi: [_mm256_set1_epi32(i32::MIN); 3],
        }
    }

    /// Merges the lanes into `lo` and `hi` (the first `lo.len()` axes).
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn merge_into(&self, lo: &mut [i64], hi: &mut [i64]) {
        for d in 0..lo.len() {
            let mut l = [0i32; WIDTH];
            let mut h = [0i32; WIDTH];
            _mm256_storeu_si256(l.as_mut_ptr() as *mut __m256i, self.lo[d]);
            _mm256_storeu_si256(h.as_mut_ptr() as *mut __m256i, self.hi[d]);
            for k in 0..WIDTH {
                lo[d] = lo[d].min(l[k] as i64);
                hi[d] = hi[d].max(h[k] as i64);
            }
        }
    }
}

/// Whether all eight lanes are finite: |a| < ∞, false for ±∞ and NaN (as `V4::finite_lanes`).
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn all_finite(a: __m256) -> bool {
    let abs = _mm256_and_ps(a, _mm256_castsi256_ps(_mm256_set1_epi32(0x7fff_ffff)));
    _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(
        abs,
        _mm256_set1_ps(f32::INFINITY),
    )) == 0xff
}

/// The eight lanes of `a` as an array.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn lanes_f(a: __m256) -> [f32; WIDTH] {
    let mut out = [0.0; WIDTH];
    _mm256_storeu_ps(out.as_mut_ptr(), a);
    out
}

/// The stencil of one axis for eight particles, as `weights_in_range` computes it.
#[derive(Clone, Copy)]
pub(super) struct AxisWeights {
    pub base: __m256i,
    pub fx: __m256,
    pub w: [__m256; 3],
}

/// One axis of `weights_in_range` on eight positions (`lo` and `hi` the f64 halves: here
/// particles 0, 2, 4, 6 and 1, 3, 5, 7, in `finish8` 0–3 and 4–7), and whether all are in its
/// fast range |x/dx − 0.5| < 10⁹.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn axis_weights(lo: __m256d, hi: __m256d, inv_dx: f64) -> (AxisWeights, bool) {
    let half = |x: __m256d| {
        let xs = _mm256_mul_pd(x, _mm256_set1_pd(inv_dx));
        let v = _mm256_sub_pd(xs, _mm256_set1_pd(0.5));
        let abs = _mm256_andnot_pd(_mm256_set1_pd(-0.0), v);
        let in_range = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(abs, _mm256_set1_pd(1e9)));
        // ⌊v⌋: truncation, one lower where it rounded up (as the scalar form).
        let t = _mm256_cvtepi32_pd(_mm256_cvttpd_epi32(v));
        let up = _mm256_cmp_pd::<_CMP_GT_OQ>(t, v);
        let fl = _mm256_blendv_pd(t, _mm256_sub_pd(t, _mm256_set1_pd(1.0)), up);
        let base = _mm256_cvttpd_epi32(fl);
        let f = _mm256_cvtpd_ps(_mm256_sub_pd(xs, fl));
        (base, f, in_range == 0b1111)
    };
    let (b_lo, f_lo, ok_lo) = half(lo);
    let (b_hi, f_hi, ok_hi) = half(hi);
    let f = _mm256_set_m128(f_hi, f_lo);
    let base = _mm256_set_m128i(b_hi, b_lo);
    let sq = |a: __m256| _mm256_mul_ps(a, a);
    let w0 = {
        let u = _mm256_sub_ps(_mm256_set1_ps(1.5), f);
        _mm256_mul_ps(_mm256_mul_ps(_mm256_set1_ps(0.5), u), u)
    };
    let w1 = _mm256_sub_ps(
        _mm256_set1_ps(0.75),
        sq(_mm256_sub_ps(f, _mm256_set1_ps(1.0))),
    );
    let w2 = {
        let u = _mm256_sub_ps(f, _mm256_set1_ps(0.5));
        _mm256_mul_ps(_mm256_mul_ps(_mm256_set1_ps(0.5), u), u)
    };
    (
        AxisWeights {
            base,
            fx: f,
            w: [w0, w1, w2],
        },
        ok_lo && ok_hi,
    )
}

/// Four f32 per particle (a 2×2 matrix) for eight particles, `m` row k = entry k of every lane.
/// The in-half 4×4 transpose, which is its own inverse.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn transpose4(m: [__m256; 4]) -> [__m256; 4] {
    let t0 = _mm256_unpacklo_ps(m[0], m[1]);
    let t1 = _mm256_unpackhi_ps(m[0], m[1]);
    let t2 = _mm256_unpacklo_ps(m[2], m[3]);
    let t3 = _mm256_unpackhi_ps(m[2], m[3]);
    [
        _mm256_shuffle_ps::<0x44>(t0, t2),
        _mm256_shuffle_ps::<0xEE>(t0, t2),
        _mm256_shuffle_ps::<0x44>(t1, t3),
        _mm256_shuffle_ps::<0xEE>(t1, t3),
    ]
}

/// The four entries (column-major) of eight 2×2 matrices, in lanes.
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn load_matrices(m: &[Matrix<2>]) -> [__m256; 4] {
    let p = m.as_ptr() as *const f32;
    transpose4([
        _mm256_loadu_ps(p),
        _mm256_loadu_ps(p.add(8)),
        _mm256_loadu_ps(p.add(16)),
        _mm256_loadu_ps(p.add(24)),
    ])
}

/// Writes the lanes of [`load_matrices`] back.
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn store_matrices(m: &mut [Matrix<2>], e: [__m256; 4]) {
    let p = m.as_mut_ptr() as *mut f32;
    let r = transpose4(e);
    for (k, r) in r.into_iter().enumerate() {
        _mm256_storeu_ps(p.add(8 * k), r);
    }
}

/// [`batch`] over the consecutive batches of the chunk from particle `from` on; returns where it
/// stopped: at the first batch that must take the scalar path (one that holds a clamped particle,
/// where `any_fixed`, or that [`batch`] refuses), or at the chunk's last, partial batch.
///
/// # Safety
/// As [`batch`]; the slices are one chunk's, all of the same length.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn run<const D: usize, const SHAPE: bool>(
    k: &Consts,
    nodes: &[Node],
    mut s: ParticleSlices<'_, D>,
    fixed: &[bool],
    any_fixed: bool,
    from: usize,
    bounds: &mut LaneBounds,
) -> usize {
    let n = s.x.len();
    assert!(s.v.len() == n && s.c.len() == n && s.f.len() == n && s.f_lo.len() == n);
    assert!(s.wts.len() == n && fixed.len() == n);
    let mut p = from;
    while p + WIDTH <= n {
        let r = p..p + WIDTH;
        if any_fixed && fixed[r.clone()].contains(&true) {
            break;
        }
        if !batch::<D, SHAPE>(k, nodes, s.range(r), bounds) {
            break;
        }
        p += WIDTH;
    }
    p
}

/// Grid-to-particle of the eight particles of the slices (all free), as the scalar loop of
/// `gather_particles` does it (with F from the shape functions' gradient where `SHAPE`); true if
/// done, false (nothing written) where the batch must take the scalar path.
///
/// # Safety
/// The CPU must have AVX2 and FMA, and [`Consts::fits`] must hold; `nodes` is the grid's nodes,
/// and every slice holds eight particles.
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn batch<const D: usize, const SHAPE: bool>(
    k: &Consts,
    nodes: &[Node],
    s: ParticleSlices<'_, D>,
    bounds: &mut LaneBounds,
) -> bool {
    assert!(D == 2 && nodes.len() == k.dims[0] * k.dims[1]);
    let ParticleSlices {
        x,
        v,
        c,
        f,
        f_lo,
        wts,
    } = s;
    assert!(x.len() == WIDTH && v.len() == WIDTH && c.len() == WIDTH);
    assert!(f.len() == WIDTH && f_lo.len() == WIDTH && wts.len() == WIDTH);
    // SAFETY (layout): a Position<2> is two f64, a Vector<2> two f32 and a Matrix<2> four f32,
    // column-major, contiguous (nalgebra's array storage), so the slices are flat arrays.
    let xp = x.as_mut_ptr() as *mut f64;
    let (c, f, f_lo) = (
        std::slice::from_raw_parts_mut(c.as_mut_ptr() as *mut Matrix<2>, WIDTH),
        std::slice::from_raw_parts_mut(f.as_mut_ptr() as *mut Matrix<2>, WIDTH),
        std::slice::from_raw_parts_mut(f_lo.as_mut_ptr() as *mut Matrix<2>, WIDTH),
    );

    // Positions: (x, y) of particles 0 … 7 → per axis, the f64 halves of the lane order.
    let a: [__m256d; 4] = std::array::from_fn(|q| _mm256_loadu_pd(xp.add(4 * q)));
    let (u01, u23) = (
        _mm256_unpacklo_pd(a[0], a[1]),
        _mm256_unpacklo_pd(a[2], a[3]),
    );
    let (v01, v23) = (
        _mm256_unpackhi_pd(a[0], a[1]),
        _mm256_unpackhi_pd(a[2], a[3]),
    );
    let mut pos = [
        [
            _mm256_permute2f128_pd::<0x20>(u01, u23),
            _mm256_permute2f128_pd::<0x31>(u01, u23),
        ],
        [
            _mm256_permute2f128_pd::<0x20>(v01, v23),
            _mm256_permute2f128_pd::<0x31>(v01, v23),
        ],
    ];
    let (w0, ok0) = axis_weights(pos[0][0], pos[0][1], k.inv_dx);
    let (w1, ok1) = axis_weights(pos[1][0], pos[1][1], k.inv_dx);
    if !(ok0 && ok1) {
        return false;
    }

    // The stencil's first node, once each axis' offset from the grid's first node is known to
    // leave the whole stencil inside the grid: 0 ≤ g − lo ≤ dims − 3, as unsigned.
    let offset = |b: __m256i, d: usize| {
        let o = _mm256_sub_epi32(b, _mm256_set1_epi32(k.lo[d] as i32));
        let top = _mm256_set1_epi32(k.dims[d] as i32 - 3);
        let ok = _mm256_movemask_epi8(_mm256_cmpeq_epi32(_mm256_max_epu32(o, top), top)) == -1;
        (o, ok)
    };
    let (o0, ok0) = offset(w0.base, 0);
    let (o1, ok1) = offset(w1.base, 1);
    if !(ok0 && ok1) {
        return false;
    }
    let s0 = k.dims[1] as i32;
    let origin = _mm256_add_epi32(_mm256_mullo_epi32(o0, _mm256_set1_epi32(s0)), o1);

    // v_p = Σ w·v_i and t_d = Σ w·v_i·o_d, in the order of `velocity_and_gradient` (2D: one node
    // per row; the o = 0 terms left out, 2·b as b + b).
    // Where `SHAPE`, also Σ v_i ⊗ ∇w_i entry by entry in `shape_gradient`'s order (entry r + 2·c:
    // v_r times ∂w_i/∂x_0·w_j for c = 0, w_i·∂w_j/∂x_1 for c = 1), from zero.
    let np = nodes.as_ptr() as *const f32;
    let zero = _mm256_setzero_ps();
    let (mut vp, mut t0, mut t1) = ([zero; 2], [zero; 2], [zero; 2]);
    let mut grad = [zero; 4];
    let dw = |a: &AxisWeights| {
        let dx = _mm256_set1_ps(k.dx);
        let f = a.fx;
        [
            _mm256_div_ps(_mm256_sub_ps(f, _mm256_set1_ps(1.5)), dx),
            _mm256_div_ps(
                _mm256_mul_ps(_mm256_set1_ps(-2.0), _mm256_sub_ps(f, _mm256_set1_ps(1.0))),
                dx,
            ),
            _mm256_div_ps(_mm256_sub_ps(f, _mm256_set1_ps(0.5)), dx),
        ]
    };
    let (dw0, dw1) = if SHAPE {
        (dw(&w0), dw(&w1))
    } else {
        ([zero; 3], [zero; 3])
    };
    for i in 0..3 {
        let mut si = [zero; 2];
        for j in 0..3 {
            let wij = _mm256_mul_ps(w0.w[i], w1.w[j]);
            let at = _mm256_slli_epi32::<2>(_mm256_add_epi32(
                origin,
                _mm256_set1_epi32(i as i32 * s0 + j as i32),
            ));
            let derivative = [
                _mm256_mul_ps(dw0[i], w1.w[j]),
                _mm256_mul_ps(w0.w[i], dw1[j]),
            ];
            for d in 0..2 {
                let node = _mm256_i32gather_ps::<4>(np.add(d), at);
                if SHAPE {
                    for c in 0..2 {
                        let e = d + 2 * c;
                        grad[e] = _mm256_add_ps(grad[e], _mm256_mul_ps(node, derivative[c]));
                    }
                }
                let wv = _mm256_mul_ps(node, wij);
                si[d] = if j == 0 { wv } else { _mm256_add_ps(si[d], wv) };
                t1[d] = match j {
                    0 => t1[d],
                    1 => _mm256_add_ps(t1[d], wv),
                    _ => _mm256_add_ps(t1[d], _mm256_add_ps(wv, wv)),
                };
            }
        }
        for d in 0..2 {
            vp[d] = if i == 0 {
                si[d]
            } else {
                _mm256_add_ps(vp[d], si[d])
            };
            t0[d] = match i {
                0 => t0[d],
                1 => _mm256_add_ps(t0[d], si[d]),
                _ => _mm256_add_ps(t0[d], _mm256_add_ps(si[d], si[d])),
            };
        }
    }
    if !(all_finite(vp[0]) && all_finite(vp[1])) {
        return false;
    }

    // B = dx·(t_d − v_p·fx_d) column by column, C = B·4/dx², entries column-major (r + 2·col).
    let dx = _mm256_set1_ps(k.dx);
    let c_scale = _mm256_set1_ps(4.0 / (k.dx * k.dx));
    let t = [t0, t1];
    let fx = [w0.fx, w1.fx];
    let cm: [__m256; 4] = std::array::from_fn(|e| {
        let (r, col) = (e % 2, e / 2);
        let b = _mm256_mul_ps(_mm256_sub_ps(t[col][r], _mm256_mul_ps(vp[r], fx[col])), dx);
        _mm256_mul_ps(b, c_scale)
    });

    // F ← F + (dt·L)·F as `updated_f`'s compensated sum, L = C or, where `SHAPE`, the shape
    // functions' gradient.
    let fm = load_matrices(f);
    let lo_m = load_matrices(f_lo);
    let dt = _mm256_set1_ps(k.dt);
    let rate = if SHAPE { grad } else { cm };
    let cd: [__m256; 4] = std::array::from_fn(|e| _mm256_mul_ps(rate[e], dt));
    let mut f_new = fm;
    let mut lo_new = lo_m;
    for e in 0..4 {
        let (r, col) = (e % 2, e / 2);
        let inc = _mm256_add_ps(
            _mm256_mul_ps(cd[r], fm[2 * col]),
            _mm256_mul_ps(cd[r + 2], fm[2 * col + 1]),
        );
        let y = _mm256_add_ps(inc, lo_m[e]);
        f_new[e] = _mm256_add_ps(fm[e], y);
        lo_new[e] = _mm256_sub_ps(y, _mm256_sub_ps(f_new[e], fm[e]));
    }

    // x += dt·v_p, the product in f32, the sum in f64.
    for d in 0..2 {
        let step = _mm256_mul_ps(dt, vp[d]);
        pos[d][0] = _mm256_add_pd(pos[d][0], _mm256_cvtps_pd(_mm256_castps256_ps128(step)));
        pos[d][1] = _mm256_add_pd(pos[d][1], _mm256_cvtps_pd(_mm256_extractf128_ps::<1>(step)));
    }

    // The next step's weights, in range and inside the domain for every particle.
    let (n0, ok0) = axis_weights(pos[0][0], pos[0][1], k.inv_dx);
    let (n1, ok1) = axis_weights(pos[1][0], pos[1][1], k.inv_dx);
    if !(ok0 && ok1) {
        return false;
    }
    let inside = |b: __m256i, limit: u64| {
        // base < limit as unsigned, i.e. max(base, limit − 1) == limit − 1 (limit ≥ 1 here).
        let top = _mm256_set1_epi32((limit as i64 - 1) as i32);
        limit > 0 && _mm256_movemask_epi8(_mm256_cmpeq_epi32(_mm256_max_epu32(b, top), top)) == -1
    };
    if !(inside(n0.base, k.base_limit[0]) && inside(n1.base, k.base_limit[1])) {
        return false;
    }

    // Everything holds: store.
    store_matrices(c, cm);
    store_matrices(f, f_new);
    store_matrices(f_lo, lo_new);
    let vptr = v.as_mut_ptr() as *mut f32;
    let (lo_v, hi_v) = (
        _mm256_unpacklo_ps(vp[0], vp[1]),
        _mm256_unpackhi_ps(vp[0], vp[1]),
    );
    // (p0, p2 | p1, p3) in 64-bit pairs → (p0, p1, p2, p3).
    let order =
        |a: __m256| _mm256_castpd_ps(_mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_castps_pd(a)));
    _mm256_storeu_ps(vptr, order(lo_v));
    _mm256_storeu_ps(vptr.add(8), order(hi_v));
    let (u01, u23) = (
        _mm256_permute2f128_pd::<0x20>(pos[0][0], pos[0][1]),
        _mm256_permute2f128_pd::<0x31>(pos[0][0], pos[0][1]),
    );
    let (v01, v23) = (
        _mm256_permute2f128_pd::<0x20>(pos[1][0], pos[1][1]),
        _mm256_permute2f128_pd::<0x31>(pos[1][0], pos[1][1]),
    );
    _mm256_storeu_pd(xp, _mm256_unpacklo_pd(u01, v01));
    _mm256_storeu_pd(xp.add(4), _mm256_unpackhi_pd(u01, v01));
    _mm256_storeu_pd(xp.add(8), _mm256_unpacklo_pd(u23, v23));
    _mm256_storeu_pd(xp.add(12), _mm256_unpackhi_pd(u23, v23));

    // The weights cache: each particle's six weights and fx are the first eight f32 of its
    // `Weights` (`repr(C)`), one row of an 8×8 transpose; its base the two i64 after them.
    let rows = super::finish8::transpose8([
        n0.w[0], n0.w[1], n0.w[2], n1.w[0], n1.w[1], n1.w[2], n0.fx, n1.fx,
    ]);
    const {
        assert!(std::mem::size_of::<Weights<2>>() == 48);
        assert!(std::mem::offset_of!(Weights<2>, fx) == 24);
        assert!(std::mem::offset_of!(Weights<2>, base) == 32);
    };
    let wp = wts.as_mut_ptr() as *mut u8;
    for (l, &p) in LANE_PARTICLE.iter().enumerate() {
        _mm256_storeu_ps(wp.add(48 * p) as *mut f32, rows[l]);
    }
    // Lanes l and l + 2 of a half: (base₀, base₁) as i64 in each 128-bit half.
    let wide = |b: __m256i, half: bool| {
        let h = if half {
            _mm256_extracti128_si256::<1>(b)
        } else {
            _mm256_castsi256_si128(b)
        };
        _mm256_cvtepi32_epi64(h)
    };
    for half in [false, true] {
        let (b0, b1) = (wide(n0.base, half), wide(n1.base, half));
        let first = if half { 4 } else { 0 };
        for (k, pair) in [_mm256_unpacklo_epi64(b0, b1), _mm256_unpackhi_epi64(b0, b1)]
            .into_iter()
            .enumerate()
        {
            // `pair` holds lanes first + k and first + k + 2.
            let (a, b) = (LANE_PARTICLE[first + k], LANE_PARTICLE[first + k + 2]);
            _mm_storeu_si128(
                wp.add(48 * a + 32) as *mut __m128i,
                _mm256_castsi256_si128(pair),
            );
            _mm_storeu_si128(
                wp.add(48 * b + 32) as *mut __m128i,
                _mm256_extracti128_si256::<1>(pair),
            );
        }
    }
    let axes = [n0, n1];
    for d in 0..2 {
        bounds.lo[d] = _mm256_min_epi32(bounds.lo[d], axes[d].base);
        bounds.hi[d] = _mm256_max_epi32(bounds.hi[d], axes[d].base);
    }
    true
}
