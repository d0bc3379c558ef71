"""Executing a study: one row per run, on a process pool or a Dask cluster, streamed to a resumable CSV.

A run is defined by a frozen :class:`RunSpec`; its ``run_id`` hashes that definition, and its row
depends on nothing else (lattice planners are exact, colonies are seeded, no wall-time budgets), so a
row computed serially, on a process pool or on a Dask worker is the same apart from its timings.

Results stream to CSV (:data:`COLUMNS`, one row per line, flushed as each chunk returns). A rerun
reads the file, drops a partially written last line, and skips every ``run_id`` already there, so a
killed study loses at most the chunks in flight and a finished one never gains duplicates.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import csv
import functools
import hashlib
import io
import json
import logging
import math
import multiprocessing
import os
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core.geometry import path_length
from ..core.plan import Termination
from ..core.planners import make_planner
from ..core.problem import Problem
from ..core.terms import TERMS, Weights
from ..errors import BackendUnavailableError, ScenarioError

log = logging.getLogger(__name__)

# Bumped when the row's columns or their meaning change: it enters every run_id, so results written
# under another schema are never mistaken for runs of this one.
ROW_SCHEMA = 1

_TYPES: dict[str, type] = {
    "run_id": str, "scenario": str, "planner": str, "seed": int, "variant": str, "variant_kind": str,
    "variant_term": str, "variant_factor": float, "ahp_cr": float, "refine": bool, "resolution": float,
    **{f"w_{t}": float for t in TERMS},
    **{f"raw_{t}": float for t in TERMS},
    **{f"norm_{t}": float for t in TERMS},
    "total": float, "penalty": float, "objective": float, "length": float, "n_waypoints": int,
    "inflection_points": int, "max_turn_deg": float, "min_clearance": float, "iterations": int,
    "iterations_to_converge": int, "plan_time_s": float, "status": str, "message": str,
    "refine_status": str, "refine_time_s": float, "refined_total": float, "refined_length": float,
    "refined_max_turn_deg": float, "refined_min_clearance": float, "path": str, "refined_path": str,
}  # fmt: skip
COLUMNS: tuple[str, ...] = tuple(_TYPES)
"""Columns of a results row, in file order."""

TIMING_COLUMNS: tuple[str, ...] = ("plan_time_s", "refine_time_s")
"""The only columns that differ between two executions of the same run."""

# Min clearance is sampled (FCL point distances) along the path at this fraction of the lattice
# resolution. Distance is 1-Lipschitz along the path, so the value is within spacing/2 = res/16 of
# the minimum over the continuous path.
CLEARANCE_SPACING = 0.125
_SCREEN_TOL = 1e-6  # m: float noise between the numpy and FCL distances of the same shape
# Waypoints in the row's path are rounded to this many decimals (micrometres in a metre frame).
PATH_DECIMALS = 6
# Runs per task: small enough to balance 2-8 workers and to lose little when a study is killed, big
# enough that submission and pickling stay far below a run's time.
MAX_CHUNK = 4
CHUNKS_PER_WORKER = 8
# Problems (lattice, collision world, per-edge raw terms) kept per worker process.
PROBLEM_CACHE_SIZE = 4


@dataclass(frozen=True)
class RunSpec:
    """The complete definition of one run; everything its row depends on.

    Attributes
    ----------
    scenario : the scenario as the study names it (a path relative to the study file)
    scenario_path : absolute path the workers read (a remote cluster needs a shared filesystem)
    scenario_sha256 : digest of the file's bytes; a changed file means new runs
    weights : the seven weights in ``TERMS`` order
    variant, variant_kind, variant_term, variant_factor, ahp_cr : the weight variant, as in the row
    """

    scenario: str
    scenario_path: str
    scenario_sha256: str
    planner: str
    seed: int
    variant: str
    weights: tuple[float, ...]
    variant_kind: str = "explicit"
    variant_term: str | None = None
    variant_factor: float | None = None
    ahp_cr: float | None = None
    refine: bool = False
    resolution: float | None = None
    max_iterations: int | None = None
    planner_params: tuple[tuple[str, Any], ...] = ()
    refine_options: tuple[tuple[str, Any], ...] = ()

    @property
    def run_id(self) -> str:
        """Stable 16-hex-digit hash of the definition (not of where or when it runs)."""
        definition = {
            "schema": ROW_SCHEMA,
            "scenario": self.scenario,
            "sha256": self.scenario_sha256,
            "planner": self.planner,
            "params": _canonical(self.planner_params),
            "seed": self.seed,
            "variant": self.variant,
            # 12 significant digits: weights recomputed on another platform hash the same.
            "weights": [f"{w:.12g}" for w in self.weights],
            "refine": self.refine,
            "refine_options": _canonical(self.refine_options) if self.refine else None,
            "resolution": None if self.resolution is None else f"{self.resolution:.12g}",
            "max_iterations": self.max_iterations,
        }
        blob = json.dumps(definition, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    @property
    def problem_key(self) -> tuple[str, str, float | None]:
        """What a lattice depends on: runs sharing it share one Problem per worker."""
        return (self.scenario_path, self.scenario_sha256, self.resolution)


def _canonical(items: tuple[tuple[str, Any], ...]) -> str:
    return json.dumps(dict(items), sort_keys=True, separators=(",", ":"), default=repr)


@dataclass(frozen=True)
class StudyRun:
    """What :func:`run_study` did.

    Attributes
    ----------
    path : the results CSV
    total : runs in the study
    already_done : runs found in the file and skipped
    ran : runs executed now
    no_path : executed runs without a usable path
    errors : executed runs whose row has status ERROR
    wall_time_s : time of this call (s)
    """

    path: Path
    total: int
    already_done: int
    ran: int
    no_path: int
    errors: int
    wall_time_s: float
    executor: str
    workers: int | None

    @property
    def complete(self) -> bool:
        return self.already_done + self.ran >= self.total


# ---------------------------------------------------------------------------------------- one run


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# The one module-level mutable state of the library: each worker process keeps the Problems it built
# (a lattice is 10-100x a run's cost) so that every run of the same scenario and resolution reuses it
# through Problem.with_weights. It is keyed by everything the Problem depends on and holds no
# per-run state, so a run's row cannot depend on which runs the worker did before.
@functools.lru_cache(maxsize=PROBLEM_CACHE_SIZE)
def cached_problem(scenario_path: str, sha256: str, resolution: float | None) -> Problem:
    """The Problem of a scenario file at a resolution, built once per process.

    Raises
    ------
    ScenarioError
        The file on this machine is not the one the study was defined with (its digest differs).
    """
    from ..io import load_scenario

    if file_sha256(scenario_path) != sha256:
        raise ScenarioError(
            "changed since the study was loaded (or differs on this worker); rerun the study to define new runs",
            source=scenario_path,
        )
    return Problem.build(load_scenario(scenario_path), resolution=resolution)


def execute_run(spec: RunSpec, problem: Problem | None = None) -> dict[str, Any]:
    """Plan (and refine) one run and return its row (keys :data:`COLUMNS`).

    Never raises for a failing run: an exception inside becomes ``status = "ERROR"`` with the
    message, so one bad run cannot stop a study.

    Parameters
    ----------
    spec : RunSpec
    problem : Problem, optional
        The scenario's Problem at ``spec.resolution`` (any weights); default the per-process cache.
    """
    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    row.update(
        run_id=spec.run_id, scenario=spec.scenario, planner=spec.planner, seed=spec.seed,
        variant=spec.variant, variant_kind=spec.variant_kind, variant_term=spec.variant_term,
        variant_factor=spec.variant_factor, ahp_cr=spec.ahp_cr, refine=spec.refine,
        **{f"w_{t}": w for t, w in zip(TERMS, spec.weights, strict=True)},
    )  # fmt: skip
    try:
        _fill(row, spec, problem)
    except Exception as exc:  # noqa: BLE001 - a study records a broken run and goes on
        log.warning("run %s (%s, %s, seed %s, %s) failed: %s", spec.run_id, spec.scenario, spec.planner,
                    spec.seed, spec.variant, exc)
        row.update(status="ERROR", message=_one_line(f"{type(exc).__name__}: {exc}"))
    return row


def _fill(row: dict[str, Any], spec: RunSpec, problem: Problem | None) -> None:
    base = problem if problem is not None else cached_problem(*spec.problem_key)
    prob = base.with_weights(Weights.from_array(spec.weights))
    termination = Termination(max_iterations=spec.max_iterations) if spec.max_iterations is not None else None
    plan = make_planner(spec.planner, **dict(spec.planner_params)).plan(prob, termination=termination, seed=spec.seed)
    row.update(
        resolution=float(prob.lattice.resolution), status=plan.status.value, message=_one_line(plan.message),
        plan_time_s=float(plan.wall_time_s), iterations=int(plan.iterations),
        iterations_to_converge=plan.iterations_to_converge,
    )  # fmt: skip
    if plan.cost is not None:
        c = plan.cost
        row.update({f"raw_{t}": float(c.raw[t]) for t in TERMS})
        row.update({f"norm_{t}": float(c.normalized[t]) for t in TERMS})
        row.update(total=float(c.total), penalty=float(c.penalty), objective=float(c.objective))
    if len(plan.waypoints) > 1:
        wp = np.asarray(plan.waypoints, float)
        row.update(
            length=plan.length, n_waypoints=len(wp), inflection_points=plan.inflection_points,
            max_turn_deg=_max_turn_deg(prob, wp), min_clearance=_min_clearance(prob, wp), path=encode_path(wp),
        )  # fmt: skip
    if spec.refine:
        refined = _refine_columns(plan, prob, spec.refine_options)
        note = refined.pop("message", None)
        if note:
            row["message"] = f"{row['message']}; {note}" if row["message"] else note
        row.update(refined)


def run_chunk(chunk: Sequence[RunSpec]) -> list[dict[str, Any]]:
    """Rows of a chunk of runs (one scenario and resolution): the unit of work sent to a worker."""
    return [execute_run(spec) for spec in chunk]


def _refine_columns(plan, problem: Problem, spec_options: tuple[tuple[str, Any], ...]) -> dict[str, Any]:
    # Refinement is optional and may be absent or fail: that is a status in the row, never a crash.
    if not plan:
        return {"refine_status": "SKIPPED"}
    try:
        from ..refine.pipeline import refine as refine_plan
    except ImportError as exc:
        return {"refine_status": "UNAVAILABLE", "message": _one_line(f"refine unavailable: {exc}")}
    t0 = time.perf_counter()
    try:
        traj = refine_plan(plan, **dict(spec_options))
    except Exception as exc:  # noqa: BLE001
        return {"refine_status": "FAILED", "refine_time_s": time.perf_counter() - t0,
                "message": _one_line(f"refine failed: {type(exc).__name__}: {exc}")}
    elapsed = time.perf_counter() - t0
    status = getattr(traj.report, "status", "UNKNOWN")
    out: dict[str, Any] = {"refine_status": str(getattr(status, "value", status)), "refine_time_s": elapsed}
    wp = np.asarray(getattr(traj, "waypoints", np.zeros((0, problem.scenario.dim))), float)
    if len(wp) > 1:
        # One cost model scores every path: the refined path is scored by the plan's own model.
        out.update(
            refined_total=float(problem.cost.evaluate(wp).total),
            refined_length=path_length(wp),
            refined_max_turn_deg=_max_turn_deg(problem, wp), refined_min_clearance=_min_clearance(problem, wp),
            refined_path=encode_path(wp),
        )  # fmt: skip
    return out


def _max_turn_deg(problem: Problem, wp: np.ndarray) -> float:
    theta = problem.cost.turn_angles(wp)
    return float(np.degrees(theta.max())) if len(theta) else 0.0


def _min_clearance(problem: Problem, wp: np.ndarray) -> float:
    """FCL min clearance (m) over points at most ``CLEARANCE_SPACING`` cells apart along the path.

    FCL point queries cost ~0.2 ms each against meshes, so the exact numpy SDF screens the points
    first. FCL's shapes contain the exact ones and reach at most ``tessellation_error`` beyond them,
    so ``d_exact - e <= d_fcl <= d_exact``, and the FCL minimiser lies among the points with
    ``d_exact <= min d_exact + e``: the result equals FCL on every point, at a fraction of the cost.
    """
    world, scenario = problem.world, problem.scenario
    pts = resample_path(simplify_path(wp), CLEARANCE_SPACING * problem.lattice.resolution)
    if len(world) == 0:
        return math.inf
    tess = getattr(world, "tessellation_error", None)
    if scenario.terrain is None and tess is not None:  # terrain is in FCL but not in the scenario's SDF
        exact = scenario.clearance(pts)
        pts = pts[exact <= exact.min() + tess + _SCREEN_TOL]
    d, _, _ = world.distance(pts)
    return float(d.min() - scenario.vehicle.radius)


def _one_line(text: str | None) -> str | None:
    # Rows are lines: a newline inside a field would break the partial-line recovery. "" is None, as
    # it reads back from the file.
    return " ".join(str(text or "").split()) or None


# ------------------------------------------------------------------------------------------ paths


def simplify_path(waypoints: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Drop repeated waypoints and interior waypoints on a straight line (the curve is unchanged)."""
    p = np.asarray(waypoints, float)
    if len(p) < 3:
        return p
    seg = np.diff(p, axis=0)
    p = p[np.r_[True, np.linalg.norm(seg, axis=1) > tol]]
    if len(p) < 3:
        return p
    seg = np.diff(p, axis=0)
    u = seg / np.linalg.norm(seg, axis=1, keepdims=True)
    a, b = u[:-1], u[1:]
    if p.shape[1] == 2:
        cross = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    else:
        cross = np.linalg.norm(np.cross(a, b), axis=1)
    straight = (cross < tol) & (np.einsum("ij,ij->i", a, b) > 0)
    return p[np.r_[True, ~straight, True]]


