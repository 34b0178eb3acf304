//! The 3D grid-to-particle after the stencil sums, eight particles per AVX register (the AVX2
//! path).
//!
//! In 3D the stencil's 27 nodes fill SSE registers well, one node vector per load, so the sums stay
//! per particle (`stencil_sums`). What follows them (B and C, the compensated F update, the
//! position update, the next step's weights, the tests, the bounding box) is a few scalars per
//! particle and ran at a fraction of a register; here it runs on the eight particles of a batch at
//! once, with their sums, F, its remainder and x transposed into lanes and the results transposed
//! back. Each lane does the per-particle path's operations in the same order (no fused
//! multiply-add), so the bits are the same. As in `gather8`, a batch is all-or-nothing: the tests
//! (finite velocity, positions in range and inside the domain) need only v_p and come first, in
//! registers; a batch that fails one is left to the per-particle path, which produces the same
//! state and error as before. Once they pass, each result is stored as soon as it is known, which
//! keeps fewer registers live than storing at the end.

use super::gather8::{all_finite, axis_weights, lanes_f, transpose4, AxisWeights, LaneBounds};
use super::{grid_index, shape_derivatives, stencil_block};
use super::{ParticleSlices, Weights};
use crate::grid::Node;
use crate::math::Matrix;
use core::arch::x86_64::*;

/// Particles per batch.
pub(super) const WIDTH: usize = 8;

/// What every batch shares.
pub(super) struct Consts {
    pub inv_dx: f64,
    pub dx: f32,
    pub dt: f32,
    /// The first stencil base per axis that leaves the domain, max(n − 2, 0).
    pub base_limit: [u64; 3],
}

impl Consts {
    /// True where the domain's stencil bases fit the lanes' i32 comparison.
    pub fn fits(&self) -> bool {
        self.base_limit.iter().all(|&b| (1..1 << 31).contains(&b))
    }
}

/// The stencil sums v_p, t_0, t_1 and t_2 (see `stencil_sums`) of particles l and l + 4 of a batch,
/// one in each half of a register.
type PairSums = [__m256; 4];

/// The stencil blocks of two particles, read a node of each into one register (particle `a`'s in
/// the low half).
struct NodePair {
    a: *const f32,
    b: *const f32,
    /// Nodes in each block that `load` may read.
    span: usize,
}

impl NodePair {
    /// Checks that both blocks hold a whole 3D stencil with strides `s0` and `s1`.
    fn new<const D: usize>(block_a: &[Node], block_b: &[Node], s0: usize, s1: usize) -> Self {
        let span = 2 * s0 + 2 * s1 + 3;
        assert!(D == 3 && block_a.len() >= span && block_b.len() >= span);
        let (a, b) = (block_a.as_ptr().cast(), block_b.as_ptr().cast());
        Self { a, b, span }
    }

    /// Node `at` of each block (at < span: every stencil node, row + k ≤ 2·s0 + 2·s1 + 2).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn load(&self, at: usize) -> __m256 {
        debug_assert!(at < self.span);
        // SAFETY: at < span ≤ both blocks' lengths (asserted in `new`); a Node is four f32.
        _mm256_insertf128_ps::<1>(
            _mm256_castps128_ps256(_mm_loadu_ps(self.a.add(4 * at))),
            _mm_loadu_ps(self.b.add(4 * at)),
        )
    }
}

