"""Paper A's comparison (issues 4 and 16): ACO against ACA on one colony engine, measured against the exact optimum.

Three parts. (1) The default heuristic (the reduced cost against the exact (node, heading) cost-to-go):
every world planned by ``LatticeSearch`` (the exact lattice optimum) and by ACO and ACA at 30 ants x 50
iterations over ten seeds; the first iteration usually holds the optimum already, so ratios of 1.000
and ties are expected. (2) Paper A as written (``heuristic="paper"``: ``eta = r / d``, heading-blind,
moves beyond the turn allowance not allowed, Eq. 24's additive field term): ACO and ACA on paper_2d and
paper_3d over 30 paired seeds (the same seed for both), with Paper A's four claims as targets and a
Wilcoxon signed-rank test of the paired costs; the mean/quartile convergence curves (best-so-far over
the optimum) are stored for the paper_reproduction notebook. (3) Multi-route refinement on the random
2D suite: ``refine(plan)`` of the lattice optimum against ``refine_best(plan, alternatives=4)``
(the plan's route and up to three distinct ACA routes).

Timing: the per-problem set-up a colony caches on the problem is paid by a one-iteration warm-up and
reported as ``setup s``; ``wall s`` is the median planning time after it, ``cpu s`` the process time,
which is what to read when the machine is busy.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import skyroute
import skyroute.core.planners.aca  # noqa: F401  (registers "aca")
import skyroute.core.planners.aco  # noqa: F401  (registers "aco")
from skyroute.core.plan import Status, Termination
from skyroute.core.planners import LatticeSearch, make_planner
from skyroute.core.problem import Problem

from .colony_paper import multi_route, paper_mode
from .worlds import random_world_2d, random_world_3d

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
COLONIES = ("aco", "aca")
N_ANTS, N_ITERATIONS = 30, 50
EXACT_TRANSITIONS = 25_000_000  # LatticeSearch's default: exact (a true lower bound) on every world here
RES_2D, RES_3D = 1.0, None  # 3D: the library's default lattice (paper_3d 250 m, ~13k nodes; random 3D 200 m)


def _worlds(quick: bool):
    """(suite, name, scenario, resolution) of every benchmark world."""
    yield "paper", "paper_2d", skyroute.load_scenario(EXAMPLES / "paper_2d.toml"), RES_2D
    if not quick:
        yield "paper", "paper_3d", skyroute.load_scenario(EXAMPLES / "paper_3d.toml"), RES_3D
    for seed in range(5 if quick else 20):
        yield "random 2D", f"random-2d-{seed}", random_world_2d(seed), RES_2D
    for seed in range(1 if quick else 5):
        yield "random 3D", f"random-3d-{seed}", random_world_3d(seed), RES_3D


def _run_colony(name: str, problem: Problem, seeds: range, **params) -> tuple[list, float]:
    """Plans of ``name`` for every seed, after a one-iteration warm-up whose time is returned."""
    t = time.perf_counter()
    make_planner(name, **params).plan(problem, termination=Termination(max_iterations=1), seed=0)
    setup = time.perf_counter() - t
    runs = []
    for seed in seeds:
        c0, w0 = time.process_time(), time.perf_counter()
        plan = make_planner(name, n_ants=N_ANTS, **params).plan(problem, termination=Termination(max_iterations=N_ITERATIONS),
                                                            seed=seed)
        runs.append((plan, time.perf_counter() - w0, time.process_time() - c0))
    return runs, setup


def _row(suite: str, world: str, name: str, problem: Problem, optimum: float, runs: list, setup: float) -> dict:
    ok = [(p, w, c) for p, w, c in runs if p.status is Status.SUCCESS]
    cost = np.array([p.cost.objective for p, _, _ in ok]) if ok else np.array([np.inf])
    return {
        "suite": suite, "world": world, "planner": name, "nodes": problem.lattice.n_nodes,
        "successes": len(ok), "runs": len(runs), "optimum": optimum,
        "median": float(np.median(cost)), "min": float(cost.min()), "max": float(cost.max()), "mean": float(cost.mean()),
        "ratio": _ratio(float(np.median(cost)), optimum),
        "iterations to converge": float(np.median([p.iterations_to_converge for p, _, _ in ok])) if ok else None,
        "inflections": float(np.median([p.inflection_points for p, _, _ in ok])) if ok else None,
        "wall s": float(np.median([w for _, w, _ in runs])), "cpu s": float(np.median([c for _, _, c in runs])),
        "setup s": setup,
    }


def _ratio(cost: float, optimum: float) -> float:
    """``cost / optimum``; a world whose optimum is (numerically) 0, the free straight line, counts 1 when matched."""
    if abs(optimum) > 1e-12:
        return cost / optimum
    return 1.0 if cost - optimum <= 1e-9 else float("inf")


def _timing_row(quick: bool) -> list[dict]:
    """A 100 x 100 m random world at 1 m (a 101 x 101 lattice): time per plan."""
    scenario = random_world_2d(100, size=(100.0, 100.0), n_obstacles=25)
    problem = Problem.build(scenario, resolution=1.0)
    optimum = LatticeSearch(max_transitions=EXACT_TRANSITIONS).plan(problem).cost.objective
    rows = []
    for name in COLONIES:
        runs, setup = _run_colony(name, problem, range(2 if quick else 5))
        rows.append(_row("timing", "random-2d-100x100", name, problem, optimum, runs, setup))
    return rows


def run(quick: bool = False) -> dict:
    """Run the suite; ``quick`` shrinks every part (fewer worlds and seeds) to a couple of minutes."""
    seeds = range(3 if quick else 10)
    rows, reference = [], []
    for suite, world, scenario, res in _worlds(quick):
        problem = Problem.build(scenario, resolution=res)
        t = time.perf_counter()
        exact = LatticeSearch(max_transitions=EXACT_TRANSITIONS).plan(problem)
        reference.append({"world": world, "resolution": problem.lattice.resolution, "nodes": problem.lattice.n_nodes,
                          "optimum": exact.cost.objective, "exact": exact.extra.get("exact"),
                          "saturated": ",".join(exact.extra.get("saturated", [])), "lattice s": time.perf_counter() - t,
                          "inflections": exact.inflection_points})
        for name in COLONIES:
            runs, setup = _run_colony(name, problem, seeds)
            rows.append(_row(suite, world, name, problem, exact.cost.objective, runs, setup))
    timing = _timing_row(quick)
    paper = paper_mode(quick)
    multi = multi_route(quick)
    return {"description": __doc__.split("\n\n")[0],
            "targets": paper["targets"] + multi["targets"] + _targets(rows, timing, quick),
            "tables": {"Paper A as written (heuristic='paper'), paired seeds": paper["rows"],
                       "Paper A claims, ACA against ACO": paper["claims"],
                       "multi-route refinement, random 2D suite": multi["rows"],
                       "colonies against the exact optimum (default heuristic)": rows,
                       "exact reference (LatticeSearch)": reference,
                       "100 x 100 lattice timing": timing},
            "curves": paper["curves"], "paths": paper["paths"]}


def _targets(rows: list[dict], timing: list[dict], quick: bool) -> list[dict]:
    """Issue 4's targets (default heuristic), each with the measured value and whether it is met."""
    by = {(r["world"], r["planner"]): r for r in rows}
    worlds = sorted({r["world"] for r in rows})
    aca = [r for r in rows if r["planner"] == "aca"]
    out = []

    def target(text: str, measured: str, met: bool) -> None:
        out.append({"target": text, "measured": measured, "met": bool(met)})

    p2 = by[("paper_2d", "aca")]
    target("ACA median cost <= 1.01 x lattice optimum on paper_2d", f"{p2['ratio']:.4f}", p2["ratio"] <= 1.01)
    for suite in ("random 2D", "random 3D"):
        ratios = [r["ratio"] for r in aca if r["suite"] == suite]
        share = float(np.mean([x <= 1.03 for x in ratios]))
        target(f"ACA median cost <= 1.03 x optimum on the {suite} suite (median over worlds)",
               f"{np.median(ratios):.4f} (worlds within: {share:.0%}, worst {max(ratios):.3f})", np.median(ratios) <= 1.03)
    wins = [by[(w, "aca")]["median"] <= by[(w, "aco")]["median"] * (1 + 1e-9) for w in worlds]
    ties = sum(abs(by[(w, "aca")]["median"] - by[(w, "aco")]["median"]) <= 1e-9 * max(1.0, abs(by[(w, "aco")]["median"]))
               for w in worlds)
    target("default heuristic: ACA median cost <= ACO's on >= 80% of worlds (same budget)",
           f"{sum(wins)}/{len(wins)} = {np.mean(wins):.0%} ({ties} of them ties)", np.mean(wins) >= 0.8)
    itc = float(np.median([r["iterations to converge"] for r in aca if r["iterations to converge"] is not None]))
    target("ACA median iterations to converge <= 20", f"{itc:g}", itc <= 20)
    target("paper_2d wall time per plan (30 ants, 50 iterations) <= 50 ms",
           f"ACA {p2['wall s'] * 1e3:.0f} ms (cpu {p2['cpu s'] * 1e3:.0f} ms), ACO {by[('paper_2d', 'aco')]['wall s'] * 1e3:.0f} ms",
           p2["wall s"] <= 0.05)
    big = {r["planner"]: r for r in timing}
    target("100 x 100 2D lattice wall time per plan <= 1 s",
           f"ACA {big['aca']['wall s']:.2f} s (cpu {big['aca']['cpu s']:.2f} s), ACO {big['aco']['wall s']:.2f} s",
           big["aca"]["wall s"] <= 1.0)
    if ("paper_3d", "aca") in by:
        p3 = by[("paper_3d", "aca")]
        target("paper_3d wall time per plan <= 2 s",
               f"ACA {p3['wall s']:.2f} s (cpu {p3['cpu s']:.2f} s), ACO {by[('paper_3d', 'aco')]['wall s']:.2f} s",
               p3["wall s"] <= 2.0)
    elif quick:
        target("paper_3d wall time per plan <= 2 s", "not run (quick)", False)
    return out
