"""Peers: skyroute against OMPL and python-motion-planning on the same worlds, scored by one CostModel.

Protocol (the same for every system, so the rows compare):

- Geometry: OMPL's state and motion validity come from skyroute's ``CollisionWorld`` (continuous
  swept-capsule checks); pmp plans on the world's lattice points rasterised as ``worlds/README.md``
  says; skyroute plans on its own lattice.
- Budget B: each planner gets B seconds of search (OMPL ``solve(B)``; skyroute colonies a wall-time
  ``Termination``). Post-processing comes on top for both: OMPL's ``simplifyMax``, skyroute's
  ``refine``; the wall column is search plus post-processing. ``LatticeSearch`` is exact and not
  budgeted: it counts at budget B only if its search time fits in B (10% slack).
- Every path is scored by ``CostModel`` with Paper A's weights and with length-only weights, and
  checked by one verifier (``skyroute.refine.verify`` when importable, else the local fallback).
- Lattice construction (once per world, like OMPL's space set-up) is excluded from the times and
  reported in the worlds table.
"""

from __future__ import annotations

import json
import logging
import statistics
import time
from pathlib import Path

import skyroute
from benchmarks.peers import ompl_runner, pmp_runner
from benchmarks.peers.large_world import large_world
from benchmarks.peers.scoring import FALLBACK_VERIFIER, World, refine_verify, summarise
from benchmarks.peers.skyroute_runner import (
    COLONIES,
    PLANNERS,
    SkyrouteWorld,
    refine_available,
    refine_run,
    registered,
)

log = logging.getLogger("benchmarks.peers")

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
CHECKPOINT = Path(__file__).resolve().parent / "results" / "peers.partial.json"
BUDGETS = (0.1, 0.5, 1.0)
ANTS, ITERATIONS = 30, 50  # the ant/iteration budget of Paper A's comparison, given to both colonies
RANDOM_SEEDS = (0, 1)
RANDOM_2D_SIZE = 100.0
RANDOM_2D_OBSTACLES = 25  # as suite_colony's 100 x 100 world; the generator's default density (area/100) walls it shut
PMP_ACO_MAX_CELLS = 20_000  # pure-Python ACO: ~7 s a run on bug2_wall's 11k cells, minutes beyond this
OMPL_SEED = 20240611
LATTICE_SLACK = 1.1
COST_RATIO, LENGTH_RATIO, SPEEDUP = 0.9, 1.01, 10.0


def _random_generators():
    """The colony suite's generators when ``benchmarks/worlds.py`` exists, else the local fallback."""
    try:
        from benchmarks.worlds import random_world_2d, random_world_3d

        return random_world_2d, random_world_3d, "benchmarks.worlds"
    except Exception:  # absent or broken: the fallback keeps the suite running, and the worlds table says so
        from benchmarks.peers.worlds_fallback import random_world_2d, random_world_3d

        return random_world_2d, random_world_3d, "benchmarks.peers.worlds_fallback"


def _as_scenario(obj):
    if isinstance(obj, dict):
        return skyroute.io.scenario_from_dict(obj)
    return obj


def load_worlds(quick: bool) -> list[World]:
    names = ("paper_2d", "paper_3d") if quick else ("paper_2d", "bug2_wall", "paper_3d")
    out = [World(n, skyroute.load_scenario(EXAMPLES / f"{n}.toml"), f"examples/{n}.toml") for n in names]
    if quick:
        return out
    gen2, gen3, src = _random_generators()
    for seed in RANDOM_SEEDS:
        # The colony suite's 100 x 100 m configuration: start and goal land on integer lattice points,
        # so pmp can plan there too, and it is the world size of the pmp figures in worlds/README.md.
        kwargs = {"size": (RANDOM_2D_SIZE, RANDOM_2D_SIZE), "n_obstacles": RANDOM_2D_OBSTACLES}
        try:
            s2 = gen2(seed, **kwargs)
            args = f"{seed}, size=({RANDOM_2D_SIZE:g}, {RANDOM_2D_SIZE:g}), n_obstacles={RANDOM_2D_OBSTACLES}"
        except TypeError:  # a generator without these arguments: its own defaults
            s2, args = gen2(seed), f"{seed}"
        out.append(World(f"random_2d_{seed}", _as_scenario(s2), f"{src}.random_world_2d({args})"))
    for seed in RANDOM_SEEDS:
        out.append(World(f"random_3d_{seed}", _as_scenario(gen3(seed)), f"{src}.random_world_3d({seed})"))
    out.append(World("large_200", large_world(), "benchmarks.peers.large_world.large_world()"))
    return out


