//! Hard-magnetic cantilever against the elastica of docs/model.md §6 (Wang, Kim & Zhao, JMPS 2020).
//!
//! A beam clamped at s = 0 with axial remanence B_r in a uniform field B at angle φ = 90° to its
//! axis bends to the solution of E I θ'' + (A B_r B/μ0) sin(φ − θ) = 0, θ(0) = 0, θ'(L) = 0. In
//! dimensionless form, with u = s/L and λ = A B_r B L²/(μ0 E I), θ'' = −λ sin(φ − θ): exactly the
//! elastica of a cantilever under a dead tip load, which the test solver is also checked against.
//! In 2D plane strain, E I per unit depth is E h³/(12 (1 − ν²)).
//!
//! The MPM model: a beam h = 1 mm thick and L = 10 h long, 2 × 6 particles per cell (along ×
//! across the beam), clamped by
//! holding every grid node with y ≤ y0 (the root) at zero velocity, no gravity, grid damping at
//! twice the first bending frequency, the field ramped smoothly over half a period, run until the
//! tip angle settles. The tip angle is measured as the direction of the chord between the
//! centroids of the particles in the last two half-thickness bands of the beam (reference
//! coordinates s ∈ [L − h, L − h/2] and [L − h/2, L]); the same chord is computed from the
//! reference solution, so both sides measure the same thing. θ(L) itself is printed too.
//!
//! Run with `cargo test -p magevo-mpm --release --test cantilever -- --nocapture` to see the table.
//!
//! Why 6 particles per cell across the thickness: the MPM beam is too compliant under an end load
//! by an amount that grows with the deflection (about 0.9 θ_tip relative at small θ, saturating
//! near +18% at 2×2 per cell and h/dx = 4) and falls as about 1/PPC² of the particles across the
//! thickness (h/dx = 4, λ = 0.5: +18.5%, +10.5%, +7.1%, +5.5% at 2, 3, 4, 5 per cell; 2 × 5 gives
//! the same as 5 × 5, 5 × 2 the same as 2 × 2). A purely mechanical dead end load (TIPLOAD) shows
//! the same, so it is the particle quadrature of the bending stress, not the magnetic stress; the
//! clamp is not it either (material behind the clamp plane, BACK, changes the angle by 0.1%). See docs/validation.md.

mod common;
use magevo_mpm::*;
use std::f64::consts::FRAC_PI_2;

/// The dimensionless elastica θ'' = −λ sin(φ − θ) on u ∈ [0, 1], solved by shooting on θ'(0).
struct Elastica {
    /// θ at the N + 1 nodes u_k = k/N.
    theta: Vec<f64>,
}

impl Elastica {
    /// RK4 from θ(0) = 0, θ'(0) = κ0; returns θ at every node and θ'(1).
    fn integrate(lambda: f64, phi: f64, kappa0: f64, n: usize) -> (Vec<f64>, f64) {
        let h = 1.0 / n as f64;
        let rhs = |th: f64| -lambda * (phi - th).sin();
        let (mut th, mut k) = (0.0f64, kappa0);
        let mut out = Vec::with_capacity(n + 1);
        out.push(th);
        for _ in 0..n {
            let (a1, b1) = (k, rhs(th));
            let (a2, b2) = (k + 0.5 * h * b1, rhs(th + 0.5 * h * a1));
            let (a3, b3) = (k + 0.5 * h * b2, rhs(th + 0.5 * h * a2));
            let (a4, b4) = (k + h * b3, rhs(th + h * a3));
            th += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
            k += h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
            out.push(th);
        }
        (out, k)
    }

