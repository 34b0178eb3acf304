//! The files of a multi-objective run directory: `front.csv` (the current front), its
//! `generations.csv` (front size and hypervolume per generation) and `front/NNN.toml` (one design
//! file per front member, robot runs only), and [`read_mo_run_dir`] for the report.

use super::{
    atomic_write, format_err, io_err, read_design, read_run_info, read_text, Csv, DesignFile,
    FileError, RunInfo, GENERATIONS_FILE, RUN_INFO_FILE,
};
use std::path::{Path, PathBuf};

/// `front.csv`
pub const FRONT_FILE: &str = "front.csv";
/// `front/`: one design file per front member (`000.toml`, `001.toml`, ... in front.csv order).
pub const FRONT_DIR: &str = "front";

/// Header of a multi-objective run's generations.csv.
pub const MO_GENERATIONS_HEADER: &str =
    "generation,evaluations,front_size,hypervolume,failures,wall_s";

/// `front.csv`: one row per non-dominated design, the objective columns then the genes
/// `x1..xn`. Objective values are in the objectives' own units and sense (a robot's distance in
/// mm, maximised); for the test problems `f1..fm`, minimised.
#[derive(Clone, Debug, PartialEq)]
pub struct Front {
    /// The objective columns, e.g. `["distance_mm", "directions"]` or `["f1", "f2"]`.
    pub objectives: Vec<String>,
    /// Number of genes.
    pub genes: usize,
    /// Per member: (objective values, genes).
    pub rows: Vec<(Vec<f64>, Vec<f64>)>,
}

impl Front {
    /// The whole file's text: the header, then one line per row (numbers as Rust prints them).
    pub fn to_csv(&self) -> String {
        let header: Vec<String> = self
            .objectives
            .iter()
            .cloned()
            .chain((1..=self.genes).map(|k| format!("x{k}")))
            .collect();
        let mut text = vec![header.join(",")];
        for (f, x) in &self.rows {
            let row: Vec<String> = f.iter().chain(x).map(|v| format!("{v}")).collect();
            text.push(row.join(","));
        }
        let mut out = text.join("\n");
        out.push('\n');
        out
    }
}

/// Writes `front.csv` atomically.
pub fn write_front(path: &Path, front: &Front) -> Result<(), FileError> {
    atomic_write(path, front.to_csv().as_bytes()).map_err(io_err(path))
}

/// Reads `front.csv`: the columns named `x<k>` are the genes (in order), the others objectives.
pub fn read_front(path: &Path) -> Result<Front, FileError> {
    let text = read_text(path)?;
    let csv = Csv::parse(path, &text, false)?;
    let mut columns: Vec<(&String, &usize)> = csv.columns.iter().collect();
    columns.sort_by_key(|(_, i)| **i);
    let is_gene = |n: &str| {
        n.strip_prefix('x')
            .is_some_and(|k| k.parse::<usize>().is_ok())
    };
    let objectives: Vec<(String, usize)> = columns
        .iter()
        .filter(|(n, _)| !is_gene(n))
        .map(|(n, i)| ((*n).clone(), **i))
        .collect();
    let genes = columns.len() - objectives.len();
    let gene_cols: Vec<usize> = (1..=genes)
        .map(|k| csv.col(&format!("x{k}")))
        .collect::<Result<_, _>>()?;
    let mut rows = Vec::with_capacity(csv.rows.len());
    for (line, cells) in &csv.rows {
        let f = objectives
            .iter()
            .map(|(n, c)| csv.parse_cell::<f64>(*line, cells, *c, n))
            .collect::<Result<Vec<f64>, _>>()?;
        let x = gene_cols
            .iter()
            .map(|c| csv.parse_cell::<f64>(*line, cells, *c, "x"))
            .collect::<Result<Vec<f64>, _>>()?;
        rows.push((f, x));
    }
    Ok(Front {
        objectives: objectives.into_iter().map(|(n, _)| n).collect(),
        genes,
        rows,
    })
}

/// One line of a multi-objective run's `generations.csv` (counts cumulative, as for the
/// single-objective runs).
#[derive(Clone, Debug, PartialEq)]
pub struct MoGenerationRow {
    pub generation: u64,
    pub evaluations: u64,
    /// Distinct designs in the current front.
    pub front_size: usize,
    /// Hypervolume of the current front at the run's reference point (None: no reference).
    pub hypervolume: Option<f64>,
    pub failures: u64,
    pub wall_s: f64,
}

impl MoGenerationRow {
    /// The row as one CSV line (no trailing newline), in [`MO_GENERATIONS_HEADER`] order.
    pub fn to_csv_line(&self) -> String {
        let hv = self
            .hypervolume
            .map_or_else(String::new, |h| format!("{h}"));
        format!(
            "{},{},{},{hv},{},{}",
            self.generation, self.evaluations, self.front_size, self.failures, self.wall_s
        )
    }
}

