"""``skyroute validate`` and ``skyroute plan`` (with ``--refine``): scenario summary, plan, trajectory."""

from __future__ import annotations

import math
from pathlib import Path

import typer
from rich.table import Table

from .common import (
    EXIT_NO_PATH,
    MAX_POINTS_HELP,
    OUTSIDE_HELP,
    check_out,
    err_console,
    fail,
    out_console,
    save_json,
    set_limits,
    shown,
)


def _weights_from(path: Path | None):
    if path is None:
        return None
    from ..errors import InconsistentJudgmentsError
    from ..weights.judgments import weights_from_file

    try:
        return weights_from_file(path).as_weights()
    except InconsistentJudgmentsError as exc:
        fail(_cli_advice(str(exc), path))


def _cli_advice(message: str, path: Path) -> str:
    """An inconsistency message whose advice is a command, not a Python call."""
    # Short, because errors are cut to one line of ~300 characters and the step must survive the cut.
    step = f"repair it with `skyroute weights {path} --repair`"
    for python_call in ("or call suggest_repair()", "call suggest_repair()"):
        if python_call in message:
            return message.replace(python_call, f"or {step}" if python_call.startswith("or") else step)
    return f"{message}; {step}"


def validate(
    file: Path = typer.Argument(..., help="scenario file (.toml, .json, .yaml)"),
    allow_outside_paths: bool = typer.Option(False, "--allow-outside-paths", help=OUTSIDE_HELP),
) -> None:
    """Check a scenario file and print a one-screen summary."""
    from ..io import load_scenario

    set_limits(None, allow_outside_paths)
    s = load_scenario(file)
    table = Table(title=f"{shown(s.name)} ({shown(str(file))})", show_header=False)
    table.add_row("dimension", f"{s.dim}D, bounds {list(s.bounds.min)} .. {list(s.bounds.max)} m")
    course = f", course {s.start.course_deg} deg" if s.start.course_deg is not None else ""
    table.add_row("start", f"{list(s.start.position)}{course}")
    attack = f", attack {s.goal.attack_course_deg} ± {s.goal.attack_tolerance_deg} deg" if s.goal.attack_course_deg is not None else ""
    table.add_row("goal", f"{list(s.goal.position)}{attack}  (straight distance {s.straight_distance:.2f} m)")
    v = s.vehicle
    envelope = "".join([f", bank <= {v.max_bank_deg:g} deg" if v.max_bank_deg is not None else "",
                        f", climb rate <= {v.max_climb_rate:g} m/s" if v.max_climb_rate is not None else "",
                        f", turn radius >= {v.turn_radius_limit:.1f} m" if v.turn_radius_limit > 0 else ""])
    table.add_row("vehicle", f"radius {v.radius} m, speed {v.speed} m/s, turn <= {v.max_turn_deg} deg, climb <= {v.max_climb_deg} deg, dive <= {v.max_dive_deg} deg{envelope}")
    for group in ("obstacles", "no_fly"):
        shapes = getattr(s, group)
        kinds: dict[str, int] = {}
        for sh in shapes:
            kinds[sh.type] = kinds.get(sh.type, 0) + 1
        table.add_row(group, ", ".join(f"{n} {k}" for k, n in kinds.items()) or "none")
    table.add_row("threats", ", ".join(t.label(i) for i, t in enumerate(s.threats)) or "none")
    table.add_row("terrain", "yes" if s.terrain is not None else "none")
    out_console.print(table)
    out_console.print("[green]valid[/green]")