def _median(values):
    vals = [v for v in values if v is not None]
    return statistics.median(vals) if vals else None


# ---- per-system blocks ----------------------------------------------------------------------------


def _labels(budget, system: str, planner: str, planned_for: str, refined: bool) -> dict:
    """The identifying columns of a row, in one order for every system (the markdown takes the first row's)."""
    return {"budget s": budget, "system": system, "planner": planner, "planned for": planned_for, "refined": refined}


def _ompl_rows(w: World, budgets, runs: int) -> list[dict]:
    ow = ompl_runner.OmplWorld.build(w)
    rows = []
    for budget in budgets:
        for name in ompl_runner.PLANNERS:
            log.info("%s: OMPL %s at %.1f s", w.name, name, budget)
            rr = [ow.solve(name, budget) for _ in range(runs)]
            rows.append(summarise(w, rr, **_labels(budget, "OMPL", f"{name} + simplifyMax", "length", False)))
    return rows


def _sky_rows(sw: SkyrouteWorld, budgets, runs: int, refine_ok: bool) -> list[dict]:
    w = sw.world
    rows = []

    def block(planner, weights, budget, label_budget):
        plain, refined = [], []
        for k in range(runs):
            log.info("%s: skyroute %s (%s weights) budget %s run %d", w.name, planner, weights, label_budget, k)
            r = sw.run(planner, weights, seed=k, budget_s=budget)
            plain.append(r)
            if refine_ok:
                refined.append(refine_run(r))
        rows.append(summarise(w, plain, **_labels(label_budget, "skyroute", planner, weights, False)))
        if refine_ok:
            rows.append(summarise(w, refined, **_labels(label_budget, "skyroute", f"{planner} + refine", weights, True)))

    for weights in ("paper", "length"):
        block("lattice", weights, None, "exact")
    for planner in COLONIES:
        if not registered(planner):
            continue
        for budget in budgets:
            block(planner, "paper", budget, budget)
        block(planner, "length", max(budgets), max(budgets))  # the length target is at OMPL's 1 s only
    return rows


def _pmp_block(sw: SkyrouteWorld, runs: int) -> tuple[list[dict], list[dict], str]:
    """pmp A* and ACO, and skyroute's colonies at the same ant/iteration budget on the same lattice."""
    w = sw.world
    try:
        spec = pmp_runner.lattice_grid(w.scenario, 1.0)
    except ValueError as exc:
        return [], [], f"{w.name}: pmp skipped: {exc}"
    env = pmp_runner.make_env(spec)
    rows, cmp_rows = [], []
    budget = f"{ANTS} ants x {ITERATIONS} it"
    log.info("%s: pmp A*", w.name)
    astar = [pmp_runner.run_astar(spec, env=env) for _ in range(runs)]
    rows.append(summarise(w, astar, **_labels("exact", "pmp", "A* (grid, res 1)", "length", False)))
    note = ""
    if spec.blocked.size <= PMP_ACO_MAX_CELLS:
        aco = []
        for k in range(runs):
            log.info("%s: pmp ACO run %d", w.name, k)
            aco.append(pmp_runner.run_aco(spec, seed=k, n_ants=ANTS, max_iter=ITERATIONS, env=env))
        r = summarise(w, aco, **_labels(budget, "pmp", "ACO (grid, res 1)", "length", False))
        rows.append(r)
        cmp_rows.append(r)
    else:
        note = f"{w.name}: pmp ACO skipped: {spec.blocked.size:,} cells > {PMP_ACO_MAX_CELLS:,} (pure Python, minutes per run)"
    for planner in COLONIES:
        if not registered(planner):
            continue
        rr = []
        for k in range(runs):
            log.info("%s: skyroute %s %s run %d", w.name, planner, budget, k)
            rr.append(sw.run(planner, "length", seed=k, iterations=ITERATIONS, n_ants=ANTS, resolution=1.0))
        r = summarise(w, rr, **_labels(budget, "skyroute", f"{planner} (lattice, res 1)", "length", False))
        rows.append(r)
        cmp_rows.append(r)
    exact = [sw.run("lattice", "length", seed=0, resolution=1.0)]
    cmp_rows.append(summarise(w, exact, **_labels("exact", "skyroute", "lattice optimum (res 1)", "length", False)))
    return rows, cmp_rows, note


