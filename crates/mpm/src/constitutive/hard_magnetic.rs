//! The hard-magnetic stress of Zhao, Kim, Yuk & Zhao (JMPS 124, 2019).
//!
//! A particle with referential remanent flux density B̃_r in an applied field B carries the
//! Helmholtz free energy ψ_mag = −(1/μ0)·(F·B̃_r)·B, whose derivative gives the first
//! Piola–Kirchhoff stress P_mag = −(1/μ0)·B ⊗ B̃_r. It is **not symmetric**: its skew part is the
//! magnetic body torque (F·B̃_r/μ0) × B per unit reference volume, the only thing that bends a strip in
//! a uniform field. There is no net force in a uniform field, so there is no gradient-force term.

use crate::math::{Matrix, Real, Vector, MU0};

/// P_mag·Fᵀ = −(1/μ0)·B ⊗ (F·B̃_r), the product the particle-to-grid transfer needs.
///
/// `b_over_mu0` is B/μ0 (A/m), computed once per step by the caller.
#[inline(always)]
pub fn stress_times_ft<const D: usize>(
    b_over_mu0: &Vector<D>,
    f: &Matrix<D>,
    remanence: &Vector<D>,
) -> Matrix<D> {
    -(b_over_mu0 * (f * remanence).transpose())
}

/// The first Piola–Kirchhoff stress P_mag = −(1/μ0)·B ⊗ B̃_r in Pa.
pub fn first_piola<const D: usize>(field: &Vector<D>, remanence: &Vector<D>) -> Matrix<D> {
    -(field * remanence.transpose()) / (MU0 as Real)
}

/// Magnetic energy density ψ_mag = −(1/μ0)·(F·B̃_r)·B in J/m³.
pub fn energy_density<const D: usize>(
    field: &Vector<D>,
    f: &Matrix<D>,
    remanence: &Vector<D>,
) -> Real {
    -(f * remanence).dot(field) / (MU0 as Real)
}
