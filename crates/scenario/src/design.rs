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
//!
//! A [`DesignSpace`] is an encoding plus any [`SearchKey`]s: real-valued scenario keys (the field's
//! frequency, say) searched together with the magnetization, one gene each after the encoding's.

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

    /// The genes that decode to `magnetization` (per segment, (y, z) in units of |B_r|), where
    /// the encoding can express it: every pair for `components` (each in [−1, 1]); for the
    /// angle encodings, pairs whose magnitude is the encoding's (`direction`) or one of its
    /// levels (`direction-levels`), within 0.1%, so that the thesis's human design (its
    /// 0.707 components have magnitude 0.99985) starts a search in every encoding. Angles come
    /// out in (−π, π]; a level gene sits in the middle of its level's bin.
    pub fn encode(&self, magnetization: &[[f64; 2]]) -> Result<Vec<f64>, String> {
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-3 * b;
        let angle = |m: &[f64; 2]| m[1].atan2(m[0]);
        match self {
            Encoding::Components => {
                if let Some((i, m)) = magnetization
                    .iter()
                    .enumerate()
                    .find(|(_, m)| m.iter().any(|c| !(-1.0..=1.0).contains(c)))
                {
                    return Err(format!(
                        "segment {i}'s magnetization {m:?} has a component outside [-1, 1]"
                    ));
                }
                Ok(magnetization.iter().flatten().copied().collect())
            }
            Encoding::Direction { magnitude } => magnetization
                .iter()
                .enumerate()
                .map(|(i, m)| {
                    let size = m[0].hypot(m[1]);
                    if close(size, *magnitude) {
                        Ok(angle(m))
                    } else {
                        Err(format!(
                            "segment {i}'s magnetization {m:?} has magnitude {size:.5}, not the \
                             encoding's magnitude {magnitude}"
                        ))
                    }
                })
                .collect(),
            Encoding::DirectionLevels { levels } => {
                let mut genes: Vec<f64> = magnetization.iter().map(angle).collect();
                for (i, m) in magnetization.iter().enumerate() {
                    let size = m[0].hypot(m[1]);
                    let Some(level) = levels.iter().position(|&l| close(size, l)) else {
                        return Err(format!(
                            "segment {i}'s magnetization {m:?} has magnitude {size:.5}, none of \
                             the encoding's levels {levels:?}"
                        ));
                    };
                    genes.push((level as f64 + 0.5) / levels.len() as f64);
                }
                Ok(genes)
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

/// A real-valued scenario key searched together with the magnetization, so that the body and,
/// say, its field program are designed together. The optimizer sees one gene in [−1, 1] that
/// maps linearly onto [`lower`, `upper`]; genes beyond [−1, 1] fold back (a triangle wave of
/// period 4), so that every real decodes to a value in range and encodings without a box
/// (angles) need none for these genes either.
///
/// [`lower`]: SearchKey::lower
/// [`upper`]: SearchKey::upper
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SearchKey {
    /// A dotted scenario key, as `--set` takes it, whose value is a real, e.g.
    /// "field.frequency_hz".
    pub key: String,
    /// The value at gene −1.
    pub lower: f64,
    /// The value at gene +1.
    pub upper: f64,
}

impl SearchKey {
    /// The value gene `g` stands for.
    pub fn value(&self, g: f64) -> f64 {
        let t = (g + 1.0).rem_euclid(4.0);
        let u = if t <= 2.0 { t - 1.0 } else { 3.0 - t };
        self.lower + 0.5 * (u + 1.0) * (self.upper - self.lower)
    }

    /// The gene of value `v`, clamped to [−1, 1] (the start of a search at a given value).
    pub fn gene(&self, v: f64) -> f64 {
        (2.0 * (v - self.lower) / (self.upper - self.lower) - 1.0).clamp(-1.0, 1.0)
    }
}

/// A decoded candidate: per-segment magnetizations and the values of the searched keys.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Design {
    /// Per segment (y, z) in units of |B_r|.
    pub magnetization: Vec<[f64; 2]>,
    /// (dotted scenario key, value) per [`SearchKey`], in their order.
    pub settings: Vec<(String, f64)>,
}

impl Design {
    /// The settings as `key=value` overrides ([`crate::overrides::set_real`]).
    pub fn overrides(&self) -> Vec<String> {
        self.settings
            .iter()
            .map(|(k, v)| crate::overrides::set_real(k, *v))
            .collect()
    }
}

/// What an optimizer searches: an encoding of the magnetization of `segments` segments, then
/// one gene per searched scenario key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DesignSpace {
    /// How the first genes become magnetizations.
    pub encoding: Encoding,
    /// Scenario keys searched after them.
    pub search_keys: Vec<SearchKey>,
    /// The robot's segments.
    pub segments: usize,
}

impl DesignSpace {
    /// Number of reals.
    pub fn dimension(&self) -> usize {
        self.encoding.dimension(self.segments) + self.search_keys.len()
    }

    /// Box bounds, when the encoding has them (the searched keys' genes then get [−1, 1]).
    pub fn bounds(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        self.encoding.bounds(self.segments).map(|(mut lo, mut hi)| {
            lo.extend(std::iter::repeat_n(-1.0, self.search_keys.len()));
            hi.extend(std::iter::repeat_n(1.0, self.search_keys.len()));
            (lo, hi)
        })
    }

    /// Decodes a vector; an error if its length is wrong or a value is not finite.
    pub fn decode(&self, x: &[f64]) -> Result<Design, String> {
        let n = self.encoding.dimension(self.segments);
        if x.len() != self.dimension() {
            return Err(format!(
                "a {} design of {} segments with {} searched keys has {} values, got {}",
                self.encoding.name(),
                self.segments,
                self.search_keys.len(),
                self.dimension(),
                x.len()
            ));
        }
        let magnetization = self.encoding.decode(&x[..n], self.segments)?;
        let genes = &x[n..];
        if genes.iter().any(|v| !v.is_finite()) {
            return Err(format!("design values must be finite, got {genes:?}"));
        }
        let settings = self
            .search_keys
            .iter()
            .zip(genes)
            .map(|(k, g)| (k.key.clone(), k.value(*g)))
            .collect();
        Ok(Design {
            magnetization,
            settings,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn search_keys_map_and_fold() {
        let k = SearchKey {
            key: "field.frequency_hz".into(),
            lower: 5.0,
            upper: 25.0,
        };
        assert_eq!(k.value(-1.0), 5.0);
        assert_eq!(k.value(0.0), 15.0);
        assert_eq!(k.value(1.0), 25.0);
        // Beyond the box the value folds back instead of leaving the range.
        assert_eq!(k.value(2.0), 15.0);
        assert_eq!(k.value(3.0), 5.0);
        assert_eq!(k.value(-2.0), 15.0);
        assert_eq!(k.value(-3.0), 25.0);
        assert_eq!(k.gene(10.0), -0.5);
        assert_eq!(k.gene(100.0), 1.0);
        let space = DesignSpace {
            encoding: Encoding::Components,
            search_keys: vec![k],
            segments: 1,
        };
        assert_eq!(space.dimension(), 3);
        assert_eq!(
            space.bounds().unwrap(),
            (vec![-1.0, -1.0, -1.0], vec![1.0, 1.0, 1.0])
        );
        let d = space.decode(&[0.5, -0.5, 0.0]).unwrap();
        assert_eq!(d.magnetization, vec![[0.5, -0.5]]);
        assert_eq!(d.overrides(), vec!["field.frequency_hz=15.0".to_string()]);
        assert!(space.decode(&[0.5, -0.5]).is_err());
        assert!(space.decode(&[0.5, -0.5, f64::NAN]).is_err());
        let angles = DesignSpace {
            encoding: Encoding::Direction { magnitude: 1.0 },
            ..space
        };
        assert_eq!(angles.bounds(), None);
        assert_eq!(angles.dimension(), 2);
    }

    #[test]
    fn the_human_design_encodes_in_every_encoding_and_decodes_back() {
        let human = crate::human_design();
        let encodings = [
            Encoding::Components,
            Encoding::Direction { magnitude: 1.0 },
            Encoding::DirectionLevels {
                levels: vec![0.5, 1.0],
            },
        ];
        for e in encodings {
            let genes = e.encode(&human).unwrap();
            assert_eq!(genes.len(), e.dimension(human.len()), "{}", e.name());
            for (m, back) in human.iter().zip(e.decode(&genes, human.len()).unwrap()) {
                assert!((m[0] - back[0]).abs() < 1e-3 && (m[1] - back[1]).abs() < 1e-3);
            }
        }
        let half = Encoding::Direction { magnitude: 0.5 };
        let err = half.encode(&human).unwrap_err();
        assert!(err.contains("segment 0") && err.contains("0.5"), "{err}");
        let levels = Encoding::DirectionLevels { levels: vec![0.25] };
        assert!(levels.encode(&human).unwrap_err().contains("levels"));
        assert!(Encoding::Components.encode(&[[1.5, 0.0]]).is_err());
    }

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