# ---- targets --------------------------------------------------------------------------------------


def _cost(row, key="cost (Paper A w)"):
    return row.get(key) if row and row.get("_n_found") else None


def _why_not(cands: list[dict], none: str) -> str:
    """Why no candidate row qualified: the first row's own failures or notes (e.g. a refinement error)."""
    if not cands:
        return none
    r = min(cands, key=lambda r: (r.get("_n_found", 0) == 0, r["planner"]))
    detail = r.get("failures") or r.get("note") or ""
    return f"{r['planner']}: valid {r['valid']}" + (f" ({detail})" if detail else "")


def _target_cost(all_rows: dict, budgets, refine_ok: bool, refine_msg: str):
    detail, met_pairs, pairs = [], 0, 0
    broken, found = 0, 0
    for world, rows in all_rows.items():
        for b in budgets:
            ompl = [r for r in rows if r["system"] == "OMPL" and r["budget s"] == b and _cost(r) is not None]
            broken += sum(r["_turn_broken_paths"] for r in ompl)
            found += sum(r["_n_found"] for r in ompl)
            if not ompl:
                continue
            pairs += 1
            best_o = min(ompl, key=_cost)
            cands = [r for r in rows if r["system"] == "skyroute" and r["refined"] and r["planned for"] == "paper"
                     and (r["budget s"] == b or (r["budget s"] == "exact" and (r["search s"] or 1e9) <= LATTICE_SLACK * b))]
            valid = [r for r in cands if r["_valid_all"] and _cost(r) is not None]
            best_s = min(valid, key=_cost) if valid else None
            ok = best_s is not None and _cost(best_s) <= COST_RATIO * _cost(best_o)
            met_pairs += ok
            why = "" if best_s else (refine_msg if not refine_ok else _why_not(cands, "no skyroute plan fits the budget"))
            detail.append({"world": world, "budget s": b, "best OMPL": best_o["planner"], "OMPL cost": _cost(best_o),
                           "OMPL turn-limit broken": f"{sum(r['_turn_broken_paths'] for r in ompl)}/{sum(r['_n_found'] for r in ompl)}",
                           "best skyroute": best_s["planner"] if best_s else None,
                           "skyroute cost": _cost(best_s) if best_s else None,
                           "ratio": (_cost(best_s) / _cost(best_o)) if best_s and _cost(best_o) else None,
                           "OMPL wall s": best_o["wall s"], "skyroute wall s": best_s["wall s"] if best_s else None,
                           "met": ok, "why not": why})
    measured = f"met on {met_pairs}/{pairs} world-budgets; OMPL paths breaking the turn limit: {broken}/{found}"
    walls = [d["skyroute wall s"] for d in detail if d["skyroute wall s"] is not None]
    if walls:
        # The budget bounds the search; refinement comes on top, so say how long the whole answer took.
        measured += f"; skyroute plan+refine median wall {min(walls):.2g}-{max(walls):.2g} s"
    if not refine_ok:
        measured += f" (not measurable: {refine_msg})"
    target = {"target": f"Paper A weights: skyroute plan+refine total cost <= {COST_RATIO} x best OMPL planner's at the same budget, zero violations",
              "measured": measured, "met": pairs > 0 and met_pairs == pairs}
    return target, detail


