"""The corridor loop: separating planes at the current path, one IPOPT solve, independent verification.

Each round linearises every nearby convex piece at the current path (:class:`~.corridor.Corridor`), sets
the planes as parameters of the cached model (:mod:`.model`) and re-solves from the last solution. Each
round's solution is clear of every convex piece in its slots by construction, so it is normally
verified at once; the loop then only tightens the planes towards the optimum and stops when the
objective no longer moves, at ``max_rounds`` or when the effort (time or iterations) runs out. A piece
that a solution still enters (it was not in that segment's slots) is pinned to the segment, and the
round is solved again.

The planes and the ramps they carry are a model of the clearance linearised at the round's path, exact
there and pessimistic away from it. A first round that ends above its start's weighted cost has trusted
that model too far; it is solved again inside a box of half its largest move (the trust-region step of
sequential convex programming), up to :data:`~.setup.TRUST_RETRIES` times. On 20 unseen random 3D worlds
this turned 4 of 4 fallbacks whose NLP had ended above its own start into successes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core.collision import CollisionWorld
from .corridor import Corridor
from .deadline import Effort
from .model import model_for
from .setup import CONVERGED, TRUST_RETRIES, Setup
from .verify import Tolerances, Verification, verify

REGRESSED = 5e-3
"""A round whose weighted cost rose by more than this fraction over the best round's has regressed (a
converged round moves by less than :data:`~.setup.CONVERGED` either way)."""


@dataclass
class LoopOutcome:
    """Result of :func:`optimise`: the waypoints returned, whether they verified, and how it went."""

    waypoints: np.ndarray
    verified: bool
    verification: Verification | None
    return_status: str
    message: str
    iterations: int = 0
    solve_time_s: float = 0.0
    rounds: int = 0
    build_s: float = 0.0
    built: bool = False
    timed_out: bool = False
    infeasible: bool = False
    binding: str | None = None
    n_constraints: int = 0
    n_variables: int = 0
    pinned: int = 0  # (segment, piece) pairs pinned after a solution entered a piece outside its slots
    retries: int = 0  # first-round solves repeated inside a trust box (see _trust_retries)
    polished: int = 0  # warm rounds solved again to IPOPT's tolerance after an early stop (see _polished)
    repinned: int = 0  # rounds solved again with a piece they entered pinned to its segment
    planes: int = 0  # active separating planes in the last round
    stats: dict = field(default_factory=dict)
    history: list = field(default_factory=list)


class _Rounds:
    """One model's rounds for one scenario: the parameters, bounds and corridor they share."""

    def __init__(self, setup: Setup, world: CollisionWorld, reach: float, tolerances: Tolerances | None,
                 polish: bool = False):
        try:
            self.model, built = model_for(setup.key)
        except RuntimeError as exc:  # CasADi refuses an IPOPT option while building the solver
            if not setup.key.ipopt:
                raise
            raise ValueError(_rejected(setup.key.ipopt, str(exc))) from exc
        self.setup, self.world, self.tolerances = setup, world, tolerances
        self.p = setup.parameters(self.model)
        self.lbx, self.ubx, self.lbg, self.ubg = setup.bounds(self.model)
        self.corridor = Corridor(setup.scenario, setup.key.slots, reach)
        self.built, self.polish = built, polish

    def solve(self, out: LoopOutcome, rnd: int, path: np.ndarray, x: np.ndarray, lam: tuple, effort: Effort,
              trust: float = math.inf, polish: bool = False):
        """Planes at ``path``, one IPOPT solve from ``x`` (and multipliers ``lam``), waypoints within
        ``trust`` (m) of ``path``, to IPOPT's tolerance if ``polish``; tallies ``out``."""
        setup, model, p = self.setup, self.model, self.p
        planes, clearance, chosen = self.corridor.planes(path)
        setup.set_planes(model, p, planes, clearance, chosen, self.corridor, path)
        lbx, ubx = setup.set_ground(model, p, path, self.lbx, self.ubx)
        lbx, ubx = setup.trust_box(path, lbx, ubx, trust)
        out.planes = sum(len(c) for c in chosen)
        lam_g = None if lam[0] is None else self._carry(lam[0], lam[2], chosen)
        sol = model.solve(x, p, lbx, ubx, self.lbg, self.ubg, lam_g0=lam_g, lam_x0=lam[1], effort=effort,
                          polish=polish or (self.polish and lam[0] is None))
        sol.chosen = chosen
        if sol.return_status == "Invalid_Option":  # a value IPOPT accepts by type but not at solve time
            raise ValueError(_rejected(setup.key.ipopt, "IPOPT returned Invalid_Option"))
        out.rounds, out.iterations, out.solve_time_s = rnd, out.iterations + sol.iterations, out.solve_time_s + sol.time_s
        out.return_status, out.stats = sol.return_status, sol.stats
        return sol, setup.to_path(sol.x)

    def _carry(self, lam_g: np.ndarray, before: list[list[int]], now: list[list[int]]) -> np.ndarray:
        """The last round's multipliers with each plane row's moved to the slot its piece holds now (0 for
        a piece new to the segment). Left in place, a touching plane's multiplier lands on another
        piece's row whenever the slots are re-ranked, and the warm round starts far from a KKT point."""
        lam_g = np.array(lam_g, float)
        K = self.setup.key.slots
        for name in ("planes_start", "planes_end"):
            sl = self.model.rows.slices[name]
            old = lam_g[sl].reshape(-1, K)
            new = np.zeros_like(old)
            for i, (was, js) in enumerate(zip(before, now, strict=True)):
                for k, j in enumerate(js):
                    if j in was:
                        new[i, k] = old[i, was.index(j)]
            lam_g[sl] = new.ravel()
        return lam_g

    def failed(self, out: LoopOutcome, rnd: int, sol, cand: np.ndarray, best) -> str:
        """Record an unsuccessful solve; the best earlier round stands if it verifies. Returns the reason."""
        out.timed_out = sol.return_status == "User_Requested_Stop" or sol.stopped is not None
        stopped = f" ({sol.stopped or 'time limit'})" if out.timed_out else ""
        reason = f"IPOPT: {sol.return_status} in round {rnd}{stopped}"
        out.history.append({"round": rnd, "status": sol.return_status, "iterations": sol.iterations})
        if best is not None:
            v = verify(self.setup.scenario, best[1], self.world, self.tolerances)
            out.waypoints, out.verification, out.verified = best[1], v, v.ok
            if v.ok:
                return reason + "; keeping the best earlier round"
        out.infeasible = sol.return_status == "Infeasible_Problem_Detected"
        out.binding = self.setup.binding(self.model, sol.x, self.p, self.lbg, self.ubg)
        if out.binding and not out.timed_out:
            reason += f"; binding constraint: {out.binding}"
        out.waypoints, out.verification, out.verified = cand, None, False
        return reason

    def pin(self, path: np.ndarray, v: Verification) -> int:
        """Pin every piece that a colliding segment of ``path`` enters to that segment; returns how many."""
        pinned = 0
        for seg, _ in v.colliding_segments:
            for j in self.world.segment_hits(path[seg], path[seg + 1]):
                group, idx, _ = self.world.tag(j)
                if group != "terrain":
                    pinned += self.corridor.force(seg, group, idx)
        return pinned


