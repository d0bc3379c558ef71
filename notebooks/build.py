"""Build (and optionally execute) the three report notebooks from the cell sources below.

    python notebooks/build.py            # write the .ipynb files (no outputs)
    python notebooks/build.py --execute  # write and execute them in place (committed with outputs)

Cells read ``SKYROUTE_QUICK=1`` from the environment to shrink budgets; the test suite executes the
notebooks that way. Key claims are asserted inside the notebooks, so an executed notebook is a test.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent

SETUP = """\
import os
from pathlib import Path
import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from IPython.display import Image, display
import skyroute

QUICK = os.environ.get("SKYROUTE_QUICK") == "1"
ROOT = Path.cwd() if (Path.cwd() / "examples").is_dir() else Path.cwd().parent
EX = ROOT / "examples"
OUT = Path(os.environ.get("SKYROUTE_NB_OUT", ROOT / "out" / "notebooks"))
OUT.mkdir(parents=True, exist_ok=True)
"""

PLAN_THEN_REFINE = [
    new_markdown_cell("# Plan, then refine\n\nA discrete ACA plan on the lattice warm-starts the convex smoothing and the "
                      "CasADi/IPOPT NLP; the result is verified independently by swept-capsule FCL checks."),
    new_code_cell(SETUP),
    new_markdown_cell("## 2D: Paper A's world"),
    new_code_cell("""\
scenario = skyroute.load_scenario(EX / "paper_2d.toml")
plan = skyroute.plan(scenario, planner="aca", resolution=1.0, seed=0)
print(plan.status, f"length {plan.length:.3f} m, cost {plan.cost.total:.4f}, {plan.inflection_points} inflections")
traj = skyroute.refine(plan)
rep = traj.report
print(rep.status, rep.message)
print(traj.verification)
assert plan and traj.verification.collision_free
assert traj.verification.max_turn_deg <= scenario.vehicle.max_turn_deg + 1e-3
"""),
    new_code_cell("""\
from skyroute.viz.refine import plot_trajectory
plot_trajectory(traj, plan, OUT / "ptr_2d.png")
display(Image(filename=str(OUT / "ptr_2d.png")))
"""),
    new_markdown_cell("Cost before and after refinement, term by term (same cost model):"),
    new_code_cell("""\
before, after = plan.cost, skyroute.CostModel(scenario).evaluate(traj.waypoints)
for t in skyroute.TERMS:
    print(f"{t:9s} {before.weighted[t]:.4f} -> {after.weighted[t]:.4f}")
print(f"total     {before.total:.4f} -> {after.total:.4f}")
"""),
    new_markdown_cell("## 3D: cones, turn and climb limits"),
    new_code_cell("""\
s3 = skyroute.load_scenario(EX / "paper_3d.toml")
plan3 = skyroute.plan(s3, planner="aca", seed=0, termination=skyroute.Termination(max_iterations=10 if QUICK else 30))
traj3 = skyroute.refine(plan3)
v = traj3.verification
print(plan3.status, f"{plan3.length:.0f} m ->", traj3.report.status, f"{np.linalg.norm(np.diff(traj3.waypoints, axis=0), axis=1).sum():.0f} m")
print(f"max turn {v.max_turn_deg:.1f} deg (limit {s3.vehicle.max_turn_deg}), max climb {v.max_climb_deg:.1f}, max dive {v.max_dive_deg:.1f}")
assert v.collision_free
"""),
    new_code_cell("""\
plot_trajectory(traj3, plan3, OUT / "ptr_3d.png")
display(Image(filename=str(OUT / "ptr_3d.png")))
"""),
    new_markdown_cell("From the side: the route's altitude over the ground (sampled at the terrain's resolution) and the "
                      "vertical section of every cone under it, so a route over a cone is seen to pass above it. The "
                      "interactive 3D view (terrain, solids, plan, trajectory) is a self-contained HTML file."),
    new_code_cell("""\
