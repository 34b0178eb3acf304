//! The self-contained HTML report (`magevo report RUN_DIR... --out DIR`): built from run
//! directories alone.

use crate::escape_markup as esc;
use crate::plot::{self, PlotError, PlotFiles};
use base64::Engine as _;
use magevo_format::{
    atomic_write, read_run_dir, DesignFile, FileError, GenerationRow, RunDir, Trajectory,
    VerifiedRow,
};
use std::fmt::Write as _;
use std::io;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("no run directories given")]
    NoRuns,
    #[error(transparent)]
    Run(#[from] FileError),
    #[error(transparent)]
    Plot(#[from] PlotError),
    #[error(
        "{} is a multi-objective run and {} is not: report them separately",
        multi.display(),
        single.display()
    )]
    Mixed { multi: PathBuf, single: PathBuf },
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
}

/// The numbers of one group of runs (same `run.json` label), as in the report's table.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupSummary {
    pub label: String,
    /// Run directories, in the order given.
    pub runs: Vec<PathBuf>,
    pub seeds: Vec<u64>,
    /// Runs whose `run.json` says "finished" (the others are running or interrupted, and their
    /// numbers so far count in the group's).
    pub finished: usize,
    /// Best fitness over all seeds (mm).
    pub best_mm: Option<f64>,
    pub best_seed: Option<u64>,
    /// Mean over seeds of best-so-far at each seed's last generation (mm).
    pub mean_last_best_mm: Option<f64>,
    /// The same mean over the finished seeds only; `None` when every seed or none is finished.
    /// An unfinished seed's best so far is only a lower bound on its final best, so this is the
    /// number to set beside a study whose seeds all ran to the end.
    pub mean_finished_best_mm: Option<f64>,
    pub human_mm: Option<f64>,
    /// 100 × best / human; `None` unless the human design's score is positive (in a scenario
    /// where it is penalised, a 20 Hz field say, the ratio would be a negative percentage).
    pub best_over_human_pct: Option<f64>,
    /// Seeds whose best so far beats the human design (as the thesis counts "4 of 5 seeds"); an
    /// unfinished seed counts once it has.
    pub seeds_beating_human: usize,
    /// Lowest over seeds of best-so-far at each seed's last generation (mm).
    pub worst_last_best_mm: Option<f64>,
    /// Sums over seeds of the last row's (cumulative) counts.
    pub evaluations: u64,
    pub failures: u64,
    /// Sum over seeds of the last row's wall time (s).
    pub wall_s: f64,
}

/// What [`build_report`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct ReportSummary {
    /// `out/report.html`
    pub html: PathBuf,
    /// Every figure written (PNG and SVG pairs).
    pub figures: Vec<PlotFiles>,
    pub groups: Vec<GroupSummary>,
    /// What was skipped and why (also shown in the HTML).
    pub notes: Vec<String>,
}

fn slug(s: &str) -> String {
    let mut o = String::new();
    for c in s.chars() {
        if c.is_ascii_alphanumeric() {
            o.push(c.to_ascii_lowercase());
        } else if !o.ends_with('_') {
            o.push('_');
        }
    }
    let o = o.trim_matches('_').to_string();
    if o.is_empty() {
        "group".into()
    } else {
        o
    }
}

fn mm(x: Option<f64>) -> String {
    match x {
        Some(v) if v.is_finite() => format!("{v:.3}"),
        _ => "–".into(),
    }
}

fn duration(s: f64) -> String {
    if !s.is_finite() {
        return "–".into();
    }
    let t = s.round() as u64;
    if t >= 3600 {
        format!("{}h {:02}m {:02}s", t / 3600, t / 60 % 60, t % 60)
    } else if t >= 60 {
        format!("{}m {:02}s", t / 60, t % 60)
    } else {
        format!("{s:.1} s")
    }
}

fn last_best(rows: &[GenerationRow]) -> Option<f64> {
    rows.iter()
        .rev()
        .map(|r| r.best_so_far_mm)
        .find(|v| v.is_finite())
}

/// A design's searched scenario keys for a figure label: "" or " at field.frequency_hz = 18.35".
fn settings_text(d: &DesignFile) -> String {
    if d.settings.is_empty() {
        return String::new();
    }
    let pairs: Vec<String> = d
        .settings
        .iter()
        .map(|(k, v)| format!("{k} = {v:.2}"))
        .collect();
    format!(" at {}", pairs.join(", "))
}

/// A design as the report draws it: its caption and its per-segment magnetization.
type LabelledDesign = (String, Vec<[f64; 2]>);

/// A run's best fitness at its search's fidelity: the best in `generations.csv`, or `best.toml`'s
/// where that is higher (a resumed run's file). A multi-fidelity run's `best.toml` holds the best
/// confirmed at the high fidelity, which is not compared with the search's numbers or the human
/// design's (measured at the search's fidelity): the multi-fidelity section shows it.
fn run_best(r: &RunDir) -> Option<f64> {
    let from_rows = r
        .generations
        .iter()
        .flat_map(|g| [g.best_so_far_mm, g.best_mm])
        .filter(|v| v.is_finite())
        .fold(None, |a: Option<f64>, v| Some(a.map_or(v, |a| a.max(v))));
    let from_file = r
        .best
        .as_ref()
        .filter(|_| !r.info.is_multi_fidelity())
        .and_then(|b| b.fitness_mm)
        .filter(|v| v.is_finite());
    match (from_rows, from_file) {
        (Some(a), Some(b)) => Some(a.max(b)),
        (a, b) => a.or(b),
    }
}

