//! Does the walker's strip keep a permanent set after cycles of large bending? A free strip of the
//! walker's elastomer and thickness (2D, no gravity, no floor, the walker's grid damping), its two
//! halves magnetized in opposite directions along it, is arched by a field normal to it that ramps
//! up and drops back in each 0.1 s cycle (the walker's sawtooth), for five cycles, then relaxes
//! with the field off. An elastic body returns flat; what arch is left is deformation the scheme
//! kept. Diagnostic, by hand:
//!
//!     cargo test -p magevo-mpm --release --test permanent_set -- --ignored --nocapture
//!
//! (`PSET_CASES="0.1:1,0.05:5"` picks dx in mm and cycles, `PSET_CFL` the step, default 0.126,
//! `PSET_FLIP` the FLIP fraction per step, default 0, `PSET_ROWS` and `PSET_ALONG` the particles
//! per cell across the thickness and along the strip, default 6 and 2, `PSET_FIELD` the peak
//! field in T, default 0.008, `PSET_TRIANGLE=1` a field that falls as slowly as it rises,
//! `PSET_SHAPE=1` F from the shape functions' gradient, `SimParams::f_from_shape_gradient`.)

mod common;
use common::*;
use magevo_mpm::*;

/// (the arch, centre height above the ends' in mm, at each cycle's peak; the arch left after the
/// field has been off for `relax` s) at grid spacing `dx`.
fn cycles(dx: f64, peak_field: f64, n: usize, relax: f64, shape_gradient: bool) -> (Vec<f64>, f64) {
    let (length, thickness) = (3.7e-3, 0.185e-3);
    let material = walker_material();
    let c = timestep::wave_speed::<2>(&material, 1860.0);
    let cfl: f64 = std::env::var("PSET_CFL").map_or(0.126, |v| v.parse().expect("PSET_CFL"));
    let dt = cfl * dx / c;
    let mut params = quiet_params::<2>(dx, (8e-3 / dx).round() as usize, dt);
    params.damping = 180.0;
    params.flip = std::env::var("PSET_FLIP").map_or(0.0, |v| v.parse().expect("PSET_FLIP"));
    params.f_from_shape_gradient = shape_gradient || std::env::var_os("PSET_SHAPE").is_some();
    let rows: f64 = std::env::var("PSET_ROWS").map_or(6.0, |v| v.parse().expect("PSET_ROWS"));
    let along_per_cell: f64 =
        std::env::var("PSET_ALONG").map_or(2.0, |v| v.parse().expect("PSET_ALONG"));
    let along = (length / dx * along_per_cell).round() as usize;
    let across = (thickness / dx * rows).round() as usize;
    let mut ps = ParticleSet::<2>::new();
    for i in 0..along {
        for k in 0..across {
            ps.push(ParticleInit {
                position: Position::<2>::new(
                    2.15e-3 + (i as f64 + 0.5) * length / along as f64,
                    4e-3 + (k as f64 + 0.5) * thickness / across as f64,
                ),
                velocity: Vector::zeros(),
                volume: (length / along as f64 * thickness / across as f64) as Real,
                density: 1860.0,
                remanence: Vector::<2>::new(if 2 * i < along { 0.0778 } else { -0.0778 }, 0.0),
                material: 0,
                fixed: false,
                group: 0,
            });
        }
    }
    let ends: Vec<usize> = (0..ps.len())
        .filter(|&p| p / across < 2 || p / across >= along - 2)
        .collect();
    let centre: Vec<usize> = (0..ps.len())
        .filter(|&p| (along / 2 - 1..along / 2 + 1).contains(&(p / across)))
        .collect();
    let mut sim = Simulation::new(params, vec![material], ps).unwrap();
    let arch = |sim: &Simulation<2>| {
        let z = |set: &[usize]| {
            let p = sim.particles();
            set.iter().map(|&i| p.x[i][1]).sum::<f64>() / set.len() as f64
        };
        (z(&centre) - z(&ends)) * 1e3
    };
    let triangle = std::env::var_os("PSET_TRIANGLE").is_some();
    let mut peaks = vec![f64::MIN; n];
    while sim.time() < 0.1 * n as f64 {
        let t = sim.time();
        let s = (t * 10.0).fract();
        // The walker's sawtooth (up over the cycle, then off at once), or with PSET_TRIANGLE up
        // over half the cycle and down over the other half.
        let s = if triangle {
            1.0 - (2.0 * s - 1.0).abs()
        } else {
            s
        };
        sim.step(&Vector::<2>::new(0.0, (-peak_field * s) as Real))
            .unwrap();
        let k = ((sim.time() * 10.0) as usize).min(n - 1);
        peaks[k] = peaks[k].max(arch(&sim).abs());
    }
    let end = sim.time() + relax;
    while sim.time() < end {
        sim.step(&Vector::<2>::zeros()).unwrap();
    }
    (peaks, arch(&sim))
}

/// One sawtooth cycle at dx 0.1 mm: with F from the affine matrix C the strip keeps 0.108 mm of
/// its 1.35 mm arch, with F from the shape functions' gradient 0.006 mm (measured).
#[test]
fn f_from_the_shape_gradient_leaves_no_permanent_set_after_a_bending_cycle() {
    let ((_, affine), (_, shape)) = std::thread::scope(|s| {
        let a = s.spawn(|| cycles(1e-4, 8e-3, 1, 0.1, false));
        let b = s.spawn(|| cycles(1e-4, 8e-3, 1, 0.1, true));
        (a.join().unwrap(), b.join().unwrap())
    });
    println!("arch left after one cycle: affine {affine:.4} mm, shape gradient {shape:.4} mm");
    assert!(affine.abs() > 0.08, "affine: {affine} mm");
    assert!(shape.abs() < 0.02, "shape gradient: {shape} mm");
}

#[test]
#[ignore = "diagnostic table"]
fn permanent_set_table() {
    // PSET_CASES="dx_mm:cycles,..." (default: five cycles at dx 0.1, 0.07 and 0.05 mm).
    let cases: Vec<(f64, usize)> = std::env::var("PSET_CASES")
        .unwrap_or_else(|_| "0.1:5,0.07:5,0.05:5".into())
        .split(',')
        .map(|c| {
            let (dx, n) = c.split_once(':').expect("dx_mm:cycles");
            (dx.parse::<f64>().unwrap() * 1e-3, n.parse().unwrap())
        })
        .collect();
    let peak: f64 = std::env::var("PSET_FIELD").map_or(8e-3, |v| v.parse().expect("PSET_FIELD"));
    let rows: Vec<_> = std::thread::scope(|s| {
        let h: Vec<_> = cases
            .iter()
            .map(|&(dx, n)| s.spawn(move || (dx, n, cycles(dx, peak, n, 0.1, false))))
            .collect();
        h.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (dx, n, (peaks, left)) in rows {
        println!(
            "dx {:.2} mm, {n} cycles: arch at each cycle's peak {:?} mm; left after 0.1 s off: {:.4} mm",
            dx * 1e3,
            peaks.iter().map(|p| (p * 1e4).round() / 1e4).collect::<Vec<_>>(),
            left
        );
    }
}
