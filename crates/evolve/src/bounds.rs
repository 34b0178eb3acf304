//! Box bounds and how candidates are kept inside them.
//!
//! The default, [`BoundHandling::Transform`], is pycma's `BoundTransform`, i.e.
//! `cma.transformations.BoxConstraintsLinQuadTransformation` with pycma's default margin
//! `margin_width2`: per coordinate, with `al = min((u-l)/2, max(1,|l|)/20)` and
//! `au = min((u-l)/2, max(1,|u|)/20)`, the map is
//!
//! * the identity on `[l + al, u - au]`,
//! * `l + (x - (l - al))^2 / (4 al)` on `[l - al, l + al]` (quadratic, C^1 at both ends),
//! * `u - (x - (u + au))^2 / (4 au)` on `[u - au, u + 3 au]`,
//! * periodic (period `2 (u - l + al + au)`, mirrored) outside.
//!
//! The CMA-ES samples and learns in the unbounded "genotype" space and hands out the transformed
//! "phenotype", which always lies in `[l, u]`.

use crate::error::EvolveError;
use serde::{Deserialize, Serialize};

/// Box bounds, validated: same length as the dimension, finite, `lower[i] < upper[i]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bounds {
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

impl Bounds {
    /// Bounds from two vectors, validated against nothing but themselves (use [`Bounds::validate`]
    /// to check the dimension too).
    pub fn new(lower: Vec<f64>, upper: Vec<f64>) -> Result<Self, EvolveError> {
        let b = Bounds { lower, upper };
        b.validate(b.lower.len())?;
        Ok(b)
    }

    /// The same interval `[lower, upper]` in every one of `dim` coordinates.
    pub fn uniform(dim: usize, lower: f64, upper: f64) -> Result<Self, EvolveError> {
        Self::new(vec![lower; dim], vec![upper; dim])
    }

    /// Check the lengths against `dim` and that every coordinate has finite `lower < upper`.
    pub fn validate(&self, dim: usize) -> Result<(), EvolveError> {
        if self.lower.len() != dim {
            return Err(EvolveError::BoundsLength {
                which: "lower",
                got: self.lower.len(),
                dim,
            });
        }
        if self.upper.len() != dim {
            return Err(EvolveError::BoundsLength {
                which: "upper",
                got: self.upper.len(),
                dim,
            });
        }
        for (index, (&lower, &upper)) in self.lower.iter().zip(&self.upper).enumerate() {
            if !(lower.is_finite() && upper.is_finite() && lower < upper) {
                return Err(EvolveError::BoundsOrder {
                    index,
                    lower,
                    upper,
                });
            }
        }
        Ok(())
    }

    pub fn dim(&self) -> usize {
        self.lower.len()
    }

    /// True if every coordinate lies in the closed box.
    pub fn contains(&self, x: &[f64]) -> bool {
        x.iter()
            .zip(self.lower.iter().zip(&self.upper))
            .all(|(&v, (&l, &u))| v >= l && v <= u)
    }

    /// Clip every coordinate into the box (in place).
    pub fn clip(&self, x: &mut [f64]) {
        for (v, (&l, &u)) in x.iter_mut().zip(self.lower.iter().zip(&self.upper)) {
            *v = v.clamp(l, u);
        }
    }

    /// pycma's BoundTransform of a genotype vector into the box.
    pub fn transform(&self, x: &[f64]) -> Vec<f64> {
        x.iter()
            .enumerate()
            .map(|(i, &v)| linquad_transform(v, self.lower[i], self.upper[i]))
            .collect()
    }

    /// The inverse of [`Bounds::transform`] for a point inside the box (pycma's `inverse`): the
    /// unique preimage in `[l - al, u + au]`. Values outside the box are clipped first.
    pub fn inverse(&self, y: &[f64]) -> Vec<f64> {
        y.iter()
            .enumerate()
            .map(|(i, &v)| linquad_inverse(v, self.lower[i], self.upper[i]))
            .collect()
    }
}

/// How the CMA-ES keeps candidates inside the box.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BoundHandling {
    /// pycma's default BoundTransform (see the module doc). The candidate handed out is the
    /// transformed sample; the distribution update uses the untransformed sample.
    #[default]
    Transform,
    /// Clip each coordinate into the box. The clipped point is handed out and also used in the
    /// update (a Lamarckian repair), so the mean cannot drift away from the box.
    Clip,
    /// Redraw a candidate until it lies inside the box (at most 100 tries, then clip).
    Resample,
}

/// pycma's quadratic margin width (`cma.transformations.margin_width2`).
fn margin(bound: f64, width: f64) -> f64 {
    (width / 2.0).min(bound.abs().max(1.0) / 20.0)
}

/// One coordinate of pycma's `BoxConstraintsLinQuadTransformation._transform_i`.
pub fn linquad_transform(x: f64, lb: f64, ub: f64) -> f64 {
    let al = margin(lb, ub - lb);
    let au = margin(ub, ub - lb);
    // shift_or_mirror_into_invertible_i
    let mut x = x;
    if x < lb - 2.0 * al - (ub - lb) / 2.0 || x > ub + 2.0 * au + (ub - lb) / 2.0 {
        let r = 2.0 * (ub - lb + al + au);
        let s = lb - 2.0 * al - (ub - lb) / 2.0;
        x -= r * ((x - s) / r).floor();
    }
    if x > ub + au {
        x -= 2.0 * (x - ub - au);
    }
    if x < lb - al {
        x += 2.0 * (lb - al - x);
    }
    let y = if x < lb + al {
        lb + (x - (lb - al)).powi(2) / 4.0 / al
    } else if x < ub - au {
        x
    } else {
        ub - (x - (ub + au)).powi(2) / 4.0 / au
    };
    // guard against the last ulp of rounding
    y.clamp(lb, ub)
}

/// One coordinate of pycma's `BoxConstraintsLinQuadTransformation._inverse_i`.
pub fn linquad_inverse(y: f64, lb: f64, ub: f64) -> f64 {
    let al = margin(lb, ub - lb);
    let au = margin(ub, ub - lb);
    let y = y.clamp(lb, ub);
    if y < lb + al {
        (lb - al) + 2.0 * (al * (y - lb)).sqrt()
    } else if y < ub - au {
        y
    } else {
        (ub + au) - 2.0 * (au * (ub - y)).sqrt()
    }
}