/// Reads a multi-objective `generations.csv`; a truncated final line is skipped.
pub fn read_mo_generations(path: &Path) -> Result<Vec<MoGenerationRow>, FileError> {
    let text = read_text(path)?;
    let csv = Csv::parse(path, &text, true)?;
    let c: Vec<usize> = MO_GENERATIONS_HEADER
        .split(',')
        .map(|n| csv.col(n))
        .collect::<Result<_, _>>()?;
    let mut out = Vec::with_capacity(csv.rows.len());
    for (line, cells) in &csv.rows {
        let line = *line;
        out.push(MoGenerationRow {
            generation: csv.parse_cell(line, cells, c[0], "generation")?,
            evaluations: csv.parse_cell(line, cells, c[1], "evaluations")?,
            front_size: csv.parse_cell(line, cells, c[2], "front_size")?,
            hypervolume: match cells[c[3]] {
                "" => None,
                _ => Some(csv.parse_cell(line, cells, c[3], "hypervolume")?),
            },
            failures: csv.parse_cell(line, cells, c[4], "failures")?,
            wall_s: csv.f64_at(line, cells, c[5], "wall_s")?,
        });
    }
    Ok(out)
}

/// The path of front member `k`'s design file in a run directory.
pub fn front_design_path(dir: &Path, k: usize) -> PathBuf {
    dir.join(FRONT_DIR).join(format!("{k:03}.toml"))
}

/// Everything in a multi-objective run directory that the report needs.
#[derive(Clone, Debug)]
pub struct MoRunDir {
    pub path: PathBuf,
    pub info: RunInfo,
    pub generations: Vec<MoGenerationRow>,
    pub front: Front,
    /// `front/NNN.toml`, in front.csv order (robot runs; empty for the test problems).
    pub designs: Vec<DesignFile>,
}

/// True when `run.json` in `dir` marks a multi-objective run (`"multi_objective": true`).
pub fn is_mo_run_dir(dir: &Path) -> bool {
    read_run_info(&dir.join(RUN_INFO_FILE)).is_ok_and(|i| i.is_multi_objective())
}

/// Reads a multi-objective run directory: run.json, generations.csv and front.csv are required,
/// `front/` is read when present.
pub fn read_mo_run_dir(path: &Path) -> Result<MoRunDir, FileError> {
    for required in [RUN_INFO_FILE, GENERATIONS_FILE, FRONT_FILE] {
        if !path.join(required).is_file() {
            return Err(FileError::NotRunDir {
                dir: path.to_path_buf(),
                missing: required.into(),
            });
        }
    }
    let front = read_front(&path.join(FRONT_FILE))?;
    let mut designs = Vec::new();
    if path.join(FRONT_DIR).is_dir() {
        for k in 0..front.rows.len() {
            let p = front_design_path(path, k);
            if !p.is_file() {
                return Err(format_err(
                    &p,
                    format!(
                        "front.csv has {} rows but this file is missing",
                        front.rows.len()
                    ),
                ));
            }
            designs.push(read_design(&p)?);
        }
    }
    Ok(MoRunDir {
        path: path.to_path_buf(),
        info: read_run_info(&path.join(RUN_INFO_FILE))?,
        generations: read_mo_generations(&path.join(GENERATIONS_FILE))?,
        front,
        designs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn front_and_generations_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let front = Front {
            objectives: vec!["distance_mm".into(), "directions".into()],
            genes: 2,
            rows: vec![
                (vec![1.5, 2.0], vec![0.1, -0.2]),
                (vec![0.5, 1.0], vec![3.0, 4.0]),
            ],
        };
        let p = dir.path().join(FRONT_FILE);
        write_front(&p, &front).unwrap();
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            "distance_mm,directions,x1,x2\n1.5,2,0.1,-0.2\n0.5,1,3,4\n"
        );
        assert_eq!(read_front(&p).unwrap(), front);
        let g = dir.path().join(GENERATIONS_FILE);
        let rows = [
            MoGenerationRow {
                generation: 0,
                evaluations: 8,
                front_size: 3,
                hypervolume: Some(0.25),
                failures: 1,
                wall_s: 0.5,
            },
            MoGenerationRow {
                generation: 1,
                evaluations: 16,
                front_size: 2,
                hypervolume: None,
                failures: 1,
                wall_s: 1.0,
            },
        ];
        let text = format!(
            "{MO_GENERATIONS_HEADER}\n{}\n{}\n",
            rows[0].to_csv_line(),
            rows[1].to_csv_line()
        );
        std::fs::write(&g, text).unwrap();
        assert_eq!(read_mo_generations(&g).unwrap(), rows);
    }
}
