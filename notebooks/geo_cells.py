"""Cells of the geodetic-mission notebook (built by build.py): lat/lon scenario, DEM, airspace, export."""

from __future__ import annotations

from nbformat.v4 import new_code_cell, new_markdown_cell


def cells(setup: str) -> list:
    """The notebook's cells, after the shared ``setup`` cell."""
    return [
        new_markdown_cell("# A real-world mission\n\n`examples/geo_valley.toml` is written in latitude/longitude about an "
                          "`[origin]`, over a GeoTIFF DEM (made by `examples/geo_make_dem.py`), against no-fly zones from a "
                          "GeoJSON and a KML airspace file. skyroute converts it all to the local ENU frame, plans, refines, "
                          "and exports a mission QGroundControl, PX4 or ArduPilot can fly."),
        new_code_cell(setup),
        new_code_cell("""\
scenario = skyroute.load_scenario(EX / "geo_valley.toml")
x, y, z = scenario.terrain.grid
print(f"bounds {scenario.bounds.lo.round(1)} .. {scenario.bounds.hi.round(1)} m ENU; DEM grid {len(x)} x {len(y)} "
      f"at {x[1] - x[0]:.1f} m; ground {z.min():.0f} .. {z.max():.0f} m")
print("no-fly zones:", [(z.name, z.z_min and round(z.z_min), z.z_max and round(z.z_max)) for z in scenario.no_fly])
print("start ENU", np.round(scenario.start_point, 2), "AGL", round(float(scenario.altitude_agl(scenario.start_point[None])[0]), 3))
"""),
        new_markdown_cell("## Plan and refine"),
        new_code_cell("""\
plan = skyroute.plan(scenario, "lattice", seed=0)
traj = skyroute.refine(plan, time_limit=5.0 if QUICK else 20.0)
print(plan.status, f"{plan.length:.0f} m;", traj.report.status, traj.report.message)
print(f"min clearance {traj.verification.min_clearance:.1f} m, AGL {traj.verification.altitude_min_m:.0f}..{traj.verification.altitude_max_m:.0f} m")
assert plan and traj and traj.verification.ok
from skyroute.geo import geodetic_waypoints
geo = geodetic_waypoints(scenario, traj.waypoints)
print("first waypoints (lat, lon, alt AMSL):", np.round(geo[:3], 6).tolist())
"""),
        new_code_cell("""\
from skyroute.viz.geo import plot_map, plot_3d_html
plot_map(scenario, traj.waypoints, OUT / "geo_map.png")
plot_3d_html(scenario, traj.waypoints, OUT / "geo_3d.html")
display(Image(filename=str(OUT / "geo_map.png")))
"""),
        new_markdown_cell("## Check the route against the source files\n\nIndependently of skyroute's terrain and zone "
                          "models: the DEM's own pixels, and the GeoJSON / KML polygons in lat/lon with shapely."),
        new_code_cell("""\
import json, sys
sys.path.insert(0, str(ROOT))
from benchmarks.suite_geo import check_route
(OUT / "geo_trajectory.json").write_text(json.dumps({"waypoints": traj.waypoints.tolist()}))
check = check_route(OUT / "geo_trajectory.json", EX / "geo_valley.toml")
print(check)
assert check["min_clearance_above_dem_m"] > 0 and not check["zones_entered"]
"""),
        new_markdown_cell("## Export a flyable mission and import it back"),
        new_code_cell("""\
from skyroute.export import Origin, to_qgc_plan, to_waypoints
from skyroute.geo.mission_import import import_mission
o = Origin(scenario.origin.lat, scenario.origin.lon, scenario.origin.alt_amsl)
doc = to_qgc_plan(traj.waypoints, o, scenario=scenario)
items = doc["mission"]["items"]
print(len(traj.waypoints), "trajectory samples ->", len(items), "items:", [it["command"] for it in items])
print("acceptance radii (m):", [round(it["params"][1], 1) for it in items if it["command"] == 16])
(OUT / "geo.plan").write_text(json.dumps(doc, indent=2))
(OUT / "geo.waypoints").write_text(to_waypoints(traj.waypoints, o, scenario=scenario))
from skyroute.io import scenario_from_dict
again = scenario_from_dict(import_mission(OUT / "geo.plan"))
print("re-imported:", again.name, len(again.no_fly), "fences; start", np.round(geodetic_waypoints(again, [again.start_point])[0], 7))
assert items[0]["command"] == 22 and items[-1]["command"] == 20
"""),
    ]
