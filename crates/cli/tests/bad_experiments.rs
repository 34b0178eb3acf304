//! Bad experiment files and flags for `optimize`: a non-zero exit, a message naming the file and
//! the key, and no run directory left behind.

mod common;
use common::*;

/// Runs `optimize FILE` and returns stderr, asserting failure and that no run was started.
fn optimize_file(text: &str, extra: &[&str]) -> String {
    let d = tmp();
    let f = write(d.path(), "bad_experiment.toml", text);
    let out = d.path().join("run");
    let mut args = vec!["optimize", s(&f), "-q", "--out", s(&out)];
    args.extend_from_slice(extra);
    let err = run_err(d.path(), &args);
    assert!(
        !out.join("checkpoint.json").exists(),
        "a refused experiment must not start a run"
    );
    err
}

#[test]
fn unknown_key() {
    let err = optimize_file("generatoins = 3\n", &[]);
    assert_contains_all(&err, &["bad_experiment.toml", "generatoins"]);
}

#[test]
fn unknown_algorithm() {
    let err = optimize_file("algorithm = \"foo\"\ngenerations = 1\n", &[]);
    assert_contains_all(&err, &["bad_experiment.toml", "algorithm", "foo", "cmaes"]);
}

#[test]
fn zero_popsize() {
    let err = optimize_file("popsize = 0\ngenerations = 1\n", &[]);
    assert_contains_all(&err, &["bad_experiment.toml", "popsize"]);
}

#[test]
fn negative_popsize_is_a_type_error_naming_the_key() {
    let err = optimize_file("popsize = -4\ngenerations = 1\n", &[]);
    assert_contains_all(&err, &["bad_experiment.toml", "popsize"]);
}

#[test]
fn wrong_type() {
    let err = optimize_file("seed = \"one\"\n", &[]);
    assert_contains_all(&err, &["bad_experiment.toml", "seed"]);
}

#[test]
fn bad_inline_scenario_key_names_the_file_and_key() {
    let err = optimize_file("generations = 1\n[scenario.robot]\nsegmnts = 9\n", &[]);
    assert_contains_all(&err, &["bad_experiment.toml", "segmnts"]);
}

#[test]
fn bad_inline_scenario_value_names_the_file_and_key() {
    let err = optimize_file(
        "generations = 1\n[[scenario.materials]]\nname = \"elastomer\"\nshear_modulus = -1.0\nbulk_modulus = 5e5\ndensity = 1860.0\n",
        &[],
    );
    assert_contains_all(&err, &["bad_experiment.toml", "materials[0].shear_modulus"]);
}

#[test]
fn missing_scenario_file_is_named() {
    let err = optimize_file("generations = 1\nscenario_file = \"nope.toml\"\n", &[]);
    assert!(err.contains("nope.toml"), "{err}");
}

#[test]
fn algorithm_flag_foo() {
    let d = tmp();
    let err = run_err(
        d.path(),
        &[
            "optimize",
            "--algorithm",
            "foo",
            "--generations",
            "1",
            "-q",
            "--out",
            s(&d.path().join("r")),
        ],
    );
    assert_contains_all(&err, &["algorithm", "foo"]);
}

#[test]
fn popsize_flag_zero() {
    let d = tmp();
    let err = run_err(
        d.path(),
        &[
            "optimize",
            "--popsize",
            "0",
            "--generations",
            "1",
            "-q",
            "--out",
            s(&d.path().join("r")),
        ],
    );
    assert!(err.contains("popsize"), "{err}");
}

#[test]
fn unknown_objective() {
    let d = tmp();
    let err = run_err(
        d.path(),
        &[
            "optimize",
            "--objective",
            "shpere:4",
            "--generations",
            "1",
            "-q",
            "--out",
            s(&d.path().join("r")),
        ],
    );
    assert_contains_all(&err, &["objective", "shpere"]);
}

