//! Boundary rules applied to grid velocities at the domain walls and the floor.
//!
//! The floor is the low side of the last axis (z in 3D and in the 2D y–z plane). A node is "at" a
//! low wall when its index along the wall's axis is ≤ `layers − 1` (the original uses two layers:
//! z = 0 and z = dx), and at a high wall when its index is ≥ n − 1. A rule only acts on a node
//! moving *into* the wall; a node moving away is always free, so bodies can lift off.

use crate::math::{Real, Vector};
use serde::{Deserialize, Serialize};

/// What happens to a grid node that moves into a wall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "rule", rename_all = "kebab-case", deny_unknown_fields)]
pub enum WallRule {
    /// The original simulator's rule: the whole node velocity is set to zero (no sliding while in
    /// contact). Together with free lift-off this asymmetry is what lets the walker walk.
    Stick,
    /// Only the normal component is removed; the node slides freely along the wall.
    Slip,
    /// Coulomb friction with coefficient `mu`: the normal component is removed and the tangential
    /// speed reduced by μ·|v_n| (sticking when it would reverse).
    Friction {
        /// Friction coefficient μ ≥ 0. 0 is `Slip`; a large μ approaches `Stick`.
        mu: f64,
    },
}

/// The rules for the floor and for the other walls.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Boundary {
    /// Rule of the floor (low side of the last axis). Default: `Stick` (the original).
    pub floor: WallRule,
    /// Rule of every other wall, including the ceiling. Default: `Stick` (the original).
    pub walls: WallRule,
    /// Number of node layers at each low wall that the rule applies to. Default 2 (the original).
    pub low_layers: usize,
}

impl Default for Boundary {
    fn default() -> Self {
        Self {
            floor: WallRule::Stick,
            walls: WallRule::Stick,
            low_layers: 2,
        }
    }
}

impl WallRule {
    /// Applies the rule to velocity `v` moving into a wall normal to `axis`.
    #[inline(always)]
    pub fn apply<const D: usize>(&self, v: &mut Vector<D>, axis: usize) {
        match *self {
            WallRule::Stick => *v = Vector::zeros(),
            WallRule::Slip => v[axis] = 0.0,
            WallRule::Friction { mu } => {
                let vn = v[axis].abs();
                v[axis] = 0.0;
                let vt = v.norm();
                if vt > 0.0 {
                    let reduced = (vt - mu as Real * vn).max(0.0);
                    *v *= reduced / vt;
                }
            }
        }
    }

    /// Checks the parameters.
    pub fn validate(&self) -> Result<(), String> {
        match *self {
            WallRule::Friction { mu } if !(mu.is_finite() && mu >= 0.0) => Err(format!(
                "friction coefficient mu must be finite and >= 0, got {mu}"
            )),
            _ => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn friction_reduces_tangential_speed() {
        let mut v = Vector::<2>::new(1.0, -0.5);
        WallRule::Friction { mu: 0.5 }.apply(&mut v, 1);
        assert_eq!(v[1], 0.0);
        assert!((v[0] - 0.75).abs() < 1e-6);
        let mut v = Vector::<2>::new(0.1, -0.5);
        WallRule::Friction { mu: 0.5 }.apply(&mut v, 1);
        assert_eq!(v, Vector::<2>::zeros());
        let mut v = Vector::<2>::new(0.1, -0.5);
        WallRule::Slip.apply(&mut v, 1);
        assert_eq!(v, Vector::<2>::new(0.1, 0.0));
        WallRule::Stick.apply(&mut v, 1);
        assert_eq!(v, Vector::<2>::zeros());
    }
}