fn summarize(label: &str, runs: &[&RunDir], global_human: Option<f64>) -> GroupSummary {
    let human_mm = runs
        .iter()
        .find_map(|r| r.info.human_mm.filter(|h| h.is_finite()))
        .or(global_human);
    let mut best: Option<(f64, u64)> = None;
    for r in runs {
        if let Some(b) = run_best(r) {
            let better = match best {
                None => true,
                Some((v, _)) => b > v,
            };
            if better {
                best = Some((b, r.info.seed));
            }
        }
    }
    let lasts: Vec<f64> = runs
        .iter()
        .filter_map(|r| last_best(&r.generations))
        .collect();
    let mean_last_best_mm = mean(&lasts);
    let finished_runs: Vec<&&RunDir> = runs
        .iter()
        .filter(|r| r.info.status == "finished")
        .collect();
    let finished = finished_runs.len();
    let mean_finished_best_mm = if finished == runs.len() {
        None
    } else {
        let done: Vec<f64> = finished_runs
            .iter()
            .filter_map(|r| last_best(&r.generations))
            .collect();
        mean(&done)
    };
    let worst_last_best_mm = lasts.iter().copied().reduce(f64::min);
    let seeds_beating_human = runs
        .iter()
        .filter(|r| {
            let human = r.info.human_mm.filter(|h| h.is_finite()).or(human_mm);
            matches!((run_best(r), human), (Some(b), Some(h)) if b > h)
        })
        .count();
    let last_rows: Vec<&GenerationRow> = runs.iter().filter_map(|r| r.generations.last()).collect();
    GroupSummary {
        label: label.to_string(),
        runs: runs.iter().map(|r| r.path.clone()).collect(),
        seeds: runs.iter().map(|r| r.info.seed).collect(),
        finished,
        best_mm: best.map(|b| b.0),
        best_seed: best.map(|b| b.1),
        mean_last_best_mm,
        mean_finished_best_mm,
        human_mm,
        // A ratio to a penalised (negative) or zero human score means nothing, so none is given.
        best_over_human_pct: match (best, human_mm) {
            (Some((b, _)), Some(h)) if h > 0.0 => Some(100.0 * b / h),
            _ => None,
        },
        seeds_beating_human,
        worst_last_best_mm,
        evaluations: last_rows.iter().map(|r| r.evaluations).sum(),
        failures: last_rows.iter().map(|r| r.failures).sum(),
        wall_s: last_rows
            .iter()
            .map(|r| r.wall_s)
            .filter(|w| w.is_finite())
            .sum(),
    }
}

/// One row per design of each run's `long-*/` simulations: the central segment's distance at a
/// third, two thirds and the end of the simulation (the longest design's end), each with its
/// time, and its [`plot::steady_speed`] over the last two thirds. A design that walks on gains in
/// every third; one that stalls or only flips does not.
fn long_table(groups: &[(String, Vec<&RunDir>)]) -> (Vec<&'static str>, Vec<Vec<String>>) {
    let header = vec![
        "run directory",
        "study",
        "simulation",
        "design",
        "at a third (mm)",
        "at two thirds (mm)",
        "at the end (mm)",
        "speed, last two thirds (mm/s)",
    ];
    let mut rows = Vec::new();
    for (label, g) in groups {
        for r in g {
            for long in &r.long {
                let t_max = long
                    .designs
                    .iter()
                    .filter_map(|d| d.trajectory.t_s.last().copied())
                    .fold(0.0f64, f64::max);
                for d in &long.designs {
                    let moved = plot::central_displacement(&d.trajectory);
                    let mut row = vec![
                        r.path.display().to_string(),
                        label.clone(),
                        long.name.clone(),
                        d.name.clone(),
                    ];
                    let times: Vec<f64> = moved.iter().map(|m| m.0).collect();
                    for (at, k) in plot::frame_picks(&times, t_max, 3) {
                        row.push(k.map_or_else(
                            || format!("– (ended before {at:.2} s)"),
                            |k| format!("{:.3} at {:.2} s", moved[k].1, moved[k].0),
                        ));
                    }
                    // The speed needs the gait's period and a design that ran to the end.
                    let ran_to_end = moved.last().is_some_and(|m| m.0 >= t_max - 1e-9);
                    row.push(
                        d.field_period_s
                            .filter(|_| ran_to_end)
                            .and_then(|p| plot::steady_speed(&moved, p))
                            .map_or_else(|| "–".to_string(), |v| format!("{v:.2}")),
                    );
                    rows.push(row);
                }
            }
        }
    }
    (header, rows)
}

