//! Error reporting (issue 2): a too-large dt is refused at construction naming `dt`; a particle
//! pushed out of the domain yields `LeftDomain` naming it; a NaN velocity yields `NonFinite`; after
//! an error the simulation refuses further steps with `AlreadyFailed` wrapping the first error.

mod common;
use common::*;
use magevo_mpm::*;

fn particle(x: f64, z: f64, v: [Real; 2]) -> ParticleInit<2> {
    ParticleInit {
        position: Position::<2>::new(x, z),
        velocity: Vector::<2>::new(v[0], v[1]),
        volume: 2.5e-9,
        density: 1860.0,
        remanence: Vector::zeros(),
        material: 0,
        fixed: false,
        group: 0,
    }
}

/// A 4×4 patch of particles at rest around (2 mm, 2 mm), plus whatever `extra` adds.
fn patch(extra: &[ParticleInit<2>]) -> ParticleSet<2> {
    let mut ps = ParticleSet::new();
    for i in 0..4 {
        for j in 0..4 {
            ps.push(particle(
                2e-3 + i as f64 * 5e-5,
                2e-3 + j as f64 * 5e-5,
                [0.0, 0.0],
            ));
        }
    }
    for p in extra {
        ps.push(*p);
    }
    ps
}

#[test]
fn too_large_dt_is_refused_naming_dt() {
    // c = √((K + 4G/3)/ρ) ≈ 18 m/s for the walker's material: dt·c/dx = 0.13 at 7e-7 s, so 7e-6 s
    // gives 1.3 > 0.5.
    let params = quiet_params::<2>(1e-4, 60, 7e-6);
    let err = Simulation::new(params, vec![walker_material()], patch(&[])).unwrap_err();
    println!("too-large dt: {err}");
    match &err {
        SimError::InvalidParameter { name, .. } => assert_eq!(name, "dt"),
        other => panic!("expected InvalidParameter naming dt, got {other:?}"),
    }
    assert_eq!(err.kind(), "invalid-parameter");
    // The same parameters with the thesis's step are accepted, and the report agrees.
    let params = quiet_params::<2>(1e-4, 60, 7e-7);
    let sim = Simulation::new(params, vec![walker_material()], patch(&[])).unwrap();
    let r = sim.cfl_report();
    assert!((r.cfl_number - 0.13).abs() < 0.01, "CFL {}", r.cfl_number);
}

/// A viscosity whose explicit stress the step cannot hold is refused at construction, naming the
/// viscosity and the step limit; a negative one is refused too.
#[test]
fn too_large_a_viscosity_for_the_step_is_refused_naming_viscosity() {
    for eta in [10.0, -1.0] {
        let params = SimParams {
            viscosity: eta,
            ..quiet_params::<2>(1e-4, 60, 7e-7)
        };
        let err = Simulation::new(params, vec![walker_material()], patch(&[])).unwrap_err();
        println!("viscosity {eta}: {err}");
        match &err {
            SimError::InvalidParameter { name, .. } => assert_eq!(name, "viscosity"),
            other => panic!("expected InvalidParameter naming viscosity, got {other:?}"),
        }
    }
    // ρ·dx²/(4η) = 9.3e-7 s at η = 5 Pa·s: the walker's step is accepted.
    let params = SimParams {
        viscosity: 5.0,
        ..quiet_params::<2>(1e-4, 60, 7e-7)
    };
    assert!(Simulation::new(params, vec![walker_material()], patch(&[])).is_ok());
}

#[test]
fn particle_leaving_the_domain_is_named() {
    // Particle 16 flies alone toward the high wall of axis 0 at 20 m/s (domain 60 nodes = 5.9 mm);
    // it starts 5 cells from the edge and crosses the last cells within ~30 steps.
    let lone = particle(5.4e-3, 2e-3, [20.0, 0.0]);
    let params = SimParams {
        boundary: Boundary {
            walls: WallRule::Slip,
            ..Boundary::default()
        },
        ..quiet_params::<2>(1e-4, 60, 7e-7)
    };
    let mut sim = Simulation::new(params, vec![walker_material()], patch(&[lone])).unwrap();
    let mut failure = None;
    for _ in 0..200 {
        if let Err(e) = sim.step(&Vector::zeros()) {
            failure = Some(e);
            break;
        }
    }
    let err = failure.expect("the particle never left the domain");
    println!("left domain: {err}");
    match &err {
        SimError::LeftDomain {
            particle, position, ..
        } => {
            assert_eq!(*particle, 16);
            assert_eq!(position.len(), 2);
            assert!(position[0] > 5.6e-3, "reported at {position:?}");
        }
        other => panic!("expected LeftDomain, got {other:?}"),
    }
    // Refused afterwards, wrapping the first error.
    match sim.step(&Vector::zeros()) {
        Err(SimError::AlreadyFailed(inner)) => assert_eq!(*inner, err),
        other => panic!("expected AlreadyFailed, got {other:?}"),
    }
    assert_eq!(
        sim.step(&Vector::zeros()).unwrap_err().kind(),
        "left-domain"
    );
    // A snapshot with a particle outside the domain is refused at construction too.
    let mut snap = sim.snapshot();
    snap.particles.x[3] = Position::<2>::new(-1e-3, 2e-3);
    match Simulation::from_snapshot(snap) {
        Err(SimError::LeftDomain { particle: 3, .. }) => {}
        other => panic!("expected LeftDomain for particle 3, got {other:?}"),
    }
}

#[test]
fn nan_velocity_is_non_finite_and_stops_the_run() {
    // Particle 16 sits alone, away from the patch, with a NaN velocity.
    let bad = particle(4e-3, 4e-3, [Real::NAN, 0.0]);
    let params = quiet_params::<2>(1e-4, 60, 7e-7);
    let mut sim = Simulation::new(params, vec![walker_material()], patch(&[bad])).unwrap();
    let err = sim.step(&Vector::zeros()).unwrap_err();
    println!("NaN velocity: {err}");
    match &err {
        SimError::NonFinite {
            particle,
            step,
            quantity,
            ..
        } => {
            assert_eq!(*particle, 16);
            assert_eq!(*step, 0);
            assert!(!quantity.is_empty());
        }
        other => panic!("expected NonFinite, got {other:?}"),
    }
    assert_eq!(err.kind(), "non-finite");
    for _ in 0..3 {
        match sim.step(&Vector::zeros()) {
            Err(SimError::AlreadyFailed(inner)) => assert_eq!(*inner, err),
            other => panic!("expected AlreadyFailed, got {other:?}"),
        }
    }
    assert_eq!(sim.steps(), 0, "a failed step must not count");
}
