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
print(f"CR = {res.cr:.3f}; repair:", fix.changes, f"-> CR = {fix.cr:.4f}")
assert res.cr >= 0.1 and fix.cr < 0.1 and len(fix.changes) == 1
"""),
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
]

PAPER_REPRODUCTION = [
    new_markdown_cell("# Reproducing the papers\n\nPaper A: ACO against the ACA hybrid at the same budget (Fig. 6, "
                      "Figs. 10-11, Tables 5-7: mean, max and best cost over ten runs). Paper B: APF, Bug2 and the "
                      "improved APF+Bug2 on the large wall (Table 4) and the sensor-failure experiments (Table 5)."),
    new_code_cell(SETUP),
    new_markdown_cell("## Paper A, 2D"),
    new_code_cell("""\
scenario = skyroute.load_scenario(EX / "paper_2d.toml")
problem = skyroute.Problem.build(scenario, resolution=1.0)
optimum = skyroute.plan(scenario, "lattice", problem=problem)
seeds = range(3 if QUICK else 10)
runs = {name: [skyroute.plan(scenario, name, problem=problem, seed=s) for s in seeds] for name in ("aco", "aca")}
print(f"lattice optimum {optimum.cost.objective:.5f}")
for name, plans in runs.items():
    c = np.array([p.cost.objective for p in plans])
    it = [p.iterations_to_converge for p in plans]
    print(f"{name}: mean {c.mean():.5f}  max {c.max():.5f}  best {c.min():.5f}  ratio to optimum {np.median(c) / optimum.cost.objective:.4f}  "
          f"median iterations to converge {np.median(it):.0f}  inflections {np.median([p.inflection_points for p in plans]):.0f}")
aca_med = np.median([p.cost.objective for p in runs["aca"]])
assert aca_med <= 1.01 * optimum.cost.objective + 1e-12  # the issue's target on paper_2d
assert all(p.cost.objective >= optimum.cost.objective - 1e-9 for ps in runs.values() for p in ps)  # optimum is a lower bound
"""),
    new_markdown_cell("With the default heading-aware cost-to-go heuristic both colonies hold the lattice optimum from the "
                      "first iterations. Paper A's own heuristic, eta = 1/d(j, goal) (`distance=\"euclidean\"`), is where "
                      "the pheromone and the potential field do the work:"),
    new_code_cell("""\
paper_runs = {name: [skyroute.plan(scenario, name, problem=problem, seed=s, distance="euclidean") for s in seeds] for name in ("aco", "aca")}
for name, plans in paper_runs.items():
    c = np.array([p.cost.objective for p in plans])
    print(f"{name} (eta = 1/d): mean {c.mean():.5f}  max {c.max():.5f}  best {c.min():.5f}  ratio to optimum {np.median(c) / optimum.cost.objective:.3f}  "
          f"inflections {np.median([p.inflection_points for p in plans]):.0f}")
runs = paper_runs  # the convergence figure below shows Paper A's setting
"""),
    new_code_cell("""\
fig, ax = plt.subplots(figsize=(6, 4))
for name, plans in runs.items():
    h = np.array([p.history_best for p in plans])
    ax.plot(np.arange(1, h.shape[1] + 1), np.median(h, axis=0), label=f"{name} (median best of {len(plans)} runs)")
ax.axhline(optimum.cost.objective, color="k", ls=":", label="lattice optimum")
ax.set_yscale("log"); ax.set_xlabel("iteration"); ax.set_ylabel("objective"); ax.legend(); ax.set_title("Paper A Fig. 6 (2D)")
fig.savefig(OUT / "paper_a_fig6.png", dpi=100); plt.close(fig)
display(Image(filename=str(OUT / "paper_a_fig6.png")))
"""),
    new_markdown_cell("## Paper A, 3D, iteration cap 20 (Figs. 10-11)"),
    new_code_cell("""\
s3 = skyroute.load_scenario(EX / "paper_3d.toml")
p3 = skyroute.Problem.build(s3)
cap = skyroute.Termination(max_iterations=20)
runs3 = {name: [skyroute.plan(s3, name, problem=p3, seed=s, termination=cap) for s in range(2 if QUICK else 10)] for name in ("aco", "aca")}
for name, plans in runs3.items():
    c = np.array([p.cost.objective for p in plans])
    print(f"{name}: mean {c.mean():.3f} max {c.max():.3f} best {c.min():.3f}; median iterations to converge "
          f"{np.median([p.iterations_to_converge for p in plans]):.0f}; median time {np.median([p.wall_time_s for p in plans]):.2f} s")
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
    new_markdown_cell("## Paper B, brief sensor failure (Table 5): fixed and moving target"),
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

NOTEBOOKS = {
    "plan_then_refine.ipynb": PLAN_THEN_REFINE,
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
