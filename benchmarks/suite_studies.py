"""Studies: throughput on 1 vs 2 worker processes, executor overhead per run, a 200-run study on Dask.

Every timing is a whole ``run_study`` call (pool or cluster start-up, lattice builds, CSV streaming
included) against the same runs called directly in one process.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import skyroute
from skyroute.core.planners import make_planner
from skyroute.core.problem import Problem
from skyroute.core.terms import Weights
from skyroute.studies import (
    Study,
    base_variant,
    cached_problem,
    dirichlet,
    execute_run,
    monte_carlo_stats,
    one_at_a_time,
    read_results,
    run_study,
    stability_intervals,
)

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCENARIO = "paper_2d.toml"  # relative to EXAMPLES, as a study file names it


def study_200() -> Study:
    """The issue's 200-run study: paper_2d at its default 0.2 m lattice, 50 weight variants x 4 seeds."""
    base = Weights.paper_default()
    variants = (base_variant(base), *one_at_a_time(base, [0.5, 0.8, 1.25, 2.0]), *dirichlet(base, 21, 50.0, seed=0))
    return Study(scenarios=(SCENARIO,), variants=variants, planners=("lattice",), seeds=(0, 1, 2, 3),
                 name="paper-2d-200", base_dir=str(EXAMPLES))


def study_quick() -> Study:
    """46 runs of the same kind: base, 7 weights x 2 factors, 8 Dirichlet samples, 2 seeds."""
    base = Weights.paper_default()
    variants = (base_variant(base), *one_at_a_time(base, [0.5, 2.0]), *dirichlet(base, 8, 50.0, seed=0))
    return Study(scenarios=(SCENARIO,), variants=variants, planners=("lattice",), seeds=(0, 1), name="paper-2d-46",
                 base_dir=str(EXAMPLES))


def _direct(study: Study) -> float:
    """Seconds to build the lattice once and call the planner for every run, in this process."""
    t0 = time.perf_counter()
    problem = Problem.build(skyroute.load_scenario(EXAMPLES / SCENARIO), resolution=study.resolution)
    for spec in study.runs():
        make_planner(spec.planner).plan(problem.with_weights(Weights.from_array(spec.weights)), seed=spec.seed)
    return time.perf_counter() - t0


def _rows_in_process(study: Study) -> float:
    """Seconds for the same runs as full rows (plan + clearance, turns, path), in this process."""
    cached_problem.cache_clear()
    t0 = time.perf_counter()
    for spec in study.runs():
        execute_run(spec)
    return time.perf_counter() - t0


def _executor(study: Study, folder: Path, tag: str, **options) -> tuple[float, Path]:
    out = folder / f"{tag}.csv"
    t0 = time.perf_counter()
    summary = run_study(study, out, progress=False, **options)
    elapsed = time.perf_counter() - t0
    if summary.ran != study.n_runs or summary.errors:
        raise RuntimeError(f"{tag}: ran {summary.ran} of {study.n_runs} runs, {summary.errors} errors")
    return elapsed, out


