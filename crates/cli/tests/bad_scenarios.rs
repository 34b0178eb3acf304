//! Bad scenario files and bad overrides: each is refused before any simulation, with a non-zero
//! exit and a message that names the file and the key.

mod common;
use common::*;

/// Runs `simulate FILE` (2D, very short) and returns stderr, asserting failure.
fn simulate_file(text: &str, extra: &[&str]) -> (String, String) {
    let d = tmp();
    let f = write(d.path(), "bad_scenario.toml", text);
    let out = d.path().join("out");
    let mut args = vec![
        "simulate",
        s(&f),
        "--dim",
        "2",
        "--duration",
        "0.001",
        "-q",
        "--out",
        s(&out),
    ];
    args.extend_from_slice(extra);
    let err = run_err(d.path(), &args);
    assert!(
        !out.join("summary.json").exists(),
        "a refused scenario must not leave a summary"
    );
    (err, "bad_scenario.toml".into())
}

#[test]
fn unknown_key() {
    let (err, file) = simulate_file("[robot]\nlenght_mm = 3.7\n", &[]);
    assert_contains_all(&err, &[&file, "lenght_mm"]);
}

#[test]
fn unknown_top_level_key() {
    let (err, file) = simulate_file("durations_s = 0.1\n", &[]);
    assert_contains_all(&err, &[&file, "durations_s"]);
}

#[test]
fn wrong_type() {
    let (err, file) = simulate_file("[robot]\nsegments = \"nine\"\n", &[]);
    assert_contains_all(&err, &[&file, "segments"]);
}

#[test]
fn negative_shear_modulus() {
    let text = r#"
[[materials]]
name = "elastomer"
shear_modulus = -28166.0
bulk_modulus = 563320.0
density = 1860.0
"#;
    let (err, file) = simulate_file(text, &[]);
    assert_contains_all(&err, &[&file, "materials[0].shear_modulus", "-28166"]);
}

#[test]
fn dt_far_above_the_stable_step() {
    let (err, file) = simulate_file("[time]\ndt_s = 1e-4\n", &[]);
    assert_contains_all(&err, &[&file, "dt"]);
    // The message must say what the stable step is, not only that dt is wrong.
    let lower = err.to_lowercase();
    assert!(
        lower.contains("stable") || lower.contains("cfl"),
        "the message should name the stable step: {err}"
    );
    // The stable step at the walker's settings: dx/c·CFL ≈ 0.1 mm / 18 m/s · 0.5 ≈ 2.7e-6 s; some
    // number of that order must be in the message.
    assert!(
        err.contains("e-6") || err.contains("e-7") || err.contains("0.0000"),
        "the message should give the stable step's value: {err}"
    );
}

#[test]
fn robot_outside_the_domain() {
    let (err, file) = simulate_file("[robot]\norigin_mm = [3.0, 30.0, 1.74]\n", &[]);
    assert_contains_all(&err, &[&file, "robot.origin_mm"]);
}

#[test]
fn robot_through_the_floor() {
    let (err, file) = simulate_file("[robot]\norigin_mm = [3.0, 4.0, -0.5]\n", &[]);
    assert_contains_all(&err, &[&file, "robot.origin_mm"]);
}

#[test]
fn unknown_preset() {
    let d = tmp();
    let err = run_err(
        d.path(),
        &[
            "simulate",
            "--preset",
            "thesis-cod",
            "--dim",
            "2",
            "--duration",
            "0.001",
            "-q",
            "--out",
            s(&d.path().join("o")),
        ],
    );
    assert_contains_all(&err, &["preset", "thesis-cod", "thesis-code"]);
}

#[test]
fn bad_set_syntax() {
    let d = tmp();
    for bad in [
        "duration_s",
        "=3",
        "robot..segments=3",
        ".x=1",
        "duration_s.x=1",
    ] {
        let err = run_err(
            d.path(),
            &sim2d(
                "0.001",
                &["-q", "--set", bad, "--out", s(&d.path().join("o"))],
            ),
        );
        assert!(err.contains("--set"), "`--set {bad}`: {err}");
    }
}

#[test]
fn set_of_an_unknown_key_names_it() {
    let d = tmp();
    let err = run_err(
        d.path(),
        &sim2d(
            "0.001",
            &[
                "-q",
                "--set",
                "robot.colour=3",
                "--out",
                s(&d.path().join("o")),
            ],
        ),
    );
    assert!(err.contains("colour"), "{err}");
}

#[test]
fn set_with_a_bad_value_names_the_key() {
    let d = tmp();
    let err = run_err(
        d.path(),
        &[
            "simulate",
            "--dim",
            "2",
            "--duration",
            "0.001",
            "-q",
            "--set",
            "materials=[]",
            "--out",
            s(&d.path().join("o")),
        ],
    );
    assert!(err.contains("materials"), "{err}");
}

#[test]
fn missing_scenario_file() {
    let d = tmp();
    let err = run_err(
        d.path(),
        &[
            "simulate",
            "does_not_exist.toml",
            "-q",
            "--out",
            s(&d.path().join("o")),
        ],
    );
    assert!(err.contains("does_not_exist.toml"), "{err}");
}

#[test]
fn toml_syntax_error_names_the_file() {
    let (err, file) = simulate_file("[robot\nsegments = 9\n", &[]);
    assert!(err.contains(&file), "{err}");
}

/// Bug: errors that carry a cause (`ScenarioError::Io`, `ScenarioError::Setup`, `RunError::Io`)
/// print the cause twice, because their Display already includes `{source}` and `main` prints the
/// whole chain with `{:#}`: "nope.toml: cannot read: No such file or directory (os error 2): No
/// such file or directory (os error 2)".
#[test]
fn issue_error_cause_is_printed_once() {
    let d = tmp();
    let err = run_err(
        d.path(),
        &[
            "simulate",
            "nope.toml",
            "-q",
            "--out",
            s(&d.path().join("o")),
        ],
    );
    assert_eq!(
        err.matches("os error 2").count(),
        1,
        "the cause is repeated: {err}"
    );
    let f = write(d.path(), "dt.toml", "[time]\ndt_s = 1e-4\n");
    let err = run_err(
        d.path(),
        &[
            "simulate",
            s(&f),
            "--dim",
            "2",
            "-q",
            "--out",
            s(&d.path().join("o")),
        ],
    );
    assert_eq!(
        err.matches("stable dt").count(),
        1,
        "the cause is repeated: {err}"
    );
}

#[test]
fn measure_from_at_or_after_the_end() {
    // `--duration 0.001` ends the run before the fitness would start measuring.
    let (err, file) = simulate_file("[fitness]\nmeasure_from_s = 0.002\n", &[]);
    assert_contains_all(
        &err,
        &[&file, "fitness.measure_from_s", "0.002", "below duration_s"],
    );
}

#[test]
fn average_window_past_the_end() {
    // From 0.0006 s a 0.0005 s window would end after the 0.001 s run.
    let (err, file) = simulate_file(
        "[fitness]\nmeasure_from_s = 0.0006\naverage_over_s = 0.0005\n",
        &[],
    );
    assert_contains_all(
        &err,
        &[&file, "fitness.average_over_s", "0.0005", "<= duration_s"],
    );
}
