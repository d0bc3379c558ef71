"""The ``skyroute`` command line (typer + rich).

Exit codes: 0 success, 1 the run completed but found no usable path, 2 bad input (one line on stderr
naming the file, the field and the fix), 3 an internal error (one line; ``SKYROUTE_DEBUG=1`` for the
traceback), 4 a study completed but some of its runs raised (status ERROR in their rows; runs that
merely found no path do not count).
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from .cli_tools import FlagsGroup
from .errors import SkyrouteError

app = typer.Typer(cls=FlagsGroup, add_completion=False, no_args_is_help=True,
                  help="UAV path planning that plans, then refines.")
out_console = Console()
err_console = Console(stderr=True, highlight=False, soft_wrap=True)

EXIT_OK, EXIT_NO_PATH, EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_RUN_ERRORS = 0, 1, 2, 3, 4


def _fail(message: str, code: int = EXIT_BAD_INPUT) -> None:
    from .limits import one_line

    err_console.print(one_line(f"error: {message}"), markup=False)
    raise typer.Exit(code)


def _write_json(path: Path, data: dict) -> None:
    from .encoding import write_json

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json(path, data)
    except OSError as exc:
        _fail(f"--out: cannot write {path}: {exc.strerror or exc}")


def _check_out(out: Path, option: str = "--out") -> None:
    """Before any work: ``out`` is (or can be made) a writable folder with room for a small file."""
    if out.exists() and not out.is_dir():
        _fail(f"{option}: {out} exists and is not a folder; give a folder name")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".skyroute-write-test-{os.getpid()}"
        with open(probe, "wb") as f:
            f.write(b"\0" * 4096)
            f.flush()
            os.fsync(f.fileno())
        probe.unlink()
    except OSError as exc:
        _fail(f"{option}: cannot write to {out}: {exc.strerror or exc}; give a writable folder")


def _shown(text: str, width: int = 80) -> str:
    """A user-given name for rich output: one line, cut, with markup escaped (``[bold]`` in a name is text)."""
    from rich.markup import escape

    from .limits import one_line

    return escape(one_line(str(text), width))


def _set_limits(max_lattice_points: int | None, allow_outside_paths: bool) -> None:
    from . import limits
    from .core.meshio import allow_outside_paths as allow

    limits.override("lattice_points", max_lattice_points)
    if allow_outside_paths:
        allow(True)


MAX_POINTS_HELP = "largest lattice (grid points; default 5,000,000 and a 4 GB memory estimate), see skyroute.limits"
OUTSIDE_HELP = "let mesh files lie outside the scenario's folder"


def _weights_from(path: Path | None):
    if path is None:
        return None
    from .errors import InconsistentJudgmentsError
    from .weights.judgments import weights_from_file

    try:
        return weights_from_file(path).as_weights()
    except InconsistentJudgmentsError as exc:
        _fail(_cli_advice(str(exc), path))


def _cli_advice(message: str, path: Path) -> str:
    """An inconsistency message whose advice is a command, not a Python call."""
    # Short, because errors are cut to one line of ~300 characters and the step must survive the cut.
    step = f"repair it with `skyroute weights {path} --repair`"
    for python_call in ("or call suggest_repair()", "call suggest_repair()"):
        if python_call in message:
            return message.replace(python_call, f"or {step}" if python_call.startswith("or") else step)
    return f"{message}; {step}"


@app.command()
def validate(
    file: Path = typer.Argument(..., help="scenario file (.toml, .json, .yaml)"),
    allow_outside_paths: bool = typer.Option(False, "--allow-outside-paths", help=OUTSIDE_HELP),
) -> None:
    """Check a scenario file and print a one-screen summary."""
    from .io import load_scenario

    _set_limits(None, allow_outside_paths)
    s = load_scenario(file)
    table = Table(title=f"{_shown(s.name)} ({_shown(str(file))})", show_header=False)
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


@app.command()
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
    out: Path = typer.Option(Path("out"), help="output folder"),
    plot: bool = typer.Option(False, "--plot", help="write PNG figures"),
    max_lattice_points: int | None = typer.Option(None, "--max-lattice-points", min=1, help=MAX_POINTS_HELP),
    allow_outside_paths: bool = typer.Option(False, "--allow-outside-paths", help=OUTSIDE_HELP),
) -> None:
    """Plan a global path (and refine it); writes plan.json (and trajectory.json)."""
    if not (math.isfinite(time_limit) and time_limit > 0):
        _fail(f"--time-limit: must be a number of seconds > 0, got {time_limit!r}")
    if resolution is not None and not (math.isfinite(resolution) and resolution > 0):
        _fail(f"--resolution: must be a number of metres > 0, got {resolution!r}")
    _set_limits(max_lattice_points, allow_outside_paths)
    _check_out(out)
    from .api import plan as make_plan
    from .core.planners import REGISTRY, make_planner
    from .io import load_scenario

    if planner not in REGISTRY:
        _fail(f"--planner: unknown planner {planner!r}; choose one of {', '.join(sorted(REGISTRY))}")
    from .cli_tools import DelayedStatus, ReportingTermination
    from .core.problem import Problem

    params = _planner_params(REGISTRY[planner], param, heuristic)
    scenario = load_scenario(file)
    w = _weights_from(weights)
    if resolution is not None:
        from .core.lattice import check_size

        check_size(scenario, resolution)  # the lattice's size, before the lattice (and any weights) is built
    with DelayedStatus(err_console, f"building the lattice of {_shown(scenario.name)}..."):
        problem = Problem.build(scenario, resolution=resolution, weights=w)
    with DelayedStatus(err_console, f"planning with {planner}...") as status:
        def report(it, limit):
            status.update(f"{planner}: iteration {it}" + (f" of {limit}" if limit else ""))

        # The planner's own budget unless --iterations: a colony given no limit at all would drop the reporter.
        budget = iterations if iterations is not None else getattr(make_planner(planner, **params), "max_iterations", None)
        term = ReportingTermination(max_iterations=budget, report=report)
        result = make_plan(scenario, planner, seed=seed, termination=term, problem=problem, **params)
    data = result.to_dict()
    data["scenario_file"] = str(Path(file).resolve())
    _add_geodetic(data, scenario)
    _write_json(out / "plan.json", data)
    _print_plan(result, out / "plan.json")
    if plot:
        from .viz.plan import plot_plan

        plot_plan(result, out / "plan.png")
        if scenario.dim == 3 and len(result.waypoints):
            from .cli_tools import write_3d_views

            write_3d_views(scenario, out, plan=result.waypoints)
    if not result:
        raise typer.Exit(EXIT_NO_PATH)
    if refine:
        from .refine import refine as do_refine

        with DelayedStatus(err_console, "refining...") as status:
            traj = do_refine(result, time_limit=time_limit,
                             progress=lambda stage, msg: status.update(f"refining ({stage}): {msg}"))
        tdata = traj.to_dict()
        tdata["scenario_file"] = str(Path(file).resolve())
        _add_geodetic(tdata, scenario)
        _write_json(out / "trajectory.json", tdata)
        rep = traj.report
        out_console.print(f"refine: [bold]{rep.status}[/bold] — {rep.message or 'ok'}; wrote {out / 'trajectory.json'}")
        if plot:
            from .viz.refine import plot_trajectory

            plot_trajectory(traj, result, out / "trajectory.png")
            if scenario.dim == 3:
                from .cli_tools import write_3d_views

                write_3d_views(scenario, out, plan=result.waypoints, trajectory=traj.waypoints)
        if not traj:  # INFEASIBLE or FAILED: no verified trajectory to fly
            raise typer.Exit(EXIT_NO_PATH)


def _add_geodetic(data: dict, scenario) -> None:
    if scenario.origin is not None and data.get("waypoints"):
        from .geo import geodetic_waypoints

        data["geodetic"] = geodetic_waypoints(scenario, data["waypoints"])


def _planner_params(cls, items: list[str], heuristic: str | None) -> dict:
    """``--param NAME=VALUE`` and ``--heuristic`` as keyword arguments of planner ``cls``, checked by building it."""
    specs = cls.PARAMS
    params: dict = {}
    if heuristic is not None:
        if "heuristic" not in specs:
            _fail(f"--heuristic: planner {cls.name!r} has no heuristic choice (the colonies aco and aca have)")
        params["heuristic"] = heuristic
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or name not in specs:
            listed = ", ".join(f"{k} ({_param_range(v)})" for k, v in specs.items())
            _fail(f"--param {item!r}: expected NAME=VALUE with NAME one of {listed or 'none'}")
        kind = specs[name].kind
        try:
            params[name] = kind(text) if kind in (int, float, str) else text
        except ValueError:
            _fail(f"--param {name}: {text!r} is not a{'n' if kind is int else ''} {kind.__name__} ({_param_range(specs[name])})")
    try:
        cls(**params)
    except (ValueError, TypeError) as exc:
        _fail(f"--param/--heuristic: {exc}")
    return params


def _param_range(spec) -> str:
    if spec.kind is str:
        return f"{spec.doc or 'text'}; default {spec.default}"
    lo = "-inf" if spec.low is None else f"{spec.low:g}"
    hi = "inf" if spec.high is None else f"{spec.high:g}"
    return f"{spec.kind.__name__} {lo}..{hi}"


def _print_plan(result, path: Path) -> None:
    table = Table(title=f"{result.planner} on {_shown(result.scenario_name)}: {result.status.value}")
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


@app.command("weights")
def weights_cmd(
    file: Path = typer.Argument(..., help="judgments file (TOML)"),
    method: str = typer.Option("eigenvector", help="eigenvector | geometric_mean"),
    as_json: bool = typer.Option(False, "--json", help="print JSON for machines"),
    accept_inconsistent: bool = typer.Option(False, "--accept-inconsistent",
                                             help="print the weights of inconsistent judgments (CR >= 0.1) instead of stopping"),
    repair: bool = typer.Option(False, "--repair", help="write the suggested repair to NAME.repaired.toml and use it"),
    out: Path | None = typer.Option(None, help="with --repair: where to write the repaired judgments"),
) -> None:
    """AHP weights from expert judgments: weights, lambda_max, CI, CR; stops (exit 2) on inconsistent
    judgments and shows the repair to paste, or applies it with --repair."""
    from .cli_tools import print_repair, write_repaired
    from .weights.judgments import weights_from_file

    report = weights_from_file(file, method=method, on_inconsistent="accept")
    if repair and not report.consistent:
        written = write_repaired(file, report, out)
        err_console.print(f"wrote the repaired judgments to {written}", markup=False)
        file, report = written, weights_from_file(written, method=method, on_inconsistent="accept")
    data = report.to_dict()
    usable = report.consistent or accept_inconsistent
    if as_json:
        from .encoding import dumps

        sys.stdout.write(dumps(data) + "\n")
    elif usable:
        _print_weights(data, method)
    if usable:
        return
    print_repair(err_console, file, report)
    raise typer.Exit(EXIT_BAD_INPUT)


def _print_weights(data: dict, method: str) -> None:
    table = Table(title=f"AHP weights ({method})")
    table.add_column("criterion")
    table.add_column("weight", justify="right")
    for name, w in data["weights"].items():
        table.add_row(name, f"{w:.4f}")
    out_console.print(table)
    ok = "[green]consistent[/green]" if data["consistent"] else "[red]inconsistent[/red]"
    out_console.print(f"lambda_max {data['lambda_max']:.4f}, CI {data['ci']:.4f}, CR {data['cr']:.4f}: {ok}")


@app.command()
def simulate(
    file: Path = typer.Argument(..., help="scenario file"),
    planner: str = typer.Option("apf-bug2", help="apf | bug2 | apf-bug2"),
    fault: list[str] | None = typer.Option(None, help="sensor fault interval START:END (s); repeatable"),
    detection: float = typer.Option(6.0, help="normal sensor detection range (m)"),
    fault_range: float = typer.Option(2.0, help="detection range during a fault (m)"),
    no_expanded: bool = typer.Option(False, "--no-expanded", help="disable Paper B's expanded-influence rule during faults"),
    seed: int | None = typer.Option(0, min=0, max=2**32 - 1, help="seed of any random disturbance"),
    out: Path = typer.Option(Path("out"), help="output folder"),
    plot: bool = typer.Option(False, "--plot", help="write PNG figures"),
    allow_outside_paths: bool = typer.Option(False, "--allow-outside-paths", help=OUTSIDE_HELP),
) -> None:
    """Online local planning (Paper B): APF, Bug2 or APF+Bug2, optionally through sensor faults."""
    _set_limits(None, allow_outside_paths)
    _check_out(out)
    from .core.local import Bug2, PotentialField, PotentialFieldBug2, Sensor
    from .core.local import simulate as run_simulation
    from .io import load_scenario

    planners = {"apf": PotentialField, "bug2": Bug2, "apf-bug2": PotentialFieldBug2}
    if planner not in planners:
        _fail(f"--planner: unknown local planner {planner!r}; choose one of {', '.join(planners)}")
    faults = [_parse_fault(item) for item in fault or []]
    scenario = load_scenario(file)
    sensor = None
    if faults or no_expanded:
        sensor = Sensor(detection_range=detection, fault_range=fault_range, faults=tuple(faults),
                        dead_reckoning=None if no_expanded else "flown")
    with err_console.status(f"simulating {planner} on {_shown(scenario.name)}..."):
        sim = run_simulation(scenario, planners[planner](), sensor=sensor, seed=seed)
    _write_json(out / "simulation.json", sim.to_dict())
    out_console.print(f"{planner} on {_shown(scenario.name)}: [bold]{sim.status.value}[/bold] — length {sim.length:.2f} m, "
                      f"flight {sim.flight_time_s:.1f} s, min clearance {sim.min_clearance:.3f} m; wrote {out / 'simulation.json'}")
    if plot:
        from .viz.local import plot_repulsion_distance, plot_simulation

        plot_simulation(scenario, sim, out / "simulation.png")
        plot_repulsion_distance(sim, out / "repulsion.png")
    if not sim:
        raise typer.Exit(EXIT_NO_PATH)


@app.command()
def fly(
    file: Path = typer.Argument(..., help="scenario file with [[events]] (pop-up / hidden / moving obstacles, threats)"),
    strategy: str = typer.Option("local", help="local (APF+Bug2 around, rejoin) | window (re-plan + refine a window) | none"),
    planner: str = typer.Option("aca", help="global planner"),
    fault: list[str] | None = typer.Option(None, help="sensor fault interval START:END (s); repeatable"),
    seed: int = typer.Option(0, min=0, max=2**32 - 1, help="seed"),
    out: Path = typer.Option(Path("out"), help="output folder"),
    plot: bool = typer.Option(False, "--plot", help="write PNG figures"),
    animate: bool = typer.Option(False, "--animate", help="write flight.gif"),
    max_lattice_points: int | None = typer.Option(None, "--max-lattice-points", min=1, help=MAX_POINTS_HELP),
    allow_outside_paths: bool = typer.Option(False, "--allow-outside-paths", help=OUTSIDE_HELP),
) -> None:
    """Mission rehearsal: fly the refined global path, sense pop-up hazards, replan, rejoin; writes flight.json."""
    _set_limits(max_lattice_points, allow_outside_paths)
    _check_out(out)
    from .core.local import Sensor
    from .io import load_scenario
    from .online import fly as run_flight

    if strategy not in ("local", "window", "none"):
        _fail(f"--strategy: unknown strategy {strategy!r}; choose local, window or none")
    faults = [_parse_fault(item) for item in fault or []]
    scenario = load_scenario(file)
    sensor = Sensor(faults=tuple(faults)) if faults else None
    with err_console.status(f"flying {_shown(scenario.name)} ({strategy})..."):
        flight = run_flight(scenario, strategy=strategy, sensor=sensor, planner=planner, seed=seed)
    _write_json(out / "flight.json", flight.to_dict())
    n_replans = len(flight.pieces)
    out_console.print(f"{_shown(scenario.name)} ({strategy}): [bold]{flight.status.value}[/bold] — {flight.message}; "
                      f"{n_replans} replanned piece(s); wrote {out / 'flight.json'}")
    if plot:
        from .viz.online import write_figures

        write_figures(flight, out)
        flown = getattr(flight, "waypoints", None)
        flown = flight.path if flown is None else flown
        if scenario.dim == 3 and len(flown) > 1:
            from .cli_tools import write_3d_views

            write_3d_views(scenario, out, plan=flight.global_path, flown=flown, tracks_until=flight.flight_time_s)
    if animate:
        from .viz.online import animate as make_gif

        make_gif(flight, out / "flight.gif")
    if not flight:
        raise typer.Exit(EXIT_NO_PATH)


def _parse_fault(item: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in item.split(":"))
    except ValueError:
        _fail(f"--fault: expected START:END in seconds, got {item!r}")
    if not (0 <= a < b):
        _fail(f"--fault: need 0 <= START < END, got {item!r}")
    return a, b


@app.command()
def study(
    file: Path = typer.Argument(..., help="study file (TOML)"),
    local_cluster: int | None = typer.Option(None, help="run on a Dask LocalCluster of N worker processes"),
    cluster: str | None = typer.Option(None, help="run on a Dask scheduler, e.g. tcp://HOST:8786"),
    workers: int | None = typer.Option(None, help="local process-pool size (default: all cores)"),
    serial: bool = typer.Option(False, "--serial", help="run in this process (debugging)"),
    out: Path = typer.Option(Path("out"), help="output folder (results.csv is appended to and resumed)"),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="write tornado and scatter figures"),
    max_lattice_points: int | None = typer.Option(None, "--max-lattice-points", min=1, help=MAX_POINTS_HELP),
    allow_outside_paths: bool = typer.Option(False, "--allow-outside-paths", help=OUTSIDE_HELP),
) -> None:
    """A weight-sensitivity / Monte-Carlo study; rows stream to OUT/results.csv and a rerun resumes."""
    _set_limits(max_lattice_points, allow_outside_paths)
    from .studies import load_study, monte_carlo_stats, read_results, run_study, stability_intervals

    if local_cluster is not None and cluster is not None:
        _fail("--local-cluster and --cluster are exclusive; give one")
    if local_cluster is not None and local_cluster < 1:
        _fail(f"--local-cluster: need at least 1 worker, got {local_cluster}")
    st = load_study(file)
    _check_out(out)
    csv_path = out / "results.csv"
    executor = "serial" if serial else ("dask" if (local_cluster or cluster) else "process")
    res = run_study(st, csv_path, executor=executor, workers=local_cluster or workers, cluster_address=cluster, progress=True)
    rows = read_results(csv_path)
    summary = {"study": str(file), "total_runs": res.total, "already_done": res.already_done, "ran": res.ran,
               "no_path": res.no_path, "errors": res.errors, "wall_time_s": res.wall_time_s, "complete": res.complete,
               "monte_carlo": monte_carlo_stats(rows, variant=None),
               "stability": stability_intervals(rows)}
    _write_json(out / "summary_study.json", summary)
    out_console.print(f"study {st.name}: {res.ran} runs now, {res.already_done} already done, {res.total} in all "
                      f"({res.no_path} without path, {res.errors} errors); wrote {csv_path}")
    if plot and rows:
        from .viz.study import plot_scatter, plot_tornado

        if any(r.get("variant_kind") == "oat" for r in rows):
            plot_tornado(rows, out / "tornado.png")
        plot_scatter(rows, out / "scatter.png")
    # Counted over the whole file: an errored row is never rerun, so a resumed study still reports it.
    errored = [r for r in rows if r["status"] == "ERROR"]
    if errored:
        first = (errored[0]["message"] or "")[:200]
        _fail(f"{len(errored)} of {len(rows)} runs raised (status ERROR in {csv_path}; delete those rows to rerun "
              f"them); first: {first}", EXIT_RUN_ERRORS)


@app.command()
def export(
    result: Path = typer.Argument(..., help="trajectory.json or plan.json"),
    fmt: str = typer.Option("qgc", "--format", help="qgc | ardupilot | csv | geojson | kml"),
    origin: str | None = typer.Option(None, help="geodetic origin LAT,LON,ALT (deg, deg, m AMSL); default: the scenario's"),
    scenario: Path | None = typer.Option(None, help="scenario file (default: the one recorded in the result)"),
    altitude_frame: str = typer.Option("relative", help="relative (to home = origin) | amsl"),
    altitude: float = typer.Option(100.0, help="flight altitude (m) for 2D paths"),
    end: str | None = typer.Option(None, help="rtl | land (default: rtl for a fixed wing, land for a multirotor)"),
    tolerance: float | None = typer.Option(None, help="cross-track tolerance (m) of the waypoint decimation"),
    max_spacing: float | None = typer.Option(None, help="longest leg between waypoints (m); default twelve trajectory samples"),
    fence_obstacles: bool = typer.Option(False, "--fence-obstacles", help="also fence the obstacles"),
    out: Path | None = typer.Option(None, help="output file (default: beside the input)"),
    force: bool = typer.Option(False, "--force", help="export a result whose status is not usable (marked unverified)"),
) -> None:
    """Export a plan or trajectory for a flight stack: QGroundControl .plan, ArduPilot .waypoints, CSV, GeoJSON or KML.

    Only a usable result (plan SUCCESS/APPROXIMATE, trajectory SUCCESS/FALLBACK_*, verification passed)
    is exported; ``--force`` exports any other and marks the file unverified.
    """
    from .export import Origin, export_file
    from .io import load_scenario

    for name, value in (("--tolerance", tolerance), ("--max-spacing", max_spacing)):
        if value is not None and not (math.isfinite(value) and value > 0):
            _fail(f"{name}: must be a number of metres > 0, got {value!r}")
    if out is not None and out.is_dir():
        _fail(f"--out: {out} is a folder; give a file name")
    o = Origin.parse(origin) if origin else None
    sc = load_scenario(scenario) if scenario else None
    path = export_file(result, fmt, origin=o, scenario=sc, out=out, altitude_frame=altitude_frame, altitude_m=altitude,
                       end=end, tolerance_m=tolerance, max_spacing_m=max_spacing, fence_obstacles=fence_obstacles,
                       force=force)
    out_console.print(f"wrote {path}")


@app.command("import")
def import_mission(
    mission: Path = typer.Argument(..., help="mission file (.plan or .waypoints)"),
    out: Path = typer.Option(..., help="scenario file to write (.toml, .json or .yaml)"),
) -> None:
    """An existing mission as a scenario: first/last waypoint -> start/goal, fence -> no-fly zones, home -> origin."""
    from .geo.mission_import import import_mission as read_mission
    from .geo.mission_import import save_scenario_data

    data = read_mission(mission)
    path = save_scenario_data(data, out)
    out_console.print(f"wrote {path} (start, goal, {len(data.get('no_fly', []))} no-fly zone(s)); plan it with `skyroute plan {path}`")


@app.command()
def report(folder: Path = typer.Argument(..., help="results folder (plan, trajectory, simulation or study)")) -> None:
    """Render a results folder into one self-contained report.html (figures embedded)."""
    from .report import build_report

    path = build_report(folder)
    out_console.print(f"wrote {path}")


@app.command()
def bench(
    suite: str = typer.Argument(..., help="benchmark suite name (see `python -m benchmarks --help`)"),
    quick: bool = typer.Option(False, "--quick", help="small budget"),
) -> None:
    """Run a benchmark suite; writes JSON and markdown under benchmarks/results/."""
    import importlib.util
    import subprocess

    # The benchmarks live in the source checkout, not in the installed package: run them as their own
    # program (found on the path, never imported into this one).
    if not (Path.cwd() / "benchmarks" / "__main__.py").is_file() and importlib.util.find_spec("benchmarks") is None:
        _fail("benchmarks are run from a source checkout: `python -m benchmarks SUITE` in the repository root")
    rc = subprocess.call([sys.executable, "-m", "benchmarks", suite, *(["--quick"] if quick else [])])
    if rc:
        raise typer.Exit(rc)


def _print_error(message: str) -> None:
    """One line of at most ~300 characters on stderr, whatever the input put into the message."""
    from .limits import one_line

    err_console.print(one_line(message), markup=False, overflow="ignore", crop=False)


def main() -> None:
    """Entry point: turns library errors into one line and an exit code, never a traceback."""
    import warnings

    # One line per warning ("warning: <message>"), like the errors, not Python's two-line format.
    warnings.formatwarning = lambda message, *args, **kwargs: f"warning: {message}\n"
    try:
        rc = app(standalone_mode=False)
        # Click returns the code of a typer.Exit raised inside a command instead of raising it.
        sys.exit(rc if isinstance(rc, int) else 0)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except SkyrouteError as exc:
        _print_error(f"error: {exc}")
        sys.exit(EXIT_BAD_INPUT)
    except (OSError, UnicodeError) as exc:  # a file the user named: unreadable, a folder, not text, disk full
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        _print_error(f"error: {where}{getattr(exc, 'strerror', None) or exc}")
        sys.exit(EXIT_BAD_INPUT)
    except MemoryError:
        _print_error("error: out of memory; use a coarser --resolution or a smaller world (see skyroute.limits)")
        sys.exit(EXIT_BAD_INPUT)
    except (KeyboardInterrupt, EOFError):
        err_console.print("interrupted", markup=False)
        sys.exit(130)
    except Exception as exc:  # click usage errors and the unexpected
        # typer vendors its own click: recognise its usage errors by interface, not by class.
        if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):
            hint = ""
            ctx = getattr(exc, "ctx", None)
            if ctx is not None:
                hint = f" (see `{ctx.command_path} --help`)"
            _print_error(f"error: {exc.format_message()}{hint}")
            sys.exit(EXIT_BAD_INPUT)
        if type(exc).__name__ == "Abort":
            sys.exit(130)
        if os.environ.get("SKYROUTE_DEBUG"):
            raise
        msg = str(exc).splitlines()[0] if str(exc) else ""
        _print_error(f"internal error: {type(exc).__name__}: {msg[:200]} (set SKYROUTE_DEBUG=1 for the traceback)")
        sys.exit(EXIT_INTERNAL)


if __name__ == "__main__":  # pragma: no cover
    main()