/// [`stencil_sums`] (3D, without FLIP) for two particles at once, particle `a` in the low half of
/// every register and `b` in the high half: each half does its particle's operations in the same
/// order, so the sums are the same bits, and a node of each costs one load, one insert, one
/// shuffle, one product and the sums, where two particles apart cost twice the shuffles and sums.
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn stencil_sums_pair<const D: usize>(
    (block_a, wa): (&[Node], &Weights<D>),
    (block_b, wb): (&[Node], &Weights<D>),
    s0: usize,
    s1: usize,
) -> PairSums {
    let nodes = NodePair::new::<D>(block_a, block_b, s0, s1);
    let half = |w: &Weights<D>| _mm_setr_ps(w.w[2][0], w.w[2][1], w.w[2][2], 0.0);
    let wk4 = _mm256_set_m128(half(wb), half(wa));
    let zero = _mm256_setzero_ps();
    let offset = |a: __m256, b: __m256, o: usize| match o {
        0 => a,
        1 => _mm256_add_ps(a, b),
        _ => _mm256_add_ps(a, _mm256_add_ps(b, b)),
    };
    let (mut vp, mut t) = (zero, [zero; 3]);
    for i in 0..3 {
        let mut si = zero;
        for jj in 0..3 {
            let (wija, wijb) = (wa.w[0][i] * wa.w[1][jj], wb.w[0][i] * wb.w[1][jj]);
            let wrow = _mm256_mul_ps(_mm256_set_m128(_mm_set1_ps(wijb), _mm_set1_ps(wija)), wk4);
            let mut row = i * s0 + jj * s1;
            if i + jj > 0 {
                // As `V4::then`: the row's loads wait for the previous row's sums into t_2.
                core::arch::asm!("/* {0} {1} */", inout(reg) row, in(ymm_reg) t[2],
                    options(pure, nomem, nostack, preserves_flags));
            }
            let mut sij = zero;
            for k in 0..3 {
                let node = nodes.load(row + k);
                let w = match k {
                    0 => _mm256_permute_ps::<0x00>(wrow),
                    1 => _mm256_permute_ps::<0x55>(wrow),
                    _ => _mm256_permute_ps::<0xAA>(wrow),
                };
                let wv = _mm256_mul_ps(node, w);
                sij = if k == 0 { wv } else { _mm256_add_ps(sij, wv) };
                t[2] = offset(t[2], wv, k);
            }
            si = if jj == 0 { sij } else { _mm256_add_ps(si, sij) };
            t[1] = offset(t[1], sij, jj);
        }
        vp = if i == 0 { si } else { _mm256_add_ps(vp, si) };
        t[0] = offset(t[0], si, i);
    }
    [vp, t[0], t[1], t[2]]
}

/// The 8×8 transpose: `out[j]` lane i = `r[i]` lane j.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn transpose8(r: [__m256; 8]) -> [__m256; 8] {
    let t = [
        _mm256_unpacklo_ps(r[0], r[1]),
        _mm256_unpackhi_ps(r[0], r[1]),
        _mm256_unpacklo_ps(r[2], r[3]),
        _mm256_unpackhi_ps(r[2], r[3]),
        _mm256_unpacklo_ps(r[4], r[5]),
        _mm256_unpackhi_ps(r[4], r[5]),
        _mm256_unpacklo_ps(r[6], r[7]),
        _mm256_unpackhi_ps(r[6], r[7]),
    ];
    // t[0..4] from rows 0–3, t[4..8] from rows 4–7.
    let u = [
        _mm256_shuffle_ps::<0x44>(t[0], t[2]),
        _mm256_shuffle_ps::<0xEE>(t[0], t[2]),
        _mm256_shuffle_ps::<0x44>(t[1], t[3]),
        _mm256_shuffle_ps::<0xEE>(t[1], t[3]),
        _mm256_shuffle_ps::<0x44>(t[4], t[6]),
        _mm256_shuffle_ps::<0xEE>(t[4], t[6]),
        _mm256_shuffle_ps::<0x44>(t[5], t[7]),
        _mm256_shuffle_ps::<0xEE>(t[5], t[7]),
    ];
    [
        _mm256_permute2f128_ps::<0x20>(u[0], u[4]),
        _mm256_permute2f128_ps::<0x20>(u[1], u[5]),
        _mm256_permute2f128_ps::<0x20>(u[2], u[6]),
        _mm256_permute2f128_ps::<0x20>(u[3], u[7]),
        _mm256_permute2f128_ps::<0x31>(u[0], u[4]),
        _mm256_permute2f128_ps::<0x31>(u[1], u[5]),
        _mm256_permute2f128_ps::<0x31>(u[2], u[6]),
        _mm256_permute2f128_ps::<0x31>(u[3], u[7]),
    ]
}

