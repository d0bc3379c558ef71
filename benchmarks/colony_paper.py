"""Parts (2) and (3) of the colony suite: Paper A as written over paired seeds, and multi-route refinement.

``python -m benchmarks.colony_paper`` re-runs part (3) alone and patches ``results/colony.json``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import skyroute
from skyroute.core.plan import Termination
from skyroute.core.planners import LatticeSearch, make_planner
from skyroute.core.problem import Problem

from .worlds import random_world_2d

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
N_ANTS, N_ITERATIONS = 30, 50
PAPER_WORLDS = {"paper_2d": (1.0, 1.05), "paper_3d": (None, 1.10)}  # resolution, cost target (x optimum)
TIME_TARGET_S = 0.05


def iterations_to_final_best(history_best: np.ndarray) -> int:
    """First iteration (1-based) at which the best-so-far objective equals its final value."""
    h = np.asarray(history_best, float)
    final = h[-1]
    return int(np.flatnonzero(h <= final + 1e-12 * max(1.0, abs(final)))[0]) + 1


def _paired(problem: Problem, seeds: range) -> dict:
    """ACO and ACA in paper mode on the same seeds: per-seed cost, iterations, inflections, time, history."""
    out = {}
    for name in ("aco", "aca"):
        make_planner(name, heuristic="paper").plan(problem, termination=Termination(max_iterations=1), seed=0)  # set-up
        runs = []
        for seed in seeds:
            c0, w0 = time.process_time(), time.perf_counter()
            plan = make_planner(name, heuristic="paper", n_ants=N_ANTS).plan(
                problem, termination=Termination(max_iterations=N_ITERATIONS), seed=seed)
            runs.append({"wall": time.perf_counter() - w0, "cpu": time.process_time() - c0, "ok": bool(plan),
                         "cost": plan.cost.objective if plan else np.inf, "inflections": plan.inflection_points,
                         "final_it": iterations_to_final_best(plan.history_best) if plan else N_ITERATIONS,
                         "history": np.asarray(plan.history_best, float), "waypoints": plan.waypoints})
        out[name] = runs
    return out


def paper_mode(quick: bool) -> dict:
    """Paper A's four claims and the 50 ms target, each world over paired seeds."""
    from scipy.stats import wilcoxon

    seeds = range(6 if quick else 30)
    rows, claims, targets, curves, paths = [], [], [], {}, {}
    for world, (res, ratio_target) in PAPER_WORLDS.items():
        if quick and world == "paper_3d":
            continue
        problem = Problem.build(skyroute.load_scenario(EXAMPLES / f"{world}.toml"), resolution=res)
        exact = LatticeSearch().plan(problem)
        opt = exact.cost.objective
        runs = _paired(problem, seeds)
        # Default-mode ACA in the same process: the reference for "as fast as today's default mode".
        default_cpu = _median_cpu("aca", problem, seeds[:5]) if world == "paper_2d" else None
        P = problem.lattice.points
        opt_nodes = np.argmin(np.linalg.norm(P[:, None] - exact.waypoints[None], axis=2), 0)  # lattice nodes of the optimum
        med = {}
        for name, rs in runs.items():
            cost = np.array([r["cost"] for r in rs])
            med[name] = {"ratio": float(np.median(cost) / opt), "final_it": float(np.median([r["final_it"] for r in rs])),
                         "inflections": float(np.median([r["inflections"] for r in rs])),
                         "wall": float(np.median([r["wall"] for r in rs])), "cpu": float(np.median([r["cpu"] for r in rs]))}
            rows.append({"world": world, "planner": name, "seeds": len(rs), "successes": sum(r["ok"] for r in rs),
                         "optimum": opt, "median ratio": med[name]["ratio"],
                         "best ratio": float(cost.min() / opt), "worst ratio": float(cost.max() / opt),
                         "median iterations to final best": med[name]["final_it"],
                         "median inflections": med[name]["inflections"], "wall s": med[name]["wall"],
                         "cpu s": med[name]["cpu"],
                         "log10 P(an ant walks the optimum)": make_planner(name, heuristic="paper").walk_log10_probability(
                             problem, opt_nodes)})
            h = np.array([r["history"] for r in rs]) / opt
            curves[f"{world}/{name}"] = {"mean": h.mean(0).tolist(), "q25": np.percentile(h, 25, 0).tolist(),
                                         "q75": np.percentile(h, 75, 0).tolist()}
            best = int(np.argmin(cost))
            paths[f"{world}/{name}"] = {"waypoints": np.asarray(rs[best]["waypoints"]).tolist(), "seed": seeds[best],
                                        "inflections": rs[best]["inflections"], "ratio": float(cost[best] / opt)}
        paths[f"{world}/lattice"] = {"waypoints": exact.waypoints.tolist(), "inflections": exact.inflection_points,
                                     "ratio": 1.0}
        aco, aca = (np.array([r["cost"] for r in runs[n]]) for n in ("aco", "aca"))
        wins = float(np.mean(aca < aco - 1e-12))
        diff = aca - aco
        p = float(wilcoxon(aca, aco).pvalue) if np.any(diff != 0) else 1.0
        a, o = med["aca"], med["aco"]
        t = _claims(world, ratio_target, a, o, wins, p, len(seeds))
        targets += t
        claims += [{"world": world, "claim": x["target"], "our figure": x["measured"], "reproduced": x["met"]} for x in t]
        if world == "paper_2d":
            targets.append({"target": f"paper-mode ACA on paper_2d <= {TIME_TARGET_S * 1e3:.0f} ms per plan (30 x 50)",
                            "measured": f"wall {a['wall'] * 1e3:.0f} ms, cpu {a['cpu'] * 1e3:.0f} ms; default-mode ACA "
                                        f"in the same run cpu {default_cpu * 1e3:.0f} ms",
                            "met": a["wall"] <= TIME_TARGET_S})
    return {"rows": rows, "claims": claims, "targets": targets, "curves": curves, "paths": paths}


