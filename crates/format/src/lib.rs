//! The files of a run directory: what magevo writes to disk and reads back.
//!
//! This crate sits below both the run layer (which writes these files) and the report (which draws
//! them), so that a record changes in one place and neither drags the other along.
//!
//! Units everywhere: mm, s, mT, unless a column name says otherwise. Magnetizations are per segment
//! (y, z) pairs in units of |B_r|.
//!
//! Layout of a run directory (see [`read_run_dir`]):
//!
//! | file                       | written by            | required |
//! |----------------------------|-----------------------|----------|
//! | `run.json`                 | [`write_run_info`]    | yes      |
//! | `generations.csv`          | [`append_line`] + [`GenerationRow::to_csv_line`] or [`write_generations`] | yes |
//! | `evaluations.jsonl`        | [`append_line`] + [`EvaluationRecord::to_json_line`] | no |
//! | `best.toml`                | [`write_design`]      | no       |
//! | `field.csv`                | [`write_field`]       | no       |
//! | `gait/best_trajectory.csv` | [`write_trajectory`]  | no       |
//! | `gait/human_trajectory.csv`| [`write_trajectory`]  | no       |
//! | `gait/best_field.csv`      | [`write_field`]       | no (only when the best has searched keys) |
//! | `best-low.toml`            | [`write_design`]      | no (multi-fidelity runs: the best at the search's fidelity) |
//! | `gait/best_low_trajectory.csv` | [`write_trajectory`] | no (multi-fidelity runs) |
//!
//! A multi-objective run has `front.csv` ([`write_front`]), `front/NNN.toml` (robots) and its own
//! `generations.csv` columns ([`MoGenerationRow`]) instead of `best.toml` and the gait files; see
//! [`read_mo_run_dir`].

mod front;
pub use front::{
    front_design_path, is_mo_run_dir, read_front, read_mo_generations, read_mo_run_dir,
    write_front, Front, MoGenerationRow, MoRunDir, FRONT_DIR, FRONT_FILE, MO_GENERATIONS_HEADER,
};

use serde::{Deserialize, Deserializer, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::fmt::Write as _;
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// `run.json`
pub const RUN_INFO_FILE: &str = "run.json";
/// `generations.csv`
pub const GENERATIONS_FILE: &str = "generations.csv";
/// `evaluations.jsonl`
pub const EVALUATIONS_FILE: &str = "evaluations.jsonl";
/// `best.toml`
pub const BEST_FILE: &str = "best.toml";
/// `field.csv`
pub const FIELD_FILE: &str = "field.csv";
/// `gait/best_trajectory.csv` (relative to the run directory)
pub const BEST_GAIT_FILE: &str = "gait/best_trajectory.csv";
/// `gait/best_field.csv` (relative to the run directory): the field the best design walked in,
/// written only when the run searches scenario keys (which may change the field).
pub const BEST_FIELD_FILE: &str = "gait/best_field.csv";
/// `best-low.toml`: in a multi-fidelity run, the best design at the search's (low) fidelity;
/// `best.toml` is then the best design confirmed at the high fidelity.
pub const BEST_LOW_FILE: &str = "best-low.toml";
/// `gait/best_low_trajectory.csv` (relative to the run directory): the gait of `best-low.toml`.
pub const BEST_LOW_GAIT_FILE: &str = "gait/best_low_trajectory.csv";
/// `gait/human_trajectory.csv` (relative to the run directory)
pub const HUMAN_GAIT_FILE: &str = "gait/human_trajectory.csv";
/// `trajectory.csv` (written by `magevo simulate`)
pub const TRAJECTORY_FILE: &str = "trajectory.csv";
/// `verify/verify.json` (written by `magevo verify`, relative to the run directory)
pub const VERIFY_FILE: &str = "verify/verify.json";
/// `config.resolved.toml` (the resolved experiment of an `optimize` run)
pub const RESOLVED_CONFIG_FILE: &str = "config.resolved.toml";
/// The scenario a `simulate` ran, complete (`magevo simulate` of it runs the same scenario).
pub const SCENARIO_RESOLVED_FILE: &str = "scenario.resolved.toml";

/// Height (mm) of the floor a particle actually meets. The floor is not a surface but the lowest
/// `low_layers` grid-node layers, where the wall rule is applied; a particle feels it once its
/// quadratic B-spline stencil (the three nodes from `floor(z/dx - 0.5)`) reaches one of them, which
/// is below `z = (low_layers + 0.5) dx`. Figures draw the floor there, not at `z = 0`, so that a
/// robot standing on it is drawn standing on it.
pub fn floor_contact_mm(dx_mm: f64, low_layers: usize) -> f64 {
    (low_layers as f64 + 0.5) * dx_mm
}

/// Errors from reading or writing magevo's files. Every variant names the file; parse errors name the
/// line (1-based) and/or the key or column.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("{}:{line}: {message}", path.display())]
    Line {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{}: {message}", path.display())]
    Format { path: PathBuf, message: String },
    #[error("{} is not a run directory: missing {missing}", dir.display())]
    NotRunDir { dir: PathBuf, missing: String },
}

impl FileError {
    /// The file (or directory) the error is about.
    pub fn path(&self) -> &Path {
        match self {
            FileError::Io { path, .. }
            | FileError::Line { path, .. }
            | FileError::Format { path, .. } => path,
            FileError::NotRunDir { dir, .. } => dir,
        }
    }
}

fn io_err(path: &Path) -> impl FnOnce(io::Error) -> FileError + '_ {
    move |source| FileError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn line_err(path: &Path, line: usize, message: impl Into<String>) -> FileError {
    FileError::Line {
        path: path.to_path_buf(),
        line,
        message: message.into(),
    }
}

fn format_err(path: &Path, message: impl Into<String>) -> FileError {
    FileError::Format {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

// ---------------------------------------------------------------------------------------------
// Low-level writing
// ---------------------------------------------------------------------------------------------

/// Writes `bytes` to `path` atomically: a temporary file in the same directory is written, fsynced
/// and renamed over `path`. Readers see either the old or the new content, never a half-written file;
/// on error the temporary file is removed. The parent directory must exist.
pub fn atomic_write(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "path has no file name"))?;
    let mut prefix = std::ffi::OsString::from(".");
    prefix.push(name);
    prefix.push(".");
    let mut tmp = tempfile::Builder::new()
        .prefix(&prefix)
        .suffix(".tmp")
        .tempfile_in(&dir)?;
    tmp.write_all(bytes)?;
    set_default_permissions(path, tmp.as_file());
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    // Make the rename durable too (best effort: not every platform can open directories).
    if let Ok(d) = fs::File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// Temp files are created 0600; give the result the permissions of the file it replaces, or 0644.
fn set_default_permissions(target: &Path, file: &fs::File) {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = fs::metadata(target)
            .map(|m| m.permissions().mode() & 0o7777)
            .unwrap_or(0o644);
        let _ = file.set_permissions(fs::Permissions::from_mode(mode));
    }
    #[cfg(not(unix))]
    {
        let _ = (target, file);
    }
}

/// Appends `line` to `path` (created if missing) and flushes. A trailing `'\n'` is added unless
/// `line` already ends with one. One `write` call per line, so a crash leaves at most one truncated
/// final line, which the readers tolerate.
pub fn append_line(path: &Path, line: &str) -> io::Result<()> {
    let mut f = fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)?;
    let mut buf = String::with_capacity(line.len() + 1);
    buf.push_str(line);
    if !buf.ends_with('\n') {
        buf.push('\n');
    }
    f.write_all(buf.as_bytes())?;
    f.flush()
}

