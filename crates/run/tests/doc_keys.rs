//! docs/keys.md lists every key of the scenario and experiment files, and nothing else.
//!
//! The keys are collected from resolved experiments (`config.resolved.toml`, which holds the whole
//! resolved scenario under `[scenario]`): the built-in defaults, both presets, and one variant for
//! each tagged choice (field programs, wall rules, height rules, encodings, mutations, restarts)
//! and each optional key. A key added to the code without a row in the page fails here, as does a
//! row for a key that no longer exists.

use magevo_run::experiment::{Experiment, ExperimentOverrides};
use std::collections::BTreeSet;
use std::path::Path;
use toml::{Table, Value};

/// The resolved experiment of `preset` with `sets` (as `--set`), optionally from a file.
fn resolved(file: Option<&Path>, preset: &str, sets: &[&str]) -> Table {
    let o = ExperimentOverrides {
        sets: sets.iter().map(|s| s.to_string()).collect(),
        ..Default::default()
    };
    let exp = Experiment::load(file, Some(preset), &o)
        .unwrap_or_else(|e| panic!("preset {preset} with {sets:?}: {e}"));
    toml::from_str(&exp.to_toml()).expect("a resolved experiment parses")
}

/// Every path in `t`, tables included, into `all`, and the paths of values into `leaves`: a list
/// of tables is written `key[]`, and the scenario's keys lose their `scenario.` prefix, as on the
/// page.
fn paths(prefix: &str, t: &Table, all: &mut BTreeSet<String>, leaves: &mut BTreeSet<String>) {
    for (k, v) in t {
        let key = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        let on_page = key.strip_prefix("scenario.").unwrap_or(&key).to_string();
        all.insert(on_page.clone());
        match v {
            Value::Table(sub) => paths(&key, sub, all, leaves),
            Value::Array(items) if !items.is_empty() && items.iter().all(Value::is_table) => {
                let key = format!("{key}[]");
                for item in items {
                    paths(&key, item.as_table().expect("a table"), all, leaves);
                }
            }
            _ => {
                leaves.insert(on_page);
            }
        }
    }
}

/// The keys in the first column of the page's tables.
fn documented() -> BTreeSet<String> {
    let page = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/keys.md");
    let text = std::fs::read_to_string(&page).expect("docs/keys.md exists");
    // The study file's keys have their own section (checked by magevo-run's study::file tests).
    let text = text.split("\n## The study file").next().unwrap_or_default();
    text.lines()
        .filter_map(|l| l.strip_prefix("| `"))
        .filter_map(|l| l.split_once("` |").map(|(k, _)| k.to_string()))
        .collect()
}

