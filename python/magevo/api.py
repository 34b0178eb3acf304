"""The functions of the package: thin wrappers over the compiled core (`magevo._core`).

Nothing is re-implemented here: layering, validation, simulation, evaluation, file formats and the
optimization loop are the Rust code the `magevo` CLI runs. This module only converts Python values
(keyword overrides, numpy arrays, dataclasses) to and from what the core takes.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Optional, Sequence, Union

import numpy as np

from . import _core
from ._core import Experiment, MagevoError, Scenario

PathLike = Union[str, "os.PathLike[str]"]

__all__ = [
    "Design",
    "Evaluation",
    "SimulationResult",
    "evaluate",
    "evaluate_many",
    "load_experiment",
    "load_scenario",
    "optimize",
    "read_design",
    "report",
    "simulate",
    "verify",
    "toml_value",
    "write_design",
]


# -------------------------------------------------------------------------------------------------
# Overrides
# -------------------------------------------------------------------------------------------------


def toml_value(v: Any) -> str:
    """A Python value as the TOML text of a `--set key=value` right-hand side."""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if math.isnan(f):
            return "nan"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return repr(f)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, os.PathLike):
        return json.dumps(os.fspath(v))
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} as a TOML value")


def _sets(sets: Optional[Iterable[str]], overrides: dict) -> list:
    """`--set` strings: the raw ones first, then keyword overrides (`a__b=1` is `a.b=1`)."""
    out = [str(s) for s in (sets or [])]
    for k, v in overrides.items():
        out.append(f"{k.replace('__', '.')}={toml_value(v)}")
    return out


def _path(p: Optional[PathLike]) -> Optional[str]:
    return None if p is None else os.fspath(p)


# -------------------------------------------------------------------------------------------------
# Scenarios, experiments, designs
# -------------------------------------------------------------------------------------------------


def load_scenario(
    path: Optional[PathLike] = None,
    *,
    preset: Optional[str] = None,
    sets: Optional[Iterable[str]] = None,
    **overrides: Any,
) -> Scenario:
    """Loads a scenario file (None: the built-in walker) as `magevo simulate` does: the preset,
    then the file, then the overrides (`sets` strings and keywords; `field__frequency_hz=5` is
    `--set field.frequency_hz=5`). `scenario.save(path)` writes it back, fully resolved."""
    return Scenario.load(_path(path), preset, _sets(sets, overrides))


def load_experiment(
    path: Optional[PathLike] = None,
    *,
    preset: Optional[str] = None,
    algorithm: Optional[str] = None,
    seed: Optional[int] = None,
    generations: Optional[int] = None,
    popsize: Optional[int] = None,
    objective: Optional[str] = None,
    target: Optional[float] = None,
    workers: Optional[int] = None,
    sets: Optional[Iterable[str]] = None,
    **overrides: Any,
) -> Experiment:
    """Loads an experiment file (None: the built-in thesis study) as `magevo optimize` does, with
    the same flags and overrides (`scenario__duration_s=0.5` is `--set scenario.duration_s=0.5`).
    `experiment.save(path)` writes its `config.resolved.toml`; `Experiment.load_resolved(path)`
    reads one back."""
    return Experiment.load(
        _path(path),
        preset,
        algorithm,
        seed,
        generations,
        popsize,
        objective,
        target,
        workers,
        _sets(sets, overrides),
    )


def _experiment(experiment: Union[None, PathLike, Experiment], kw: dict) -> Experiment:
    if isinstance(experiment, Experiment):
        if kw:
            raise TypeError("overrides apply when loading; pass a path or None, not an Experiment")
        return experiment
    return load_experiment(experiment, **kw)


@dataclass
class Design:
    """A design file (`best.toml`; what `magevo simulate --design FILE` accepts)."""

    encoding: str
    vector: list
    magnetization: list
    fitness_mm: Optional[float] = None
    source: Optional[str] = None
    # The values of the scenario keys searched with the magnetization (`search_keys`), e.g.
    # {"field.frequency_hz": 19.2}; `simulate` applies them under its own overrides.
    settings: dict = field(default_factory=dict)

    @classmethod
    def from_json(cls, text: str) -> "Design":
        d = json.loads(text)
        return cls(
            encoding=d["encoding"],
            vector=list(d["vector"]),
            magnetization=[list(m) for m in d["magnetization"]],
            fitness_mm=d.get("fitness_mm"),
            source=d.get("source"),
            settings={k: float(v) for k, v in d.get("settings", {}).items()},
        )

    def to_json(self) -> str:
        return json.dumps(
            {
                "fitness_mm": None if self.fitness_mm is None else float(self.fitness_mm),
                "encoding": self.encoding,
                "vector": [float(v) for v in self.vector],
                "magnetization": [[float(a), float(b)] for a, b in self.magnetization],
                "source": self.source,
                "settings": {k: float(v) for k, v in self.settings.items()},
            }
        )


def read_design(path: PathLike) -> Design:
    """Reads a design file (errors name the file, line and key, as the CLI's do)."""
    return Design.from_json(_core.read_design(os.fspath(path)))


def write_design(path: PathLike, design: Design) -> None:
    """Writes a design file in the CLI's format (atomically)."""
    _core.write_design(os.fspath(path), design.to_json())


# -------------------------------------------------------------------------------------------------
# Simulation
# -------------------------------------------------------------------------------------------------


def _trajectory_arrays(segments: int, data: Optional[bytes]):
    if data is None:
        return None, None
    a = np.frombuffer(data, dtype="<f8").reshape(-1, 1 + 3 * segments).astype(np.float64)
    return a[:, 0].copy(), a[:, 1:].reshape(-1, segments, 3).copy()


@dataclass
class SimulationResult:
    """What `simulate` returns: `summary` (the keys of summary.json), `t_s` (n,) and
    `segments_mm` (n, segments, 3: x, y, z; x = 0 in 2D) of the segment trajectory, and, when
    `out` was given, the files written and notes."""

    summary: dict
    t_s: np.ndarray
    segments_mm: np.ndarray
    files: list = field(default_factory=list)
    notes: list = field(default_factory=list)

    @property
    def fitness_mm(self) -> float:
        return self.summary["fitness_mm"]

    @property
    def trajectory(self) -> dict:
        """The trajectory by the column names of trajectory.csv (`t_s`, `seg{i}_y_mm`, ...)."""
        cols = {"t_s": self.t_s}
        dim = self.summary.get("dim", 3)
        for i in range(self.segments_mm.shape[1]):
            if dim == 3:
                cols[f"seg{i}_x_mm"] = self.segments_mm[:, i, 0]
            cols[f"seg{i}_y_mm"] = self.segments_mm[:, i, 1]
            cols[f"seg{i}_z_mm"] = self.segments_mm[:, i, 2]
        return cols


DesignArg = Union[None, str, "os.PathLike[str]", Design, Sequence[float], np.ndarray]


def _design_kwargs(design: DesignArg) -> dict:
    """The design as `_core.simulate` takes it: a `--design` argument, or a `Design`'s values."""
    if design is None:
        return {}
    if isinstance(design, Design):
        return dict(
            design_magnetization=[tuple(map(float, m)) for m in design.magnetization],
            design_settings=[(k, float(v)) for k, v in design.settings.items()],
        )
    if isinstance(design, os.PathLike):
        design = os.fspath(design)
    if isinstance(design, str):
        return dict(design=design)
    return dict(design=_numbers(design))


def _numbers(v) -> str:
    return ",".join(repr(float(x)) for x in np.asarray(v, dtype=np.float64).ravel())


def simulate(
    scenario: Union[None, PathLike, Scenario] = None,
    design: DesignArg = None,
    *,
    preset: Optional[str] = None,
    dim: Optional[int] = None,
    duration: Optional[float] = None,
    out: Optional[PathLike] = None,
    animate: Optional[float] = None,
    vtk: Optional[float] = None,
    field_plot: bool = False,
    sets: Optional[Iterable[str]] = None,
    **overrides: Any,
) -> SimulationResult:
    """Runs one robot, as `magevo simulate` does (3D unless `dim=2`).

    `scenario`: a scenario file, a `Scenario`, or None (the built-in walker). `design`: None (the
    scenario's own), "human", a design file, a `Design`, comma-separated values, or a sequence /
    array of 2 values per segment (y, z). Overrides: `duration=`, `dim=`, `sets=[...]` and keywords
    (`field__frequency_hz=5`). With `out`, writes summary.json and trajectory.csv there (and
    animation.gif every `animate` ms, VTK files every `vtk` ms, the field plot) exactly as the CLI.
    The GIL is released while it runs; Ctrl-C stops it."""
    # The layers (the design's searched keys under `dim`, `duration` and the overrides), the
    # design and the frame intervals are resolved by the core, as for `magevo simulate`.
    summary, segments, traj, files, notes = _core.simulate(
        scenario=scenario if isinstance(scenario, Scenario) else None,
        scenario_file=None if isinstance(scenario, Scenario) else _path(scenario),
        preset=preset,
        dim=None if dim is None else int(dim),
        duration_s=None if duration is None else float(duration),
        sets=_sets(sets, overrides),
        out=_path(out),
        animate_ms=None if animate is None else float(animate),
        vtk_ms=None if vtk is None else float(vtk),
        field_plot=field_plot,
        **_design_kwargs(design),
    )
    t_s, seg = _trajectory_arrays(segments, traj)
    return SimulationResult(json.loads(summary), t_s, seg, files, notes)


# -------------------------------------------------------------------------------------------------
# Evaluation
# -------------------------------------------------------------------------------------------------


@dataclass
class Evaluation:
    """One design's evaluation, as a run records it. `fitness` is in the problem's own sense (mm
    walked, higher is better, for a robot; f, lower is better, for a test function); failures carry
    their penalty and `error`. `sampling_fitness_mm` is each particle sampling's fitness when the
    scenario scores a design over several (`fitness.samplings` > 1), empty otherwise;
    `perturbation_fitness_mm` each perturbed copy's when it is scored robustly (`fitness.robust`)."""

    fitness: float
    distance_mm: float
    reason: str
    terminated_early: bool
    error: Optional[str]
    wall_s: float
    t_s: Optional[np.ndarray] = None
    segments_mm: Optional[np.ndarray] = None
    sampling_fitness_mm: list = field(default_factory=list)
    perturbation_fitness_mm: list = field(default_factory=list)

    @property
    def failed(self) -> bool:
        return self.error is not None or self.reason in ("simulation-failed", "timeout", "error")

    @classmethod
    def from_wire(cls, t) -> "Evaluation":
        fitness, distance, reason, early, error, wall, segments, traj, samplings, perturbations = t
        t_s, seg = _trajectory_arrays(segments, traj)
        return cls(
            fitness, distance, reason, early, error, wall, t_s, seg, list(samplings),
            list(perturbations),
        )


def evaluate(
    experiment: Union[None, PathLike, Experiment] = None,
    x: Union[str, Sequence[float], np.ndarray, None] = None,
    **load: Any,
) -> Evaluation:
    """Evaluates one design vector `x` (in the experiment's encoding) as an optimization run
    would: the fitness with its penalties, the termination reason, the trajectory. `x="human"`
    evaluates the human design. `experiment`: an `Experiment`, an experiment file or None (the
    built-in study, in 2D); other keywords are `load_experiment`'s. The GIL is released."""
    exp = _experiment(experiment, load)
    if isinstance(x, str) and x == "human":
        return Evaluation.from_wire(exp.evaluate_human())
    if x is None:
        raise TypeError("evaluate needs a design vector x (or x='human')")
    return Evaluation.from_wire(exp.evaluate([float(v) for v in np.asarray(x, dtype=float).ravel()]))


def evaluate_many(
    experiment: Union[None, PathLike, Experiment],
    xs: Union[Sequence[Sequence[float]], np.ndarray],
    *,
    workers: int = 0,
    **load: Any,
) -> list:
    """Evaluates many vectors in parallel on the local executor (`workers` threads, 0 = one per
    core), results in the order of `xs`."""
    exp = _experiment(experiment, load)
    rows = [[float(v) for v in np.asarray(x, dtype=float).ravel()] for x in xs]
    return [Evaluation.from_wire(t) for t in exp.evaluate_many(rows, workers)]


# -------------------------------------------------------------------------------------------------
# Optimization runs
# -------------------------------------------------------------------------------------------------


def optimize(
    experiment: Union[None, PathLike, Experiment] = None,
    out: PathLike = "out/optimize",
    *,
    executor: str = "local",
    address: Optional[str] = None,
    resume: bool = False,
    workers: Optional[int] = None,
    max_wall: Optional[float] = None,
    max_retries: int = 3,
    progress: Optional[Callable[[str, Any], None]] = None,
    **load: Any,
) -> dict:
    """Runs (or, with `resume=True`, continues) one optimization into the run directory `out`,
    exactly as `magevo optimize` does: the same files, checkpoint and results.

    `executor="local"` evaluates on threads of this process (`workers`, default the experiment's);
    `executor="ray"` sends each generation's evaluations to a Ray cluster as tasks of one CPU each
    (`address`: the cluster, default a local one; `max_retries`: per task, for dead workers).
    On resume the run's own config.resolved.toml is used (only `generations=` may change).
    `progress(event, data)` is called with ("start", ...) and ("generation", row dict), or for
    a multi-objective run (an experiment with `objectives`, algorithm "nsga2" or "mo-cmaes")
    ("mo_generation", {generation, evaluations, front_size, hypervolume}); its front is
    `read_front(out)`. Returns the run summary (stop reason, generations, evaluations, best
    (None for a multi-objective run), multi_objective, wall_s)."""
    out = os.fspath(out)
    # A resumed run continues its own config.resolved.toml: the core reads it (the same rule as
    # `magevo optimize --resume`), with only the generation budget changed.
    generations = load.get("generations")
    generations = None if generations is None else int(generations)
    if resume:
        exp = None
    else:
        if workers is not None and not isinstance(experiment, Experiment):
            load["workers"] = workers
        exp = _experiment(experiment, load)
    if executor == "local":
        return _core.optimize(exp, out, resume, generations, workers, max_wall, None, 1, progress)
    if executor == "ray":
        from .ray_executor import RayDispatcher, connect

        connect(address)
        dispatcher = RayDispatcher(max_retries=max_retries)
        return _core.optimize(
            exp, out, resume, generations, None, max_wall, dispatcher, dispatcher.workers(),
            progress,
        )
    raise MagevoError(f"unknown executor {executor!r}: \"local\" or \"ray\"")


@dataclass
class Front:
    """A multi-objective run's front (front.csv): the objective columns, one row per
    non-dominated design of `objectives` (in the objectives' own units and sense) and of
    `genes`, and, for a robot run, each row's design file (front/NNN.toml) as a `Design`."""

    columns: list
    objectives: np.ndarray
    genes: np.ndarray
    designs: list = field(default_factory=list)


def read_front(run_dir: PathLike) -> Front:
    """The front of a multi-objective run directory (`optimize` with `objectives` or a
    multi-objective test problem), read through the core's file readers."""
    run_dir = os.fspath(run_dir)
    columns, f, x = _core.read_front(os.path.join(run_dir, "front.csv"))
    designs = []
    folder = os.path.join(run_dir, "front")
    if os.path.isdir(folder):
        designs = [read_design(os.path.join(folder, f"{k:03d}.toml")) for k in range(len(f))]
    return Front(
        columns=list(columns),
        objectives=np.asarray(f, dtype=np.float64).reshape(len(f), len(columns)),
        genes=np.asarray(x, dtype=np.float64).reshape(len(x), -1),
        designs=designs,
    )


def verify(
    run_dirs: Union[PathLike, Iterable[PathLike]],
    *,
    dim: int = 3,
    top: int = 1,
    rank: str = "search",
    duration: Optional[float] = None,
    sets: Optional[Iterable[str]] = None,
    executor: str = "local",
    address: Optional[str] = None,
    workers: int = 0,
    max_retries: int = 3,
    **overrides: Any,
) -> str:
    """Re-simulates the `top` best distinct designs of each run directory (and the human design)
    at another fidelity, exactly as `magevo verify` does: by default in 3D, all simulations in one
    batch, `verify/verify.csv` and `verify.json` and the trajectories written into each run
    directory. `rank="confirmed"` checks a multi-fidelity run's confirmed designs instead of its
    search's best. Overrides: `duration=`, `sets=[...]` and keywords (`field__frequency_hz=20`).
    `executor="ray"` runs each simulation as a Ray task (`address`, `max_retries` as for
    `optimize`); "local" on `workers` threads (0: one per core). Returns the table the CLI
    prints."""
    if isinstance(run_dirs, (str, os.PathLike)):
        run_dirs = [run_dirs]
    dirs = [os.fspath(d) for d in run_dirs]
    all_sets = _sets(sets, overrides)
    dur = None if duration is None else float(duration)
    if executor == "local":
        return _core.verify(dirs, int(dim), int(top), dur, all_sets, int(workers), None, 1, str(rank))
    if executor == "ray":
        from .ray_executor import RayDispatcher, connect

        connect(address)
        d = RayDispatcher(max_retries=max_retries)
        return _core.verify(dirs, int(dim), int(top), dur, all_sets, 0, d, d.workers(), str(rank))
    raise MagevoError(f"unknown executor {executor!r}: \"local\" or \"ray\"")


def report(run_dirs: Union[PathLike, Iterable[PathLike]], out: Optional[PathLike] = None) -> dict:
    """Draws the report of run directories, exactly as `magevo report` does: the figures (PNG and
    SVG), `report.html` and `summary.md` in `out` (default: `report/` beside the first run).
    Returns {"html": path, "figures": [PNG paths], "notes": [what was left out and why]}."""
    if isinstance(run_dirs, (str, os.PathLike)):
        run_dirs = [run_dirs]
    html, figures, notes = _core.report([os.fspath(d) for d in run_dirs], _path(out))
    return {"html": html, "figures": list(figures), "notes": list(notes)}
