//! One simulation on several threads, the frozen baseline kernel, and the symmetry plane.
//!
//! Threads: every thread count gives particle state bit-identical to the serial step, through a
//! snapshot and restore too, and so does the frozen copy of the step that `magevo bench` measures
//! against. Symmetry plane: half of a symmetric body against the plane follows the full body to
//! round-off.

mod common;
use common::*;
use magevo_mpm::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A 3D strip of 3 segments (x width 0.6 mm, y length 1.2 mm, z thickness 0.2 mm) resting on the
/// floor under gravity and damping, its remanence turning in the y–z plane; the strip's width is
/// centred on `centre_x`. With `jitter` the particles are moved at random inside their lattice
/// cells, so that nothing is symmetric by accident.
fn strip_3d(centre_x: f64, jitter: bool) -> (SimParams, Vec<Material>, ParticleSet<3>) {
    let dx = 1e-4;
    let params = SimParams {
        dx,
        domain_nodes: vec![40, 50, 20],
        dt: 7e-7,
        gravity: vec![0.0, 0.0, -9.81],
        damping: 180.0,
        boundary: Boundary::default(),
        fixed_regions: vec![],
        max_cfl: 0.5,
        symmetry_plane: None,
        flip: 0.0,
        f_from_shape_gradient: false,
        particle_floor: None,
        viscosity: 0.0,
    };
    let mut ps = ParticleSet::<3>::new();
    let br = 0.0778;
    let dirs = [[0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]];
    for (s, dir) in dirs.iter().enumerate() {
        push_block(
            &mut ps,
            &BlockSpec::<3> {
                lo: [centre_x - 0.3e-3, 2e-3 + s as f64 * 0.4e-3, 0.12e-3],
                size: [0.6e-3, 0.4e-3, 0.2e-3],
                spacing: 0.5 * dx,
                density: 1860.0,
                remanence: [0.0, br * dir[0], br * dir[1]],
                material: 0,
                group: s as u32,
            },
        );
    }
    if jitter {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for x in ps.x.iter_mut() {
            for c in x.iter_mut() {
                *c += (rng.gen::<f64>() - 0.5) * 0.4 * 0.5 * dx;
            }
        }
    }
    (params, vec![walker_material()], ps)
}

/// The walker's field in the y–z plane of a 3D model, at time `t`.
fn field_3d(t: f64) -> Vector<3> {
    let b = walker_field_2d(t);
    Vector::<3>::new(0.0, b[0], b[1])
}

fn run(sim: &mut Simulation<3>, steps: usize) {
    for _ in 0..steps {
        let t = sim.time();
        sim.step(&field_3d(t + 0.05)).unwrap();
    }
}

fn with_threads(threads: usize, steps: usize) -> ParticleSet<3> {
    let (params, mats, ps) = strip_3d(2e-3, true);
    let mut sim = Simulation::new(params, mats, ps).unwrap();
    sim.set_threads(threads).unwrap();
    assert_eq!(sim.threads(), threads);
    run(&mut sim, steps);
    sim.particles().clone()
}

#[test]
fn every_thread_count_and_the_frozen_kernel_give_the_serial_bits() {
    let steps = 400;
    let serial = with_threads(1, steps);
    for threads in [2, 3, 4] {
        assert!(
            bit_identical(&with_threads(threads, steps), &serial),
            "{threads} threads differ from one"
        );
    }
    let (params, mats, ps) = strip_3d(2e-3, true);
    let mut frozen = Simulation::new(params, mats, ps).unwrap();
    frozen.set_kernel(StepKernel::FrozenBaseline).unwrap();
    run(&mut frozen, steps);
    assert!(
        bit_identical(frozen.particles(), &serial),
        "the frozen kernel differs from the current one"
    );
    println!(
        "threads: 1-4 threads and the frozen kernel agree after {steps} steps (hash {:016x})",
        fnv1a_positions(&serial)
    );
}

