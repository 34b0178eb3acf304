//! Snapshot and restore (issue 2): stopping, snapshotting, restoring (directly and through a
//! serde_json round trip of the `Snapshot`) and continuing gives particle state bit-identical to a
//! run that never stopped, in 2D and 3D, with gravity, damping, the stick floor and a field on.

mod common;
use common::*;
use magevo_mpm::*;

fn field_3d(t: f64) -> Vector<3> {
    let b = walker_field_2d(t);
    Vector::<3>::new(0.0, b[0], b[1])
}

fn check<const D: usize>(
    sim0: Simulation<D>,
    field: impl Fn(f64) -> Vector<D>,
    before: usize,
    after: usize,
) {
    let mut straight = sim0.clone();
    for _ in 0..before + after {
        let t = straight.time();
        straight.step(&field(t)).unwrap();
    }
    let mut first = sim0;
    for _ in 0..before {
        let t = first.time();
        first.step(&field(t)).unwrap();
    }
    let snap = first.snapshot();
    drop(first);
    let json = serde_json::to_string(&snap).unwrap();
    let from_json: Snapshot<D> = serde_json::from_str(&json).unwrap();
    assert_eq!(
        from_json, snap,
        "serde_json round trip changed the snapshot"
    );
    for (name, s) in [("direct", snap), ("json", from_json)] {
        let mut resumed = Simulation::from_snapshot(s).unwrap();
        assert_eq!(resumed.steps(), before as u64);
        for _ in 0..after {
            let t = resumed.time();
            resumed.step(&field(t)).unwrap();
        }
        assert_eq!(resumed.steps(), straight.steps());
        assert!(
            bit_identical(resumed.particles(), straight.particles()),
            "{D}D {name}: restored run differs from the uninterrupted one"
        );
        println!(
            "snapshot {D}D {name}: {before} + {after} steps, position hash {:016x} = {:016x}",
            fnv1a_positions(resumed.particles()),
            fnv1a_positions(straight.particles())
        );
    }
}

#[test]
fn snapshot_restore_is_bit_identical_2d() {
    let (params, mats, ps) = small_strip_2d(11);
    let sim = Simulation::new(params, mats, ps).unwrap();
    // Start the run mid-field-period so the field is non-zero across the snapshot.
    check(sim, |t| walker_field_2d(t + 0.05), 1500, 1500);
}

#[test]
fn snapshot_restore_is_bit_identical_3d() {
    let (params, mats, ps2) = small_strip_2d(12);
    // Extrude the 2D strip 4 layers deep in x.
    let mut ps = ParticleSet::<3>::new();
    for layer in 0..4 {
        for p in 0..ps2.len() {
            ps.push(ParticleInit {
                position: Position::<3>::new(
                    2e-3 + (layer as f64 + 0.5) * 0.5e-4,
                    ps2.x[p][0],
                    ps2.x[p][1],
                ),
                velocity: Vector::zeros(),
                volume: ps2.volume[p] * 0.5e-4,
                density: 1860.0,
                remanence: Vector::<3>::new(0.0, ps2.remanence[p][0], ps2.remanence[p][1]),
                material: 0,
                fixed: false,
                group: ps2.group[p],
            });
        }
    }
    let params = SimParams {
        domain_nodes: vec![60, 60, 30],
        gravity: vec![0.0, 0.0, -9.81],
        ..params
    };
    let sim = Simulation::new(params, mats, ps).unwrap();
    check(sim, |t| field_3d(t + 0.05), 300, 300);
}
