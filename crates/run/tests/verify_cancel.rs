//! A cancelled verification returns an error and writes nothing into the run directory.

use magevo_run::optimize::Quiet;
use magevo_run::verify::{verify_runs, Rank, VerifyProgress};
use magevo_run::{optimize, Experiment, ExperimentOverrides, LocalExecutor, OptimizeOptions};
use std::sync::atomic::Ordering;

#[test]
fn a_cancelled_verification_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let o = ExperimentOverrides {
        generations: Some(1),
        popsize: Some(2),
        sets: vec!["scenario.duration_s=0.002".into()],
        ..Default::default()
    };
    let exp = Experiment::load(None, None, &o).unwrap();
    let ex = LocalExecutor::new(2).unwrap();
    let opts = OptimizeOptions {
        out: run.clone(),
        ..Default::default()
    };
    optimize(&exp, &ex, &opts, &mut Quiet).unwrap();
    let progress = VerifyProgress::default();
    progress.cancel.store(true, Ordering::SeqCst);
    let sets = vec!["dim=2".to_string()];
    let check = || {
        verify_runs(
            &[run.as_path()],
            &sets,
            (1, Rank::Search),
            None,
            &ex,
            &progress,
        )
    };
    let e = check().unwrap_err();
    assert!(e.to_string().contains("cancelled"), "{e}");
    assert!(
        !run.join("verify").exists(),
        "a cancelled verification wrote files"
    );
    // Not cancelled, the same call writes the comparison.
    progress.cancel.store(false, Ordering::SeqCst);
    check().unwrap();
    assert!(run.join("verify").join("verify.json").exists());
}