/// Header and rows of the verification table: each verified run's best design and the human
/// design, at the search's fidelity and at the check's.
fn verification_table(groups: &[(String, Vec<&RunDir>)]) -> (Vec<&'static str>, Vec<Vec<String>>) {
    let header = vec![
        "run directory",
        "study",
        "check",
        "best: search (mm)",
        "best: check (mm)",
        "human: search (mm)",
        "human: check (mm)",
        "best / human at the check",
    ];
    let mut rows = Vec::new();
    for (label, g) in groups {
        for r in g {
            let Some(v) = &r.verification else { continue };
            let best = v.rank(1);
            let human = v.rank(0);
            // A ratio of a penalty to a distance means nothing, so it is given only when both
            // checks ran to the end.
            let ratio = match (best, human) {
                (Some(b), Some(h))
                    if b.verify_reason == "completed"
                        && h.verify_reason == "completed"
                        && h.verify_fitness_mm != 0.0
                        && (b.verify_fitness_mm / h.verify_fitness_mm).is_finite() =>
                {
                    format!("{:.1}%", 100.0 * b.verify_fitness_mm / h.verify_fitness_mm)
                }
                _ => "–".into(),
            };
            let check = if v.overrides.is_empty() {
                format!("{}D", v.dim)
            } else {
                v.overrides.join(" ")
            };
            rows.push(vec![
                r.path.display().to_string(),
                label.clone(),
                check,
                mm(best.map(|b| b.search_fitness_mm)),
                checked(best),
                mm(human.map(|h| h.search_fitness_mm)),
                checked(human),
                ratio,
            ]);
        }
    }
    (header, rows)
}

/// A design's score at the check, with how its run ended when it did not complete: a penalised
/// score alone ("-16.358") would read as walking backward, so the cell says "-16.358 (height rule
/// after 1.546 mm)".
fn checked(row: Option<&VerifiedRow>) -> String {
    let Some(r) = row else { return "–".into() };
    let mut score = mm(Some(r.verify_fitness_mm));
    // A robust check's score is an aggregate; the cell gives the spread behind it.
    let each = &r.verify_perturbation_fitness_mm;
    if !each.is_empty() {
        let lo = each.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = each.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        score = format!(
            "{score} over {} perturbations ({} to {})",
            each.len(),
            mm(Some(lo)),
            mm(Some(hi))
        );
    }
    if r.verify_reason == "completed" {
        return score;
    }
    let why = match r.verify_reason.as_str() {
        "height" => "height rule",
        "backward" => "moved backward",
        "flip" => "turned over",
        "jump" => "left the floor for a cycle",
        "simulation-failed" => "simulation failed",
        "timeout" => "timed out",
        other => other,
    };
    if r.verify_distance_mm.is_finite() {
        format!("{score} ({why} after {:.3} mm)", r.verify_distance_mm)
    } else {
        format!("{score} ({why})")
    }
}