def resample_path(waypoints: np.ndarray, spacing: float) -> np.ndarray:
    """The polyline with every vertex kept and points added so no gap exceeds ``spacing`` (m)."""
    p = np.asarray(waypoints, float)
    if len(p) < 2 or not spacing > 0:
        return p
    seg = np.diff(p, axis=0)
    counts = np.maximum(1, np.ceil(np.linalg.norm(seg, axis=1) / spacing).astype(int))
    owner = np.repeat(np.arange(len(seg)), counts)
    frac = (np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts) + 1) / counts[owner]
    return np.vstack([p[:1], p[owner] + frac[:, None] * seg[owner]])


def encode_path(waypoints: np.ndarray) -> str:
    """Compact JSON of the simplified path, rounded to :data:`PATH_DECIMALS` (e.g. ``[[0,20],[3,17]]``)."""
    p = np.round(simplify_path(waypoints), PATH_DECIMALS) + 0.0  # + 0.0 turns -0.0 into 0.0
    return json.dumps([[float(x) if x != int(x) else int(x) for x in row] for row in p.tolist()],
                      separators=(",", ":"))


def decode_path(text: str | None) -> np.ndarray:
    """The (n, dim) waypoints of a row's ``path`` field; empty (0, 2) when there is none."""
    if not text:
        return np.zeros((0, 2))
    return np.asarray(json.loads(text), float)


