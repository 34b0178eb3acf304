//! The loads and stores of the stress pass for a full batch of eight particles (the AVX2 path).
//!
//! The stress itself runs in lane arrays of eight particles (`lanes`), but filling them one
//! element at a time from the particle arrays (a load and an insert per element: 128 elements a
//! batch in 2D, 232 in 3D) and writing each particle's four node-sized momentum vectors back
//! element by element cost more instructions than the law. Here consecutive particles' matrices
//! and vectors are moved as whole registers and transposed (as in `gather8` and `finish8`), or
//! fetched with strided gathers, and the lanes come out in particle order, so the arithmetic
//! between the loads and the stores is untouched: the same bits.

use super::finish8;
use super::gather8::{lanes_f, transpose4};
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

/// Eight consecutive D×D matrices as lane arrays, `m[row][column][particle]`.
///
/// # Safety
/// AVX2 and FMA; `ms` eight matrices.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn load_matrices<const D: usize>(ms: &[Matrix<D>]) -> LaneMatrix<D> {
    assert!(ms.len() == WIDTH);
    let mut m = [[[0.0; WIDTH]; D]; D];
    if D == 3 {
        // SAFETY (layout): a Matrix<3> is nine f32, column-major.
        let ms = std::slice::from_raw_parts(ms.as_ptr() as *const Matrix<3>, WIDTH);
        for (e, lanes) in finish8::load_matrices(ms).into_iter().enumerate() {
            m[e % 3][e / 3] = lanes_f(lanes);
        }
        return m;
    }
    // SAFETY (layout): a Matrix<2> is four f32, column-major, so the slice is 32 f32.
    let p = ms.as_ptr() as *const f32;
    let e = transpose4(std::array::from_fn(|q| _mm256_loadu_ps(p.add(8 * q))));
    for (k, e) in e.into_iter().enumerate() {
        m[k % 2][k / 2] = lanes_f(permute(e, &TO_NATURAL));
    }
    m
}

/// Eight consecutive D-vectors as lane arrays, `v[component][particle]`.
///
/// # Safety
/// AVX2 and FMA; `vs` eight vectors.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn load_vectors<const D: usize>(vs: &[Vector<D>]) -> [Lanes; D] {
    assert!(vs.len() == WIDTH);
    let p = vs.as_ptr() as *const f32;
    let mut v = [[0.0; WIDTH]; D];
    if D == 3 {
        // SAFETY (layout): a Vector<3> is three f32; component d of particle l is 3·l + d.
        for (d, v) in v.iter_mut().enumerate() {
            *v = lanes_f(_mm256_i32gather_ps::<4>(p.add(d), finish8::strided(3)));
        }
        return v;
    }
    // SAFETY (layout): a Vector<2> is two f32, so the slice is 16 f32.
    let (a, b) = (_mm256_loadu_ps(p), _mm256_loadu_ps(p.add(8)));
    // (x0 x1 x4 x5 | x2 x3 x6 x7) in 64-bit pairs → particle order.
    let order =
        |s: __m256| _mm256_castpd_ps(_mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_castps_pd(s)));
    v[0] = lanes_f(order(_mm256_shuffle_ps::<0x88>(a, b)));
    v[1] = lanes_f(order(_mm256_shuffle_ps::<0xDD>(a, b)));
    v
}

/// The position within its cell, `fx`, of eight consecutive particles' weights, as lane arrays
/// (two strided gathers).
///
/// # Safety
/// AVX2 and FMA; `wts` eight weights.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn load_fx<const D: usize>(wts: &[Weights<D>]) -> [Lanes; D] {
    assert!(wts.len() == WIDTH);
    let stride = std::mem::size_of::<Weights<D>>();
    assert!(stride.is_multiple_of(4));
    let at = finish8::strided((stride / 4) as i32);
    let mut fx = [[0.0; WIDTH]; D];
    for (d, fx) in fx.iter_mut().enumerate() {
        // SAFETY: particle l's fx[d] is `stride·l` f32 past the first particle's, inside `wts`.
        let first: *const f32 = &wts[0].fx[d];
        *fx = lanes_f(_mm256_i32gather_ps::<4>(first, at));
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
    lanes_f(_mm256_loadu_ps(a.as_ptr()))
}

/// Writes each particle's [`ParticleMomentum`]: `[(q, m), (col₀, 0), (col₁, 0), (col₂, 0)]` in
/// 3D, `[(q, 0, m), (col₀, 0, 0), (col₁, 0, 0), 0]` in 2D.
///
/// # Safety
/// AVX2 and FMA; `out` eight momenta.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn store_momenta<const D: usize>(
    q: &[Lanes; D],
    col: &[[Lanes; D]; D],
    mass: &Lanes,
    out: &mut [ParticleMomentum],
) {
    assert!(out.len() == WIDTH);
    let base = out.as_mut_ptr() as *mut f32;
    let zero = _mm256_setzero_ps();
    if D == 3 {
        let load = |a: &Lanes| _mm256_loadu_ps(a.as_ptr());
        let rows = [
            [load(&q[0]), load(&q[1]), load(&q[2]), load(mass)],
            [load(&col[0][0]), load(&col[0][1]), load(&col[0][2]), zero],
            [load(&col[1][0]), load(&col[1][1]), load(&col[1][2]), zero],
            [load(&col[2][0]), load(&col[2][1]), load(&col[2][2]), zero],
        ];
        for (r, row) in rows.into_iter().enumerate() {
            // Lanes in particle order: register k holds particles k and k + 4.
            for (k, t) in transpose4(row).into_iter().enumerate() {
                // SAFETY: a ParticleMomentum is 16 f32; particle p's row r starts at 16·p + 4·r.
                _mm_storeu_ps(base.add(16 * k + 4 * r), _mm256_castps256_ps128(t));
                _mm_storeu_ps(
                    base.add(16 * (k + 4) + 4 * r),
                    _mm256_extractf128_ps::<1>(t),
                );
            }
        }
        return;
    }
    let load = |a: &Lanes| permute(_mm256_loadu_ps(a.as_ptr()), &TO_TRANSPOSED);
    let rows = [
        [load(&q[0]), load(&q[1]), zero, load(mass)],
        [load(&col[0][0]), load(&col[0][1]), zero, zero],
        [load(&col[1][0]), load(&col[1][1]), zero, zero],
    ];
    for (r, row) in rows.into_iter().enumerate() {
        // Register k holds particles 2k and 2k + 1, a node vector each.
        for (k, t) in transpose4(row).into_iter().enumerate() {
            // SAFETY: as above.
            _mm_storeu_ps(base.add(16 * 2 * k + 4 * r), _mm256_castps256_ps128(t));
            _mm_storeu_ps(
                base.add(16 * (2 * k + 1) + 4 * r),
                _mm256_extractf128_ps::<1>(t),
            );
        }
    }
    let z = _mm_setzero_ps();
    for p in 0..WIDTH {
        _mm_storeu_ps(base.add(16 * p + 12), z);
    }
}