fn read_text(path: &Path) -> Result<String, FileError> {
    fs::read_to_string(path).map_err(io_err(path))
}

/// Formats an f64 so that it parses back to the same value (`NaN`, `inf`, `-inf` included).
fn fmt_f64(x: f64) -> String {
    format!("{x}")
}

// ---------------------------------------------------------------------------------------------
// CSV helpers (numeric CSV with a header line; no quoting needed)
// ---------------------------------------------------------------------------------------------

struct Csv<'a> {
    path: &'a Path,
    columns: HashMap<String, usize>,
    /// (1-based line number, cells)
    rows: Vec<(usize, Vec<&'a str>)>,
}

impl<'a> Csv<'a> {
    /// Parses `text`. When `tolerate_truncated_tail` is set, a final line without a trailing newline
    /// whose cell count differs from the header's is dropped (a writer was killed mid-line).
    fn parse(
        path: &'a Path,
        text: &'a str,
        tolerate_truncated_tail: bool,
    ) -> Result<Self, FileError> {
        let mut lines = text.split('\n').enumerate().peekable();
        let header = loop {
            match lines.next() {
                None => return Err(format_err(path, "empty file: no header line")),
                Some((_, l)) if l.trim().is_empty() => continue,
                Some((_, l)) => break l.trim_end_matches('\r'),
            }
        };
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        let mut columns = HashMap::new();
        for (i, n) in names.iter().enumerate() {
            columns.insert(n.to_string(), i);
        }
        let ends_with_newline = text.ends_with('\n');
        let mut rows = Vec::new();
        while let Some((i, l)) = lines.next() {
            let is_last = lines.peek().is_none();
            let l = l.trim_end_matches('\r');
            if l.trim().is_empty() {
                continue;
            }
            let cells: Vec<&str> = l.split(',').map(str::trim).collect();
            if cells.len() != names.len() {
                if is_last && !ends_with_newline && tolerate_truncated_tail {
                    continue;
                }
                return Err(line_err(
                    path,
                    i + 1,
                    format!("{} cells, header has {}", cells.len(), names.len()),
                ));
            }
            rows.push((i + 1, cells));
        }
        Ok(Csv {
            path,
            columns,
            rows,
        })
    }

    fn col(&self, name: &str) -> Result<usize, FileError> {
        self.columns
            .get(name)
            .copied()
            .ok_or_else(|| format_err(self.path, format!("missing column `{name}`")))
    }

    fn opt_col(&self, name: &str) -> Option<usize> {
        self.columns.get(name).copied()
    }

    fn parse_cell<T: std::str::FromStr>(
        &self,
        line: usize,
        cells: &[&str],
        col: usize,
        name: &str,
    ) -> Result<T, FileError>
    where
        T::Err: std::fmt::Display,
    {
        let s = cells[col];
        s.parse::<T>().map_err(|e| {
            line_err(
                self.path,
                line,
                format!("column `{name}`: cannot parse {s:?}: {e}"),
            )
        })
    }

    fn f64_at(
        &self,
        line: usize,
        cells: &[&str],
        col: usize,
        name: &str,
    ) -> Result<f64, FileError> {
        let s = cells[col];
        if s.is_empty() {
            return Ok(f64::NAN);
        }
        self.parse_cell(line, cells, col, name)
    }
}

// ---------------------------------------------------------------------------------------------
// generations.csv
// ---------------------------------------------------------------------------------------------

/// One line of `generations.csv`. Fitness is the distance walked (higher is better).
///
/// `evaluations`, `failures` and `wall_s` are cumulative: totals since the start of the run up to and
/// including this generation (a resumed run continues the counts).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct GenerationRow {
    pub generation: u64,
    /// Evaluations so far (cumulative).
    pub evaluations: u64,
    /// Best fitness of this generation (mm).
    pub best_mm: f64,
    /// Best fitness seen so far in the run (mm).
    pub best_so_far_mm: f64,
    /// Mean fitness of this generation (mm).
    pub mean_mm: f64,
    /// Step size (CMA-ES); `None` (an empty cell) for algorithms without one.
    pub sigma: Option<f64>,
    /// Restart counter (0 for the first run of CMA-ES, always 0 for GA).
    pub restart: u32,
    /// Failed evaluations so far (cumulative).
    pub failures: u64,
    /// Wall-clock seconds since the run started (cumulative).
    pub wall_s: f64,
}

const GENERATION_COLUMNS: [&str; 9] = [
    "generation",
    "evaluations",
    "best_mm",
    "best_so_far_mm",
    "mean_mm",
    "sigma",
    "restart",
    "failures",
    "wall_s",
];

