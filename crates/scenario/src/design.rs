//! Design encodings: how an optimizer's vector of reals becomes per-segment magnetizations.
//!
//! A magnetization is (y, z) in units of the robot's |B_r|. Three encodings:
//! - `components`: the thesis's 2N reals, (y, z) per segment, each in [−1, 1]; magnitude is free.
//! - `direction`: one angle per segment (radians from +y toward +z) at a uniform magnitude; the
//!   angle is periodic, so the search space needs no bounds.
//! - `direction-levels`: an angle per segment plus, per segment, a continuous gene in [0, 1] that
//!   selects one of the allowed discrete magnitudes (gene·L rounded down, L the number of levels).
//!   The optimizer searches the continuous relaxation; decoding is a step function, so equal
//!   decoded designs score equally and CMA-ES moves across plateaus by its sampling spread.

use serde::{Deserialize, Serialize};

/// An encoding of the design space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "encoding", rename_all = "kebab-case", deny_unknown_fields)]
#[derive(Default)]
pub enum Encoding {
    /// (y, z) per segment, each in [−1, 1].
    #[default]
    Components,
    /// One angle per segment at a uniform magnitude.
    Direction {
        /// The uniform magnitude, in units of |B_r| (default 1).
        #[serde(default = "one")]
        magnitude: f64,
    },
    /// One angle and one magnitude level per segment.
    DirectionLevels {
        /// The magnitudes a printer can make, in units of |B_r|, e.g. [0.25, 0.5, 0.75, 1.0].
        levels: Vec<f64>,
    },
}

fn one() -> f64 {
    1.0
}

impl Encoding {
    /// Name used in files.
    pub fn name(&self) -> &'static str {
        match self {
            Encoding::Components => "components",
            Encoding::Direction { .. } => "direction",
            Encoding::DirectionLevels { .. } => "direction-levels",
        }
    }

    /// Number of reals for `segments` segments.
    pub fn dimension(&self, segments: usize) -> usize {
        match self {
            Encoding::Components | Encoding::DirectionLevels { .. } => 2 * segments,
            Encoding::Direction { .. } => segments,
        }
    }

    /// Box bounds of each real, or None where a real is unbounded (angles).
    pub fn bounds(&self, segments: usize) -> Option<(Vec<f64>, Vec<f64>)> {
        match self {
            Encoding::Components => Some((vec![-1.0; 2 * segments], vec![1.0; 2 * segments])),
            Encoding::Direction { .. } => None,
            // Angles are periodic; give them a generous box so one bounds vector covers both parts.
            Encoding::DirectionLevels { .. } => {
                let pi = std::f64::consts::PI;
                let mut lo = vec![-2.0 * pi; segments];
                let mut hi = vec![2.0 * pi; segments];
                lo.extend(std::iter::repeat_n(0.0, segments));
                hi.extend(std::iter::repeat_n(1.0, segments));
                Some((lo, hi))
            }
        }
    }

    /// Checks the encoding's own parameters.
    pub fn validate(&self) -> Result<(), String> {
        match self {
            Encoding::Components => Ok(()),
            Encoding::Direction { magnitude } => {
                if magnitude.is_finite() && *magnitude > 0.0 {
                    Ok(())
                } else {
                    Err(format!("encoding.magnitude must be > 0, got {magnitude}"))
                }
            }
            Encoding::DirectionLevels { levels } => {
                if levels.is_empty() || levels.iter().any(|l| !(l.is_finite() && *l > 0.0)) {
                    Err(format!("encoding.levels must be a non-empty list of magnitudes > 0, got {levels:?}"))
                } else {
                    Ok(())
                }
            }
        }
    }

    /// Decodes a vector into per-segment magnetizations; an error if the length is wrong.
    pub fn decode(&self, x: &[f64], segments: usize) -> Result<Vec<[f64; 2]>, String> {
        let n = self.dimension(segments);
        if x.len() != n {
            return Err(format!(
                "a {} design of {segments} segments has {n} values, got {}",
                self.name(),
                x.len()
            ));
        }
        if x.iter().any(|v| !v.is_finite()) {
            return Err(format!("design values must be finite, got {x:?}"));
        }
        Ok(match self {
            Encoding::Components => x.chunks(2).map(|c| [c[0], c[1]]).collect(),
            Encoding::Direction { magnitude } => x
                .iter()
                .map(|a| [magnitude * a.cos(), magnitude * a.sin()])
                .collect(),
            Encoding::DirectionLevels { levels } => (0..segments)
                .map(|i| {
                    let a = x[i];
                    let g = x[segments + i].clamp(0.0, 1.0);
                    let level = ((g * levels.len() as f64) as usize).min(levels.len() - 1);
                    let m = levels[level];
                    [m * a.cos(), m * a.sin()]
                })
                .collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encodings_decode() {
        let e = Encoding::Components;
        assert_eq!(
            e.decode(&[0.1, 0.2, 0.3, 0.4], 2).unwrap(),
            vec![[0.1, 0.2], [0.3, 0.4]]
        );
        assert!(e.decode(&[0.1], 2).is_err());
        let d = Encoding::Direction { magnitude: 1.0 };
        let m = d.decode(&[std::f64::consts::FRAC_PI_2], 1).unwrap();
        assert!(m[0][0].abs() < 1e-12 && (m[0][1] - 1.0).abs() < 1e-12);
        let l = Encoding::DirectionLevels {
            levels: vec![0.5, 1.0],
        };
        let m = l.decode(&[0.0, 0.0, 0.2, 0.99], 2).unwrap();
        assert_eq!(m[0], [0.5, 0.0]);
        assert_eq!(m[1], [1.0, 0.0]);
    }
}
