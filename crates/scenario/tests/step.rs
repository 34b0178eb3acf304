//! The time step: the walker's distance must not depend on it where the floor rule is formulated
//! per unit time (Coulomb friction), while the original's stick rule, which acts per step, is
//! shown to (docs/validation.md, "The step"); a CFL number at the limit runs; and the rules can be
//! checked at the last step.

use magevo_scenario::{human_design, NoObserver, RunLimits, Scenario, Termination};

fn scenario(sets: &[&str]) -> Scenario {
    let all: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scenario::load(None, None, &all).unwrap_or_else(|e| panic!("{sets:?}: {e}"))
}

/// The human design's 2D distance over the first stride (0.1 s, thesis sampling), mm, on `floor`
/// at CFL number `cfl`, with the keys `extra` set.
fn stride(floor: &str, cfl: f64, extra: &[&str]) -> f64 {
    let floor = format!("boundary.floor={floor}");
    let cfl = format!("time.cfl={cfl}");
    let mut sets = vec![
        "dim=2",
        "duration_s=0.1",
        "fitness.height_rule={ rule = \"none\" }",
        &floor,
        &cfl,
    ];
    sets.extend_from_slice(extra);
    let s = scenario(&sets);
    let o = s
        .simulate(&human_design(), RunLimits::default(), &mut NoObserver)
        .unwrap();
    assert!(matches!(o.termination, Termination::Completed), "{o:?}");
    o.distance_mm
}

