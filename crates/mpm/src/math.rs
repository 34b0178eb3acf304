//! The one place where the dimension and the floating-point precision are chosen.
//!
//! The engine is generic over the dimension `D` (2 = plane strain in the y–z plane, 3 = full 3D)
//! through const generics, so 2D and 3D are one source compiled twice. Particle and grid
//! quantities use [`Real`], `f32` by default as in the original simulator, `f64` with the `f64`
//! cargo feature. Particle *positions* are always `f64`: at the walker's time step of 0.7 µs a
//! particle moving at 1 mm/s travels 0.7 nm per step, less than one `f32` ulp of a position of a
//! few millimetres expressed in metres, so `f32` positions would silently freeze slow particles.

use nalgebra::{SMatrix, SVector};

/// Scalar type of particle and grid quantities.
#[cfg(not(feature = "f64"))]
pub type Real = f32;
/// Scalar type of particle and grid quantities.
#[cfg(feature = "f64")]
pub type Real = f64;

/// A `D`-vector of [`Real`].
pub type Vector<const D: usize> = SVector<Real, D>;
/// A `D`×`D` matrix of [`Real`].
pub type Matrix<const D: usize> = SMatrix<Real, D, D>;
/// A `D`-vector of `f64`, used for positions.
pub type Position<const D: usize> = SVector<f64, D>;

/// Vacuum permeability μ0 in T·m/A.
pub const MU0: f64 = 1.256_637_062_12e-6;

/// Determinant of a 2×2 or 3×3 matrix.
#[inline(always)]
pub fn det<const D: usize>(m: &Matrix<D>) -> Real {
    match D {
        2 => m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)],
        3 => {
            m[(0, 0)] * (m[(1, 1)] * m[(2, 2)] - m[(1, 2)] * m[(2, 1)])
                - m[(0, 1)] * (m[(1, 0)] * m[(2, 2)] - m[(1, 2)] * m[(2, 0)])
                + m[(0, 2)] * (m[(1, 0)] * m[(2, 1)] - m[(1, 1)] * m[(2, 0)])
        }
        _ => unreachable!("the engine supports D = 2 and D = 3 only"),
    }
}

/// Cofactor matrix, cof(M) = det(M)·M⁻ᵀ, for 2×2 and 3×3 matrices.
///
/// The stress needs F⁻ᵀ; computing the cofactor and dividing by J once avoids a general inverse.
#[inline(always)]
pub fn cofactor<const D: usize>(m: &Matrix<D>) -> Matrix<D> {
    let mut c = Matrix::<D>::zeros();
    match D {
        2 => {
            c[(0, 0)] = m[(1, 1)];
            c[(0, 1)] = -m[(1, 0)];
            c[(1, 0)] = -m[(0, 1)];
            c[(1, 1)] = m[(0, 0)];
        }
        3 => {
            for i in 0..3 {
                for j in 0..3 {
                    let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
                    let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
                    c[(i, j)] = m[(i1, j1)] * m[(i2, j2)] - m[(i1, j2)] * m[(i2, j1)];
                }
            }
        }
        _ => unreachable!("the engine supports D = 2 and D = 3 only"),
    }
    c
}

/// Converts a position to [`Real`] precision.
#[inline(always)]
pub fn to_real<const D: usize>(p: &Position<D>) -> Vector<D> {
    p.map(|v| v as Real)
}

/// Converts a [`Real`] vector to a position.
#[inline(always)]
pub fn to_position<const D: usize>(v: &Vector<D>) -> Position<D> {
    v.map(|x| x as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cofactor_is_det_times_inverse_transpose() {
        let m = Matrix::<3>::new(1.2, 0.1, -0.3, 0.05, 0.9, 0.2, 0.1, -0.2, 1.1);
        let c = cofactor(&m);
        let expected = m.try_inverse().unwrap().transpose() * det(&m);
        assert!((c - expected).norm() < 1e-5);
        let m2 = Matrix::<2>::new(1.2, 0.3, -0.1, 0.8);
        let c2 = cofactor(&m2);
        let e2 = m2.try_inverse().unwrap().transpose() * det(&m2);
        assert!((c2 - e2).norm() < 1e-6);
        assert!((det(&m) - m.determinant()).abs() < 1e-6);
    }
}
