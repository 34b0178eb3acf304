//! The loads and stores of the 2D stress pass for a full batch of eight particles (the AVX2 path).
//!
//! The stress itself runs in lane arrays of eight particles (`lanes`), but filling them one
//! element at a time from the particle arrays (a load and an insert per element: 128 elements a
//! batch in 2D) and writing each particle's four node-sized momentum vectors back element by
//! element cost more instructions than the law. Here consecutive particles' matrices and vectors
//! are moved as whole registers and transposed, as in `gather8`, and the lanes come out in particle
//! order, so the arithmetic between the loads and the stores is untouched: the same bits.

use super::gather8::transpose4;
use super::lanes::{LaneMatrix, Lanes, WIDTH};
use super::{ParticleMomentum, Weights};
use crate::math::{Matrix, Vector};
use core::arch::x86_64::*;

/// Lane l of a transposed register holds particle `[0, 2, 4, 6, 1, 3, 5, 7][l]`; this puts the
/// lanes in particle order (for `_mm256_permutevar8x32_ps`), and [`TO_TRANSPOSED`] back.
const TO_NATURAL: [i32; 8] = [0, 4, 1, 5, 2, 6, 3, 7];
const TO_TRANSPOSED: [i32; 8] = [0, 2, 4, 6, 1, 3, 5, 7];

#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn permute(a: __m256, order: &[i32; 8]) -> __m256 {
    _mm256_permutevar8x32_ps(a, _mm256_loadu_si256(order.as_ptr() as *const __m256i))
}

#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn lanes_of(a: __m256) -> Lanes {
    let mut out = [0.0; WIDTH];
    _mm256_storeu_ps(out.as_mut_ptr(), a);
    out
}

/// Eight consecutive 2×2 matrices as lane arrays, `m[row][column][particle]`.
///
/// # Safety
/// AVX2 and FMA; `D` = 2 and `ms` eight matrices.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn load_matrices<const D: usize>(ms: &[Matrix<D>]) -> LaneMatrix<D> {
    assert!(D == 2 && ms.len() == WIDTH);
    // SAFETY (layout): a Matrix<2> is four f32, column-major, so the slice is 32 f32.
    let p = ms.as_ptr() as *const f32;
    let e = transpose4(std::array::from_fn(|q| _mm256_loadu_ps(p.add(8 * q))));
    let mut m = [[[0.0; WIDTH]; D]; D];
    for (k, e) in e.into_iter().enumerate() {
        m[k % 2][k / 2] = lanes_of(permute(e, &TO_NATURAL));
    }
    m
}

/// Eight consecutive 2-vectors as lane arrays, `v[component][particle]`.
///
/// # Safety
/// AVX2 and FMA; `D` = 2 and `vs` eight vectors.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn load_vectors<const D: usize>(vs: &[Vector<D>]) -> [Lanes; D] {
    assert!(D == 2 && vs.len() == WIDTH);
    // SAFETY (layout): a Vector<2> is two f32, so the slice is 16 f32.
    let p = vs.as_ptr() as *const f32;
    let (a, b) = (_mm256_loadu_ps(p), _mm256_loadu_ps(p.add(8)));
    // (x0 x1 x4 x5 | x2 x3 x6 x7) in 64-bit pairs → particle order.
    let order = |s: __m256| {
        _mm256_castpd_ps(_mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_castps_pd(s)))
    };
    let x = order(_mm256_shuffle_ps::<0x88>(a, b));
    let y = order(_mm256_shuffle_ps::<0xDD>(a, b));
    let mut v = [[0.0; WIDTH]; D];
    v[0] = lanes_of(x);
    v[1] = lanes_of(y);
    v
}

/// The position within its cell, `fx`, of eight consecutive particles' weights, as lane arrays
/// (two strided gathers).
///
/// # Safety
/// AVX2 and FMA; `D` = 2 and `wts` eight weights.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn load_fx<const D: usize>(wts: &[Weights<D>]) -> [Lanes; D] {
    assert!(D == 2 && wts.len() == WIDTH);
    const STRIDE: usize = std::mem::size_of::<Weights<2>>();
    const { assert!(STRIDE.is_multiple_of(4)) };
    let stride = (STRIDE / 4) as i32;
    let at = _mm256_mullo_epi32(
        _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
        _mm256_set1_epi32(stride),
    );
    let mut fx = [[0.0; WIDTH]; D];
    for (d, fx) in fx.iter_mut().enumerate() {
        // SAFETY: particle l's fx[d] is `stride·l` f32 past the first particle's, inside `wts`.
        let first: *const f32 = &wts[0].fx[d];
        *fx = lanes_of(_mm256_i32gather_ps::<4>(first, at));
    }
    fx
}

/// Eight consecutive lane arrays, `a[particle]`.
///
/// # Safety
/// AVX2 and FMA; `a` eight values.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn load_lanes(a: &[f32]) -> Lanes {
    assert!(a.len() == WIDTH);
    lanes_of(_mm256_loadu_ps(a.as_ptr()))
}

/// Writes each particle's [`ParticleMomentum`] `[(q, 0, m), (col₀, 0, 0), (col₁, 0, 0), 0]`.
///
/// # Safety
/// AVX2 and FMA; `D` = 2 and `out` eight momenta.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn store_momenta<const D: usize>(
    q: &[Lanes; D],
    col: &[[Lanes; D]; D],
    mass: &Lanes,
    out: &mut [ParticleMomentum],
) {
    assert!(D == 2 && out.len() == WIDTH);
    let load = |a: &Lanes| permute(_mm256_loadu_ps(a.as_ptr()), &TO_TRANSPOSED);
    let zero = _mm256_setzero_ps();
    let rows = [
        [load(&q[0]), load(&q[1]), zero, load(mass)],
        [load(&col[0][0]), load(&col[0][1]), zero, zero],
        [load(&col[1][0]), load(&col[1][1]), zero, zero],
    ];
    let base = out.as_mut_ptr() as *mut f32;
    for (r, row) in rows.into_iter().enumerate() {
        // Register k holds particles 2k and 2k + 1, a node vector each.
        for (k, t) in transpose4(row).into_iter().enumerate() {
            // SAFETY: a ParticleMomentum is 16 f32; particle p's row r starts at 16·p + 4·r.
            _mm_storeu_ps(base.add(16 * 2 * k + 4 * r), _mm256_castps256_ps128(t));
            _mm_storeu_ps(base.add(16 * (2 * k + 1) + 4 * r), _mm256_extractf128_ps::<1>(t));
        }
    }
    let z = _mm_setzero_ps();
    for p in 0..WIDTH {
        _mm_storeu_ps(base.add(16 * p + 12), z);
    }
}