/// [`stride`] for each (floor, CFL number, extra keys) of `runs`, two runs at a time, in order.
fn strides(runs: &[(&str, f64, &[&str])]) -> Vec<f64> {
    std::thread::scope(|s| {
        let handles: Vec<_> = runs
            .chunks(2)
            .map(|pair| {
                s.spawn(move || {
                    pair.iter()
                        .map(|&(floor, cfl, extra)| stride(floor, cfl, extra))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    })
}

/// |a − b| relative to |b|.
fn change(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// Regression test of the step dependence: halving the step from the thesis's CFL 0.126 moves the
/// stick floor's first stride from 1.320 to 1.106 mm (19% of the latter, measured), the friction
/// floor's from 1.175 to 1.182 mm (0.6%). Four runs of 288 particles, two at a time (~10 s of CPU).
#[test]
fn friction_floor_converges_in_the_step_where_stick_does_not() {
    let (friction, stick) = ("{ rule = \"friction\", mu = 1.0 }", "{ rule = \"stick\" }");
    let d = strides(&[
        (friction, 0.126, &[]),
        (friction, 0.063, &[]),
        (stick, 0.126, &[]),
        (stick, 0.063, &[]),
    ]);
    let (friction, stick) = (change(d[0], d[1]), change(d[2], d[3]));
    println!(
        "friction {:.5} / {:.5} mm ({:.2}%), stick {:.5} / {:.5} mm ({:.2}%)",
        d[0],
        d[1],
        100.0 * friction,
        d[2],
        d[3],
        100.0 * stick
    );
    // The walker walks on both floors: a distance that converges because it is 0 proves nothing.
    assert!(d.iter().all(|&x| x > 0.5), "{d:?}");
    assert!(
        friction < 0.02,
        "friction floor moved {:.2}%",
        100.0 * friction
    );
    assert!(stick > 0.10, "stick floor moved only {:.2}%", 100.0 * stick);
}

/// `time.cfl = 0.5` is the validation's limit; the engine, which measures the CFL number from the
/// particles' f32 mass and volume, once read it as 0.50000003 and refused the step.
#[test]
fn a_cfl_number_at_the_limit_runs() {
    let s = scenario(&["dim=2", "duration_s=1e-5", "time.cfl=0.5"]);
    let o = s
        .simulate(&human_design(), RunLimits::default(), &mut NoObserver)
        .unwrap_or_else(|e| panic!("time.cfl = 0.5 refused: {e}"));
    assert!((o.cfl.cfl_number - 0.5).abs() < 1e-6, "{:?}", o.cfl);
    assert!(o.steps > 0);
    let over = scenario(&["dim=2", "duration_s=1e-5", "time.dt_s=2.9e-6"]);
    let err = over
        .simulate(&human_design(), RunLimits::default(), &mut NoObserver)
        .expect_err("a step above the limit is still refused");
    assert!(err.to_string().contains("dt"), "{err}");
}

/// `fitness.check_final_step`: a rule broken at the last step only is seen with it, and not
/// without (the thesis's checks come every 2000 steps and the last one before the end of a 0.2 s
/// run is at 0.1988 s). Here the run is 15 steps, checks every 1000, and a height limit the
/// walker breaks from the start (a rise of at most −10 µm).
#[test]
fn the_final_step_is_checked_on_request() {
    let base = [
        "dim=2",
        "duration_s=1e-5",
        "fitness.check_every_steps=1000",
        "fitness.height_rule={ rule = \"central-relative\", max_rise_mm = -0.01 }",
    ];
    let run = |extra: &[&str]| {
        let sets: Vec<&str> = base.iter().chain(extra).copied().collect();
        scenario(&sets)
            .simulate(&human_design(), RunLimits::default(), &mut NoObserver)
            .unwrap()
    };
    let unchecked = run(&[]);
    assert!(
        matches!(unchecked.termination, Termination::Completed),
        "{:?}",
        unchecked.termination
    );
    let checked = run(&["fitness.check_final_step=true"]);
    assert!(
        matches!(checked.termination, Termination::HeightExceeded { .. }),
        "{:?}",
        checked.termination
    );
    assert_eq!(checked.steps, unchecked.steps);
    assert!(checked.fitness_mm < 0.0);
}

/// `fitness.height_from_s`: the height rule waits until then. The walker starts in the air and
/// falls, so a limit below its start height (here 18.4 µm below, the margin of
/// results/study-margin.toml) stops it at the first check without the key; judged from 5 ms on,
/// when it has fallen about 0.12 mm, it completes, and a limit it cannot meet by then (0.5 mm
/// below) still stops it, at the first check from 5 ms on. A time past the run is refused by name.
#[test]
fn the_height_rule_can_wait_for_the_landing() {
    let run = |rise: &str, extra: &[&str]| {
        let rule =
            format!("fitness.height_rule={{ rule = \"central-relative\", max_rise_mm = {rise} }}");
        let mut sets = vec!["dim=2", "duration_s=0.01", rule.as_str()];
        sets.extend_from_slice(extra);
        scenario(&sets)
            .simulate(&human_design(), RunLimits::default(), &mut NoObserver)
            .unwrap()
    };
    let from = ["fitness.height_from_s=0.005"];
    let at_once = run("-0.0184", &[]);
    match at_once.termination {
        Termination::HeightExceeded { t_s, .. } => assert!(t_s < 0.002, "{t_s}"),
        ref t => panic!("{t:?}"),
    }
    let landed = run("-0.0184", &from);
    assert!(
        matches!(landed.termination, Termination::Completed),
        "{:?}",
        landed.termination
    );
    let deep = run("-0.5", &from);
    match deep.termination {
        Termination::HeightExceeded { t_s, .. } => assert!((0.005..0.0065).contains(&t_s), "{t_s}"),
        ref t => panic!("{t:?}"),
    }
    let err = Scenario::load(
        None,
        None,
        &[
            "duration_s=0.01".into(),
            "fitness.height_from_s=0.01".into(),
        ],
    )
    .expect_err("a time past the run is refused");
    assert!(err.to_string().contains("fitness.height_from_s"), "{err}");
}

/// Regression test of what the shape gradient does to the walker's step dependence on the
/// friction floor: a quarter of the thesis's step moves the first stride by 4.6% with the affine
/// update (1.1749 → 1.1227 mm) and by 0.3% with the shape gradient (1.0692 → 1.0662 mm), measured;
/// the drift of F accumulates per step. Four runs of 288 particles, two at a time (~15 s of CPU).
#[test]
fn the_shape_gradient_removes_most_of_the_walkers_step_dependence() {
    let friction = "{ rule = \"friction\", mu = 1.0 }";
    let shape: &[&str] = &["physics.strain_update=\"shape-gradient\""];
    let d = strides(&[
        (friction, 0.126, &[]),
        (friction, 0.0315, &[]),
        (friction, 0.126, shape),
        (friction, 0.0315, shape),
    ]);
    let (affine, gradient) = (change(d[0], d[1]), change(d[2], d[3]));
    println!(
        "affine {:.5} / {:.5} mm ({:.2}%), shape gradient {:.5} / {:.5} mm ({:.2}%)",
        d[0],
        d[1],
        100.0 * affine,
        d[2],
        d[3],
        100.0 * gradient
    );
    assert!(gradient < 0.015, "shape gradient moved {gradient}");
    assert!(affine > 0.03, "affine moved only {affine}");
}

/// `physics.strain_update` reaches the engine, stays out of resolved files at its default (so the
/// thesis presets' files are unchanged), is what `accurate` sets, and a misspelt value is refused
/// with the key and the allowed values.
#[test]
fn physics_strain_update_is_validated_and_reaches_the_engine() {
    let shape_of = |s: &Scenario| {
        s.build::<2>(&human_design())
            .unwrap()
            .params()
            .f_from_shape_gradient
    };
    let s = scenario(&["dim=2", "physics.strain_update=\"shape-gradient\""]);
    assert!(shape_of(&s));
    assert!(s
        .to_toml()
        .lines()
        .any(|l| l == "strain_update = \"shape-gradient\""));
    let default = scenario(&["dim=2"]);
    assert!(!shape_of(&default));
    assert!(!default
        .to_toml()
        .lines()
        .any(|l| l.starts_with("strain_update")));
    let accurate = Scenario::load(None, Some("accurate"), &["dim=2".to_string()]).unwrap();
    assert!(shape_of(&accurate));
    let thesis = Scenario::load(None, Some("thesis"), &["dim=2".to_string()]).unwrap();
    assert!(!shape_of(&thesis));
    let e = Scenario::load(
        None,
        None,
        &["physics.strain_update=\"gradient\"".to_string()],
    )
    .unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("physics.strain_update") && msg.contains("shape-gradient"),
        "{msg}"
    );
}

/// `physics.flip_time_s` reaches the engine as the fraction exp(−dt/τ) of a step (0 for 0, 1 for
/// inf), stays out of resolved files at its default (so the thesis presets' files are unchanged),
/// and a negative time is refused with the key.
#[test]
fn physics_flip_time_is_validated_and_reaches_the_engine_as_a_fraction_per_step() {
    let flip_of = |s: &Scenario| s.build::<2>(&human_design()).unwrap().params().flip;
    let s = scenario(&["dim=2", "time.dt_s=7e-7", "physics.flip_time_s=7e-5"]);
    assert!(
        (flip_of(&s) - (-0.01f64).exp()).abs() < 1e-12,
        "{}",
        flip_of(&s)
    );
    assert!(s.to_toml().lines().any(|l| l.starts_with("flip_time_s = ")));
    assert_eq!(
        flip_of(&scenario(&["dim=2", "physics.flip_time_s=inf"])),
        1.0
    );
    let default = scenario(&["dim=2"]);
    assert_eq!(flip_of(&default), 0.0);
    assert!(!default.to_toml().lines().any(|l| l.starts_with("flip")));
    let e = Scenario::load(None, None, &["physics.flip_time_s=-1.0".to_string()]).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("physics.flip_time_s") && msg.contains(">= 0"),
        "{msg}"
    );
}

/// `physics.plane = "stress"` gives the 2D model plane stress's small-strain stiffness (the
/// bending modulus E, not E/(1 − ν²)), leaves 3D alone, stays out of resolved files at its
/// default, and a misspelt value is refused with the key and the allowed values.
#[test]
fn physics_plane_stress_softens_the_2d_material_only() {
    use magevo_mpm::Material;
    let moduli = |m: &Material| match m {
        Material::NeoHookean(n) => (n.shear_modulus, n.bulk_modulus),
        other => panic!("the walker's material is neo-Hookean, not {other:?}"),
    };
    let strain = scenario(&["dim=2"]);
    let stress = scenario(&["dim=2", "physics.plane=\"stress\""]);
    let (g, k) = moduli(&strain.build::<2>(&human_design()).unwrap().materials()[0]);
    let (g2, k2) = moduli(&stress.build::<2>(&human_design()).unwrap().materials()[0]);
    assert_eq!(g, g2);
    // The plane-strain bending modulus 4G(λ + G)/(λ + 2G) with the softened λ is the 3D
    // Young's modulus 9KG/(3K + G).
    let lambda = k2 - 2.0 * g / 3.0;
    let bending = 4.0 * g * (lambda + g) / (lambda + 2.0 * g);
    let young = 9.0 * k * g / (3.0 * k + g);
    assert!(
        (bending / young - 1.0).abs() < 1e-12,
        "{bending} against {young}"
    );
    assert!(k2 < k);
    let (_, k3) = moduli(&stress.build::<3>(&human_design()).unwrap().materials()[0]);
    assert_eq!(k3, k);
    assert!(stress.to_toml().lines().any(|l| l == "plane = \"stress\""));
    assert!(!strain.to_toml().lines().any(|l| l.starts_with("plane")));
    let e = Scenario::load(None, None, &["physics.plane=\"planar\"".to_string()]).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("physics.plane") && msg.contains("\"stress\""),
        "{msg}"
    );
}

/// `physics.viscosity_pa_s` reaches the engine, stays out of resolved files when 0 (every preset),
/// and a negative or non-finite viscosity is refused with the key and the allowed range.
#[test]
fn physics_viscosity_is_validated_and_reaches_the_engine() {
    let viscosity_of = |s: &Scenario| s.build::<2>(&human_design()).unwrap().params().viscosity;
    let s = scenario(&["dim=2", "physics.viscosity_pa_s=5"]);
    assert_eq!(viscosity_of(&s), 5.0);
    assert!(s.to_toml().lines().any(|l| l == "viscosity_pa_s = 5.0"));
    let default = scenario(&["dim=2"]);
    assert_eq!(viscosity_of(&default), 0.0);
    assert!(!default.to_toml().contains("viscosity"));
    for value in ["-1", "inf"] {
        let e =
            Scenario::load(None, None, &[format!("physics.viscosity_pa_s={value}")]).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("physics.viscosity_pa_s") && msg.contains(">= 0"),
            "{msg}"
        );
    }
}

/// `physics.particle_floor_mm` reaches the engine in m, stays out of resolved files when unset,
/// is what `accurate` sets (0.3 mm), and a plane within the grid floor's reach or above the robot is refused with the key and the
/// allowed range.
#[test]
fn physics_particle_floor_is_validated_and_reaches_the_engine_in_metres() {
    let floor_of = |s: &Scenario| {
        s.build::<2>(&human_design())
            .unwrap()
            .params()
            .particle_floor
    };
    let s = scenario(&["dim=2", "physics.particle_floor_mm=0.3"]);
    assert_eq!(floor_of(&s), Some(0.3e-3));
    assert!(s.to_toml().lines().any(|l| l == "particle_floor_mm = 0.3"));
    let default = scenario(&["dim=2"]);
    assert_eq!(floor_of(&default), None);
    assert!(!default.to_toml().contains("particle_floor"));
    let accurate = Scenario::load(None, Some("accurate"), &["dim=2".to_string()]).unwrap();
    assert_eq!(floor_of(&accurate), Some(0.3e-3));
    for (value, why) in [("0.2", "grid floor's reach"), ("1.8", "robot.origin_mm[2]")] {
        let e = Scenario::load(None, None, &[format!("physics.particle_floor_mm={value}")])
            .unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("physics.particle_floor_mm") && msg.contains(value) && msg.contains(why),
            "{msg}"
        );
    }
}

