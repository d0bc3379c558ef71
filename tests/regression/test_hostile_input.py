"""Hostile input: every bad file, field and option ends in exit 2 and one short line naming it, before the work.

Each case gives the command line and the files it needs, the field or option its message must name,
and runs the real CLI entry point (``skyroute.cli.main``). Cases that could blow up memory or time run
in a subprocess under a 3 GB address-space cap with their own peak RSS reported back; the rest run
in-process under tracemalloc, whose peak must stay small because the input is refused before the
work it would bound. A property test round-trips random valid scenarios through TOML, YAML and JSON.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh  # noqa: F401  (imported before tracemalloc starts: importing under it takes a minute)
from conftest import EXAMPLES, ROOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from skyroute import limits
from skyroute.cli import main
from skyroute.core.fcl_shapes import extrude_polygon
from skyroute.core.meshio import (
    ALLOW_OUTSIDE_ENV,
    exact_winding_numbers,
    icosphere,
    winding_numbers,
    write_obj,
)
from skyroute.io import load_scenario, save_scenario

CAP_BYTES = 3 * 1024**3
REFUSED_PEAK = 200 * 1024**2  # in-process: refused inputs allocate next to nothing
MAX_LINE = 300

BASE2 = {"bounds": {"min": [0, 0], "max": [10, 10]}, "start": {"position": [1, 1]}, "goal": {"position": [9, 9]}}
BASE3 = {"bounds": {"min": [0, 0, 0], "max": [20, 20, 20]}, "start": {"position": [1, 1, 10]},
         "goal": {"position": [19, 19, 10]}}
TETRA = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"


def _with(base: dict, **fields) -> dict:
    return {**json.loads(json.dumps(base)), **fields}


def _mesh_world(obj_file: str = "m.obj") -> dict:
    return _with(BASE3, obstacles=[{"type": "mesh", "file": obj_file, "offset": [10, 10, 10], "scale": 2}])


def _alias_bomb(levels: int = 8) -> str:
    lines = ['a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    lines += [f"a{i}: &a{i} [" + ",".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels + 1)]
    return "\n".join(lines) + "\n"


def _study(seeds: str) -> str:
    return f'name = "s"\nscenarios = ["w.json"]\nplanners = ["lattice"]\nseeds = {seeds}\n'


def _judgments(value: str) -> str:
    return 'criteria = ["length", "turn"]\n[scores]\n"length/turn" = "' + value + '"\n'


# (id, argv with {d} for the case folder, files {name: text | bytes | dict (JSON)}, words the one line must contain)
CASES = [
    ("obj-out-of-range", ["validate", "{d}/w.json"], {"w.json": _mesh_world(), "m.obj": TETRA + "f 1 2 9\n"},
     ["obstacles[0].file", "face index 9"]),
    ("obj-zero-index", ["validate", "{d}/w.json"], {"w.json": _mesh_world(), "m.obj": TETRA + "f 0 1 2\n"},
     ["obstacles[0].file", "face index 0"]),
    ("obj-negative-index", ["validate", "{d}/w.json"], {"w.json": _mesh_world(), "m.obj": TETRA + "f -1 -2 -9\n"},
     ["obstacles[0].file", "face index -9"]),
    ("obj-2d-vertices", ["validate", "{d}/w.json"], {"w.json": _mesh_world(), "m.obj": "v 0 0\nv 1 0\nv 0 1\nf 1 2 3\n"},
     ["obstacles[0].file", "3 coordinates"]),
    ("obj-not-closed", ["validate", "{d}/w.json"], {"w.json": _mesh_world(), "m.obj": TETRA + "f 1 3 2\nf 1 2 4\nf 1 4 3\n"},
     ["obstacles[0].file", "not closed"]),
    ("obj-binary", ["validate", "{d}/w.json"], {"w.json": _mesh_world(), "m.obj": bytes(range(256))},
     ["obstacles[0].file", "binary"]),
    ("mesh-absolute-path", ["validate", "{d}/w.json"], {"w.json": _mesh_world("/etc/passwd.obj")},
     ["obstacles[0].file", "absolute"]),
    ("mesh-dotdot", ["validate", "{d}/w.json"], {"w.json": _mesh_world("../../m.obj")},
     ["obstacles[0].file", "outside the scenario's folder"]),
    ("world-1e-300", ["validate", "{d}/w.json"],
     {"w.json": {"bounds": {"min": [0, 0], "max": [1e-300, 1e-300]}, "start": {"position": [0, 0]}, "goal": {"position": [1e-300, 1e-300]}}},
     ["bounds", "1e-300"]),
    ("bounds-1e308", ["plan", "{d}/w.json", "--out", "{d}/o"],
     {"w.json": _with(BASE2, bounds={"min": [0, 0], "max": [1e308, 1e308]})}, ["bounds.max[0]", "1e+308"]),
    ("bounds-4294967295", ["plan", "{d}/w.json", "--out", "{d}/o"],
     {"w.json": _with(BASE3, bounds={"min": [0, 0, 0], "max": [4294967295] * 3})}, ["bounds.max[0]"]),
    ("hill-sigma-1e308", ["validate", "{d}/w.json"],
     {"w.json": _with(BASE3, terrain={"hills": [{"center": [5, 5], "height": 1, "sigma": 1e308}]})}, ["terrain.hills[0].sigma"]),
    ("start-in-1e308-cone", ["plan", "{d}/w.json", "--out", "{d}/o"],
     {"w.json": _with(BASE3, obstacles=[{"type": "cone", "base": [5, 5, 0], "radius": 1e308, "height": 15}])},
     ["obstacles[0].radius"]),
    ("start-in-1e6-cone", ["plan", "{d}/w.json", "--out", "{d}/o"],
     {"w.json": _with(BASE3, obstacles=[{"type": "cone", "base": [5, 5, 0], "radius": 1e6, "height": 15}])},
     ["start.position", "inside cone"]),
    ("resolution-1e-320", ["plan", "{d}/w.json", "--resolution", "1e-320", "--out", "{d}/o"], {"w.json": BASE2},
     ["resolution", "5,000,000", "--max-lattice-points"]),
    ("resolution-on-1e7-world", ["plan", "{d}/w.json", "--resolution", "0.5", "--out", "{d}/o"],
     {"w.json": _with(BASE3, bounds={"min": [0, 0, 0], "max": [1e7, 1e7, 1e7]})}, ["resolution", "lattice grid points"]),
    ("lattice-memory", ["plan", "{d}/w.json", "--resolution", "0.25", "--out", "{d}/o"], {"w.json": BASE3},
     ["resolution", "memory estimate"]),
    ("resolution-negative", ["plan", "{d}/w.json", "--resolution", "-1", "--out", "{d}/o"], {"w.json": BASE2}, ["--resolution"]),
    ("iterations-negative", ["plan", "{d}/w.json", "--iterations", "-5", "--out", "{d}/o"], {"w.json": BASE2}, ["--iterations"]),
    ("seed-negative", ["plan", "{d}/w.json", "--seed", "-1", "--out", "{d}/o"], {"w.json": BASE2}, ["--seed"]),
    ("out-is-a-file", ["plan", "{d}/w.json", "--out", "{d}/w.json"], {"w.json": BASE2}, ["--out", "not a folder"]),
    ("out-read-only", ["plan", "{d}/w.json", "--out", "/proc/skyroute-out"], {"w.json": BASE2}, ["--out"]),
    ("scenario-binary", ["validate", "{d}/w.toml"], {"w.toml": bytes(range(256)) * 4}, ["w.toml", "binary"]),
    ("scenario-directory", ["validate", "{d}/w.json"], {"w.json/x": "{}"}, ["w.json", "directory"]),
    ("scenario-not-utf8", ["validate", "{d}/w.json"], {"w.json": b'{"name": "\xff\xfe"}'}, ["w.json", "UTF-8"]),
    ("json-deeply-nested", ["validate", "{d}/w.json"], {"w.json": "[" * 100_000 + "]" * 100_000}, ["JSON", "nested"]),
    ("toml-deeply-nested", ["validate", "{d}/w.toml"], {"w.toml": "a = " + "[" * 5000 + "]" * 5000}, ["TOML", "nested"]),
    ("json-nested-100", ["validate", "{d}/w.json"], {"w.json": "[" * 100 + "]" * 100}, ["(document)", "nesting depth"]),
    ("name-with-newlines", ["validate", "{d}/w.json"], {"w.json": _with(BASE2, name="a\nb\nc", vehicle={"speed": "x\ny"})},
     ["vehicle.speed", "\\n"]),
    ("name-too-long", ["validate", "{d}/w.json"], {"w.json": _with(BASE2, name="n" * 100_000)}, ["name", "10,000"]),
    ("unknown-field-huge-list", ["validate", "{d}/w.json"], {"w.json": _with(BASE2, bounds={"min": list(range(5000)), "max": [1, 1]})},
     ["bounds.min"]),
    ("study-binary", ["study", "{d}/s.toml", "--out", "{d}/o"], {"s.toml": bytes(range(256)) * 4}, ["s.toml"]),
    ("study-directory", ["study", "{d}/s.toml", "--out", "{d}/o"], {"s.toml/x": ""}, ["s.toml"]),
    ("study-1e9-seeds", ["study", "{d}/s.toml", "--out", "{d}/o"], {"s.toml": _study("1000000000"), "w.json": BASE2},
     ["seeds", "1,000,000,000"]),
    ("judgment-1e999999999", ["weights", "{d}/j.toml"], {"j.toml": _judgments("1e999999999")}, ["length/turn", "finite"]),
    ("export-not-utf8", ["export", "{d}/plan.json", "--format", "csv"], {"plan.json": b'{"waypoints": [], "x": "\xff"}'},
     ["plan.json", "UTF-8"]),
    ("export-failed-result", ["export", "{d}/t.json", "--format", "csv"],
     {"t.json": {"status": "FAILED", "waypoints": [[0, 0], [1, 1]],
                 "verification": {"ok": False, "failures": ["turn 127.6 deg exceeds the 10 deg limit"]}}},
     ["FAILED", "127.6 deg", "--force"]),
    ("export-no-path", ["export", "{d}/p.json", "--format", "csv"], {"p.json": {"status": "NO_PATH", "waypoints": []}},
     ["NO_PATH"]),
]


def _materialise(folder: Path, files: dict) -> None:
    for name, content in files.items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, dict):
            path.write_text(json.dumps(content))
        elif isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)


def _argv(argv: list[str], folder: Path) -> list[str]:
    return [a.replace("{d}", str(folder)) for a in argv]


@pytest.fixture
def fresh_limits(monkeypatch):
    """Overrides made by one in-process command (``--max-lattice-points``, ...) do not leak into the next."""
    monkeypatch.setattr(limits, "LIMITS", dict(limits.LIMITS))
    for lim in limits.LIMITS.values():
        monkeypatch.delenv(lim.env(), raising=False)
    monkeypatch.delenv(ALLOW_OUTSIDE_ENV, raising=False)


def run_in_process(argv: list[str], capsys) -> tuple[int, str, int]:
    """(exit code, stderr, tracemalloc peak bytes) of ``skyroute ARGV`` through the real entry point."""
    old, fmt = sys.argv, warnings.formatwarning  # main() sets a one-line warning format for its process
    sys.argv = ["skyroute", *argv]
    tracemalloc.start()
    try:
        main()
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        sys.argv, warnings.formatwarning = old, fmt
    return code, capsys.readouterr().err, peak


_RUNNER = """
import resource, sys
report = sys.argv.pop(1)
sys.argv[0] = "skyroute"
try:
    from skyroute.cli import main
    main()
