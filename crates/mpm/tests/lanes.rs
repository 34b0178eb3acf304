//! The passes that move eight particles per AVX register (on CPUs with AVX2: the 2D
//! grid-to-particle, the 3D one after the stencil sums, and the stress pass's loads and stores)
//! give the per-particle path's bits: where batches hold clamped particles, where the last batch is
//! partial, where a particle fails in the middle of a batch (the same error, and the same state left
//! behind), with a viscosity, and in a body of two materials. On a CPU without AVX2 both runs take
//! the baseline path and the tests are trivial.

mod common;
use common::*;
use magevo_mpm::*;

/// The small 2D walker strip with particles 3, 4 and 21 clamped (two batches with a clamped
/// particle, the others free) and the last particle removed, so that the count is not a multiple
/// of eight.
fn strip() -> (SimParams, Vec<Material>, ParticleSet<2>) {
    let (params, mats, mut ps) = small_strip_2d(5);
    for p in [3, 4, 21] {
        ps.fixed[p] = true;
    }
    let n = ps.len();
    assert!(n % 8 == 0, "the strip has {n} particles");
    let ps = ps.subset(|p| p + 1 < n);
    (params, mats, ps)
}

fn run(simd: Simd, ps: ParticleSet<2>, steps: usize) -> (ParticleSet<2>, Option<String>) {
    let (params, mats, _) = strip();
    run_with(simd, params, mats, ps, steps)
}

/// `steps` steps under the walker's field (in the y–z plane in 3D) on the instruction set `simd`;
/// the particles at the end, and the error if a step failed.
fn run_with<const D: usize>(
    simd: Simd,
    params: SimParams,
    mats: Vec<Material>,
    ps: ParticleSet<D>,
    steps: usize,
) -> (ParticleSet<D>, Option<String>) {
    let mut sim = Simulation::new(params, mats, ps).unwrap();
    sim.set_simd(simd).unwrap();
    for _ in 0..steps {
        let b = walker_field_2d(sim.time() + 0.05);
        let field = Vector::<D>::from_fn(|d, _| if d + 2 < D { 0.0 } else { b[d + 2 - D] });
        if let Err(e) = sim.step(&field) {
            return (sim.particles().clone(), Some(e.to_string()));
        }
    }
    (sim.particles().clone(), None)
}

#[test]
fn the_lane_gather_gives_the_per_particle_bits_with_clamps_and_a_partial_batch() {
    let (_, _, ps) = strip();
    let (lanes, e1) = run(Simd::detect(), ps.clone(), 1500);
    let (scalar, e2) = run(Simd::Baseline, ps.clone(), 1500);
    assert_eq!((e1, e2), (None, None));
    assert!(bit_identical(&lanes, &scalar));
    // The clamped particles stayed where they were, and the others moved.
    for p in [3, 4, 21] {
        assert_eq!(lanes.x[p], ps.x[p]);
    }
    assert!(lanes.x[30] != ps.x[30]);
}

#[test]
fn a_particle_failing_inside_a_batch_leaves_the_per_particle_state_and_error() {
    let (_, _, mut ps) = strip();
    // A non-finite velocity spreads through the nodes of its stencil to the next G2P, where the
    // first particle in index order that gathers it fails: one in the middle of a batch.
    ps.v[45][0] = Real::NAN;
    let (lanes, e1) = run(Simd::detect(), ps.clone(), 10);
    let (scalar, e2) = run(Simd::Baseline, ps, 10);
    let e1 = e1.expect("the step fails");
    assert_eq!(Some(e1.clone()), e2);
    assert!(e1.contains("velocity"), "{e1}");
    assert!(bit_identical(&lanes, &scalar));
}

#[test]
fn a_particle_leaving_the_domain_inside_a_batch_leaves_the_per_particle_state_and_error() {
    let (_, _, strip) = strip();
    // A lone particle inserted as particle 29 (lane 5 of its batch), far from the strip and fast
    // enough (2.1 mm a step) to leave the 3 mm tall domain in its first step: the batch computes
    // everything before it finds that, so it must write nothing.
    let mut ps = strip.subset(|p| p < 29);
    ps.push(ParticleInit {
        position: Position::<2>::new(4.5e-3, 1.0e-3),
        velocity: Vector::<2>::new(0.0, 3000.0),
        volume: strip.volume[0],
        density: strip.mass[0] / strip.volume[0],
        remanence: Vector::<2>::zeros(),
        material: 0,
        fixed: false,
        group: 9,
    });
    for p in 29..strip.len() {
        ps.push(init_of(&strip, p));
    }
    let (lanes, e1) = run(Simd::detect(), ps.clone(), 10);
    let (scalar, e2) = run(Simd::Baseline, ps, 10);
    let e1 = e1.expect("the step fails");
    assert_eq!(Some(e1.clone()), e2);
    assert!(e1.contains("particle 29"), "{e1}");
    assert!(bit_identical(&lanes, &scalar));
}

#[test]
fn the_wide_stress_gives_the_baseline_bits_with_a_viscosity_and_two_materials() {
    let (params, mats, ps) = strip();
    viscosity_and_two_materials(params, mats, ps, 1500);
}