impl GenerationRow {
    /// `generation,evaluations,best_mm,best_so_far_mm,mean_mm,sigma,restart,failures,wall_s`
    /// (no trailing newline).
    pub fn csv_header() -> String {
        GENERATION_COLUMNS.join(",")
    }

    /// The row as one CSV line (no trailing newline), columns in [`GenerationRow::csv_header`] order.
    pub fn to_csv_line(&self) -> String {
        format!(
            "{},{},{},{},{},{},{},{},{}",
            self.generation,
            self.evaluations,
            fmt_f64(self.best_mm),
            fmt_f64(self.best_so_far_mm),
            fmt_f64(self.mean_mm),
            self.sigma.map(fmt_f64).unwrap_or_default(),
            self.restart,
            self.failures,
            fmt_f64(self.wall_s),
        )
    }
}

/// The columns a multi-fidelity run adds to `generations.csv`, after [`GenerationRow`]'s: the
/// high-fidelity evaluations applied so far (cumulative) and the best fitness confirmed at the
/// high fidelity so far (an empty cell while none is). Single-fidelity runs have neither.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HighFidelityCells {
    /// High-fidelity evaluations applied so far (cumulative).
    pub high_evaluations: u64,
    /// The best fitness confirmed at the high fidelity so far (mm).
    pub high_best_so_far_mm: Option<f64>,
}

const HIGH_FIDELITY_COLUMNS: [&str; 2] = ["high_evaluations", "high_best_so_far_mm"];

impl HighFidelityCells {
    /// The header of a multi-fidelity run's `generations.csv` (no trailing newline).
    pub fn csv_header() -> String {
        format!(
            "{},{}",
            GenerationRow::csv_header(),
            HIGH_FIDELITY_COLUMNS.join(",")
        )
    }

    /// `row`'s line with these cells appended (no trailing newline).
    pub fn csv_line(&self, row: &GenerationRow) -> String {
        format!(
            "{},{},{}",
            row.to_csv_line(),
            self.high_evaluations,
            self.high_best_so_far_mm.map(fmt_f64).unwrap_or_default()
        )
    }
}

/// The high-fidelity columns of a `generations.csv`, one per row, or None when the file has none
/// (a single-fidelity run). A truncated final line is skipped, as [`read_generations`] does.
pub fn read_high_fidelity_columns(
    path: &Path,
) -> Result<Option<Vec<HighFidelityCells>>, FileError> {
    let text = read_text(path)?;
    let csv = Csv::parse(path, &text, true)?;
    let (Some(c_n), Some(c_best)) = (
        csv.opt_col(HIGH_FIDELITY_COLUMNS[0]),
        csv.opt_col(HIGH_FIDELITY_COLUMNS[1]),
    ) else {
        return Ok(None);
    };
    let mut out = Vec::with_capacity(csv.rows.len());
    for (line, cells) in &csv.rows {
        let (line, cells) = (*line, cells.as_slice());
        let best = csv.f64_at(line, cells, c_best, HIGH_FIDELITY_COLUMNS[1])?;
        out.push(HighFidelityCells {
            high_evaluations: csv.parse_cell(line, cells, c_n, HIGH_FIDELITY_COLUMNS[0])?,
            high_best_so_far_mm: Some(best).filter(|b| !b.is_nan()),
        });
    }
    Ok(Some(out))
}

/// Writes a whole `generations.csv` (header + rows) atomically.
/// The lines of a run log (generations.csv, evaluations.jsonl, a front's or a study's CSV) with
/// their wall times left out: a JSON line loses its `wall_s` key, a CSV line the column its header
/// names `wall_s`. Two runs that are equal but for timing give equal lines, which is how a resumed
/// run is compared with one never stopped.
pub fn without_wall_times(text: &str) -> Vec<String> {
    let wall_column = text
        .lines()
        .next()
        .and_then(|h| h.split(',').position(|c| c == "wall_s"));
    text.lines()
        .map(|l| match serde_json::from_str::<serde_json::Value>(l) {
            Ok(serde_json::Value::Object(mut o)) => {
                o.remove("wall_s");
                serde_json::Value::Object(o).to_string()
            }
            _ => match wall_column {
                Some(i) => {
                    let mut cols: Vec<&str> = l.split(',').collect();
                    if i < cols.len() {
                        cols.remove(i);
                    }
                    cols.join(",")
                }
                None => l.to_string(),
            },
        })
        .collect()
}

pub fn write_generations(path: &Path, rows: &[GenerationRow]) -> io::Result<()> {
    let mut s = GenerationRow::csv_header();
    s.push('\n');
    for r in rows {
        s.push_str(&r.to_csv_line());
        s.push('\n');
    }
    atomic_write(path, s.as_bytes())
}

/// Reads `generations.csv`, by column name (extra columns are ignored; column order is free).
/// `generation`, `evaluations`, `best_mm`, `best_so_far_mm` and `mean_mm` are required; missing
/// `sigma` reads as `None`, missing `restart`/`failures` as 0, missing `wall_s` as NaN. An empty cell
/// reads as NaN (`None` for sigma). A truncated final line (no newline, wrong cell count) is skipped.
pub fn read_generations(path: &Path) -> Result<Vec<GenerationRow>, FileError> {
    let text = read_text(path)?;
    parse_generations(path, &text)
}

