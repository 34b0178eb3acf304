//! `magevo simulate`: the built-in walker in 2D and 3D, its files (docs/model.md §7), the optional outputs
//! and the `--design` forms.

mod common;
use common::*;
use std::path::Path;

const SUMMARY_KEYS: [&str; 9] = [
    "fitness_mm",
    "distance_mm",
    "terminated_early",
    "termination_reason",
    "sim_time_s",
    "steps",
    "particles",
    "wall_s",
    "particle_steps_per_s",
];

fn check_summary(out: &Path, duration: f64) -> serde_json::Value {
    let s = read_json(&out.join("summary.json"));
    for k in SUMMARY_KEYS {
        assert!(s.get(k).is_some(), "summary.json lacks `{k}`: {s:#}");
    }
    assert!(s["fitness_mm"].as_f64().unwrap().is_finite(), "{s:#}");
    assert!(s["distance_mm"].as_f64().unwrap().is_finite(), "{s:#}");
    assert_eq!(s["terminated_early"], false, "{s:#}");
    assert_eq!(s["termination_reason"], "completed", "{s:#}");
    let t = s["sim_time_s"].as_f64().unwrap();
    let dt = s["dt_s"].as_f64().unwrap_or(7e-7);
    assert!(
        (t - duration).abs() <= dt * 1.01,
        "sim_time_s {t} vs duration {duration}: {s:#}"
    );
    assert!(s["steps"].as_u64().unwrap() > 0, "{s:#}");
    assert!(s["particles"].as_u64().unwrap() > 0, "{s:#}");
    assert!(s["wall_s"].as_f64().unwrap() > 0.0, "{s:#}");
    assert!(s["particle_steps_per_s"].as_f64().unwrap() > 0.0, "{s:#}");
    // A completed run scores its displacement.
    assert_eq!(s["fitness_mm"], s["distance_mm"], "{s:#}");
    s
}

fn check_trajectory(out: &Path, dim: usize, segments: usize) -> Csv {
    let traj = read_csv(&out.join("trajectory.csv"));
    assert_eq!(traj.header[0], "t_s");
    for i in 0..segments {
        traj.col(&format!("seg{i}_y_mm"));
        traj.col(&format!("seg{i}_z_mm"));
        if dim == 3 {
            traj.col(&format!("seg{i}_x_mm"));
        } else {
            assert!(
                !traj.header.contains(&format!("seg{i}_x_mm")),
                "2D trajectory has an x column: {:?}",
                traj.header
            );
        }
    }
    let expected_cols = 1 + segments * if dim == 3 { 3 } else { 2 };
    assert_eq!(traj.header.len(), expected_cols, "{:?}", traj.header);
    assert!(
        traj.rows.len() >= 2,
        "trajectory has {} rows",
        traj.rows.len()
    );
    let t = traj.f64s("t_s");
    assert_eq!(t[0], 0.0);
    assert!(t.windows(2).all(|w| w[1] > w[0]), "t_s not increasing");
    // Every value is a finite number; the strip starts in its placement box (docs/model.md §1).
    for c in &traj.header {
        assert!(traj.f64s(c).iter().all(|v| v.is_finite()), "column {c}");
    }
    let z0 = traj.f64s("seg4_z_mm")[0];
    assert!((1.7409..1.9259).contains(&z0), "initial centre z {z0}");
    let y0 = traj.f64s("seg0_y_mm")[0];
    assert!((3.8552..7.5552).contains(&y0), "initial segment 0 y {y0}");
    traj
}

#[test]
fn default_walker_2d() {
    let d = tmp();
    let out = d.path().join("sim2");
    let o = run_ok(d.path(), &sim2d("0.01", &["--quiet", "--out", s(&out)]));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("height rule"), "{stdout}");
    let sum = check_summary(&out, 0.01);
    assert_eq!(sum["dim"], 2);
    let traj = check_trajectory(&out, 2, 9);
    // Falling: the centre is lower at the end than at the start (it falls for ~30 ms).
    let z = traj.f64s("seg4_z_mm");
    assert!(z.last().unwrap() < &z[0], "the strip should fall: {z:?}");
}

