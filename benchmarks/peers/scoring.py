"""One judge for every system: skyroute's CostModel under two weightings, and one verifier.

A path from OMPL, python-motion-planning or skyroute is an ``(n, dim)`` array; :func:`score_path`
evaluates it with Paper A's weights and with length-only weights (the setting that matches what the
peers optimise), and :func:`verify_path` checks collisions, turn/climb limits, altitude band and the
terminal course. ``skyroute.refine.verify.verify`` is used when it can be imported; otherwise a local
check built from ``CollisionWorld`` and the CostModel's violations stands in, and every row names the
verifier that judged it.
"""

from __future__ import annotations

import logging
import math
import statistics
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from skyroute import CostModel, Weights
from skyroute.core.collision import CollisionWorld
from skyroute.core.scenario import Scenario

log = logging.getLogger("benchmarks.peers")

ANGLE_TOL_DEG = 0.01
"""Slack on angle limits (deg): a refined path sits on its turn limit up to solver precision, and a
lattice path meets 45 degrees exactly; neither should count as a violation."""

VIOLATION_TOL = 1e-6
"""Largest CostModel violation (rad or fraction) read as zero, for the same reason."""

FALLBACK_VERIFIER = "fallback: FCL capsules + analytic CostModel violations"


@dataclass(eq=False)
class World:
    """A benchmark world: the scenario with its collision world and the two cost models, built once."""

    name: str
    scenario: Scenario
    source: str
    world: CollisionWorld = field(init=False)
    cost_paper: CostModel = field(init=False)
    cost_length: CostModel = field(init=False)

    def __post_init__(self) -> None:
        self.world = CollisionWorld(self.scenario)
        self.cost_paper = CostModel(self.scenario, weights=Weights.paper_default())
        # Same normaliser and sampling as the Paper A model, so the two columns differ only by weights.
        self.cost_length = self.cost_paper.with_weights(Weights(length=1))

    def cost(self, weights: str) -> CostModel:
        return self.cost_paper if weights == "paper" else self.cost_length


@dataclass(frozen=True)
class Verdict:
    valid: bool
    collision_free: bool
    verifier: str
    failures: tuple[str, ...] = ()


@dataclass(frozen=True)
class Score:
    """CostModel evaluation and verification of one path."""

    length: float
    cost_paper: float
    cost_length: float
    threat: float
    max_turn_deg: float
    turn_breaks: int
    violations: dict
    verdict: Verdict


@dataclass
class Run:
    """One run of one system: its path (None when it found none) and its times (s)."""

    path: np.ndarray | None
    search_s: float
    wall_s: float
    status: str = ""
    note: str = ""
    iterations: int | None = None
    plan: object = field(default=None, repr=False)  # skyroute's Plan, kept so the run can be refined

    @property
    def found(self) -> bool:
        return self.path is not None and len(self.path) >= 2


# ---- verification -------------------------------------------------------------------------------

_VERIFY: list = []  # memo of (callable or None, reason): importing refine may pull in casadi


def refine_verify():
    """``(verify, "")`` when ``skyroute.refine.verify.verify`` imports, else ``(None, reason)``."""
    if not _VERIFY:
        try:
            from skyroute.refine.verify import verify
        except Exception as exc:  # any import failure means "not available yet", never a crash
            _VERIFY.append((None, f"{type(exc).__name__}: {exc}"))
        else:
            _VERIFY.append((verify, ""))
    return _VERIFY[0]


def verify_path(w: World, path: np.ndarray, *, use_refine_verify: bool = True) -> Verdict:
    """Check ``path`` against every hard constraint of the world."""
    fn, _ = refine_verify() if use_refine_verify else (None, "")
    if fn is not None:
        try:
            return _from_refine(w, fn(w.scenario, np.asarray(path, float), w.world))
        except Exception as exc:  # a verifier crash must not hide the path: judge it locally and say so
            log.warning("skyroute verify raised %s; using the fallback check", exc)
            v = fallback_verify(w, path)
            return Verdict(v.valid, v.collision_free, f"{FALLBACK_VERIFIER} (verify raised {type(exc).__name__})", v.failures)
    return fallback_verify(w, path)