fn parse_generations(path: &Path, text: &str) -> Result<Vec<GenerationRow>, FileError> {
    let csv = Csv::parse(path, text, true)?;
    let c_gen = csv.col("generation")?;
    let c_eval = csv.col("evaluations")?;
    let c_best = csv.col("best_mm")?;
    let c_bsf = csv.col("best_so_far_mm")?;
    let c_mean = csv.col("mean_mm")?;
    let c_sigma = csv.opt_col("sigma");
    let c_restart = csv.opt_col("restart");
    let c_fail = csv.opt_col("failures");
    let c_wall = csv.opt_col("wall_s");
    let mut out = Vec::with_capacity(csv.rows.len());
    for (line, cells) in &csv.rows {
        let (line, cells) = (*line, cells.as_slice());
        let sigma = match c_sigma {
            Some(c) if !cells[c].is_empty() => {
                Some(csv.parse_cell::<f64>(line, cells, c, "sigma")?)
            }
            _ => None,
        };
        out.push(GenerationRow {
            generation: csv.parse_cell(line, cells, c_gen, "generation")?,
            evaluations: csv.parse_cell(line, cells, c_eval, "evaluations")?,
            best_mm: csv.f64_at(line, cells, c_best, "best_mm")?,
            best_so_far_mm: csv.f64_at(line, cells, c_bsf, "best_so_far_mm")?,
            mean_mm: csv.f64_at(line, cells, c_mean, "mean_mm")?,
            sigma,
            restart: match c_restart {
                Some(c) if !cells[c].is_empty() => csv.parse_cell(line, cells, c, "restart")?,
                _ => 0,
            },
            failures: match c_fail {
                Some(c) if !cells[c].is_empty() => csv.parse_cell(line, cells, c, "failures")?,
                _ => 0,
            },
            wall_s: match c_wall {
                Some(c) => csv.f64_at(line, cells, c, "wall_s")?,
                None => f64::NAN,
            },
        });
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// evaluations.jsonl
// ---------------------------------------------------------------------------------------------

/// Reads a number that may have been written as `null` (serde_json writes NaN/inf as `null`).
fn f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// One line of `evaluations.jsonl`: one evaluated design. Non-finite numbers are written as `null`
/// and read back as NaN.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct EvaluationRecord {
    pub generation: u64,
    /// Index within the generation's population.
    pub index: usize,
    pub restart: u32,
    /// The design vector in the run's encoding.
    pub design: Vec<f64>,
    /// Fitness after penalties (mm).
    #[serde(deserialize_with = "f64_or_nan")]
    pub fitness_mm: f64,
    /// Raw distance walked (mm).
    #[serde(deserialize_with = "f64_or_nan")]
    pub distance_mm: f64,
    pub termination_reason: String,
    pub terminated_early: bool,
    /// Wall-clock seconds of this evaluation.
    #[serde(deserialize_with = "f64_or_nan")]
    pub wall_s: f64,
    /// Set when the evaluation failed (the fitness is then the failure value).
    #[serde(default)]
    pub error: Option<String>,
    /// Each particle sampling's fitness (mm) when the scenario scores a design over several
    /// (`fitness.samplings` > 1), sampling 0 first; absent otherwise.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sampling_fitness_mm: Vec<f64>,
    /// Each perturbation's fitness (mm) when the scenario scores a design robustly
    /// (`fitness.robust.perturbations` > 0), in the order drawn; `fitness_mm` is then their
    /// aggregate. Absent otherwise.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub perturbation_fitness_mm: Vec<f64>,
    /// In a multi-fidelity run, `"low"` (the search's evaluation) or `"high"` (a confirmation of
    /// the design of the low record with the same `generation` and `index`); absent in a
    /// single-fidelity run, and read as low.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fidelity: Option<String>,
    /// In a multi-fidelity run, what was taken off this low-fidelity fitness before the optimizer
    /// was told it (the correction near designs that fell short at the high fidelity); absent
    /// when nothing was.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub correction_mm: Option<f64>,
}

/// The value of [`EvaluationRecord::fidelity`] for a high-fidelity confirmation.
pub const FIDELITY_HIGH: &str = "high";
/// The value of [`EvaluationRecord::fidelity`] for a search evaluation of a multi-fidelity run.
pub const FIDELITY_LOW: &str = "low";

impl EvaluationRecord {
    /// One JSON object, no trailing newline (append it with [`append_line`]).
    pub fn to_json_line(&self) -> String {
        serde_json::to_string(self).expect("EvaluationRecord serializes")
    }

    /// True for a high-fidelity confirmation (a record without `fidelity` is a search evaluation).
    pub fn is_high_fidelity(&self) -> bool {
        self.fidelity.as_deref() == Some(FIDELITY_HIGH)
    }
}

/// The content of `evaluations.jsonl`.
#[derive(Clone, Debug, PartialEq)]
pub struct EvaluationLog {
    pub records: Vec<EvaluationRecord>,
    /// Number of skipped lines: 1 when the final line was truncated (a writer killed mid-line), else 0.
    pub truncated_lines: usize,
}

/// Reads `evaluations.jsonl`. Blank lines are ignored. A final line that does not parse is skipped
/// and counted in [`EvaluationLog::truncated_lines`]; a bad line anywhere else is an error naming
/// the line.
pub fn read_evaluations(path: &Path) -> Result<EvaluationLog, FileError> {
    let text = read_text(path)?;
    let lines: Vec<(usize, &str)> = text
        .split('\n')
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .collect();
    let mut records = Vec::with_capacity(lines.len());
    let mut truncated_lines = 0;
    for (k, (i, l)) in lines.iter().enumerate() {
        match serde_json::from_str::<EvaluationRecord>(l) {
            Ok(r) => records.push(r),
            Err(_) if k + 1 == lines.len() => truncated_lines += 1,
            Err(e) => return Err(line_err(path, i + 1, e.to_string())),
        }
    }
    Ok(EvaluationLog {
        records,
        truncated_lines,
    })
}

/// Writes a whole `evaluations.jsonl` atomically (one object per line).
pub fn write_evaluations(path: &Path, records: &[EvaluationRecord]) -> io::Result<()> {
    let mut s = String::new();
    for r in records {
        s.push_str(&r.to_json_line());
        s.push('\n');
    }
    atomic_write(path, s.as_bytes())
}

// ---------------------------------------------------------------------------------------------
// trajectory.csv
// ---------------------------------------------------------------------------------------------

/// Segment centre positions over time.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Trajectory {
    /// 2 or 3. In 2D `x` is 0 and not written.
    pub dim: usize,
    pub segments: usize,
    pub t_s: Vec<f64>,
    /// `[time][segment] = (x, y, z)` in mm; x = 0 in 2D.
    pub pos_mm: Vec<Vec<[f64; 3]>>,
}

