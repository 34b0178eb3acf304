"""The package's API against the CLI: same results, same files, same messages."""

import json
import pickle
import re
import subprocess
import threading
import time

import numpy as np
import pytest

import magevo
import shutil

from runs import ROBOT, VERIFY, assert_same_run, normalized_verify, pym

SHORT = dict(dim=2, duration=0.01)


def test_simulate_returns_summary_and_numpy_trajectory():
    r = magevo.simulate(**SHORT)
    for k in ["fitness_mm", "distance_mm", "terminated_early", "termination_reason", "sim_time_s",
              "steps", "particles", "wall_s", "particle_steps_per_s"]:
        assert k in r.summary
    assert r.summary["dim"] == 2
    assert isinstance(r.t_s, np.ndarray) and r.t_s.ndim == 1 and len(r.t_s) > 2
    assert r.segments_mm.shape == (len(r.t_s), 9, 3)
    assert np.all(np.isfinite(r.segments_mm))
    assert set(r.trajectory) >= {"t_s", "seg0_y_mm", "seg8_z_mm"}
    assert r.fitness_mm == r.summary["fitness_mm"]


def test_simulate_files_match_cli(cli, tmp_path):
    subprocess.run([cli, "simulate", "--dim", "2", "--duration", "0.01", "--design", "human",
                    "--quiet", "--out", str(tmp_path / "cli")], check=True, capture_output=True)
    r = magevo.simulate(design="human", out=tmp_path / "py", **SHORT)
    assert (tmp_path / "cli/trajectory.csv").read_text() == (tmp_path / "py/trajectory.csv").read_text()
    a = json.loads((tmp_path / "cli/summary.json").read_text())
    b = json.loads((tmp_path / "py/summary.json").read_text())
    for d in (a, b):
        d.pop("wall_s")
        d.pop("particle_steps_per_s")
    assert a == b
    assert r.summary["fitness_mm"] == a["fitness_mm"]


def test_simulate_scores_several_samplings_as_the_cli(cli, tmp_path):
    # With and without an output folder, the summary has each sampling's score and their mean.
    subprocess.run([cli, "simulate", "--dim", "2", "--duration", "0.01", "--preset", "thesis-code",
                    "--set", "fitness.samplings=3", "--quiet", "--out", str(tmp_path / "cli")],
                   check=True, capture_output=True)
    a = json.loads((tmp_path / "cli/summary.json").read_text())
    kw = dict(preset="thesis-code", fitness__samplings=3, **SHORT)
    for r in (magevo.simulate(**kw), magevo.simulate(out=tmp_path / "py", **kw)):
        assert r.summary["sampling_fitness_mm"] == a["sampling_fitness_mm"]
        assert r.summary["fitness_over_samplings_mm"] == a["fitness_over_samplings_mm"]
        assert len(a["sampling_fitness_mm"]) == 3
    # An evaluation as a run scores it carries each sampling's fitness, as the run's records do.
    exp = magevo.load_experiment(preset="thesis-code", scenario__duration_s=0.01,
                                 scenario__fitness__samplings=3)
    e = magevo.evaluate(exp, "human")
    assert e.sampling_fitness_mm == a["sampling_fitness_mm"]
    assert e.fitness == a["fitness_over_samplings_mm"]
    assert magevo.evaluate(magevo.load_experiment(scenario__duration_s=0.01), "human").sampling_fitness_mm == []


def test_simulate_overrides_and_designs():
    human = magevo.simulate(design="human", **SHORT)
    same = magevo.simulate(design=np.asarray(magevo.human_design()), **SHORT)
    assert same.summary["fitness_mm"] == human.summary["fitness_mm"]
    other = magevo.simulate(design="human", field__program="thesis", field__frequency_hz=5, **SHORT)
    assert other.summary["fitness_mm"] != human.summary["fitness_mm"]
    sc = magevo.load_scenario(dim=2, duration_s=0.01)
    assert magevo.simulate(sc, "human").summary["fitness_mm"] == human.summary["fitness_mm"]


def _cli_error(cli, args):
    r = subprocess.run([cli, *args], capture_output=True, text=True)
    assert r.returncode == 1
    line = r.stderr.strip().splitlines()[-1]
    assert line.startswith("error: ")
    return line[len("error: "):]


def test_errors_carry_the_cli_messages(cli, tmp_path):
    msg = _cli_error(cli, ["simulate", "--dim", "2", "--design", "1,2", "--out", str(tmp_path / "s")])
    with pytest.raises(magevo.MagevoError) as e:
        magevo.simulate(design="1,2", dim=2)
    assert str(e.value) == msg

    msg = _cli_error(cli, ["optimize", "--popsize", "1", "--out", str(tmp_path / "o")])
    with pytest.raises(magevo.MagevoError) as e:
        magevo.load_experiment(popsize=1)
    assert str(e.value) == msg
    r = pym(["optimize", "--popsize", "1", "--out", str(tmp_path / "o")], check=False)
    assert r.returncode == 1 and r.stderr.strip().splitlines()[-1] == f"error: {msg}"

    bad = tmp_path / "bad.toml"
    bad.write_text("[scenario]\ndim = 4\n")
    msg = _cli_error(cli, ["optimize", str(bad), "--out", str(tmp_path / "o2")])
    with pytest.raises(magevo.MagevoError) as e:
        magevo.load_experiment(bad)
    assert str(e.value) == msg

    # An error inside the run carries the CLI's "run DIR: " context.
    run = tmp_path / "r"
    subprocess.run([cli, "optimize", "--objective", "sphere:3", "--generations", "1", "--quiet",
                    "--out", str(run)], check=True, capture_output=True)
    msg = _cli_error(cli, ["optimize", "--objective", "sphere:3", "--out", str(run)])
    with pytest.raises(magevo.MagevoError) as e:
        magevo.optimize(None, run, objective="sphere:3")
    assert str(e.value) == msg