from skyroute.viz.side import plot_side, side_profile
from skyroute.viz.view3d import write_view
plot_side(s3, traj3.waypoints, OUT / "ptr_3d_side.png")
display(Image(filename=str(OUT / "ptr_3d_side.png")))
prof = side_profile(s3, traj3.waypoints)
clear_above = prof.points[:, 2] - prof.ground
print(f"lowest height above the ground along the route: {clear_above.min():.0f} m")
assert clear_above.min() > 0
html = write_view(s3, OUT / "ptr_3d_view.html", plan=plan3.waypoints, trajectory=traj3.waypoints)
print(f"3D view: {html.name}, {html.stat().st_size / 1e6:.1f} MB, opens offline")
"""),
    new_markdown_cell("## Convergence over seeds\n\nACA on the 2D world with three seeds: the mean of the best cost "
                      "(solid) and of each iteration's mean (dashed), with the min-max spread over seeds shaded."),
    new_code_cell("""\
from skyroute.viz.plan import convergence_bands, plot_convergence
problem = skyroute.Problem.build(scenario, resolution=1.0)
runs = [skyroute.plan(scenario, "aca", seed=k, problem=problem, termination=skyroute.Termination(max_iterations=8 if QUICK else 30))
        for k in range(3)]
plot_convergence({"aca": runs}, OUT / "ptr_convergence.png")
display(Image(filename=str(OUT / "ptr_convergence.png")))
b = convergence_bands(runs)
assert np.all(np.diff(b["best_mean"]) <= 1e-12)  # the best so far never gets worse, on average either
print(f"best after {len(b['iteration'])} iterations: {b['best_mean'][-1]:.4f} (spread {b['best_hi'][-1] - b['best_lo'][-1]:.4f})")
"""),
]

WEIGHT_SENSITIVITY = [
    new_markdown_cell("# Weights and their sensitivity\n\nAHP weights from expert judgments, their consistency, a repair "
                      "of inconsistent judgments, and how far each weight can move before the route changes."),
    new_code_cell(SETUP),
    new_code_cell("""\
from skyroute.weights import weights_from_file, suggest_repair, load_judgments, solve_ahp
paper = weights_from_file(EX / "judgments_paper.toml")
print({k: round(v, 4) for k, v in paper.to_dict()["weights"].items()}, f"CR = {paper.cr:.4f}")
assert np.allclose(paper.as_weights().as_array(), skyroute.Weights.paper_default().as_array(), atol=1e-9)
"""),
    new_markdown_cell("An inconsistent set of judgments: the solver names the bad judgment and proposes the fewest changes."),
    new_code_cell("""\
bad = load_judgments(EX / "judgments_inconsistent.toml")
res = solve_ahp(bad.matrix, on_inconsistent="accept")
fix = suggest_repair(bad.matrix)
for c in fix.changes:
    print(f"revise {c.i}/{c.j}: {c.old:.3g} -> {c.new:g}")
print(f"CR {res.cr:.3f} -> {fix.cr:.4f}")
assert res.cr >= 0.1 and fix.cr < 0.1 and len(fix.changes) == 1
"""),
    new_markdown_cell("On the command line, `skyroute weights examples/judgments_inconsistent.toml` stops with exit code 2 "
                      "and prints this repair as lines to paste into the file; `--repair` writes "
                      "`judgments_inconsistent.repaired.toml` and prints its weights."),
    new_markdown_cell("## A one-at-a-time and Dirichlet study on paper_2d (lattice optimum per variant)"),
    new_code_cell("""\
from skyroute.studies import load_study, stability_intervals, monte_carlo_stats, run_study, read_results
study = load_study(EX / "paper_2d_study.toml")
csv_path = OUT / "study_paper_2d.csv"
run = run_study(study, csv_path, executor="serial" if QUICK else "process", progress=False, max_runs=30 if QUICK else None)
rows = read_results(csv_path)
print(f"{len(rows)} rows")
assert len({r["run_id"] for r in rows}) == len(rows)
"""),
    new_code_cell("""\
