"""The bundled geodetic example end to end (slow), and the real-world figures."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

from skyroute.io import load_scenario

EXAMPLE = ROOT / "examples" / "geo_valley.toml"
CLI = [sys.executable, "-c", "from skyroute.cli import main; main()"]


def test_top_and_3d_views_show_the_dem_and_every_zone(tmp_path):
    from matplotlib.image import imread

    from skyroute.viz.view3d import write_view
    from skyroute.viz.world import draw_world, new_figure, save

    s = load_scenario(EXAMPLE)
    w = np.vstack([s.start_point, s.goal_point])
    fig, axes = new_figure(1)
    draw_world(axes[0][0], s)  # hillshade of the DEM grid under the zones
    save(fig, tmp_path / "map.png")
    img = imread(tmp_path / "map.png")
    assert img[..., :3].std() > 0.05  # a shaded map, not a blank page
    html = write_view(s, tmp_path / "v.html", trajectory=w).read_text()
    assert all(f"no-fly {z.label(i)}" in html for i, z in enumerate(s.no_fly)) and '"type":"surface"' in html


@pytest.mark.slow
def test_geo_example_plans_refines_and_exports(tmp_path):
    sys.path.insert(0, str(ROOT))
    from benchmarks.suite_geo import check_route

    proc = subprocess.run([*CLI, "plan", str(EXAMPLE), "--refine", "--plot", "--time-limit", "30", "--out", str(tmp_path)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    traj = json.loads((tmp_path / "trajectory.json").read_text())
    assert traj["verification"]["ok"] and len(traj["geodetic"]) == len(traj["waypoints"])
    check = check_route(tmp_path / "trajectory.json", EXAMPLE)
    assert check["min_clearance_above_dem_m"] > 0 and not check["zones_entered"]
    assert all((tmp_path / f).is_file() for f in ("trajectory.png", "side.png", "view3d.html"))
    proc = subprocess.run([*CLI, "export", str(tmp_path / "trajectory.json"), "--format", "qgc"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    items = json.loads((tmp_path / "trajectory.plan").read_text())["mission"]["items"]
    assert items[0]["command"] == 22 and items[-1]["command"] == 20 and len(items) < len(traj["waypoints"]) / 2