def _target_length(all_rows: dict, budget: float, refine_ok: bool, refine_msg: str):
    detail, met, n = [], 0, 0
    for world, rows in all_rows.items():
        bit = next((r for r in rows if r["system"] == "OMPL" and r["planner"].startswith("BIT*") and r["budget s"] == budget), None)
        if bit is None or not bit["_n_found"]:
            continue
        n += 1
        cands = [r for r in rows if r["system"] == "skyroute" and r["refined"] and r["planned for"] == "length"
                 and (r["budget s"] == budget or (r["budget s"] == "exact" and (r["search s"] or 1e9) <= LATTICE_SLACK * budget))]
        valid = [r for r in cands if r["_valid_all"] and r["length"] is not None]
        best = min(valid, key=lambda r: r["length"]) if valid else None
        ok = best is not None and best["length"] <= LENGTH_RATIO * bit["length"]
        met += ok
        detail.append({"world": world, "BIT* length": bit["length"], "BIT* turn-limit broken": bit["turn-limit broken"],
                       "best skyroute": best["planner"] if best else None, "skyroute length": best["length"] if best else None,
                       "ratio": best["length"] / bit["length"] if best else None,
                       "BIT* wall s": bit["wall s"], "skyroute wall s": best["wall s"] if best else None, "met": ok,
                       "why not": "" if best else (refine_msg if not refine_ok else _why_not(cands, "no skyroute plan fits 1 s"))})
    measured = f"met on {met}/{n} worlds"
    if not refine_ok:
        measured += f" (not measurable: {refine_msg})"
    target = {"target": f"length-only weights: refined length <= {LENGTH_RATIO} x OMPL BIT*'s at {budget:g} s, turn limit respected",
              "measured": measured, "met": n > 0 and met == n}
    return target, detail


def _target_pmp(cmp_rows: dict):
    detail, met, n = [], 0, 0
    for world, rows in cmp_rows.items():
        pmp = next((r for r in rows if r["planner"].startswith("ACO (grid")), None)
        aca = next((r for r in rows if r["planner"].startswith("aca (")), None)
        if pmp is None:
            continue
        n += 1
        if aca is None or not aca.get("s/iter"):
            detail.append({"world": world, "speed-up per iteration": None, "ACA cost": None, "pmp ACO cost": _cost(pmp, "cost (length w)"),
                           "met": False, "why not": "ACA not registered yet" if aca is None else "ACA found no path"})
            continue
        speed = pmp["s/iter"] / aca["s/iter"]
        c_aca, c_pmp = _cost(aca, "cost (length w)"), _cost(pmp, "cost (length w)")
        ok = speed >= SPEEDUP and c_aca is not None and (c_pmp is None or c_aca <= c_pmp)
        met += ok
        detail.append({"world": world, "speed-up per iteration": speed, "ACA cost": c_aca, "pmp ACO cost": c_pmp,
                       "met": ok, "why not": ""})
    measured = f"met on {met}/{n} lattice worlds"
    if detail:
        speeds = [d["speed-up per iteration"] for d in detail if d["speed-up per iteration"]]
        if speeds:
            measured += f"; speed-up per iteration {min(speeds):.0f}x-{max(speeds):.0f}x"
    target = {"target": f"lattice worlds: ACA >= {SPEEDUP:g}x faster per iteration than pmp's ACO ({ANTS} ants x {ITERATIONS} it), cost (length w) no higher",
              "measured": measured if n else "not measured: python-motion-planning unavailable", "met": n > 0 and met == n}
    return target, detail


# ---- the suite ------------------------------------------------------------------------------------


