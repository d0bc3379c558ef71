"""The flight loop of ``fly``: the route ahead of the vehicle and the step-by-step loop that flies it,
senses, judges the rest of the route, replans and records (see ``executor.py`` for the rules)."""

from __future__ import annotations

import math
import time

import numpy as np

from ..core.plan import Termination
from ..core.polyline import arc_length
from ..core.problem import judging_cost
from ..core.status import honest
from .flight import Flight, FlightEvent, FlightEventKind, FlightStatus, Replan
from .follow import Polyline
from .knowledge import HazardChecker, exposure, threat_integral, true_clearance
from .mission import Mission, rejoin_candidates
from .replan import local
from .window import route_objective, window

_RETRY_STEPS = 4  # control steps between replanning attempts while a hazard stays unsolved


class Route:
    """The route ahead: ``points[0]`` is the vehicle; ``arc_g`` the arc length (m) on the global trajectory
    of on-trajectory vertices (NaN on a piece); ``piece`` the accepted-replan number of piece vertices (-1 else)."""

    def __init__(self, points: np.ndarray, arc_g: np.ndarray, piece: np.ndarray):
        self.points, self.arc_g, self.piece = points, arc_g, piece

    @property
    def q(self) -> np.ndarray:
        return self.points[0]

    @property
    def done(self) -> bool:
        return len(self.points) == 1

    def times(self, t: float, speed: float) -> np.ndarray:
        return t + arc_length(self.points) / speed

    def next_global_arc(self) -> float:
        """Arc length (m) of the first global-trajectory vertex ahead (the vehicle's own when on it)."""
        finite = np.flatnonzero(np.isfinite(self.arc_g))
        return float(self.arc_g[finite[0]])

    def advance(self, d: float) -> list[tuple[np.ndarray, float, int]]:
        """Fly ``d`` m; returns (point, distance from the old position m, merged piece number or -1) for each
        corner passed and the new position, in order."""
        out = []
        flown = 0.0
        while len(self.points) > 1:
            seg = self.points[1] - self.points[0]
            L = float(np.linalg.norm(seg))
            if flown + L <= d + 1e-12:  # reach the next vertex
                flown += L
                merged = int(self.piece[1]) if self.piece[1] >= 0 and np.isfinite(self.arc_g[1]) else -1
                self.points, self.arc_g, self.piece = self.points[1:], self.arc_g[1:], self.piece[1:]
                out.append((self.points[0].copy(), flown, merged))
                if flown >= d - 1e-12:
                    return out
                continue
            f = (d - flown) / L
            q = self.points[0] + f * seg
            a0, a1 = self.arc_g[0], self.arc_g[1]
            self.points = np.vstack([q[None, :], self.points[1:]])
            # between two trajectory vertices the vehicle is on the trajectory: interpolate its arc length
            self.arc_g = np.r_[a0 + f * (a1 - a0) if np.isfinite(a0) and np.isfinite(a1) else np.nan, self.arc_g[1:]]
            self.piece = np.r_[self.piece[1], self.piece[1:]]  # q lies on the segment leading to vertex 1
            out.append((q.copy(), d, -1))
            return out
        return out

    def splice(self, route: np.ndarray, s_merge: float, glob: Polyline, number: int, n_piece: int) -> None:
        """Replace the route by ``route`` (``n_piece`` piece vertices, the last at ``s_merge`` on the trajectory)."""
        rest = glob.arc[glob.arc > s_merge + 1e-9]  # the vertices ``Polyline.after`` keeps
        self.points = route
        self.arc_g = np.r_[np.full(n_piece - 1, np.nan), s_merge, rest]
        self.piece = np.r_[np.full(n_piece, number), np.full(len(route) - n_piece, -1)]