# ----------------------------------------------------------------------------------- results file


def _encode(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    if isinstance(value, float | np.floating):
        return repr(float(value))  # shortest round-trip form: a reread row equals the written one
    return str(value)


def _decode(column: str, text: str) -> Any:
    if text == "":
        return None
    kind = _TYPES.get(column, str)
    if kind is bool:
        return text == "true"
    if kind is int:
        return int(text)
    if kind is float:
        return float(text)
    return text


def decode_row(fields: Sequence[str], header: Sequence[str] = COLUMNS) -> dict[str, Any]:
    """A typed row from its CSV fields."""
    return {c: _decode(c, f) for c, f in zip(header, fields, strict=True)}


def _complete_lines(data: bytes) -> int:
    """Length of ``data`` up to and including its last newline (rows are lines, so the rest is partial)."""
    return data.rfind(b"\n") + 1


def _parse(data: bytes, path: Path) -> list[dict[str, Any]]:
    """Typed rows of the complete lines of a results file (header first)."""
    reader = csv.reader(io.StringIO(data.decode("utf-8"), newline=""))
    header = next(reader, None)
    if header is None:
        return []
    if tuple(header) != COLUMNS:
        raise ScenarioError(
            "holds results with other columns (another skyroute version or another file); "
            "choose another output file or move this one away",
            source=str(path),
        )
    rows = []
    for lineno, fields in enumerate(reader, start=2):
        if len(fields) != len(COLUMNS):
            raise ScenarioError(f"line {lineno} has {len(fields)} fields, expected {len(COLUMNS)}; "
                                "the file was edited or corrupted", source=str(path))
        rows.append(decode_row(fields))
    return rows


def _recover(path: Path) -> tuple[list[dict[str, Any]], bool]:
    """Rows already in ``path`` after truncating a partially written last line; (rows, header present)."""
    data = path.read_bytes()
    end = _complete_lines(data)
    if end < len(data):
        log.warning("%s: dropping a partially written last line (%d bytes); that run will be redone",
                    path, len(data) - end)
        with path.open("r+b") as f:
            f.truncate(end)
    return _parse(data[:end], path), end > 0


def read_results(path: str | os.PathLike) -> list[dict[str, Any]]:
    """Typed rows of a results file, one per run_id (first kept), ignoring a partial last line.

    Raises
    ------
    ScenarioError
        The file does not exist, has other columns, or was corrupted.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError("no such results file", source=str(path))
    data = path.read_bytes()
    seen: set[str] = set()
    rows = []
    for row in _parse(data[: _complete_lines(data)], path):
        if row["run_id"] in seen:
            log.warning("%s: duplicate run_id %s ignored", path, row["run_id"])
            continue
        seen.add(row["run_id"])
        rows.append(row)
    return rows


class ResultsFile:
    """The single writer of a results CSV: header once, one flushed line per row, never a run twice.

    Opening it recovers the existing rows (see :func:`read_results`) and locks the file, so two
    studies cannot interleave lines in it. Use as a context manager.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.done: set[str] = set()
        self._file = None

    def __enter__(self) -> ResultsFile:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.path.touch(exist_ok=True)
        self._file = self.path.open("a", newline="", encoding="utf-8")
        try:
            _lock(self._file, self.path)
            rows, has_header = _recover(self.path)
            self.done = {r["run_id"] for r in rows}
            self._writer = csv.writer(self._file, lineterminator="\n")
            if not has_header:
                self._writer.writerow(COLUMNS)
                self._file.flush()
        except BaseException:
            self._file.close()
            raise
        return self

    def write(self, row: dict[str, Any]) -> bool:
        """Append ``row`` unless its run_id is already in the file; True if written."""
        if row["run_id"] in self.done:
            return False
        self._writer.writerow([_encode(row.get(c)) for c in COLUMNS])
        # Flushed per row so a killed driver keeps every finished run (the OS holds the bytes); no
        # fsync: surviving a power cut is not worth a disk sync per run.
        self._file.flush()
        self.done.add(row["run_id"])
        return True

    def __exit__(self, *exc) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def _lock(f, path: Path) -> None:
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no advisory lock, one writer is the user's job
        return
    try:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        raise ScenarioError("is being written by another running study; wait for it or choose another file",
                            source=str(path)) from None


# -------------------------------------------------------------------------------------- executors

EXECUTORS = ("process", "dask", "serial")


def make_chunks(runs: Sequence[RunSpec], workers: int, chunk_size: int | None = None) -> list[tuple[RunSpec, ...]]:
    """Split runs into per-problem chunks (one scenario and resolution each), in study order.

    A chunk never mixes scenarios, so a worker builds each lattice at most once; chunks stay small
    (``MAX_CHUNK``, and about ``CHUNKS_PER_WORKER`` per worker) so the pool stays balanced to the end.
    """
    if chunk_size is None:
        chunk_size = max(1, min(MAX_CHUNK, math.ceil(len(runs) / (CHUNKS_PER_WORKER * max(1, workers)))))
    groups: dict[tuple, list[RunSpec]] = {}
    for spec in runs:
        groups.setdefault(spec.problem_key, []).append(spec)
    return [tuple(g[i : i + chunk_size]) for g in groups.values() for i in range(0, len(g), chunk_size)]


def run_study(
    study,
    out_path: str | os.PathLike,
    *,
    executor: str = "process",
    workers: int | None = None,
    cluster_address: str | None = None,
    progress: bool = True,
    max_runs: int | None = None,
    chunk_size: int | None = None,
) -> StudyRun:
    """Execute the runs of ``study`` not yet in ``out_path``, appending one CSV row per run.

    Parameters
    ----------
    study : Study
        Or any object whose ``runs()`` returns RunSpecs.
    out_path : the results CSV; created, or resumed if it exists
    executor : {"process", "dask", "serial"}
        A local ``ProcessPoolExecutor`` (default); Dask (``cluster_address`` or a ``LocalCluster`` of
        ``workers`` single-threaded worker processes); or in this process, in order.
    workers : number of local worker processes; default ``os.cpu_count()``
    cluster_address : scheduler of a running Dask cluster, e.g. ``tcp://10.0.0.5:8786`` (implies Dask)
    progress : show a rich progress bar with ETA on stderr
    max_runs : run at most this many of the pending runs (then stop; a rerun continues)
    chunk_size : runs per task; default see :func:`make_chunks`

    Raises
    ------
    ScenarioError
        A bad option, or an output file with other columns or locked by another study.
    BackendUnavailableError
        Dask requested but not installed (``pip install "skyroute[dask]"``).
    """
    t0 = time.perf_counter()
    if cluster_address is not None:
        if executor not in ("dask", "process"):
            raise ScenarioError(f"a cluster address needs the dask executor, got executor={executor!r}", field="executor")
        executor = "dask"
    if executor not in EXECUTORS:
        raise ScenarioError(f"must be one of {list(EXECUTORS)}, got {executor!r}", field="executor")
    for name, value in (("workers", workers), ("max_runs", max_runs), ("chunk_size", chunk_size)):
        if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < (0 if name == "max_runs" else 1)):
            raise ScenarioError(f"must be a positive integer, got {value!r}", field=name)
    n_workers = 1 if executor == "serial" else (workers or os.cpu_count() or 1)
    runs = list(study.runs())
    with ResultsFile(out_path) as results:
        pending = [r for r in runs if r.run_id not in results.done]
        already = len(runs) - len(pending)
        if max_runs is not None:
            pending = pending[:max_runs]
        chunks = make_chunks(pending, n_workers, chunk_size)
        counts = {"ran": 0, "no_path": 0, "errors": 0}
        label = getattr(study, "name", "study")
        log.info("%s: %d runs, %d already in %s, %d to run on %s", label, len(runs), already, results.path,
                 len(pending), executor)
        if pending:
            source = {"serial": _serial, "process": _process_pool, "dask": _dask}[executor]
            with _progress_bar(progress, label, len(pending), already) as advance:
                for rows in source(chunks, n_workers, cluster_address):
                    for row in rows:
                        if results.write(row):
                            counts["ran"] += 1
                            counts["errors"] += row["status"] == "ERROR"
                            counts["no_path"] += row["status"] not in ("SUCCESS", "APPROXIMATE")
                    advance(len(rows))
    return StudyRun(Path(out_path), len(runs), already, counts["ran"], counts["no_path"], counts["errors"],
                    time.perf_counter() - t0, executor, None if executor == "dask" and cluster_address else n_workers)


