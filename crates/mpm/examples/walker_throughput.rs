//! Quick throughput probe: a walker-sized block stepping on the floor under a field.
use magevo_mpm::*;
use std::time::Instant;

fn block<const D: usize>(n_per_axis: [usize; D], lo: [f64; D], size: [f64; D]) -> ParticleSet<D> {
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
        let mut br = Vector::<D>::zeros();
        br[D - 1] = 0.0778;
        ps.push(ParticleInit {
            position: x,
            velocity: Vector::zeros(),
            volume: vol as Real,
            density: 1860.0,
            remanence: br,
            material: 0,
            fixed: false,
            group: 0,
        });
    }
    ps
}

fn run<const D: usize>(ps: ParticleSet<D>, steps: usize) -> f64 {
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
    };
    let mat = Material::NeoHookean(NeoHookean::new(28166.0, 20.0 * 28166.0));
    let n = ps.len();
    let mut sim = Simulation::new(params, vec![mat], ps).unwrap();
    let mut b = Vector::<D>::zeros();
    b[0] = -0.005;
    let t = Instant::now();
    for _ in 0..steps {
        sim.step(&b).unwrap();
    }
    let s = t.elapsed().as_secs_f64();
    n as f64 * steps as f64 / s
}

fn main() {
    let p3 = block::<3>(
        [15, 76, 9],
        [3.0e-3, 3.8e-3, 1.74e-3],
        [1.5e-3, 3.7e-3, 0.185e-3],
    );
    println!(
        "3D particles {}: {:.2} M particle-steps/s",
        p3.len(),
        run(p3.clone(), 2000) / 1e6
    );
    let p2 = block::<2>([76, 9], [3.8e-3, 1.74e-3], [3.7e-3, 0.185e-3]);
    println!(
        "2D particles {}: {:.2} M particle-steps/s",
        p2.len(),
        run(p2.clone(), 20000) / 1e6
    );
}