/// A body of two laws (every seventh particle linear-elastic), in x-layers of 81 particles so
/// that the threaded scatter's runs of particles start off the serial loop's batches of lanes: a
/// neo-Hookean particle's stress must not depend on which particles share its batch.
#[test]
fn a_body_of_mixed_laws_gives_the_serial_bits_on_every_thread_count() {
    let run_mixed = |threads: usize| {
        let (params, mut mats, _) = strip_3d(2e-3, false);
        mats.push(Material::LinearElastic(LinearElastic {
            shear_modulus: 28166.0,
            bulk_modulus: 20.0 * 28166.0,
        }));
        let mut ps = ParticleSet::<3>::new();
        push_block(
            &mut ps,
            &BlockSpec::<3> {
                lo: [1.7e-3, 2e-3, 0.12e-3],
                size: [0.6e-3, 1.35e-3, 0.15e-3],
                spacing: 0.5e-4,
                density: 1860.0,
                remanence: [0.0, 0.0778, 0.0],
                material: 0,
                group: 0,
            },
        );
        for (p, m) in ps.material.iter_mut().enumerate() {
            if p % 7 == 0 {
                *m = 1;
            }
        }
        let mut sim = Simulation::new(params, mats, ps).unwrap();
        sim.set_threads(threads).unwrap();
        run(&mut sim, 200);
        sim.particles().clone()
    };
    let serial = run_mixed(1);
    for threads in [2, 3] {
        assert!(
            bit_identical(&run_mixed(threads), &serial),
            "{threads} threads differ from one"
        );
    }
}

#[test]
fn a_threaded_2d_run_matches_the_serial_one() {
    let run = |threads| strip_2d_after(threads, Simd::detect(), false);
    let serial = run(1);
    assert!(bit_identical(&run(2), &serial));
    assert!(bit_identical(&run(3), &serial));
}

/// The particles of the small 2D strip after 1 500 steps under the walker's field, on `threads`
/// threads and instruction set `simd`, with F from the shape functions' gradient where `shape`.
fn strip_2d_after(threads: usize, simd: Simd, shape: bool) -> ParticleSet<2> {
    let (mut params, mats, ps) = small_strip_2d(3);
    params.f_from_shape_gradient = shape;
    let mut sim = Simulation::new(params, mats, ps).unwrap();
    sim.set_simd(simd).unwrap();
    sim.set_threads(threads).unwrap();
    for _ in 0..1500 {
        let t = sim.time();
        sim.step(&walker_field_2d(t + 0.05)).unwrap();
    }
    sim.particles().clone()
}

#[test]
fn a_snapshot_taken_on_two_threads_resumes_on_three_with_the_same_bits() {
    let serial = with_threads(1, 300);
    let (params, mats, ps) = strip_3d(2e-3, true);
    let mut sim = Simulation::new(params, mats, ps).unwrap();
    sim.set_threads(2).unwrap();
    run(&mut sim, 150);
    let json = serde_json::to_string(&sim.snapshot()).unwrap();
    let mut resumed = Simulation::from_snapshot(serde_json::from_str(&json).unwrap()).unwrap();
    resumed.set_threads(3).unwrap();
    run(&mut resumed, 150);
    assert!(bit_identical(resumed.particles(), &serial));
}

/// The particles of `ps` with x above `plane`, in order.
fn upper_half(ps: &ParticleSet<3>, plane: f64) -> (ParticleSet<3>, Vec<usize>) {
    let mut half = ParticleSet::<3>::new();
    let mut kept = Vec::new();
    for p in 0..ps.len() {
        if ps.x[p][0] > plane {
            half.push(init_of(ps, p));
            kept.push(p);
        }
    }
    (half, kept)
}

/// Runs the full symmetric strip and its upper half against the plane through its centre; returns
/// the largest position difference (m) between a half-model particle and the same particle of the
/// full model, and the largest displacement of any particle (m) for scale.
fn mirror_difference(centre_x: f64, steps: usize, threads: usize) -> (f64, f64) {
    let (params, mats, ps) = strip_3d(centre_x, false);
    let start = ps.x.clone();
    let mut full = Simulation::new(params.clone(), mats.clone(), ps.clone()).unwrap();
    run(&mut full, steps);
    let (half_ps, kept) = upper_half(&ps, centre_x);
    assert_eq!(2 * kept.len(), ps.len());
    let params = SimParams {
        symmetry_plane: Some(centre_x),
        ..params
    };
    let mut half = Simulation::new(params, mats, half_ps).unwrap();
    half.set_threads(threads).unwrap();
    run(&mut half, steps);
    let mut worst: f64 = 0.0;
    let mut moved: f64 = 0.0;
    for (h, &p) in kept.iter().enumerate() {
        worst = worst.max((half.particles().x[h] - full.particles().x[p]).abs().max());
        moved = moved.max((full.particles().x[p] - start[p]).abs().max());
    }
    (worst, moved)
}