def optimise(setup: Setup, world: CollisionWorld, start_path: np.ndarray, *, reach: float, max_rounds: int,
             effort: Effort, tolerances: Tolerances | None = None, on_round=None,
             polish: bool = False) -> LoopOutcome:
    """Run the corridor loop from ``start_path`` (N, dim) m until converged, ``max_rounds`` or no ``effort`` left.

    Rounds continue from each other while the weighted cost (CostModel's, not the NLP's surrogate)
    improves by more than :data:`~.setup.CONVERGED`; the best round is then verified. If it does not
    verify (a piece outside its segment's slots was entered), that piece is pinned to the segment and
    the rounds go on from there. Returns the verified best, else the last solution with the reason it
    is not usable. ``on_round(round, message)`` reports progress; ``polish`` runs every solve to IPOPT's
    tolerance, with no stop at its acceptable level.
    """
    rounds = _Rounds(setup, world, reach, tolerances, polish)
    model = rounds.model
    path = np.asarray(start_path, float)
    x = setup.to_x(path)
    lam = (None, None, None)  # multipliers of the last round and its slots' pieces: the next one starts from them
    out = LoopOutcome(path, False, None, "not run", "", build_s=model.build_s if rounds.built else 0.0,
                      built=rounds.built, n_constraints=model.n_constraints, n_variables=model.n_variables)
    best: tuple[float, np.ndarray] | None = None  # (weighted cost, path) of the best round since the last start
    reason = f"stopped at max_rounds = {max_rounds}"
    rnd, polish_warm = 0, False
    start_cost = setup.cost.evaluate(path).objective
    while rnd < max_rounds:
        rnd += 1
        sol, cand = rounds.solve(out, rnd, path, x, lam, effort, polish=polish_warm)
        if not sol.success:
            reason = rounds.failed(out, rnd, sol, cand, best)
            break
        breakdown = setup.cost.evaluate(cand)
        if _regressed(setup, sol, breakdown, best, effort):
            polish_warm = True
            sol, cand, breakdown = _polished(rounds, out, rnd, path, x, lam, sol, cand, breakdown, effort)
        elif best is None and breakdown.objective >= start_cost and breakdown.penalty == 0:
            sol, cand, breakdown = _trust_retries(rounds, out, rnd, path, x, sol, cand, breakdown, start_cost, effort)
        objective = breakdown.objective
        entered = breakdown.violations["collision"] > 0 or breakdown.violations["no_fly"] > 0
        out.history.append({"round": rnd, "status": sol.return_status, "iterations": sol.iterations,
                            "objective": objective})
        if on_round is not None:
            on_round(rnd, f"round {rnd}: {sol.iterations} IPOPT iterations, weighted cost {objective:.6g}")
        if entered and not effort.exhausted():
            # The solution entered a piece that was not in its segment's slots: solve the round again
            # from the same path with that piece pinned there. Stopping at the best earlier round
            # instead left worlds two rounds short of their optimum (random 2D world 56: 0.22 against 0.19).
            pinned = rounds.pin(cand, verify(setup.scenario, cand, world, tolerances))
            if pinned:
                out.pinned, out.repinned = out.pinned + pinned, out.repinned + 1
                continue
        improved = best is None or objective < best[0] - CONVERGED * abs(best[0])
        if best is None or objective < best[0]:
            best = (objective, cand)
        path, x, lam = cand, sol.x, (sol.lam_g, sol.lam_x, sol.chosen)
        stop = effort.exhausted()
        timed_out = stop is not None
        if improved and not entered and not timed_out and rnd < max_rounds:
            continue
        v = verify(setup.scenario, best[1], world, tolerances)
        if v.ok:
            out.waypoints, out.verification, out.verified = best[1], v, True
            reason = f"{stop} reached" if timed_out and improved else f"converged in {rnd} round(s)"
            break
        pinned = rounds.pin(best[1], v)
        out.pinned += pinned
        out.waypoints, out.verification = best[1], v
        reason = f"round {rnd} did not verify: {'; '.join(v.failures)}"
        if pinned == 0 or not all(f.startswith("collision") for f in v.failures) or timed_out:
            break
        # Start again from the start path (clear, unlike the rounds since, which were not verified), with
        # the pieces pinned where a solution entered them.
        path, best, lam = np.asarray(start_path, float), None, (None, None, None)
        x = setup.to_x(path)
    out.message = _message(out, reason)
    return out


