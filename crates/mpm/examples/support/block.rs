//! The walker-sized block shared by the examples and the benchmark: a regular lattice of
//! `n_per_axis` particles filling the box `lo .. lo + size` (m), elastomer density, and the
//! simulation they all step it in.

use magevo_mpm::*;

/// A block whose particles all carry 0.0778 T along the last axis.
#[allow(dead_code)]
pub fn block<const D: usize>(
    n_per_axis: [usize; D],
    lo: [f64; D],
    size: [f64; D],
) -> ParticleSet<D> {
    block_with(n_per_axis, lo, size, |_| {
        let mut br = Vector::<D>::zeros();
        br[D - 1] = 0.0778;
        br
    })
}

/// A block whose remanence is `remanence(position)`.
pub fn block_with<const D: usize>(
    n_per_axis: [usize; D],
    lo: [f64; D],
    size: [f64; D],
    remanence: impl Fn(&Position<D>) -> Vector<D>,
) -> ParticleSet<D> {
    let mut ps = ParticleSet::new();
    let total: usize = n_per_axis.iter().product();
    let vol = size.iter().product::<f64>() / total as f64;
    for k in 0..total {
        let mut r = k;
        let mut x = Position::<D>::zeros();
        for d in (0..D).rev() {
            let i = r % n_per_axis[d];
            r /= n_per_axis[d];
            x[d] = lo[d] + (i as f64 + 0.5) * size[d] / n_per_axis[d] as f64;
        }
        ps.push(ParticleInit {
            position: x,
            velocity: Vector::zeros(),
            volume: vol as Real,
            density: 1860.0,
            remanence: remanence(&x),
            material: 0,
            fixed: false,
            group: 0,
        });
    }
    ps
}

/// The block's simulation: a 250-node domain per axis at dx = 0.1 mm, dt = 0.7 µs, gravity along
/// the last axis, the walker's damping and neo-Hookean elastomer, the default (sticky) walls.
#[allow(dead_code)]
pub fn simulation<const D: usize>(ps: ParticleSet<D>) -> Simulation<D> {
    let mut gravity = vec![0.0; D];
    gravity[D - 1] = -9.81;
    let params = SimParams {
        dx: 1e-4,
        domain_nodes: vec![250; D],
        dt: 7e-7,
        gravity,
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
    let mat = Material::NeoHookean(NeoHookean::new(28166.0, 20.0 * 28166.0));
    Simulation::new(params, vec![mat], ps).expect("the block's simulation is valid")
}