for si in stability_intervals(rows)[:7]:
    print(f"{si.term:9s} base {si.base_weight:.3f}: route stable for weight in [{si.weight_low:.3f}, {si.weight_high:.3f}]")
"""),
    new_code_cell("""\
from skyroute.viz.study import plot_tornado, plot_scatter
plot_tornado(rows, OUT / "tornado.png", metric="length")
display(Image(filename=str(OUT / "tornado.png")))
plot_scatter(rows, OUT / "scatter.png")
display(Image(filename=str(OUT / "scatter.png")))
"""),
    new_code_cell("""\
from skyroute.viz.study import plot_routes
plot_routes(rows, skyroute.load_scenario(EX / "paper_2d.toml"), OUT / "routes.png")
display(Image(filename=str(OUT / "routes.png")))
"""),
]

PAPER_A_DISCUSSION = """\
**Why the colonies end far above the lattice optimum.** The cause is sampling, not the pheromone rule.
Under Paper A's step rule one first-iteration ant walks the lattice optimum with the probability printed
below (log10 P), and a run has 30 x 50 = 1,500 walks: the optimum's corridor is practically never walked,
so no pheromone update can reinforce it, and the colony refines the corridors `1/d` and the field do
draw (towards the straight line). Every setting of `rho`, `alpha`, `beta`, `xi`, the pheromone bounds, the
deposit rule (iteration-best, global-best, both) and MAX-MIN restarts we tried stayed in those corridors
(`benchmarks/README.md`, "Colony tuning"; that sweep ran before the boundary ramp entered the cost
model). The default heuristic (`heuristic="cost-to-go"`, what the library uses) walks the optimum with
the probability printed last. Paper A's own costs are not published, so its "lower minimum path cost"
may hold against its own ACO on its own world without contradicting these figures.
"""

PAPER_REPRODUCTION = [
    new_markdown_cell("# Reproducing the papers\n\nPaper A: ACO against the ACA hybrid at the same budget, with Paper A's "
                      "own heuristic (Fig. 6, Figs. 7-11, the inflection counts of Figs. 4-5). Paper B: APF, Bug2 and the "
                      "improved APF+Bug2 on the large wall (Table 4) and the sensor-failure experiments (Table 5).\n\n"
                      "The Paper A figures below come from the committed colony benchmark "
                      "(`python -m benchmarks colony`, `benchmarks/results/colony.json`: 30 paired seeds per world, "
                      "30 ants x 50 iterations); a few of its runs are repeated live here."),
    new_code_cell(SETUP),
    new_markdown_cell("## Paper A as written: `heuristic=\"paper\"`\n\n"
                      "`eta = 1/d(j, goal)` (Eq. 18), heading-blind, 8-connected in 2D (26 in 3D); the allowed set of Eq. 15 "
                      "leaves out moves that turn beyond the 45 deg lattice turn allowance (the turn penalty `K_T` as a hard "
                      "rule); ACA adds `a_eff * lambda * |F| * max(cos theta, 0)` to `eta` (Eq. 24), with the control factor "
                      "`a_eff = max(0.2, d/D * (K-k)/K)`; pheromone update of Eq. 17 on the iteration-best and global-best "
                      "paths. Costs are the seven-term objective of our cost model, so the reference is the exact lattice "
                      "optimum (`LatticeSearch`), a lower bound of every colony's cost."),
    new_code_cell("""\
import json
RES = json.loads((ROOT / "benchmarks" / "results" / "colony.json").read_text())
rows = RES["tables"]["Paper A as written (heuristic='paper'), paired seeds"]
for r in rows:
    print(f"{r['world']:9s} {r['planner']}: median {r['median ratio']:.3f} x optimum (best {r['best ratio']:.3f}, worst "
          f"{r['worst ratio']:.3f}), iterations to final best {r['median iterations to final best']:g}, "
          f"inflections {r['median inflections']:g}, {r['seeds']} seeds")
