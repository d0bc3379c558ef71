"""The results file of a study: typed CSV rows, one line per run, resumable, never a run twice.

Results stream to CSV (:data:`COLUMNS`, one row per line, flushed as each chunk returns). A rerun
reads the file, drops a partially written last line, and skips every ``run_id`` already there, so a
killed study loses at most the chunks in flight and a finished one never gains duplicates. Paths are
stored as compact JSON of the simplified polyline (:func:`encode_path`).
"""

from __future__ import annotations

import csv
import io
import json
import logging
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..core.terms import TERMS
from ..errors import ScenarioError

log = logging.getLogger(__name__)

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
# Row statuses of a run that found a usable path (every other status counts as "no path").
USABLE_STATUSES = ("SUCCESS", "APPROXIMATE")

# Waypoints in the row's path are rounded to this many decimals (micrometres in a metre frame).
PATH_DECIMALS = 6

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
