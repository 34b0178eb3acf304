//! A magnetized block at rest with B̃_r ⟂ B starts to turn toward B with the angular acceleration
//! α = τ/I predicted from its geometry (issue 2): τ = V B_r B/μ0 and, for a box of extents b, c
//! across the rotation axis, I = ρ V (b² + c²)/12. Within 5%.
//!
//! The rotation angle is measured as the best-fit rigid rotation of the particles about their
//! centroid, θ = atan2(Σ m r0 × r, Σ m r0·r), sampled every step, and α from the least-squares fit
//! θ = α t²/2 over the run (a few elastic wave transits, so the fit averages the elastic ringing).
//! The MPM grid carries an extra inertia M·dx²/2 from the quadratic B-spline smearing (the APIC
//! spin term), printed as the refined prediction; the test holds the geometric one to 5%.

mod common;
use common::*;
use magevo_mpm::*;

struct Measured {
    alpha: f64,
    alpha_geometry: f64,
    alpha_grid: f64,
    theta_end: f64,
}

fn run<const D: usize>(size: [f64; 3], dx: f64, steps: usize) -> Measured {
    let rho: f64 = 1860.0;
    let (br, b) = (0.0778, 8e-3);
    let material = Material::NeoHookean(NeoHookean::new(2e6, 6e6));
    let c = ((6e6 + 4.0 / 3.0 * 2e6) / rho).sqrt();
    let dt = 0.4 * dx / c;
    let size_d: [f64; D] = std::array::from_fn(|d| size[d]);
    let lo: [f64; D] = std::array::from_fn(|d| 3e-3 - 0.5 * size[d]);
    let mut ps = ParticleSet::<D>::new();
    // Remanence along the first in-plane axis (y), field along the last (z): rotation about x.
    let mut rem = [0.0 as Real; D];
    rem[D - 2] = br as Real;
    push_block(
        &mut ps,
        &BlockSpec::<D> {
            lo,
            size: size_d,
            spacing: 0.5 * dx,
            density: rho as Real,
            remanence: rem,
            material: 0,
            group: 0,
        },
    );
    let nodes = (6e-3 / dx).ceil() as usize + 1;
    let mut sim = Simulation::new(quiet_params::<D>(dx, nodes, dt), vec![material], ps).unwrap();
    let mut field = Vector::<D>::zeros();
    field[D - 1] = b as Real;

    let p0 = sim.particles().clone();
    let c0 = p0.mean_position(|_| true).unwrap();
    let (ya, za) = (D - 2, D - 1);
    let angle = |ps: &ParticleSet<D>| {
        let c = ps.mean_position(|_| true).unwrap();
        let (mut cross, mut dot) = (0.0, 0.0);
        for p in 0..ps.len() {
            let m = ps.mass[p] as f64;
            let r0 = p0.x[p] - c0;
            let r = ps.x[p] - c;
            cross += m * (r0[ya] * r[za] - r0[za] * r[ya]);
            dot += m * (r0[ya] * r[ya] + r0[za] * r[za]);
        }
        cross.atan2(dot)
    };
    // Least squares θ = α t²/2: α = Σ θ t²/2 / Σ t⁴/4.
    let (mut num, mut den) = (0.0, 0.0);
    for _ in 0..steps {
        sim.step(&field).unwrap();
        let t = sim.time();
        let th = angle(sim.particles());
        num += th * 0.5 * t * t;
        den += 0.25 * t.powi(4);
    }
    let mass: f64 = p0.mass.iter().map(|&m| m as f64).sum();
    let volume: f64 = size_d.iter().product();
    let torque = volume * br * b / MU0;
    let (by, bz) = (size[ya], size[za]);
    let inertia = rho * volume * (by * by + bz * bz) / 12.0;
    Measured {
        alpha: num / den,
        alpha_geometry: torque / inertia,
        alpha_grid: torque / (inertia + mass * dx * dx / 2.0),
        theta_end: angle(sim.particles()),
    }
}

fn check(name: &str, m: &Measured) {
    let err = m.alpha / m.alpha_geometry - 1.0;
    let err_grid = m.alpha / m.alpha_grid - 1.0;
    println!(
        "{name}: α measured {:.4e} rad/s², τ/I geometry {:.4e} (error {:+.2}%, tol 5%), \
         τ/(I + M dx²/2) {:.4e} (error {:+.2}%); angle at the end {:.4} rad",
        m.alpha,
        m.alpha_geometry,
        100.0 * err,
        m.alpha_grid,
        100.0 * err_grid,
        m.theta_end
    );
    assert!(m.theta_end > 0.0, "{name}: turned away from the field");
    assert!(err.abs() < 0.05, "{name}: α off by {:.2}%", 100.0 * err);
}

#[test]
fn magnetized_block_turns_toward_field_2d() {
    // 1.2 mm × 0.6 mm (y × z) at dx = 0.05 mm: 1152 particles.
    let m = run::<2>([1.2e-3, 0.6e-3, 0.0], 5e-5, 600);
    check("block 2D", &m);
}

#[test]
fn magnetized_block_turns_toward_field_3d() {
    // 0.8 mm × 1.2 mm × 0.6 mm (x × y × z) at dx = 0.1 mm: 4608 particles.
    let m = run::<3>([0.8e-3, 1.2e-3, 0.6e-3], 1e-4, 300);
    check("block 3D", &m);
}