/// Offsets of eight consecutive particles' first entry, in f32, for strided gathers.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn strided(stride: i32) -> __m256i {
    _mm256_mullo_epi32(
        _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
        _mm256_set1_epi32(stride),
    )
}

/// The nine entries (column-major) of eight consecutive 3×3 matrices, in lanes.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn load_matrices(m: &[Matrix<3>]) -> [__m256; 9] {
    let p = m.as_ptr() as *const f32;
    // Entries 0–7 of particle l are the eight f32 from 9·l; entry 8 by a gather.
    let e = transpose8(std::array::from_fn(|l| _mm256_loadu_ps(p.add(9 * l))));
    let last = _mm256_i32gather_ps::<4>(p.add(8), strided(9));
    [e[0], e[1], e[2], e[3], e[4], e[5], e[6], e[7], last]
}

/// Writes the lanes of [`load_matrices`] back.
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn store_matrices(m: &mut [Matrix<3>], e: &[__m256; 9]) {
    let p = m.as_mut_ptr() as *mut f32;
    let rows = transpose8([e[0], e[1], e[2], e[3], e[4], e[5], e[6], e[7]]);
    let last = lanes_f(e[8]);
    for l in 0..WIDTH {
        _mm256_storeu_ps(p.add(9 * l), rows[l]);
        *p.add(9 * l + 8) = last[l];
    }
}

/// Whether every lane of `b` is below `limit` as an unsigned number (limit ≥ 1).
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn below(b: __m256i, limit: u64) -> bool {
    let top = _mm256_set1_epi32((limit - 1) as i32);
    _mm256_movemask_epi8(_mm256_cmpeq_epi32(_mm256_max_epu32(b, top), top)) == -1
}

/// The 3D shape functions' gradient (`shape_gradient_columns`: its three columns) for two
/// particles at once, `a` in the low half of every register and `b` in the high half, each half
/// with its particle's operations in the same order: the same bits.
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn shape_gradient_pair<const D: usize>(
    (block_a, wa): (&[Node], &Weights<D>),
    (block_b, wb): (&[Node], &Weights<D>),
    dx: f32,
    s0: usize,
    s1: usize,
) -> [__m256; 3] {
    let nodes = NodePair::new::<D>(block_a, block_b, s0, s1);
    let (da, db) = (shape_derivatives(wa, dx), shape_derivatives(wb, dx));
    let pair = |a: f32, b: f32| _mm256_set_m128(_mm_set1_ps(b), _mm_set1_ps(a));
    let wk: [__m256; 3] = std::array::from_fn(|k| pair(wa.w[2][k], wb.w[2][k]));
    let dwk: [__m256; 3] = std::array::from_fn(|k| pair(da[2][k], db[2][k]));
    let zero = _mm256_setzero_ps();
    let mut g = [zero; 3];
    for i in 0..3 {
        let (mut p0, mut p1, mut p2) = (zero, zero, zero);
        for j in 0..3 {
            let row = i * s0 + j * s1;
            let (mut a, mut b) = (zero, zero);
            for k in 0..3 {
                let node = nodes.load(row + k);
                a = _mm256_add_ps(a, _mm256_mul_ps(node, wk[k]));
                b = _mm256_add_ps(b, _mm256_mul_ps(node, dwk[k]));
            }
            let (wj, dwj) = (pair(wa.w[1][j], wb.w[1][j]), pair(da[1][j], db[1][j]));
            p0 = _mm256_add_ps(p0, _mm256_mul_ps(a, wj));
            p1 = _mm256_add_ps(p1, _mm256_mul_ps(a, dwj));
            p2 = _mm256_add_ps(p2, _mm256_mul_ps(b, wj));
        }
        let (wi, dwi) = (pair(wa.w[0][i], wb.w[0][i]), pair(da[0][i], db[0][i]));
        g[0] = _mm256_add_ps(g[0], _mm256_mul_ps(p0, dwi));
        g[1] = _mm256_add_ps(g[1], _mm256_mul_ps(p1, wi));
        g[2] = _mm256_add_ps(g[2], _mm256_mul_ps(p2, wi));
    }
    g
}

