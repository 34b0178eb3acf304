//! `write_best` refuses a best vector that does not decode, rather than writing a best.toml with
//! an empty magnetization (it used to fall back to an empty design without a word).

use magevo_run::checkpoint::BestRecord;
use magevo_run::problem::Evaluation;
use magevo_run::rundir::{write_best, RunPaths};
use magevo_run::{Experiment, ExperimentOverrides};

#[test]
fn a_best_that_does_not_decode_is_an_error_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let exp = Experiment::load(None, None, &ExperimentOverrides::default()).unwrap();
    let paths = RunPaths::new(dir.path());
    // The default walker has 9 segments of (y, z): 18 values, not 3.
    let best = BestRecord {
        fitness: 1.0,
        x: vec![0.1, 0.2, 0.3],
        generation: 4,
        index: 2,
    };
    let e = Evaluation::without_result("error", "stand-in".into());
    let err = write_best(&exp, &paths, &best, &e).unwrap_err().to_string();
    assert!(err.contains("cannot be decoded"), "{err}");
    assert!(err.contains("generation 4 index 2"), "{err}");
    assert!(err.contains("got 3"), "{err}");
    assert!(!paths.best.exists(), "best.toml was written");

    // The right length is written, with the decoded magnetization.
    let best = BestRecord {
        x: vec![0.5; 18],
        ..best
    };
    write_best(&exp, &paths, &best, &e).unwrap();
    let text = std::fs::read_to_string(&paths.best).unwrap();
    assert!(text.contains("magnetization"), "{text}");
}