def _jsonable(x):
    """Rows as plain JSON values (numpy scalars and arrays included), so a checkpoint round-trips."""
    return json.loads(json.dumps(x, default=lambda v: v.tolist() if hasattr(v, "tolist") else str(v)))


class Checkpoint:
    """Finished worlds on disk, written after each world, so an interrupted run resumes where it stopped.

    The file holds the run's configuration; a checkpoint of another configuration (quick or not,
    budgets, runs) is ignored and overwritten. It is removed once the suite returns its result.
    """

    def __init__(self, path: Path, config: dict):
        self.path, self.config, self.worlds = path, config, {}
        if path.is_file():
            try:
                data = json.loads(path.read_text())
            except (OSError, ValueError):
                data = {}
            if data.get("config") == config:
                self.worlds = data.get("worlds", {})
                if self.worlds:
                    log.info("resuming from %s: %s done", path, ", ".join(self.worlds))

    def save(self, name: str, entry: dict) -> None:
        self.worlds[name] = _jsonable(entry)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".tmp")
        tmp.write_text(json.dumps({"config": self.config, "worlds": self.worlds}))
        tmp.replace(self.path)  # atomic: a kill mid-write leaves the previous checkpoint intact

    def clear(self) -> None:
        self.path.unlink(missing_ok=True)


def _public(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows]


