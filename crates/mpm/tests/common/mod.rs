//! Helpers shared by the validation tests: body builders, parameter sets, hashes and the
//! magnetic torque. Each test file uses a subset, hence the `dead_code` allowance.
#![allow(dead_code)]

use magevo_mpm::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Parameters with no gravity, no damping and the default (stick) walls.
pub fn quiet_params<const D: usize>(dx: f64, domain_nodes: usize, dt: f64) -> SimParams {
    SimParams {
        dx,
        domain_nodes: vec![domain_nodes; D],
        dt,
        gravity: vec![0.0; D],
        damping: 0.0,
        boundary: Boundary::default(),
        fixed_regions: vec![],
        max_cfl: 0.5,
        symmetry_plane: None,
        flip: 0.0,
        f_from_shape_gradient: false,
        particle_floor: None,
        viscosity: 0.0,
    }
}

/// How to fill a box with particles.
#[derive(Clone, Copy, Debug)]
pub struct BlockSpec<const D: usize> {
    /// Lower corner, m.
    pub lo: [f64; D],
    /// Edge lengths, m.
    pub size: [f64; D],
    /// Particle spacing along each axis, m (a regular lattice, cell-centred in the box).
    pub spacing: f64,
    /// Density, kg/m³.
    pub density: Real,
    /// Referential remanence, T.
    pub remanence: [Real; D],
    /// Material index.
    pub material: u16,
    /// Group label.
    pub group: u32,
}

/// Appends a regular lattice of particles filling `spec`'s box; returns how many were added.
///
/// Each particle carries the volume of its lattice cell, so the total volume is the box's.
pub fn push_block<const D: usize>(ps: &mut ParticleSet<D>, spec: &BlockSpec<D>) -> usize {
    let counts: [usize; D] =
        std::array::from_fn(|d| (spec.size[d] / spec.spacing).round().max(1.0) as usize);
    let step: [f64; D] = std::array::from_fn(|d| spec.size[d] / counts[d] as f64);
    let vol: f64 = step.iter().product();
    let total: usize = counts.iter().product();
    for k in 0..total {
        let mut r = k;
        let mut x = Position::<D>::zeros();
        for d in (0..D).rev() {
            let i = r % counts[d];
            r /= counts[d];
            x[d] = spec.lo[d] + (i as f64 + 0.5) * step[d];
        }
        ps.push(ParticleInit {
            position: x,
            velocity: Vector::zeros(),
            volume: vol as Real,
            density: spec.density,
            remanence: Vector::from_fn(|d, _| spec.remanence[d]),
            material: spec.material,
            fixed: false,
            group: spec.group,
        });
    }
    total
}

/// A rigid-body velocity field v = v0 + ω × (x − c) plus a seeded random perturbation of
/// amplitude `noise` (m/s), applied to every particle (C is left at zero).
pub fn set_velocities<const D: usize>(
    ps: &mut ParticleSet<D>,
    v0: [f64; D],
    omega: [f64; 3],
    noise: f64,
    seed: u64,
) {
    let c = ps.mean_position(|_| true).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for p in 0..ps.len() {
        let r = ps.x[p] - c;
        let mut v = [0.0f64; D];
        if D == 2 {
            // ω along the out-of-plane axis (element 0 of `omega`).
            v[0] = v0[0] - omega[0] * r[1];
            v[1] = v0[1] + omega[0] * r[0];
        } else {
            let rr = [r[0], r[1], r[2]];
            let w = omega;
            let cr = [
                w[1] * rr[2] - w[2] * rr[1],
                w[2] * rr[0] - w[0] * rr[2],
                w[0] * rr[1] - w[1] * rr[0],
            ];
            for d in 0..3 {
                v[d] = v0[d] + cr[d];
            }
        }
        for vd in v.iter_mut() {
            *vd += noise * (rng.gen::<f64>() * 2.0 - 1.0);
        }
        ps.v[p] = Vector::from_fn(|d, _| v[d] as Real);
    }
}

/// Total magnetic body torque Σ V (F B̃_r / μ0) × B in N·m (N·m per m of depth in 2D), in f64.
///
/// In 2D the out-of-plane component is element 0, with the sign convention of
/// [`Simulation::angular_momentum`].
pub fn magnetic_torque<const D: usize>(ps: &ParticleSet<D>, field: &Vector<D>) -> [f64; 3] {
    let b: Vec<f64> = field.iter().map(|&c| c as f64).collect();
    let mut t = [0.0f64; 3];
    for p in 0..ps.len() {
        let f = ps.f[p].map(|c| c as f64);
        let br = ps.remanence[p].map(|c| c as f64);
        let m = (f * br) * (ps.volume[p] as f64 / MU0);
        if D == 2 {
            t[0] += m[0] * b[1] - m[1] * b[0];
        } else {
            t[0] += m[1] * b[2] - m[2] * b[1];
            t[1] += m[2] * b[0] - m[0] * b[2];
            t[2] += m[0] * b[1] - m[1] * b[0];
        }
    }
    t
}