def _get(obj, name, default=None):
    if isinstance(obj, dict):
        return obj.get(name, default)
    return getattr(obj, name, default)


def _from_refine(w: World, res) -> Verdict:
    """Read a ``Verification`` (DESIGN.md fields) into a Verdict, whatever container it comes in."""
    if isinstance(res, bool):
        return Verdict(res, res, "skyroute.refine.verify")
    collision_free = bool(_get(res, "collision_free", True))
    messages = _get(res, "failures")
    if messages is not None:
        failures = sorted({_failure_label(m) for m in messages})
    else:
        failures = _failures_from_fields(w, res, collision_free)
    explicit = next((_get(res, k) for k in ("ok", "passed", "valid", "feasible", "success") if isinstance(_get(res, k), bool)), None)
    valid = explicit if explicit is not None else not failures
    return Verdict(bool(valid), collision_free, "skyroute.refine.verify", tuple(failures))


def _failure_label(message: str) -> str:
    """A short label from a verifier message ("turn: 63 deg at waypoint 3 ..." -> "turn")."""
    m = str(message)
    if "does not start" in m or "does not goal" in m:
        return "endpoint"
    if "outside the bounds" in m:
        return "bounds"
    head = m.split(":", 1)[0].strip()
    labels = {"dive": "climb", "attack": "terminal", "start course": "turn", "turn radius": "turn radius"}
    return labels.get(head, head if len(head) <= 20 else "other")


def _failures_from_fields(w: World, res, collision_free: bool) -> list[str]:
    v = w.scenario.vehicle
    failures = [] if collision_free else ["collision"]
    checks = [("max_turn_deg", v.max_turn_deg, "turn")]
    if w.scenario.dim == 3:
        checks += [("max_climb_deg", v.max_climb_deg, "climb"), ("max_dive_deg", v.max_dive_deg, "climb")]
    if w.scenario.goal.attack_course_deg is not None:
        checks.append(("terminal_error_deg", w.scenario.goal.attack_tolerance_deg, "terminal"))
    for attr, limit, label in checks:
        val = _get(res, attr)
        if val is not None and math.isfinite(float(val)) and float(val) > limit + ANGLE_TOL_DEG and label not in failures:
            failures.append(label)
    return failures


def fallback_verify(w: World, path: np.ndarray) -> Verdict:
    """Local check: FCL swept capsules plus analytic distances for collisions, CostModel for the limits.

    Both collision tests are needed: FCL decides grazing contacts continuously, but it treats prisms,
    annuli and meshes (BVH models) as surfaces, so a segment wholly inside one reads as clear there;
    the CostModel's analytic samples catch that case.
    """
    p = np.asarray(path, float)
    s = w.scenario
    failures = []
    in_bounds = bool(np.all(p >= s.bounds.lo - 1e-9) and np.all(p <= s.bounds.hi + 1e-9))
    cb = w.cost_paper.evaluate(p)
    viol = cb.violations
    collision_free = in_bounds and w.world.path_clear(p) and viol["collision"] <= VIOLATION_TOL and viol["no_fly"] <= VIOLATION_TOL
    if not collision_free:
        failures.append("collision")
    if _turn_breaks(w, p) or _start_course_break(w, p):
        failures.append("turn")
    if viol["climb"] > VIOLATION_TOL:
        failures.append("climb")
    if viol["altitude"] > VIOLATION_TOL:
        failures.append("altitude")
    if viol["attack"] > VIOLATION_TOL:
        failures.append("terminal")
    return Verdict(not failures, collision_free, FALLBACK_VERIFIER, tuple(failures))


def _turn_breaks(w: World, path: np.ndarray) -> int:
    """Interior waypoints whose heading change exceeds ``max_turn_deg`` (plus the angle tolerance)."""
    theta = np.degrees(w.cost_paper.turn_angles(path))
    return int(np.count_nonzero(theta > w.scenario.vehicle.max_turn_deg + ANGLE_TOL_DEG))