/// Grid-to-particle of the consecutive batches of a chunk from particle `from` on: the stencil
/// sums (and, where `SHAPE`, the shape functions' gradient) two particles at a time, the rest by
/// [`batch`].
/// Returns where it stopped, as `gather8::run`: at the first batch that must take the scalar path
/// (one with a clamped particle where `any_fixed`, or one [`batch`] refuses), or at the chunk's
/// last, partial batch. `grid` is the nodes, the grid's first node and its strides.
///
/// # Safety
/// As [`batch`].
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn run<const D: usize, const SHAPE: bool>(
    k: &Consts,
    (nodes, lo, strides): (&[Node], &[i64; D], &[usize; D]),
    mut s: ParticleSlices<'_, D>,
    fixed: &[bool],
    any_fixed: bool,
    from: usize,
    bounds: &mut LaneBounds,
) -> usize {
    let n = s.x.len();
    assert!(D == 3 && s.wts.len() == n && fixed.len() == n);
    let (s0, s1) = (strides[0], strides[1]);
    let span = 2 * s0 + 2 * s1 + 3;
    let mut p = from;
    while p + WIDTH <= n && !(any_fixed && fixed[p..p + WIDTH].contains(&true)) {
        let mut sums = [[_mm256_setzero_ps(); 4]; WIDTH / 2];
        let mut grads = [[_mm256_setzero_ps(); 3]; WIDTH / 2];
        let block =
            |wts: &Weights<D>| stencil_block(nodes, grid_index(&wts.base, lo, strides), span);
        for l in 0..WIDTH / 2 {
            let (wa, wb) = (&s.wts[p + l], &s.wts[p + l + 4]);
            sums[l] = stencil_sums_pair((block(wa), wa), (block(wb), wb), s0, s1);
        }
        if SHAPE {
            for l in 0..WIDTH / 2 {
                let (wa, wb) = (&s.wts[p + l], &s.wts[p + l + 4]);
                grads[l] = shape_gradient_pair((block(wa), wa), (block(wb), wb), k.dx, s0, s1);
            }
        }
        if !batch::<D, SHAPE>(k, &sums, &grads, s.range(p..p + WIDTH), bounds) {
            break;
        }
        p += WIDTH;
    }
    p
}

