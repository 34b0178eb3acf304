//! Constitutive laws: how a particle's deformation gradient F becomes a first Piola–Kirchhoff stress.
//!
//! Each law lives in its own file and implements [`ConstitutiveModel`]. The engine stores the laws of
//! a simulation in the [`Material`] enum so that the per-particle dispatch is a predictable `match`
//! instead of a virtual call. The hard-magnetic stress is not a material law of its own: it is added
//! to whatever elastic law a particle has, from the particle's remanence and the applied field
//! (see [`hard_magnetic`]).

pub mod hard_magnetic;
pub mod linear_elastic;
pub mod neo_hookean;

pub use linear_elastic::LinearElastic;
pub use neo_hookean::NeoHookean;

use crate::math::{Matrix, Real};
use serde::{Deserialize, Serialize};

/// An elastic law: stress and energy density as functions of F.
///
/// In 2D, F is the in-plane 2×2 block of a plane-strain deformation (F₃₃ = 1), and the stress is
/// the in-plane block of the 3D stress: laws must account for the out-of-plane stretch themselves.
pub trait ConstitutiveModel<const D: usize> {
    /// First Piola–Kirchhoff stress P(F) in Pa, given F and J = det F (> 0, checked by the caller).
    fn first_piola(&self, f: &Matrix<D>, j: Real) -> Matrix<D>;
    /// Strain energy per unit reference volume ψ(F) in J/m³, with P = ∂ψ/∂F.
    fn energy_density(&self, f: &Matrix<D>) -> Real;
    /// The p-wave modulus K + 4G/3 in Pa, which with the density sets the stable time step.
    fn p_wave_modulus(&self) -> f64;
    /// Checks the parameters; the error says which parameter is wrong and why.
    fn validate(&self) -> Result<(), String>;
}

/// The elastic laws a simulation can use, one variant per law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "law", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Material {
    /// Compressible neo-Hookean with an isochoric split (the thesis's elastomer).
    NeoHookean(NeoHookean),
    /// Small-strain linear elasticity (for comparison with beam theory only; not rotation-invariant).
    LinearElastic(LinearElastic),
}

impl<const D: usize> ConstitutiveModel<D> for Material {
    #[inline(always)]
    fn first_piola(&self, f: &Matrix<D>, j: Real) -> Matrix<D> {
        match self {
            Material::NeoHookean(m) => ConstitutiveModel::<D>::first_piola(m, f, j),
            Material::LinearElastic(m) => ConstitutiveModel::<D>::first_piola(m, f, j),
        }
    }
    fn energy_density(&self, f: &Matrix<D>) -> Real {
        match self {
            Material::NeoHookean(m) => ConstitutiveModel::<D>::energy_density(m, f),
            Material::LinearElastic(m) => ConstitutiveModel::<D>::energy_density(m, f),
        }
    }
    fn p_wave_modulus(&self) -> f64 {
        match self {
            Material::NeoHookean(m) => ConstitutiveModel::<D>::p_wave_modulus(m),
            Material::LinearElastic(m) => ConstitutiveModel::<D>::p_wave_modulus(m),
        }
    }
    fn validate(&self) -> Result<(), String> {
        match self {
            Material::NeoHookean(m) => ConstitutiveModel::<D>::validate(m),
            Material::LinearElastic(m) => ConstitutiveModel::<D>::validate(m),
        }
    }
}

/// Checks that a modulus is finite and positive.
pub(crate) fn positive(name: &str, value: f64) -> Result<(), String> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(format!("{name} must be a finite number > 0, got {value}"))
    }
}