impl Trajectory {
    /// `t_s`, then for each segment i: `seg{i}_x_mm` (3D only), `seg{i}_y_mm`, `seg{i}_z_mm`
    /// (no trailing newline).
    pub fn csv_header(dim: usize, segments: usize) -> String {
        let mut s = String::from("t_s");
        for i in 0..segments {
            if dim == 3 {
                let _ = write!(s, ",seg{i}_x_mm");
            }
            let _ = write!(s, ",seg{i}_y_mm,seg{i}_z_mm");
        }
        s
    }

    /// One CSV line for time `t_s` (no trailing newline); `pos_mm` has one entry per segment.
    pub fn csv_line(dim: usize, t_s: f64, pos_mm: &[[f64; 3]]) -> String {
        let mut s = fmt_f64(t_s);
        for p in pos_mm {
            if dim == 3 {
                let _ = write!(s, ",{}", p[0]);
            }
            let _ = write!(s, ",{},{}", p[1], p[2]);
        }
        s
    }

    /// The whole file's text.
    pub fn to_csv(&self) -> String {
        let mut s = Self::csv_header(self.dim, self.segments);
        s.push('\n');
        for (t, p) in self.t_s.iter().zip(&self.pos_mm) {
            s.push_str(&Self::csv_line(self.dim, *t, p));
            s.push('\n');
        }
        s
    }
}

/// Writes `trajectory.csv` atomically.
pub fn write_trajectory(path: &Path, traj: &Trajectory) -> Result<(), FileError> {
    if traj.dim != 2 && traj.dim != 3 {
        return Err(format_err(
            path,
            format!("dim must be 2 or 3, not {}", traj.dim),
        ));
    }
    if traj.t_s.len() != traj.pos_mm.len() {
        return Err(format_err(
            path,
            format!(
                "{} times but {} position rows",
                traj.t_s.len(),
                traj.pos_mm.len()
            ),
        ));
    }
    if let Some((k, _)) = traj
        .pos_mm
        .iter()
        .enumerate()
        .find(|(_, p)| p.len() != traj.segments)
    {
        return Err(format_err(
            path,
            format!(
                "row {k} has {} segments, expected {}",
                traj.pos_mm[k].len(),
                traj.segments
            ),
        ));
    }
    atomic_write(path, traj.to_csv().as_bytes()).map_err(io_err(path))
}

/// Reads a trajectory CSV by column name. The segment count is the number of consecutive
/// `seg{i}_y_mm` columns from i = 0; the file is 3D when `seg0_x_mm` is present.
pub fn read_trajectory(path: &Path) -> Result<Trajectory, FileError> {
    let text = read_text(path)?;
    let csv = Csv::parse(path, &text, true)?;
    let c_t = csv.col("t_s")?;
    let mut segments = 0;
    while csv.opt_col(&format!("seg{segments}_y_mm")).is_some() {
        segments += 1;
    }
    if segments == 0 {
        return Err(format_err(path, "missing column `seg0_y_mm`"));
    }
    let dim = if csv.opt_col("seg0_x_mm").is_some() {
        3
    } else {
        2
    };
    let mut cols = Vec::with_capacity(segments);
    for i in 0..segments {
        let x = if dim == 3 {
            Some(csv.col(&format!("seg{i}_x_mm"))?)
        } else {
            None
        };
        cols.push((
            x,
            csv.col(&format!("seg{i}_y_mm"))?,
            csv.col(&format!("seg{i}_z_mm"))?,
        ));
    }
    let mut t_s = Vec::with_capacity(csv.rows.len());
    let mut pos_mm = Vec::with_capacity(csv.rows.len());
    for (line, cells) in &csv.rows {
        let (line, cells) = (*line, cells.as_slice());
        t_s.push(csv.f64_at(line, cells, c_t, "t_s")?);
        let mut row = Vec::with_capacity(segments);
        for (i, (cx, cy, cz)) in cols.iter().enumerate() {
            let x = match cx {
                Some(c) => csv.f64_at(line, cells, *c, &format!("seg{i}_x_mm"))?,
                None => 0.0,
            };
            row.push([
                x,
                csv.f64_at(line, cells, *cy, &format!("seg{i}_y_mm"))?,
                csv.f64_at(line, cells, *cz, &format!("seg{i}_z_mm"))?,
            ]);
        }
        pos_mm.push(row);
    }
    Ok(Trajectory {
        dim,
        segments,
        t_s,
        pos_mm,
    })
}

// ---------------------------------------------------------------------------------------------
// field.csv
// ---------------------------------------------------------------------------------------------

/// The applied field over time.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct FieldSeries {
    pub t_s: Vec<f64>,
    /// (Bx, By, Bz) in mT.
    pub b_mt: Vec<[f64; 3]>,
}

/// Writes `field.csv` (`t_s,bx_mT,by_mT,bz_mT`) atomically.
pub fn write_field(path: &Path, series: &FieldSeries) -> Result<(), FileError> {
    if series.t_s.len() != series.b_mt.len() {
        return Err(format_err(
            path,
            format!(
                "{} times but {} field values",
                series.t_s.len(),
                series.b_mt.len()
            ),
        ));
    }
    let mut s = String::from("t_s,bx_mT,by_mT,bz_mT\n");
    for (t, b) in series.t_s.iter().zip(&series.b_mt) {
        let _ = writeln!(s, "{},{},{},{}", t, b[0], b[1], b[2]);
    }
    atomic_write(path, s.as_bytes()).map_err(io_err(path))
}