    /// Solves θ'(1) = 0 by bisection on κ0 ∈ [0, λ] (θ'(1) < 0 at κ0 = 0 and ≥ 0 at κ0 = λ for
    /// 0 < φ ≤ π/2), then polishes with the secant method.
    fn solve(lambda: f64, phi: f64) -> Self {
        let n = 4000;
        let f = |k0: f64| Self::integrate(lambda, phi, k0, n).1;
        let (mut lo, mut hi) = (0.0, lambda);
        assert!(f(lo) < 0.0 && f(hi) >= 0.0, "shooting bracket fails");
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if f(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let (mut k0, mut k1) = (lo, hi);
        let (mut f0, mut f1) = (f(k0), f(k1));
        for _ in 0..20 {
            if f1 == f0 || f1.abs() < 1e-14 {
                break;
            }
            let k2 = k1 - f1 * (k1 - k0) / (f1 - f0);
            (k0, f0) = (k1, f1);
            k1 = k2;
            f1 = f(k1);
        }
        let (theta, end_slope) = Self::integrate(lambda, phi, k1, n);
        assert!(
            end_slope.abs() < 1e-9,
            "shooting did not converge: θ'(1) = {end_slope}"
        );
        Elastica { theta }
    }

    /// Solves θ'(1) = 0 for any field angle φ ∈ (0, π]: scans θ'(0) = κ0 upward from 0 for the
    /// first sign change of θ'(1) from negative to non-negative, then bisects. At φ = π the
    /// straight beam (κ0 = 0) solves the problem too; the scan starts just above it, so this
    /// returns the first buckled branch, which exists for λ > π²/4.
    fn solve_any(lambda: f64, phi: f64) -> Self {
        let n = 4000;
        let f = |k0: f64| Self::integrate(lambda, phi, k0, n).1;
        let k_max = lambda + 2.0 * lambda.sqrt() + 1.0;
        let scan = 400;
        let mut lo = 1e-6 * k_max;
        let mut bracket = None;
        for i in 1..=scan {
            let hi = k_max * i as f64 / scan as f64;
            if f(lo) < 0.0 && f(hi) >= 0.0 {
                bracket = Some((lo, hi));
                break;
            }
            lo = hi;
        }
        let (mut lo, mut hi) = bracket.expect("no buckled or bent branch in the scanned range");
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if f(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let (theta, end_slope) = Self::integrate(lambda, phi, 0.5 * (lo + hi), n);
        assert!(
            end_slope.abs() < 1e-7,
            "shooting did not converge: θ'(1) = {end_slope}"
        );
        Elastica { theta }
    }

    fn tip_angle(&self) -> f64 {
        *self.theta.last().unwrap()
    }

    /// Centre-line position r(u) = ∫ (cos θ, sin θ) du at every node (units of L), trapezoid rule.
    fn centreline(&self) -> Vec<[f64; 2]> {
        let n = self.theta.len() - 1;
        let h = 1.0 / n as f64;
        let mut r = vec![[0.0, 0.0]];
        for k in 0..n {
            let (a, b) = (self.theta[k], self.theta[k + 1]);
            let last = r[k];
            r.push([
                last[0] + 0.5 * h * (a.cos() + b.cos()),
                last[1] + 0.5 * h * (a.sin() + b.sin()),
            ]);
        }
        r
    }

    /// Mean centre-line position over u ∈ [a, b] (units of L).
    fn band_centroid(&self, a: f64, b: f64) -> [f64; 2] {
        let r = self.centreline();
        let n = r.len() - 1;
        let (ia, ib) = (
            (a * n as f64).round() as usize,
            (b * n as f64).round() as usize,
        );
        let mut s = [0.0, 0.0];
        for k in ia..ib {
            s[0] += 0.5 * (r[k][0] + r[k + 1][0]);
            s[1] += 0.5 * (r[k][1] + r[k + 1][1]);
        }
        [s[0] / (ib - ia) as f64, s[1] / (ib - ia) as f64]
    }

    /// Direction of the chord between the centroids of bands [a, b] and [b, c], rad.
    fn chord_angle(&self, a: f64, b: f64, c: f64) -> f64 {
        let p = self.band_centroid(a, b);
        let q = self.band_centroid(b, c);
        (q[1] - p[1]).atan2(q[0] - p[0])
    }
}

#[test]
fn elastica_solver_matches_known_solutions() {
    // Small load: linear theory, θ(1) = λ/2.
    let e = Elastica::solve(1e-3, FRAC_PI_2);
    assert!((e.tip_angle() / 5e-4 - 1.0).abs() < 1e-3);
    // Bisshopp & Drucker (1945), tip load with F L²/(E I) = 1: tip deflection 0.3017 L and
    // horizontal tip position 0.9435 L.
    let e = Elastica::solve(1.0, FRAC_PI_2);
    let tip = *e.centreline().last().unwrap();
    println!(
        "elastica λ = 1: tip at ({:.5}, {:.5}) L, θ(L) = {:.5} rad",
        tip[0],
        tip[1],
        e.tip_angle()
    );
    assert!((tip[1] - 0.3017).abs() < 5e-4, "tip deflection {}", tip[1]);
    assert!((tip[0] - 0.9435).abs() < 5e-4, "horizontal tip {}", tip[0]);
}

// ---- The MPM model -------------------------------------------------------------------------

const H: f64 = 1e-3;
const L_OVER_H: f64 = 10.0;
const YOUNG: f64 = 1.0e6;
const NU: f64 = 0.3;
const RHO: f64 = 1000.0;
const BR: f64 = 0.1;
const Y0: f64 = 3e-3;
const Z0: f64 = 3e-3;

/// Particles per cell along the beam and across its thickness (PPCY, PPCZ, or PPC for both,
/// override them). The bending error of MPM under an end load comes from the sampling across the
/// thickness and falls as about 1/PPCZ² (docs/validation.md): 2×2 per cell gives +18% at
/// h/dx = 4, 2×5 and 5×5 both +5.4%; more particles along the beam change nothing.
const PPC_ALONG: f64 = 2.0;
const PPC_ACROSS: f64 = 6.0;

/// The run has settled when the tip angle changes by less than this over 0.1 T1 (rad), i.e. a rate
/// below 1e-3 rad per period.
const SETTLE_TOL: f64 = 1e-4;

#[derive(Clone)]
struct Outcome {
    angle: f64,
    steps: u64,
    settled: bool,
    particles: usize,
    /// (t/T1, tip chord angle in rad, mean root-band position) at every settle check.
    history: Vec<(f64, f64, [f64; 2])>,
}

fn plane_strain_modulus() -> f64 {
    YOUNG / (1.0 - NU * NU)
}

/// Field magnitude that gives the dimensionless load λ = 12 B_r B L²/(μ0 E' h²).
fn field_for(lambda: f64) -> f64 {
    lambda * MU0 * plane_strain_modulus() / (12.0 * BR * L_OVER_H * L_OVER_H)
}

/// One MPM run: `ppc` = particles per cell (along, across the beam); PPC, PPCY, PPCZ override it.
fn run_mpm(
    lambda: f64,
    cells_across: usize,
    ppc: (f64, f64),
    gravity: f64,
    periods: f64,
) -> Outcome {
    let l = L_OVER_H * H;
    let dx = H / cells_across as f64;
    let g = YOUNG / (2.0 * (1.0 + NU));
    let k = YOUNG / (3.0 * (1.0 - 2.0 * NU));
    let material = Material::NeoHookean(NeoHookean::new(g, k));
    let c = ((k + 4.0 * g / 3.0) / RHO).sqrt();
    let dt = 0.4 * dx / c;
    // First bending mode of the clamped beam (plane strain), and critical damping for it.
    let omega1 =
        1.875f64.powi(2) * (plane_strain_modulus() * H * H / (12.0 * RHO * l.powi(4))).sqrt();
    let period = 2.0 * std::f64::consts::PI / omega1;
    let extent = Y0 + l + 3e-3;
    let nodes = (extent / dx).ceil() as usize + 1;
    let params = SimParams {
        dx,
        domain_nodes: vec![nodes, nodes],
        dt,
        gravity: vec![0.0, -gravity],
        damping: std::env::var("DAMP").map_or(2.0, |s| s.parse().unwrap()) * omega1,
        boundary: Boundary::default(),
        fixed_regions: vec![FixedRegion {
            min: vec![-1.0, -1.0],
            max: vec![Y0 + 0.25 * dx, 1.0],
        }],
        max_cfl: 0.5,
        symmetry_plane: None,
        flip: 0.0,
        f_from_shape_gradient: false,
        particle_floor: None,
        viscosity: 0.0,
    };
    let mut ps = ParticleSet::<2>::new();
    let ppc_env: Option<f64> = std::env::var("PPC").ok().map(|s| s.parse().unwrap());
    let z0 = Z0 + dx * std::env::var("ZSHIFT").map_or(0.0, |s| s.parse::<f64>().unwrap());
    // The beam, ppc_y × ppc_z particles per cell (along × across), each at the centre of its
    // share of the cell.
    let ppc_y: f64 = std::env::var("PPCY").map_or(ppc_env.unwrap_or(ppc.0), |s| s.parse().unwrap());
    let ppc_z: f64 = std::env::var("PPCZ").map_or(ppc_env.unwrap_or(ppc.1), |s| s.parse().unwrap());
    let (ny, nz) = (
        (l / dx * ppc_y).round() as usize,
        (H / dx * ppc_z).round() as usize,
    );
    let (sy, sz) = (l / ny as f64, H / nz as f64);
    for i in 0..ny {
        for k in 0..nz {
            ps.push(ParticleInit {
                position: Position::<2>::new(
                    Y0 + (i as f64 + 0.5) * sy,
                    z0 + (k as f64 + 0.5) * sz,
                ),
                velocity: Vector::zeros(),
                volume: (sy * sz) as Real,
                density: RHO as Real,
                remanence: Vector::<2>::new(BR as Real, 0.0),
                material: 0,
                fixed: false,
                group: 0,
            });
        }
    }
    let back: f64 = std::env::var("BACK").map_or(0.0, |s| s.parse().unwrap());
    if back > 0.0 {
        common::push_block(
            &mut ps,
            &common::BlockSpec::<2> {
                lo: [Y0 - back * dx, z0],
                size: [back * dx, H],
                spacing: dx / ppc_y.max(ppc_z),
                density: RHO as Real,
                remanence: [0.0, 0.0],
                material: 0,
                group: 1,
            },
        );
    }
    let n = ps.len();
    // The two tip bands, by reference axial coordinate.
    let x0 = ps.x.clone();
    let band = |p: usize, a: f64, b: f64| {
        let s = x0[p][0] - Y0;
        s >= a * l && s < b * l
    };
    let hb = H / l;
    let band1: Vec<usize> = (0..n)
        .filter(|&p| band(p, 1.0 - hb, 1.0 - 0.5 * hb))
        .collect();
    let band2: Vec<usize> = (0..n)
        .filter(|&p| band(p, 1.0 - 0.5 * hb, 1.0 + 1e-9))
        .collect();
    let band_root: Vec<usize> = (0..n).filter(|&p| band(p, 0.0, 0.5 * hb)).collect();
    let masses = ps.mass.clone();
    let mut sim = Simulation::new(params, vec![material], ps).unwrap();
    let b_max = field_for(lambda);
    // TIPLOAD: instead of the field, the equivalent dead end load A·B_r·B/μ0 (per unit depth),
    // applied as a force on the particles of the last column (velocity kick F·dt/m each step).
    let tip_load = std::env::var("TIPLOAD").is_ok();
    let last_col: Vec<usize> = (0..n).filter(|&p| x0[p][0] - Y0 > l - 0.5 * dx).collect();
    let ramp = 0.5 * period;
    let check_every = ((0.1 * period) / dt).ceil() as u64;
    let max_steps = (periods * period / dt).ceil() as u64;
    let angle = |sim: &Simulation<2>| {
        let centroid = |set: &[usize]| {
            let mut s = [0.0f64; 2];
            for &p in set {
                s[0] += sim.particles().x[p][0];
                s[1] += sim.particles().x[p][1];
            }
            [s[0] / set.len() as f64, s[1] / set.len() as f64]
        };
        let (p, q) = (centroid(&band1), centroid(&band2));
        (q[1] - p[1]).atan2(q[0] - p[0])
    };
    let mut last = f64::NAN;
    let mut settled = false;
    let mut history = Vec::new();
    while sim.steps() < max_steps {
        let t = sim.time();
        let s = (t / ramp).min(1.0);
        let b = b_max * s * s * (3.0 - 2.0 * s);
        if tip_load {
            let force = H * BR * b / MU0 / last_col.len() as f64;
            let mut snap = sim.snapshot();
            for &p in &last_col {
                snap.particles.v[p][1] += (force * dt / masses[p] as f64) as Real;
            }
            sim = Simulation::from_snapshot(snap).unwrap();
            sim.step(&Vector::<2>::zeros()).unwrap();
        } else {
            sim.step(&Vector::<2>::new(0.0, b as Real)).unwrap();
        }
        if sim.steps() % check_every == 0 {
            let a = angle(&sim);
            let root = sim
                .particles()
                .mean_position(|p| band_root.contains(&p))
                .unwrap();
            history.push((sim.time() / period, a, [root[0], root[1]]));
            if std::env::var("TRACE").is_ok() {
                let tip = sim
                    .particles()
                    .mean_position(|p| band2.contains(&p))
                    .unwrap();
                let root = sim
                    .particles()
                    .mean_position(|p| band_root.contains(&p))
                    .unwrap();
                println!(
                    "t/T1 {:.3} angle {:.4} deg tip ({:.5e}, {:.5e}) root-band ({:.6e}, {:.6e})",
                    t / period,
                    a.to_degrees(),
                    tip[0],
                    tip[1],
                    root[0],
                    root[1]
                );
            }
            if periods < 8.0 && t > ramp + 0.5 * period && (a - last).abs() < SETTLE_TOL {
                settled = true;
                break;
            }
            last = a;
        }
    }
    if std::env::var("PROFILE").is_ok() {
        let nb = (2.0 * L_OVER_H) as usize;
        let mut cents = vec![];
        for k in 0..nb {
            if gravity > 0.0 {
                let g = gravity;
                let q = RHO * g * H;
                let ei = plane_strain_modulus() * H.powi(3) / 12.0;
                let sm = (k as f64 + 1.0) * 0.5 * hb * l;
                let th = -q / (6.0 * ei) * (l.powi(3) - (l - sm).powi(3));
                if k + 1 < nb {
                    print!("lin θ({:.3}) = {:.4} ", sm / l, th.to_degrees());
                }
            }
            let set: Vec<usize> = (0..n)
                .filter(|&p| band(p, k as f64 * 0.5 * hb, (k as f64 + 1.0) * 0.5 * hb))
                .collect();
            cents.push(sim.particles().mean_position(|p| set.contains(&p)).unwrap());
        }
        // (Under gravity there is no λ; the elastica of λ = 0.5 is printed for scale only.)
        let e = Elastica::solve(if lambda > 0.0 { lambda } else { 0.5 }, FRAC_PI_2);
        for k in 0..nb - 1 {
            let d = cents[k + 1] - cents[k];
            let a = d[1].atan2(d[0]);
            let r = e.chord_angle(
                k as f64 * 0.5 * hb,
                (k as f64 + 1.0) * 0.5 * hb,
                (k as f64 + 2.0) * 0.5 * hb,
            );
            println!(
                "s/L {:.3}: mpm {:.4} ref {:.4} ratio {:.4}",
                (k as f64 + 1.0) * 0.5 * hb,
                a.to_degrees(),
                r.to_degrees(),
                a / r
            );
        }
    }
    Outcome {
        angle: angle(&sim),
        steps: sim.steps(),
        settled,
        particles: n,
        history,
    }
}

/// A gravity-loaded cantilever (no field) must stay where it settled. With F accumulated in plain
/// f32 it crept downward without bound, +9% of its deflection between 2.5 and 8.5 bending periods,
/// and its root slid out of the clamp, because the per-step increment dt·C·F rounded away
/// (docs/validation.md); G2P now carries the rounding remainder (`ParticleSet::f_lo`). What is
/// left is a slow relaxation that decays (the same in the f64 build to 4 digits).
#[test]
fn loaded_cantilever_does_not_creep() {
    // q L³/(6 E' I) ≈ 0.05 rad: small deflection. 12 periods, no settle stop.
    let out = run_mpm(0.0, 4, (2.0, 2.0), 27.0, 12.0);
    let at = |t: f64| {
        *out.history
            .iter()
            .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
            .unwrap()
    };
    let (early, late) = (at(4.0), at(12.0));
    let creep = (late.1 - early.1) / early.1;
    let root_drift = ((late.2[0] - early.2[0]).powi(2) + (late.2[1] - early.2[1]).powi(2)).sqrt();
    println!(
        "creep: tip angle {:.4}° after {:.1} periods, {:.4}° after {:.1} (change {:+.2}%, tol 0.6%); \
         root band moved {:.2e} m (tol 1e-9 m)",
        early.1.to_degrees(),
        early.0,
        late.1.to_degrees(),
        late.0,
        100.0 * creep,
        root_drift
    );
    assert!(
        creep.abs() < 0.006,
        "the loaded beam crept by {:.2}%",
        100.0 * creep
    );
    assert!(root_drift < 1e-9, "the root moved {root_drift:.2e} m");
}

#[test]
fn cantilever_matches_elastica_2d() {
    let lambdas = [0.5, 1.5, 4.0];
    let resolutions = [4usize, 8];
    let hb = 1.0 / L_OVER_H;
    let refs: Vec<(f64, f64)> = lambdas
        .iter()
        .map(|&lam| {
            let e = Elastica::solve(lam, FRAC_PI_2);
            (e.tip_angle(), e.chord_angle(1.0 - hb, 1.0 - 0.5 * hb, 1.0))
        })
        .collect();
    // Six independent runs, spread over the available cores.
    let jobs: Vec<(usize, usize)> = (0..lambdas.len())
        .flat_map(|i| (0..resolutions.len()).map(move |j| (i, j)))
        .collect();
    let workers = std::thread::available_parallelism()
        .map_or(2, |n| n.get())
        .min(jobs.len());
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results = std::sync::Mutex::new(vec![None; jobs.len()]);
    let start = std::time::Instant::now();
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| loop {
                // Largest jobs (fine resolution) first.
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(&(i, j)) = jobs.iter().rev().nth(k) else {
                    break;
                };
                let out = run_mpm(
                    lambdas[i],
                    resolutions[j],
                    (PPC_ALONG, PPC_ACROSS),
                    0.0,
                    6.0,
                );
                results.lock().unwrap()[jobs.len() - 1 - k] = Some(out);
            });
        }
    });
    let results: Vec<Outcome> = results
        .into_inner()
        .unwrap()
        .into_iter()
        .map(Option::unwrap)
        .collect();
    println!(
        "cantilever 2D plane strain, L/h = {L_OVER_H}, E = {YOUNG:.0e} Pa, ν = {NU}, B_r = {BR} T, φ = 90°, \
         {PPC_ALONG}×{PPC_ACROSS} particles per cell, along × across ({:.1} s on {workers} threads)",
        start.elapsed().as_secs_f64()
    );
    println!(
        "| λ | B (mT) | θ(L) ref (°) | chord ref (°) | MPM h/dx=4 (°) | err | MPM h/dx=8 (°) | err |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let mut worst_fine: f64 = 0.0;
    for (i, &lam) in lambdas.iter().enumerate() {
        let (tip, chord) = refs[i];
        let coarse = &results[i * 2];
        let fine = &results[i * 2 + 1];
        let err = |o: &Outcome| (o.angle - chord) / chord;
        println!(
            "| {lam} | {:.3} | {:.2} | {:.2} | {:.2} | {:+.1}% | {:.2} | {:+.1}% |",
            field_for(lam) * 1e3,
            tip.to_degrees(),
            chord.to_degrees(),
            coarse.angle.to_degrees(),
            100.0 * err(coarse),
            fine.angle.to_degrees(),
            100.0 * err(fine)
        );
        for o in [coarse, fine] {
            println!(
                "    ({} particles, {} steps, settled: {})",
                o.particles, o.steps, o.settled
            );
        }
        worst_fine = worst_fine.max(err(fine).abs());
    }
    for o in &results {
        assert!(o.settled, "a run did not settle");
    }
    assert!(
        worst_fine < 0.05,
        "fine-resolution tip angle error {:.1}% > 5%",
        100.0 * worst_fine
    );
}

