//! Conservation laws of MLS-MPM with APIC transfers (issue 2):
//!
//! - with no gravity, damping, walls or field, total linear momentum and total angular momentum
//!   (including the APIC spin term) are conserved to round-off while an elastic body spins,
//!   translates and vibrates;
//! - with a uniform field, the change of total angular momentum over every step equals dt times
//!   the total magnetic torque Σ V (F B̃_r/μ0) × B evaluated with the step's starting F.
//!
//! Both hold exactly in exact arithmetic: the quadratic B-spline satisfies Σ w = 1, Σ w d = 0 and
//! Σ w d dᵀ = dx²/4 I, the neo-Hookean Kirchhoff stress P Fᵀ is symmetric, and the hard-magnetic
//! P Fᵀ = −(B/μ0) ⊗ (F B̃_r) has exactly the skew part that the torque formula names.
//! The tolerances below are f32 round-off budgets, a few hundred ulps relative to the body's scale.

mod common;
use common::*;
use magevo_mpm::*;

struct Run {
    /// max over steps of |P(t) − P(0)| / Σ m|v|(0).
    momentum_drift: f64,
    /// max over steps of |L(t) − L(0) − ∫τ dt| / scale, scale = Σ m |x − x_c| |v| + |∫τ dt|.
    angular_drift: f64,
    /// |∫τ dt| / scale at the end: how much the field changed L (0 without a field).
    torque_share: f64,
}

fn body<const D: usize>(magnetized: bool) -> ParticleSet<D> {
    let dx = 1e-4;
    let mut ps = ParticleSet::<D>::new();
    let (lo, size): ([f64; D], [f64; D]) = if D == 2 {
        (
            std::array::from_fn(|d| [2.0e-3, 2.2e-3][d]),
            std::array::from_fn(|d| [1.0e-3, 0.6e-3][d]),
        )
    } else {
        (
            std::array::from_fn(|d| [2.0e-3, 2.1e-3, 2.2e-3][d]),
            std::array::from_fn(|d| [0.6e-3, 0.5e-3, 0.4e-3][d]),
        )
    };
    // Two materials, so the body is not homogeneous: the left half is three times stiffer.
    let half = size[0] / 2.0;
    for k in 0..2 {
        let mut lo_k = lo;
        lo_k[0] += k as f64 * half;
        let mut size_k = size;
        size_k[0] = half;
        let br: [Real; D] = if magnetized {
            std::array::from_fn(|d| [0.06, -0.05, 0.03][d] * if k == 0 { 1.0 } else { -0.5 })
        } else {
            [0.0; D]
        };
        push_block(
            &mut ps,
            &BlockSpec::<D> {
                lo: lo_k,
                size: size_k,
                spacing: 0.5 * dx,
                density: 1860.0,
                remanence: br,
                material: k as u16,
                group: k as u32,
            },
        );
    }
    let v0: [f64; D] = std::array::from_fn(|d| [0.02, -0.01, 0.015][d]);
    set_velocities(&mut ps, v0, [3.0, -2.0, 4.0], 0.01, 7);
    ps
}

fn run<const D: usize>(field: [Real; 3], steps: usize) -> Run {
    let ps = body::<D>(field.iter().any(|&b| b != 0.0));
    let params = quiet_params::<D>(1e-4, 80, 7e-7);
    let mats = vec![
        Material::NeoHookean(NeoHookean::new(3.0 * 28166.0, 60.0 * 28166.0)),
        Material::NeoHookean(NeoHookean::new(28166.0, 20.0 * 28166.0)),
    ];
    let b = Vector::<D>::from_fn(|d, _| field[d]);
    let mut sim = Simulation::new(params, mats, ps).unwrap();
    let p0 = sim.particles().linear_momentum();
    let l0 = sim.angular_momentum();
    let pscale: f64 = {
        let s = sim.particles();
        (0..s.len())
            .map(|p| s.mass[p] as f64 * s.v[p].norm() as f64)
            .sum()
    };
    let lscale: f64 = {
        let s = sim.particles();
        let c = s.mean_position(|_| true).unwrap();
        (0..s.len())
            .map(|p| s.mass[p] as f64 * (s.x[p] - c).norm() * s.v[p].norm() as f64)
            .sum()
    };
    let dt = sim.params().dt;
    let mut impulse = [0.0f64; 3];
    let (mut momentum_drift, mut angular_drift) = (0.0f64, 0.0f64);
    for _ in 0..steps {
        let tau = magnetic_torque(sim.particles(), &b);
        sim.step(&b).unwrap();
        for a in 0..3 {
            impulse[a] += tau[a] * dt;
        }
        let p = sim.particles().linear_momentum();
        momentum_drift = momentum_drift.max((p - p0).norm() / pscale);
        let l = sim.angular_momentum();
        let imp_norm = impulse.iter().map(|c| c * c).sum::<f64>().sqrt();
        let err = (0..3)
            .map(|a| (l[a] - l0[a] - impulse[a]).powi(2))
            .sum::<f64>()
            .sqrt();
        angular_drift = angular_drift.max(err / (lscale + imp_norm));
    }
    let imp_norm = impulse.iter().map(|c| c * c).sum::<f64>().sqrt();
    Run {
        momentum_drift,
        angular_drift,
        torque_share: imp_norm / (lscale + imp_norm),
    }
}

/// 300 ulps of `Real` relative to the body's momentum scale: 3.6e-5 in f32, 6.7e-14 in f64.
const MOMENTUM_TOL: f64 = 300.0 * Real::EPSILON as f64;
const ANGULAR_TOL: f64 = 300.0 * Real::EPSILON as f64;

fn check(name: &str, r: &Run, with_field: bool) {
    println!(
        "{name}: max |ΔP|/Σm|v| = {:.2e} (tol {MOMENTUM_TOL:.1e}), max |ΔL − ∫τ dt|/scale = {:.2e} \
         (tol {ANGULAR_TOL:.1e}), |∫τ dt|/scale = {:.3}",
        r.momentum_drift, r.angular_drift, r.torque_share
    );
    assert!(
        r.momentum_drift < MOMENTUM_TOL,
        "{name}: linear momentum drifted"
    );
    assert!(
        r.angular_drift < ANGULAR_TOL,
        "{name}: angular momentum balance violated"
    );
    if with_field {
        // The field must actually matter, or the torque check proves nothing.
        assert!(r.torque_share > 0.2, "{name}: the field barely changed L");
    }
}

#[test]
fn momentum_and_angular_momentum_conserved_2d() {
    let r = run::<2>([0.0; 3], 3000);
    check("2D free", &r, false);
}

#[test]
fn momentum_and_angular_momentum_conserved_3d() {
    let r = run::<3>([0.0; 3], 800);
    check("3D free", &r, false);
}

#[test]
fn angular_momentum_rate_equals_magnetic_torque_2d() {
    let r = run::<2>([3e-3, 8e-3, 0.0], 3000);
    check("2D field", &r, true);
}

#[test]
fn angular_momentum_rate_equals_magnetic_torque_3d() {
    let r = run::<3>([2e-3, 5e-3, -6e-3], 800);
    check("3D field", &r, true);
}