def _claims(world, ratio_target, a, o, wins, p, n) -> list[dict]:
    def tgt(text, measured, met):
        return {"target": f"{world}, paper mode: {text}", "measured": measured, "met": bool(met)}

    return [
        tgt(f"ACA median cost <= {ratio_target:.2f} x lattice optimum", f"{a['ratio']:.3f} (ACO {o['ratio']:.3f})",
            a["ratio"] <= ratio_target),
        tgt("ACA median iterations to final best < 40 and below ACO's",
            f"ACA {a['final_it']:g}, ACO {o['final_it']:g}", a["final_it"] < 40 and a["final_it"] < o["final_it"]),
        tgt(f"ACA cheaper than ACO on >= 80% of {n} paired seeds (Wilcoxon signed-rank p)",
            f"{wins:.0%}, p = {p:.2g}", wins >= 0.8),
        tgt("ACA median inflections below ACO's", f"ACA {a['inflections']:g}, ACO {o['inflections']:g}",
            a["inflections"] < o["inflections"]),
    ]


def _median_cpu(name: str, problem: Problem, seeds) -> float:
    make_planner(name).plan(problem, termination=Termination(max_iterations=1), seed=0)
    t = []
    for seed in seeds:
        c0 = time.process_time()
        make_planner(name).plan(problem, termination=Termination(max_iterations=N_ITERATIONS), seed=seed)
        t.append(time.process_time() - c0)
    return float(np.median(t))


def multi_route(quick: bool) -> dict:
    """``refine(plan)`` against ``refine_best(plan, alternatives=4)`` of the lattice optimum on random 2D worlds."""
    from skyroute.refine import refine
    from skyroute.refine.multi import refine_best

    worlds = range(4 if quick else 20)
    rows = []
    warm = Problem.build(random_world_2d(0), resolution=1.0)
    refine(LatticeSearch().plan(warm))  # builds the process's NLP models: both arms below run warm
    for seed in worlds:
        problem = Problem.build(random_world_2d(seed), resolution=1.0)
        plan = LatticeSearch().plan(problem)
        t = time.perf_counter()
        single = refine(plan)
        t_single = time.perf_counter() - t
        # The plan's own refinement is shared (refine's deadline makes repeated solves differ on a busy
        # machine): best-of-K's time is the single route's plus the colony's and the alternatives'.
        t = time.perf_counter()
        multi = refine_best(plan, alternatives=4, seed=seed, first=single)
        t_multi = t_single + time.perf_counter() - t
        info = multi.report.extra.get("multi", {"routes": [], "chosen": 0})
        rows.append({"world": f"random-2d-{seed}", "single": single.report.cost_after.total,
                     "single status": single.status.value, "best of K": multi.report.cost_after.total,
                     "status": multi.status.value, "routes": len(info["routes"]),
                     "refined": sum(r["status"] != "SKIPPED" for r in info["routes"]), "chosen": info["chosen"],
                     "single s": t_single, "multi s": t_multi})
    le = [r["best of K"] <= r["single"] + 1e-12 for r in rows]
    lower = [r["best of K"] < r["single"] * (1 - 1e-6) for r in rows]
    gain = [1 - r["best of K"] / r["single"] for r in rows if r["single"] > 0 and r["best of K"] < r["single"] * (1 - 1e-6)]
    ratio = float(np.median([r["multi s"] / r["single s"] for r in rows]))
    total = sum(r["multi s"] for r in rows) / sum(r["single s"] for r in rows)
    n = len(rows)
    targets = [
        {"target": "multi-route (K <= 4): best-of-K refined cost <= single-route on 100% of random 2D worlds",
         "measured": f"{sum(le)}/{n}", "met": all(le)},
        {"target": "multi-route: strictly lower on >= 20% of worlds",
         "measured": f"{sum(lower)}/{n} = {np.mean(lower):.0%}" + (f", median gain {np.median(gain):.1%}" if gain else ""),
         "met": np.mean(lower) >= 0.2},
        {"target": "multi-route: wall time <= 1.5 x single-route (median over worlds)",
         "measured": f"median {ratio:.2f} x, total {total:.2f} x", "met": ratio <= 1.5},
    ]
    return {"rows": rows, "targets": targets}


def rerun_multi_route() -> list[dict]:
    """Re-run part (3) alone and patch ``results/colony.json`` and ``colony.md`` (parts (1)-(2) do not use it)."""
    import datetime
    import json

    from .__main__ import RESULTS, to_markdown

    t = time.perf_counter()
    multi = multi_route(False)
    path = RESULTS / "colony.json"
    d = json.loads(path.read_text())
    d["tables"]["multi-route refinement, random 2D suite"] = multi["rows"]
    d["targets"] = [x for x in d["targets"] if not x["target"].startswith("multi-route")]
    i = next(k for k, x in enumerate(d["targets"]) if not x["target"].startswith(("paper_2d", "paper_3d", "paper-mode")))
    d["targets"][i:i] = multi["targets"]
    d["multi_route_rerun"] = {"date": datetime.date.today().isoformat(), "elapsed_s": time.perf_counter() - t,
                              "command": "python -m benchmarks.colony_paper"}
    path.write_text(json.dumps(d, indent=2, default=lambda x: x.tolist() if hasattr(x, "tolist") else str(x)))
    (RESULTS / "colony.md").write_text(to_markdown("colony", d))
    return multi["targets"]


if __name__ == "__main__":
    for row in rerun_multi_route():
        print(row)