/// Diagnostic run, printing what the environment asks for: LAM (λ), CELLS (h/dx), GRAV (a gravity
/// load in m/s² instead of the field), PERIODS (run length; ≥ 8 disables the settle stop), TRACE
/// (angle history), PROFILE (θ(s) along the beam against the reference), BACK (cells of
/// unmagnetized material behind the clamp plane), PPC (particles per cell and axis; PPCY along,
/// PPCZ across; default 2 × 6), DAMP (grid damping in units of ω1, default 2), ZSHIFT (the
/// beam moved up by this many cells), TIPLOAD (the equivalent dead end load instead of the field).
#[test]
#[ignore = "diagnostic, run by hand"]
fn cantilever_debug() {
    let lam: f64 = std::env::var("LAM").map_or(0.5, |s| s.parse().unwrap());
    let cells: usize = std::env::var("CELLS").map_or(4, |s| s.parse().unwrap());
    let grav: f64 = std::env::var("GRAV").map_or(0.0, |s| s.parse().unwrap());
    let periods: f64 = std::env::var("PERIODS").map_or(6.0, |s| s.parse().unwrap());
    let o = run_mpm(
        if grav > 0.0 { 0.0 } else { lam },
        cells,
        (PPC_ALONG, PPC_ACROSS),
        grav,
        periods,
    );
    let e = Elastica::solve(lam, FRAC_PI_2);
    let hb = 1.0 / L_OVER_H;
    println!(
        "lam {lam} cells {cells}: mpm {:.3} ref chord {:.3} settled {} steps {}",
        o.angle.to_degrees(),
        e.chord_angle(1.0 - hb, 1.0 - 0.5 * hb, 1.0).to_degrees(),
        o.settled,
        o.steps
    );
}