/// 64-bit FNV-1a over the little-endian bit patterns of every particle position component.
pub fn fnv1a_positions<const D: usize>(ps: &ParticleSet<D>) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for x in &ps.x {
        for c in x.iter() {
            for byte in c.to_bits().to_le_bytes() {
                h ^= byte as u64;
                h = h.wrapping_mul(0x0000_0100_0000_01b3);
            }
        }
    }
    h
}

/// True when two particle sets agree bit for bit in every state array.
pub fn bit_identical<const D: usize>(a: &ParticleSet<D>, b: &ParticleSet<D>) -> bool {
    let pos = |s: &ParticleSet<D>| {
        s.x.iter()
            .flat_map(|x| x.iter().map(|c| c.to_bits()).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    };
    let real = |v: &[Real]| v.iter().map(|c| c.to_bits() as u64).collect::<Vec<_>>();
    let vecs = |v: &[Vector<D>]| {
        v.iter()
            .flat_map(|x| x.iter().map(|c| c.to_bits() as u64).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    };
    let mats = |v: &[Matrix<D>]| {
        v.iter()
            .flat_map(|x| x.iter().map(|c| c.to_bits() as u64).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    };
    pos(a) == pos(b)
        && vecs(&a.v) == vecs(&b.v)
        && mats(&a.c) == mats(&b.c)
        && mats(&a.f) == mats(&b.f)
        && mats(&a.f_lo) == mats(&b.f_lo)
        && real(&a.mass) == real(&b.mass)
        && real(&a.volume) == real(&b.volume)
        && vecs(&a.remanence) == vecs(&b.remanence)
        && a.material == b.material
        && a.fixed == b.fixed
        && a.group == b.group
}

/// The walker's elastomer (docs/model.md §1): G = 28 166 Pa, K = 20 G.
pub fn walker_material() -> Material {
    Material::NeoHookean(NeoHookean::new(28166.0, 20.0 * 28166.0))
}

/// A small version of the walker in 2D: a strip of 3 segments (1.2 mm × 0.2 mm) with remanence
/// turning by 90° per segment, resting on the floor (its bottom 0.12 mm up, inside the stick
/// layers), under gravity, damping γ = 180 s⁻¹ and the stick floor, at dx = 0.1 mm and the
/// thesis's dt = 7e-7 s. Particles are jittered inside their
/// lattice cells with a fixed seed, so nothing is symmetric by accident.
pub fn small_strip_2d(seed: u64) -> (SimParams, Vec<Material>, ParticleSet<2>) {
    let dx = 1e-4;
    let params = SimParams {
        dx,
        domain_nodes: vec![60, 30],
        dt: 7e-7,
        gravity: vec![0.0, -9.81],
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
    let mut ps = ParticleSet::<2>::new();
    let br = 0.0778;
    let dirs = [[0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]];
    for (s, dir) in dirs.iter().enumerate() {
        push_block(
            &mut ps,
            &BlockSpec::<2> {
                lo: [2e-3 + s as f64 * 0.4e-3, 0.12e-3],
                size: [0.4e-3, 0.2e-3],
                spacing: 0.5 * dx,
                density: 1860.0,
                remanence: [br * dir[0], br * dir[1]],
                material: 0,
                group: s as u32,
            },
        );
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for x in ps.x.iter_mut() {
        for c in x.iter_mut() {
            *c += (rng.gen::<f64>() - 0.5) * 0.4 * 0.5 * dx;
        }
    }
    (params, vec![walker_material()], ps)
}

/// The walker's field program of docs/model.md §2 (text version) at time `t`, in the y–z plane.
pub fn walker_field_2d(t: f64) -> Vector<2> {
    let f = 10.0;
    let s = (t * f).fract();
    let m = 8e-3 * s;
    let th = std::f64::consts::PI * (1.0 + s / 4.0);
    Vector::<2>::new((m * th.cos()) as Real, (m * th.sin()) as Real)
}

/// The description of particle `p` of `ps` (its position, velocity, volume, density, remanence,
/// material, clamp and group) for pushing it into another set.
pub fn init_of<const D: usize>(ps: &ParticleSet<D>, p: usize) -> ParticleInit<D> {
    ParticleInit {
        position: ps.x[p],
        velocity: ps.v[p],
        volume: ps.volume[p],
        density: ps.mass[p] / ps.volume[p],
        remanence: ps.remanence[p],
        material: ps.material[p],
        fixed: ps.fixed[p],
        group: ps.group[p],
    }
}