class Flyer:
    """One flight's loop state (the records grow as the vehicle flies)."""

    def __init__(self, ms: Mission, strategy: str, threshold: float, termination: Termination | None,
                 common: dict, gplan, traj, t_wall: float):
        self.ms, self.strategy, self.threshold = ms, strategy, threshold
        self.common, self.gplan, self.traj, self.t_wall = common, gplan, traj, t_wall
        g = ms.glob
        self.route = Route(g.points.copy(), g.arc.copy(), np.full(len(g.points), -1))
        cap = int(math.ceil(20.0 * g.length / ms.step)) + 100
        self.termination = (termination or Termination(max_iterations=cap)).restart()
        self.path: list[np.ndarray] = []
        self.times: list[float] = []
        self.clearance: list[float] = []
        self.events: list[FlightEvent] = []
        self.replans: list[Replan] = []
        self.checker: HazardChecker | None = None  # known bodies and avoided threats
        self.bodies_checker: HazardChecker | None = None  # known bodies only: what LOITER is about
        self.checked = -1  # knowledge version last judged
        self.costed: set[int] = set()  # threat events already weighed
        self.costly: tuple[int, ...] = ()  # threat events that triggered the last cost replan
        self.pending: str | None = None  # trigger of an unsolved hazard
        self.last_try = -(10**9)
        self.heading = g.points[1] - g.points[0]

    # ---- records ----------------------------------------------------------------------------

    def record(self, q: np.ndarray, t: float) -> float:
        c = true_clearance(self.ms.scenario, q, t)
        self.path.append(np.asarray(q, float).copy())
        self.times.append(t)
        self.clearance.append(c)
        return c

    def event(self, kind: FlightEventKind, detail: str = "", index: int | None = None) -> None:
        i = len(self.path) - 1
        self.events.append(FlightEvent(kind, i, self.times[i], tuple(float(x) for x in self.path[i]), detail, index))

    def finish(self, status: FlightStatus, message: str) -> Flight:
        s = self.ms.scenario
        path = np.asarray(self.path, float).reshape(-1, s.dim)
        if status is FlightStatus.SUCCESS and len(path) > 1:
            status, message = honest(status, judging_cost(s).evaluate(path).violations, message)
        times = np.asarray(self.times, float)
        exp = exposure(s, path, times, self.ms.cost.sample_spacing)
        glob = self.ms.glob.points.copy()
        for a in (path, times, glob):
            a.setflags(write=False)
        clearance = np.asarray(self.clearance, float)
        clearance.setflags(write=False)
        return Flight(status=status, message=message, waypoints=path, times=times, clearance=clearance, exposure=exp,
                      exposure_normalized=exp / self.ms.cost.normalizer.threat_max, events=tuple(self.events),
                      replans=tuple(self.replans), global_plan=self.gplan, global_path=glob,
                      global_trajectory=self.traj, wall_time_s=time.perf_counter() - self.t_wall, **self.common)

    # ---- the loop ---------------------------------------------------------------------------

    def run(self) -> Flight:
        ms, route = self.ms, self.route
        t = 0.0
        self.record(route.q, t)
        for k in range(self.termination.max_iterations + 1 if self.termination.max_iterations is not None else 10**7):
            for kind, detail, index in ms.knowledge.observe(t, route.q):
                self.event(FlightEventKind(kind), detail, index)
            if self.strategy != "none":
                stop = self.judge(k, t)
                if stop is not None:
                    return stop
            if self.termination.done(k):
                self.event(FlightEventKind.TIMEOUT, f"termination after {k} steps")
                return self.finish(FlightStatus.TIMEOUT, f"termination after {k} control steps")
            q_old = route.q.copy()
            for point, flown, merged in route.advance(ms.step):
                c = self.record(point, t + flown / ms.speed)
                if merged >= 0:
                    self.event(FlightEventKind.REJOIN, f"piece {merged} merged onto the global trajectory")
                if c < 0:
                    self.event(FlightEventKind.COLLISION, f"true clearance {c:.3f} m")
                    return self.finish(FlightStatus.COLLISION, f"collision at t = {self.times[-1]:.2f} s: "
                                                               f"true clearance {c:.3f} m")
            t = self.times[-1]
            moved = route.q - q_old
            if np.linalg.norm(moved) > 1e-12:
                self.heading = self.path[-1] - self.path[-2]
            if route.done:
                self.event(FlightEventKind.GOAL, "goal reached")
                return self.finish(FlightStatus.SUCCESS, f"goal reached at t = {t:.2f} s")
        return self.finish(FlightStatus.TIMEOUT, "step cap reached")  # pragma: no cover - termination fires first

    def judge(self, k: int, t: float) -> Flight | None:
        """Judge the route if knowledge changed (or retry an unsolved hazard); replan; LOITER when stuck."""
        ms, route = self.ms, self.route
        kn = ms.knowledge
        changed = kn.version != self.checked
        if not changed and self.pending is None:
            return None
        times = route.times(t, ms.speed)
        why_cost = ""
        if changed:
            why_cost = self.weigh_threats(times)
            self.rebuild()
        bad, labels = self.bodies_checker.unsafe_segments(route.points, times)
        if bad.any():
            trigger, detail = "hazard", f"route meets {', '.join(labels)}"
        elif why_cost or (changed and self.checker is not self.bodies_checker
                          and self.checker.unsafe_segments(route.points, times)[0].any()):
            trigger, detail = "cost", why_cost or "route crosses an avoided threat"
        else:
            self.pending = None
            return None
        if changed or self.pending is None:
            self.event(FlightEventKind.HAZARD, detail)
        if not changed and k - self.last_try < _RETRY_STEPS:
            return self.hold_if_blocked(bad, times, t)
        self.last_try = k
        if self.replan(trigger, t):
            self.pending = None
            return None
        if trigger == "cost":  # no piece round the threat passed: keep flying, accept the exposure
            for tr in kn.known("threat"):
                tr.avoid = False
            kn.version += 1
            self.rebuild()
            self.pending = None
            return None
        self.pending = trigger
        return self.hold_if_blocked(bad, times, t)

    def rebuild(self) -> None:
        """Checkers for the current knowledge: with avoided threats (what replans keep out of), and bodies only."""
        kn, ms = self.ms.knowledge, self.ms
        self.checked = kn.version
        self.checker = HazardChecker(kn, ms.margin, include_avoid=True)
        avoided = any(tr.avoid for tr in kn.known("threat"))
        self.bodies_checker = HazardChecker(kn, ms.margin, include_avoid=False) if avoided else self.checker

    def hold_if_blocked(self, bad: np.ndarray, times: np.ndarray, t: float) -> Flight | None:
        """LOITER when the first unsafe segment starts within a control step."""
        if not bad.any():
            return None
        j = int(np.flatnonzero(bad)[0])
        ahead = (times[j] - t) * self.ms.speed
        if ahead > 1.5 * self.ms.step:
            return None
        msg = (f"hazard {ahead:.2f} m ahead and no verified safe piece after "
               f"{sum(1 for r in self.replans if not r.accepted)} failed attempt(s): "
               f"{self.replans[-1].message if self.replans else 'no attempt'}; holding at the last safe point")
        self.event(FlightEventKind.LOITER, msg)
        return self.finish(FlightStatus.LOITER, msg)

    def weigh_threats(self, times: np.ndarray) -> str:
        """Why newly known threats make the route too costly ('' if they do not): they raise its normalised
        threat term past the threshold. For ``local`` they become avoided (no-go discs)."""
        kn, ms = self.ms.knowledge, self.ms
        new = {tr.index for tr in kn.known("threat")} - self.costed
        if not new:
            return ""
        self.costed |= new
        spacing = ms.cost.sample_spacing
        before = threat_integral(kn.timed_threats(exclude=new), self.route.points, times, spacing)
        after = threat_integral(kn.timed_threats(), self.route.points, times, spacing)
        rise = (after - before) / ms.cost.normalizer.threat_max
        if rise <= self.threshold:
            return ""
        self.costly = tuple(sorted(new))
        if self.strategy == "local":  # Paper B knows no costs: a threat worth avoiding is a no-go disc
            for i in new:
                kn.tracks[i].avoid = True
            kn.version += 1
        names = ", ".join(kn.tracks[i].label for i in sorted(new))
        return f"{names} raise the remaining threat term by {rise:.3f} (> {self.threshold:g})"

    def replan(self, trigger: str, t: float) -> bool:
        """One replanning attempt; splices the piece and returns True when one is accepted."""
        ms, route = self.ms, self.route
        number = len(self.replans)
        q = route.q.copy()
        u = self.heading / np.linalg.norm(self.heading)
        self.event(FlightEventKind.REPLAN_START, f"#{number} {self.strategy} ({trigger})")
        t0 = time.perf_counter()
        s_lo = route.next_global_arc()
        # A costly threat is no body: the window must still reach past its range of effect.
        zones = tuple(ms.knowledge.tracks[i].shape_at(t) for i in self.costly) if trigger == "cost" else ()
        cands = rejoin_candidates(ms, q, t, s_lo, self.checker, zones)
        if self.strategy == "local":
            new, out = local(ms, q, u, t, cands, self.checker, number)
        else:
            judge = None
            if trigger == "cost":  # a threat is no hazard: only a cheaper route is worth flying
                flown = np.asarray(self.path, float)
                old_j = route_objective(ms, np.vstack([flown, route.points[1:]]), t)

                def judge(new_route, flown=flown, old_j=old_j):
                    new_j = route_objective(ms, np.vstack([flown, new_route[1:]]), t)
                    return None if new_j < old_j else f"no cheaper route: objective {new_j:.4f} >= {old_j:.4f}"

            new, out = window(ms, q, u, t, cands, self.checker, number, route.points, zones, judge)
        wall = time.perf_counter() - t0
        ok = new is not None
        piece = out.piece if ok else np.zeros((0, ms.scenario.dim))
        rejoin = ms.glob.at(out.s_merge) if ok else None
        self.replans.append(Replan(number, self.strategy, trigger, t, q, ok, out.message, wall, piece, rejoin,
                                   out.s_merge if ok else None, out.attempts,
                                   out.verification.to_dict() if ok and out.verification is not None else None))
        self.event(FlightEventKind.REPLAN_END, f"#{number} {'accepted' if ok else 'failed'} in {wall:.3f} s: {out.message}")
        if ok:
            route.splice(new, out.s_merge, ms.glob, number, len(out.piece))
        return ok