// ---- Large rotation at the walker's resolution ------------------------------------------------
//
// The walker's strip is 0.185 mm thick on a 0.1 mm grid (h/dx = 1.85) and its segments turn by
// far more than the 64° above. These runs take the walker's elastomer (G = 28 166 Pa, K = 20 G,
// so ν = 0.475, ρ = 1860 kg/m³) and thickness, a beam of L = 10 h, and put the field at 90°,
// 135° and 180° (antiparallel) to the magnetization with λ up to 6. The measure is the tip's
// position (the centroid of the last h/2 of the beam, against the same centroid of the
// elastica), as a fraction of L.

const WALKER_G: f64 = 28_166.0;
const WALKER_K: f64 = 20.0 * WALKER_G;
const WALKER_RHO: f64 = 1860.0;
const WALKER_H: f64 = 0.185e-3;
/// The walker's grid spacing, the `thesis` and `accurate` presets' dx.
const WALKER_DX: f64 = 1e-4;
/// Remanence of the test beam (T). Any value: λ sets the field.
const BEAM_BR: f64 = 0.1;
/// Length over thickness of the large-rotation beam.
const BEAM_L_OVER_H: f64 = 10.0;

/// One large-rotation case.
#[derive(Clone, Copy, Debug)]
struct Beam {
    /// λ = A B_r B L²/(μ0 E I).
    lambda: f64,
    /// Angle of the field to the magnetization (the beam's axis), degrees.
    phi_deg: f64,
    /// Grid spacing, m.
    dx: f64,
    /// Lattice particles per cell along the beam, across its thickness, across its width (3D).
    ppc: [usize; 3],
    /// Length over thickness.
    l_over_h: f64,
    /// dt·c/dx, c the p-wave speed.
    cfl: f64,
    /// F from the shape functions' gradient (`SimParams::f_from_shape_gradient`; also BEAM_SHAPE=1).
    shape_gradient: bool,
}