/// Reads `field.csv` by column name (`bx_mT` may be absent: 0).
pub fn read_field(path: &Path) -> Result<FieldSeries, FileError> {
    let text = read_text(path)?;
    let csv = Csv::parse(path, &text, true)?;
    let c_t = csv.col("t_s")?;
    let c_bx = csv.opt_col("bx_mT");
    let c_by = csv.col("by_mT")?;
    let c_bz = csv.col("bz_mT")?;
    let mut out = FieldSeries::default();
    for (line, cells) in &csv.rows {
        let (line, cells) = (*line, cells.as_slice());
        out.t_s.push(csv.f64_at(line, cells, c_t, "t_s")?);
        let bx = match c_bx {
            Some(c) => csv.f64_at(line, cells, c, "bx_mT")?,
            None => 0.0,
        };
        out.b_mt.push([
            bx,
            csv.f64_at(line, cells, c_by, "by_mT")?,
            csv.f64_at(line, cells, c_bz, "bz_mT")?,
        ]);
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// run.json
// ---------------------------------------------------------------------------------------------

/// `run.json`: what the run is. Unknown keys are kept in `extra` (and written back).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct RunInfo {
    /// Groups seeds in the report, e.g. "CMA-ES (thesis)".
    pub label: String,
    /// e.g. "cmaes", "ga".
    pub algorithm: String,
    pub preset: String,
    pub seed: u64,
    pub encoding: String,
    pub dim: usize,
    pub segments: usize,
    pub popsize: usize,
    /// Generations requested.
    pub generations: u64,
    /// Fitness of the human design (mm), when measured.
    pub human_mm: Option<f64>,
    /// The human design, per segment (y, z) in units of |B_r|.
    pub human_magnetization: Vec<[f64; 2]>,
    /// e.g. "running", "finished", "interrupted".
    pub status: String,
    #[serde(flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

impl RunInfo {
    /// A multi-fidelity run's high-fidelity dimension (`high_fidelity_dim`); None for any other run.
    pub fn high_fidelity_dim(&self) -> Option<u64> {
        self.extra.get("high_fidelity_dim").and_then(|v| v.as_u64())
    }

    /// True for a multi-fidelity run (it records `high_fidelity_dim`).
    pub fn is_multi_fidelity(&self) -> bool {
        self.high_fidelity_dim().is_some()
    }

    /// True for a multi-objective run (`"multi_objective": true`).
    pub fn is_multi_objective(&self) -> bool {
        self.extra
            .get("multi_objective")
            .and_then(|v| v.as_bool())
            .unwrap_or(false)
    }
}

/// Writes `run.json` atomically (pretty-printed).
pub fn write_run_info(path: &Path, info: &RunInfo) -> Result<(), FileError> {
    let mut s = serde_json::to_string_pretty(info).map_err(|e| format_err(path, e.to_string()))?;
    s.push('\n');
    atomic_write(path, s.as_bytes()).map_err(io_err(path))
}

/// Reads `run.json`; errors name the line and the key.
pub fn read_run_info(path: &Path) -> Result<RunInfo, FileError> {
    let text = read_text(path)?;
    serde_json::from_str(&text).map_err(|e| {
        if e.line() > 0 {
            line_err(path, e.line(), e.to_string())
        } else {
            format_err(path, e.to_string())
        }
    })
}

// ---------------------------------------------------------------------------------------------
// best.toml (design files)
// ---------------------------------------------------------------------------------------------

/// A design file (`best.toml`, and what `simulate --design FILE` accepts).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct DesignFile {
    /// The design's fitness (mm) when known.
    #[serde(default)]
    pub fitness_mm: Option<f64>,
    /// The encoding `vector` is in, e.g. "direct".
    pub encoding: String,
    /// The design vector in that encoding.
    pub vector: Vec<f64>,
    /// Decoded: per segment (y, z) in units of |B_r|.
    pub magnetization: Vec<[f64; 2]>,
    /// Where it came from (run dir, generation, ...).
    #[serde(default)]
    pub source: Option<String>,
    /// The values of the scenario keys searched with the magnetization (`[settings]`, e.g.
    /// `"field.frequency_hz" = 19.2`); `simulate --design` applies them. Empty for most designs.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub settings: BTreeMap<String, f64>,
}

/// Writes a design file (TOML) atomically.
pub fn write_design(path: &Path, design: &DesignFile) -> Result<(), FileError> {
    let s = toml::to_string(design).map_err(|e| format_err(path, e.to_string()))?;
    atomic_write(path, s.as_bytes()).map_err(io_err(path))
}

/// Reads a design file (TOML). Errors name the file, the line and the key.
pub fn read_design(path: &Path) -> Result<DesignFile, FileError> {
    let text = read_text(path)?;
    parse_design(path, &text)
}

/// Parses the text of a design file; `path` is only used in errors.
pub fn parse_design(path: &Path, text: &str) -> Result<DesignFile, FileError> {
    let d: DesignFile = toml::from_str(text).map_err(|e| {
        let msg = e.message().trim().to_string();
        match e.span() {
            Some(span) => {
                let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
                line_err(path, line, msg)
            }
            None => format_err(path, msg),
        }
    })?;
    if let Some((i, m)) = d
        .magnetization
        .iter()
        .enumerate()
        .find(|(_, m)| !m.iter().all(|x| x.is_finite()))
    {
        return Err(format_err(
            path,
            format!("key `magnetization`: segment {i} is not finite: {m:?}"),
        ));
    }
    Ok(d)
}

// ---------------------------------------------------------------------------------------------
// Run directory
// ---------------------------------------------------------------------------------------------

/// Everything in a run directory that the report needs.
#[derive(Clone, Debug)]
pub struct RunDir {
    pub path: PathBuf,
    pub info: RunInfo,
    pub generations: Vec<GenerationRow>,
    pub best: Option<DesignFile>,
    /// `evaluations.jsonl` (may not exist; read it with [`read_evaluations`]).
    pub evaluations_path: PathBuf,
    pub field: Option<FieldSeries>,
    /// `gait/best_field.csv`: the best design's own field, when the run searches scenario keys.
    pub best_field: Option<FieldSeries>,
    /// `gait/best_trajectory.csv`
    pub best_gait: Option<Trajectory>,
    /// `gait/human_trajectory.csv`
    pub human_gait: Option<Trajectory>,
    /// `verify/verify.json`, when the run was verified.
    pub verification: Option<Verification>,
    /// The run's `long-*/` folders ([`LongSimulation`]), by name.
    pub long: Vec<LongSimulation>,
    /// Where the robot meets the floor: the plane of a floor on the particles, or
    /// [`floor_contact_mm`] from the grid spacing and the floor layers in `config.resolved.toml`;
    /// 0 when that file is absent.
    pub floor_mm: f64,
}

/// Designs of a run simulated again for longer than its fitness window, kept in the run directory
/// as `long-<name>/<design>/trajectory.csv` (each `<design>` folder is a `magevo simulate --out`;
/// the study's no-height seed has `long-0.6s/best` and `long-0.6s/human`): whether a design walks
/// on or stops once the window ends (thesis Fig. 3.3).
#[derive(Clone, Debug, PartialEq)]
pub struct LongSimulation {
    /// The folder's name after `long-` (`0.6s`).
    pub name: String,
    /// The designs, by folder name, `human` last.
    pub designs: Vec<LongDesign>,
}

/// One design folder of a [`LongSimulation`].
#[derive(Clone, Debug, PartialEq)]
pub struct LongDesign {
    /// The folder's name (`best`, `human`).
    pub name: String,
    /// Its `trajectory.csv`.
    pub trajectory: Trajectory,
    /// The period of the field it was simulated under, s, from the folder's
    /// `scenario.resolved.toml` ([`read_field_period`]); None without one.
    pub field_period_s: Option<f64>,
}

/// The `long-*/` folders of a run directory; a design folder without `trajectory.csv` is left out
/// (a simulation still running, or one that failed to start), a trajectory that does not parse is
/// an error naming it.
fn read_long_simulations(run: &Path) -> Result<Vec<LongSimulation>, FileError> {
    let sorted_dirs = |dir: &Path| -> Result<Vec<(String, PathBuf)>, FileError> {
        let mut v = Vec::new();
        for entry in fs::read_dir(dir).map_err(io_err(dir))? {
            let entry = entry.map_err(io_err(dir))?;
            if entry.path().is_dir() {
                v.push((
                    entry.file_name().to_string_lossy().into_owned(),
                    entry.path(),
                ));
            }
        }
        v.sort();
        Ok(v)
    };
    let mut out = Vec::new();
    for (folder, path) in sorted_dirs(run)? {
        let Some(name) = folder.strip_prefix("long-") else {
            continue;
        };
        let mut designs = Vec::new();
        for (design, dir) in sorted_dirs(&path)? {
            let file = dir.join(TRAJECTORY_FILE);
            if file.is_file() {
                designs.push(LongDesign {
                    name: design,
                    trajectory: read_trajectory(&file)?,
                    field_period_s: optional(&dir.join(SCENARIO_RESOLVED_FILE), read_field_period)?
                        .flatten(),
                });
            }
        }
        designs.sort_by_key(|d| d.name == "human");
        if !designs.is_empty() {
            out.push(LongSimulation {
                name: name.to_string(),
                designs,
            });
        }
    }
    Ok(out)
}

fn optional<T>(
    path: &Path,
    read: impl FnOnce(&Path) -> Result<T, FileError>,
) -> Result<Option<T>, FileError> {
    if path.is_file() {
        read(path).map(Some)
    } else {
        Ok(None)
    }
}

/// One design of a `verify/verify.json`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct VerifiedRow {
    /// 1 for the run's best design, 2 for the next, ...; 0 for the human design.
    pub rank: usize,
    /// Fitness in the run's own fidelity, mm.
    #[serde(deserialize_with = "f64_or_nan")]
    pub search_fitness_mm: f64,
    /// Fitness at the verification fidelity, mm.
    #[serde(deserialize_with = "f64_or_nan")]
    pub verify_fitness_mm: f64,
    /// Displacement at the verification fidelity when its run ended, mm (NaN in files that lack
    /// it).
    #[serde(default = "nan", deserialize_with = "f64_or_nan")]
    pub verify_distance_mm: f64,
    /// How the verification run ended ("completed", "height", ...).
    pub verify_reason: String,
    /// Each perturbation's fitness when the check scored robustly
    /// (`fitness.robust.perturbations` > 0); `verify_fitness_mm` is then their aggregate.
    #[serde(default)]
    pub verify_perturbation_fitness_mm: Vec<f64>,
}

