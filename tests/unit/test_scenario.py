"""Scenario files: the example worlds, lossless TOML/JSON/YAML round trips, and validation errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import EXAMPLES

from skyroute import ScenarioError, SkyrouteError, load_scenario, save_scenario
from skyroute.core.meshio import icosphere, write_obj
from skyroute.io import parse_document, scenario_from_dict, scenario_to_dict

FORMATS = ("toml", "json", "yaml")


def test_example_worlds_load():
    p2 = load_scenario(EXAMPLES / "paper_2d.toml")
    assert (p2.name, p2.dim, p2.straight_distance) == ("paper-2d", 2, pytest.approx(20 * math.sqrt(2)))
    assert [s.type for s in p2.obstacles] == ["box", "box", "box", "box", "prism"]
    assert [s.name for s in p2.obstacles] == ["R1", "R2", "R3", "R4", "U-threat"]
    assert p2.no_fly[0].type == "annulus" and (p2.no_fly[0].r_inner, p2.no_fly[0].r_outer) == (1.5, 3.0)
    assert p2.threats[0].kind == "radar" and p2.threats[0].position == (15.5, 5.5) and p2.vehicle.radius == 0.0

    p3 = load_scenario(EXAMPLES / "paper_3d.toml")
    assert p3.dim == 3 and len(p3.obstacles) == 12 and {s.type for s in p3.obstacles} == {"cone"}
    band = p3.vehicle.altitude
    assert (band.min, band.max, band.cruise) == (50.0, 2000.0, 200.0)
    assert (p3.vehicle.speed, p3.vehicle.max_turn_deg, p3.vehicle.max_range) == (35.0, 30.0, 30000.0)
    assert p3.straight_distance == pytest.approx(5000 * math.sqrt(2))

    bw = load_scenario(EXAMPLES / "bug2_wall.toml")
    assert bw.dim == 2 and bw.start.position == (5.0, 5.0) and bw.goal.position == (80.0, 100.0)
    wall = bw.obstacles[0]
    assert wall.type == "prism" and wall.name == "wall"
    # the wall is 4 thick around the centre line (20, 60) -> (90, 40)
    mid = np.array([[55.0, 50.0]])
    assert wall.sdf(mid)[0] == pytest.approx(-2.0, abs=1e-5)


def _every_shape_3d(tmp_path: Path) -> dict:
    v, t = icosphere(1)
    write_obj(tmp_path / "rock.obj", v, t)
    return {
        "name": "every-shape",
        "bounds": {"min": [0, 0, 0], "max": [1000, 800, 500]},
        "start": {"position": [10, 10, 150], "course_deg": 45.5},
        "goal": {"position": [990, 790, 160], "attack_course_deg": 90, "attack_tolerance_deg": 12.5, "velocity": [1.5, 0, 0]},
        "vehicle": {
            "radius": 2.5, "speed": 30, "max_turn_deg": 35, "min_turn_radius": 40.0, "max_climb_deg": 20,
            "max_dive_deg": 25, "altitude": {"min": 20, "max": 450, "cruise": 150}, "max_range": 5000,
        },
        "obstacles": [
            {"type": "sphere", "center": [200, 200, 200], "radius": 40, "name": "ball"},
            {"type": "box", "min": [300, 100, 0], "max": [340, 160, 250]},
            {"type": "box", "min": [400, 600], "max": [420, 640], "name": "tower"},
            {"type": "cylinder", "center": [500, 300], "radius": 30, "z_min": 0, "z_max": 300},
            {"type": "cylinder", "center": [550, 500], "radius": 20},
            {"type": "cone", "base": [700, 200, 0], "radius": 80, "height": 120.25},
            {"type": "ellipsoid", "center": [800, 500, 250], "radii": [30, 40, 50]},
            {"type": "prism", "vertices": [[100, 500], [160, 500], [160, 560], [130, 530], [100, 560]], "z_min": 0, "z_max": 90},
            {"type": "annulus", "center": [600, 700], "r_inner": 10, "r_outer": 25, "z_min": 10, "z_max": 200},
            {"type": "mesh", "file": "rock.obj", "offset": [900, 100, 60], "scale": 15},
        ],
        "no_fly": [
            {"type": "annulus", "center": [250, 650], "r_inner": 0, "r_outer": 30, "name": "airfield"},
            {"type": "cylinder", "center": [850, 350], "radius": 25, "z_min": 0, "z_max": 400},
        ],
        "threats": [
            {"kind": "radar", "position": [300, 400, 0], "radius": 150, "intensity": 1.0, "name": "r1"},
            {"kind": "jammer", "position": [600, 400], "radius": 90, "intensity": 0.5},
            {"kind": "sam", "position": [700, 600, 10], "radius": 120, "intensity": 2.0},
            {"kind": "gun", "position": [100, 300, 0], "radius": 40, "intensity": 0.25},
        ],
        "terrain": {"hills": [{"center": [400, 400], "height": 60, "sigma": 80}, {"center": [100, 700], "height": 30, "sigma": 50}], "base": 0.5},
        "origin": {"lat": 47.397742, "lon": 8.545594, "alt_amsl": 488.0},
    }


def _every_shape_2d() -> dict:
    return {
        "name": "every-2d-shape",
        "bounds": {"min": [-10, -10], "max": [30, 25]},
        "start": {"position": [-9, -9]},
        "goal": {"position": [29, 24], "attack_course_deg": 270},
        "vehicle": {"radius": 0.3, "max_turn_deg": 60},
        "obstacles": [
            {"type": "circle", "center": [0, 0], "radius": 2},
            {"type": "box", "min": [5, 5], "max": [8, 9]},
            {"type": "prism", "vertices": [[13, 3], [18, 3], [18, 8], [17, 8], [17, 4], [14, 4], [14, 8], [13, 8]]},
            {"type": "ellipsoid", "center": [20, 15], "radii": [3, 1.5]},
        ],
        "no_fly": [{"type": "annulus", "center": [10, 15], "r_inner": 1.5, "r_outer": 3}],
        "threats": [{"kind": "sam", "position": [15.5, 5.5], "radius": 3, "intensity": 0.7}],
    }


def _save_text(scenario, tmp_path: Path, fmt: str) -> Path:
    path = tmp_path / f"scenario.{fmt}"
    save_scenario(scenario, path)
    return path


@pytest.mark.parametrize("which", ["paper_2d", "paper_3d", "bug2_wall", "every_3d", "every_2d"])
def test_formats_load_equal_and_save_back_losslessly(which, tmp_path):
    if which == "every_3d":
        original = scenario_from_dict(_every_shape_3d(tmp_path), base_dir=tmp_path)
    elif which == "every_2d":
        original = scenario_from_dict(_every_shape_2d())
    else:
        original = load_scenario(EXAMPLES / f"{which}.toml")
    data = scenario_to_dict(original)
    loaded = {}
    for fmt in FORMATS:
        path = _save_text(original, tmp_path, fmt)
        loaded[fmt] = load_scenario(path)
        assert loaded[fmt] == original, fmt
        assert scenario_to_dict(loaded[fmt]) == data, fmt  # every value survives exactly, floats included
        first = path.read_text()
        save_scenario(loaded[fmt], path)
        assert path.read_text() == first, fmt  # saving again changes nothing
    assert loaded["toml"] == loaded["json"] == loaded["yaml"]
    if which == "every_3d":
        s = loaded["yaml"]
        assert [o.type for o in s.obstacles] == ["sphere", "box", "box", "cylinder", "cylinder", "cone", "ellipsoid", "prism", "annulus", "mesh"]
        assert [t.kind for t in s.threats] == ["radar", "jammer", "sam", "gun"]
        assert s.terrain.hills[0].sigma == 80 and s.origin.lat == 47.397742 and s.goal.attack_tolerance_deg == 12.5
        np.testing.assert_allclose(s.obstacles[-1].vertices, original.obstacles[-1].vertices)
        assert s.terrain.height(np.array([[400.0, 400.0]]))[0] == pytest.approx(60.5 + 30 * math.exp(-0.5 * (300**2 + 300**2) / 50**2))


def test_same_fields_in_every_format_give_equal_objects(tmp_path):
    data = _every_shape_2d()
    texts = {
        "json": json.dumps(data),
        "yaml": __import__("yaml").safe_dump(data),
        "toml": __import__("tomli_w").dumps(data),
    }
    objs = []
    for fmt, text in texts.items():
        (tmp_path / f"w.{fmt}").write_text(text)
        objs.append(load_scenario(tmp_path / f"w.{fmt}"))
    assert objs[0] == objs[1] == objs[2] == scenario_from_dict(data)


def test_heightmap_terrain_round_trips_and_compares(tmp_path):
    x, y = np.linspace(0, 100, 6), np.linspace(0, 80, 5)
    np.savez(tmp_path / "hm.npz", x=x, y=y, z=np.add.outer(y, x) * 0.1)
    data = {"bounds": {"min": [0, 0, 0], "max": [100, 80, 100]}, "start": {"position": [1, 1, 50]},
            "goal": {"position": [99, 79, 50]}, "terrain": {"file": "hm.npz"}}
    s = scenario_from_dict(data, base_dir=tmp_path)
    assert s.terrain.height(np.array([[50.0, 40.0]]))[0] == pytest.approx(9.0)
    for fmt in FORMATS:
        assert load_scenario(_save_text(s, tmp_path, fmt)) == s


# ---------------------------------------------------------------------------------------------
# Validation: every bad input raises a ScenarioError naming the field (and the fix).

BASE2 = {"bounds": {"min": [0, 0], "max": [20, 20]}, "start": {"position": [1, 1]}, "goal": {"position": [19, 19]}}
BASE3 = {"bounds": {"min": [0, 0, 0], "max": [100, 100, 50]}, "start": {"position": [1, 1, 10]}, "goal": {"position": [99, 99, 10]}}


def _with(base, **changes):
    out = json.loads(json.dumps(base))
    for key, value in changes.items():
        node = out
        *parents, last = key.split("__")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    return out


BAD_DATA = [
    ("unknown top-level field", _with(BASE2, nmae="x"), "nmae", "remove it"),
    ("unknown nested field", _with(BASE2, vehicle={"radiuss": 1}), "vehicle.radiuss", "remove it"),
    ("unknown shape field", _with(BASE2, obstacles=[{"type": "circle", "center": [5, 5], "radius": 1, "height": 2}]), "obstacles[0].height", "remove it"),
    ("unknown shape type", _with(BASE2, obstacles=[{"type": "circle", "center": [5, 5], "radius": 1}, {"type": "blob"}]), "obstacles[1].type", "unknown shape type 'blob'"),
    ("missing shape type", _with(BASE2, no_fly=[{"center": [5, 5], "radius": 1}]), "no_fly[0].type", "missing `type`"),
    ("unknown threat kind", _with(BASE2, threats=[{"kind": "laser", "position": [5, 5], "radius": 1}]), "threats[0].kind", "laser"),
    ("negative radius", _with(BASE2, obstacles=[{"type": "circle", "center": [5, 5], "radius": -1}]), "obstacles[0].radius", "larger value"),
    ("zero radius", _with(BASE3, no_fly=[{"type": "sphere", "center": [5, 5, 5], "radius": 0}]), "no_fly[0].radius", "greater than 0"),
    ("negative vehicle radius", _with(BASE2, vehicle={"radius": -0.5}), "vehicle.radius", "larger value"),
    ("negative threat radius", _with(BASE2, threats=[{"kind": "radar", "position": [5, 5], "radius": -3}]), "threats[0].radius", "larger value"),
    ("negative annulus radius", _with(BASE2, no_fly=[{"type": "annulus", "center": [5, 5], "r_inner": -1, "r_outer": 2}]), "no_fly[0].r_inner", "larger value"),
    ("NaN coordinate", _with(BASE2, start={"position": [float("nan"), 1]}), "start.position[0]", "finite number"),
    ("NaN radius", _with(BASE3, obstacles=[{"type": "sphere", "center": [5, 5, 5], "radius": float("nan")}]), "obstacles[0].radius", "finite number"),
    ("infinite speed", _with(BASE2, vehicle={"speed": float("inf")}), "vehicle.speed", "finite number"),
    ("start outside bounds", _with(BASE2, start={"position": [-1, 5]}), "start.position", "outside bounds"),
    ("goal outside bounds", _with(BASE3, goal={"position": [50, 50, 60]}), "goal.position", "outside bounds"),
    ("start inside obstacle", _with(BASE2, obstacles=[{"type": "box", "min": [0, 0], "max": [3, 3], "name": "hangar"}]), "start.position", "inside box 'hangar' (obstacles[0])"),
    ("goal inside obstacle", _with(BASE3, obstacles=[{"type": "cone", "base": [99, 99, 0], "radius": 20, "height": 30}]), "goal.position", "inside cone #0"),
    ("start inside no-fly zone", _with(BASE2, no_fly=[{"type": "annulus", "center": [1, 4], "r_inner": 1, "r_outer": 4}]), "start.position", "no_fly[0]"),
    ("goal inside no-fly zone", _with(BASE3, no_fly=[{"type": "cylinder", "center": [95, 95], "radius": 10}]), "goal.position", "move it out of the zone"),
    ("start within vehicle radius of obstacle", _with(BASE2, vehicle={"radius": 1.0}, obstacles=[{"type": "circle", "center": [2.5, 1], "radius": 1}]),
     "start.position", "within the vehicle radius (1.0 m)"),
    ("goal within vehicle radius of no-fly", _with(BASE3, vehicle={"radius": 2.0}, no_fly=[{"type": "sphere", "center": [99, 96, 10], "radius": 1.5}]),
     "goal.position", "within the vehicle radius"),
    ("sphere in 2D", _with(BASE2, obstacles=[{"type": "sphere", "center": [5, 5, 1], "radius": 1}]), "obstacles[0]", "use a circle"),
    ("circle in 3D", _with(BASE3, no_fly=[{"type": "circle", "center": [5, 5], "radius": 1}]), "no_fly[0]", "2D shape"),
    ("cone in 2D", _with(BASE2, obstacles=[{"type": "cone", "base": [5, 5, 0], "radius": 1, "height": 2}]), "obstacles[0]", "3D shape"),
    ("3D box in 2D", _with(BASE2, obstacles=[{"type": "box", "min": [5, 5, 0], "max": [6, 6, 1]}]), "obstacles[0].min", "3 coordinates in a 2D world"),
    ("2D ellipsoid in 3D", _with(BASE3, obstacles=[{"type": "ellipsoid", "center": [5, 5], "radii": [1, 2]}]), "obstacles[0]", "2D shape"),
    ("3-coordinate goal in 2D", _with(BASE2, goal={"position": [19, 19, 5]}), "goal.position", "give 2 coordinates"),
    ("2-coordinate start in 3D", _with(BASE3, start={"position": [1, 1]}), "start.position", "give 3 coordinates"),
    ("altitude band in 2D", _with(BASE2, vehicle={"altitude": {"min": 0, "max": 100, "cruise": 50}}), "vehicle.altitude", "3D"),
    ("climb 0 with higher goal", _with(BASE3, goal={"position": [99, 99, 30]}, vehicle={"max_climb_deg": 0}), "vehicle.max_climb_deg", "allow a positive angle"),
    ("dive 0 with lower goal", _with(BASE3, goal={"position": [99, 99, 5]}, vehicle={"max_dive_deg": 0}), "vehicle.max_dive_deg", "lower"),
    ("range below the straight distance", _with(BASE3, vehicle={"max_range": 100}), "vehicle.max_range", "raise it"),
    ("bounds min equal to max", _with(BASE2, bounds={"min": [0, 0], "max": [0, 20]}), "bounds", "below max"),
    ("bounds min above max", _with(BASE3, bounds={"min": [0, 0, 60], "max": [100, 100, 50]}), "bounds", "below max"),
    ("bounds of mixed dimension", _with(BASE2, bounds={"min": [0, 0], "max": [20, 20, 5]}), "bounds", "same number of coordinates"),
    ("box min above max", _with(BASE2, obstacles=[{"type": "box", "min": [6, 5], "max": [5, 6]}]), "obstacles[0]", "below max"),
    ("annulus inner >= outer", _with(BASE2, no_fly=[{"type": "annulus", "center": [5, 5], "r_inner": 3, "r_outer": 2}]), "no_fly[0]", "r_inner (3.0) must be smaller"),
    ("self-intersecting prism", _with(BASE2, obstacles=[{"type": "prism", "vertices": [[5, 5], [10, 5], [5, 8], [7, 9]]}]), "obstacles[0]", "simple polygon"),
    ("cylinder top below bottom", _with(BASE3, obstacles=[{"type": "cylinder", "center": [5, 5], "radius": 1, "z_min": 10, "z_max": 5}]), "obstacles[0]", "z_max"),
    ("altitude cruise outside band", _with(BASE3, vehicle={"altitude": {"min": 10, "max": 40, "cruise": 45}}), "vehicle.altitude", "cruise"),
    ("turn limit above 180", _with(BASE2, vehicle={"max_turn_deg": 200}), "vehicle.max_turn_deg", "smaller value"),
    ("missing goal", {k: v for k, v in BASE2.items() if k != "goal"}, "goal", "add it"),
    ("missing mesh file", _with(BASE3, obstacles=[{"type": "mesh", "file": "nowhere.stl"}]), "obstacles[0].file", "not found"),
    ("mesh of the wrong kind", _with(BASE3, obstacles=[{"type": "mesh", "file": "rock.ply"}]), "obstacles[0].file", ".stl or .obj"),
]


@pytest.mark.parametrize("data, field, fix", [c[1:] for c in BAD_DATA], ids=[c[0] for c in BAD_DATA])
def test_bad_input_raises_scenario_error_naming_the_field(data, field, fix, tmp_path):
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data, base_dir=tmp_path)
    err = info.value
    assert err.field == field
    assert str(err).startswith(f"{field}: ")
    assert fix in str(err)
    assert isinstance(err, SkyrouteError) and isinstance(err, ValueError)


@pytest.mark.parametrize("fmt", FORMATS)
def test_nan_in_every_format_names_the_field(fmt, tmp_path):
    text = {
        "toml": "[bounds]\nmin = [0, 0]\nmax = [20, 20]\n[start]\nposition = [1, 1]\n[goal]\nposition = [19, 19]\n"
                "[[obstacles]]\ntype = 'circle'\ncenter = [5, 5]\nradius = nan\n",
        "json": '{"bounds": {"min": [0, 0], "max": [20, 20]}, "start": {"position": [1, 1]}, "goal": {"position": [19, 19]},'
                ' "obstacles": [{"type": "circle", "center": [5, 5], "radius": NaN}]}',
        "yaml": "bounds: {min: [0, 0], max: [20, 20]}\nstart: {position: [1, 1]}\ngoal: {position: [19, 19]}\n"
                "obstacles:\n  - {type: circle, center: [5, 5], radius: .nan}\n",
    }[fmt]
    path = tmp_path / f"bad.{fmt}"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert info.value.field == "obstacles[0].radius"
    assert str(info.value).startswith(f"{path}: obstacles[0].radius: ") and "finite number" in str(info.value)
    assert info.value.source == str(path)


MALFORMED = [
    ("toml", "name = 'x'\n[bounds]\nmin = [0, 0\nmax = [1, 1]\n", "line 4, column 1"),
    ("toml", "name = \"x\"\nname = \"y\"\n", "line 2"),
    ("json", '{"name": "x",\n "bounds": }', "line 2, column 12"),
    ("json", '{"name": "x"\n\n "bounds": {}}', "line 3, column 2"),
    ("yaml", "name: x\nbounds: [1, 2\nstart: 3\n", "line 3, column 6"),
    ("yaml", "name: x\n  bad: : y\n", "line 2, column 6"),
]


@pytest.mark.parametrize("fmt, text, where", MALFORMED, ids=[f"{m[0]}-{i}" for i, m in enumerate(MALFORMED)])
def test_malformed_files_report_line_and_column(fmt, text, where, tmp_path):
    path = tmp_path / f"broken.{fmt}"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: malformed {fmt.upper()}")
    assert where in msg
    with pytest.raises(ScenarioError, match=where):
        parse_document(text, fmt)


def test_file_level_errors_name_the_file(tmp_path):
    with pytest.raises(ScenarioError, match="unknown file type '.txt'"):
        load_scenario(tmp_path / "w.txt")
    with pytest.raises(ScenarioError, match="file not found") as info:
        load_scenario(tmp_path / "missing.toml")
    assert info.value.source == str(tmp_path / "missing.toml")
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(ScenarioError, match="table/mapping"):
        load_scenario(tmp_path / "list.json")
    with pytest.raises(ScenarioError, match="unknown file type"):
        save_scenario(load_scenario(EXAMPLES / "paper_2d.toml"), tmp_path / "out.csv")


def test_scenario_is_frozen_and_validation_accepts_touching():
    s = scenario_from_dict(_with(BASE2, obstacles=[{"type": "box", "min": [1, 2], "max": [3, 3]}]))  # start touches the box
    assert s.start_point.tolist() == [1.0, 1.0] and float(s.obstacle_sdf(s.start_point[None])[0]) == 1.0
    s = scenario_from_dict(_with(BASE2, obstacles=[{"type": "box", "min": [1, 1], "max": [3, 3]}]))  # start on its corner
    assert float(s.clearance(s.start_point[None])[0]) == 0.0
    with pytest.raises(Exception):  # noqa: B017 - pydantic's frozen-instance error
        s.name = "other"
