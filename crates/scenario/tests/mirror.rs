//! `domain.mirror_x`: where the half model is used, how "on" centres the strip, what it refuses,
//! and that the half model walks as the whole one over a short window.

use magevo_scenario::{human_design, NoObserver, RunLimits, Scenario};

fn load(sets: &[&str]) -> Scenario {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scenario::load(None, Some("thesis"), &sets).unwrap()
}

#[test]
fn auto_mirrors_the_thesis_walker_and_keeps_an_off_centre_one_whole() {
    // The thesis walker's centre, x = 3.75 mm, lies half-way between two node planes: auto
    // mirrors it, unmoved.
    let thesis = load(&["dim=3"]);
    assert_eq!(thesis.mirror_plane(3).unwrap(), Some((3.75, 0.0)));
    // 2D has no x axis.
    assert_eq!(thesis.mirror_plane(2).unwrap(), None);
    // accurate's lattice (two particles per cell across the width) is mirrored too.
    let accurate = Scenario::load(None, Some("accurate"), &["dim=3".to_string()]).unwrap();
    assert_eq!(accurate.mirror_plane(3).unwrap(), Some((3.75, 0.0)));
    // The published code's placement, x = 3.7527 mm, is not a multiple of dx/2: auto leaves it
    // whole, and so does the thesis-code preset (random particles, and that placement).
    let off_centre = load(&["dim=3", "robot.origin_mm=[3.0027,3.8552,1.7409]"]);
    assert_eq!(off_centre.mirror_plane(3).unwrap(), None);
    let code = Scenario::load(None, Some("thesis-code"), &["dim=3".to_string()]).unwrap();
    assert_eq!(code.config.robot.origin_mm[0], 3.0027);
    assert_eq!(code.mirror_plane(3).unwrap(), None);
    let off = load(&["dim=3", "domain.mirror_x=off"]);
    assert_eq!(off.mirror_plane(3).unwrap(), None);
}

#[test]
fn on_centres_an_off_centre_walker_and_simulates_half_of_it() {
    let placed = "robot.origin_mm=[3.0027,3.8552,1.7409]";
    let on = load(&["dim=3", "domain.mirror_x=on", placed]);
    let (plane, shift) = on.mirror_plane(3).unwrap().unwrap();
    assert!((plane - 3.75).abs() < 1e-12 && (shift + 0.0027).abs() < 1e-9);
    let half = on.build::<3>(&human_design()).unwrap();
    let whole = load(&["dim=3", placed])
        .build::<3>(&human_design())
        .unwrap();
    assert_eq!(2 * half.particles().len(), whole.particles().len());
    assert!(half.particles().x.iter().all(|x| x[0] > 3.75e-3));
    assert_eq!(half.params().symmetry_plane, Some(3.75e-3));
}

#[test]
fn on_refuses_what_is_not_symmetric() {
    for (set, word) in [
        ("sampling.kind=random", "sampling.kind"),
        ("sampling.per_cell_per_axis=3", "odd"),
        ("physics.gravity=[0.1,0.0,-9.81]", "gravity"),
    ] {
        let s = load(&["dim=3", "domain.mirror_x=on", set]);
        let err = s.mirror_plane(3).unwrap_err().to_string();
        assert!(
            err.contains("domain.mirror_x") && err.contains(word),
            "{set}: {err}"
        );
        // auto quietly keeps these whole.
        let auto = load(&["dim=3", set]);
        assert_eq!(auto.mirror_plane(3).unwrap(), None, "{set}");
    }
    let err = Scenario::load(None, Some("thesis"), &["domain.mirror_x=half".to_string()])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("domain.mirror_x") && err.contains("auto"),
        "{err}"
    );
}

#[test]
fn the_half_model_walks_as_the_whole_one_over_a_short_window() {
    // 2 ms of the thesis walker (the drop), whole and mirrored: the same segment means to
    // round-off. (The whole 0.2 s is compared in docs/performance.md.)
    let run = |mirror: &str| {
        load(&[
            "dim=3",
            "duration_s=0.002",
            &format!("domain.mirror_x={mirror}"),
        ])
        .simulate(&human_design(), RunLimits::default(), &mut NoObserver)
        .unwrap()
    };
    let (whole, half) = (run("off"), run("auto"));
    assert_eq!(2 * half.particles, whole.particles);
    let (a, b) = (
        whole.trajectory.last().unwrap(),
        half.trajectory.last().unwrap(),
    );
    let drop = a.segments_mm[4][2] - whole.trajectory[0].segments_mm[4][2];
    assert!(drop < -1e-3, "the strip should fall ({drop} mm)");
    for (s, (p, q)) in a.segments_mm.iter().zip(&b.segments_mm).enumerate() {
        for axis in 0..3 {
            assert!(
                (p[axis] - q[axis]).abs() < 1e-6,
                "segment {s} axis {axis}: whole {} half {} mm",
                p[axis],
                q[axis]
            );
        }
    }
}
