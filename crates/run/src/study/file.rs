//! The study file (`magevo study STUDY.toml`): the runs of a study in their order, each with its
//! run directory `<results>/<study>/seed<N>/`, and the checks that follow them (the 3D
//! verification of each study, the long simulations). Paths in the file are relative to the file's
//! folder; they are written relative to the current directory where they lie under it, so that a
//! run started from the study records the same paths `magevo optimize` given the same arguments
//! from that directory does (run.json's `source`, summary.json's `design`).

use crate::error::RunError;
use serde::Deserialize;
use std::collections::BTreeSet;
use std::path::{Component, Path, PathBuf};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileToml {
    results: Option<String>,
    #[serde(default, rename = "run")]
    runs: Vec<RunToml>,
    verify: Option<VerifyToml>,
    #[serde(default, rename = "simulate")]
    simulations: Vec<SimulateToml>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RunToml {
    study: String,
    seeds: Vec<u64>,
    experiment: Option<String>,
    preset: Option<String>,
    algorithm: Option<String>,
    #[serde(default)]
    sets: Vec<String>,
    label: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct VerifyToml {
    #[serde(default = "three")]
    dim: usize,
    #[serde(default = "one")]
    top: usize,
    #[serde(default)]
    rank: crate::verify::Rank,
    #[serde(default)]
    sets: Vec<String>,
}

fn three() -> usize {
    3
}
fn one() -> usize {
    1
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SimulateToml {
    folder: String,
    study: Option<String>,
    seed: Option<u64>,
    #[serde(default = "run_scenario")]
    scenario: String,
    dim: Option<usize>,
    duration_s: f64,
    #[serde(default)]
    sets: Vec<String>,
    animate_ms: Option<f64>,
    table: Option<String>,
    #[serde(default)]
    table_at_s: Vec<f64>,
}

fn run_scenario() -> String {
    "run".into()
}

/// A study file, read and checked.
#[derive(Debug, Clone)]
pub struct Study {
    /// The study file.
    pub path: PathBuf,
    /// The folder of the run directories.
    pub results: PathBuf,
    /// The runs, in study order.
    pub runs: Vec<StudyRun>,
    /// The 3D check of each study once all its seeds have finished.
    pub verify: Option<VerifySpec>,
    /// The long simulations after the runs.
    pub simulations: Vec<SimulationSpec>,
}

/// One run of the study: one seed of one `[[run]]` entry.
#[derive(Debug, Clone)]
pub struct StudyRun {
    /// The study (the folder under `results`).
    pub study: String,
    /// The seed.
    pub seed: u64,
    /// `<study>/seed<N>`, what `--filter` matches and the output names.
    pub name: String,
    /// The run directory.
    pub dir: PathBuf,
    /// The experiment file, if any.
    pub experiment: Option<PathBuf>,
    /// The preset, if any.
    pub preset: Option<String>,
    /// The algorithm, if any.
    pub algorithm: Option<String>,
    /// The `--set` overrides, the label's last.
    pub sets: Vec<String>,
}

/// `[verify]`: each study's best designs checked at another fidelity.
#[derive(Debug, Clone)]
pub struct VerifySpec {
    /// The dimension of the check.
    pub dim: usize,
    /// Best distinct designs per run.
    pub top: usize,
    /// Which designs are ranked (`rank = "confirmed"`: a multi-fidelity run's confirmed ones).
    pub rank: crate::verify::Rank,
    /// Further scenario overrides.
    pub sets: Vec<String>,
}

/// Which scenario a long simulation runs in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimScenario {
    /// The run's own (`magevo simulate --run RUN`).
    Run,
    /// The built-in walker, with the design file's settings (`magevo simulate --design FILE`).
    Default,
}

/// `[[simulate]]`: a run's best design and the human design simulated again, into
/// `RUN/<folder>/best` and `RUN/<folder>/human`.
#[derive(Debug, Clone)]
pub struct SimulationSpec {
    /// The folder inside the run directory (`long-1.2s`; the report reads `long-*`).
    pub folder: String,
    /// Only this study; None: every study.
    pub study: Option<String>,
    /// This seed's run; None: the study's winner (the highest fitness in best.toml), once every
    /// seed has finished.
    pub seed: Option<u64>,
    /// The scenario.
    pub scenario: SimScenario,
    /// `--dim`.
    pub dim: Option<usize>,
    /// Simulated time, s.
    pub duration_s: f64,
    /// `--set` over the scenario.
    pub sets: Vec<String>,
    /// An animation frame every this many ms.
    pub animate_ms: Option<f64>,
    /// A CSV of the central segment's distance for each study's simulated designs.
    pub table: Option<PathBuf>,
    /// The times of the table's columns, s.
    pub table_at_s: Vec<f64>,
}

impl Study {
    /// Reads and checks a study file. Errors name the file, the key and the value.
    pub fn load(path: &Path) -> Result<Self, RunError> {
        let text = std::fs::read_to_string(path).map_err(RunError::io(path))?;
        let file: FileToml = toml::from_str(&text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            RunError::Other(format!(
                "{}{}: {}",
                path.display(),
                line.map(|l| format!(":{l}")).unwrap_or_default(),
                e.message().trim()
            ))
        })?;
        let source = path.display().to_string();
        let base = path.parent().unwrap_or(Path::new(""));
        let results = relative_path(base, file.results.as_deref().unwrap_or("."));
        let runs = runs_of(&source, base, &results, &file.runs)?;
        let studies: Vec<&str> = runs.iter().map(|r| r.study.as_str()).collect();
        let simulations = file
            .simulations
            .iter()
            .enumerate()
            .map(|(i, s)| simulation_of(&source, i, s, &results, &runs, &studies))
            .collect::<Result<_, _>>()?;
        let verify = file.verify.map(|v| VerifySpec {
            dim: v.dim,
            top: v.top,
            rank: v.rank,
            sets: v.sets,
        });
        if let Some(v) = &verify {
            if v.dim != 2 && v.dim != 3 {
                return Err(RunError::invalid(&source, "verify.dim", v.dim, "2 or 3"));
            }
            if v.top == 0 {
                return Err(RunError::invalid(&source, "verify.top", 0, ">= 1"));
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            results,
            runs,
            verify,
            simulations,
        })
    }

    /// The studies in order of their first run.
    pub fn studies(&self) -> Vec<&str> {
        let mut seen = BTreeSet::new();
        self.runs
            .iter()
            .map(|r| r.study.as_str())
            .filter(|s| seen.insert(*s))
            .collect()
    }

    /// The runs of `study`, in order.
    pub fn runs_of(&self, study: &str) -> std::vec::IntoIter<&StudyRun> {
        let runs: Vec<&StudyRun> = self.runs.iter().filter(|r| r.study == study).collect();
        runs.into_iter()
    }

    /// The study state file.
    pub fn state_file(&self) -> PathBuf {
        self.results.join(magevo_format::STUDY_STATE_FILE)
    }
}

fn runs_of(
    source: &str,
    base: &Path,
    results: &Path,
    entries: &[RunToml],
) -> Result<Vec<StudyRun>, RunError> {
    let mut runs = Vec::new();
    let mut names = BTreeSet::new();
    for (i, e) in entries.iter().enumerate() {
        let key = |k: &str| format!("run[{i}].{k}");
        if !is_plain_name(&e.study) {
            return Err(RunError::invalid(
                source,
                &key("study"),
                format!("{:?}", e.study),
                "a folder name: letters, digits, '-', '_' or '.', not starting with '.'",
            ));
        }
        if e.seeds.is_empty() {
            return Err(RunError::invalid(
                source,
                &key("seeds"),
                "[]",
                "at least one seed",
            ));
        }
        let experiment = e.experiment.as_deref().map(|x| relative_path(base, x));
        if let Some(x) = &experiment {
            if !x.is_file() {
                return Err(RunError::invalid(
                    source,
                    &key("experiment"),
                    format!("{:?}", e.experiment.as_deref().unwrap_or_default()),
                    format!("an experiment file ({} is not a file)", x.display()),
                ));
            }
        }
        let mut sets = e.sets.clone();
        if let Some(l) = &e.label {
            sets.push(format!("label={}", toml::Value::String(l.clone())));
        }
        for &seed in &e.seeds {
            let name = format!("{}/seed{seed}", e.study);
            if !names.insert(name.clone()) {
                return Err(RunError::invalid(
                    source,
                    &key("seeds"),
                    seed,
                    format!("a seed not listed before for study {}", e.study),
                ));
            }
            runs.push(StudyRun {
                study: e.study.clone(),
                seed,
                dir: under(results, &format!("{}/seed{seed}", e.study)),
                name,
                experiment: experiment.clone(),
                preset: e.preset.clone(),
                algorithm: e.algorithm.clone(),
                sets: sets.clone(),
            });
        }
    }
    Ok(runs)
}

fn simulation_of(
    source: &str,
    i: usize,
    s: &SimulateToml,
    results: &Path,
    runs: &[StudyRun],
    studies: &[&str],
) -> Result<SimulationSpec, RunError> {
    let key = |k: &str| format!("simulate[{i}].{k}");
    if !(s.folder.starts_with("long-") && is_plain_name(&s.folder)) {
        return Err(RunError::invalid(
            source,
            &key("folder"),
            format!("{:?}", s.folder),
            "a folder name starting with long- (the report draws the run's long-* folders)",
        ));
    }
    if let Some(st) = &s.study {
        if !studies.contains(&st.as_str()) {
            return Err(RunError::invalid(
                source,
                &key("study"),
                format!("{st:?}"),
                "a study of a [[run]] entry",
            ));
        }
    }
    if let Some(seed) = s.seed {
        let Some(st) = &s.study else {
            return Err(RunError::invalid(
                source,
                &key("seed"),
                seed,
                "only with `study` (a seed of that study)",
            ));
        };
        if !runs.iter().any(|r| &r.study == st && r.seed == seed) {
            return Err(RunError::invalid(
                source,
                &key("seed"),
                seed,
                format!("a seed of study {st}"),
            ));
        }
    }
    let scenario = match s.scenario.as_str() {
        "run" => SimScenario::Run,
        "default" => SimScenario::Default,
        other => {
            return Err(RunError::invalid(
                source,
                &key("scenario"),
                format!("{other:?}"),
                "\"run\" (the run's scenario) or \"default\" (the built-in walker)",
            ))
        }
    };
    if !(s.duration_s.is_finite() && s.duration_s > 0.0) {
        return Err(RunError::invalid(
            source,
            &key("duration_s"),
            s.duration_s,
            "> 0 s",
        ));
    }
    if s.table.is_some() == s.table_at_s.is_empty() {
        return Err(RunError::invalid(
            source,
            &key("table_at_s"),
            format!("{:?}", s.table_at_s),
            "times (s) exactly when `table` is given",
        ));
    }
    if let Some(t) = s.table_at_s.iter().find(|t| !(t.is_finite() && **t >= 0.0)) {
        return Err(RunError::invalid(
            source,
            &key("table_at_s"),
            t,
            "times >= 0 s",
        ));
    }
    Ok(SimulationSpec {
        folder: s.folder.clone(),
        study: s.study.clone(),
        seed: s.seed,
        scenario,
        dim: s.dim,
        duration_s: s.duration_s,
        sets: s.sets.clone(),
        animate_ms: s.animate_ms,
        table: s.table.as_deref().map(|t| relative_path(results, t)),
        table_at_s: s.table_at_s.clone(),
    })
}

/// `rel` inside the results folder `results`, without a leading `./`.
pub fn under(results: &Path, rel: &str) -> PathBuf {
    relative_path(results, rel)
}

/// A folder name that stays inside its parent.
fn is_plain_name(s: &str) -> bool {
    !s.is_empty()
        && !s.starts_with('.')
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
}

/// `rel` under `base` (unless absolute), with `.` and `dir/..` taken out, and relative to the
/// current directory when it lies under it.
pub fn relative_path(base: &Path, rel: &str) -> PathBuf {
    let joined = base.join(rel);
    let mut clean = PathBuf::new();
    for c in joined.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir
                if matches!(clean.components().next_back(), Some(Component::Normal(_))) =>
            {
                clean.pop();
            }
            other => clean.push(other),
        }
    }
    if clean.is_absolute() {
        if let Ok(cwd) = std::env::current_dir() {
            if let Ok(under) = clean.strip_prefix(&cwd) {
                return if under.as_os_str().is_empty() {
                    PathBuf::from(".")
                } else {
                    under.to_path_buf()
                };
            }
        }
    }
    if clean.as_os_str().is_empty() {
        return PathBuf::from(".");
    }
    clean
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every key of the study file parses and has a row in docs/keys.md's study section.
    #[test]
    fn every_key_is_documented() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("e.toml"), "").unwrap();
        let text = r#"results = "r"
