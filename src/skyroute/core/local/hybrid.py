"""Paper B's improved APF (Table 1): a potential field that hands over to Bug2 wall following when stuck."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..params import InstanceOf, Interval, Param
from ..plan import Status
from ..scenario import Scenario
from ._stepper import Decision, EventKind, LocalPlanner, Mode, Perception, RunContext, View
from .apf import APFState, PotentialField
from .bug2 import Bug2, FollowState, mline_side, require_2d


def ray_clearance(p: Perception, q: np.ndarray, target: np.ndarray, which: int, step: float) -> tuple[float, float]:
    """Smallest clearance (m) to perceived body ``which`` along the straight line towards the target,
    and that body's clearance at the target (``inf`` when the line stops at the sensor's range first).

    Sampled every ``step`` up to the target or the current detection range, whichever is nearer: the
    sensor knows nothing beyond.
    """
    gap = float(np.linalg.norm(target - q))
    if gap <= 1e-12:
        return math.inf, math.inf
    reach = min(gap, p.range_m)
    s = np.linspace(step, reach, max(2, math.ceil(reach / step))) if reach > step else np.array([reach])
    c = p.clearance_at(q + s[:, None] * ((target - q) / gap), which)
    at_target = float(c[-1]) if reach >= gap else math.inf
    return float(c.min()), at_target


class PotentialFieldBug2(LocalPlanner):
    """APF; on a local minimum or a timeout, Bug2 wall following; back to APF once the way is clear.

    Paper B Table 1, with the decisions the paper leaves open (its ambiguity 15) made as follows.

    - Hand-over to Bug2. The obstacle in question is the nearest perceived body. A timer runs while
      it is "encountered" (closer than ``bug2.wall_distance``, Bug2's own hit distance, or repelling)
      and blocks the way (flying straight to the target would collide with it). On an APF local
      minimum, or when the timer reaches ``timeout_s``, the UAV follows that obstacle like Bug2, on
      ``bug2.side`` at ``follow_distance``.
    - Back to APF, at whichever comes first: the goal direction is clear past the followed obstacle
      (the straight line to the target keeps 95% of the distance held from it: Paper B Fig. 1's
      leave point q_L2, earlier than Bug2's q_L1), or Bug2's own rule (back on the line from the
      hand-over point to the target, closer to the target than the hand-over point). Other
      obstacles on the way are then the potential field's business.
    - Traps. If the field leads back to an earlier hand-over point (within two steps), the early
      leave was premature: that episode leaves by Bug2's rule only, which guarantees progress; a
      third hand-over there ends with LOCAL_MINIMUM. Following that loops or stalls halves the held
      distance (down to one ``bug2.step``) and goes on; at that floor it ends with NO_PATH.

    2D only.

    Parameters
    ----------
    apf : PotentialField, default PotentialField()
    bug2 : Bug2, default Bug2()
    timeout_s : float or None, default None
        APF time budget (simulated s) while an encountered obstacle blocks the way. None: the time to fly
        ``apf.rho0`` at the vehicle's speed, i.e. one influence radius.
    follow_distance : float or None, default None
        Clearance held while following (m). None: the clearance where the APF handed over (at least
        one ``bug2.step``), capped at ``bug2.wall_distance``: the contour through the hand-over point
        exists even amid clutter, where the wall-distance contour may be out of local reach. Give
        ``bug2.wall_distance`` to follow exactly as Bug2 does.
    """

    name = "apf-bug2"
    modes = (Mode.APF, Mode.BUG2)
    PARAMS = {
        "apf": Param(InstanceOf(PotentialField)),
        "bug2": Param(InstanceOf(Bug2)),
        "timeout_s": Param(Interval(float, 0, None, closed="left", allow_none=True), doc="s"),
        "follow_distance": Param(Interval(float, 0, None, allow_none=True), search=(0.5, 10.0), doc="m"),
    }

    def __init__(
        self,
        apf: PotentialField | None = None,
        bug2: Bug2 | None = None,
        timeout_s: float | None = None,
        follow_distance: float | None = None,
    ):
        self.apf = PotentialField() if apf is None else apf
        self.bug2 = Bug2() if bug2 is None else bug2
        self.timeout_s = timeout_s
        self.follow_distance = follow_distance
        self._validate_params()

    @property
    def nominal_step(self) -> float:
        return min(self.apf.nominal_step, self.bug2.nominal_step)

    def check_scenario(self, scenario: Scenario) -> None:
        require_2d(self, scenario)

    def _start(self, ctx: RunContext) -> _HybridState:
        budget = self.timeout_s if self.timeout_s is not None else self.apf.rho0 / ctx.speed
        return _HybridState(self.apf._start(ctx), budget)

    def _decide(self, state: _HybridState, view: View) -> Decision:
        follow = state.follow
        if follow is not None:
            leave = self._leave(follow, view)
            if leave is not None:
                state.follow = None
                state.apf.detector.reset()
                state.timer = 0.0
                d = self._apf_step(state, view)
                events = ((EventKind.LEAVE, leave), (EventKind.SWITCH, "BUG2->APF"), *d.events)
                return Decision(d.direction, d.length, d.mode, d.repulsion, events, d.status, d.message)
            return self._follow(follow, view)
        return self._apf_step(state, view)

    def _follow(self, follow: FollowState, view: View) -> Decision:
        """Bug2's wall-following step; when it loops or stalls (the held contour closes round a pocket
        the APF squeezed into), halve the held distance, down to one step, and go on."""
        d = self.bug2.follow(follow, view)
        while d.status is Status.NO_PATH and follow.distance > self.bug2.step and view.perception.nearest is not None:
            follow.distance = max(self.bug2.step, 0.5 * follow.distance)
            follow.recent.clear()
            follow.anchor, follow.left_anchor = None, False
            d = self.bug2.follow(follow, view)
        return d

    def _leave(self, follow: FollowState, view: View) -> str | None:
        """Why wall following ends here, or None to go on."""
        q, target, p = view.position, view.target, view.perception
        gap = float(np.linalg.norm(target - q))
        side = mline_side(follow.hit, target, q)
        crossed = side == 0 or (follow.mline_sign != 0 and side != follow.mline_sign)
        follow.mline_sign = side
        if crossed and gap < follow.hit_gap - self.bug2.step:
            return "back on the line hit->target, closer than the hit (Bug2 rule)"
        if follow.strict or follow.flown < self.bug2.wall_distance:
            return None
        at = np.flatnonzero(p.index == follow.body)
        if at.size == 0:
            return "followed obstacle out of sight"
        j = int(at[0])
        held = min(follow.distance, float(p.true_distance[j]))
        along, at_target = ray_clearance(p, q, target, j, self.bug2.step)
        # A target close to the followed obstacle is still reachable: never ask for more than it has.
        return "goal direction clear" if along >= 0.95 * min(held, at_target) else None

    def _blocked(self, view: View) -> bool:
        p, j = view.perception, view.perception.nearest
        if j is None:
            return False
        rho0 = np.where(np.isnan(p.influence), self.apf.rho0, p.influence)
        near = p.true_distance[j] < self.bug2.wall_distance or bool(np.any(p.distance <= rho0))
        return near and ray_clearance(p, view.position, view.target, j, self.bug2.step)[0] <= 0.0

    def _apf_step(self, state: _HybridState, view: View) -> Decision:
        q, p = view.position, view.perception
        u, length, rep, stuck = self.apf._propose(state.apf, view)
        blocked = self._blocked(view)
        state.timer = state.timer + view.dt_s if blocked else 0.0
        why = stuck if stuck is not None else ("APF timeout" if blocked and state.timer >= state.budget else None)
        if why is None:
            return Decision(u, length, Mode.APF, rep)
        visits = sum(np.linalg.norm(q - s) <= 2 * self.nominal_step for s in state.switches)
        if visits >= 2:
            msg = f"APF led back to the same trap twice ({why})"
            return Decision(None, 0.0, Mode.APF, rep, ((EventKind.LOCAL_MINIMUM, msg),), Status.LOCAL_MINIMUM, msg)
        state.switches.append(q.copy())
        j = p.nearest
        body = int(p.index[j]) if j is not None else -1
        held = self.follow_distance
        if held is None:  # the contour through the hand-over point: it exists even amid clutter
            held = min(self.bug2.wall_distance, max(p.clearance, self.bug2.step))
        state.follow = FollowState(q.copy(), float(np.linalg.norm(view.target - q)), held, body=body, strict=visits == 1)
        d = self._follow(state.follow, view)
        rule = ", Bug2 leave rule" if visits == 1 else ""
        events = ((EventKind.SWITCH, f"APF->BUG2 ({why}{rule})"), (EventKind.HIT, f"clearance {p.clearance:.2f} m"), *d.events)
        return Decision(d.direction, d.length, d.mode, rep, events, d.status, d.message)


@dataclass
class _HybridState:
    apf: APFState
    budget: float
    timer: float = 0.0
    follow: FollowState | None = None
    switches: list = field(default_factory=list)