#[derive(Clone, Debug)]
struct BeamOutcome {
    /// |tip − elastica tip| / L.
    tip_error: f64,
    /// MPM tip and elastica tip, units of L, from the root.
    tip: [f64; 2],
    reference: [f64; 2],
    particles: usize,
    steps: u64,
    settled: bool,
}

/// Young's modulus and Poisson's ratio of the walker's elastomer.
fn walker_e_nu() -> (f64, f64) {
    let (g, k) = (WALKER_G, WALKER_K);
    (
        9.0 * k * g / (3.0 * k + g),
        (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g)),
    )
}

/// Bending modulus of the beam: plane strain E/(1 − ν²) in 2D; in 3D a beam as wide as it is
/// thick (two cells, the narrowest the grid resolves), for which E itself is the beam-theory
/// modulus.
fn bending_modulus(dim: usize) -> f64 {
    let (e, nu) = walker_e_nu();
    if dim == 2 {
        e / (1.0 - nu * nu)
    } else {
        e
    }
}

/// Runs one case in D dimensions (y along the beam, z across its thickness, x across its width
/// in 3D) and measures the settled tip.
fn run_beam<const D: usize>(case: Beam) -> BeamOutcome {
    let (h, dx) = (WALKER_H, case.dx);
    let l = case.l_over_h * h;
    let width = 2.0 * WALKER_DX;
    let modulus = bending_modulus(D);
    let material = Material::NeoHookean(NeoHookean::new(WALKER_G, WALKER_K));
    let c = ((WALKER_K + 4.0 * WALKER_G / 3.0) / WALKER_RHO).sqrt();
    let dt = case.cfl * dx / c;
    let omega1 = 1.875f64.powi(2) * (modulus * h * h / (12.0 * WALKER_RHO * l.powi(4))).sqrt();
    let period = 2.0 * std::f64::consts::PI / omega1;
    // The root on a grid node, the beam with room to curl over it in every direction.
    let margin = l + 1e-3;
    let y0 = (margin / dx).round() * dx;
    let z0 = y0;
    let x0 = y0;
    let nodes = ((2.0 * margin + l) / dx).ceil() as usize + 1;
    let (ax_y, ax_z) = (D - 2, D - 1);
    let mut fixed_min = vec![-1.0; D];
    let mut fixed_max = vec![1.0; D];
    fixed_max[ax_y] = y0 + 0.25 * dx;
    fixed_min[ax_z] = z0 - 2.0 * dx;
    fixed_max[ax_z] = z0 + h + 2.0 * dx;
    let params = SimParams {
        dx,
        domain_nodes: vec![nodes; D],
        dt,
        gravity: vec![0.0; D],
        damping: 2.0 * omega1,
        boundary: Boundary::default(),
        fixed_regions: vec![FixedRegion {
            min: fixed_min,
            max: fixed_max,
        }],
        max_cfl: 0.5,
        symmetry_plane: None,
        flip: 0.0,
        f_from_shape_gradient: case.shape_gradient || std::env::var_os("BEAM_SHAPE").is_some(),
        particle_floor: None,
        viscosity: 0.0,
    };
    // A lattice as the scenario's sampling makes it: round(size/dx × per cell) particles per axis,
    // each at the centre of its share.
    let count = |size: f64, per: usize| ((size / dx * per as f64).round() as usize).max(1);
    let (ny, nz, nx) = (
        count(l, case.ppc[0]),
        count(h, case.ppc[1]),
        if D == 3 { count(width, case.ppc[2]) } else { 1 },
    );
    let (sy, sz, sx) = (l / ny as f64, h / nz as f64, width / nx as f64);
    let volume = sy * sz * if D == 3 { sx } else { 1.0 };
    let mut ps = ParticleSet::<D>::new();
    // BEAM_BACK: this many cells of the beam's material continued behind the root, inside the
    // clamp (a diagnostic of the clamp's grip).
    let back: f64 = std::env::var("BEAM_BACK").map_or(0.0, |s| s.parse().unwrap());
    let n_back = (back * case.ppc[0] as f64).round() as i64;
    for i in -n_back..ny as i64 {
        for k in 0..nz {
            for j in 0..nx {
                let mut x = Position::<D>::zeros();
                x[ax_y] =
                    y0 + (i as f64 + 0.5) * (if i < 0 { dx / case.ppc[0] as f64 } else { sy });
                x[ax_z] = z0 + (k as f64 + 0.5) * sz;
                if D == 3 {
                    x[0] = x0 + (j as f64 + 0.5) * sx;
                }
                let mut remanence = Vector::<D>::zeros();
                remanence[ax_y] = BEAM_BR as Real;
                ps.push(ParticleInit {
                    position: x,
                    velocity: Vector::zeros(),
                    volume: volume as Real,
                    density: WALKER_RHO as Real,
                    remanence,
                    material: 0,
                    fixed: false,
                    group: 0,
                });
            }
        }
    }
    let n = ps.len();
    let tip_band: Vec<usize> = (0..n)
        .filter(|&p| ps.x[p][ax_y] - y0 >= l - 0.5 * h)
        .collect();
    let mut sim = Simulation::new(params, vec![material], ps).unwrap();
    let b_max = case.lambda * MU0 * modulus * h * h / (12.0 * BEAM_BR * l * l);
    let phi = case.phi_deg.to_radians();
    // Antiparallel: the straight beam is an equilibrium too, so the field starts 0.1 rad off
    // and turns to exactly 180° over the ramp (the small transverse kick).
    let kick = if case.phi_deg >= 180.0 { 0.1 } else { 0.0 };
    let ramp = 0.5 * period;
    let check_every = ((0.1 * period) / dt).ceil() as u64;
    let periods: f64 = std::env::var("BEAM_PERIODS").map_or(10.0, |s| s.parse().unwrap());
    let max_steps = (periods * period / dt).ceil() as u64;
    let tip_of = |sim: &Simulation<D>| {
        let m = sim
            .particles()
            .mean_position(|p| tip_band.contains(&p))
            .unwrap();
        [(m[ax_y] - y0) / l, (m[ax_z] - z0 - 0.5 * h) / l]
    };
    let mut last = [f64::NAN; 2];
    let mut settled = false;
    while sim.steps() < max_steps {
        let t = sim.time();
        let s = (t / ramp).min(1.0);
        let b = b_max * s * s * (3.0 - 2.0 * s);
        let angle = phi - kick * (1.0 - s);
        let mut field = Vector::<D>::zeros();
        field[ax_y] = (b * angle.cos()) as Real;
        field[ax_z] = (b * angle.sin()) as Real;
        sim.step(&field).unwrap();
        if sim.steps() % check_every == 0 {
            let tip = tip_of(&sim);
            let moved = ((tip[0] - last[0]).powi(2) + (tip[1] - last[1]).powi(2)).sqrt();
            if std::env::var("BEAM_TRACE").is_ok() {
                println!("t/T1 {:.2} tip ({:.5}, {:.5})", t / period, tip[0], tip[1]);
            }
            if t > ramp + 0.5 * period && moved < 1e-4 && std::env::var("BEAM_NO_SETTLE").is_err() {
                settled = true;
                break;
            }
            last = tip;
        }
    }
    let tip = tip_of(&sim);
    let e = Elastica::solve_any(case.lambda, phi);
    let reference = e.band_centroid(1.0 - 0.5 / case.l_over_h, 1.0);
    BeamOutcome {
        tip_error: ((tip[0] - reference[0]).powi(2) + (tip[1] - reference[1]).powi(2)).sqrt(),
        tip,
        reference,
        particles: n,
        steps: sim.steps(),
        settled,
    }
}

