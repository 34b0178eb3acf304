//! Small-strain linear elasticity: P = 2G·ε + λ·tr(ε)·I with ε = sym(F − I).
//!
//! Only valid for small deformations *and* small rotations (it is not frame-indifferent); it is here
//! to compare against linear beam theory and to show how a second law plugs in.

use super::{positive, ConstitutiveModel};
use crate::math::{Matrix, Real};
use serde::{Deserialize, Serialize};

/// Parameters of the linear elastic law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinearElastic {
    /// Shear modulus G in Pa.
    pub shear_modulus: f64,
    /// Bulk modulus K in Pa.
    pub bulk_modulus: f64,
}

impl<const D: usize> ConstitutiveModel<D> for LinearElastic {
    #[inline(always)]
    fn first_piola(&self, f: &Matrix<D>, _j: Real) -> Matrix<D> {
        let g = self.shear_modulus as Real;
        // In plane strain λ is the 3D Lamé constant; ε₃₃ = 0 so tr ε is the in-plane trace.
        let lambda = (self.bulk_modulus - 2.0 / 3.0 * self.shear_modulus) as Real;
        let eps = (f + f.transpose()) * 0.5 - Matrix::<D>::identity();
        eps * (2.0 * g) + Matrix::<D>::identity() * (lambda * eps.trace())
    }

    fn energy_density(&self, f: &Matrix<D>) -> Real {
        let g = self.shear_modulus as Real;
        let lambda = (self.bulk_modulus - 2.0 / 3.0 * self.shear_modulus) as Real;
        let eps = (f + f.transpose()) * 0.5 - Matrix::<D>::identity();
        g * eps.norm_squared() + 0.5 * lambda * eps.trace() * eps.trace()
    }

    fn p_wave_modulus(&self) -> f64 {
        self.bulk_modulus + 4.0 / 3.0 * self.shear_modulus
    }

    fn validate(&self) -> Result<(), String> {
        positive("shear_modulus", self.shear_modulus)?;
        positive("bulk_modulus", self.bulk_modulus)
    }
}
