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
    /// A no-slip floor formulated per unit time rather than per step: the normal component is
    /// removed (as `Slip`) and the tangential velocity relaxes toward zero with time constant
    /// `time_s`, v_t ← v_t·exp(−dt/time_s). `Stick` removes the whole tangential velocity of every
    /// node it acts on at every step, so its grip grows with the number of steps per second and the
    /// walker's distance has no limit as dt → 0 (docs/validation.md, "The step"); this rule's grip
    /// is a rate, the same for every dt well below `time_s`.
    Grip {
        /// Relaxation time of the tangential velocity, s (> 0). Smaller is a firmer grip; the
        /// result converges in dt only for dt well below it.
        time_s: f64,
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
    /// The fraction of the tangential velocity the rule keeps over a step `dt`:
    /// exp(−dt/time_s) for `Grip`, 1 (unused) for the per-step rules. Computed once per step, not
    /// once per node.
    pub fn kept_over(&self, dt: Real) -> Real {
        match *self {
            WallRule::Grip { time_s } => (-(dt as f64) / time_s).exp() as Real,
            _ => 1.0,
        }
    }

    /// Applies the rule to velocity `v` moving into a wall normal to `axis`, over a step whose
    /// [`Self::kept_over`] is `kept` (which only the per-time rule, `Grip`, reads).
    #[inline(always)]
    pub fn apply_over<const D: usize>(&self, v: &mut Vector<D>, axis: usize, kept: Real) {
        match *self {
            WallRule::Grip { .. } => {
                v[axis] = 0.0;
                *v *= kept;
            }
            _ => self.apply(v, axis),
        }
    }

    /// Whether the rule needs the step (`apply_over`); the frozen baseline kernel cannot run it.
    pub fn is_per_time(&self) -> bool {
        matches!(self, WallRule::Grip { .. })
    }

    /// Applies a per-step rule to velocity `v` moving into a wall normal to `axis`. `Grip`, which
    /// needs the step, is left to [`Self::apply_over`]; here it acts as `Slip`.
    #[inline(always)]
    pub fn apply<const D: usize>(&self, v: &mut Vector<D>, axis: usize) {
        match *self {
            WallRule::Grip { .. } => v[axis] = 0.0,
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
            WallRule::Grip { time_s } if !(time_s.is_finite() && time_s > 0.0) => {
                Err(format!("grip time_s must be finite and > 0, got {time_s}"))
            }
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

    #[test]
    fn grip_relaxes_tangential_speed_per_unit_time() {
        // Two steps of dt/2 remove what one step of dt does: the rule is a rate.
        let rule = WallRule::Grip { time_s: 1e-5 };
        let mut one = Vector::<2>::new(1.0, -0.5);
        rule.apply_over(&mut one, 1, rule.kept_over(2e-6));
        let mut two = Vector::<2>::new(1.0, -0.5);
        rule.apply_over(&mut two, 1, rule.kept_over(1e-6));
        rule.apply_over(&mut two, 1, rule.kept_over(1e-6));
        assert_eq!(one[1], 0.0);
        assert!((one[0] - (-0.2f64).exp() as Real).abs() < 1e-6, "{one:?}");
        assert!((one[0] - two[0]).abs() < 1e-6, "{one:?} {two:?}");
        assert!(WallRule::Grip { time_s: 0.0 }.validate().is_err());
        assert!(WallRule::Grip { time_s: 1e-5 }.validate().is_ok());
    }
}
