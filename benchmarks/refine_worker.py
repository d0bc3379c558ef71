"""One refinement measured as a user meets it: a fresh process, the first ``refine`` call, then a re-solve.

    python -m benchmarks.refine_worker '{"world": "paper_2d", "weights": "paper"}'

prints one JSON line. The first call includes everything a CLI user waits for inside ``refine``
(importing CasADi and OSQP, building the model, the corridor rounds, verification); the re-solve
repeats the call in the same process (the model is cached), which no first call ever sees.

The suite gives each world an empty kernel cache (``SKYROUTE_CACHE_DIR``), so the first call is a new
user's: the model's compiled kernels (:mod:`skyroute.refine.kernels`) are compiled in the background
meanwhile and used only if they appear before a later round. The re-solve waits for that compile first
(a warm process has them), and the call that first uses them, which builds their solvers, is timed apart
as ``switch call s``. ``{"first_only": true}`` measures the first call alone, for the run of a
second fresh process on the same cache (a returning user: the kernels load at once).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _world(name: str):
    import skyroute

    if name.startswith("random_2d_"):
        from benchmarks.worlds import random_world_2d

        seed = int(name.rsplit("_", 1)[1])
        return random_world_2d(seed, size=(100.0, 100.0), n_obstacles=20 + seed % 21)
    if name.startswith("random_3d_"):
        from benchmarks.worlds import random_world_3d

        return random_world_3d(int(name.rsplit("_", 1)[1]))
    if name.startswith("prisms_"):  # prisms_2d_K, prisms_3d_K
        from benchmarks.worlds import random_world_prisms

        _, kind, seed = name.split("_")
        return random_world_prisms(int(kind[0]), int(seed))
    return skyroute.load_scenario(EXAMPLES / f"{name}.toml")


def main(spec: dict) -> dict:
    import skyroute

    scenario = _world(spec["world"])
    weights = skyroute.Weights(length=1) if spec.get("weights") == "length" else None
    plan = skyroute.plan(scenario, spec.get("planner", "lattice"), weights=weights, seed=0)
    row = {"world": spec["world"], "dim": scenario.dim, "weights": spec.get("weights", "paper"),
           "planner": plan.planner, "plan status": plan.status.value}
    if not plan:
        return row | {"status": "NO_PLAN"}
    import importlib

    from skyroute.refine import kernels

    models = importlib.import_module("skyroute.refine.model")._CACHE
    t, c = time.perf_counter(), time.process_time()
    traj = skyroute.refine(plan)
    first, first_cpu = time.perf_counter() - t, time.process_time() - c
    first_compiled = all(m.compiled for m in models.values())
    if spec.get("first_only"):
        return row | {"status": traj.report.status.value, "first call s": round(first, 4),
                      "first call cpu s": round(first_cpu, 4), "compiled": first_compiled,
                      "iterations": traj.report.iterations}
    t = time.perf_counter()
    kernels.wait()
    compile_wait = time.perf_counter() - t
    # The first call after the compile moves the model to the compiled kernels (a new nlpsol per solver
    # variant, 15-60 ms once per process): timed on its own, so the re-solve is the cached model's.
    t = time.perf_counter()
    skyroute.refine(plan)
    switch = time.perf_counter() - t
    t, c = time.perf_counter(), time.process_time()
    again = skyroute.refine(plan)
    resolve, resolve_cpu = time.perf_counter() - t, time.process_time() - c
    rep = traj.report
    from skyroute.refine.verify import verify

    plan_ok = verify(scenario, plan.waypoints, plan.problem.world).ok
    return row | {
        "plan verified": plan_ok,
        "status": rep.status.value, "success": rep.status.value == "SUCCESS" and traj.verification.ok,
        "usable": bool(traj) and traj.verification.ok, "first call s": round(first, 4), "first call cpu s": round(first_cpu, 4),
        "switch call s": round(switch, 4), "re-solve s": round(resolve, 4), "re-solve cpu s": round(resolve_cpu, 4), "re-solve status": again.status.value,
        "first call compiled": first_compiled, "re-solve compiled": all(m.compiled for m in models.values()),
        "compile wait s": round(compile_wait, 4), "re-solve iterations": again.report.iterations,
        "build s": round(float(rep.extra.get("build_s", 0.0)), 4), "iterations": rep.iterations, "rounds": rep.rounds,
        "N": len(traj.waypoints), "cost before": round(rep.cost_before.objective, 6),
        "cost after": round(rep.cost_after.objective, 6), "plan length": round(plan.length, 4),
        "length": round(traj.length, 4), "max turn deg": round(traj.verification.max_turn_deg, 3),
        "limit turn deg": scenario.vehicle.max_turn_deg, "message": rep.message[:160],
    }


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    print(json.dumps(main(json.loads(sys.argv[1]))))
