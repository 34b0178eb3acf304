//! The gait rules of `[fitness.gait]`, on cases designed from the physics (as
//! crates/cli/tests/fitness_rules.rs does for the thesis's rules).
//!
//! The strip starts ~1.7 mm above the floor and falls for ~30 ms. Under grid damping γ = 180 1/s a
//! rigid body under an acceleration g moves d(t) = (g/γ)(t − (1 − e^(−γt))/γ): with gravity
//! pointing up (and the magnetization off, so that the field does not bend it) the strip rises by
//! 8.9 µm by the first check at 1.4 ms. A strip magnetized uniformly along +y in a field rotating in
//! the y–z plane turns with the field like a compass needle: it flips.

use magevo_scenario::{human_design, NoObserver, Outcome, RunLimits, Scenario};

fn drift_mm(g: f64, t: f64) -> f64 {
    let gamma = 180.0;
    g / gamma * (t - (1.0 - (-gamma * t).exp()) / gamma) * 1e3
}

/// The walker in 2D for `duration` s under `sets`, the human design.
fn run(duration: f64, sets: &[&str]) -> Outcome {
    let mut all = vec!["dim=2".to_string(), format!("duration_s={duration}")];
    all.extend(sets.iter().map(|s| s.to_string()));
    let s = Scenario::load(None, None, &all).unwrap();
    s.simulate(
        &s.config.robot.magnetization,
        RunLimits::default(),
        &mut NoObserver,
    )
    .unwrap()
}

const RISING: [&str; 2] = ["physics.gravity=[0.0, 0.0, 9.81]", "robot.remanence_t=0.0"];

/// One check, at 1.4 ms, of a strip rising 8.9 µm by then, against a central-relative limit
/// `rise` µm above its start.
fn rising(rise_um: f64, rules: &str) -> Outcome {
    let limit = format!(
        "fitness.height_rule={{ rule = \"central-relative\", max_rise_mm = {} }}",
        rise_um * 1e-3
    );
    let rules = format!("fitness.gait.rules=\"{rules}\"");
    run(0.0014, &[RISING[0], RISING[1], &limit, &rules])
}

#[test]
fn graded_height_rule_tells_a_near_miss_from_a_far_miss() {
    let rise = drift_mm(9.81, 0.0014);
    assert!(rise > 0.0085 && rise < 0.0095, "{rise}");
    // The thesis's rule: 0.9 µm over the limit and 6.9 µm over score alike, −3 / 1.4 ms.
    let near_stop = rising(8.0, "stop");
    let far_stop = rising(2.0, "stop");
    for o in [&near_stop, &far_stop] {
        assert_eq!(o.termination.name(), "height", "{o:?}");
        assert!(
            (o.fitness_mm - -3.0 / 0.0014).abs() < 1e-6,
            "{}",
            o.fitness_mm
        );
    }
    assert!(near_stop.gait.height_excess_mm > 0.0 && near_stop.gait.penalty_mm == 0.0);
    // Graded: both complete, each losing 100 mm per mm over the limit.
    let near = rising(8.0, "graded");
    let far = rising(2.0, "graded");
    for (o, limit_um) in [(&near, 8.0), (&far, 2.0)] {
        assert_eq!(o.termination.name(), "completed", "{o:?}");
        let excess = o.gait.height_excess_mm;
        assert!(
            (excess - (rise - limit_um * 1e-3)).abs() < 0.05 * rise,
            "excess {excess} for a rise of {rise} over a {limit_um} µm limit"
        );
        assert!((o.gait.penalty_mm - 100.0 * excess).abs() < 1e-12);
        assert!((o.fitness_mm - (o.distance_mm - o.gait.penalty_mm)).abs() < 1e-12);
    }
    assert!(near.fitness_mm > far.fitness_mm + 0.5, "{near:?} {far:?}");
    assert!(
        near.fitness_mm > -0.1,
        "a 0.9 µm miss costs about 0.09 mm: {near:?}"
    );
}

