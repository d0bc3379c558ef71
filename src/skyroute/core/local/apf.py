"""Khatib's artificial potential field (Paper B Eqs. 1-4), with Paper A's escape rule near the goal."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..params import Boolean, Interval, Param
from ..plan import Status
from ._stepper import Decision, EventKind, LocalPlanner, Mode, Perception, RunContext, View

_RHO_EPS = 1e-9  # m; the loop stops on contact, this only guards the division


class PotentialField(LocalPlanner):
    """Artificial potential field: one fixed-length step per iteration along the resultant force.

    ``F = lambda * (q_goal - q) + sum_i eta * (1/rho_i - 1/rho0_i) / rho_i**2 * grad(rho_i)`` over the
    perceived bodies with ``rho_i <= rho0_i`` (Paper B Eqs. 2 and 4); rho_i is the surface clearance
    (m) and ``rho0_i`` is ``rho0``, or the sensor's expanded radius for obstacles remembered during a
    fault. Only the direction ``F/|F|`` moves the vehicle, so the path depends on ``eta / lambda_``
    (units m^3), not on either alone.

    Escape rule (Paper A, reconstructed): within ``escape_radius`` of the goal the attraction gain
    rises as ``lambda * escape_radius / d_goal`` (a constant pull ``lambda * escape_radius``) and, with
    ``escape_scale_repulsion``, the repulsion gain falls as ``eta * (d_goal / escape_radius)**2``, so
    the field's minimum sits at the goal even with an obstacle close to it. The fall is quadratic
    rather than formulas.md's linear example: with a large ``eta / lambda_`` a linear fall still leaves
    an equilibrium most of a metre short of the goal.

    Safe step: towards a perceived body the step is shortened to close at most half its clearance
    (exact for convex bodies, whose distance is convex outside them).

    Local minimum (status ``LOCAL_MINIMUM``, never an endless loop), checked every step:
    the resultant is below ``force_tol * |F_att|``; or the distance to the target has not shrunk by
    ``progress_tol`` (m) for ``window`` steps; or over the last ``window`` steps the net displacement
    is below ``oscillation_ratio`` times the distance flown (the UAV dithers in place).

    Parameters
    ----------
    step : float, default 0.5
        Step length (m).
    lambda_ : float, default 1.0
        Attraction gain lambda (1/m in force units).
    eta : float, default 800.0
        Repulsion gain eta (m^3 in the same units). Paper B's Tables 2 and 5 give 6.0 and 5.5 next
        to lambda = 1.2 and 1.0 in unstated units; read in metres, that repulsion is negligible beyond
        about 1 m whenever the goal is more than a few metres away. 800 makes the field balance a goal
        some 30 m away at about 2 m from a surface.
    rho0 : float, default 3.0
        Influence radius rho0 (m) (Paper B Table 5).
    escape_radius : float or None, default None
        Paper A's goal threshold d_th (m); None disables the escape rule.
    escape_scale_repulsion : bool, default True
    window : int, default 20
        Steps of the no-progress and oscillation windows.
    force_tol, progress_tol, oscillation_ratio : float, defaults 1e-3, 1e-3 m, 0.15
    disturbance : float, default 0.0
        Std of a random lateral perturbation of the unit direction (Paper B's "lateral disturbance");
        drawn from the simulation's seeded generator.
    """

    name = "apf"
    modes = (Mode.APF,)
    PARAMS = {
        "step": Param(Interval(float, 0, None), search=(0.1, 2.0), doc="m"),
        "lambda_": Param(Interval(float, 0, None), search=(0.1, 10.0)),
        "eta": Param(Interval(float, 0, None), search=(1.0, 1e4)),
        "rho0": Param(Interval(float, 0, None), search=(1.0, 10.0), doc="m"),
        "escape_radius": Param(Interval(float, 0, None, allow_none=True), search=(1.0, 20.0), doc="m"),
        "escape_scale_repulsion": Param(Boolean()),
        "window": Param(Interval(int, 2, None, closed="left"), search=(5, 100)),
        "force_tol": Param(Interval(float, 0, 1, closed="left")),
        "progress_tol": Param(Interval(float, 0, None, closed="left"), doc="m"),
        "oscillation_ratio": Param(Interval(float, 0, 1, closed="left")),
        "disturbance": Param(Interval(float, 0, None, closed="left"), search=(0.0, 1.0)),
    }

    def __init__(
        self,
        step: float = 0.5,
        lambda_: float = 1.0,
        eta: float = 800.0,
        rho0: float = 3.0,
        escape_radius: float | None = None,
        escape_scale_repulsion: bool = True,
        window: int = 20,
        force_tol: float = 1e-3,
        progress_tol: float = 1e-3,
        oscillation_ratio: float = 0.15,
        disturbance: float = 0.0,
    ):
        self.step = step
        self.lambda_ = lambda_
        self.eta = eta
        self.rho0 = rho0
        self.escape_radius = escape_radius
        self.escape_scale_repulsion = escape_scale_repulsion
        self.window = window
        self.force_tol = force_tol
        self.progress_tol = progress_tol
        self.oscillation_ratio = oscillation_ratio
        self.disturbance = disturbance
        self._validate_params()

    # ---- the force law ---------------------------------------------------------------------

    def forces(self, q: np.ndarray, target: np.ndarray, perception: Perception) -> tuple[np.ndarray, np.ndarray]:
        """Attractive and summed repulsive force at ``q`` ((dim,), (dim,)) for what is perceived."""
        delta = target - q
        d_goal = float(np.linalg.norm(delta))
        lam, eta = self.lambda_, self.eta
        if self.escape_radius is not None and d_goal <= self.escape_radius:
            lam = lam * self.escape_radius / max(d_goal, _RHO_EPS)
            if self.escape_scale_repulsion:
                eta = eta * (d_goal / self.escape_radius) ** 2
        f_att = lam * delta
        if perception.distance.size == 0:
            return f_att, np.zeros_like(q)
        rho0 = np.where(np.isnan(perception.influence), self.rho0, perception.influence)
        rho = np.maximum(perception.distance, _RHO_EPS)
        mag = np.where(rho <= rho0, eta * (1.0 / rho - 1.0 / rho0) / rho**2, 0.0)
        return f_att, mag @ perception.gradient

    # ---- stepping --------------------------------------------------------------------------

    def _start(self, ctx: RunContext) -> APFState:
        return APFState(ctx.rng, _StallDetector(self.window, self.progress_tol, self.oscillation_ratio))

    def _propose(self, state: APFState, view: View) -> tuple[np.ndarray, float, float, str | None]:
        """(unit direction, step length, |F_rep|, reason if stuck) for one APF step."""
        q, p = view.position, view.perception
        f_att, f_rep = self.forces(q, view.target, p)
        force = f_att + f_rep
        rep = float(np.linalg.norm(f_rep))
        norm = float(np.linalg.norm(force))
        gap = float(np.linalg.norm(view.target - q))
        if norm <= self.force_tol * float(np.linalg.norm(f_att)):
            return np.zeros_like(q), 0.0, rep, f"resultant force {norm:.3g} balances attraction"
        u = force / norm
        if self.disturbance > 0:
            u = _perturb(u, self.disturbance, state.rng)
        length = self.step
        if p.distance.size:
            closing = p.gradient @ u  # < 0: moving towards that body
            towards = closing < -1e-12
            if towards.any():
                length = min(length, float(np.min(0.5 * p.distance[towards] / -closing[towards])))
        reason = state.detector.update(q, gap, length)
        return u, length, rep, reason

    def _decide(self, state: APFState, view: View) -> Decision:
        u, length, rep, stuck = self._propose(state, view)
        if stuck is not None:
            return Decision(None, 0.0, Mode.APF, rep, ((EventKind.LOCAL_MINIMUM, stuck),), Status.LOCAL_MINIMUM, stuck)
        return Decision(u, length, Mode.APF, rep)


def _perturb(u: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """``u`` plus a Gaussian push perpendicular to it, renormalised."""
    r = rng.standard_normal(u.size)
    r -= (r @ u) * u
    v = u + sigma * r
    n = np.linalg.norm(v)
    return v / n if n > 1e-12 else u


@dataclass
class _StallDetector:
    """No progress towards the target, or dithering in place, over a window of steps."""

    window: int
    progress_tol: float
    oscillation_ratio: float
    best: float = np.inf
    since_best: int = 0
    positions: deque = field(default_factory=deque)
    lengths: deque = field(default_factory=deque)

    def reset(self) -> None:
        self.best, self.since_best = np.inf, 0
        self.positions.clear()
        self.lengths.clear()

    def update(self, q: np.ndarray, gap: float, length: float) -> str | None:
        if gap < self.best - self.progress_tol:
            self.best, self.since_best = gap, 0
        else:
            self.since_best += 1
        self.positions.append(q.copy())
        self.lengths.append(length)
        if len(self.positions) > self.window:
            self.positions.popleft()
            self.lengths.popleft()
        if self.since_best >= self.window:
            return f"no progress towards the target for {self.since_best} steps"
        if len(self.positions) == self.window:
            flown = float(sum(list(self.lengths)[:-1]))
            net = float(np.linalg.norm(self.positions[-1] - self.positions[0]))
            if flown > 0 and net < self.oscillation_ratio * flown:
                return f"oscillating: moved {net:.3g} m net over {flown:.3g} m flown in {self.window} steps"
        return None


@dataclass
class APFState:
    """Per-run state of a potential-field planner (the hybrid planner carries one)."""

    rng: np.random.Generator
    detector: _StallDetector
