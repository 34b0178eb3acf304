//! Stable time-step estimate and the CFL report shown before a run.

use crate::constitutive::{ConstitutiveModel, Material};
use serde::{Deserialize, Serialize};

/// The numbers that tell whether a time step is safe, reported before a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CflReport {
    /// Fastest p-wave speed c = √((K + 4G/3)/ρ) over the materials in use, m/s.
    pub wave_speed: f64,
    /// The time step in use, s.
    pub dt: f64,
    /// dt·c/dx. Explicit MPM is stable below roughly 0.3–0.5; the thesis ran at ≈ 0.13.
    pub cfl_number: f64,
    /// The largest stable step at `max_cfl`, s.
    pub dt_max: f64,
    /// The CFL limit used for `dt_max`.
    pub max_cfl: f64,
    /// Cells across the body's thinnest extent (fewer than ~2 resolves bending poorly).
    pub cells_across_thinnest: f64,
}

/// The p-wave speed of a material of density `density` in kg/m³.
pub fn wave_speed<const D: usize>(material: &Material, density: f64) -> f64 {
    (ConstitutiveModel::<D>::p_wave_modulus(material) / density).sqrt()
}

/// Largest step with dt·(c + v_max)/dx ≤ `cfl`.
pub fn stable_dt(wave_speed: f64, max_speed: f64, dx: f64, cfl: f64) -> f64 {
    cfl * dx / (wave_speed + max_speed)
}

/// Largest step the explicit viscous stress of [`crate::SimParams::viscosity`] `viscosity` (Pa·s)
/// holds in a body of density `density` (kg/m³) at grid spacing `dx`: ρ·dx²/(4η). The stress
/// diffuses momentum across a cell in ρ·dx²/η; the walker's block was stable at 0.75 of this
/// bound and blew up at 1.5 of it (docs/validation.md, "The floor's reach", the landing), and
/// well below it the step is also accurate.
pub fn viscous_stable_dt(density: f64, dx: f64, viscosity: f64) -> f64 {
    density * dx * dx / (4.0 * viscosity)
}

/// The CFL limit above which [`crate::Simulation`] refuses a fixed time step.
pub const DEFAULT_MAX_CFL: f64 = 0.5;

/// Relative slack of the CFL check: a step at the limit computed in f64 from the material may read
/// a few f32 ulps above it when measured from the particles (f32 mass and volume).
pub const CFL_ROUNDING: f64 = 1e-6;