def plan(
    file: Path = typer.Argument(..., help="scenario file"),
    planner: str = typer.Option("lattice", help="lattice | aco | aca"),
    resolution: float | None = typer.Option(None, help="lattice spacing (m); default from the world"),
    seed: int | None = typer.Option(0, min=0, max=2**32 - 1, help="seed of stochastic planners"),
    iterations: int | None = typer.Option(None, min=0, max=1_000_000, help="iteration budget of the colonies"),
    heuristic: str | None = typer.Option(None, help="colonies: cost-to-go (default) | paper (Paper A as written)"),
    param: list[str] = typer.Option([], "--param", help="planner parameter NAME=VALUE (repeatable), e.g. --param beta=5"),
    weights: Path | None = typer.Option(None, help="AHP judgments file giving the seven weights"),
    refine: bool = typer.Option(False, "--refine", help="refine the plan into a verified trajectory"),
    time_limit: float = typer.Option(10.0, "--time-limit", help="wall-time budget of refinement (s), model build included"),
    max_iterations: int | None = typer.Option(None, "--max-iterations", min=0, max=10_000_000,
                                              help="IPOPT iterations allowed to refinement (deterministic, unlike --time-limit)"),
    out: Path = typer.Option(Path("out"), help="output folder"),
    plot: bool = typer.Option(False, "--plot", help="write PNG figures"),
    max_lattice_points: int | None = typer.Option(None, "--max-lattice-points", min=1, help=MAX_POINTS_HELP),
    allow_outside_paths: bool = typer.Option(False, "--allow-outside-paths", help=OUTSIDE_HELP),
) -> None:
    """Plan a global path (and refine it); writes plan.json (and trajectory.json)."""
    if not (math.isfinite(time_limit) and time_limit > 0):
        fail(f"--time-limit: must be a number of seconds > 0, got {time_limit!r}")
    if resolution is not None and not (math.isfinite(resolution) and resolution > 0):
        fail(f"--resolution: must be a number of metres > 0, got {resolution!r}")
    set_limits(max_lattice_points, allow_outside_paths)
    check_out(out)
    from ..core.planners import REGISTRY
    from ..io import load_scenario

    if planner not in REGISTRY:
        fail(f"--planner: unknown planner {planner!r}; choose one of {', '.join(sorted(REGISTRY))}")
    from ..cli_tools import DelayedStatus
    from ..core.problem import Problem

    params = _planner_params(REGISTRY[planner], param, heuristic)
    scenario = load_scenario(file)
    w = _weights_from(weights)
    if resolution is not None:
        from ..core.lattice import check_size

        check_size(scenario, resolution)  # the lattice's size, before the lattice (and any weights) is built
    with DelayedStatus(err_console, f"building the lattice of {shown(scenario.name)}..."):
        problem = Problem.build(scenario, resolution=resolution, weights=w)
    result = _run_planner(scenario, problem, planner, params, iterations, seed)
    data = result.to_dict()
    data["scenario_file"] = str(Path(file).resolve())
    _add_geodetic(data, scenario)
    save_json(out / "plan.json", data)
    _print_plan(result, out / "plan.json")
    if plot:
        from ..viz.plan import plot_plan

        plot_plan(result, out / "plan.png")
        if scenario.dim == 3 and len(result.waypoints):
            from ..cli_tools import write_3d_views

            write_3d_views(scenario, out, plan=result.waypoints)
    if not result:
        raise typer.Exit(EXIT_NO_PATH)
    if refine:
        _refine_and_write(result, scenario, file, time_limit, out, plot, max_iterations)


def _run_planner(scenario, problem, planner: str, params: dict, iterations: int | None, seed: int | None):
    """The plan, with the planner's progress on stderr."""
    from ..api import plan as make_plan
    from ..cli_tools import DelayedStatus, ReportingTermination
    from ..core.planners import make_planner

    with DelayedStatus(err_console, f"planning with {planner}...") as status:
        def report(it, limit):
            status.update(f"{planner}: iteration {it}" + (f" of {limit}" if limit else ""))

        # The planner's own budget unless --iterations: a colony given no limit at all would drop the reporter.
        budget = iterations if iterations is not None else getattr(make_planner(planner, **params), "max_iterations", None)
        term = ReportingTermination(max_iterations=budget, report=report)
        result = make_plan(scenario, planner, seed=seed, termination=term, problem=problem, **params)
    return result