def _start_course_break(w: World, path: np.ndarray) -> bool:
    """Whether the first leg turns away from a given start course by more than one turn allows."""
    course = w.scenario.start.course_deg
    p = np.asarray(path, float)
    if course is None or len(p) < 2:
        return False
    h = np.diff(p[:, :2], axis=0)
    h = h[np.linalg.norm(h, axis=1) > 1e-12]
    if not len(h):
        return False
    first = math.degrees(math.atan2(h[0, 0], h[0, 1])) % 360.0
    dev = abs((first - course + 180.0) % 360.0 - 180.0)
    return dev > w.scenario.vehicle.max_turn_deg + ANGLE_TOL_DEG


# ---- scoring -------------------------------------------------------------------------------------


def score_path(w: World, path: np.ndarray, *, use_refine_verify: bool = True) -> Score:
    """Evaluate ``path`` under both weightings and verify it."""
    p = np.asarray(path, float)
    paper = w.cost_paper.evaluate(p)
    length_only = w.cost_length.evaluate(p)
    theta = w.cost_paper.turn_angles(p)
    return Score(
        length=float(paper.raw["length"]),
        cost_paper=float(paper.total),
        cost_length=float(length_only.total),
        threat=float(paper.raw["threat"]),
        max_turn_deg=float(np.degrees(theta.max())) if theta.size else 0.0,
        turn_breaks=_turn_breaks(w, p),
        violations={k: float(v) for k, v in paper.violations.items()},
        verdict=verify_path(w, p, use_refine_verify=use_refine_verify),
    )


def _median(values):
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return float(statistics.median(vals)) if vals else None


def summarise(w: World, runs: list[Run], **labels) -> dict:
    """One table row: success counts, medians over the runs that found a path, wall time median/min/max."""
    scores = [score_path(w, r.path) for r in runs if r.found]
    n = len(runs)
    walls = [r.wall_s for r in runs]
    verifiers = sorted({s.verdict.verifier for s in scores})
    failures = Counter(f for s in scores for f in s.verdict.failures)
    notes = sorted({r.note for r in runs if r.note})
    statuses = Counter(r.status for r in runs if r.status)
    iters = [r.iterations for r in runs if r.iterations]
    row = dict(labels)
    row.update({
        "runs": n,
        "found": f"{len(scores)}/{n}",
        "valid": f"{sum(s.verdict.valid for s in scores)}/{n}",
        "collision-free": f"{sum(s.verdict.collision_free for s in scores)}/{n}",
        "turn-limit broken": f"{sum(s.turn_breaks > 0 for s in scores)}/{len(scores)}",
        "turn breaks/path": _median([s.turn_breaks for s in scores]),
        "max turn deg": _median([s.max_turn_deg for s in scores]),
        "length": _median([s.length for s in scores]),
        "cost (Paper A w)": _median([s.cost_paper for s in scores]),
        "cost (length w)": _median([s.cost_length for s in scores]),
        "threat": _median([s.threat for s in scores]),
        "search s": _median([r.search_s for r in runs]),
        "wall s": _median(walls),
        "wall min": min(walls) if walls else None,
        "wall max": max(walls) if walls else None,
        "s/iter": _median([r.search_s / r.iterations for r in runs if r.iterations]) if iters else None,
        "failures": ", ".join(f"{k} x{v}" for k, v in sorted(failures.items())),
        "verifier": "; ".join(verifiers),
        "note": "; ".join(notes + ([", ".join(f"{k} x{v}" for k, v in sorted(statuses.items()))] if statuses else [])),
    })
    # Machine-readable extras for the targets; stripped before the markdown table is written.
    row["_valid_all"] = n > 0 and len(scores) == n and all(s.verdict.valid for s in scores)
    row["_n_found"] = len(scores)
    row["_turn_broken_paths"] = sum(s.turn_breaks > 0 for s in scores)
    return row