#[test]
fn several_samplings_are_each_scored_and_averaged() {
    let d = tmp();
    let out = d.path().join("sim");
    let sets = ["--preset", "thesis-code", "--set", "fitness.samplings=3"];
    let mut args = sim2d("0.003", &sets);
    args.extend(["-q", "--out", s(&out)]);
    let o = run_ok(d.path(), &args);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("over 3 particle samplings"), "{stdout}");
    let sum = check_summary(&out, 0.003);
    let each: Vec<f64> = sum["sampling_fitness_mm"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(sum["samplings"], 3);
    // Sampling 0 is the simulation the files show; the others are different samples.
    assert_eq!(each[0], sum["fitness_mm"].as_f64().unwrap(), "{sum:#}");
    assert!(each[0] != each[1] && each[1] != each[2], "{sum:#}");
    let mean = sum["fitness_over_samplings_mm"].as_f64().unwrap();
    assert_eq!(mean, each.iter().sum::<f64>() / 3.0, "{sum:#}");
    assert_eq!(
        sum["sampling_termination_reasons"][2], "completed",
        "{sum:#}"
    );
    // With one sampling the summary has none of these keys.
    let one = d.path().join("one");
    let mut args = sim2d("0.003", &["--preset", "thesis-code"]);
    args.extend(["-q", "--out", s(&one)]);
    run_ok(d.path(), &args);
    let sum1 = read_json(&one.join("summary.json"));
    assert!(sum1.get("sampling_fitness_mm").is_none(), "{sum1:#}");
    assert_eq!(sum1["fitness_mm"], sum["fitness_mm"]);
}

#[test]
fn default_walker_3d() {
    let d = tmp();
    let out = d.path().join("sim3");
    run_ok(
        d.path(),
        &[
            "simulate",
            "--dim",
            "3",
            "--duration",
            "0.001",
            "--quiet",
            "--out",
            s(&out),
        ],
    );
    let sum = check_summary(&out, 0.001);
    assert_eq!(sum["dim"], 3);
    let traj = check_trajectory(&out, 3, 9);
    // The thesis walker is centred on a mirror plane of the grid, so a 3D run simulates half of
    // its 8 640 lattice particles and reports the whole body, its centre on the plane.
    assert_eq!(sum["particles"], 4320);
    let x0 = traj.f64s("seg4_x_mm")[0];
    assert!((x0 - 3.75).abs() < 1e-9, "initial centre x {x0}");
}

#[test]
fn simulate_defaults_to_3d() {
    let d = tmp();
    let out = d.path().join("sim");
    run_ok(
        d.path(),
        &["simulate", "--duration", "0.0005", "-q", "--out", s(&out)],
    );
    let sum = read_json(&out.join("summary.json"));
    assert_eq!(
        sum["dim"], 3,
        "docs/model.md §7: simulate runs in 3D by default"
    );
}

#[test]
fn animate_writes_a_gif() {
    let d = tmp();
    let out = d.path().join("anim");
    run_ok(
        d.path(),
        &sim2d("0.005", &["--animate", "1", "-q", "--out", s(&out)]),
    );
    let gif = out.join("animation.gif");
    assert_nonempty(&gif);
    let bytes = std::fs::read(&gif).unwrap();
    assert!(bytes.starts_with(b"GIF8"), "not a GIF: {:?}", &bytes[..6]);
}