"""),
    new_markdown_cell("A few of those runs, repeated here (same seeds, same code: the same numbers unless the cost model "
                      "changed since the benchmark was run):"),
    new_code_cell("""\
scenario = skyroute.load_scenario(EX / "paper_2d.toml")
problem = skyroute.Problem.build(scenario, resolution=1.0)
optimum = skyroute.plan(scenario, "lattice", problem=problem)
live = {name: [skyroute.plan(scenario, name, problem=problem, seed=s, heuristic="paper") for s in range(3)] for name in ("aco", "aca")}
for name, plans in live.items():
    print(name, [round(p.cost.objective / optimum.cost.objective, 3) for p in plans], "x optimum, inflections",
          [p.inflection_points for p in plans])
assert all(p.cost.objective >= optimum.cost.objective - 1e-9 for ps in live.values() for p in ps)  # the optimum is a lower bound
"""),
    new_markdown_cell("### Convergence (Paper A Fig. 6 and Figs. 7-9): mean best-so-far cost over 30 seeds, interquartile band"),
    new_code_cell("""\
fig, axes = plt.subplots(1, 2, figsize=(11, 4))
for ax, world in zip(axes, ("paper_2d", "paper_3d")):
    for name, colour in (("aco", "tab:blue"), ("aca", "tab:red")):
        c = RES["curves"].get(f"{world}/{name}")
        if c is None:
            continue
        it = np.arange(1, len(c["mean"]) + 1)
        ax.plot(it, c["mean"], color=colour, label=f"{name.upper()} mean")
        ax.fill_between(it, c["q25"], c["q75"], color=colour, alpha=0.2, label=f"{name.upper()} 25-75%")
    ax.axhline(1.0, color="k", ls=":", label="lattice optimum")
    ax.set_yscale("log"); ax.set_xlabel("iteration"); ax.set_ylabel("best cost / lattice optimum (log)"); ax.set_title(world); ax.legend()
fig.tight_layout(); fig.savefig(OUT / "paper_a_convergence.png", dpi=100); plt.close(fig)
display(Image(filename=str(OUT / "paper_a_convergence.png")))
"""),
    new_markdown_cell("### Paths (Paper A Figs. 4-5): the cheapest run of each colony, with its inflection count"),
    new_code_cell("""\
from skyroute.viz.world import draw_world
s3 = skyroute.load_scenario(EX / "paper_3d.toml")
fig, axes = plt.subplots(1, 2, figsize=(12, 5.5))
for ax, world, scen in ((axes[0], "paper_2d", scenario), (axes[1], "paper_3d", s3)):
    draw_world(ax, scen, labels=False)
    for name, colour, ls in (("lattice", "k", ":"), ("aco", "tab:blue", "-"), ("aca", "tab:red", "-")):
        p = RES["paths"].get(f"{world}/{name}")
        if p is None:
            continue
        w = np.array(p["waypoints"])
        ax.plot(w[:, 0], w[:, 1], ls=ls, color=colour, lw=1.6,
                label=f"{name}: {p['inflections']} inflections, {p['ratio']:.2f} x optimum")
    ax.legend(fontsize=7, loc="lower left"); ax.set_title(f"{world} (top view)")
fig.tight_layout(); fig.savefig(OUT / "paper_a_paths.png", dpi=100); plt.close(fig)
display(Image(filename=str(OUT / "paper_a_paths.png")))
"""),
    new_markdown_cell("### The 3D cone world: altitude along the cheapest ACA and ACO runs"),
    new_code_cell("""\
