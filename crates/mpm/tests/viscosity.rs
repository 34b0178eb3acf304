//! The viscous stress (`SimParams::viscosity`) acts alike on both of the stress pass's paths: the
//! lanes of eight neo-Hookean particles and the scalar path every other law takes (here the linear
//! elastic one). A block of the walker's elastomer, free in space, starts with a seeded random
//! velocity field, so that its cell-scale modes ring; the viscosity must take the same share of
//! that motion's kinetic energy through either path, since at these small strains the two laws
//! are the same elastic body. (The landing test in friction_slide.rs holds what the viscosity is
//! for; this one holds that no law is left without it.)

mod common;
use common::*;
use magevo_mpm::*;

/// The block's kinetic energy (J per m of depth) after 300 steps of 7e-7 s at dx = 0.1 mm, with
/// the viscosity `eta` (Pa·s) and the walker's moduli under `law`.
fn kinetic_energy_left(law: Material, eta: f64) -> f64 {
    let mut params = quiet_params::<2>(1e-4, 40, 7e-7);
    params.viscosity = eta;
    let mut ps = ParticleSet::<2>::new();
    push_block(
        &mut ps,
        &BlockSpec {
            lo: [1.5e-3, 1.5e-3],
            size: [1e-3, 0.4e-3],
            spacing: 2.5e-5,
            density: 1860.0,
            remanence: [0.0, 0.0],
            material: 0,
            group: 0,
        },
    );
    set_velocities(&mut ps, [0.0, 0.0], [0.0; 3], 1e-3, 7);
    let mut sim = Simulation::new(params, vec![law], ps).unwrap();
    for _ in 0..300 {
        sim.step(&Vector::<2>::zeros()).unwrap();
    }
    let ps = sim.particles();
    (0..ps.len())
        .map(|p| 0.5 * ps.mass[p] as f64 * ps.v[p].norm_squared() as f64)
        .sum()
}

/// Measured: 0.9409 of the energy kept through the lanes, 0.9415 through the scalar path (1 without
/// the viscosity, by construction of the ratio).
#[test]
fn the_viscosity_damps_alike_through_the_lanes_and_the_scalar_path() {
    let (g, k) = (28166.0, 20.0 * 28166.0);
    let laws = [
        Material::NeoHookean(NeoHookean::new(g, k)),
        Material::LinearElastic(LinearElastic {
            shear_modulus: g,
            bulk_modulus: k,
        }),
    ];
    let kept = laws.map(|law| kinetic_energy_left(law, 5.0) / kinetic_energy_left(law, 0.0));
    println!(
        "kinetic energy kept with 5 Pa s: neo-Hookean (lanes) {:.4}, linear (scalar) {:.4}",
        kept[0], kept[1]
    );
    for k in kept {
        assert!(k < 0.97, "the viscosity damped too little: {kept:?}");
    }
    assert!((kept[0] / kept[1] - 1.0).abs() < 0.02, "{kept:?}");
}