[[run]]
study = "a"
seeds = [1]
experiment = "e.toml"
preset = "thesis"
algorithm = "ga"
sets = []
label = "l"
[verify]
dim = 3
top = 1
rank = "search"
sets = []
[[simulate]]
folder = "long-x"
study = "a"
seed = 1
scenario = "run"
dim = 2
duration_s = 1.0
sets = []
animate_ms = 5.0
table = "t.csv"
table_at_s = [0.5]
"#;
        let path = d.path().join("s.toml");
        std::fs::write(&path, text).unwrap();
        Study::load(&path).unwrap();
        let page = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/keys.md"),
        )
        .unwrap();
        let section = page
            .split("\n## The study file")
            .nth(1)
            .expect("a study section");
        let mut table = "";
        for line in text.lines() {
            if let Some(t) = line.strip_prefix("[[").or(line.strip_prefix('[')) {
                table = t.trim_end_matches(']');
                continue;
            }
            let key = line.split(" =").next().unwrap();
            let row = match table {
                "" => format!("| `{key}` |"),
                "verify" => format!("| `verify.{key}` |"),
                t => format!("| `{t}[].{key}` |"),
            };
            assert!(section.contains(&row), "no row {row} in docs/keys.md");
        }
    }

    #[test]
    fn paths_are_cleaned_and_made_relative() {
        assert_eq!(
            relative_path(Path::new("results"), "../examples/x.toml"),
            PathBuf::from("examples/x.toml")
        );
        assert_eq!(
            relative_path(Path::new("results"), "."),
            PathBuf::from("results")
        );
        assert_eq!(relative_path(Path::new(""), "."), PathBuf::from("."));
        let cwd = std::env::current_dir().unwrap();
        assert_eq!(relative_path(&cwd.join("a"), "../b"), PathBuf::from("b"));
    }
}
