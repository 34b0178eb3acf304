//! The multi-fidelity section of the report: for each run whose `evaluations.jsonl` holds
//! high-fidelity confirmations (docs/multi-fidelity.md), the search's fitness per evaluation with
//! each confirmation drawn at the search evaluation it confirms, and a table of the confirmations.
//! Runs without confirmations add nothing, so their reports are as before.

use crate::html::{ReportError, Section};
use crate::plot::{self, FidelityPoints};
use magevo_format::{read_evaluations, EvaluationRecord, RunDir};
use std::collections::BTreeMap;
use std::path::Path;

/// The run's evaluations as the figure draws them: the search's numbered in the order run, each
/// confirmation at its search evaluation's number; None without confirmations.
pub fn fidelity_points(records: &[EvaluationRecord]) -> Option<FidelityPoints> {
    let mut number: BTreeMap<(u64, usize), f64> = BTreeMap::new();
    let mut points = FidelityPoints::default();
    for r in records.iter().filter(|r| !r.is_high_fidelity()) {
        let n = points.low.len() as f64 + 1.0;
        number.insert((r.generation, r.index), n);
        points.low.push((n, r.fitness_mm));
    }
    for r in records.iter().filter(|r| r.is_high_fidelity()) {
        let n = number
            .get(&(r.generation, r.index))
            .copied()
            .unwrap_or(f64::NAN);
        points.high.push((n, r.fitness_mm));
        let counts = r.error.is_none() && r.fitness_mm.is_finite();
        if counts && points.confirmed_best.is_none_or(|b| r.fitness_mm > b.1) {
            points.confirmed_best = Some((n, r.fitness_mm));
        }
    }
    (!points.high.is_empty()).then_some(points)
}

fn mm(x: Option<f64>) -> String {
    x.filter(|v| v.is_finite())
        .map_or("–".into(), |v| format!("{v:.3}"))
}

/// The section, when a run has confirmations.
pub(crate) fn multi_fidelity_section(
    runs: &[RunDir],
    human_mm: Option<f64>,
    out: &Path,
) -> Result<Option<Section>, ReportError> {
    let mut sec = Section {
        title: "Multi-fidelity: confirmations at the high fidelity".into(),
        figures: vec![],
        html: String::new(),
    };
    let mut rows: Vec<Vec<String>> = Vec::new();
    for r in runs {
        if !r.evaluations_path.is_file() {
            continue;
        }
        let records = read_evaluations(&r.evaluations_path)?.records;
        let Some(points) = fidelity_points(&records) else {
            continue;
        };
        let high_name = r
            .info
            .high_fidelity_dim()
            .map_or_else(|| "high".into(), |d| format!("{d}D"));
        let what = format!("{} seed {}", r.info.label, r.info.seed);
        let slug: String = r
            .path
            .display()
            .to_string()
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        let f = plot::fidelity_per_evaluation(
            &points,
            human_mm,
            (&format!("{what}: search and confirmations"), &high_name),
            &out.join(format!("multi_fidelity_{slug}")),
        )?;
        sec.figures.push((
            f,
            format!(
                "{what}: fitness per evaluation at the search's fidelity, each {high_name} \
                 confirmation at the evaluation it confirms, the best confirmed ringed"
            ),
        ));
        let failed = records
            .iter()
            .filter(|x| x.is_high_fidelity() && (x.error.is_some() || !x.fitness_mm.is_finite()))
            .count();
        let search_best = points
            .low
            .iter()
            .map(|p| p.1)
            .filter(|v| v.is_finite())
            .reduce(f64::max);
        rows.push(vec![
            what,
            high_name,
            points.high.len().to_string(),
            failed.to_string(),
            mm(points.confirmed_best.map(|p| p.1)),
            mm(search_best),
        ]);
    }
    if rows.is_empty() {
        return Ok(None);
    }
    sec.html = crate::html::html_table((
        vec![
            "run",
            "high fidelity",
            "confirmations",
            "failed",
            "best confirmed (mm)",
            "search's best (mm)",
        ],
        rows,
    ));
    Ok(Some(sec))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(generation: u64, index: usize, fitness: f64, high: bool) -> EvaluationRecord {
        EvaluationRecord {
            generation,
            index,
            restart: 0,
            design: vec![index as f64],
            fitness_mm: fitness,
            distance_mm: fitness,
            termination_reason: "completed".into(),
            terminated_early: false,
            wall_s: 0.0,
            error: None,
            sampling_fitness_mm: vec![],
            perturbation_fitness_mm: vec![],
            fidelity: Some(if high { "high" } else { "low" }.into()),
            correction_mm: None,
        }
    }

    /// Confirmations sit at the number of the search evaluation they confirm; the best
    /// confirmed is the best high-fidelity fitness; a run without confirmations has no points.
    #[test]
    fn confirmations_are_drawn_at_their_search_evaluation() {
        let records = vec![
            record(0, 0, 1.0, false),
            record(0, 1, 2.0, false),
            record(1, 0, 1.5, false),
            record(1, 1, 0.5, false),
            record(0, 1, 1.8, true),
            record(1, 0, 1.9, true),
        ];
        let p = fidelity_points(&records).unwrap();
        assert_eq!(p.low, vec![(1.0, 1.0), (2.0, 2.0), (3.0, 1.5), (4.0, 0.5)]);
        assert_eq!(p.high, vec![(2.0, 1.8), (3.0, 1.9)]);
        assert_eq!(p.confirmed_best, Some((3.0, 1.9)));
        assert_eq!(fidelity_points(&records[..4]), None);
    }
}