fn nan() -> f64 {
    f64::NAN
}

/// A run's `verify/verify.json`: its best designs re-simulated at another fidelity.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Verification {
    /// Dimension of the check.
    pub dim: usize,
    /// The scenario overrides of the check (e.g. `dim=3`).
    #[serde(default)]
    pub overrides: Vec<String>,
    pub designs: Vec<VerifiedRow>,
}

impl Verification {
    /// The row of the given rank (1 = the run's best, 0 = the human design).
    pub fn rank(&self, rank: usize) -> Option<&VerifiedRow> {
        self.designs.iter().find(|d| d.rank == rank)
    }
}

/// Reads a `verify/verify.json`; errors name the file and the line.
pub fn read_verification(path: &Path) -> Result<Verification, FileError> {
    let text = read_text(path)?;
    serde_json::from_str(&text).map_err(|e| line_err(path, e.line(), e.to_string()))
}

/// Reads a run directory. `run.json` and `generations.csv` are required (their absence is a
/// [`FileError::NotRunDir`] naming the directory and the file); the other files are optional, but a
/// present file that does not parse is an error naming it.
pub fn read_run_dir(path: &Path) -> Result<RunDir, FileError> {
    if !path.is_dir() {
        return Err(FileError::NotRunDir {
            dir: path.to_path_buf(),
            missing: "the directory itself".into(),
        });
    }
    for required in [RUN_INFO_FILE, GENERATIONS_FILE] {
        if !path.join(required).is_file() {
            return Err(FileError::NotRunDir {
                dir: path.to_path_buf(),
                missing: required.into(),
            });
        }
    }
    let info = read_run_info(&path.join(RUN_INFO_FILE))?;
    let generations = read_generations(&path.join(GENERATIONS_FILE))?;
    Ok(RunDir {
        path: path.to_path_buf(),
        info,
        generations,
        best: optional(&path.join(BEST_FILE), read_design)?,
        evaluations_path: path.join(EVALUATIONS_FILE),
        field: optional(&path.join(FIELD_FILE), read_field)?,
        best_field: optional(&path.join(BEST_FIELD_FILE), read_field)?,
        best_gait: optional(&path.join(BEST_GAIT_FILE), read_trajectory)?,
        human_gait: optional(&path.join(HUMAN_GAIT_FILE), read_trajectory)?,
        verification: optional(&path.join(VERIFY_FILE), read_verification)?,
        long: read_long_simulations(path)?,
        floor_mm: optional(&path.join(RESOLVED_CONFIG_FILE), read_floor)?.unwrap_or(0.0),
    })
}