#[test]
fn graded_backward_rule_penalises_the_distance_beyond_the_limit() {
    let back = drift_mm(9.81, 0.0014);
    let o = run(
        0.0014,
        &[
            "physics.gravity=[0.0, -9.81, -9.81]",
            "fitness.backward_limit_mm=0.004",
            "fitness.gait.rules=\"graded\"",
            "fitness.gait.backward_penalty_per_mm=50",
        ],
    );
    assert_eq!(o.termination.name(), "completed", "{o:?}");
    let excess = o.gait.backward_excess_mm;
    assert!(
        (excess - (back - 0.004)).abs() < 0.05 * back,
        "{excess} vs {back}"
    );
    assert!((o.fitness_mm - (o.distance_mm - 50.0 * excess)).abs() < 1e-12);
}

#[test]
fn stop_rules_are_unchanged_by_the_gait_keys_left_at_their_defaults() {
    let plain = run(0.003, &[]);
    let explicit = run(
        0.003,
        &[
            "fitness.gait.rules=\"stop\"",
            "fitness.gait.height_penalty_per_mm=5",
        ],
    );
    assert_eq!(plain.fitness_mm.to_bits(), explicit.fitness_mm.to_bits());
    assert_eq!(plain.trajectory, explicit.trajectory);
    assert_eq!(plain.gait.penalty_mm, 0.0);
}

const COMPASS: &str = "robot.magnetization=[[1.0,0.0],[1.0,0.0],[1.0,0.0],[1.0,0.0],[1.0,0.0],\
                       [1.0,0.0],[1.0,0.0],[1.0,0.0],[1.0,0.0]]";
const TURNING: &str = "field={ program = \"rotating\", magnitude_mt = 10.0, frequency_hz = 10.0 }";
const NO_LIMITS: [&str; 2] = [
    "fitness.height_rule={ rule = \"none\" }",
    "fitness.backward_limit_mm=1e9",
];

#[test]
fn no_flip_rule_stops_a_strip_that_turns_over() {
    let free = run(0.04, &[COMPASS, TURNING, NO_LIMITS[0], NO_LIMITS[1]]);
    assert_eq!(
        free.termination.name(),
        "completed",
        "{:?}",
        free.termination
    );
    assert!(
        free.gait.min_end_lead_mm < 0.0,
        "it turned over: {:?}",
        free.gait
    );
    let ruled = run(
        0.04,
        &[
            COMPASS,
            TURNING,
            NO_LIMITS[0],
            NO_LIMITS[1],
            "fitness.gait.no_flip=true",
        ],
    );
    assert_eq!(ruled.termination.name(), "flip", "{:?}", ruled.termination);
    assert!(
        ruled.fitness_mm < -50.0,
        "scored penalty / t: {}",
        ruled.fitness_mm
    );
    // The walker arches but keeps its ends in order, so the rule leaves it alone.
    let walker = run(0.04, &["fitness.gait.no_flip=true"]);
    assert_eq!(walker.termination.name(), "completed");
    assert!(walker.gait.min_end_lead_mm > 0.5, "{:?}", walker.gait);
    assert_eq!(
        human_design(),
        Scenario::builtin().config.robot.magnetization
    );
}