fig, ax = plt.subplots(figsize=(7, 3.5))
for name, colour in (("lattice", "k"), ("aco", "tab:blue"), ("aca", "tab:red")):
    p = RES["paths"].get(f"paper_3d/{name}")
    if p is None:
        continue
    w = np.array(p["waypoints"])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(w[:, :2], axis=0), axis=1))])
    ax.plot(s / 1000, w[:, 2], color=colour, label=name)
ax.set_xlabel("horizontal distance flown (km)"); ax.set_ylabel("altitude (m)"); ax.legend()
fig.tight_layout(); fig.savefig(OUT / "paper_a_3d_profile.png", dpi=100); plt.close(fig)
display(Image(filename=str(OUT / "paper_a_3d_profile.png")))
"""),
    new_markdown_cell("### Paper A's claims, our figures"),
    new_code_cell("""\
claims = RES["tables"]["Paper A claims, ACA against ACO"]
print(f"{'world':9s} | {'claim':70s} | {'our figure':32s} | reproduced")
for c in claims:
    print(f"{c['world']:9s} | {c['claim'].split(': ', 1)[1]:70s} | {c['our figure']:32s} | {'yes' if c['reproduced'] else 'NO'}")
"""),
    new_code_cell("""\
held = [c for c in claims if c["reproduced"]]
print(f"reproduced {len(held)} of {len(claims)} claims:")
for c in claims:
    print(("  yes " if c["reproduced"] else "  NO  ") + c["world"] + ": " + c["claim"].split(": ", 1)[1] + " -- " + c["our figure"])
"""),
    new_markdown_cell("""\
**Why the other two claims fail.** *paper_2d, ACA cheaper than ACO on >= 80% of seeds:* both colonies
stay in the corridors that `1/d` draws (see the probabilities above), and in 2D the field term mostly
re-weights moves inside those same corridors, so which of the two ends cheaper is close to a coin flip
(50% of seeds, Wilcoxon p = 0.81; medians 1.47 x and 1.45 x the optimum). *paper_3d, ACA's iterations
to its final best below ACO's:* ACO stops improving early on worse paths (median 2.56 x the optimum,
one seed at 449 x), while ACA keeps finding cheaper ones for longer (1.93 x, cheaper than ACO on 97% of
seeds): its later final best is the other side of its lower cost, not slower convergence to the same
path. Both figures are read from the colony benchmark above."""),
    new_markdown_cell(PAPER_A_DISCUSSION),
    new_code_cell("""\
for r in rows:
    print(f"{r['world']:9s} {r['planner']}: log10 P(one first-iteration ant walks the lattice optimum) = "
          f"{r['log10 P(an ant walks the optimum)']:.1f}")
from skyroute.core.planners import make_planner
default = make_planner("aca")
P = problem.lattice.points
opt_nodes = np.argmin(np.linalg.norm(P[:, None] - optimum.waypoints[None], axis=2), 0)
print(f"default heuristic, paper_2d: {default.walk_log10_probability(problem, opt_nodes):.2f}")
"""),
    new_markdown_cell("## Paper B, the large wall (Table 4)"),
    new_code_cell("""\
from skyroute.core.local import PotentialField, Bug2, PotentialFieldBug2, Sensor, simulate
wall = skyroute.load_scenario(EX / "bug2_wall.toml")
sims = {pl.name: simulate(wall, pl) for pl in (PotentialField(), Bug2(), PotentialFieldBug2())}
for name, sim in sims.items():
    print(f"{name:10s} {sim.status.value:14s} length {sim.length:7.2f} m")
print("Paper B: APF fails, Bug2 191.802, improved 184.361 (ratio 0.961)")
ratio = sims[PotentialFieldBug2().name].length / sims[Bug2().name].length
print(f"ours: ratio {ratio:.3f}")
assert not sims[PotentialField().name] and ratio <= 0.98
"""),
    new_code_cell("""\
