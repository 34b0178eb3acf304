//! Run directories nothing can corrupt: one writer at a time, SIGTERM/SIGHUP handled like Ctrl-C,
//! resume that checks what it reads, no symbolic link followed, verify and report that refuse what
//! is not a run directory. Each test drives the real binary.

mod common;
use common::*;
use serde_json::Value;
use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

/// A robot run long enough to be caught running (about a second per generation).
fn long_run(out: &Path) -> Vec<String> {
    [
        "optimize",
        "-q",
        "--seed",
        "3",
        "--generations",
        "500",
        "--popsize",
        "4",
        "--workers",
        "2",
        "--set",
        "scenario.duration_s=0.005",
        "--out",
        s(out),
    ]
    .iter()
    .map(|x| x.to_string())
    .collect()
}

/// A quick test-function run.
fn quick_run<'a>(out: &'a Path, generations: &'a str) -> Vec<&'a str> {
    vec![
        "optimize",
        "-q",
        "--objective",
        "sphere:4",
        "--seed",
        "1",
        "--popsize",
        "4",
        "--generations",
        generations,
        "--out",
        s(out),
    ]
}

fn data_rows(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .map(|t| t.lines().skip(1).filter(|l| !l.trim().is_empty()).count())
        .unwrap_or(0)
}

fn spawn(cwd: &Path, args: &[String]) -> Child {
    cmd(cwd, &args.iter().map(String::as_str).collect::<Vec<_>>())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("magevo starts")
}

/// Waits until the run in `dir` has completed a generation.
fn wait_for_a_generation(child: &mut Child, dir: &Path) {
    let start = Instant::now();
    while data_rows(&dir.join("generations.csv")) < 1 {
        if let Some(st) = child.try_wait().unwrap() {
            panic!("the run ended ({st}) before it could be caught running");
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no generation in 2 minutes"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Sends the signals named (TERM, HUP, INT) to `pid`, in order, from one shell (microseconds
/// apart).
fn signal(pid: u32, names: &[&str]) {
    let script: Vec<String> = names.iter().map(|n| format!("kill -{n} {pid}")).collect();
    let st = std::process::Command::new("sh")
        .args(["-c", &script.join("; ")])
        .status()
        .expect("sh runs");
    assert!(st.success());
}

#[test]
fn issue_27_a_second_writer_is_refused_naming_the_holder_and_sigterm_stops_cleanly() {
    let d = tmp();
    let out = d.path().join("run");
    let mut child = spawn(d.path(), &long_run(&out));
    wait_for_a_generation(&mut child, &out);
    let pid = child.id().to_string();
    // The same command again, a resume, and a verify: each refused at once, naming the holder.
    let mut again = long_run(&out);
    again.push("--resume".into());
    for args in [
        long_run(&out),
        again,
        vec!["verify".into(), s(&out).into(), "--dim".into(), "2".into()],
    ] {
        let started = Instant::now();
        let err = run_err(
            d.path(),
            &args.iter().map(String::as_str).collect::<Vec<_>>(),
        );
        assert_contains_all(&err, &["in use by", &format!("pid {pid}"), "optimize"]);
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "not refused at once"
        );
    }
    assert!(
        child.try_wait().unwrap().is_none(),
        "the holder was disturbed"
    );
    // SIGTERM, as a batch system sends it: a clean, resumable stop with exit code 143.
    signal(child.id(), &["TERM"]);
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(143), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("SIGTERM"),
        "{}",
        text(&o)
    );
    let run = read_json(&out.join("run.json"));
    assert_eq!(run["status"], "interrupted", "{run:#}");
    assert_eq!(run["stop_reason"], "cancelled", "{run:#}");
    // Released cleanly: the lock names nobody, and the resume needs no flag.
    assert_eq!(
        std::fs::read_to_string(out.join("magevo.lock")).unwrap(),
        ""
    );
    let done = data_rows(&out.join("generations.csv"));
    let next = (done + 1).to_string();
    run_ok(
        d.path(),
        &[
            "optimize",
            "-q",
            "--out",
            s(&out),
            "--resume",
            "--generations",
            &next,
        ],
    );
    assert_eq!(data_rows(&out.join("generations.csv")), done + 1);
}

#[test]
fn issue_27_sighup_stops_like_ctrl_c() {
    let d = tmp();
    let out = d.path().join("run");
    let mut child = spawn(d.path(), &long_run(&out));
    wait_for_a_generation(&mut child, &out);
    signal(child.id(), &["HUP"]);
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(129), "{}", text(&o));
    let run = read_json(&out.join("run.json"));
    assert_eq!(run["status"], "interrupted", "{run:#}");
}