/// Runs the cases on the available cores, largest first; results in case order.
fn run_beams<const D: usize>(cases: &[Beam]) -> Vec<BeamOutcome> {
    let workers = std::thread::available_parallelism()
        .map_or(2, |n| n.get())
        .min(cases.len());
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results = std::sync::Mutex::new(vec![None; cases.len()]);
    let mut order: Vec<usize> = (0..cases.len()).collect();
    order.sort_by(|&a, &b| cases[a].dx.total_cmp(&cases[b].dx));
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some(&i) = order.get(k) else { break };
                let out = run_beam::<D>(cases[i]);
                results.lock().unwrap()[i] = Some(out);
            });
        }
    });
    results
        .into_inner()
        .unwrap()
        .into_iter()
        .map(Option::unwrap)
        .collect()
}

fn print_beams(dim: usize, cases: &[Beam], outs: &[BeamOutcome]) {
    println!(
        "| dim | L/h | CFL | φ (°) | λ | dx (mm) | per cell [along, thickness, width] | particles | tip MPM (L) | tip elastica (L) | error (% L) | settled |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (c, o) in cases.iter().zip(outs) {
        println!(
            "| {dim} | {} | {} | {} | {} | {} | {:?} | {} | ({:.4}, {:.4}) | ({:.4}, {:.4}) | {:.2} | {} ({} steps) |",
            c.l_over_h,
            c.cfl,
            c.phi_deg,
            c.lambda,
            c.dx * 1e3,
            if dim == 2 { &c.ppc[..2] } else { &c.ppc[..] },
            o.particles,
            o.tip[0],
            o.tip[1],
            o.reference[0],
            o.reference[1],
            100.0 * o.tip_error,
            o.settled,
            o.steps
        );
    }
}