/// Completes grid-to-particle for the eight particles of the slices (all free), whose stencil
/// sums are `sums` (and, where `SHAPE`, F follows the shape functions' gradient, whose columns
/// are `grads`); true if done, false (nothing written) where the batch must take the scalar
/// path.
///
/// # Safety
/// The CPU must have AVX2 and FMA, [`Consts::fits`] must hold, `D` = 3, and every slice holds
/// eight particles.
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn batch<const D: usize, const SHAPE: bool>(
    k: &Consts,
    sums: &[PairSums; WIDTH / 2],
    grads: &[[__m256; 3]; WIDTH / 2],
    s: ParticleSlices<'_, D>,
    bounds: &mut LaneBounds,
) -> bool {
    let ParticleSlices {
        x,
        v,
        c,
        f,
        f_lo,
        wts,
    } = s;
    assert!(D == 3 && x.len() == WIDTH && v.len() == WIDTH && c.len() == WIDTH);
    assert!(f.len() == WIDTH && f_lo.len() == WIDTH && wts.len() == WIDTH);
    // SAFETY (layout): a Position<3> is three f64, a Vector<3> three f32, a Matrix<3> nine f32
    // column-major, contiguous (nalgebra's array storage).
    let as3 = |m: &mut [Matrix<D>]| {
        std::slice::from_raw_parts_mut(m.as_mut_ptr() as *mut Matrix<3>, WIDTH)
    };
    let (c, f, f_lo) = (as3(c), as3(f), as3(f_lo));

    // The sums: quantity q of particles l and l + 4 in one register, transposed to components.
    let sum_lanes: [[__m256; 4]; 4] =
        std::array::from_fn(|q| transpose4(std::array::from_fn(|l| sums[l][q])));
    let [vp, t0, t1, t2] = sum_lanes;
    let t = [t0, t1, t2];
    if !(all_finite(vp[0]) && all_finite(vp[1]) && all_finite(vp[2])) {
        return false;
    }

    // fx of the current weights, from the cache.
    let wstride = (std::mem::size_of::<Weights<3>>() / 4) as i32;
    let fx: [__m256; 3] = std::array::from_fn(|d| {
        let first: *const f32 = &wts[0].fx[d];
        _mm256_i32gather_ps::<4>(first, strided(wstride))
    });

    // x += dt·v_p (the product in f32, the sum in f64), particles 0–3 and 4–7 per axis.
    let dt = _mm256_set1_ps(k.dt);
    let xp = x.as_mut_ptr() as *mut f64;
    let xi = |first: i32| _mm_setr_epi32(first, first + 3, first + 6, first + 9);
    let mut pos: [[__m256d; 2]; 3] = std::array::from_fn(|d| {
        [
            _mm256_i32gather_pd::<8>(xp.add(d), xi(0)),
            _mm256_i32gather_pd::<8>(xp.add(d), xi(12)),
        ]
    });
    for d in 0..3 {
        let step = _mm256_mul_ps(dt, vp[d]);
        pos[d][0] = _mm256_add_pd(pos[d][0], _mm256_cvtps_pd(_mm256_castps256_ps128(step)));
        pos[d][1] = _mm256_add_pd(pos[d][1], _mm256_cvtps_pd(_mm256_extractf128_ps::<1>(step)));
    }

    // The next step's weights: in range, and inside the domain.
    let mut next = [None::<AxisWeights>; 3];
    for d in 0..3 {
        let (w, ok) = axis_weights(pos[d][0], pos[d][1], k.inv_dx);
        if !(ok && below(w.base, k.base_limit[d])) {
            return false;
        }
        next[d] = Some(w);
    }
    let next = next.map(|w| w.expect("set above"));

    // Everything holds: from here on each result is stored as soon as it is known.
    // v: (x, y, z, 0) of particles l and l + 4 per register; each 16-byte store also writes the
    // next particle's x, which its own store then overwrites (the last one stores 12 bytes).
    let vrows = transpose4([vp[0], vp[1], vp[2], _mm256_setzero_ps()]);
    let vptr = v.as_mut_ptr() as *mut f32;
    for l in 0..WIDTH {
        let r = vrows[l % 4];
        let half = if l < 4 {
            _mm256_castps256_ps128(r)
        } else {
            _mm256_extractf128_ps::<1>(r)
        };
        if l + 1 < WIDTH {
            _mm_storeu_ps(vptr.add(3 * l), half);
        } else {
            _mm_storel_pd(vptr.add(3 * l) as *mut f64, _mm_castps_pd(half));
            *vptr.add(3 * l + 2) = _mm_cvtss_f32(_mm_movehl_ps(half, half));
        }
    }
    for (d, axis) in pos.iter().enumerate() {
        let mut lanes = [0.0f64; WIDTH];
        _mm256_storeu_pd(lanes.as_mut_ptr(), axis[0]);
        _mm256_storeu_pd(lanes.as_mut_ptr().add(4), axis[1]);
        for (l, &value) in lanes.iter().enumerate() {
            *xp.add(3 * l + d) = value;
        }
    }
    // The weights cache: each particle's nine weights and fx are the first twelve f32 of its
    // `Weights` (`repr(C)`): eight as a row of an 8×8 transpose, four by a 4×4 one; its base the
    // three i64 after them.
    const {
        assert!(std::mem::size_of::<Weights<3>>() == 72);
        assert!(std::mem::offset_of!(Weights<3>, fx) == 36);
        assert!(std::mem::offset_of!(Weights<3>, base) == 48);
    };
    let wp = wts.as_mut_ptr() as *mut u8;
    let [n0, n1, n2] = next;
    let rows = transpose8([
        n0.w[0], n0.w[1], n0.w[2], n1.w[0], n1.w[1], n1.w[2], n2.w[0], n2.w[1],
    ]);
    let tail = transpose4([n2.w[2], n0.fx, n1.fx, n2.fx]);
    for l in 0..WIDTH {
        let at = wp.add(72 * l) as *mut f32;
        _mm256_storeu_ps(at, rows[l]);
        // Register k holds particles k and k + 4.
        let t = tail[l % 4];
        let half = if l < 4 {
            _mm256_castps256_ps128(t)
        } else {
            _mm256_extractf128_ps::<1>(t)
        };
        _mm_storeu_ps(at.add(8), half);
    }
    let base = next.map(|n| {
        [
            _mm256_cvtepi32_epi64(_mm256_castsi256_si128(n.base)),
            _mm256_cvtepi32_epi64(_mm256_extracti128_si256::<1>(n.base)),
        ]
    });
    for half in 0..2 {
        let [b0, b1, b2] = base.map(|b| b[half]);
        // (base₀, base₁) of lanes k and k + 2 of the half per register; base₂ on its own.
        let pairs = [_mm256_unpacklo_epi64(b0, b1), _mm256_unpackhi_epi64(b0, b1)];
        let mut third = [0i64; 4];
        _mm256_storeu_si256(third.as_mut_ptr() as *mut __m256i, b2);
        for (k, pair) in pairs.into_iter().enumerate() {
            for (lane, v) in [
                (k, _mm256_castsi256_si128(pair)),
                (k + 2, _mm256_extracti128_si256::<1>(pair)),
            ] {
                let at = wp.add(72 * (4 * half + lane) + 48);
                _mm_storeu_si128(at as *mut __m128i, v);
                *(at.add(16) as *mut i64) = third[lane];
            }
        }
    }
    for d in 0..3 {
        bounds.lo[d] = _mm256_min_epi32(bounds.lo[d], next[d].base);
        bounds.hi[d] = _mm256_max_epi32(bounds.hi[d], next[d].base);
    }
    // B = dx·(t_d − v_p·fx_d), C = B·4/dx², entry r + 3·d.
    let dx = _mm256_set1_ps(k.dx);
    let c_scale = _mm256_set1_ps(4.0 / (k.dx * k.dx));
    let cm: [__m256; 9] = std::array::from_fn(|e| {
        let (r, d) = (e % 3, e / 3);
        let b = _mm256_mul_ps(_mm256_sub_ps(t[d][r], _mm256_mul_ps(vp[r], fx[d])), dx);
        _mm256_mul_ps(b, c_scale)
    });

    store_matrices(c, &cm);

    // F ← F + (dt·L)·F (L = C, or the shape functions' gradient), the product summed as
    // nalgebra's ((p0 + p1) + p2), then `updated_f`'s compensated sum.
    let fm = load_matrices(f);
    let lo_m = load_matrices(f_lo);
    let rate = if SHAPE {
        // Column c of particles l and l + 4 in one register, transposed to its entries.
        let mut g = [_mm256_setzero_ps(); 9];
        for c in 0..3 {
            let col = transpose4(std::array::from_fn(|l| grads[l][c]));
            for r in 0..3 {
                g[r + 3 * c] = col[r];
            }
        }
        g
    } else {
        cm
    };
    let cd: [__m256; 9] = std::array::from_fn(|e| _mm256_mul_ps(rate[e], dt));
    let mut f_new = fm;
    let mut lo_new = lo_m;
    for j in 0..3 {
        for r in 0..3 {
            let e = r + 3 * j;
            let p0 = _mm256_mul_ps(cd[r], fm[3 * j]);
            let p1 = _mm256_mul_ps(cd[r + 3], fm[3 * j + 1]);
            let p2 = _mm256_mul_ps(cd[r + 6], fm[3 * j + 2]);
            let inc = _mm256_add_ps(_mm256_add_ps(p0, p1), p2);
            let y = _mm256_add_ps(inc, lo_m[e]);
            f_new[e] = _mm256_add_ps(fm[e], y);
            lo_new[e] = _mm256_sub_ps(y, _mm256_sub_ps(f_new[e], fm[e]));
        }
    }

    store_matrices(f, &f_new);
    store_matrices(f_lo, &lo_new);
    true
}
