//! A block of the walker's elastomer and thickness sliding on the friction floor (2D, gravity, no
//! damping), pushed to v0 = 10 mm/s after it has settled: Coulomb's law stops it after v0²/(2μg).
//! The grid's friction stops it short, by more the larger μ, dx and dt (docs/validation.md,
//! "Friction floor"); the floor on the particles (`SimParams::particle_floor`) stops it where
//! Coulomb says at every dx. Diagnostic table, by hand:
//!
//!     cargo test -p magevo-mpm --release --test friction_slide -- --ignored --nocapture

mod common;
use common::*;
use magevo_mpm::*;

/// (sliding distance, m; the block's lowest particle's height above the floor at rest, m; the
/// analytic distance v0²/(2μg), m) for a block of the walker's thickness at grid spacing `dx`,
/// on the grid floor or, given its height in m, on a floor on the particles (the block's lowest
/// particles' height is then measured from that plane).
fn slide(dx: f64, cfl: f64, mu: f64, v0: f64, particle_floor: Option<f64>) -> (f64, f64, f64) {
    let g = 9.81;
    let material = walker_material();
    let c = timestep::wave_speed::<2>(&material, 1860.0);
    let dt = cfl * dx / c;
    let mut params = quiet_params::<2>(dx, (3e-3 / dx).round() as usize, dt);
    params.gravity = vec![0.0, -g];
    params.boundary = Boundary {
        floor: WallRule::Friction { mu },
        ..Boundary::default()
    };
    params.particle_floor = particle_floor;
    let mut ps = ParticleSet::<2>::new();
    push_block(
        &mut ps,
        &BlockSpec {
            lo: [1e-3, particle_floor.unwrap_or(2.0 * dx)],
            size: [1e-3, 0.185e-3],
            spacing: dx / 4.0,
            density: 1860.0,
            remanence: [0.0, 0.0],
            material: 0,
            group: 0,
        },
    );
    let mut sim = Simulation::new(params, vec![material], ps).unwrap();
    let zero = Vector::<2>::zeros();
    // Settle for 20 ms, then push the whole block along the floor.
    while sim.time() < 0.02 {
        sim.step(&zero).unwrap();
    }
    let rest = sim
        .particles()
        .x
        .iter()
        .map(|x| x[1])
        .fold(f64::MAX, f64::min)
        - particle_floor.unwrap_or(0.0);
    let mut snap = sim.snapshot();
    for v in snap.particles.v.iter_mut() {
        *v = Vector::<2>::new(v0 as Real, 0.0);
    }
    for c in snap.particles.c.iter_mut() {
        *c = Matrix::<2>::zeros();
    }
    let mut sim = Simulation::from_snapshot(snap).unwrap();
    let y0 = sim.particles().mean_position(|_| true).unwrap()[0];
    let stop = v0 / (mu * g);
    let start = sim.time();
    while sim.time() < start + 3.0 * stop {
        sim.step(&zero).unwrap();
    }
    let y1 = sim.particles().mean_position(|_| true).unwrap()[0];
    (y1 - y0, rest, v0 * v0 / (2.0 * mu * g))
}

/// μ = 0.5 at the thesis's CFL number: within 3% of Coulomb's distance at dx = 0.1 mm (measured
/// −2.7%) and closer at 0.05 mm (−1.2%); the block rests with its lowest particles about 2 dx above
/// the floor, on the top of the two node layers the floor rule acts on (measured 2.12–2.13 dx).
#[test]
fn a_block_sliding_on_the_friction_floor_stops_near_where_coulomb_says() {
    let (coarse, rest, want) = slide(1e-4, 0.126, 0.5, 0.01, None);
    let (fine, _, _) = slide(5e-5, 0.126, 0.5, 0.01, None);
    let err = |d: f64| d / want - 1.0;
    println!(
        "slides {:.3} / {:.3} um at dx 0.1 / 0.05 mm against {:.3} um; rests {:.2} dx up",
        coarse * 1e6,
        fine * 1e6,
        want * 1e6,
        rest / 1e-4
    );
    assert!(
        err(coarse).abs() < 0.03,
        "dx 0.1 mm: {:+.2}%",
        100.0 * err(coarse)
    );
    assert!(
        err(fine).abs() < err(coarse).abs(),
        "dx 0.05 mm ({:+.2}%) no closer than 0.1 mm ({:+.2}%)",
        100.0 * err(fine),
        100.0 * err(coarse)
    );
    assert!(
        (2.0..2.25).contains(&(rest / 1e-4)),
        "rests {} dx up",
        rest / 1e-4
    );
}

/// The same block on a floor on the particles 0.3 mm up: it rests with its lowest particles on
/// the plane, and slides within 1% of Coulomb's distance at dx 0.1 and 0.05 mm alike (measured
/// +0.34% / +0.42%), where the grid floor stops it short by 2.7% / 1.2%.
#[test]
fn on_the_particle_floor_the_block_stops_where_coulomb_says_at_every_dx() {
    let floor = Some(3e-4);
    let (coarse, rest, want) = slide(1e-4, 0.126, 0.5, 0.01, floor);
    let (fine, rest_fine, _) = slide(5e-5, 0.126, 0.5, 0.01, floor);
    let err = |d: f64| d / want - 1.0;
    println!(
        "slides {:.3} / {:.3} um at dx 0.1 / 0.05 mm against {:.3} um ({:+.2}% / {:+.2}%); rests {:e} / {:e} m above the plane",
        coarse * 1e6,
        fine * 1e6,
        want * 1e6,
        100.0 * err(coarse),
        100.0 * err(fine),
        rest,
        rest_fine
    );
    for (dx, e) in [(0.1, err(coarse)), (0.05, err(fine))] {
        assert!(e.abs() < 0.01, "dx {dx} mm: {:+.2}%", 100.0 * e);
    }
    assert_eq!(rest, 0.0, "the lowest particle rests on the plane");
    assert_eq!(rest_fine, 0.0, "the lowest particle rests on the plane");
}

#[test]
#[ignore = "diagnostic table"]
fn sliding_block_table() {
    let mut cases = vec![];
    for &mu in &[0.25, 0.5, 1.0] {
        for &dx in &[1e-4, 7e-5, 5e-5] {
            cases.push((mu, dx, 0.126));
        }
    }
    cases.extend([(1.0, 1e-4, 0.063), (1.0, 1e-4, 0.0315)]);
    for (mu, dx, cfl) in cases {
        {
            let (d, rest, want) = slide(dx, cfl, mu, 0.01, None);
            println!(
                "mu {mu}, CFL {cfl}, dx {:.2} mm: slides {:.3} um (Coulomb {:.3} um, {:+.1}%), rests {:.1} um above the floor ({:.2} dx)",
                dx * 1e3,
                d * 1e6,
                want * 1e6,
                100.0 * (d / want - 1.0),
                rest * 1e6,
                rest / dx
            );
        }
    }
}