/// The lattice the large-rotation tests use: 2 per cell along the strip and across its width, 6
/// across its thickness (11 rows in the walker's 0.185 mm).
const ROWS6_PPC: [usize; 3] = [2, 6, 2];

#[test]
fn elastica_solver_finds_the_buckled_branch() {
    // Antiparallel field: θ'' = −λ sin θ, a pendulum whose quarter period is 1, so
    // √λ = K(sin(θ(1)/2)) (complete elliptic integral of the first kind, by the AGM).
    for lambda in [3.0f64, 4.5, 6.0] {
        let e = Elastica::solve_any(lambda, std::f64::consts::PI);
        let k = (0.5 * e.tip_angle()).sin();
        let (mut a, mut b) = (1.0f64, (1.0 - k * k).sqrt());
        for _ in 0..30 {
            (a, b) = (0.5 * (a + b), (a * b).sqrt());
        }
        let quarter = std::f64::consts::FRAC_PI_2 / a;
        assert!(
            (quarter / lambda.sqrt() - 1.0).abs() < 1e-6,
            "λ = {lambda}: K = {quarter}, √λ = {}",
            lambda.sqrt()
        );
    }
    // At 90° the general solver agrees with the bracketed one.
    let (a, b) = (
        Elastica::solve(4.0, FRAC_PI_2),
        Elastica::solve_any(4.0, FRAC_PI_2),
    );
    assert!((a.tip_angle() - b.tip_angle()).abs() < 1e-9);
}