from skyroute.viz.local import plot_paths
plot_paths(wall, sims, OUT / "paper_b_wall.png")
display(Image(filename=str(OUT / "paper_b_wall.png")))
"""),
    new_markdown_cell("## Paper B, brief sensor failure (Table 5): fixed and moving target\n\n"
                      "**What is set by the world and what is a result.** Paper B does not publish its geometry, so our "
                      "worlds place the obstacles to match its set-up. The *without rule* minimum distances, 2.446 m "
                      "(fixed target) and 2.325 m (moving target), are **built into the obstacle placement**: obstacle "
                      "No. 2 is centred 3.446 m off the straight line (radius 1 m) and No. 3 of the moving scene where "
                      "the blind UAV passes at 2.325 m. Reproducing those two numbers shows only that the UAV flies straight "
                      "when its faulty sensor cannot see the obstacle. Also fixed by the set-up: the 4.5 m at which the "
                      "fault starts, the 2 m faulty range, the 3 m influence radius and the 4 m expanded radius "
                      "(Table 5). The *with rule* distances (Paper B 3.418 m and 3.563 m) are **results** of the "
                      "dead-reckoned repulsion; the check is that they exceed the 3 m influence radius."),
    new_code_cell("""\
from skyroute.viz.local import plot_repulsion_distance
for world, body, paper in (("sensor_fault", 1, (2.446, 3.418)), ("sensor_fault_moving", 2, (2.325, 3.563))):
    s = skyroute.load_scenario(EX / f"{world}.toml")
    apf = PotentialField(step=0.25)
    t0 = simulate(s, apf, sensor=Sensor()).time_within(body, 4.5)  # the fault starts 4.5 m from the obstacle
    res = {}
    for name, rule in (("without rule", None), ("expanded range", "flown")):
        sensor = Sensor(detection_range=6.0, fault_range=2.0, faults=[(t0, t0 + 3.0)], expanded_radius=4.0, dead_reckoning=rule)
        res[name] = simulate(s, apf, sensor=sensor)
    d = {k: float(np.min(v.distances[:, body])) for k, v in res.items()}
    print(f"{world}: min distance to obstacle without rule {d['without rule']:.3f} m, with it {d['expanded range']:.3f} m "
          f"(Paper B {paper[0]} / {paper[1]}); influence radius 3.0 m")
    assert d["without rule"] < 3.0 < d["expanded range"]
    plot_repulsion_distance(res["expanded range"], OUT / f"{world}_repulsion.png", body=body, rho=3.0, rho_b=4.0,
                            others={"without rule": res["without rule"]})
    display(Image(filename=str(OUT / f"{world}_repulsion.png")))
"""),
]

import geo_cells  # noqa: E402

NOTEBOOKS = {
    "plan_then_refine.ipynb": PLAN_THEN_REFINE,
    "geodetic_mission.ipynb": geo_cells.cells(SETUP),
    "weight_sensitivity.ipynb": WEIGHT_SENSITIVITY,
    "paper_reproduction.ipynb": PAPER_REPRODUCTION,
}


def build(names=None) -> list[Path]:
    paths = []
    for name, cells in NOTEBOOKS.items():
        if names and name not in names:
            continue
        nb = new_notebook(cells=cells, metadata={"kernelspec": {"name": "python3", "display_name": "Python 3", "language": "python"}})
        path = HERE / name
        nbformat.write(nb, path)
        paths.append(path)
    return paths


def execute(path: Path, *, cwd: Path | None = None, timeout: int = 900) -> nbformat.NotebookNode:
    """Execute a notebook with nbclient and return it (raises CellExecutionError on a failing cell)."""
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=timeout, kernel_name="python3", resources={"metadata": {"path": str(cwd or HERE)}}).execute()
    return nb


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--execute", action="store_true")
    ap.add_argument("names", nargs="*")
    args = ap.parse_args()
    for p in build(args.names):
        if args.execute:
            os.environ.setdefault("SKYROUTE_NB_OUT", str(HERE.parent / "out" / "notebooks"))
            nbformat.write(execute(p), p)
        print(p)