def _message(out: LoopOutcome, reason: str) -> str:
    """The loop's one-line account: rounds, iterations and why it stopped, or why it is not usable."""
    if not out.verified:
        return reason
    notes = [f"a first round re-solved {out.retries} time(s) in a smaller trust box"] if out.retries else []
    if out.polished:
        notes.append(f"{out.polished} round(s) solved again to IPOPT's tolerance after an early stop above the best")
    if out.repinned:
        notes.append(f"{out.repinned} round(s) solved again with an entered piece pinned")
    notes = "".join(f"; {n}" for n in notes)
    return f"IPOPT: verified after {out.rounds} corridor round(s), {out.iterations} iterations ({reason}{notes})"


def _regressed(setup: Setup, sol, breakdown, best, effort: Effort) -> bool:
    """Whether a warm 3D round stopped at IPOPT's acceptable level with a clear path above the best round
    (see :func:`_polished`). Not over a heightmap: its bilinear cells put kinks in the ground's ramp, and
    run to tolerance the geodetic example's rounds took 100-300 iterations each, into the time limit."""
    return (setup.scenario.dim == 3 and setup.key.grid is None and best is not None and breakdown.penalty == 0
            and breakdown.objective > best[0] * (1 + REGRESSED)
            and sol.return_status == "Solved_To_Acceptable_Level" and not effort.exhausted())