finally:
    with open(report, "w") as f:
        f.write(str(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024))
"""


def run_capped(argv: list[str], tmp: Path, *, timeout: float = 120, fsize: int | None = None) -> tuple[int, str, int]:
    """(exit code, stderr, peak RSS bytes) of the CLI in a subprocess limited to 3 GB of address space."""

    def cap():
        resource.setrlimit(resource.RLIMIT_AS, (CAP_BYTES, CAP_BYTES))
        if fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    report = tmp / "peak.txt"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-c", _RUNNER, str(report), *argv], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=cap, env=env)
    peak = int(report.read_text()) if report.exists() else -1
    return proc.returncode, proc.stderr, peak


def assert_one_line(code: int, err: str, words: list[str]) -> str:
    assert code == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err[:2000]
    line = lines[0]
    assert line.startswith("error: ") and "Traceback" not in err and "internal error" not in line, line
    assert len(line) <= MAX_LINE, line
    for word in words:
        assert word in line, line
    return line


@pytest.mark.parametrize(("argv", "files", "words"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2_before_the_work(argv, files, words, tmp_path, capsys, fresh_limits):
    case = tmp_path / "case"
    case.mkdir()
    _materialise(case, files)
    code, err, peak = run_in_process(_argv(argv, case), capsys)
    assert_one_line(code, err, words)
    assert peak < REFUSED_PEAK, f"refused input traced {peak / 2**20:.0f} MB"


def test_export_force_marks_the_file_unverified(tmp_path, capsys, fresh_limits):
    result = tmp_path / "t.json"
    result.write_text(json.dumps({"status": "FAILED", "waypoints": [[0, 0, 10], [5, 5, 10]], "origin": None,
                                  "verification": {"ok": False, "failures": ["turn 127.6 deg exceeds 10 deg"]}}))
    code, err, _ = run_in_process(["export", str(result), "--format", "geojson", "--origin", "47,8,400", "--force"], capsys)
    assert code == 0, err
    doc = json.loads((tmp_path / "t.geojson").read_text())
    assert "FAILED" in doc["skyrouteUnverified"] and "127.6" in doc["skyrouteUnverified"]
    code, err, _ = run_in_process(["export", str(result), "--format", "csv", "--force"], capsys)
    assert code == 0 and (tmp_path / "t.csv").read_text().startswith("# UNVERIFIED: status is 'FAILED'")


def test_export_of_a_verified_result_is_not_marked(tmp_path, capsys, fresh_limits):
    result = tmp_path / "t.json"
    result.write_text(json.dumps({"status": "SUCCESS", "waypoints": [[0, 0, 10], [5, 5, 10]],
                                  "verification": {"ok": True, "failures": []}}))
    code, err, _ = run_in_process(["export", str(result), "--format", "qgc", "--origin", "47,8,400"], capsys)
    assert code == 0, err
    doc = json.loads((tmp_path / "t.plan").read_text())
    assert "skyrouteUnverified" not in doc
    assert sum(item["command"] == 16 for item in doc["mission"]["items"]) == 2  # MAV_CMD_NAV_WAYPOINT per waypoint


def test_mesh_symlink_escape_refused_unless_allowed(tmp_path, capsys, fresh_limits):
    outside, case = tmp_path / "outside", tmp_path / "case"
    outside.mkdir(), case.mkdir()
    v, t = icosphere(1)
    write_obj(outside / "ball.obj", v, t)
    (case / "m.obj").symlink_to(outside / "ball.obj")
    (case / "w.json").write_text(json.dumps(_mesh_world()))
    code, err, _ = run_in_process(["validate", str(case / "w.json")], capsys)
    assert_one_line(code, err, ["obstacles[0].file", "symlink"])
    code, err, _ = run_in_process(["validate", str(case / "w.json"), "--allow-outside-paths"], capsys)
    assert code == 0, err


def test_utf8_bom_in_toml_is_accepted(tmp_path):
    text = (EXAMPLES / "paper_2d.toml").read_bytes()
    (tmp_path / "w.toml").write_bytes(b"\xef\xbb\xbf" + text)
    assert load_scenario(tmp_path / "w.toml") == load_scenario(EXAMPLES / "paper_2d.toml")


def test_max_lattice_points_overrides_the_limit(tmp_path, capsys, fresh_limits):
    (tmp_path / "w.json").write_text(json.dumps(BASE2))
    # 10 m at 0.004 m: 2501^2 = 6,255,001 points > 5,000,000 by default.
    code, err, _ = run_in_process(["plan", str(tmp_path / "w.json"), "--resolution", "0.004", "--out", str(tmp_path / "o")], capsys)
    assert_one_line(code, err, ["6,255,001", "--max-lattice-points"])
    assert limits.grid_points((0, 0), (10, 10), 0.004) == 2501**2


def test_limit_arithmetic_cannot_overflow():
    # 4294967295 m at 1 m in 3D is 2^96 points: float or int64 products wrap to 0, Python ints do not.
    n = limits.grid_points((0, 0, 0), (4294967295,) * 3, 1.0)
    assert n == 4294967296**3
    assert int(np.prod(np.array([4294967296] * 3, dtype=np.int64))) == 0  # what the old check computed
    assert limits.lattice_bytes(n, 3) > n
    with pytest.raises(limits.ScenarioError, match="7.92e28"):
        limits.check("lattice_points", n, field="resolution")


def test_out_on_a_full_device_is_refused_before_planning(tmp_path):
    # A file-size limit stands in for a full device: the first write fails with EFBIG like ENOSPC would.
    (tmp_path / "w.json").write_text(json.dumps(BASE2))
    code, err, _ = run_capped(["plan", str(tmp_path / "w.json"), "--out", str(tmp_path / "o")], tmp_path, fsize=1024)
    assert_one_line(code, err, ["--out", "cannot write"])
    assert not (tmp_path / "o" / "plan.json").exists()


def test_yaml_alias_bomb_is_refused_under_the_memory_cap(tmp_path):
    bomb = tmp_path / "w.yaml"
    bomb.write_text(_alias_bomb(8))
    assert bomb.stat().st_size < 600
    code, err, peak = run_capped(["validate", str(bomb)], tmp_path, timeout=60)
    line = assert_one_line(code, err, ["(document)", "alias expansion"])
    # Expanded, each alias counted in full: a0 is a list of 9 strings (10 nodes), a_i = 1 + 9 a_(i-1).
    sizes = [10]
    for _ in range(8):
        sizes.append(1 + 9 * sizes[-1])
    assert f"{1 + 9 + sum(sizes):,} nodes" in line
    assert 0 < peak < 500 * 2**20


def test_huge_lattice_request_is_refused_under_the_memory_cap(tmp_path):
    world = tmp_path / "w.json"
    world.write_text(json.dumps(_with(BASE3, bounds={"min": [0, 0, 0], "max": [1e7, 1e7, 1e7]})))
    code, err, peak = run_capped(["plan", str(world), "--resolution", "1e-320", "--out", str(tmp_path / "o")], tmp_path)
    assert_one_line(code, err, ["resolution", "lattice grid points"])
    assert 0 < peak < 500 * 2**20


# ---- meshes: linear inside test ------------------------------------------------------------------


def test_ray_winding_numbers_equal_the_generalised_winding_number():
    rng = np.random.default_rng(7)
    v, t = icosphere(2)
    ell = v * [3.0, 2.0, 1.0]
    poly = np.array([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]], float)  # a non-convex L prism
    pv, pt = extrude_polygon(poly, 0.0, 2.0)
    for tri in (ell[t], ell[t[:, ::-1]], pv[pt]):
        lo, hi = tri.reshape(-1, 3).min(0) - 0.5, tri.reshape(-1, 3).max(0) + 0.5
        pts = rng.uniform(lo, hi, (1500, 3))
        np.testing.assert_allclose(winding_numbers(tri, pts), exact_winding_numbers(tri, pts), atol=1e-9)
    # Lattice points exactly on faces, edges and corners of an axis-aligned box (the ray's worst case).
    grid = np.stack(np.meshgrid(*[np.arange(-1.0, 4.01, 0.5)] * 3), -1).reshape(-1, 3)
    tri = pv[pt]
    np.testing.assert_allclose(winding_numbers(tri, grid), exact_winding_numbers(tri, grid), atol=1e-9)


@pytest.mark.slow
def test_20000_triangle_mesh_plans_in_seconds_under_the_cap(tmp_path):
    v, t = icosphere(5)  # 20,480 triangles, 0.7 MB OBJ
    write_obj(tmp_path / "ball.obj", v, t)
    text = (EXAMPLES / "mesh_box.toml").read_text().replace("meshes/icosphere.obj", "ball.obj")
    (tmp_path / "w.toml").write_text(text)
    code, err, peak = run_capped(["plan", str(tmp_path / "w.toml"), "--out", str(tmp_path / "o")], tmp_path, timeout=120)
    assert code == 0, err
    assert json.loads((tmp_path / "o" / "plan.json").read_text())["status"] == "SUCCESS"
    assert peak < 1024**3


# ---- round trips ---------------------------------------------------------------------------------

_coord = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False, width=64)
_size = st.floats(min_value=0.5, max_value=1e3, allow_nan=False)


@st.composite
def scenarios(draw):
    dim = draw(st.sampled_from([2, 3]))
    lo = [draw(_coord) for _ in range(dim)]
    ext = [draw(_size) * 10 for _ in range(dim)]
    hi = [a + e for a, e in zip(lo, ext, strict=True)]
    start = [a + 0.05 * e for a, e in zip(lo, ext, strict=True)]
    goal = [a + 0.95 * e for a, e in zip(lo, ext, strict=True)]
    mid = [a + 0.5 * e for a, e in zip(lo, ext, strict=True)]
    r = 0.2 * min(ext[:2])
    shape = draw(st.sampled_from(["circle", "box", "prism"] if dim == 2 else ["sphere", "box", "cylinder", "cone"]))
    if shape in ("circle", "sphere"):
        obs = {"type": shape, "center": mid, "radius": r}
    elif shape == "box":
        obs = {"type": "box", "min": [m - r for m in mid], "max": [m + r for m in mid]}
    elif shape == "cylinder":
        obs = {"type": "cylinder", "center": mid[:2], "radius": r, "z_min": lo[2], "z_max": mid[2]}
    elif shape == "cone":
        obs = {"type": "cone", "base": [mid[0], mid[1], lo[2]], "radius": r, "height": 0.4 * ext[2]}
    else:
        x, y = mid
        obs = {"type": "prism", "vertices": [[x - r, y - r], [x + r, y - r], [x, y + r]]}
    name = draw(st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=20))
    data = {"name": name, "bounds": {"min": lo, "max": hi}, "start": {"position": start},
            "goal": {"position": goal, "attack_tolerance_deg": draw(st.floats(0, 180))},
            "vehicle": {"radius": 0.0, "speed": draw(st.floats(0.1, 300)), "max_turn_deg": draw(st.floats(1, 180))},
            "obstacles": [obs]}
    return data


@settings(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=scenarios())
def test_random_valid_scenarios_round_trip_through_every_format(data, tmp_path):
    from skyroute.io import scenario_from_dict

    scenario = scenario_from_dict(data)
    for fmt in ("toml", "yaml", "json"):
        path = tmp_path / f"w.{fmt}"
        save_scenario(scenario, path)
        again = load_scenario(path)
        assert again == scenario, fmt
        assert again.model_dump() == scenario.model_dump(), fmt


def test_a_hostile_name_stays_one_escaped_line(tmp_path, capsys, fresh_limits):
    # Newlines and rich markup in a name are shown as text: no fake traceback line, no markup error.
    name = "x\nTraceback (most recent call last):\n[/bold] [red]y"
    (tmp_path / "w.json").write_text(json.dumps(_with(BASE2, name=name)))
    for argv in (["validate", str(tmp_path / "w.json")], ["plan", str(tmp_path / "w.json"), "--out", str(tmp_path / "o")]):
        code, err, _ = run_in_process(argv, capsys)
        assert code == 0, err
        assert not any(line.startswith("Traceback") for line in err.splitlines()), err
    assert json.loads((tmp_path / "o" / "plan.json").read_text())["scenario"] == name
