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

/// A 1 × 0.185 mm block of the walker's elastomer (4 particles per cell per axis) with its lower
/// left corner at (`x0`, the floor), on the friction floor μ (on the grid or, given its height in
/// m, on the particles) at grid spacing `dx` and step `cfl`·dx/c, in a domain `length` m wide with
/// velocity damping `damping` (1/s), FLIP at the relaxation time `flip_time` (s; 0 is APIC) and
/// the material's viscosity `viscosity` (Pa·s), settled under gravity for 20 ms.
fn settled_block(
    dx: f64,
    cfl: f64,
    mu: f64,
    particle_floor: Option<f64>,
    (length, x0): (f64, f64),
    (damping, flip_time, viscosity): (f64, f64, f64),
) -> Simulation<2> {
    let material = walker_material();
    let c = timestep::wave_speed::<2>(&material, 1860.0);
    let dt = cfl * dx / c;
    let mut params = quiet_params::<2>(dx, (length / dx).round() as usize, dt);
    params.gravity = vec![0.0, -9.81];
    params.damping = damping;
    params.boundary = Boundary {
        floor: WallRule::Friction { mu },
        ..Boundary::default()
    };
    params.particle_floor = particle_floor;
    if flip_time > 0.0 {
        params.flip = (-dt / flip_time).exp();
    }
    params.viscosity = viscosity;
    let mut ps = ParticleSet::<2>::new();
    push_block(
        &mut ps,
        &BlockSpec {
            lo: [x0, particle_floor.unwrap_or(2.0 * dx)],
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
    while sim.time() < 0.02 {
        sim.step(&zero).unwrap();
    }
    sim
}

/// (sliding distance, m; the block's lowest particle's height above the floor at rest, m; the
/// analytic distance v0²/(2μg), m) for a block of the walker's thickness at grid spacing `dx`,
/// on the grid floor or, given its height in m, on a floor on the particles (the block's lowest
/// particles' height is then measured from that plane).
fn slide(dx: f64, cfl: f64, mu: f64, v0: f64, particle_floor: Option<f64>) -> (f64, f64, f64) {
    let g = 9.81;
    let zero = Vector::<2>::zeros();
    // Settled, then the whole block pushed along the floor.
    let sim = settled_block(dx, cfl, mu, particle_floor, (3e-3, 1e-3), (0.0, 0.0, 0.0));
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

/// The walker's damping, 1/s (the grid update's velocity damping).
const WALKER_DAMPING: f64 = 180.0;

/// The block of [`slide`], settled on a floor on the particles 0.3 mm up and then driven along it
/// for `duration` s by a tangential body force `load(t)·μ·g`, t from the end of the settling,
/// held over each 0.5 ms, with the walker's damping γ: its mean displacement, and that of a rigid
/// block under Coulomb's law, the same force and damping (1 µs steps: it slides with
/// v' = f − μ·g·sign(v) − γ·v, sticks where |f| ≤ μ·g at rest, and kinetic friction stops it
/// rather than reversing it), in m.
fn driven(dx: f64, cfl: f64, mu: f64, duration: f64, load: impl Fn(f64) -> f64) -> (f64, f64) {
    driven_with(dx, cfl, mu, duration, 0.0, load)
}

/// [`driven`] with FLIP at the relaxation time `flip_time` (s; 0 is APIC).
fn driven_with(
    dx: f64,
    cfl: f64,
    mu: f64,
    duration: f64,
    flip_time: f64,
    load: impl Fn(f64) -> f64,
) -> (f64, f64) {
    let g = 9.81;
    let zero = Vector::<2>::zeros();
    // A long domain, so that the walls never come within reach of the sliding block.
    let mut sim = settled_block(
        dx,
        cfl,
        mu,
        Some(3e-4),
        (8e-3, 3.5e-3),
        (WALKER_DAMPING, flip_time, 0.0),
    );
    let (start, hold) = (sim.time(), 5e-4);
    let y0 = sim.particles().mean_position(|_| true).unwrap()[0];
    let (mut x, mut v, h) = (0.0f64, 0.0f64, 1e-6);
    let mut t = 0.0;
    while t < duration - 1e-12 {
        let f = load(t) * mu * g;
        let mut snap = sim.snapshot();
        snap.params.gravity = vec![f, -g];
        sim = Simulation::from_snapshot(snap).unwrap();
        while sim.time() < start + t + hold - 1e-12 {
            sim.step(&zero).unwrap();
        }
        for _ in 0..(hold / h).round() as usize {
            let sliding = v != 0.0;
            let a = if sliding {
                f - mu * g * v.signum() - WALKER_DAMPING * v
            } else if f.abs() > mu * g {
                f - mu * g * f.signum()
            } else {
                0.0
            };
            let mut v1 = v + a * h;
            if sliding && v1 * v <= 0.0 && f.abs() <= mu * g {
                v1 = 0.0;
            }
            x += 0.5 * (v + v1) * h;
            v = v1;
        }
        t += hold;
    }
    let y1 = sim.particles().mean_position(|_| true).unwrap()[0];
    (y1 - y0, x)
}

/// Past its friction limit (a tangential force of 1.2·μ·g, μ = 1 as in `accurate`), the block on
/// the particle floor slides as a rigid Coulomb block within 2% at dx = 0.1 mm for a step from
/// CFL 0.063 to 0.25 (measured +0.65%, +0.90%, +1.39% at 0.063, 0.126, 0.252): at `accurate`'s dx
/// the contact's friction does not depend on the step, so the walker's step dependence there
/// (docs/validation.md, "The floor's reach") comes from elsewhere.
#[test]
fn driven_past_its_friction_limit_the_block_slides_as_coulomb_says_for_any_step() {
    let mut errs = Vec::new();
    for cfl in [0.063, 0.126, 0.252] {
        let (d, want) = driven(1e-4, cfl, 1.0, 0.02, |_| 1.2);
        errs.push((cfl, d / want - 1.0));
    }
    println!("driven block, dx 0.1 mm: (CFL, error) {errs:?}");
    for (cfl, e) in errs {
        assert!(e.abs() < 0.02, "CFL {cfl}: {:+.2}%", 100.0 * e);
    }
}

/// The same at dx 0.1 and 0.05 mm and four steps, and through stick and slip: the force
/// 1.5·μ·g·sin(2π·10 Hz·t) over 0.1 s, a field cycle of the walker (the block slides one way and
/// back, the rigid block 0.44 mm each way, and sticks in between; what is left is the difference). By hand:
///
///     cargo test -p magevo-mpm --release --test friction_slide -- --ignored --nocapture driven_block_table
#[test]
#[ignore = "diagnostic table"]
fn driven_block_table() {
    let wave = |t: f64| 1.5 * (2.0 * std::f64::consts::PI * 10.0 * t).sin();
    for dx in [1e-4, 5e-5] {
        for cfl in [0.252, 0.126, 0.063, 0.0315] {
            let (d, want) = driven(dx, cfl, 1.0, 0.02, |_| 1.2);
            let (dw, wantw) = driven(dx, cfl, 1.0, 0.1, wave);
            println!(
                "dx {:.2} mm, CFL {cfl}: 1.2 mu g for 20 ms: {:.2} um, rigid {:.2} um ({:+.1}%); the \
                 cycle: {:.2} um, rigid {:.2} um ({:+.2} um)",
                dx * 1e3,
                d * 1e6,
                want * 1e6,
                100.0 * (d / want - 1.0),
                dw * 1e6,
                wantw * 1e6,
                (dw - wantw) * 1e6
            );
        }
    }
}

/// The driven block with FLIP at τ = 1/γ (`physics.flip_time_s` = 5.6 ms, where FLIP on the grid
/// floor made the walker converge in the step) on the particle floor, beside APIC: the contact
/// and FLIP do not combine yet (docs/validation.md, "FLIP meets the particle floor"). By hand:
///
///     cargo test -p magevo-mpm --release --test friction_slide -- --ignored --nocapture flip_block_table
#[test]
#[ignore = "diagnostic table"]
fn flip_block_table() {
    let wave = |t: f64| 1.5 * (2.0 * std::f64::consts::PI * 10.0 * t).sin();
    for flip_time in [0.0, 1.0 / WALKER_DAMPING] {
        for cfl in [0.252, 0.126, 0.063] {
            let (d, want) = driven_with(1e-4, cfl, 1.0, 0.02, flip_time, |_| 1.2);
            let (dw, wantw) = driven_with(1e-4, cfl, 1.0, 0.1, flip_time, wave);
            println!(
                "flip_time {:.2} ms, CFL {cfl}: 1.2 mu g for 20 ms: {:.2} um, rigid {:.2} um \
                 ({:+.1}%); the cycle: {:+.2} um from the rigid block",
                flip_time * 1e3,
                d * 1e6,
                want * 1e6,
                100.0 * (d / want - 1.0),
                (dw - wantw) * 1e6
            );
        }
    }
}

/// How far the block slides once it has landed, m: settled on the particle floor (μ = 1, the
/// walker's damping, viscosity `viscosity` Pa·s) at grid spacing `dx` and step `cfl`·dx/c, lifted
/// 0.1 mm and thrown along the floor at 20 mm/s, it falls for about 5 ms, lands at about 33 mm/s
/// with about 8 mm/s along the floor, and stops; the slide is what it moves after 5.3 ms (just
/// after the landing) until 30 ms. A rigid Coulomb block stops where it lands (μ·v_n > v_t).
fn landing_slide(dx: f64, cfl: f64, viscosity: f64) -> f64 {
    let sim = settled_block(
        dx,
        cfl,
        1.0,
        Some(3e-4),
        (8e-3, 3.5e-3),
        (WALKER_DAMPING, 0.0, viscosity),
    );
    let mut snap = sim.snapshot();
    for x in snap.particles.x.iter_mut() {
        x[1] += 1e-4;
    }
    for v in snap.particles.v.iter_mut() {
        *v = Vector::<2>::new(0.02, 0.0);
    }
    for c in snap.particles.c.iter_mut() {
        *c = Matrix::<2>::zeros();
    }
    let mut sim = Simulation::from_snapshot(snap).unwrap();
    let (t0, zero) = (sim.time(), Vector::<2>::zeros());
    let mean_y = |sim: &Simulation<2>| sim.particles().mean_position(|_| true).unwrap()[0];
    while sim.time() < t0 + 5.3e-3 {
        sim.step(&zero).unwrap();
    }
    let landed = mean_y(&sim);
    while sim.time() < t0 + 0.03 {
        sim.step(&zero).unwrap();
    }
    mean_y(&sim) - landed
}

/// The landing: without a viscosity the elastic block rebounds from the compression wave through
/// its thickness, more the finer the step (at dx 0.1 mm it slides 0.71, 3.19, 4.14, 5.29 µm after
/// landing at CFL 0.252, 0.126, 0.063, 0.0315; at 0.05 mm up to 9.45 µm), so how far it slides
/// depends on the step; with η = 5 Pa·s (`SimParams::viscosity`) it lands dead and stops where it
/// lands, as a rigid Coulomb block does, at every stable step (0.00, 0.03, 0.05 µm at CFL 0.126,
/// 0.063, 0.0315; 0.252 is past the viscous limit ρ·dx²/(4η)). Held here: the slides at CFL 0.126
/// and 0.0315 differ by more than 1 µm without the viscosity and by less than 0.3 µm with it.
#[test]
fn with_a_viscosity_the_landing_does_not_depend_on_the_step() {
    let elastic = [0.126, 0.0315].map(|cfl| landing_slide(1e-4, cfl, 0.0));
    let viscous = [0.126, 0.0315].map(|cfl| landing_slide(1e-4, cfl, 5.0));
    println!(
        "slide after landing (um), CFL 0.126 / 0.0315: elastic {elastic:?}, viscous {viscous:?}"
    );
    assert!(
        (elastic[1] - elastic[0]).abs() > 1e-6,
        "elastic {elastic:?}"
    );
    assert!(
        (viscous[1] - viscous[0]).abs() < 3e-7,
        "viscous {viscous:?}"
    );
}

/// The landing slide against the step, the grid spacing and the viscosity. By hand:
///
///     cargo test -p magevo-mpm --release --test friction_slide -- --ignored --nocapture landing_table
#[test]
#[ignore = "diagnostic table"]
fn landing_table() {
    for (dx, eta) in [
        (1e-4, 0.0),
        (1e-4, 1.0),
        (1e-4, 5.0),
        (5e-5, 0.0),
        (5e-5, 1.0),
    ] {
        let row: Vec<String> = [0.252, 0.126, 0.063, 0.0315]
            .iter()
            .map(|&cfl| {
                let c = timestep::wave_speed::<2>(&walker_material(), 1860.0);
                let dt = cfl * dx / c;
                if eta > 0.0 && dt > timestep::viscous_stable_dt(1860.0, dx, eta) {
                    "unstable".to_string()
                } else {
                    format!("{:.2}", landing_slide(dx, cfl, eta) * 1e6)
                }
            })
            .collect();
        println!("dx {:.2} mm, eta {eta} Pa s: slide after landing (um) at CFL 0.252, 0.126, 0.063, 0.0315: {row:?}", dx * 1e3);
    }
}