#[test]
fn issue_27_a_second_signal_aborts_and_leaves_a_resumable_directory() {
    let d = tmp();
    let out = d.path().join("run");
    let mut child = spawn(d.path(), &long_run(&out));
    wait_for_a_generation(&mut child, &out);
    // Two different signals do not merge into one pending signal, as two SIGTERMs could. Which
    // one the process handles first is the kernel's choice when both are pending at once (sent as
    // TERM then INT, a loaded machine handled INT first, and the test expecting TERM failed), so
    // the first one handled must set the exit code and the other one must abort.
    signal(child.id(), &["TERM", "INT"]);
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    let (code, second) = if err.contains("interrupted by SIGTERM") {
        (143, "second signal (SIGINT)")
    } else {
        (130, "second signal (SIGTERM)")
    };
    assert_eq!(o.status.code(), Some(code), "{}", text(&o));
    assert!(err.contains(second), "{}", text(&o));
    // Aborted: no stale lock is left, and the resume continues from the last checkpoint.
    assert_eq!(
        std::fs::read_to_string(out.join("magevo.lock")).unwrap(),
        ""
    );
    let cp = read_json(&out.join("checkpoint.json"));
    let done = cp["generations_done"].as_u64().unwrap();
    let next = (done + 1).to_string();
    run_ok(
        d.path(),
        &[
            "optimize",
            "-q",
            "--out",
            s(&out),
            "--resume",
            "--generations",
            &next,
        ],
    );
    assert_eq!(data_rows(&out.join("generations.csv")) as u64, done + 1);
    let run = read_json(&out.join("run.json"));
    assert_eq!(run["status"], "finished", "{run:#}");
}

#[test]
fn issue_27_a_planted_symlink_is_refused_and_nothing_outside_is_written() {
    let d = tmp();
    let out = d.path().join("run");
    run_ok(d.path(), &quick_run(&out, "2"));
    let outside = write(d.path(), "outside.txt", "precious\n");
    let log = out.join("evaluations.jsonl");
    std::fs::remove_file(&log).unwrap();
    std::os::unix::fs::symlink(&outside, &log).unwrap();
    let a = [
        "optimize",
        "-q",
        "--out",
        s(&out),
        "--resume",
        "--generations",
        "4",
    ];
    let err = run_err(d.path(), &a);
    assert_contains_all(&err, &["evaluations.jsonl", "symbolic link"]);
    assert_eq!(std::fs::read_to_string(&outside).unwrap(), "precious\n");
    // A linked subdirectory is refused too.
    std::fs::remove_file(&log).unwrap();
    std::fs::write(&log, "").unwrap();
    std::fs::create_dir(d.path().join("elsewhere")).unwrap();
    std::os::unix::fs::symlink(d.path().join("elsewhere"), out.join("gait")).unwrap();
    let err = run_err(d.path(), &["verify", s(&out)]);
    assert_contains_all(&err, &["gait", "symbolic link"]);
}

#[test]
fn issue_27_stray_temporaries_are_removed_on_start() {
    let d = tmp();
    let out = d.path().join("run");
    run_ok(d.path(), &quick_run(&out, "2"));
    let stray = write(&out, ".checkpoint.json.Ab3dE9.tmp", "half a checkpoint");
    let o = run_ok(d.path(), &["optimize", "-q", "--out", s(&out), "--resume"]);
    assert!(!stray.exists(), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("temporary"),
        "{}",
        text(&o)
    );
}

#[test]
fn issue_27_a_stale_lock_is_taken_over_only_with_the_flag() {
    let d = tmp();
    let out = d.path().join("run");
    run_ok(d.path(), &quick_run(&out, "2"));
    // What a run killed with kill -9 leaves: a lock file naming a process that is gone.
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap();
    write(
        &out,
        "magevo.lock",
        &format!("host={host}\npid=4000000000\njob=optimize\nsince_unix_s=1\n"),
    );
    let a = [
        "optimize",
        "-q",
        "--out",
        s(&out),
        "--resume",
        "--generations",
        "3",
    ];
    let err = run_err(d.path(), &a);
    assert_contains_all(
        &err,
        &[
            "stale lock",
            "pid 4000000000",
            "no longer running",
            "--take-over-lock",
        ],
    );
    assert_eq!(data_rows(&out.join("generations.csv")), 2);
    let mut with_flag = a.to_vec();
    with_flag.push("--take-over-lock");
    let o = run_ok(d.path(), &with_flag);
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("took over the stale lock"),
        "{}",
        text(&o)
    );
    assert_eq!(data_rows(&out.join("generations.csv")), 3);
}