#[test]
fn vtk_writes_vtu_files_and_a_pvd_listing_them() {
    let d = tmp();
    let out = d.path().join("vtk");
    run_ok(
        d.path(),
        &sim2d("0.005", &["--vtk", "1", "-q", "--out", s(&out)]),
    );
    let mut vtus = Vec::new();
    let mut pvds = Vec::new();
    let mut stack = vec![out.clone()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "vtu") {
                vtus.push(p);
            } else if p.extension().is_some_and(|x| x == "pvd") {
                pvds.push(p);
            }
        }
    }
    // A frame at t = 0 and every ms up to 5 ms.
    assert!(vtus.len() >= 5, "only {} .vtu files: {vtus:?}", vtus.len());
    assert_eq!(pvds.len(), 1, "{pvds:?}");
    let pvd = std::fs::read_to_string(&pvds[0]).unwrap();
    assert!(
        pvd.contains("<VTKFile") && pvd.contains("Collection"),
        "{pvd}"
    );
    for v in &vtus {
        let name = v.file_name().unwrap().to_str().unwrap();
        assert!(pvd.contains(name), "{name} not listed in the .pvd:\n{pvd}");
        let body = std::fs::read_to_string(v).unwrap();
        assert!(body.contains("UnstructuredGrid"), "{}", v.display());
    }
    // Every file the .pvd names exists.
    let base = pvds[0].parent().unwrap();
    for part in pvd.split("file=\"").skip(1) {
        let f = &part[..part.find('"').unwrap()];
        assert!(
            base.join(f).is_file(),
            "the .pvd names {f}, which is missing"
        );
    }
}

#[test]
fn field_plot_writes_field_csv_and_png() {
    let d = tmp();
    let out = d.path().join("field");
    run_ok(
        d.path(),
        &sim2d("0.001", &["--field-plot", "-q", "--out", s(&out)]),
    );
    let f = read_csv(&out.join("field.csv"));
    assert_eq!(f.header, ["t_s", "bx_mT", "by_mT", "bz_mT"]);
    assert!(f.rows.len() > 100);
    let png = std::fs::read(out.join("field.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"), "field.png is not a PNG");
    // The thesis text's smooth sawtooth: |B| = 8 s mT, at most 8 mT.
    let by = f.f64s("by_mT");
    let bz = f.f64s("bz_mT");
    let peak = by
        .iter()
        .zip(&bz)
        .map(|(y, z)| (y * y + z * z).sqrt())
        .fold(0.0, f64::max);
    assert!(peak > 7.9 && peak <= 8.0 + 1e-9, "peak {peak}");
}

#[test]
fn design_human_and_vector_forms() {
    let d = tmp();
    let human: Vec<String> = [
        [0.707, 0.707],
        [0.0, 1.0],
        [-0.707, 0.707],
        [-1.0, 0.0],
        [-0.707, -0.707],
        [0.0, -1.0],
        [0.707, -0.707],
        [1.0, 0.0],
        [0.707, 0.707],
    ]
    .iter()
    .flatten()
    .map(|v| v.to_string())
    .collect();
    let vec_arg = human.join(",");
    let args = |out: &Path, design: &str| -> Vec<String> {
        [
            "simulate",
            "--dim",
            "2",
            "--duration",
            "0.005",
            "-q",
            "--design",
            design,
            "--out",
            s(out),
        ]
        .iter()
        .map(|x| x.to_string())
        .collect()
    };
    let oh = d.path().join("human");
    let ov = d.path().join("vector");
    let a: Vec<String> = args(&oh, "human");
    run_ok(d.path(), &a.iter().map(String::as_str).collect::<Vec<_>>());
    let a: Vec<String> = args(&ov, &vec_arg);
    run_ok(d.path(), &a.iter().map(String::as_str).collect::<Vec<_>>());
    let sh = read_json(&oh.join("summary.json"));
    let sv = read_json(&ov.join("summary.json"));
    assert_eq!(sh["design"], "human");
    // The human design as a vector is the same robot: the same result to the last bit
    // (lattice sampling is deterministic).
    assert_eq!(sh["magnetization"], sv["magnetization"]);
    assert_eq!(sh["fitness_mm"], sv["fitness_mm"]);
    assert_eq!(
        std::fs::read_to_string(oh.join("trajectory.csv")).unwrap(),
        std::fs::read_to_string(ov.join("trajectory.csv")).unwrap()
    );
    // A different design is a different robot.
    let ou = d.path().join("up");
    let up = ["0,1"; 9].join(",");
    let a: Vec<String> = args(&ou, &up);
    run_ok(d.path(), &a.iter().map(String::as_str).collect::<Vec<_>>());
    let su = read_json(&ou.join("summary.json"));
    assert_eq!(su["magnetization"][3], serde_json::json!([0.0, 1.0]));
}