#[test]
fn unknown_preset() {
    let d = tmp();
    let err = run_err(
        d.path(),
        &[
            "optimize",
            "--preset",
            "nope",
            "--generations",
            "1",
            "-q",
            "--out",
            s(&d.path().join("r")),
        ],
    );
    assert_contains_all(&err, &["preset", "nope"]);
}

#[test]
fn bad_set_syntax() {
    let d = tmp();
    let err = run_err(
        d.path(),
        &[
            "optimize",
            "--set",
            "generations",
            "-q",
            "--out",
            s(&d.path().join("r")),
        ],
    );
    assert!(err.contains("--set"), "{err}");
}

#[test]
fn set_of_an_unknown_scenario_key() {
    let d = tmp();
    let err = run_err(
        d.path(),
        &[
            "optimize",
            "--set",
            "scenario.duraton_s=0.01",
            "--generations",
            "1",
            "-q",
            "--out",
            s(&d.path().join("r")),
        ],
    );
    assert!(err.contains("duraton_s"), "{err}");
}

/// Regression: `[cmaes] sigma0` (and the solver's population keys) used to be silently replaced by
/// the top-level `sigma0` / `popsize`. They are now aliases of the top-level keys; a file that gives
/// both with different values is refused, naming both.
#[test]
fn conflicting_solver_alias_and_top_level_key_are_refused() {
    let err = optimize_file(
        "generations = 1\nsigma0 = 1.0\n[cmaes]\nsigma0 = 0.3\n",
        &[],
    );
    assert_contains_all(
        &err,
        &["bad_experiment.toml", "cmaes.sigma0", "`sigma0`", "1.0"],
    );
    let err = optimize_file("generations = 1\npopsize = 12\n[ga]\npopulation = 8\n", &[]);
    assert_contains_all(&err, &["bad_experiment.toml", "ga.population", "`popsize`"]);
}

/// A searched scenario key (`search_keys`) that is no real of the scenario, an empty range, a
/// range end the scenario refuses, a key searched twice, or keys on a test function: each named
/// with its entry, key and value.
#[test]
fn bad_search_keys() {
    let key = |k: &str, lo: f64, hi: f64| {
        format!("[[search_keys]]\nkey = \"{k}\"\nlower = {lo:?}\nupper = {hi:?}\n")
    };
    let g = "generations = 1\n";
    let err = optimize_file(&format!("{g}{}", key("field.frequncy_hz", 5.0, 30.0)), &[]);
    assert_contains_all(
        &err,
        &[
            "bad_experiment.toml",
            "search_keys[0].key",
            "field.frequncy_hz",
            "real",
        ],
    );
    let err = optimize_file(&format!("{g}{}", key("robot.segments", 5.0, 30.0)), &[]);
    assert_contains_all(&err, &["search_keys[0].key", "robot.segments"]);
    let err = optimize_file(&format!("{g}{}", key("field.frequency_hz", 30.0, 5.0)), &[]);
    assert_contains_all(&err, &["search_keys[0].upper", "5"]);
    let err = optimize_file(&format!("{g}{}", key("field.frequency_hz", 0.0, 30.0)), &[]);
    assert_contains_all(&err, &["search_keys[0].lower", "frequency_hz", "> 0"]);
    let twice = format!(
        "{g}{}{}",
        key("field.frequency_hz", 5.0, 30.0),
        key("field.frequency_hz", 5.0, 10.0)
    );
    let err = optimize_file(&twice, &[]);
    assert_contains_all(&err, &["search_keys[1].key", "once"]);
    let err = optimize_file(
        &format!(
            "{g}objective = \"sphere:3\"\n{}",
            key("field.frequency_hz", 5.0, 30.0)
        ),
        &[],
    );
    assert_contains_all(&err, &["search_keys[0]", "test-function"]);
    let err = optimize_file(
        &format!("{g}[[search_keys]]\nkey = \"field.frequency_hz\"\nlower = 5.0\n"),
        &[],
    );
    assert_contains_all(&err, &["bad_experiment.toml", "upper"]);
}
