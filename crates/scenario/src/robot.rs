//! Building the particles of a strip robot from its configuration.

use crate::config::{RobotConfig, SamplingConfig};
use magevo_mpm::{ParticleInit, ParticleSet, Position, Real, Vector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The axes of the model among (x, y, z): 3D uses all three, 2D the y–z plane.
pub fn model_axes(dim: usize) -> &'static [usize] {
    if dim == 2 {
        &[1, 2]
    } else {
        &[0, 1, 2]
    }
}

/// The box of segment `i` in mm: (lower corner, size), in 3D coordinates.
pub fn segment_box(robot: &RobotConfig, i: usize) -> ([f64; 3], [f64; 3]) {
    let seg_len = robot.length_mm / robot.segments as f64;
    let lo = [
        robot.origin_mm[0],
        robot.origin_mm[1] + i as f64 * seg_len,
        robot.origin_mm[2],
    ];
    (lo, [robot.width_mm, seg_len, robot.thickness_mm])
}

/// Fills every segment with particles and gives them the segment's material and remanence.
///
/// `materials[i]` is (index into the material table, density) of segment i; `magnetization[i]` is
/// the segment's (y, z) in units of `robot.remanence_t`; `clamped` says whether a point (mm, 3D) is
/// inside a clamp.
pub fn build_particles<const D: usize>(
    robot: &RobotConfig,
    sampling: &SamplingConfig,
    dx_mm: f64,
    materials: &[(u16, f64)],
    magnetization: &[[f64; 2]],
    clamped: &dyn Fn(&[f64; 3]) -> bool,
) -> ParticleSet<D> {
    let axes = model_axes(D);
    let mut rng = ChaCha8Rng::seed_from_u64(sampling.seed);
    let mut ps = ParticleSet::new();
    for seg in 0..robot.segments {
        let (lo, size) = segment_box(robot, seg);
        let volume_mm: f64 = axes.iter().map(|&a| size[a]).product();
        let points: Vec<[f64; 3]> = if sampling.kind == "random" {
            // The original's count: floor(density × volume), uniform in the box.
            let cell = dx_mm.powi(D as i32);
            let n = ((sampling.per_cell * volume_mm / cell) as usize).max(1);
            (0..n)
                .map(|_| {
                    let mut p = [lo[0] + 0.5 * size[0], 0.0, 0.0];
                    for &a in axes {
                        p[a] = lo[a] + rng.gen::<f64>() * size[a];
                    }
                    p
                })
                .collect()
        } else {
            let counts: Vec<usize> = axes
                .iter()
                .map(|&a| {
                    ((size[a] / dx_mm * sampling.per_cell_per_axis as f64).round() as usize).max(1)
                })
                .collect();
            let total: usize = counts.iter().product();
            (0..total)
                .map(|k| {
                    let mut p = [lo[0] + 0.5 * size[0], 0.0, 0.0];
                    let mut r = k;
                    for (ai, &a) in axes.iter().enumerate().rev() {
                        let i = r % counts[ai];
                        r /= counts[ai];
                        p[a] = lo[a] + (i as f64 + 0.5) * size[a] / counts[ai] as f64;
                    }
                    p
                })
                .collect()
        };
        let vol_m = volume_mm / points.len() as f64 * 1e-3f64.powi(D as i32);
        let m = magnetization[seg];
        // The remanence lies in the y–z plane: (0, y, z) in 3D, (y, z) in 2D.
        let br3 = [0.0, robot.remanence_t * m[0], robot.remanence_t * m[1]];
        let remanence = Vector::<D>::from_fn(|d, _| br3[axes[d]] as Real);
        let (material, density) = materials[seg];
        for p in points {
            let position = Position::<D>::from_fn(|d, _| p[axes[d]] * 1e-3);
            ps.push(ParticleInit {
                position,
                velocity: Vector::zeros(),
                volume: vol_m as Real,
                density: density as Real,
                remanence,
                material,
                fixed: clamped(&p),
                group: seg as u32,
            });
        }
    }
    ps
}
