//! Compressible neo-Hookean solid with an isochoric/volumetric split.
//!
//! ψ(F) = G/2·(J^(−2/3)·I₁ − 3) + K/2·(J − 1)², with J = det F and I₁ = tr(FᵀF), giving
//! P = G·J^(−2/3)·(F − (I₁/3)·F⁻ᵀ) + K·J·(J − 1)·F⁻ᵀ, the law of the thesis's simulator (docs/model.md §3).
//! In plane strain the out-of-plane stretch is 1, so I₁ gains +1 and the in-plane block of P keeps
//! the same form with 2×2 matrices.

use super::{positive, ConstitutiveModel};
use crate::math::{cofactor, det, Matrix, Real};
use crate::transfer::lanes::{self, LaneMatrix, Lanes};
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

/// J^(−2/3) for J > 0 (a normal float), within about 2 ulp in f32 (1/cbrt(J)² is within 1.7).
///
/// In f32 this is the classic inverse-cube-root bit trick (an initial guess within 3.5 %) and three
/// Newton steps y ← y + y·(1 − J·y³)/3, which square the error each time and keep the final
/// rounding small; unlike `cbrt` (a libm call, then a division) it is a dozen branch-free
/// multiplies that the compiler can run on several particles at once. In f64 it is 1/cbrt(J)².
#[inline(always)]
pub fn j_minus_two_thirds(j: Real) -> Real {
    #[cfg(not(feature = "f64"))]
    {
        let mut y = f32::from_bits(0x54a2_3000 - j.to_bits() / 3);
        for _ in 0..3 {
            let y3 = y * y * y;
            y += y * ((1.0 - j * y3) * (1.0 / 3.0));
        }
        y * y
    }
    #[cfg(feature = "f64")]
    {
        let c = j.cbrt();
        1.0 / (c * c)
    }
}

impl NeoHookean {
    /// [`ConstitutiveModel::first_piola`] for [`lanes::WIDTH`] particles at once, lane by lane, with
    /// per-lane moduli `g` and `k` (Pa): the same law and the same operations as the scalar form,
    /// written on lane arrays so that each operation becomes one SIMD instruction.
    #[inline(always)]
    pub(crate) fn first_piola_lanes<const D: usize, const W: usize>(
        g: Lanes<W>,
        k: Lanes<W>,
        f: &LaneMatrix<D, W>,
        j: Lanes<W>,
    ) -> LaneMatrix<D, W> {
        let cof = lanes::cofactor(f);
        let mut i1 = lanes::splat(0.0);
        for row in f {
            for e in row {
                i1 = lanes::add(i1, lanes::mul(*e, *e));
            }
        }
        if D == 2 {
            i1 = lanes::add(i1, lanes::splat(1.0));
        }
        let j_m23 = lanes::map(j, j_minus_two_thirds);
        let i1_3 = lanes::div(i1, lanes::splat(3.0));
        let a = lanes::mul(g, j_m23);
        let b = lanes::mul(lanes::mul(k, j), lanes::sub(j, lanes::splat(1.0)));
        let mut p = cof;
        for r in 0..D {
            for c in 0..D {
                let fit = lanes::div(cof[r][c], j);
                p[r][c] = lanes::add(
                    lanes::mul(lanes::sub(f[r][c], lanes::mul(fit, i1_3)), a),
                    lanes::mul(fit, b),
                );
            }
        }
        p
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
        let j_m23 = j_minus_two_thirds(j);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::transfer::lanes::WIDTH;

    #[test]
    #[allow(clippy::unnecessary_cast)] // Real is f64 with the `f64` feature
    fn j_minus_two_thirds_is_accurate() {
        // The f64 reference is exact to f32 precision; with the `f64` feature it is itself off by
        // a few ulp (−2/3 is not a binary fraction), so the bound is looser there.
        let tol = if cfg!(feature = "f64") {
            1e-13
        } else {
            3.0 * f32::EPSILON as f64
        };
        let mut j: Real = 1e-30;
        while j < 1e30 {
            let exact = (j as f64).powf(-2.0 / 3.0);
            let rel = (j_minus_two_thirds(j) as f64 / exact - 1.0).abs();
            assert!(rel < tol, "J = {j}: relative error {rel:e}");
            j *= 1.001;
        }
    }

    #[test]
    fn lanes_match_the_scalar_law() {
        let m = NeoHookean::new(28166.0, 20.0 * 28166.0);
        let fs = [
            Matrix::<3>::new(1.02, 0.05, -0.01, 0.03, 0.97, 0.02, -0.04, 0.01, 1.05),
            Matrix::<3>::identity(),
            Matrix::<3>::new(0.8, 0.3, 0.0, -0.2, 1.1, 0.1, 0.0, 0.05, 0.9),
            Matrix::<3>::new(1.3, 0.0, 0.0, 0.0, 0.9, 0.0, 0.0, 0.0, 0.85),
        ];
        let lf: LaneMatrix<3> = std::array::from_fn(|r| {
            std::array::from_fn(|c| std::array::from_fn(|l| fs[l % fs.len()][(r, c)]))
        });
        let j = std::array::from_fn(|l| det(&fs[l % fs.len()]));
        let g = lanes::splat(m.shear_modulus as Real);
        let k = lanes::splat(m.bulk_modulus as Real);
        let p = NeoHookean::first_piola_lanes::<3, WIDTH>(g, k, &lf, j);
        for l in 0..WIDTH {
            let f = &fs[l % fs.len()];
            let expected = ConstitutiveModel::<3>::first_piola(&m, f, det(f));
            for r in 0..3 {
                for c in 0..3 {
                    let scale = expected.norm().max(1.0);
                    assert!(
                        (p[r][c][l] - expected[(r, c)]).abs() <= 1e-6 * scale,
                        "lane {l} ({r},{c}): {} vs {}",
                        p[r][c][l],
                        expected[(r, c)]
                    );
                }
            }
        }
    }
}
