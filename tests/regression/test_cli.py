"""CLI contract: exit codes, one readable line on stderr for bad input, no traceback, files written."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from conftest import EXAMPLES, run_cli

import skyroute
from skyroute.core.collision import CollisionWorld


def assert_one_line_error(proc: subprocess.CompletedProcess, *needles: str) -> None:
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for n in needles:
        assert n in lines[0], lines[0]


def test_plan_writes_a_verified_plan_json(tmp_path):
    proc = run_cli("plan", str(EXAMPLES / "paper_2d.toml"), "--resolution", "1", "--out", str(tmp_path), "--plot")
    assert proc.returncode == 0, proc.stderr
    data = json.loads((tmp_path / "plan.json").read_text())
    assert data["status"] == "SUCCESS" and data["planner"] == "lattice"
    assert set(data["cost"]["terms"]) == set(skyroute.TERMS)
    path = np.asarray(data["waypoints"])
    scenario = skyroute.load_scenario(EXAMPLES / "paper_2d.toml")
    assert np.allclose(path[0], scenario.start_point) and np.allclose(path[-1], scenario.goal_point)
    assert CollisionWorld(scenario).path_clear(path)  # independent check of what was written
    assert (tmp_path / "plan.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    ("text", "needles"),
    [
        ("name = 'x'\n[bounds\nmin = [0, 0]\n", ["malformed TOML", "line"]),
        ("[bounds]\nmin=[0,0]\nmax=[10,10]\n[start]\nposition=[1,1]\n[goal]\nposition=[9,9]\n[[obstacles]]\ntype='circle'\ncenter=[5,5]\nradius=-1\n",
         ["obstacles[0].radius"]),
        ("[bounds]\nmin=[0,0]\nmax=[10,10]\n[start]\nposition=[5,5]\n[goal]\nposition=[9,9]\n[[obstacles]]\ntype='circle'\ncenter=[5,5]\nradius=1\n",
         ["start.position", "inside"]),
        ("[bounds]\nmin=[0,0]\nmax=[10,10]\n[start]\nposition=[1,1]\n[goal]\nposition=[9,9]\n[[obstacles]]\ntype='blob'\n",
         ["obstacles[0]", "unknown shape type"]),
    ],
)
def test_bad_scenarios_give_one_line_and_exit_2(tmp_path, text, needles):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    for command in ("validate", "plan"):
        assert_one_line_error(run_cli(command, str(f), "--out", str(tmp_path)) if command == "plan" else run_cli(command, str(f)), "bad.toml", *needles)


def test_usage_errors_exit_2_without_traceback():
    assert_one_line_error(run_cli("plan"), "Missing argument")
    assert_one_line_error(run_cli("plan", str(EXAMPLES / "paper_2d.toml"), "--planner", "nope"), "--planner", "nope")
    assert_one_line_error(run_cli("plan", str(EXAMPLES / "paper_2d.toml"), "--resolution", "-1"), "resolution")


def test_unreachable_goal_exits_1(tmp_path):
    f = tmp_path / "walled.toml"
    f.write_text(
        "[bounds]\nmin=[0,0]\nmax=[20,20]\n[start]\nposition=[1,1]\n[goal]\nposition=[15,15]\n"
        "[[obstacles]]\ntype='annulus'\ncenter=[15,15]\nr_inner=2\nr_outer=3\n"
    )
    proc = run_cli("plan", str(f), "--resolution", "1", "--out", str(tmp_path))
    assert proc.returncode == 1, proc.stderr
    assert json.loads((tmp_path / "plan.json").read_text())["status"] == "NO_PATH"


def test_validate_prints_summary():
    proc = run_cli("validate", str(EXAMPLES / "paper_3d.toml"))
    assert proc.returncode == 0 and "12 cone" in proc.stdout and "valid" in proc.stdout


def test_export_and_report(tmp_path):
    assert run_cli("plan", str(EXAMPLES / "shapes_2d.toml"), "--resolution", "1", "--out", str(tmp_path), "--plot").returncode == 0
    proc = run_cli("export", str(tmp_path / "plan.json"), "--format", "qgc", "--origin", "47.4,8.5,500")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / "plan.plan").read_text())
    items = doc["mission"]["items"]  # take-off, waypoints, return to launch
    assert doc["fileType"] == "Plan" and [items[0]["command"], items[1]["command"], items[-1]["command"]] == [22, 16, 20]
    assert len(doc["geoFence"]["circles"]) + len(doc["geoFence"]["polygons"]) == 2
    assert_one_line_error(run_cli("export", str(tmp_path / "plan.json"), "--format", "geojson"), "origin")
    proc = run_cli("report", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    page = (tmp_path / "report.html").read_text()
    assert page.startswith("<!DOCTYPE html>") and "data:image/png;base64," in page and 'src="plan.png"' not in page


def test_weights_command_and_plan_with_weights(tmp_path):
    proc = run_cli("weights", str(EXAMPLES / "judgments_paper.toml"), "--json")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["weights"]["length"] == pytest.approx(skyroute.Weights.paper_default().length, abs=1e-9)
    assert data["consistent"] and data["cr"] < 0.1
    bad = tmp_path / "bad_judgments.toml"
    bad.write_text('[judgments]\n"length/turn" = 0\n')
    assert_one_line_error(run_cli("weights", str(bad)), "bad_judgments.toml")
    proc = run_cli("plan", str(EXAMPLES / "paper_2d.toml"), "--resolution", "1", "--weights", str(EXAMPLES / "judgments_paper.toml"), "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    weights = {t: d["weight"] for t, d in json.loads((tmp_path / "plan.json").read_text())["cost"]["terms"].items() if d["weight"] is not None}
    assert weights["length"] == pytest.approx(skyroute.Weights.paper_default().length, abs=1e-9)