def run(quick: bool = False) -> dict:
    study = study_quick() if quick else study_200()
    one = Study(scenarios=study.scenarios, variants=study.variants[:1], planners=study.planners, seeds=(0,),
                name="one-run", base_dir=study.base_dir)
    repeats = 1 if quick else 2
    n = study.n_runs
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        times: dict[str, list[float]] = {}
        out2 = None
        # Interleaved repeats, best of each: other work on the machine only ever slows a measurement.
        for k in range(repeats):
            times.setdefault("direct", []).append(_direct(study))
            times.setdefault("rows", []).append(_rows_in_process(study))
            times.setdefault("p1", []).append(_executor(study, folder, f"p1-{k}", executor="process", workers=1)[0])
            t2, out = _executor(study, folder, f"p2-{k}", executor="process", workers=2)
            if t2 <= min(times.get("p2", [t2])):
                out2 = out
            times.setdefault("p2", []).append(t2)
            # Fixed cost of a pool: a one-run study through the executor against the same run called directly.
            times.setdefault("one direct", []).append(_direct(one))
            times.setdefault("one p1", []).append(_executor(one, folder, f"one-{k}", executor="process", workers=1)[0])
        best = {k: min(v) for k, v in times.items()}
        rows = read_results(out2)
        # The Dask row: a real scheduler and two worker processes, then a rerun that must skip every run.
        big = study if quick else study_200()
        t_dask, out_dask = _executor(big, folder, "dask", executor="dask", workers=2)
        rerun = run_study(big, out_dask, executor="dask", workers=2, progress=False)
        dask_rows = read_results(out_dask)
    load_after = os.getloadavg()[0]

    t_direct, t_rows, t1, t2 = best["direct"], best["rows"], best["p1"], best["p2"]
    startup = max(0.0, best["one p1"] - best["one direct"])
    ratio = t1 / t2
    overall = t1 / t_direct - 1.0
    per_run = (t1 - startup - t_direct) / t_direct
    timing = [
        {"how": "planner called directly (1 lattice build + plan per run)", "runs": n, "s": t_direct,
         "ms per run": 1e3 * t_direct / n, "runs/s": n / t_direct},
        {"how": "execute_run in process (adds clearance, turns, path per row)", "runs": n, "s": t_rows,
         "ms per run": 1e3 * t_rows / n, "runs/s": n / t_rows},
        {"how": "run_study, process pool, 1 worker", "runs": n, "s": t1, "ms per run": 1e3 * t1 / n, "runs/s": n / t1},
        {"how": "run_study, process pool, 2 workers", "runs": n, "s": t2, "ms per run": 1e3 * t2 / n, "runs/s": n / t2},
        {"how": "pool start-up (1-run study through the pool minus the run called directly)", "runs": 1, "s": startup,
         "ms per run": None, "runs/s": None},
        {"how": "run_study, Dask LocalCluster(2), start-up included", "runs": big.n_runs, "s": t_dask,
         "ms per run": 1e3 * t_dask / big.n_runs, "runs/s": big.n_runs / t_dask},
    ]
    complete = len(dask_rows) == big.n_runs and rerun.ran == 0 and rerun.already_done == big.n_runs
    targets = [
        {"target": "throughput, 2 workers / 1 worker >= 1.7 (2 cores)", "measured": f"{ratio:.2f}", "met": ratio >= 1.7},
        {"target": "executor overhead per run vs calling the planner directly <= 5%",
         "measured": f"{100 * per_run:+.1f}% (with the {startup:.2f} s pool start-up: {100 * overall:+.1f}%)",
         "met": per_run <= 0.05},
        {"target": f"{big.n_runs}-run study finishes on a Dask LocalCluster(2); a rerun adds no rows",
         "measured": f"{len(dask_rows)} rows in {t_dask:.1f} s, rerun ran {rerun.ran}", "met": complete},
    ]
    stability = [
        {k: s.to_dict()[k] for k in ("term", "base_weight", "weight_low", "weight_high", "factor_low", "factor_high",
                                     "changed_low", "changed_high")}
        for s in stability_intervals(rows) if s.seed == 0
    ]
    return {
        "description": ("Weight studies on paper_2d (exact lattice search, default 0.2 m lattice): throughput on a "
                        "local process pool and on Dask, and what the executor adds per run. Timings are wall "
                        "clock and include pool or cluster start-up and the lattice build in each worker; "
                        f"1-minute load average {load_before:.1f} before, {load_after:.1f} after (2 cores: above "
                        "~0.5 other work competes for the cores and the ratios are not meaningful)."),
        "targets": targets,
        "tables": {
            "study timing": timing,
            "stability intervals (one weight at a time, Hausdorff > 1 cell = route changed, seed 0)": stability,
            "Monte-Carlo statistics of the base weights over seeds": monte_carlo_stats(dask_rows),
        },
    }
