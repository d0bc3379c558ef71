"""Bug2 (Lumelsky and Stepanov): the m-line, wall following at a set distance, the standard leave rule."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ...errors import ScenarioError
from ..params import Interval, Options, Param
from ..plan import Status
from ..scenario import Scenario
from ._stepper import Decision, EventKind, LocalPlanner, Mode, Perception, RunContext, View

# Largest angle (deg) between the wall tangent and the step when correcting the distance to the wall:
# steep enough to regain the set distance within a few steps, shallow enough to keep moving along.
_MAX_CORRECTION = math.sin(math.radians(45.0))
# Steps over which wall following must get at least two steps away from where it was (else: stalled).
_DITHER_WINDOW = 40


def require_2d(planner: LocalPlanner, scenario: Scenario) -> None:
    if scenario.dim != 2:
        raise ScenarioError(
            f"{type(planner).__name__} follows walls in the plane and needs a 2D world; this one is 3D. "
            "Use PotentialField in 3D, or give 2D bounds",
            field="bounds",
        )


def follow_direction(
    p: Perception, side: str, wall_distance: float, step: float, heading: np.ndarray | None = None
) -> np.ndarray | None:
    """Unit step keeping the perceived obstacles on ``side`` at ``wall_distance`` (m); None if none seen.

    The step runs along the tangent of the union's distance field (for "right", the obstacle is on the
    UAV's right, i.e. clockwise round it), tilted towards or away from it by the distance error, which
    it would cancel in one step if that took at most 45 degrees. Where several bodies are within one
    step of the nearest, the normal is their combined one, so at the junction of two bodies' contours
    the UAV turns onto the union's contour instead of bouncing between them. Where their normals cancel
    (inside a passage between facing walls, narrower than twice the wall distance, where no contour
    exists) it flies the passage's centre line in its direction of travel ``heading`` until out.
    """
    j = p.nearest
    if j is None:
        return None
    rho = float(p.true_distance[j])
    close = np.flatnonzero(p.true_distance <= rho + step)
    g = p.gradient[close].sum(axis=0) if close.size > 1 else p.gradient[j]
    if close.size > 1 and np.linalg.norm(g) < 0.2:
        gj = p.gradient[j]
        tangent = np.array([gj[1], -gj[0]])
        if heading is not None and tangent @ heading < 0:
            tangent = -tangent
        other = float(np.sort(p.true_distance[close])[1])
        c = -float(np.clip(0.5 * (other - rho) / step, -_MAX_CORRECTION, _MAX_CORRECTION))  # re-centre
        return math.sqrt(1.0 - c * c) * tangent - c * gj
    g = g / np.linalg.norm(g)
    tangent = np.array([g[1], -g[0]]) if side == "right" else np.array([-g[1], g[0]])
    c = float(np.clip((rho - wall_distance) / step, -_MAX_CORRECTION, _MAX_CORRECTION))
    u = math.sqrt(1.0 - c * c) * tangent - c * g
    norm = np.linalg.norm(u)
    return u / norm if norm > 1e-12 else None


@dataclass
class FollowState:
    """One wall-following episode: the hit point, its distance to the target, the held clearance, and
    the loop anchor: the first point reached on the held contour (clearance within one step of
    ``distance``), since following that starts off the contour can only come back to a point on it.
    """

    hit: np.ndarray
    hit_gap: float
    distance: float  # clearance held while following (m)
    flown: float = 0.0
    anchor: np.ndarray | None = None
    left_anchor: bool = False
    body: int = -1  # world body index being followed (the hybrid's leave test)
    strict: bool = False  # leave only by the m-line rule (the hybrid's fallback)
    mline_sign: int = 0  # side of the m-line at the previous step (-1, 0, +1)
    recent: deque = field(default_factory=lambda: deque(maxlen=_DITHER_WINDOW))
    heading: np.ndarray | None = None  # direction of the previous step

    def advance(self, q: np.ndarray, clearance: float, step: float) -> str | None:
        """Account for a step from ``q``; a reason when following cannot go on, else None.

        Either back at the anchor after going round (a loop), or dithering: over the last
        ``_DITHER_WINDOW`` steps the UAV got less than two steps away from where it was.
        """
        self.flown += step
        self.recent.append(q.copy())
        if len(self.recent) == self.recent.maxlen and np.linalg.norm(self.recent[-1] - self.recent[0]) < 2 * step:
            return f"wall following stalled: less than {2 * step:g} m of progress in {len(self.recent)} steps"
        if self.anchor is None:
            if abs(clearance - self.distance) <= step:
                self.anchor = q.copy()
            return None
        away = float(np.linalg.norm(q - self.anchor))
        if away > 2 * step:
            self.left_anchor = True
        if self.left_anchor and away <= step:
            return "followed the obstacle back round to where following began: the target is unreachable"
        return None


class Bug2(LocalPlanner):
    """Bug2: fly the m-line (start to target); on meeting an obstacle follow it at ``wall_distance``
    on ``side`` until back on the m-line closer to the target than the hit point, then resume.

    A hit is a step along the m-line that would bring the clearance below ``wall_distance`` while
    closing in. Following the whole boundary back round to where the contour was first reached ends
    with NO_PATH, and so does following that stalls (see ``FollowState.advance``). With a moving
    target the m-line runs from the start to the target's current position (Bug2's guarantee holds
    only for a fixed target). 2D only.

    Parameters
    ----------
    step : float, default 0.5
        Step length (m).
    wall_distance : float, default 5.0
        Distance kept from obstacles while following (m) (Paper B Table 3).
    side : {"right", "left"}, default "right"
        Side of the UAV on which the obstacle is kept ("right": clockwise round it).
    """

    name = "bug2"
    modes = (Mode.BUG2,)
    PARAMS = {
        "step": Param(Interval(float, 0, None), search=(0.1, 2.0), doc="m"),
        "wall_distance": Param(Interval(float, 0, None), search=(0.5, 10.0), doc="m"),
        "side": Param(Options(("right", "left"))),
    }

    def __init__(self, step: float = 0.5, wall_distance: float = 5.0, side: str = "right"):
        self.step = step
        self.wall_distance = wall_distance
        self.side = side
        self._validate_params()

    def check_scenario(self, scenario: Scenario) -> None:
        require_2d(self, scenario)

    def _start(self, ctx: RunContext) -> _Bug2State:
        return _Bug2State(ctx.scenario.start_point.copy())

    def follow(self, follow: FollowState, view: View) -> Decision:
        """One wall-following step at ``follow.distance`` (shared with the hybrid); NO_PATH when the
        obstacle is lost, or following loops or stalls."""
        u = follow_direction(view.perception, self.side, follow.distance, self.step, follow.heading)
        if u is None:
            return Decision(None, 0.0, Mode.BUG2, status=Status.NO_PATH, message="lost the wall: nothing perceived")
        msg = follow.advance(view.position, view.perception.clearance, self.step)
        if msg is not None:
            return Decision(None, 0.0, Mode.BUG2, events=((EventKind.NO_PATH, msg),), status=Status.NO_PATH, message=msg)
        follow.heading = u
        return Decision(u, self.step, Mode.BUG2)

    def _decide(self, state: _Bug2State, view: View) -> Decision:
        q, target, p = view.position, view.target, view.perception
        gap = float(np.linalg.norm(target - q))
        u_goal = (target - q) / gap
        side = mline_side(state.origin, target, q)
        events: list[tuple[EventKind, str]] = []
        if state.follow is not None:
            crossed = side == 0 or (state.mline_sign != 0 and side != state.mline_sign)
            state.mline_sign = side
            if crossed and gap < state.follow.hit_gap - self.step:
                events.append((EventKind.LEAVE, f"m-line {state.follow.hit_gap - gap:.2f} m closer than the hit"))
                state.follow = None
            else:
                return self.follow(state.follow, view)
        state.mline_sign = side
        if p.true_distance.size:
            nxt = p.clearance_at(q + self.step * u_goal)[0]
            if nxt < self.wall_distance and nxt < p.clearance:
                state.follow = FollowState(q.copy(), gap, self.wall_distance)
                d = self.follow(state.follow, view)
                hit = (EventKind.HIT, f"clearance {p.clearance:.2f} m")
                return Decision(d.direction, d.length, d.mode, 0.0, (*events, hit, *d.events), d.status, d.message)
        return Decision(u_goal, self.step, Mode.BUG2, events=tuple(events))


def mline_side(origin: np.ndarray, target: np.ndarray, q: np.ndarray) -> int:
    """-1, 0 or +1: which side of the line origin->target the point lies on (0 within 1e-9 m)."""
    axis = target - origin
    n = float(np.linalg.norm(axis))
    if n < 1e-12:
        return 0
    cross = (axis[0] * (q[1] - origin[1]) - axis[1] * (q[0] - origin[0])) / n
    return 0 if abs(cross) < 1e-9 else (1 if cross > 0 else -1)


@dataclass
class _Bug2State:
    origin: np.ndarray
    follow: FollowState | None = None
    mline_sign: int = 0