#[test]
fn the_keys_page_lists_every_key_and_only_keys() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("robot.toml"), "name = \"from a file\"\n").unwrap();
    let experiment = dir.path().join("experiment.toml");
    std::fs::write(&experiment, "scenario_file = \"robot.toml\"\n").unwrap();

    let variants: Vec<Table> = vec![
        resolved(None, "thesis", &[]),
        resolved(None, "thesis-code", &[]),
        resolved(Some(&experiment), "thesis", &[]),
        resolved(
            None,
            "thesis",
            &[
                "label=\"a study\"",
                "target=3.0",
                "scenario.time.cfl=0.2",
                "scenario.physics.flip_time_s=7e-5",
                "scenario.physics.viscosity_pa_s=1.0",
                "scenario.physics.strain_update=\"shape-gradient\"",
                "scenario.physics.plane=\"stress\"",
                "scenario.limits.max_particles=6000000",
                "scenario.fitness.segment=3",
                "scenario.fitness.height_from_s=0.05",
                "scenario.fitness.gait.cycle_s=0.1",
                "scenario.robot.segment_materials=[\"elastomer\", \"elastomer\", \"elastomer\", \
                 \"elastomer\", \"elastomer\", \"elastomer\", \"elastomer\", \"elastomer\", \
                 \"elastomer\"]",
                "scenario.robot.clamps=[{ min_mm = [0.0, 0.0, 0.0], max_mm = [25.0, 4.0, 25.0] }]",
                "scenario.field.program=\"rotating\"",
                "scenario.field.magnitude_mt=6.0",
                "scenario.field.frequency_hz=5.0",
                "scenario.boundary.floor={ rule = \"friction\", mu = 0.6 }",
                "scenario.boundary.walls={ rule = \"friction\", mu = 0.1 }",
                "scenario.fitness.height_rule={ rule = \"all-relative\" }",
                "encoding={ encoding = \"direction\" }",
                "cmaes.max_generations=50",
                "cmaes.max_evaluations=600",
                "cmaes.ftarget=-10.0",
                "cmaes.tolstagnation=0",
                "restart={ strategy = \"ipop\", max_total_evaluations = 5000 }",
            ],
        ),
        resolved(
            None,
            "thesis",
            &[
                "scenario.field.program=\"table\"",
                "scenario.field.times_s=[0.0, 0.1]",
                "scenario.field.values_mt=[[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
                "scenario.fitness.height_rule={ rule = \"none\" }",
                "encoding={ encoding = \"direction-levels\", levels = [0.5, 1.0] }",
                "search_keys=[{ key = \"robot.remanence_t\", lower = 0.05, upper = 0.1 }]",
                "restart={ strategy = \"target\", target = 0.5, by_generation = 20 }",
            ],
        ),
        resolved(
            None,
            "thesis",
            &[
                "algorithm=\"ga\"",
                "ga.max_generations=50",
                "ga.max_evaluations=600",
                "ga.ftarget=-10.0",
                "ga.mutation={ kind = \"gaussian\", per_gene_probability = 0.2, sigma = 0.1 }",
                "restart={ strategy = \"bipop\" }",
            ],
        ),
        resolved(
            None,
            "thesis",
            &["multi_fidelity={ every = 2, top = 2, dim = 3, radius = 0.2, preset = \"accurate\", scenario = {} }"],
        ),
        resolved(None, "thesis", &["objective=\"sphere:10\""]),
        resolved(
            None,
            "thesis",
            &[
                "algorithm=\"nsga2\"",
                "popsize=8",
                "encoding={ encoding = \"direction-levels\", levels = [0.5, 1.0] }",
                "objectives=[{ name = \"distance\", sense = \"max\", reference = 0.0 }, \
                 { name = \"directions\", sense = \"min\", tolerance_deg = 10.0, \
                 min_magnitude = 0.05 }, { name = \"levels\", sense = \"min\", tolerance = 0.05 }]",
            ],
        ),
        resolved(
            None,
            "thesis",
            &[
                "objective=\"zdt1:30\"",
                "algorithm=\"nsga2\"",
                "popsize=8",
                "nsga2.crossover_probability=0.8",
                "nsga2.mutation_probability=0.1",
                "nsga2.max_generations=5",
                "nsga2.max_evaluations=100",
                "nsga2.reference_point=[1.1, 1.1]",
            ],
        ),
        resolved(
            None,
            "thesis",
            &[
                "objective=\"zdt1:30\"",
                "algorithm=\"mo-cmaes\"",
                "popsize=8",
                "mo_cmaes.success=\"better-than-parent\"",
                "mo_cmaes.max_generations=5",
                "mo_cmaes.max_evaluations=100",
                "mo_cmaes.reference_point=[1.1, 1.1]",
            ],
        ),
        resolved(None, "accurate", &[]),
        resolved(
            None,
            "thesis",
            &[
                "scenario.boundary.floor={ rule = \"grip\", time_s = 1e-5 }",
                "scenario.boundary.walls={ rule = \"grip\", time_s = 2e-5 }",
            ],
        ),
    ];
    let (mut all, mut leaves) = (BTreeSet::new(), BTreeSet::new());
    for t in &variants {
        paths("", t, &mut all, &mut leaves);
    }
    // `scenario_file` is read, then dropped from the resolved file (its scenario is inline there).
    assert_eq!(
        variants[2]["scenario"]["name"].as_str(),
        Some("from a file")
    );
    all.insert("scenario_file".to_string());
    let page = documented();
    let missing: Vec<_> = leaves.difference(&page).collect();
    assert!(
        missing.is_empty(),
        "keys without a row in docs/keys.md: {missing:?}"
    );
    let unknown: Vec<_> = page.difference(&all).collect();
    assert!(
        unknown.is_empty(),
        "rows in docs/keys.md for keys the resolved files do not have: {unknown:?}"
    );
}