#[test]
fn issue_27_an_edited_config_is_refused_naming_what_changed() {
    let d = tmp();
    let out = d.path().join("run");
    run_ok(d.path(), &quick_run(&out, "2"));
    check_config_edits_on_resume(d.path(), &out, 4, 8);
}

/// Rewrites the optimizer state inside checkpoint.json.
fn edit_solver(dir: &Path, edit: impl FnOnce(&mut Value)) {
    let p = dir.join("checkpoint.json");
    let mut cp = read_json(&p);
    let mut solver: Value = serde_json::from_str(cp["solver"].as_str().unwrap()).unwrap();
    edit(&mut solver);
    cp["solver"] = Value::String(solver.to_string());
    std::fs::write(&p, cp.to_string()).unwrap();
}

#[test]
fn issue_27_an_edited_checkpoint_is_refused_naming_the_broken_invariant() {
    let d = tmp();
    let out = d.path().join("run");
    run_ok(d.path(), &quick_run(&out, "2"));
    let before = std::fs::read_to_string(out.join("generations.csv")).unwrap();
    let a = [
        "optimize",
        "-q",
        "--out",
        s(&out),
        "--resume",
        "--generations",
        "4",
    ];
    edit_solver(&out, |v| v["CmaEs"]["sigma"] = (-0.5).into());
    assert_contains_all(&run_err(d.path(), &a), &["`sigma` = -0.5 must be > 0"]);
    edit_solver(&out, |v| {
        v["CmaEs"]["sigma"] = 0.5.into();
        v["CmaEs"]["mean"][1] = 1e308.into();
    });
    assert_contains_all(&run_err(d.path(), &a), &["`mean[1]`", "out of range"]);
    // Nothing was cut back or appended by the refused resumes.
    assert_eq!(
        before,
        std::fs::read_to_string(out.join("generations.csv")).unwrap()
    );
}

#[test]
fn issue_27_a_checkpoint_without_a_recorded_config_resumes_with_a_note() {
    let d = tmp();
    let out = d.path().join("run");
    run_ok(d.path(), &quick_run(&out, "2"));
    let p = out.join("checkpoint.json");
    let mut cp = read_json(&p);
    let m = cp.as_object_mut().unwrap();
    m.remove("config_hash");
    m.remove("config_resolved");
    std::fs::write(&p, cp.to_string()).unwrap();
    let o = run_ok(
        d.path(),
        &[
            "optimize",
            "-q",
            "--out",
            s(&out),
            "--resume",
            "--generations",
            "3",
        ],
    );
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("predates"),
        "{}",
        text(&o)
    );
    // From now on the configuration is recorded.
    assert!(read_json(&p)["config_hash"].is_string());
}

#[test]
fn issue_27_verify_refuses_what_is_not_a_run_directory() {
    let d = tmp();
    let empty = d.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    assert_contains_all(
        &run_err(d.path(), &["verify", s(&empty)]),
        &["not a run directory", "config.resolved.toml"],
    );
    let out = d.path().join("run");
    run_ok(d.path(), &quick_run(&out, "2"));
    std::fs::write(out.join("generations.csv"), "not,a\nheader\n").unwrap();
    let err = run_err(d.path(), &["verify", s(&out)]);
    assert!(err.contains("generations.csv"), "{err}");
    std::fs::remove_file(out.join("run.json")).unwrap();
    assert_contains_all(
        &run_err(d.path(), &["verify", s(&out)]),
        &["missing run.json"],
    );
    let missing = d.path().join("nowhere");
    assert_contains_all(
        &run_err(d.path(), &["verify", s(&missing)]),
        &["not a run directory"],
    );
}

#[test]
fn issue_27_report_draws_a_test_function_run_and_refuses_other_directories() {
    let d = tmp();
    let out = d.path().join("run");
    run_ok(d.path(), &quick_run(&out, "3"));
    let rep = d.path().join("report");
    run_ok(d.path(), &["report", s(&out), "--out", s(&rep)]);
    assert_nonempty(&rep.join("report.html"));
    let empty = d.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    assert_contains_all(
        &run_err(d.path(), &["report", s(&empty), "--out", s(&rep)]),
        &["not a run directory", "run.json"],
    );
}
