"""``skyroute export`` (mission files for flight stacks) and ``skyroute import`` (a mission as a scenario)."""

from __future__ import annotations

import math
from pathlib import Path

import typer

from .common import fail, out_console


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
    from ..export import Origin, export_file
    from ..io import load_scenario

    for name, value in (("--tolerance", tolerance), ("--max-spacing", max_spacing)):
        if value is not None and not (math.isfinite(value) and value > 0):
            fail(f"{name}: must be a number of metres > 0, got {value!r}")
    if out is not None and out.is_dir():
        fail(f"--out: {out} is a folder; give a file name")
    o = Origin.parse(origin) if origin else None
    sc = load_scenario(scenario) if scenario else None
    path = export_file(result, fmt, origin=o, scenario=sc, out=out, altitude_frame=altitude_frame, altitude_m=altitude,
                       end=end, tolerance_m=tolerance, max_spacing_m=max_spacing, fence_obstacles=fence_obstacles,
                       force=force)
    out_console.print(f"wrote {path}")


def import_mission(
    mission: Path = typer.Argument(..., help="mission file (.plan or .waypoints)"),
    out: Path = typer.Option(..., help="scenario file to write (.toml, .json or .yaml)"),
) -> None:
    """An existing mission as a scenario: first/last waypoint -> start/goal, fence -> no-fly zones, home -> origin."""
    from ..geo.mission_import import import_mission as read_mission
    from ..geo.mission_import import save_scenario_data

    data = read_mission(mission)
    path = save_scenario_data(data, out)
    out_console.print(f"wrote {path} (start, goal, {len(data.get('no_fly', []))} no-fly zone(s)); plan it with `skyroute plan {path}`")