def _serial(chunks, workers, address) -> Iterator[list[dict]]:
    for chunk in chunks:
        yield run_chunk(chunk)


def _mp_context():
    # forkserver: workers fork from a clean server that preloaded skyroute, so they start fast and do
    # not inherit the driver's threads (rich's refresher, a Dask client); spawn where it is missing.
    methods = multiprocessing.get_all_start_methods()
    if "forkserver" in methods:
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload([__name__])
        return ctx
    return multiprocessing.get_context("spawn")


def _process_pool(chunks, workers, address) -> Iterator[list[dict]]:
    pool = cf.ProcessPoolExecutor(max_workers=min(workers, len(chunks)), mp_context=_mp_context())
    try:
        futures = [pool.submit(run_chunk, c) for c in chunks]
        for fut in cf.as_completed(futures):
            yield fut.result()
    finally:
        # On an interrupt or error, drop queued chunks instead of finishing them.
        pool.shutdown(wait=True, cancel_futures=True)


def _dask(chunks, workers, address) -> Iterator[list[dict]]:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as exc:
        raise BackendUnavailableError(
            f'the dask executor needs dask.distributed ({exc}); install it with pip install "skyroute[dask]"'
        ) from None
    with contextlib.ExitStack() as stack:
        if address is not None:
            try:
                client = stack.enter_context(Client(address, timeout="20s"))
            except OSError as exc:
                raise ScenarioError(f"cannot reach the Dask scheduler at {address!r}: {exc}", field="cluster") from None
        else:
            cluster = stack.enter_context(LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                silence_logs=logging.ERROR,
            ))  # fmt: skip
            client = stack.enter_context(Client(cluster))
        futures = client.map(run_chunk, chunks, pure=False)
        try:
            for fut in as_completed(futures):
                yield fut.result()
        finally:
            client.cancel(futures)


@contextlib.contextmanager
def _progress_bar(enabled: bool, label: str, total: int, already: int):
    if not enabled:
        yield lambda n: None
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("runs"),
               TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())
    done = f" ({already} done before)" if already else ""
    with Progress(*columns, console=Console(stderr=True)) as bar:
        task = bar.add_task(f"{label}{done}", total=total)
        yield lambda n: bar.advance(task, n)


def runs_by_id(runs: Iterable[RunSpec]) -> dict[str, RunSpec]:
    """RunSpecs keyed by run_id (what a results file's rows refer to)."""
    return {r.run_id: r for r in runs}