def test_local_run_matches_cli_run(cli, tmp_path):
    args = ["optimize", *ROBOT, "--generations", "2", "--workers", "2"]
    subprocess.run([cli, *args, "--quiet", "--out", str(tmp_path / "cli")], check=True, capture_output=True)
    pym([*args, "--quiet", "--out", str(tmp_path / "py")])
    assert_same_run(tmp_path / "cli", tmp_path / "py")


def test_verify_matches_cli_verify(cli, tmp_path):
    run = tmp_path / "cli"
    subprocess.run([cli, "optimize", *ROBOT, "--generations", "2", "--quiet", "--out", str(run)],
                   check=True, capture_output=True)
    shutil.copytree(run, tmp_path / "py")
    out = subprocess.run([cli, "verify", str(run), *VERIFY, "-q"], check=True, capture_output=True,
                         text=True).stdout
    table = magevo.verify(tmp_path / "py", dim=2, top=2, duration=0.01)
    assert table == out.replace(str(run), str(tmp_path / "py"))
    a, b = normalized_verify(run), normalized_verify(tmp_path / "py")
    a["verify.json"]["run_dir"] = b["verify.json"]["run_dir"]
    assert a == b
    with pytest.raises(magevo.MagevoError, match="nope"):
        magevo.verify(tmp_path / "nope")
    # A run without confirmations has nothing to rank by them; a rank that is none is named.
    with pytest.raises(magevo.MagevoError, match="no confirmed design"):
        magevo.verify(tmp_path / "py", dim=2, top=1, duration=0.01, rank="confirmed")
    with pytest.raises(magevo.MagevoError, match="unknown rank \"best\": search or confirmed"):
        magevo.verify(tmp_path / "py", dim=2, top=1, duration=0.01, rank="best")


def test_simulate_and_report_subcommands_match_the_cli(cli, tmp_path):
    args = ["simulate", "--dim", "2", "--duration", "0.01", "--design", "human"]
    c = subprocess.run([cli, *args, "-q", "--out", str(tmp_path / "c")], check=True,
                       capture_output=True, text=True)
    p = pym([*args, "--out", str(tmp_path / "p")])
    # The wall time and the rate differ from run to run: compare each line without them.
    strip = lambda out: [re.sub(r"[0-9.]+ s wall.*$", "", l) for l in out.splitlines()
                         if not l.startswith("wrote")]
    assert strip(p.stdout) == strip(c.stdout)
    a, b = (json.loads((tmp_path / d / "summary.json").read_text()) for d in ("c", "p"))
    for d in (a, b):
        d.pop("wall_s"), d.pop("particle_steps_per_s")
    assert a == b
    assert (tmp_path / "c" / "scenario.resolved.toml").read_text() == \
        (tmp_path / "p" / "scenario.resolved.toml").read_text()
    run = tmp_path / "run"
    subprocess.run([cli, "optimize", *ROBOT, "--generations", "2", "--quiet", "--out", str(run)],
                   check=True, capture_output=True)
    c = subprocess.run([cli, "report", str(run), "--out", str(tmp_path / "rc")], check=True,
                       capture_output=True, text=True)
    p = pym(["report", str(run), "--out", str(tmp_path / "rp")])
    assert p.stdout == c.stdout.replace(str(tmp_path / "rc"), str(tmp_path / "rp"))
    assert (tmp_path / "rc" / "summary.md").read_text() == (tmp_path / "rp" / "summary.md").read_text()
    r = magevo.report(run, tmp_path / "rp2")
    assert r["html"] == tmp_path / "rp2" / "report.html" and r["figures"]
    e = pym(["report", str(tmp_path / "nope")], check=False)
    assert e.returncode == 1 and "nope" in e.stderr


def test_evaluate_scores_as_the_run_does(tmp_path):
    s = magevo.optimize(None, tmp_path / "run", generations=1, popsize=4, seed=3,
                        sets=["scenario.duration_s=0.01"])
    assert s["generations"] == 1 and s["stop"] == "generations"
    exp = magevo.Experiment.of_run(tmp_path / "run")
    rec = json.loads((tmp_path / "run/evaluations.jsonl").read_text().splitlines()[2])
    e = magevo.evaluate(exp, rec["design"])
    assert e.fitness == rec["fitness_mm"] and e.reason == rec["termination_reason"]
    assert e.t_s is not None and e.segments_mm.shape[1:] == (9, 3)
    many = magevo.evaluate_many(exp, [rec["design"]] * 2, workers=2)
    assert [m.fitness for m in many] == [rec["fitness_mm"]] * 2
    human = magevo.evaluate(exp, "human")
    assert human.fitness == json.loads((tmp_path / "run/run.json").read_text())["human_mm"]
    # The description a cluster executor sends names the problem and carries its scenario.
    desc = json.loads(magevo.load_experiment(scenario__duration_s=0.01).problem_description())
    assert desc["problem"] == "robot" and "frequency_hz" in desc["scenario"]


