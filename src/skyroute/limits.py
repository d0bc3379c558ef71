"""Input limits as data: every size a file, field or option can make the program allocate or loop over.

Each ``Limit`` is checked before the work it bounds (parsing, building a lattice, reading a mesh,
starting a study) by :func:`check`, which raises a ``ScenarioError`` naming the field, the measured
value, the limit and, where a user may legitimately need more, the override (a CLI option or an
environment variable). Counts are compared as Python integers, which cannot overflow: a world of
4294967295 m at 1 m spacing is 1.8e19 points, not 0.

The defaults are a few times larger than any world in ``examples/`` and the benchmarks need, and small
enough that a run stays under about 3 GB.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace

from .errors import ScenarioError


@dataclass(frozen=True)
class Limit:
    """One bound: ``name`` (used by overrides), its ``value``, its ``unit`` and how a user lifts it."""

    name: str
    value: int | float
    unit: str
    what: str
    override: str | None = None

    def env(self) -> str:
        """Environment variable overriding this limit (``SKYROUTE_MAX_<NAME>``)."""
        return f"SKYROUTE_MAX_{self.name.upper()}"


_LIMITS = [
    Limit("file_bytes", 10_000_000, "bytes", "size of a scenario, study, judgments or result file"),
    Limit("nesting_depth", 64, "levels", "nesting depth of a document"),
    Limit("yaml_nodes", 200_000, "nodes", "YAML nodes after alias expansion"),
    Limit("string_chars", 10_000, "characters", "length of a string field (names, file names)"),
    Limit("list_items", 100_000, "items", "items in one list (obstacles, vertices, waypoints)"),
    Limit("lattice_points", 5_000_000, "points", "lattice grid points", "--max-lattice-points"),
    Limit("lattice_bytes", 4_000_000_000, "bytes", "memory estimate of the lattice (grid, edge table, heading states)",
          "--max-lattice-points"),
    # The exact lattice search's own cap (LatticeSearch.max_transitions); beyond it the search falls back
    # to node Dijkstra, so it only enters the memory estimate.
    Limit("transitions", 25_000_000, "transitions", "(node, heading) transitions of the exact lattice search"),
    Limit("mesh_triangles", 500_000, "triangles", "triangles of one mesh"),
    Limit("mesh_bytes", 100_000_000, "bytes", "size of one mesh file"),
    Limit("study_runs", 1_000_000, "runs", "runs of one study (variants x seeds x planners)"),
    Limit("iterations", 1_000_000, "iterations", "iteration budget of a planner"),
]
LIMITS: dict[str, Limit] = {lim.name: lim for lim in _LIMITS}

# Coordinates and lengths (m) are kept where float64 sums, squares and products of a few of them stay
# finite and where a 1 mm step is still resolved: 1e7 m is a world larger than the Earth's radius.
COORD_MAX_M = 1e7
LENGTH_MIN_M = 1e-3


def limit(name: str) -> int | float:
    """The current value of limit ``name``, after an environment override ``SKYROUTE_MAX_<NAME>``."""
    lim = LIMITS[name]
    raw = os.environ.get(lim.env())
    if raw is None:
        return lim.value
    try:
        value = int(raw)
    except ValueError:
        raise ScenarioError(f"must be a positive integer, got {excerpt(raw)}", field=lim.env()) from None
    if value <= 0:
        raise ScenarioError(f"must be a positive integer, got {value}", field=lim.env())
    return value


def override(name: str, value: int | None) -> None:
    """Set limit ``name`` to ``value`` for this process and its workers; None keeps it.

    ``--max-lattice-points N`` calls ``override("lattice_points", N)``, which also lifts the lattice
    memory estimate to that of N points in 3D: the user who asks for a larger lattice accepts its memory.
    """
    if value is None:
        return
    if value <= 0:
        raise ScenarioError(f"must be a positive integer, got {value}", field=LIMITS[name].override or name)
    LIMITS[name] = replace(LIMITS[name], value=int(value))
    os.environ[LIMITS[name].env()] = str(int(value))  # so that worker processes see it too
    if name == "lattice_points":
        override("lattice_bytes", max(int(LIMITS["lattice_bytes"].value), lattice_bytes(int(value), 3)))


def check(name: str, measured: int | float, *, field: str | None = None, source: str | None = None) -> None:
    """Raise ``ScenarioError`` when ``measured`` exceeds limit ``name`` (message: measured, limit, override)."""
    bound = limit(name)
    if measured <= bound:
        return
    lim = LIMITS[name]
    how = f"; use {lim.override} to allow more" if lim.override else f"; set {lim.env()} to allow more"
    raise ScenarioError(f"{lim.what} is {_fmt(measured)} {lim.unit}, above the limit of {_fmt(bound)}{how}",
                        field=field, source=source)


def _fmt(x: int | float) -> str:
    if isinstance(x, int) and x < 10**15:
        return f"{x:,}"
    if isinstance(x, int):  # beyond float range too: scientific notation from the digits
        digits = str(x)
        return f"{digits[0]}.{digits[1:3]}e{len(digits) - 1}"
    return f"{x:.3g}"


def grid_points(lo, hi, resolution: float) -> int:
    """Exact lattice point count of a box at ``resolution`` (m), as an unbounded integer (inf when not finite)."""
    total = 1
    for a, b in zip(lo, hi, strict=True):
        steps = (float(b) - float(a)) / resolution
        if not math.isfinite(steps):
            return 10**400  # larger than any limit, without a float infinity in integer arithmetic
        total *= int(math.floor(steps + 1e-9)) + 1
    return total


def lattice_bytes(points: int, dim: int) -> int:
    """Peak memory estimate (bytes) of a lattice of ``points`` grid points and its search, in integer arithmetic.

    Per grid point: the index grid and coordinates (2 x dim x 8), clearance, masks and node map
    (3 x 8); per neighbour slot (8 in 2D, 26 in 3D): neighbour index, candidate offsets, mask and
    length ((dim + 3) x 8) plus edge costs (4 x 8). The exact search's (node, heading) states have
    about 8 heading classes per node and k transitions each, ~140 bytes per transition with the
    sparse graph and Dijkstra's arrays (measured: 8.1e6 transitions peak at 1.19 GB in 2D, 2.2e7 at
    3.0 GB in 3D), up to the ``transitions`` limit beyond which the search is not built.
    """
    k = 8 if dim == 2 else 26
    per_point = 2 * dim * 8 + 3 * 8 + k * ((dim + 3) * 8 + 4 * 8)
    transitions = min(points * k * 8, int(limit("transitions")))
    return points * per_point + transitions * 140


def excerpt(value: object, width: int = 60) -> str:
    """A short, single-line representation of ``value`` for messages: cut, newlines escaped."""
    text = value if isinstance(value, str) else _safe_repr(value)
    text = text.encode("unicode_escape", errors="backslashreplace").decode("ascii", errors="replace")
    if isinstance(value, str):
        text = f"'{text}'" if len(text) <= width else f"'{text[:width]}...' ({len(value)} chars)"
    elif len(text) > width:
        text = text[:width] + "..."
    return text


def _safe_repr(value: object) -> str:
    # repr of a large container is itself the hazard (an alias bomb's repr is gigabytes): show its kind.
    if isinstance(value, dict | list | tuple | set) and len(value) > 8:
        return f"<{type(value).__name__} of {len(value)} items>"
    try:
        return repr(value)[:200]
    except Exception:  # a repr that fails is still an input to report, not a crash
        return f"<{type(value).__name__}>"


def one_line(message: str, width: int = 300) -> str:
    """``message`` on one line of at most ``width`` characters (newlines and control characters escaped)."""
    text = "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii") for ch in message)
    return text if len(text) <= width else text[: width - 3] + "..."


def nesting_depth(data: object, bound: int) -> int:
    """Depth of nested lists/dicts in ``data``, counted iteratively and only up to ``bound`` + 1."""
    depth = 0
    stack = [(data, 1)]
    while stack:
        node, d = stack.pop()
        if isinstance(node, dict | list | tuple):
            depth = max(depth, d)
            if depth > bound:
                return depth
            items = node.values() if isinstance(node, dict) else node
            stack.extend((child, d + 1) for child in items if isinstance(child, dict | list | tuple))
    return depth


__all__ = ["Limit", "LIMITS", "COORD_MAX_M", "LENGTH_MIN_M", "limit", "override", "check", "grid_points",
           "lattice_bytes", "excerpt", "one_line", "nesting_depth"]
