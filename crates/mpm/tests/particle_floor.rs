//! The floor that acts on the particles (`SimParams::particle_floor`): no particle ends a step
//! below it, the bits are the same for any thread count and from a snapshot, and a plane within
//! the grid floor's reach or above a particle is refused. (Its friction against Coulomb's law is
//! tests/friction_slide.rs.)

mod common;
use common::*;
use magevo_mpm::*;

const FLOOR: f64 = 3e-4;

/// The small 2D strip lifted 0.2 mm, onto a friction floor on the particles 0.3 mm up.
fn strip_on_the_particle_floor() -> Simulation<2> {
    let (mut params, mats, mut ps) = small_strip_2d(5);
    params.boundary.floor = WallRule::Friction { mu: 1.0 };
    params.particle_floor = Some(FLOOR);
    for x in ps.x.iter_mut() {
        x[1] += 2e-4;
    }
    Simulation::new(params, mats, ps).unwrap()
}

fn run(sim: &mut Simulation<2>, steps: usize) {
    for _ in 0..steps {
        let t = sim.time();
        sim.step(&walker_field_2d(t + 0.05)).unwrap();
    }
}

#[test]
fn the_strip_stays_on_the_particle_floor_with_the_same_bits_for_any_thread_count_and_from_a_snapshot(
) {
    let mut serial = strip_on_the_particle_floor();
    run(&mut serial, 1500);
    let lowest = serial
        .particles()
        .x
        .iter()
        .map(|x| x[1])
        .fold(f64::MAX, f64::min);
    let resting = serial
        .particles()
        .x
        .iter()
        .filter(|x| x[1] == FLOOR)
        .count();
    assert!(
        lowest >= FLOOR,
        "a particle ended below the plane: {lowest:e} m"
    );
    assert!(resting > 0, "no particle rests on the plane");
    for threads in [2, 3] {
        let mut sim = strip_on_the_particle_floor();
        sim.set_threads(threads).unwrap();
        run(&mut sim, 1500);
        assert!(
            bit_identical(sim.particles(), serial.particles()),
            "{threads} threads differ from one"
        );
    }
    let mut first = strip_on_the_particle_floor();
    run(&mut first, 700);
    let json = serde_json::to_string(&first.snapshot()).unwrap();
    let mut resumed = Simulation::<2>::from_snapshot(serde_json::from_str(&json).unwrap()).unwrap();
    run(&mut resumed, 800);
    assert!(bit_identical(resumed.particles(), serial.particles()));
}

#[test]
fn a_particle_floor_within_the_grid_floors_reach_or_above_a_particle_is_refused() {
    let (mut params, mats, ps) = small_strip_2d(5);
    // Two node layers at dx 0.1 mm reach 0.25 mm up.
    params.particle_floor = Some(2.4e-4);
    let e = Simulation::new(params.clone(), mats.clone(), ps.clone()).unwrap_err();
    assert!(e.to_string().contains("particle_floor"), "{e}");
    assert!(e.to_string().contains("2.5e-4"), "{e}");
    // The strip's particles start about 0.12 mm up, below a plane at 0.3 mm.
    params.particle_floor = Some(FLOOR);
    let e = Simulation::new(params, mats, ps).unwrap_err();
    assert!(e.to_string().contains("particle floor"), "{e}");
}

#[test]
fn the_frozen_baseline_refuses_a_particle_floor() {
    let mut sim = strip_on_the_particle_floor();
    let e = sim.set_kernel(StepKernel::FrozenBaseline).unwrap_err();
    assert!(e.to_string().contains("particle floor"), "{e}");
}