/// Regression test of what the floor on the particles does to the walker's dependence on where
/// it sits on the grid: moving the robot by half a cell along y moves the first stride (friction
/// floor, shape gradient, thesis step) by 1.8% on the grid floor (1.0692 → 1.0501 mm) and by 0.22%
/// on the particle floor at 0.3 mm (0.9820 → 0.9842 mm), measured. Four runs of 288 particles, two
/// at a time (~15 s of CPU).
#[test]
fn the_particle_floor_removes_the_walkers_dependence_on_its_place_on_the_grid() {
    let friction = "{ rule = \"friction\", mu = 1.0 }";
    let (shape, moved) = (
        "physics.strain_update=\"shape-gradient\"",
        "robot.origin_mm=[3.0027, 3.9052, 1.7409]",
    );
    let floor = "physics.particle_floor_mm=0.3";
    let d = strides(&[
        (friction, 0.126, &[shape]),
        (friction, 0.126, &[shape, moved]),
        (friction, 0.126, &[shape, floor]),
        (friction, 0.126, &[shape, floor, moved]),
    ]);
    let (grid, particles) = (change(d[0], d[1]), change(d[2], d[3]));
    println!(
        "grid floor {:.5} / {:.5} mm ({:.2}%), particle floor {:.5} / {:.5} mm ({:.3}%)",
        d[0],
        d[1],
        100.0 * grid,
        d[2],
        d[3],
        100.0 * particles
    );
    assert!(particles < 0.005, "the particle floor moved {particles}");
    assert!(grid > 0.01, "the grid floor moved only {grid}");
}
