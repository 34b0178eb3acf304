//! A body falling under gravity with grid damping follows z(t) = z0 − (g/γ)(t − (1 − e^(−γt))/γ)
//! (docs/model.md §6), in 2D and in 3D.

use magevo_mpm::*;

fn block<const D: usize>(per_axis: usize, lo: f64, size: f64) -> ParticleSet<D> {
    let mut ps = ParticleSet::new();
    let total = per_axis.pow(D as u32);
    let vol = size.powi(D as i32) / total as f64;
    for k in 0..total {
        let mut r = k;
        let mut x = Position::<D>::zeros();
        for d in (0..D).rev() {
            let i = r % per_axis;
            r /= per_axis;
            x[d] = lo + (i as f64 + 0.5) * size / per_axis as f64;
        }
        ps.push(ParticleInit {
            position: x,
            velocity: Vector::zeros(),
            volume: vol as Real,
            density: 1860.0,
            remanence: Vector::zeros(),
            material: 0,
            fixed: false,
            group: 0,
        });
    }
    ps
}

fn fall<const D: usize>() -> (f64, f64) {
    let (g, gamma, dt, steps) = (9.81, 180.0, 7e-7, 30_000u64);
    let mut gravity = vec![0.0; D];
    gravity[D - 1] = -g;
    let params = SimParams {
        dx: 1e-4,
        domain_nodes: vec![100; D],
        dt,
        gravity,
        damping: gamma,
        boundary: Boundary::default(),
        fixed_regions: vec![],
        max_cfl: 0.5,
        symmetry_plane: None,
        flip: 0.0,
        f_from_shape_gradient: false,
        particle_floor: None,
        viscosity: 0.0,
    };
    let mat = Material::NeoHookean(NeoHookean::new(28166.0, 20.0 * 28166.0));
    let ps = block::<D>(6, 5e-3, 0.6e-3);
    let z0 = ps.mean_position(|_| true).unwrap()[D - 1];
    let mut sim = Simulation::new(params, vec![mat], ps).unwrap();
    for _ in 0..steps {
        sim.step(&Vector::zeros()).unwrap();
    }
    let t = sim.time();
    let z = sim.particles().mean_position(|_| true).unwrap()[D - 1];
    let exact = z0 - (g / gamma) * (t - (1.0 - (-gamma * t).exp()) / gamma);
    (z0 - z, z0 - exact)
}

fn check(drop: f64, exact: f64) {
    let rel = (drop - exact).abs() / exact;
    assert!(
        rel < 0.01,
        "fell {drop:.6e} m, closed form {exact:.6e} m (error {:.3}%)",
        rel * 100.0
    );
}

#[test]
fn free_fall_2d_matches_closed_form() {
    let (drop, exact) = fall::<2>();
    check(drop, exact);
}

#[test]
fn free_fall_3d_matches_closed_form() {
    let (drop, exact) = fall::<3>();
    check(drop, exact);
}
