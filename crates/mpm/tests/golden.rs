//! Golden test (issue 2): the FNV-1a hash of the particle positions' bit patterns after a short 2D
//! run of a small magnetized strip on the floor (gravity, damping, stick floor, the walker's field).
//!
//! Any change to the arithmetic of a step (operation order, fused multiply-adds, precision) changes
//! the hash. Re-mint GOLDEN only with a stated reason in the commit message (what changed in the
//! arithmetic and why the new result is as valid as the old), never just to make the test pass.

mod common;
use common::*;
use magevo_mpm::*;

/// Minted on the engine whose G2P updates F as a compensated sum (`ParticleSet::f_lo`, the fix of
/// the f32 creep), f32 `Real`, x86-64, no target-cpu flags. History: 0x974870933631d3f2 (1468c2a),
/// 0x08aad220997451c6 (4-lane stress batches, 177c8cc).
#[cfg(not(feature = "f64"))]
const GOLDEN: Option<u64> = Some(0x8ca5_9dfd_b908_f33f);
/// The `f64` build is not pinned yet: the test only prints its hash.
#[cfg(feature = "f64")]
const GOLDEN: Option<u64> = None;

#[test]
fn golden_strip_on_floor_2d() {
    let (params, mats, ps) = small_strip_2d(3);
    let mut sim = Simulation::new(params, mats, ps).unwrap();
    for _ in 0..3000 {
        let t = sim.time();
        sim.step(&walker_field_2d(t + 0.05)).unwrap();
    }
    let h = fnv1a_positions(sim.particles());
    let c = sim.particles().mean_position(|_| true).unwrap();
    println!(
        "golden: {} particles, 3000 steps, mean position ({:.6e}, {:.6e}) m, hash {h:#018x}",
        sim.particles().len(),
        c[0],
        c[1]
    );
    if let Some(golden) = GOLDEN {
        assert_eq!(
            h, golden,
            "golden hash changed: got {h:#018x}, minted {golden:#018x}"
        );
    }
}