#[test]
fn design_vector_of_wrong_length_is_a_clear_error() {
    let d = tmp();
    for bad in ["0.1,0.2,0.3", &vec!["0.5"; 19].join(",")] {
        let err = run_err(
            d.path(),
            &sim2d(
                "0.001",
                &["-q", "--design", bad, "--out", s(&d.path().join("x"))],
            ),
        );
        assert!(err.contains("--design"), "{err}");
        assert!(
            err.contains("18"),
            "the message should say 18 values are needed: {err}"
        );
    }
    let err = run_err(
        d.path(),
        &sim2d(
            "0.001",
            &[
                "-q",
                "--design",
                "no-such-file.toml",
                "--out",
                s(&d.path().join("x")),
            ],
        ),
    );
    assert!(
        err.contains("no-such-file.toml") || err.contains("design"),
        "{err}"
    );
}

/// Bug: `--design v1,v2,...` whose first value is negative is refused by the argument parser
/// ("unexpected argument '-0' found"), because clap takes `-0.5,...` for a flag. Only
/// `--design=-0.5,...` works. Half of all designs start with a negative y component.
#[test]
fn issue_design_vector_starting_with_a_negative_value() {
    let d = tmp();
    let v = ["-0.5,0.5"; 9].join(",");
    let out = d.path().join("neg");
    run_ok(
        d.path(),
        &sim2d("0.001", &["-q", "--design", &v, "--out", s(&out)]),
    );
    let sum = read_json(&out.join("summary.json"));
    assert_eq!(sum["magnetization"][0], serde_json::json!([-0.5, 0.5]));
}

#[test]
fn design_vector_starting_with_a_negative_value_with_equals() {
    // The form that works today.
    let d = tmp();
    let v = format!("--design={}", ["-0.5,0.5"; 9].join(","));
    let out = d.path().join("neg");
    run_ok(d.path(), &sim2d("0.001", &["-q", &v, "--out", s(&out)]));
    let sum = read_json(&out.join("summary.json"));
    assert_eq!(sum["magnetization"][0], serde_json::json!([-0.5, 0.5]));
    assert_eq!(sum["design"], "vector");
}

#[test]
fn frame_interval_of_zero_is_refused() {
    let d = tmp();
    let err = run_err(
        d.path(),
        &sim2d(
            "0.001",
            &["--animate", "0", "-q", "--out", s(&d.path().join("o"))],
        ),
    );
    assert!(err.contains("> 0"), "{err}");
}

#[test]
fn bad_design_file_names_the_file_and_the_key() {
    let d = tmp();
    let f = write(
        d.path(),
        "bad_design.toml",
        "encoding = \"components\"\nvector = [1.0]\nmagnetisation = [[0.0, 1.0]]\n",
    );
    let err = run_err(
        d.path(),
        &sim2d(
            "0.001",
            &["-q", "--design", s(&f), "--out", s(&d.path().join("o"))],
        ),
    );
    assert_contains_all(&err, &["bad_design.toml", "magnetization"]);
    // A design file for another number of segments.
    let f = write(
        d.path(),
        "three.toml",
        "encoding = \"components\"\nvector = [0.0, 1.0, 0.0, 1.0, 0.0, 1.0]\nmagnetization = [[0.0, 1.0], [0.0, 1.0], [0.0, 1.0]]\n",
    );
    let err = run_err(
        d.path(),
        &sim2d(
            "0.001",
            &["-q", "--design", s(&f), "--out", s(&d.path().join("o"))],
        ),
    );
    assert_contains_all(&err, &["three.toml", "magnetization", "9"]);
}
