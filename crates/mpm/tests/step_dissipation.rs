//! Free vibration of the walker's strip (2D, no gravity, no damping, no contact) at several time
//! steps: how much of its motion the scheme itself dissipates per unit time, and whether that
//! depends on the step (docs/validation.md, "The step" and "FLIP"). The regression test runs in
//! CI; the table is a diagnostic, run by hand (STEP_FLIP sets `SimParams::flip`, default 0;
//! STEP_SHAPE=1 sets `SimParams::f_from_shape_gradient`):
//!
//!     STEP_CFLS="0.126,0.0315,0.0158" STEP_FLIP=1 cargo test -p magevo-mpm --release \
//!         --test step_dissipation -- --ignored --nocapture
//!
//! (add `--features f64` to see whether it is the f32 arithmetic).

mod common;
use common::*;
use magevo_mpm::*;

/// The strip's bending amplitude (max − min of the end's height above the centre's) in each 10 ms
/// window of `windows` (of 10 ms each), after a field normal to the strip is switched on at t = 0,
/// with FLIP fraction `flip`, and F from the shape functions' gradient where `shape`.
fn amplitudes(cfl: f64, flip: f64, windows: usize) -> Vec<f64> {
    amplitudes_with(cfl, flip, false, windows)
}

fn amplitudes_with(cfl: f64, flip: f64, shape: bool, windows: usize) -> Vec<f64> {
    let dx = 1e-4;
    let (length, thickness) = (3.7e-3, 0.185e-3);
    let material = walker_material();
    let c = timestep::wave_speed::<2>(&material, 1860.0);
    let dt = cfl * dx / c;
    let params = SimParams {
        flip,
        f_from_shape_gradient: shape,
        particle_floor: None,
        viscosity: 0.0,
        ..quiet_params::<2>(dx, 100, dt)
    };
    let mut ps = ParticleSet::<2>::new();
    // 2 per cell along, 6 across the thickness; the remanence along the strip.
    for i in 0..74 {
        for k in 0..11 {
            ps.push(ParticleInit {
                position: Position::<2>::new(
                    3e-3 + (i as f64 + 0.5) * length / 74.0,
                    4e-3 + (k as f64 + 0.5) * thickness / 11.0,
                ),
                velocity: Vector::zeros(),
                volume: (length / 74.0 * thickness / 11.0) as Real,
                density: 1860.0,
                // Opposite halves: the field bends the strip into an arch and exerts no net
                // torque, so nothing turns it as a whole.
                remanence: Vector::<2>::new(if i < 37 { 0.0778 } else { -0.0778 }, 0.0),
                material: 0,
                fixed: false,
                group: (i / 37) as u32,
            });
        }
    }
    let end: Vec<usize> = (0..ps.len()).filter(|&p| p < 2 * 11).collect();
    let centre: Vec<usize> = (0..ps.len())
        .filter(|&p| (36 * 11..38 * 11).contains(&p))
        .collect();
    let mut sim = Simulation::new(params, vec![material], ps).unwrap();
    let field = Vector::<2>::new(0.0, -5e-3);
    let (mut lo, mut hi) = (vec![f64::MAX; windows], vec![f64::MIN; windows]);
    while sim.time() < 0.01 * windows as f64 {
        sim.step(&field).unwrap();
        let w = ((sim.time() / 0.01) as usize).min(windows - 1);
        let z = |set: &[usize]| {
            let p = sim.particles();
            set.iter().map(|&i| p.x[i][1]).sum::<f64>() / set.len() as f64
        };
        let h = z(&end) - z(&centre);
        lo[w] = lo[w].min(h);
        hi[w] = hi[w].max(h);
    }
    (0..windows).map(|w| (hi[w] - lo[w]) * 1e3).collect()
}

/// APIC loses a fixed fraction of the strip's vibration per step, so a quarter of the step leaves
/// 59% of the amplitude in the second 10 ms (measured 0.677 against 1.151 mm); with FLIP the
/// amplitude no longer depends on the step (1.301 against 1.308 mm).
#[test]
fn flip_removes_the_per_step_loss_of_a_free_vibration() {
    let second_window = |cfl: f64, flip: f64| amplitudes(cfl, flip, 2)[1];
    let apic = second_window(0.0315, 0.0) / second_window(0.126, 0.0);
    let flip = second_window(0.0315, 1.0) / second_window(0.126, 1.0);
    println!("amplitude at CFL 0.0315 over CFL 0.126, 10-20 ms: APIC {apic:.3}, FLIP {flip:.3}");
    assert!(
        apic < 0.7,
        "APIC should lose more at the smaller step ({apic})"
    );
    assert!(
        (flip - 1.0).abs() < 0.02,
        "FLIP should not depend on the step ({flip})"
    );
}

#[test]
#[ignore = "a diagnostic table, a minute; run by hand"]
fn free_vibration_against_the_step() {
    let cfls: Vec<f64> = std::env::var("STEP_CFLS")
        .unwrap_or_else(|_| "0.25,0.126,0.063,0.0315,0.0158".into())
        .split(',')
        .map(|s| s.parse().unwrap())
        .collect();
    println!(
        "| CFL | 0–10 ms | 10–20 ms | 20–30 ms | 30–40 ms |  (end − centre height, max − min, mm)"
    );
    let flip: f64 = std::env::var("STEP_FLIP").map_or(0.0, |s| s.parse().unwrap());
    let shape = std::env::var("STEP_SHAPE").is_ok_and(|s| s == "1");
    for cfl in cfls {
        let a = amplitudes_with(cfl, flip, shape, 4);
        println!(
            "| {cfl} | {:.4} | {:.4} | {:.4} | {:.4} |",
            a[0], a[1], a[2], a[3]
        );
    }
}

/// A clamped particle keeps a zero velocity with FLIP (the blend leaves it to grid-to-particle),
/// its neighbours move, and a FLIP fraction outside [0, 1] is refused with the parameter's name.
#[test]
fn flip_leaves_clamped_particles_still_and_refuses_a_fraction_outside_0_1() {
    let (params, mats, mut ps) = small_strip_2d(3);
    let clamped: Vec<usize> = (0..ps.len()).filter(|&p| ps.x[p][0] < 2.1e-3).collect();
    assert!(!clamped.is_empty() && clamped.len() < ps.len());
    for &p in &clamped {
        ps.fixed[p] = true;
    }
    let params = SimParams {
        flip: 1.0,
        ..params
    };
    let mut sim = Simulation::new(params.clone(), mats.clone(), ps.clone()).unwrap();
    for _ in 0..500 {
        let t = sim.time();
        sim.step(&walker_field_2d(t + 0.05)).unwrap();
    }
    let v = &sim.particles().v;
    assert!(clamped.iter().all(|&p| v[p] == Vector::<2>::zeros()));
    assert!(
        v.iter().any(|v| v.norm() > 1e-4),
        "the free particles should move"
    );
    for bad in [-0.1, 1.5, f64::NAN] {
        let e = Simulation::new(
            SimParams {
                flip: bad,
                ..params.clone()
            },
            mats.clone(),
            ps.clone(),
        )
        .unwrap_err();
        assert!(e.to_string().contains("flip"), "{bad}: {e}");
    }
}
