"""``skyroute simulate`` (local planners, Paper B) and ``skyroute fly`` (mission rehearsal)."""

from __future__ import annotations

from pathlib import Path

import typer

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
    set_limits(None, allow_outside_paths)
    check_out(out)
    from ..core.local import Bug2, PotentialField, PotentialFieldBug2, Sensor
    from ..core.local import simulate as run_simulation
    from ..io import load_scenario

    planners = {"apf": PotentialField, "bug2": Bug2, "apf-bug2": PotentialFieldBug2}
    if planner not in planners:
        fail(f"--planner: unknown local planner {planner!r}; choose one of {', '.join(planners)}")
    faults = [_parse_fault(item) for item in fault or []]
    scenario = load_scenario(file)
    sensor = None
    if faults or no_expanded:
        sensor = Sensor(detection_range=detection, fault_range=fault_range, faults=tuple(faults),
                        dead_reckoning=None if no_expanded else "flown")
    with err_console.status(f"simulating {planner} on {shown(scenario.name)}..."):
        sim = run_simulation(scenario, planners[planner](), sensor=sensor, seed=seed)
    save_json(out / "simulation.json", sim.to_dict())
    out_console.print(f"{planner} on {shown(scenario.name)}: [bold]{sim.status.value}[/bold] — length {sim.length:.2f} m, "
                      f"flight {sim.flight_time_s:.1f} s, min clearance {sim.min_clearance:.3f} m; wrote {out / 'simulation.json'}")
    if plot:
        from ..viz.local import plot_repulsion_distance, plot_simulation

        plot_simulation(scenario, sim, out / "simulation.png")
        plot_repulsion_distance(sim, out / "repulsion.png")
    if not sim:
        raise typer.Exit(EXIT_NO_PATH)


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
    set_limits(max_lattice_points, allow_outside_paths)
    check_out(out)
    from ..core.local import Sensor
    from ..io import load_scenario
    from ..online import fly as run_flight

    if strategy not in ("local", "window", "none"):
        fail(f"--strategy: unknown strategy {strategy!r}; choose local, window or none")
    faults = [_parse_fault(item) for item in fault or []]
    scenario = load_scenario(file)
    sensor = Sensor(faults=tuple(faults)) if faults else None
    with err_console.status(f"flying {shown(scenario.name)} ({strategy})..."):
        flight = run_flight(scenario, strategy=strategy, sensor=sensor, planner=planner, seed=seed)
    save_json(out / "flight.json", flight.to_dict())
    n_replans = len(flight.pieces)
    out_console.print(f"{shown(scenario.name)} ({strategy}): [bold]{flight.status.value}[/bold] — {flight.message}; "
                      f"{n_replans} replanned piece(s); wrote {out / 'flight.json'}")
    if plot:
        from ..viz.online import write_figures

        write_figures(flight, out)
        flown = getattr(flight, "waypoints", None)
        flown = flight.path if flown is None else flown
        if scenario.dim == 3 and len(flown) > 1:
            from ..cli_tools import write_3d_views

            write_3d_views(scenario, out, plan=flight.global_path, flown=flown, tracks_until=flight.flight_time_s)
    if animate:
        from ..viz.online import animate as make_gif

        make_gif(flight, out / "flight.gif")
    if not flight:
        raise typer.Exit(EXIT_NO_PATH)


def _parse_fault(item: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in item.split(":"))
    except ValueError:
        fail(f"--fault: expected START:END in seconds, got {item!r}")
    if not (0 <= a < b):
        fail(f"--fault: need 0 <= START < END, got {item!r}")
    return a, b