/// A TOML file as a table; a parse error names the file.
fn read_toml_table(path: &Path) -> Result<toml::Table, FileError> {
    let text = read_text(path)?;
    text.parse().map_err(|e: toml::de::Error| {
        // The position and the reason, not the parser's quote of the line.
        let msg = e.message().lines().next().unwrap_or("").trim().to_string();
        match e.span() {
            Some(span) => {
                let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
                line_err(path, line, msg)
            }
            None => format_err(path, msg),
        }
    })
}

/// The period of the field program in a `scenario.resolved.toml`, s: 1 / |`field.frequency_hz`|
/// for the sawtooth and rotating programs, the last of `field.times_s` for a periodic table, None
/// for a table held after its end. The gait of a walker repeats with it.
pub fn read_field_period(path: &Path) -> Result<Option<f64>, FileError> {
    let table = read_toml_table(path)?;
    let field = table
        .get("field")
        .and_then(|f| f.as_table())
        .ok_or_else(|| format_err(path, "no [field] table"))?;
    let float = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
    let period = match field.get("program").and_then(|p| p.as_str()) {
        Some("table") => match field.get("periodic").and_then(|p| p.as_bool()) {
            Some(true) => field
                .get("times_s")
                .and_then(|t| t.as_array())
                .and_then(|t| t.last())
                .and_then(float),
            _ => None,
        },
        _ => field
            .get("frequency_hz")
            .and_then(float)
            .map(|f| 1.0 / f.abs()),
    };
    Ok(period.filter(|p| p.is_finite() && *p > 0.0))
}

/// The floor height of the scenario in a `config.resolved.toml`: `scenario.physics.particle_floor_mm`
/// where it is set, and otherwise from `scenario.domain.dx_mm` and `scenario.boundary.low_layers`,
/// both written by every resolved experiment.
fn read_floor(path: &Path) -> Result<f64, FileError> {
    let table = read_toml_table(path)?;
    // A test-function run has no robot and so no floor: its figures are plotted from 0.
    if table.get("objective").is_some_and(|o| o.is_str()) {
        return Ok(0.0);
    }
    let get = |section: &str, key: &str| {
        table
            .get("scenario")
            .and_then(|s| s.get(section))
            .and_then(|s| s.get(key))
            .cloned()
    };
    // A floor on the particles is a plane at that height (`scenario.physics.particle_floor_mm`).
    if let Some(h) = get("physics", "particle_floor_mm").and_then(|v| v.as_float()) {
        return Ok(h);
    }
    let dx = get("domain", "dx_mm").and_then(|v| v.as_float());
    let layers = get("boundary", "low_layers").and_then(|v| v.as_integer());
    match (dx, layers) {
        (Some(dx), Some(n)) if dx > 0.0 && n >= 0 => Ok(floor_contact_mm(dx, n as usize)),
        _ => Err(format_err(
            path,
            "needs scenario.domain.dx_mm (> 0) and scenario.boundary.low_layers (>= 0)",
        )),
    }
}

// ---------------------------------------------------------------------------------------------
// The study's state (`magevo study`)
// ---------------------------------------------------------------------------------------------

/// The study state file's name, beside the study file's run directories (`results/study-state.json`).
pub const STUDY_STATE_FILE: &str = "study-state.json";

/// The study state file's format version.
pub const STUDY_STATE_FORMAT: u32 = 1;

/// `study-state.json`: what `magevo study` records about its checks (the 3D verifications and
/// the long simulations that follow the runs), so that a later call knows what failed and how
/// long a check takes. The runs themselves are recorded only in their run directories.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct StudyState {
    /// [`STUDY_STATE_FORMAT`].
    pub format: u32,
    /// Each check's last outcome, by its name (`verify cmaes-thesis`, `long-0.6s cmaes-no-height`).
    pub checks: BTreeMap<String, CheckRecord>,
}

impl Default for StudyState {
    fn default() -> Self {
        Self {
            format: STUDY_STATE_FORMAT,
            checks: BTreeMap::new(),
        }
    }
}

/// One check of a study, as it last ended.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct CheckRecord {
    /// `verify` or `simulate`.
    pub kind: String,
    /// `done` or `failed`.
    pub status: String,
    /// Why it failed (empty when done).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub reason: String,
    /// Its wall time, s.
    pub wall_s: f64,
    /// The work it did in the unit its estimate scales with: for a verification, rounds of
    /// parallel simulations times their simulated seconds; for a long simulation, its simulated
    /// seconds. `wall_s / work` is the measured cost a later estimate uses.
    pub work: f64,
    /// When it ended, s since the Unix epoch.
    pub ended_unix_s: u64,
}

/// Reads a study state file; a missing file is an empty state. Errors name the file and the line.
pub fn read_study_state(path: &Path) -> Result<StudyState, FileError> {
    if !path.exists() {
        return Ok(StudyState::default());
    }
    let text = read_text(path)?;
    let state: StudyState =
        serde_json::from_str(&text).map_err(|e| line_err(path, e.line(), e.to_string()))?;
    if state.format != STUDY_STATE_FORMAT {
        return Err(format_err(
            path,
            format!(
                "key `format`: {} is not a study state format this magevo reads ({STUDY_STATE_FORMAT})",
                state.format
            ),
        ));
    }
    Ok(state)
}

/// Writes a study state file atomically (pretty-printed).
pub fn write_study_state(path: &Path, state: &StudyState) -> Result<(), FileError> {
    let mut s = serde_json::to_string_pretty(state).map_err(|e| format_err(path, e.to_string()))?;
    s.push('\n');
    atomic_write(path, s.as_bytes()).map_err(io_err(path))
}