def _polished(rounds: _Rounds, out: LoopOutcome, rnd: int, path: np.ndarray, x: np.ndarray, lam: tuple, sol, cand,
              breakdown, effort: Effort):
    """A warm round solved again from the same start to IPOPT's tolerance; the better of the two.

    A warm round that stopped at IPOPT's acceptable level above the best round had stopped a few
    iterations in, on its way back from re-centring (random 3D world 0: 0.0596 after 9 iterations from
    0.0564; to tolerance 0.0543, and 0.0302 four rounds on); the loop then solves every later round to
    tolerance too. In 2D the same rule bought 0.2% of cost on the random suite for 49% more iterations,
    so 2D keeps the early stop.
    """
    alt, alt_path = rounds.solve(out, rnd, path, x, lam, effort, polish=True)
    out.polished += 1
    if alt.success:
        scored = rounds.setup.cost.evaluate(alt_path)
        if scored.objective < breakdown.objective:
            return alt, alt_path, scored
    return sol, cand, breakdown


def _trust_retries(rounds: _Rounds, out: LoopOutcome, rnd: int, path: np.ndarray, x: np.ndarray, sol, cand, breakdown,
                   start_cost: float, effort: Effort):
    """Re-solve a first round that ended above ``start_cost`` inside halving trust boxes around ``path``;
    the first solve that ends below it, else the original one. IPOPT's iterations all count in ``out``."""
    delta = 0.5 * float(np.max(np.abs(cand - path)))
    for _ in range(TRUST_RETRIES):
        if effort.exhausted() or delta <= 0:
            break
        alt, alt_path = rounds.solve(out, rnd, path, x, (None, None, None), effort, trust=delta)
        out.retries += 1
        if not alt.success:
            break
        scored = rounds.setup.cost.evaluate(alt_path)
        if scored.objective < start_cost:
            return alt, alt_path, scored
        delta *= 0.5
    out.return_status, out.stats = sol.return_status, sol.stats
    return sol, cand, breakdown


def _rejected(options: tuple, detail: str) -> str:
    """One line for IPOPT options it rejected: the options given and IPOPT's reason, cut short."""
    reason = " ".join(detail.split()).split(".cpp:")[-1].split(": ", 1)[-1][:160]
    return (f"The 'ipopt_options' parameter of refine has an option IPOPT rejects ({reason}); given "
            f"{dict(options)}; see IPOPT's option reference for names and ranges")