#[test]
fn half_a_symmetric_body_against_the_plane_follows_the_full_body() {
    // A plane half-way between node planes (x = 20.5 dx) and one on a node plane (x = 20 dx).
    for centre in [2.05e-3, 2.0e-3] {
        let (worst, moved) = mirror_difference(centre, 600, 1);
        println!(
            "mirror at {centre} m: largest difference {worst:.3e} m, largest motion {moved:.3e} m"
        );
        assert!(moved > 1e-6, "the strip should move ({moved:e} m)");
        assert!(
            worst < 1e-4 * moved,
            "half model differs from full by {worst:e} m (motion {moved:e} m)"
        );
    }
}

#[test]
fn the_mirrored_model_is_thread_count_independent_too() {
    let run_half = |threads: usize| {
        let (params, mats, ps) = strip_3d(2.05e-3, false);
        let (half, _) = upper_half(&ps, 2.05e-3);
        let params = SimParams {
            symmetry_plane: Some(2.05e-3),
            ..params
        };
        let mut sim = Simulation::new(params, mats, half).unwrap();
        sim.set_threads(threads).unwrap();
        run(&mut sim, 300);
        sim.particles().clone()
    };
    let serial = run_half(1);
    assert!(bit_identical(&run_half(2), &serial));
    assert!(bit_identical(&run_half(3), &serial));
}