/// The arithmetic mean, `None` for no values.
fn mean(values: &[f64]) -> Option<f64> {
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

/// The mean of best, and beside it the finished seeds' mean while some are unfinished:
/// "3.861 (finished: 4.147)".
fn mean_cell(sum: &GroupSummary) -> String {
    match sum.mean_finished_best_mm {
        Some(f) => format!("{} (finished: {})", mm(sum.mean_last_best_mm), mm(Some(f))),
        None => mm(sum.mean_last_best_mm),
    }
}

/// The number of seeds, with how many are finished when not all are: "5" or "5 (4 finished)".
fn seed_count(sum: &GroupSummary) -> String {
    if sum.finished == sum.seeds.len() {
        sum.seeds.len().to_string()
    } else {
        format!("{} ({} finished)", sum.seeds.len(), sum.finished)
    }
}

/// Seeds beating the human design, "3 of 5"; "1 of 5 so far" while a seed is unfinished, as an
/// unfinished seed that has not beaten it yet may still do so (one that has cannot fall back).
fn beating_count(sum: &GroupSummary) -> String {
    let so_far = if sum.finished == sum.seeds.len() {
        ""
    } else {
        " so far"
    };
    format!("{} of {}{so_far}", sum.seeds_beating_human, sum.seeds.len())
}

/// The report's numbers as Markdown (`summary.md`): one row per group, then one per run, for a
/// README or a results page to include as they are.
fn summary_markdown(summaries: &[GroupSummary], groups: &[(String, Vec<&RunDir>)]) -> String {
    let mut m = String::from(
        "| study | seeds | best (mm) | best seed | mean of best (mm) | worst best (mm) | human (mm) \
         | best / human | seeds beating human | evaluations | failures | wall time |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for sum in summaries {
        let _ = writeln!(
            m,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            sum.label,
            seed_count(sum),
            mm(sum.best_mm),
            sum.best_seed.map_or("–".into(), |s| s.to_string()),
            mean_cell(sum),
            mm(sum.worst_last_best_mm),
            mm(sum.human_mm),
            sum.best_over_human_pct
                .map_or("–".into(), |p| format!("{p:.1}%")),
            beating_count(sum),
            sum.evaluations,
            sum.failures,
            duration(sum.wall_s),
        );
    }
    m.push_str(
        "\n| run directory | study | seed | generations | best (mm) | found at generation \
         | evaluations | failures | wall time | status |\n\
         |---|---|---:|---:|---:|---:|---:|---:|---:|---|\n",
    );
    for (label, g) in groups {
        for r in g {
            let last = r.generations.last();
            let found = run_best(r).and_then(|b| {
                r.generations
                    .iter()
                    .find(|row| row.best_so_far_mm >= b)
                    .map(|row| row.generation.to_string())
            });
            let _ = writeln!(
                m,
                "| `{}` | {} | {} | {} / {} | {}{} | {} | {} | {} | {} | {} |",
                r.path.display(),
                label,
                r.info.seed,
                r.generations.len(),
                r.info.generations,
                mm(run_best(r)),
                r.best.as_ref().map(settings_text).unwrap_or_default(),
                found.unwrap_or_else(|| "–".into()),
                last.map_or(0, |l| l.evaluations),
                last.map_or(0, |l| l.failures),
                duration(last.map_or(f64::NAN, |l| l.wall_s)),
                r.info.status,
            );
        }
    }
    markdown_table(&mut m, verification_table(groups), 3);
    let long = long_table(groups);
    if !long.1.is_empty() {
        let _ = writeln!(m, "\n{LONG_SPEED_NOTE}");
    }
    markdown_table(&mut m, long, 4);
    m
}

/// What the longer simulations' speed column is, under their table.
const LONG_SPEED_NOTE: &str = "Speed: the change of the central segment's mean position over one \
    field cycle, from the cycle that starts a third of the way through to the last one, over the \
    time between them, so that where the strip is in its rocking at the end does not count; – \
    where the field's period is not known or the design stopped early.";

/// Appends a table of [`verification_table`]'s or [`long_table`]'s shape, its first
/// `text_columns` left-aligned and the rest (numbers) right-aligned; nothing without rows.
fn markdown_table(
    m: &mut String,
    (header, rows): (Vec<&str>, Vec<Vec<String>>),
    text_columns: usize,
) {
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(m, "\n| {} |", header.join(" | "));
    let _ = writeln!(
        m,
        "|{}{}",
        "---|".repeat(text_columns),
        "---:|".repeat(header.len() - text_columns)
    );
    for row in rows {
        let _ = writeln!(m, "| {} |", row.join(" | "));
    }
}

pub(crate) struct Section {
    pub(crate) title: String,
    pub(crate) figures: Vec<(PlotFiles, String)>,
    pub(crate) html: String,
}

/// A table of [`verification_table`]'s or [`long_table`]'s shape as HTML; empty without rows.
pub(crate) fn html_table((header, rows): (Vec<&str>, Vec<Vec<String>>)) -> String {
    let mut h = String::new();
    if rows.is_empty() {
        return h;
    }
    h.push_str("<table class=\"runs\">\n<tr>");
    for c in &header {
        let _ = write!(h, "<th>{}</th>", esc(c));
    }
    h.push_str("</tr>\n");
    for row in rows {
        h.push_str("<tr>");
        for c in row {
            let _ = write!(h, "<td>{}</td>", esc(&c));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
    h
}

fn img_tag(out: &Path, f: &PlotFiles, alt: &str) -> Result<String, ReportError> {
    let bytes = std::fs::read(&f.png).map_err(|source| ReportError::Io {
        path: f.png.clone(),
        source,
    })?;
    let b64 = base64::engine::general_purpose::STANDARD.encode(bytes);
    let svg_rel = f
        .svg
        .strip_prefix(out)
        .unwrap_or(&f.svg)
        .to_string_lossy()
        .into_owned();
    Ok(format!(
        "<figure><img alt=\"{a}\" src=\"data:image/png;base64,{b64}\"><figcaption>{a} \
         (<a href=\"{s}\">SVG</a>)</figcaption></figure>\n",
        a = esc(alt),
        s = esc(&svg_rel)
    ))
}

/// Where a report goes when no directory is named: `report/` beside the first run directory.
pub fn default_out_dir(run_dirs: &[PathBuf]) -> PathBuf {
    run_dirs
        .first()
        .and_then(|d| d.parent())
        .map(|p| p.join("report"))
        .unwrap_or_else(|| PathBuf::from("report"))
}

/// Reads the run directories, groups them by `run.json`'s `label`, draws the figures of the
/// thesis (§6 of the spec) under `out/` and writes one self-contained `out/report.html` (figures
/// embedded as base64 PNG, SVGs beside it). Missing optional files are noted in the HTML and in
/// [`ReportSummary::notes`]; a directory that is not a run directory is an error naming it and the
/// missing file.
pub fn build_report(run_dirs: &[PathBuf], out: &Path) -> Result<ReportSummary, ReportError> {
    if run_dirs.is_empty() {
        return Err(ReportError::NoRuns);
    }
    // Multi-objective runs have fronts, not best designs: their own report, never mixed.
    let mo: Vec<bool> = run_dirs
        .iter()
        .map(|d| magevo_format::is_mo_run_dir(d))
        .collect();
    if mo.iter().any(|&m| m) {
        if let Some(k) = mo.iter().position(|&m| !m) {
            let first = mo.iter().position(|&m| m).expect("one is");
            return Err(ReportError::Mixed {
                multi: run_dirs[first].clone(),
                single: run_dirs[k].clone(),
            });
        }
        return crate::front::build_mo_report(run_dirs, out);
    }
    let runs: Vec<RunDir> = run_dirs
        .iter()
        .map(|p| read_run_dir(p))
        .collect::<Result<_, _>>()?;
    std::fs::create_dir_all(out).map_err(|source| ReportError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let c = Groups::of(&runs);
    let mut notes: Vec<String> = Vec::new();
    if c.global_human.is_none() {
        notes.push(
            "No run records the human design's fitness (run.json human_mm): no human line.".into(),
        );
    }
    if runs.iter().any(|r| r.info.is_multi_fidelity()) {
        notes.push(
            "Multi-fidelity runs: the summary's best fitness and its ratio to the human design \
             are at the search's fidelity; the best confirmed at the high fidelity (best.toml, \
             the designs drawn) is in \"Multi-fidelity\"."
                .into(),
        );
    }
    let mut sections = vec![fitness_section(&c, out)?];
    sections.extend(comparison_section(&c, out)?);
    let (best_runs, rows) = c.best_runs(&mut notes);
    sections.extend(designs_section(&c, rows, out, &mut notes)?);
    sections.extend(field_section(&c, &best_runs, out, &mut notes)?);
    sections.extend(gait_section(&c, &best_runs, out, &mut notes)?);
    sections.extend(long_section(&c, out)?);
    sections.extend(crate::fidelity::multi_fidelity_section(
        &runs,
        c.global_human,
        out,
    )?);
    let (page, all_figures) = page_html(&c, &sections, &notes, out)?;
    let html = out.join("report.html");
    atomic_write(&html, page.as_bytes()).map_err(|source| ReportError::Io {
        path: html.clone(),
        source,
    })?;
    let md = out.join("summary.md");
    atomic_write(&md, summary_markdown(&c.summaries, &c.groups).as_bytes()).map_err(|source| {
        ReportError::Io {
            path: md.clone(),
            source,
        }
    })?;
    Ok(ReportSummary {
        html,
        figures: all_figures,
        groups: c.summaries,
        notes,
    })
}

/// The runs of a report grouped by their label (in order of first appearance), and what every
/// section draws from.
struct Groups<'a> {
    runs: &'a [RunDir],
    groups: Vec<(String, Vec<&'a RunDir>)>,
    /// Each group's file-name part, unique.
    slugs: Vec<String>,
    summaries: Vec<GroupSummary>,
    /// The human design's fitness, from the first run that records it.
    global_human: Option<f64>,
    /// The human design's magnetization, from the first run that lists it.
    human_mag: Option<&'a Vec<[f64; 2]>>,
}

impl<'a> Groups<'a> {
    fn of(runs: &'a [RunDir]) -> Self {
        let mut labels: Vec<String> = Vec::new();
        for r in runs {
            if !labels.contains(&r.info.label) {
                labels.push(r.info.label.clone());
            }
        }
        let groups: Vec<(String, Vec<&RunDir>)> = labels
            .iter()
            .map(|l| {
                (
                    l.clone(),
                    runs.iter().filter(|r| &r.info.label == l).collect(),
                )
            })
            .collect();
        let global_human = runs
            .iter()
            .find_map(|r| r.info.human_mm.filter(|h| h.is_finite()));
        let human_mag = runs
            .iter()
            .map(|r| &r.info.human_magnetization)
            .find(|m| !m.is_empty());
        let summaries = groups
            .iter()
            .map(|(l, g)| summarize(l, g, global_human))
            .collect();
        let mut slugs: Vec<String> = Vec::new();
        for (l, _) in &groups {
            let mut s = slug(l);
            let base = s.clone();
            let mut k = 2;
            while slugs.contains(&s) {
                s = format!("{base}_{k}");
                k += 1;
            }
            slugs.push(s);
        }
        Self {
            runs,
            groups,
            slugs,
            summaries,
            global_human,
            human_mag,
        }
    }

    /// Each group's run with the best `best.toml`, if any has one; a group without notes it.
    fn best_runs(&self, notes: &mut Vec<String>) -> (Vec<Option<&'a RunDir>>, Vec<LabelledDesign>) {
        let mut best_runs: Vec<Option<&RunDir>> = Vec::new();
        let mut rows: Vec<LabelledDesign> = Vec::new();
        for (label, g) in &self.groups {
            let with_design = g
                .iter()
                .filter(|r| r.best.is_some())
                .max_by(|a, b| {
                    let fa = a.best.as_ref().and_then(|d| d.fitness_mm).or(run_best(a));
                    let fb = b.best.as_ref().and_then(|d| d.fitness_mm).or(run_best(b));
                    fa.unwrap_or(f64::NEG_INFINITY)
                        .total_cmp(&fb.unwrap_or(f64::NEG_INFINITY))
                })
                .copied();
            best_runs.push(with_design);
            match with_design {
                Some(r) => {
                    let d = r.best.as_ref().expect("filtered");
                    let fit = d.fitness_mm.or(run_best(r));
                    rows.push((
                        format!(
                            "{label} best (seed {}): {} mm{}",
                            r.info.seed,
                            mm(fit),
                            settings_text(d)
                        ),
                        d.magnetization.clone(),
                    ));
                }
                None => notes.push(format!(
                    "{label}: no run has best.toml; no best design shown."
                )),
            }
        }
        (best_runs, rows)
    }
}

/// The best fitness per generation of every seed, one figure per group.
fn fitness_section(c: &Groups, out: &Path) -> Result<Section, ReportError> {
    let mut sec = Section {
        title: "Best fitness per generation".into(),
        figures: vec![],
        html: String::new(),
    };
    for ((label, g), s) in c.groups.iter().zip(&c.slugs) {
        let seed_labels: Vec<String> = g.iter().map(|r| format!("seed {}", r.info.seed)).collect();
        let series: Vec<(&str, &[GenerationRow])> = seed_labels
            .iter()
            .zip(g)
            .map(|(l, r)| (l.as_str(), r.generations.as_slice()))
            .collect();
        let human = c
            .summaries
            .iter()
            .find(|x| &x.label == label)
            .and_then(|x| x.human_mm);
        let f = plot::fitness_per_generation(
            &series,
            human,
            &format!("{label}: best fitness so far, {} seed(s)", g.len()),
            &out.join(format!("fitness_{s}")),
        )?;
        sec.figures
            .push((f, format!("{label}: best fitness so far per generation")));
    }
    Ok(sec)
}

/// The groups' mean best fitness in one figure, when there are several groups.
fn comparison_section(c: &Groups, out: &Path) -> Result<Option<Section>, ReportError> {
    if c.groups.len() < 2 {
        return Ok(None);
    }
    {
        let cg: Vec<(&str, Vec<&[GenerationRow]>)> = c
            .groups
            .iter()
            .map(|(l, g)| {
                (
                    l.as_str(),
                    g.iter().map(|r| r.generations.as_slice()).collect(),
                )
            })
            .collect();
        let f = plot::compare_means(
            &cg,
            c.global_human,
            "Mean best fitness so far per generation",
            &out.join("compare_means"),
        )?;
        Ok(Some(Section {
            title: "Comparison of the groups".into(),
            figures: vec![(f, "Mean best fitness so far, per group".into())],
            html: String::new(),
        }))
    }
}

/// The best design of each group beside the human design, and each seed's best per group.
fn designs_section(
    c: &Groups,
    mut rows: Vec<LabelledDesign>,
    out: &Path,
    notes: &mut Vec<String>,
) -> Result<Option<Section>, ReportError> {
    match c.human_mag {
        Some(m) => rows.push((
            format!("human design: {} mm", mm(c.global_human)),
            m.clone(),
        )),
        None => notes
            .push("No run.json lists human_magnetization: the human design row is missing.".into()),
    }
    if rows.is_empty() {
        return Ok(None);
    }
    {
        let f = plot::design_arrows(&rows, &out.join("designs"))?;
        let mut figures = vec![(f, "Best design of each group and the human design".into())];
        // Per group with several seeds: every seed's best, best first (thesis Fig. 4.5).
        for ((label, g), s) in c.groups.iter().zip(&c.slugs) {
            let mut seeds: Vec<(f64, String, Vec<[f64; 2]>)> = g
                .iter()
                .filter_map(|r| {
                    let d = r.best.as_ref()?;
                    let fit = d.fitness_mm.or(run_best(r));
                    Some((
                        fit.unwrap_or(f64::NEG_INFINITY),
                        format!("seed {}: {} mm{}", r.info.seed, mm(fit), settings_text(d)),
                        d.magnetization.clone(),
                    ))
                })
                .collect();
            if seeds.len() < 2 {
                continue;
            }
            seeds.sort_by(|a, b| b.0.total_cmp(&a.0));
            let mut seed_rows: Vec<LabelledDesign> =
                seeds.into_iter().map(|(_, l, m)| (l, m)).collect();
            if let Some(m) = c.human_mag {
                seed_rows.push((
                    format!("human design: {} mm", mm(c.global_human)),
                    m.clone(),
                ));
            }
            let f = plot::design_arrows(&seed_rows, &out.join(format!("designs_{s}")))?;
            figures.push((f, format!("{label}: the best design of each seed")));
        }
        Ok(Some(Section {
            title: "Designs".into(),
            figures,
            html: String::new(),
        }))
    }
}

/// The scenario's field, then the own field of each group's best design where its searched keys
/// changed it.
fn field_section(
    c: &Groups,
    best_runs: &[Option<&RunDir>],
    out: &Path,
    notes: &mut Vec<String>,
) -> Result<Option<Section>, ReportError> {
    match c.runs.iter().find(|r| r.field.is_some()) {
        Some(r) => {
            let f = plot::field_components(r.field.as_ref().expect("found"), &out.join("field"))?;
            let mut figures = vec![(f, format!("Field program (from {})", r.path.display()))];
            for ((label, s), best_run) in
                c.groups.iter().map(|(l, _)| l).zip(&c.slugs).zip(best_runs)
            {
                if let Some((r, field)) =
                    best_run.and_then(|r| r.best_field.as_ref().map(|f| (r, f)))
                {
                    let f = plot::field_components(field, &out.join(format!("field_best_{s}")))?;
                    let settings = r.best.as_ref().map(settings_text).unwrap_or_default();
                    figures.push((f, format!("{label}: the best design's field{settings}")));
                }
            }
            Ok(Some(Section {
                title: "Applied field".into(),
                figures,
                html: String::new(),
            }))
        }
        None => {
            notes.push("No run has field.csv: no field figure.".into());
            Ok(None)
        }
    }
}

/// Snapshots of each group's best gait beside the human design's.
fn gait_section(
    c: &Groups,
    best_runs: &[Option<&RunDir>],
    out: &Path,
    notes: &mut Vec<String>,
) -> Result<Option<Section>, ReportError> {
    let mut sec = Section {
        title: "Gait".into(),
        figures: vec![],
        html: String::new(),
    };
    let any_human_gait = c
        .runs
        .iter()
        .find_map(|r| r.human_gait.as_ref().map(|t| (r, t)));
    for (((label, g), s), best_run) in c.groups.iter().zip(&c.slugs).zip(best_runs) {
        let best_gait: Option<(&RunDir, &Trajectory)> = best_run
            .and_then(|r| r.best_gait.as_ref().map(|t| (r, t)))
            .or_else(|| g.iter().find_map(|r| r.best_gait.as_ref().map(|t| (*r, t))));
        let human_gait = best_gait
            .and_then(|(r, _)| r.human_gait.as_ref())
            .or_else(|| g.iter().find_map(|r| r.human_gait.as_ref()))
            .or(any_human_gait.map(|(_, t)| t));
        let best_label = best_gait.map(|(r, _)| format!("{label} best (seed {})", r.info.seed));
        let mut panels: Vec<(&str, &Trajectory)> = Vec::new();
        if let (Some(l), Some((_, t))) = (&best_label, best_gait) {
            panels.push((l.as_str(), t));
        } else {
            notes.push(format!(
                "{label}: no gait/best_trajectory.csv; no gait of the best design."
            ));
        }
        if let Some(t) = human_gait {
            panels.push((plot::HUMAN_LABEL, t));
        }
        if best_gait.is_none() {
            continue;
        }
        let floor = best_gait.map_or(0.0, |(r, _)| r.floor_mm);
        let f = plot::filmstrip(&panels, 6, floor, &out.join(format!("gait_{s}")))?;
        sec.figures.push((f, format!("{label}: gait snapshots")));
    }
    if let (true, Some((r, t))) = (sec.figures.is_empty(), any_human_gait) {
        let f = plot::filmstrip(
            &[(plot::HUMAN_LABEL, t)],
            6,
            r.floor_mm,
            &out.join("gait_human"),
        )?;
        sec.figures.push((f, "Human design: gait snapshots".into()));
    }
    if any_human_gait.is_none() {
        notes.push("No run has gait/human_trajectory.csv: no gait of the human design.".into());
    }
    Ok((!sec.figures.is_empty()).then_some(sec))
}

/// A run's designs simulated past the fitness window (`long-*/`): do they walk on, or stop after
/// one flip (thesis Fig. 3.3)?
fn long_section(c: &Groups, out: &Path) -> Result<Option<Section>, ReportError> {
    let mut sec = Section {
        title: "Longer simulations".into(),
        figures: vec![],
        html: {
            let table = html_table(long_table(&c.groups));
            if table.is_empty() {
                table
            } else {
                format!("<p>{}</p>\n{table}", esc(LONG_SPEED_NOTE))
            }
        },
    };
    for r in c.runs {
        for long in &r.long {
            let labels: Vec<String> = long
                .designs
                .iter()
                .map(|d| match d.name.as_str() {
                    "human" => plot::HUMAN_LABEL.to_string(),
                    "best" => "best design".to_string(),
                    other => other.to_string(),
                })
                .collect();
            let panels: Vec<(&str, &Trajectory)> = labels
                .iter()
                .map(String::as_str)
                .zip(long.designs.iter().map(|d| &d.trajectory))
                .collect();
            let what = format!("{} seed {}, {}", r.info.label, r.info.seed, long.name);
            let base = format!(
                "long_{}_{}",
                slug(&r.path.display().to_string()),
                slug(&long.name)
            );
            let f = plot::filmstrip(&panels, 6, r.floor_mm, &out.join(&base))?;
            sec.figures.push((
                f,
                format!("{what}: gait snapshots over the whole simulation (thesis Fig. 3.3)"),
            ));
            let f = plot::displacement_over_time(
                &panels,
                &format!("{what}: displacement"),
                &out.join(format!("{base}_displacement")),
            )?;
            sec.figures.push((
                f,
                format!("{what}: the central segment's displacement over time"),
            ));
        }
    }
    Ok((!sec.figures.is_empty()).then_some(sec))
}

/// The head of report.html: the style and the count of runs and groups.
fn page_head(c: &Groups) -> String {
    let mut h = String::new();
    h.push_str(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>magevo report</title>\n<style>\n\
         body{font-family:system-ui,-apple-system,'DejaVu Sans',sans-serif;margin:2em auto;max-width:1100px;color:#222;padding:0 1em}\n\
         table{border-collapse:collapse;margin:0.5em 0 1.5em}\n\
         th,td{border:1px solid #ccc;padding:4px 10px;text-align:right}\n\
         th{background:#f3f3f3}\ntd.l,th.l{text-align:left}\n\
         figure{margin:1em 0}\nfigure img{max-width:100%;border:1px solid #eee}\n\
         figcaption{color:#555;font-size:0.9em}\n.notes{background:#fff8e1;border:1px solid #f0d890;padding:0.5em 1.5em}\n\
         </style>\n</head>\n<body>\n<h1>magevo report</h1>\n",
    );
    let _ = writeln!(
        h,
        "<p>{} run director{} in {} group{}. Fitness is the distance walked (mm); higher is better.</p>",
        c.runs.len(),
        if c.runs.len() == 1 { "y" } else { "ies" },
        c.groups.len(),
        if c.groups.len() == 1 { "" } else { "s" }
    );
    h
}

/// Each group's summary table and its runs' table.
fn summary_html(c: &Groups, h: &mut String) {
    h.push_str("<h2>Summary</h2>\n");
    for (sum, (_, g)) in c.summaries.iter().zip(&c.groups) {
        let _ = writeln!(h, "<h3>{}</h3>", esc(&sum.label));
        h.push_str(
            "<table class=\"summary\">\n<tr><th>seeds</th><th>best (mm)</th><th>best seed</th>\
             <th>mean of best at last generation (mm)</th><th>worst best (mm)</th><th>human (mm)</th>\
             <th>best / human</th><th>seeds beating human</th>\
             <th>evaluations</th><th>failures</th><th>wall time</th></tr>\n",
        );
        let seeds: Vec<String> = sum.seeds.iter().map(|s| s.to_string()).collect();
        let _ = writeln!(
            h,
            "<tr><td>{} ({})</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n</table>",
            seed_count(sum),
            esc(&seeds.join(", ")),
            mm(sum.best_mm),
            sum.best_seed.map(|s| s.to_string()).unwrap_or_else(|| "–".into()),
            mean_cell(sum),
            mm(sum.worst_last_best_mm),
            mm(sum.human_mm),
            sum.best_over_human_pct
                .map(|p| format!("{p:.1}%"))
                .unwrap_or_else(|| "–".into()),
            beating_count(sum),
            sum.evaluations,
            sum.failures,
            duration(sum.wall_s),
        );
        h.push_str(
            "<table class=\"runs\">\n<tr><th class=\"l\">run directory</th><th>seed</th><th class=\"l\">algorithm</th>\
             <th class=\"l\">preset</th><th class=\"l\">encoding</th><th>dim</th><th>popsize</th><th>generations</th>\
             <th>best (mm)</th><th>last best so far (mm)</th><th>evaluations</th><th>failures</th><th>wall time</th><th class=\"l\">status</th></tr>\n",
        );
        for r in g {
            let last = r.generations.last();
            let _ = writeln!(
                h,
                "<tr><td class=\"l\">{}</td><td>{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td>\
                 <td>{}</td><td>{}</td><td>{} / {}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"l\">{}</td></tr>",
                esc(&r.path.display().to_string()),
                r.info.seed,
                esc(&r.info.algorithm),
                esc(&r.info.preset),
                esc(&r.info.encoding),
                r.info.dim,
                r.info.popsize,
                r.generations.len(),
                r.info.generations,
                mm(run_best(r)),
                mm(last_best(&r.generations)),
                last.map(|l| l.evaluations).unwrap_or(0),
                last.map(|l| l.failures).unwrap_or(0),
                duration(last.map(|l| l.wall_s).unwrap_or(f64::NAN)),
                esc(&r.info.status),
            );
        }
        h.push_str("</table>\n");
    }
}

/// report.html: the summary, the verification table, the notes, then the sections; with every
/// figure it shows.
fn page_html(
    c: &Groups,
    sections: &[Section],
    notes: &[String],
    out: &Path,
) -> Result<(String, Vec<PlotFiles>), ReportError> {
    let mut h = page_head(c);
    let mut all_figures: Vec<PlotFiles> = Vec::new();
    summary_html(c, &mut h);
    let verification = html_table(verification_table(&c.groups));
    if !verification.is_empty() {
        h.push_str("<h2>Verification at another fidelity</h2>\n");
        h.push_str(&verification);
    }
    if !notes.is_empty() {
        h.push_str("<div class=\"notes\"><p><b>Skipped</b></p><ul>\n");
        for n in notes {
            let _ = writeln!(h, "<li>{}</li>", esc(n));
        }
        h.push_str("</ul></div>\n");
    }
    for s in sections {
        let _ = writeln!(h, "<h2>{}</h2>", esc(&s.title));
        h.push_str(&s.html);
        for (f, alt) in &s.figures {
            h.push_str(&img_tag(out, f, alt)?);
            all_figures.push(f.clone());
        }
    }
    h.push_str("</body>\n</html>\n");
    Ok((h, all_figures))
}