#[test]
fn floor_contact_rule_stops_a_body_that_stays_in_the_air_for_a_cycle() {
    // 10 ms cycles: the strip is still falling from 1.7 mm at 10 ms, so its first cycle has no
    // contact, judged at the first check after it (8 × 1.4 ms).
    let cycle = [
        "fitness.gait.floor_contact=true",
        "fitness.gait.cycle_s=0.01",
    ];
    let o = run(0.012, &cycle);
    assert_eq!(o.termination.name(), "jump", "{:?}", o.termination);
    let t = match o.termination {
        magevo_scenario::Termination::LeftFloor {
            t_s,
            cycle,
            lowest_mm,
            contact_mm,
        } => {
            assert_eq!(cycle, 0);
            assert!(
                lowest_mm > 1.0 && (contact_mm - 0.3).abs() < 1e-12,
                "{lowest_mm} {contact_mm}"
            );
            t_s
        }
        _ => unreachable!(),
    };
    assert!((t - 8.0 * 2000.0 * 7e-7).abs() < 1e-12, "{t}");
    // Placed on the floor (its lowest particles 0.045 mm above the origin's 0.2 mm), it touches.
    // The floor pushes it up by a few µm, so the height rule is off for it.
    let low = run(
        0.012,
        &[
            cycle[0],
            cycle[1],
            "robot.origin_mm=[3.0027, 3.8552, 0.2]",
            NO_LIMITS[0],
        ],
    );
    assert_eq!(low.termination.name(), "completed", "{:?}", low.termination);
    assert_eq!(low.gait.cycle_lowest_mm.len(), 1, "{:?}", low.gait);
    // The walker over its two 0.1 s field cycles touches down in both.
    let walker = run(0.2, &["fitness.gait.floor_contact=true"]);
    assert_eq!(walker.termination.name(), "completed");
    assert_eq!(walker.gait.cycle_lowest_mm.len(), 2, "{:?}", walker.gait);
    assert!(walker.gait.cycle_lowest_mm.iter().all(|&z| z < 0.3));
}

#[test]
fn bad_gait_and_robust_keys_are_refused_with_the_key_and_what_is_allowed() {
    let err = |sets: &[&str]| {
        let all: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Scenario::load(None, None, &all).unwrap_err().to_string()
    };
    let e = err(&["fitness.gait.height_penalty_per_mm=-1"]);
    assert!(
        e.contains("fitness.gait.height_penalty_per_mm") && e.contains(">= 0"),
        "{e}"
    );
    let e = err(&["fitness.gait.rules=\"soft\""]);
    assert!(e.contains("soft"), "{e}");
    let e = err(&[
        "field={ program = \"table\", times_s = [0.0, 1.0], values_mt = [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]] }",
        "fitness.gait.floor_contact=true",
    ]);
    assert!(
        e.contains("fitness.gait.cycle_s") && e.contains("no period"),
        "{e}"
    );
    let e = err(&["fitness.robust.perturbations=4"]);
    assert!(
        e.contains("fitness.robust.perturbations") && e.contains("angle_deg"),
        "{e}"
    );
    let e = err(&["fitness.robust.friction_pct=10"]);
    assert!(
        e.contains("fitness.robust.friction_pct") && e.contains("friction floor"),
        "{e}"
    );
    let e = err(&["fitness.robust.cvar_fraction=0"]);
    assert!(
        e.contains("fitness.robust.cvar_fraction") && e.contains("(0, 1]"),
        "{e}"
    );
    let e = err(&["fitness.robust.magnitude_pct=100"]);
    assert!(e.contains("fitness.robust.magnitude_pct"), "{e}");
    let e = err(&["fitness.robust.aggregate=\"median\""]);
    assert!(e.contains("median"), "{e}");
}

/// Regression test: the floor-contact rule measures from the floor on the particles where it is
/// set. With the plane at 0.5 mm the walker rests 0.2 mm above where the grid floor would be
/// (0.25 mm + the 0.05 mm gap), and would be stopped as a jumper if the rule measured from there.
#[test]
fn floor_contact_is_judged_at_the_particle_floors_plane() {
    let walker = run(
        0.2,
        &[
            "fitness.gait.floor_contact=true",
            "physics.particle_floor_mm=0.5",
        ],
    );
    assert_eq!(
        walker.termination.name(),
        "completed",
        "{:?}",
        walker.termination
    );
    assert_eq!(walker.gait.cycle_lowest_mm.len(), 2, "{:?}", walker.gait);
    assert!(
        walker
            .gait
            .cycle_lowest_mm
            .iter()
            .all(|&z| (0.5..0.55).contains(&z)),
        "{:?}",
        walker.gait
    );
}
