//! Compressible neo-Hookean solid with an isochoric/volumetric split.
//!
//! ψ(F) = G/2·(J^(−2/3)·I₁ − 3) + K/2·(J − 1)², with J = det F and I₁ = tr(FᵀF), giving
//! P = G·J^(−2/3)·(F − (I₁/3)·F⁻ᵀ) + K·J·(J − 1)·F⁻ᵀ, the law of the thesis's simulator (SPEC §3).
//! In plane strain the out-of-plane stretch is 1, so I₁ gains +1 and the in-plane block of P keeps
//! the same form with 2×2 matrices.

use super::{positive, ConstitutiveModel};
use crate::math::{cofactor, det, Matrix, Real};
use serde::{Deserialize, Serialize};

/// Parameters of the neo-Hookean law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NeoHookean {
    /// Shear modulus G in Pa. The walker's elastomer: 28 166 Pa. Larger G makes the body stiffer
    /// (less bending per field) and the stable step shorter.
    pub shear_modulus: f64,
    /// Bulk modulus K in Pa. The walker uses K = 20 G (ν ≈ 0.475). Larger K makes the body less
    /// compressible and the stable step shorter.
    pub bulk_modulus: f64,
}

impl NeoHookean {
    /// From shear and bulk modulus in Pa.
    pub fn new(shear_modulus: f64, bulk_modulus: f64) -> Self {
        Self {
            shear_modulus,
            bulk_modulus,
        }
    }
    /// Young's modulus E = 9KG/(3K + G) in Pa.
    pub fn youngs_modulus(&self) -> f64 {
        9.0 * self.bulk_modulus * self.shear_modulus
            / (3.0 * self.bulk_modulus + self.shear_modulus)
    }
    /// Poisson's ratio ν = (3K − 2G)/(2(3K + G)).
    pub fn poisson_ratio(&self) -> f64 {
        (3.0 * self.bulk_modulus - 2.0 * self.shear_modulus)
            / (2.0 * (3.0 * self.bulk_modulus + self.shear_modulus))
    }
}

/// I₁ = tr(FᵀF), with the out-of-plane stretch of plane strain included in 2D.
#[inline(always)]
fn first_invariant<const D: usize>(f: &Matrix<D>) -> Real {
    let i1 = f.norm_squared();
    if D == 2 {
        i1 + 1.0
    } else {
        i1
    }
}

impl<const D: usize> ConstitutiveModel<D> for NeoHookean {
    #[inline(always)]
    fn first_piola(&self, f: &Matrix<D>, j: Real) -> Matrix<D> {
        let g = self.shear_modulus as Real;
        let k = self.bulk_modulus as Real;
        // F⁻ᵀ = cof(F)/J.
        let f_inv_t = cofactor(f) / j;
        let i1 = first_invariant(f);
        // J^(−2/3) through cbrt: several times cheaper than powf in the per-particle loop.
        let cbrt_j = j.cbrt();
        let j_m23 = 1.0 / (cbrt_j * cbrt_j);
        (f - f_inv_t * (i1 / 3.0)) * (g * j_m23) + f_inv_t * (k * j * (j - 1.0))
    }

    fn energy_density(&self, f: &Matrix<D>) -> Real {
        let g = self.shear_modulus as Real;
        let k = self.bulk_modulus as Real;
        let j = det(f);
        let i1 = first_invariant(f);
        0.5 * g * (j.powf(-2.0 / 3.0) * i1 - 3.0) + 0.5 * k * (j - 1.0) * (j - 1.0)
    }

    fn p_wave_modulus(&self) -> f64 {
        self.bulk_modulus + 4.0 / 3.0 * self.shear_modulus
    }

    fn validate(&self) -> Result<(), String> {
        positive("shear_modulus", self.shear_modulus)?;
        positive("bulk_modulus", self.bulk_modulus)
    }
}