def test_cmaes_ask_tell_converges_and_pickles():
    es = magevo.CMAES([3.0] * 4, 1.0, seed=5)
    for _ in range(10):
        X = es.ask()
        assert X.shape == (es.ask().shape[0], 4)
        es.tell(X, [float(np.sum(x ** 2)) for x in X])
    clone = pickle.loads(pickle.dumps(es))
    assert np.array_equal(clone.ask(), es.ask())
    while not es.stop():
        X = es.ask()
        es.tell([float(np.sum(x ** 2)) for x in X])
    assert es.best[1] < 1e-8
    assert "tolfun" in es.stop() or es.stop()
    with pytest.raises(magevo.MagevoError):
        es2 = magevo.CMAES([3.0] * 4, 1.0)
        es2.tell(np.zeros((2, 4)), [1.0, 2.0])


def test_ga_and_restarts():
    ga = magevo.GA(3, bounds=([-5] * 3, [5] * 3), seed=2, population=20)
    ga.optimize(lambda x: float(np.sum(x ** 2)), max_generations=30)
    assert ga.best[1] < 0.5
    ip = magevo.CMAES([3.0] * 3, 1.0, restart={"strategy": "ipop", "max_restarts": 2})
    ip.optimize(lambda x: float(np.sum(x ** 2)), max_generations=20)
    assert ip.generation == 20


def test_solver_from_experiment_is_the_runs_optimizer(tmp_path):
    exp = magevo.load_experiment(objective="sphere:4", generations=3, popsize=6, seed=9)
    magevo.optimize(exp, tmp_path / "run")
    lines = [json.loads(l) for l in (tmp_path / "run/evaluations.jsonl").read_text().splitlines()]
    es = magevo.Solver.from_experiment(exp)
    for g in range(3):
        X = es.ask()
        run_x = [l["design"] for l in lines if l["generation"] == g]
        assert np.array_equal(X, np.asarray(run_x))
        f = [magevo.evaluate(exp, x).fitness for x in X]
        assert f == [l["fitness_mm"] for l in lines if l["generation"] == g]
        es.tell(X, f)


def test_files_round_trip(tmp_path):
    exp = magevo.load_experiment(popsize=6, seed=4, scenario__duration_s=0.5)
    exp.save(tmp_path / "e.toml")
    again = magevo.Experiment.load_resolved(tmp_path / "e.toml")
    assert again.to_toml() == exp.to_toml()
    sc = magevo.load_scenario(dim=2, field__program="thesis", field__frequency_hz=3)
    sc.save(tmp_path / "s.toml")
    assert magevo.load_scenario(tmp_path / "s.toml").to_toml() == sc.to_toml()
    d = magevo.Design(encoding="components", vector=[0.5] * 18,
                      magnetization=[[0.5, 0.5]] * 9, fitness_mm=1.25, source="test")
    magevo.write_design(tmp_path / "d.toml", d)
    assert magevo.read_design(tmp_path / "d.toml") == d
    r = magevo.simulate(design=tmp_path / "d.toml", **SHORT)
    assert r.summary["design"] == str(tmp_path / "d.toml")
    # A design with searched keys carries their values; simulate applies them under its overrides.
    hz = magevo.Design(encoding="components", vector=[0.5] * 19, magnetization=[[0.5, 0.5]] * 9,
                       settings={"field.frequency_hz": 15.0})
    magevo.write_design(tmp_path / "hz.toml", hz)
    assert magevo.read_design(tmp_path / "hz.toml") == hz
    at15 = magevo.simulate(design=tmp_path / "hz.toml", **SHORT).summary["fitness_mm"]
    assert magevo.simulate(design=hz, **SHORT).summary["fitness_mm"] == at15
    assert magevo.simulate(design=d, field__frequency_hz=15.0, **SHORT).summary["fitness_mm"] == at15
    assert magevo.simulate(design=hz, field__frequency_hz=10.0, **SHORT).summary["fitness_mm"] == \
        r.summary["fitness_mm"]
    (tmp_path / "bad.toml").write_text('encoding = "components"\nvector = [1]\nmagnetization = 3\n')
    with pytest.raises(magevo.MagevoError, match="bad.toml"):
        magevo.read_design(tmp_path / "bad.toml")


def test_long_calls_release_the_gil():
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(1)
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    start = time.perf_counter()
    magevo.simulate(dim=2, duration=0.02)
    elapsed = time.perf_counter() - start
    stop.set()
    t.join()
    # Held GIL: the counter would barely move while the simulation runs.
    assert len(ticks) > 0.3 * elapsed / 0.0012