def _refine_and_write(result, scenario, file: Path, time_limit: float, out: Path, plot: bool,
                      max_iterations: int | None = None) -> None:
    """``--refine``: the trajectory, its JSON (and figures); exit 1 when no verified trajectory came of it."""
    from ..cli_tools import DelayedStatus
    from ..refine import refine as do_refine

    with DelayedStatus(err_console, "refining...") as status:
        traj = do_refine(result, time_limit=time_limit, max_iterations=max_iterations,
                         progress=lambda stage, msg: status.update(f"refining ({stage}): {msg}"))
    tdata = traj.to_dict()
    tdata["scenario_file"] = str(Path(file).resolve())
    _add_geodetic(tdata, scenario)
    save_json(out / "trajectory.json", tdata)
    rep = traj.report
    out_console.print(f"refine: [bold]{rep.status}[/bold] — {rep.message or 'ok'}; wrote {out / 'trajectory.json'}")
    if plot:
        from ..viz.refine import plot_trajectory

        plot_trajectory(traj, result, out / "trajectory.png")
        if scenario.dim == 3:
            from ..cli_tools import write_3d_views

            write_3d_views(scenario, out, plan=result.waypoints, trajectory=traj.waypoints)
    if not traj:  # INFEASIBLE or FAILED: no verified trajectory to fly
        raise typer.Exit(EXIT_NO_PATH)


def _add_geodetic(data: dict, scenario) -> None:
    if scenario.origin is not None and data.get("waypoints"):
        from ..geo import geodetic_waypoints

        data["geodetic"] = geodetic_waypoints(scenario, data["waypoints"])


def _planner_params(cls, items: list[str], heuristic: str | None) -> dict:
    """``--param NAME=VALUE`` and ``--heuristic`` as keyword arguments of planner ``cls``, checked by building it."""
    specs = cls.PARAMS
    params: dict = {}
    if heuristic is not None:
        if "heuristic" not in specs:
            fail(f"--heuristic: planner {cls.name!r} has no heuristic choice (the colonies aco and aca have)")
        params["heuristic"] = heuristic
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or name not in specs:
            listed = ", ".join(f"{k} ({_param_range(v)})" for k, v in specs.items())
            fail(f"--param {item!r}: expected NAME=VALUE with NAME one of {listed or 'none'}")
        kind = specs[name].kind
        try:
            params[name] = kind(text) if kind in (int, float, str) else text
        except ValueError:
            fail(f"--param {name}: {text!r} is not a{'n' if kind is int else ''} {kind.__name__} ({_param_range(specs[name])})")
    try:
        cls(**params)
    except (ValueError, TypeError) as exc:
        fail(f"--param/--heuristic: {exc}")
    return params


def _param_range(spec) -> str:
    if spec.kind is str:
        return f"{spec.doc or 'text'}; default {spec.default}"
    lo = "-inf" if spec.low is None else f"{spec.low:g}"
    hi = "inf" if spec.high is None else f"{spec.high:g}"
    return f"{spec.kind.__name__} {lo}..{hi}"


def _print_plan(result, path: Path) -> None:
    table = Table(title=f"{result.planner} on {shown(result.scenario_name)}: {result.status.value}")
    table.add_column("term")
    table.add_column("raw", justify="right")
    table.add_column("normalised", justify="right")
    table.add_column("weighted", justify="right")
    if result.cost is not None:
        for t in result.cost.raw:
            table.add_row(t, f"{result.cost.raw[t]:.4g}", f"{result.cost.normalized[t]:.4f}", f"{result.cost.weighted[t]:.4f}")
        table.add_row("total", "", "", f"{result.cost.total:.4f}")
        # Hard limits are not weighed terms: each violation (rad, or a fraction) and the penalty K * sum.
        for name, v in result.cost.violations.items():
            table.add_row(f"violation: {name}", f"{v:.4g}", "", "[red]broken[/red]" if v > 1e-9 else "ok")
        table.add_row("penalty", "", "", f"{result.cost.penalty:.4g}")
    out_console.print(table)
    extra = f", {result.iterations} iterations (converged at {result.iterations_to_converge})" if result.iterations else ""
    out_console.print(f"length {result.length:.3f} m, {len(result.waypoints)} waypoints, {result.inflection_points} inflections{extra}, "
                      f"{result.wall_time_s * 1e3:.1f} ms; wrote {path}")
    if result.message:
        out_console.print(result.message)