#[test]
fn the_symmetry_plane_refuses_what_it_cannot_mirror() {
    let (params, mats, ps) = strip_3d(2.05e-3, false);
    let (half, _) = upper_half(&ps, 2.05e-3);
    let with = |plane: f64, gravity: Vec<f64>| SimParams {
        symmetry_plane: Some(plane),
        gravity,
        ..params.clone()
    };
    let g = vec![0.0, 0.0, -9.81];
    let err = Simulation::new(with(2.03e-3, g.clone()), mats.clone(), half.clone()).unwrap_err();
    assert!(err.to_string().contains("symmetry_plane"), "{err}");
    let err = Simulation::new(
        with(2.05e-3, vec![1.0, 0.0, -9.81]),
        mats.clone(),
        half.clone(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("gravity"), "{err}");
    let mut sim = Simulation::new(with(2.05e-3, g), mats, half).unwrap();
    assert!(sim.set_kernel(StepKernel::FrozenBaseline).is_err());
    let err = sim.step(&Vector::<3>::new(1e-3, 0.0, 0.0)).unwrap_err();
    assert!(err.to_string().contains("field"), "{err}");
}

#[test]
fn the_wide_instruction_set_gives_the_baseline_bits() {
    let run_with = |simd: Simd, threads: usize| {
        let (params, mats, ps) = strip_3d(2e-3, true);
        let mut sim = Simulation::new(params, mats, ps).unwrap();
        sim.set_simd(simd).unwrap();
        sim.set_threads(threads).unwrap();
        run(&mut sim, 400);
        sim.particles().clone()
    };
    let baseline = run_with(Simd::Baseline, 1);
    let detected = Simd::detect();
    println!("simd: this CPU runs {detected:?}");
    assert!(bit_identical(&run_with(detected, 1), &baseline));
    assert!(bit_identical(&run_with(detected, 2), &baseline));
    assert!(bit_identical(
        &strip_2d_after(1, detected, false),
        &strip_2d_after(1, Simd::Baseline, false)
    ));
}

#[test]
fn flip_gives_the_same_bits_for_every_thread_count_instruction_set_and_from_a_snapshot() {
    let flip_sim = |threads: usize, simd: Simd| {
        let (params, mats, ps) = strip_3d(2e-3, true);
        let params = SimParams {
            flip: 1.0,
            ..params
        };
        let mut sim = Simulation::new(params, mats, ps).unwrap();
        sim.set_simd(simd).unwrap();
        sim.set_threads(threads).unwrap();
        sim
    };
    let mut serial = flip_sim(1, Simd::Baseline);
    run(&mut serial, 300);
    let serial = serial.particles().clone();
    // FLIP changes the motion (else this test would prove nothing about it).
    assert!(!bit_identical(&serial, &with_threads(1, 300)));
    for threads in [1, 2, 3] {
        let mut sim = flip_sim(threads, Simd::detect());
        run(&mut sim, 300);
        assert!(
            bit_identical(sim.particles(), &serial),
            "flip on {threads} threads differs from the serial baseline"
        );
    }
    let mut sim = flip_sim(2, Simd::detect());
    run(&mut sim, 150);
    let json = serde_json::to_string(&sim.snapshot()).unwrap();
    let mut resumed = Simulation::from_snapshot(serde_json::from_str(&json).unwrap()).unwrap();
    assert_eq!(resumed.params().flip, 1.0);
    resumed.set_threads(3).unwrap();
    run(&mut resumed, 150);
    assert!(bit_identical(resumed.particles(), &serial));
    // The frozen baseline kernel predates FLIP and says so.
    let mut frozen = flip_sim(1, Simd::Baseline);
    let e = frozen.set_kernel(StepKernel::FrozenBaseline).unwrap_err();
    assert!(e.to_string().contains("flip"), "{e}");
}

#[test]
fn f_from_the_shape_gradient_gives_the_serial_bits_on_every_thread_count_and_instruction_set() {
    let run_with = |threads: usize, simd: Simd| {
        let (mut params, mats, ps) = strip_3d(2e-3, true);
        params.f_from_shape_gradient = true;
        let mut sim = Simulation::new(params, mats, ps).unwrap();
        sim.set_simd(simd).unwrap();
        sim.set_threads(threads).unwrap();
        run(&mut sim, 200);
        sim
    };
    let serial = run_with(1, Simd::Baseline);
    for threads in [1, 2, 3] {
        assert!(bit_identical(
            run_with(threads, Simd::detect()).particles(),
            serial.particles()
        ));
    }
    // 2D has a form of its own (one vector for the four entries).
    assert!(bit_identical(
        &strip_2d_after(1, Simd::detect(), true),
        &strip_2d_after(1, Simd::Baseline, true)
    ));
    // It changes the strain: the affine update's state differs.
    assert!(!bit_identical(&with_threads(1, 200), serial.particles()));
    // The frozen baseline kernel predates it and says so.
    let (mut params, mats, ps) = strip_3d(2e-3, true);
    params.f_from_shape_gradient = true;
    let mut frozen = Simulation::new(params, mats, ps).unwrap();
    let e = frozen.set_kernel(StepKernel::FrozenBaseline).unwrap_err();
    assert!(e.to_string().contains("f_from_shape_gradient"), "{e}");
}

#[test]
fn flip_against_the_symmetry_plane_follows_the_full_body_on_any_thread_count() {
    let centre = 2.05e-3;
    let (params, mats, ps) = strip_3d(centre, false);
    let params = SimParams {
        flip: 1.0,
        ..params
    };
    let start = ps.x.clone();
    let mut full = Simulation::new(params.clone(), mats.clone(), ps.clone()).unwrap();
    run(&mut full, 400);
    let (half_ps, kept) = upper_half(&ps, centre);
    let half = |threads: usize| {
        let params = SimParams {
            symmetry_plane: Some(centre),
            ..params.clone()
        };
        let mut sim = Simulation::new(params, mats.clone(), half_ps.clone()).unwrap();
        sim.set_threads(threads).unwrap();
        run(&mut sim, 400);
        sim.particles().clone()
    };
    let one = half(1);
    assert!(bit_identical(&half(2), &one));
    let (mut worst, mut moved) = (0.0f64, 0.0f64);
    for (h, &p) in kept.iter().enumerate() {
        worst = worst.max((one.x[h] - full.particles().x[p]).abs().max());
        moved = moved.max((full.particles().x[p] - start[p]).abs().max());
    }
    println!("flip mirror: largest difference {worst:.3e} m, largest motion {moved:.3e} m");
    assert!(moved > 1e-6, "the strip should move ({moved:e} m)");
    assert!(
        worst < 1e-4 * moved,
        "half differs from full by {worst:e} m"
    );
}