/// How far from the elastica the tip may be, as a fraction of L. The settled tip depends on the
/// step (docs/validation.md: 180°, λ = 4 at CFL 0.4, 0.2, 0.1, 0.05: 5.8%, 5.1%, 4.1%, 3.1% of L;
/// 90°, λ = 6: 0.72%, 0.50%, 0.33%): the 2D cases run at CFL 0.1 and are held to 3%, except
/// antiparallel at λ = 4 (near the buckling load, where the tip is most sensitive), held to the
/// 4.5% measured there. 3D runs at CFL 0.4 to stay small, where 180° is 3.4% of L: held to 4%.
fn tip_tolerance(dim: usize, case: &Beam) -> f64 {
    match (dim, case.phi_deg >= 180.0, case.lambda < 5.0) {
        (_, false, _) => 0.03,
        (2, true, false) => 0.03,
        (2, true, true) => 0.045,
        (_, true, _) => 0.04,
    }
}

/// The walker's dx, 6 per cell across the thickness, one beam per (φ in degrees, λ) of `angles`,
/// run in `D` dimensions and held to `tolerance` of L each, having settled.
fn check_walker_beams<const D: usize>(
    angles: &[(f64, f64)],
    cfl: f64,
    shape_gradient: bool,
    tolerance: impl Fn(&Beam) -> f64,
) {
    let cases: Vec<Beam> = angles
        .iter()
        .map(|&(phi_deg, lambda)| Beam {
            lambda,
            phi_deg,
            dx: WALKER_DX,
            ppc: ROWS6_PPC,
            l_over_h: BEAM_L_OVER_H,
            cfl,
            shape_gradient,
        })
        .collect();
    let outs = run_beams::<D>(&cases);
    print_beams(D, &cases, &outs);
    for (c, o) in cases.iter().zip(&outs) {
        assert!(o.settled, "{c:?} did not settle");
        assert!(
            o.tip_error < tolerance(c),
            "{c:?}: tip {:.2}% of L from the elastica",
            100.0 * o.tip_error
        );
    }
}

/// The four large-rotation cases: 90°, 135° and 180° at λ = 6, and 180° at λ = 4.
const LARGE_ROTATIONS: [(f64, f64); 4] = [(90.0, 6.0), (135.0, 6.0), (180.0, 6.0), (180.0, 4.0)];

/// Plane strain at the walker's dx with 6 per cell across the thickness, CFL 0.1, against the
/// elastica (tolerances: `tip_tolerance`).
#[test]
fn large_rotation_cantilever_2d() {
    check_walker_beams::<2>(&LARGE_ROTATIONS, 0.1, false, |c| tip_tolerance(2, c));
}

/// The same four cases with F updated from the shape functions' gradient, at CFL 0.4: within 1.5%
/// of L (measured 0.53, 0.67, 0.93 and 0.62%, where the affine update gives 0.72, 1.70, 4.33 and
/// 5.82% at this step; docs/validation.md, "A permanent set of the scheme").
#[test]
fn large_rotation_cantilever_2d_with_f_from_the_shape_gradient() {
    check_walker_beams::<2>(&LARGE_ROTATIONS, 0.4, true, |_| 0.015);
}

/// 3D, a beam two cells wide, the walker's dx, 6 per cell across the thickness, CFL 0.4
/// (tolerances: `tip_tolerance`).
#[test]
fn large_rotation_cantilever_3d() {
    check_walker_beams::<3>(&[(90.0, 6.0), (180.0, 6.0)], 0.4, false, |c| {
        tip_tolerance(3, c)
    });
}

/// The convergence table of docs/validation.md: rows across the thickness at the walker's dx,
/// then dx refined at 6 per cell across the thickness. BEAM_DIM=3 for 3D, BEAM_CASES to pick
/// (e.g. "90:6,180:6"), BEAM_SHAPE=1 for F from the shape functions' gradient.
#[test]
#[ignore = "the convergence table, minutes; run by hand"]
fn large_rotation_convergence_table() {
    let dim: usize = std::env::var("BEAM_DIM").map_or(2, |s| s.parse().unwrap());
    let l_over_h: f64 =
        std::env::var("BEAM_L_OVER_H").map_or(BEAM_L_OVER_H, |s| s.parse().unwrap());
    let cfl: f64 = std::env::var("BEAM_CFL").map_or(0.4, |s| s.parse().unwrap());
    let angles: Vec<(f64, f64)> = std::env::var("BEAM_CASES")
        .unwrap_or_else(|_| "90:6,135:6,180:6".into())
        .split(',')
        .map(|p| {
            let (a, l) = p.split_once(':').unwrap();
            (a.parse().unwrap(), l.parse().unwrap())
        })
        .collect();
    let resolutions: Vec<(f64, usize)> = std::env::var("BEAM_RES")
        .unwrap_or_else(|_| "0.1:2,0.1:4,0.1:6,0.1:8,0.07:6,0.05:6".into())
        .split(',')
        .map(|p| {
            let (d, r) = p.split_once(':').unwrap();
            (d.parse::<f64>().unwrap() * 1e-3, r.parse().unwrap())
        })
        .collect();
    let cases: Vec<Beam> = angles
        .iter()
        .flat_map(|&(phi_deg, lambda)| {
            resolutions.iter().map(move |&(dx, rows)| Beam {
                lambda,
                phi_deg,
                dx,
                ppc: [2, rows, 2],
                l_over_h,
                cfl,
                shape_gradient: false,
            })
        })
        .collect();
    let outs = if dim == 2 {
        run_beams::<2>(&cases)
    } else {
        run_beams::<3>(&cases)
    };
    print_beams(dim, &cases, &outs);
}