/// A viscosity, and a stiffer second elastomer for particles 10..13 (a batch of mixed materials)
/// and 40..48 (a whole batch of it): the lane forms give the baseline's bits, and the viscosity
/// acts (without it the run ends elsewhere).
fn viscosity_and_two_materials<const D: usize>(
    mut params: SimParams,
    mut mats: Vec<Material>,
    mut ps: ParticleSet<D>,
    steps: usize,
) {
    params.viscosity = 1.0;
    mats.push(Material::NeoHookean(NeoHookean::new(
        40000.0,
        20.0 * 40000.0,
    )));
    for p in (10..13).chain(40..48) {
        ps.material[p] = 1;
    }
    let run =
        |simd, params: &SimParams| run_with(simd, params.clone(), mats.clone(), ps.clone(), steps);
    let (lanes, e1) = run(Simd::detect(), &params);
    let (scalar, e2) = run(Simd::Baseline, &params);
    assert_eq!((e1, e2), (None, None));
    assert!(bit_identical(&lanes, &scalar));
    params.viscosity = 0.0;
    let (elastic, _) = run(Simd::detect(), &params);
    assert!(!bit_identical(&elastic, &lanes));
}

/// A 3D block of 12 × 12 × 4 particles on the floor under gravity and a field in the y–z plane,
/// particles 3, 4 and 100 clamped, and a lone particle inserted as particle 29 that leaves the
/// 2 mm tall domain in its first step where `leaving`; 577 particles (a partial last batch).
fn block_3d(leaving: bool) -> (SimParams, Vec<Material>, ParticleSet<3>) {
    let dx = 1e-4;
    let mut params = quiet_params::<3>(dx, 30, 7e-7);
    params.domain_nodes = vec![30, 30, 20];
    params.gravity = vec![0.0, 0.0, -9.81];
    params.damping = 180.0;
    let mut block = ParticleSet::<3>::new();
    push_block(
        &mut block,
        &BlockSpec::<3> {
            lo: [1.2e-3, 1.2e-3, 0.12e-3],
            size: [0.6e-3, 0.6e-3, 0.2e-3],
            spacing: 0.5 * dx,
            density: 1860.0,
            remanence: [0.0, 0.0778, 0.0],
            material: 0,
            group: 0,
        },
    );
    for p in [3, 4, 100] {
        block.fixed[p] = true;
    }
    let mut ps = ParticleSet::<3>::new();
    for p in 0..block.len() {
        if p == 29 {
            ps.push(ParticleInit {
                position: Position::<3>::new(0.5e-3, 2.4e-3, 1.0e-3),
                velocity: Vector::<3>::new(0.0, 0.0, if leaving { 3000.0 } else { 0.0 }),
                remanence: Vector::<3>::zeros(),
                group: 9,
                ..init_of(&block, 0)
            });
        }
        ps.push(init_of(&block, p));
    }
    (params, vec![walker_material()], ps)
}

fn run_3d(simd: Simd, leaving: bool, steps: usize) -> (ParticleSet<3>, Option<String>) {
    let (params, mats, ps) = block_3d(leaving);
    run_with(simd, params, mats, ps, steps)
}

#[test]
fn the_3d_lane_gather_gives_the_per_particle_bits_with_clamps_and_a_partial_batch() {
    let (lanes, e1) = run_3d(Simd::detect(), false, 300);
    let (scalar, e2) = run_3d(Simd::Baseline, false, 300);
    assert_eq!((e1, e2), (None, None));
    assert!(bit_identical(&lanes, &scalar));
    let (_, _, start) = block_3d(false);
    assert_eq!(lanes.x[101], start.x[101], "a clamped particle moved");
    assert!(lanes.x[200] != start.x[200]);
}

#[test]
fn a_3d_particle_leaving_the_domain_inside_a_batch_leaves_the_per_particle_state_and_error() {
    let (lanes, e1) = run_3d(Simd::detect(), true, 10);
    let (scalar, e2) = run_3d(Simd::Baseline, true, 10);
    let e1 = e1.expect("the step fails");
    assert_eq!(Some(e1.clone()), e2);
    assert!(e1.contains("particle 29"), "{e1}");
    assert!(bit_identical(&lanes, &scalar));
}

#[test]
fn the_wide_3d_stress_gives_the_baseline_bits_with_a_viscosity_and_two_materials() {
    let (params, mats, ps) = block_3d(false);
    viscosity_and_two_materials(params, mats, ps, 300);
}

#[test]
fn the_lane_gather_with_the_shape_gradient_gives_the_per_particle_bits() {
    let (mut params, mats, ps) = strip();
    params.f_from_shape_gradient = true;
    let (lanes, e1) = run_with(
        Simd::detect(),
        params.clone(),
        mats.clone(),
        ps.clone(),
        1500,
    );
    let (scalar, e2) = run_with(Simd::Baseline, params, mats.clone(), ps.clone(), 1500);
    assert_eq!((e1, e2), (None, None));
    assert!(bit_identical(&lanes, &scalar));
    let (affine, _) = run(Simd::detect(), ps, 1500);
    assert!(!bit_identical(&affine, &lanes));
}