def run(quick: bool = False) -> dict:
    budgets = (1.0,) if quick else BUDGETS
    runs = 2 if quick else 5
    ompl_ok, ompl_msg = ompl_runner.available()
    pmp_ok, pmp_msg = pmp_runner.available()
    refine_ok, refine_msg = refine_available()
    verify_fn, verify_msg = refine_verify()
    if not (ompl_ok and pmp_ok):
        # A run without the peers measures nothing and would overwrite the committed comparison.
        raise SystemExit(f"peers: the peer planners are not installed ({ompl_msg}; {pmp_msg}); "
                         f'install them with pip install -e ".[dev,bench]"')
    components = [
        {"component": "OMPL", "available": ompl_ok, "detail": ompl_msg},
        {"component": "python-motion-planning", "available": pmp_ok, "detail": pmp_msg},
        {"component": "skyroute.refine", "available": refine_ok,
         "detail": refine_msg if not refine_ok else "refined rows: plan + refine(plan)"},
        {"component": "verifier", "available": verify_fn is not None,
         "detail": "skyroute.refine.verify.verify" if verify_fn else f"{FALLBACK_VERIFIER} ({verify_msg})"},
    ]
    for name in PLANNERS:
        components.append({"component": f"skyroute planner '{name}'", "available": registered(name),
                           "detail": "registered" if registered(name) else "not registered yet: its rows are skipped"})
    if ompl_ok:
        ompl_runner.seed(OMPL_SEED)

    worlds = load_worlds(quick)
    world_rows, tables, all_rows, cmp_rows = [], {}, {}, {}
    config = {"quick": quick, "budgets": list(budgets), "runs": runs, "worlds": [w.name for w in worlds]}
    checkpoint = Checkpoint(CHECKPOINT, config)
    checkpoint_loaded = set(checkpoint.worlds)
    for w in worlds:
        done = checkpoint.worlds.get(w.name)
        if done is not None:
            world_rows += done["world_rows"]
            components += done["components"]
            all_rows[w.name] = done["rows"]
            if done["cmp_rows"]:
                cmp_rows[w.name] = done["cmp_rows"]
            tables[f"{w.name}: every system, scored by CostModel"] = _public(done["rows"])
            continue
        n_world_rows, n_components = len(world_rows), len(components)
        t_world = time.perf_counter()
        sw = SkyrouteWorld(w)
        rows = []
        try:
            lat = sw.lattice(None)
            world_rows.append({"world": w.name, "source": w.source, "dim": w.scenario.dim,
                               "extent": " x ".join(f"{b - a:g}" for a, b in zip(w.scenario.bounds.lo, w.scenario.bounds.hi, strict=True)),
                               "obstacles": len(w.scenario.obstacles), "no-fly": len(w.scenario.no_fly), "threats": len(w.scenario.threats),
                               "vehicle radius": w.scenario.vehicle.radius, "max turn deg": w.scenario.vehicle.max_turn_deg,
                               "lattice res": lat.resolution, "lattice nodes": lat.n_nodes, "lattice build s": sw.build_s[None]})
        except Exception as exc:
            components.append({"component": f"world {w.name}", "available": False, "detail": f"lattice failed: {exc}"})
            continue
        blocks = [("OMPL", ompl_ok, lambda w=w: _ompl_rows(w, budgets, runs)),
                  ("skyroute", True, lambda sw=sw: _sky_rows(sw, budgets, runs, refine_ok))]
        for label, ok, fn in blocks:
            if not ok:
                continue
            try:
                rows += fn()
            except Exception as exc:  # a peer that breaks on one world is reported, the suite goes on
                log.exception("%s on %s failed", label, w.name)
                components.append({"component": f"{label} on {w.name}", "available": False, "detail": f"{type(exc).__name__}: {exc}"})
        if pmp_ok and w.scenario.dim == 2 and (not quick or w.name == "paper_2d"):
            try:
                prow, crow, note = _pmp_block(sw, runs)
                rows += prow
                if crow:
                    cmp_rows[w.name] = crow
                if note:
                    components.append({"component": "python-motion-planning", "available": True, "detail": note})
            except Exception as exc:
                log.exception("pmp on %s failed", w.name)
                components.append({"component": f"pmp on {w.name}", "available": False, "detail": f"{type(exc).__name__}: {exc}"})
        all_rows[w.name] = rows
        tables[f"{w.name}: every system, scored by CostModel"] = _public(rows)
        if len(world_rows) > n_world_rows:
            world_rows[-1]["suite s"] = time.perf_counter() - t_world  # every system's runs on this world
        checkpoint.save(w.name, {"world_rows": world_rows[n_world_rows:], "components": components[n_components:],
                                 "rows": rows, "cmp_rows": cmp_rows.get(w.name, [])})

    t1, d1 = _target_cost(all_rows, budgets, refine_ok, refine_msg)
    t2, d2 = _target_length(all_rows, max(budgets), refine_ok, refine_msg)
    t3, d3 = _target_pmp(cmp_rows)
    cmp_cols = ("system", "planner", "budget s", "runs", "found", "valid", "length", "cost (length w)", "cost (Paper A w)",
                "s/iter", "search s", "wall s", "wall min", "wall max")
    cmp_table = [{"world": world, **{c: r.get(c) for c in cmp_cols}} for world, rows in cmp_rows.items() for r in rows]
    description = (
        __doc__.split("\n\n", 1)[1].strip()
        + f"\n\nBudgets {', '.join(f'{b:g}' for b in budgets)} s; {runs} runs per row (median, with min and max wall time). "
        "Columns: found/valid/collision-free count runs; 'turn-limit broken' counts found paths with any heading change "
        "beyond max_turn_deg; length, costs, threat (raw threat term) and max turn are medians over found paths."
    )
    skipped = [c["component"] for c in components if not c["available"]]
    if skipped:
        description += " Skipped: " + ", ".join(skipped) + " (see the components table)."
    out_tables = {"components": components, "worlds": world_rows}
    out_tables.update(tables)
    out_tables["target: cost vs OMPL (Paper A weights)"] = d1
    out_tables["target: length vs BIT* (length-only weights)"] = d2
    out_tables["lattice worlds: skyroute colonies vs python-motion-planning"] = cmp_table
    out_tables["target: ACA vs pmp ACO"] = d3
    resumed = [w.name for w in worlds if w.name in checkpoint.worlds and w.name in checkpoint_loaded]
    if resumed:
        description += f" Resumed from a checkpoint: {', '.join(resumed)} (their rows come from the interrupted run)."
    checkpoint.clear()
    return {"description": description, "targets": [t1, t2, t3], "tables": out_tables}
