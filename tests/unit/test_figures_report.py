"""`skyroute report DIR`: a valid, self-contained page with a narrative, rounded tables, study outcomes,
stability intervals, failed runs and every figure."""

from __future__ import annotations

import csv
import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import EXAMPLES, run_cli

import skyroute
from skyroute.report import STUDY_COLUMNS, build_report, num

try:
    from skyroute.studies.study_exec import COLUMNS
except ImportError:  # studies still live under weights/
    from skyroute.studies import COLUMNS



def _strict_parse(text: str) -> None:
    html5lib = pytest.importorskip("html5lib")
    parser = html5lib.HTMLParser(strict=True)
    parser.parse(text)  # raises on the first HTML5 parse error
    assert not parser.errors


def _cells(text: str) -> list[str]:
    return [re.sub(r"<[^>]+>", "", c) for c in re.findall(r"<td[^>]*>(.*?)</td>", text, flags=re.S)]


def _too_precise(cell: str) -> bool:
    """More than five significant digits in a plain decimal (17-digit floats dumped as they are)."""
    if not re.fullmatch(r"-?\d+\.\d+", cell):
        return False
    return len(re.sub(r"^0\.0*", "", cell.lstrip("-")).replace(".", "")) > 5


def _png(path: Path) -> None:
    from skyroute.viz.style import new_figure, save

    fig, axes = new_figure(1, width=2, height=2)
    axes[0][0].plot([0, 1], [0, 1])
    save(fig, path)


@pytest.fixture(scope="module")
def plan_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan")
    s = skyroute.load_scenario(EXAMPLES / "paper_2d.toml")
    plan = skyroute.plan(s, "lattice", resolution=1.0)
    data = plan.to_dict()
    data["scenario_file"] = str(EXAMPLES / "paper_2d.toml")
    (out / "plan.json").write_text(json.dumps(data))
    traj = dict(data, status="SUCCESS", message="verified", length=plan.length * 0.97,
                solve={"status": "SUCCESS", "stage": "nlp", "wall_time_s": 1.234567891, "binding": "turn at waypoint 3"},
                verification={"ok": True, "collision_free": True, "min_clearance": 0.0004, "max_turn_deg": 45.0,
                              "colliding_segments": []},
                stages=[{"stage": "discrete", "verified": False, "length": 40.123456789, "objective": 1.0, "time_s": 0.0,
                         "message": "lattice plan", "failures": ["turn: 90.000 deg at waypoint 2 exceeds max_turn_deg 45"]},
                        {"stage": "nlp", "verified": True, "length": 38.0, "objective": 0.1, "time_s": 1.2,
                         "message": "IPOPT: solved", "failures": []}])
    (out / "trajectory.json").write_text(json.dumps(traj))
    _png(out / "plan.png")
    return out


def test_plan_report_has_narrative_scenario_and_rounded_tables(plan_folder):
    path = build_report(plan_folder)
    text = path.read_text()
    _strict_parse(text)
    assert "planned a" in text and "paper-2d" in text
    assert "Stages that did not verify" in text and "discrete (turn: 90.000 deg" in text
    assert "Limits that bind on the result" in text and "turn limit" in text and "obstacle clearance" in text
    assert "Scenario" in text and "turn ≤ 45°" in text
    cells = _cells(text)
    assert cells and not any(_too_precise(c) for c in cells)  # no 17-digit numbers
    assert "40.12" in cells and "1.235" not in cells
    assert text.count('src="data:image/png;base64,') == 1
    assert "<script" not in text  # nothing to fetch or run for a PNG-only folder


@pytest.fixture(scope="module")
def study_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    rows = []
    for k, (kind, term, status, msg) in enumerate([("base", None, "SUCCESS", ""), ("oat", "length", "SUCCESS", ""),
                                                   ("oat", "turn", "NO_PATH", "goal not reachable on the lattice")]):
        r = dict.fromkeys(COLUMNS)
        r.update(run_id=f"r{k}", scenario="paper_2d.toml", planner="lattice", seed=0, variant=f"{kind}:{term}",
                 variant_kind=kind, variant_term=term, variant_factor=None if kind == "base" else 2.0, status=status,
                 message=msg, refine=False, resolution=0.2)
        if status == "SUCCESS":
            r.update(total=0.0882634567891234, penalty=0.0, objective=0.0882634567891234, length=38.71234567,
                     n_waypoints=5, inflection_points=2, max_turn_deg=45.0, min_clearance=1.98, iterations=0,
                     plan_time_s=0.812345, path="0,0;1,1")
        rows.append(r)
    with (out / "results.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    summary = {"study": "x.toml", "total_runs": 3, "already_done": 0, "ran": 3, "no_path": 1, "errors": 0,
               "wall_time_s": 2.5, "complete": True,
               "monte_carlo": [{"scenario": "paper_2d.toml", "planner": "lattice", "runs": 3, "success": 2,
                                "mean": 0.0882634567891234, "std": 0.0, "max": 0.0882634567891234, "best": 0.0882634567891234}],
               "stability": [{"scenario": "paper_2d.toml", "planner": "lattice", "seed": 0, "refine": False, "term": t,
                              "base_weight": 0.203136448, "weight_low": 0.0599118, "weight_high": 0.5048720483,
                              "factor_low": 0.25, "factor_high": 4.0, "changed_low": None, "changed_high": 2.0,
                              "metric": "hausdorff", "threshold": 0.2} for t in skyroute.TERMS]}
    (out / "summary_study.json").write_text(json.dumps(summary))
    _png(out / "tornado.png")
    _png(out / "scatter.png")
    return out


def test_study_report_shows_outcomes_stability_and_failures(study_folder):
    r = run_cli("report", study_folder)
    assert r.returncode == 0, r.stderr
    text = (study_folder / "report.html").read_text()
    _strict_parse(text)
    header = re.search(r"runs \(3\): outcome columns.*?<thead>(.*?)</thead>", text, flags=re.S).group(1)
    shown = re.findall(r"<th[^>]*>(.*?)</th>", header)
    filled = [c for c in STUDY_COLUMNS if c not in ("refine_status", "refined_total", "refined_length",
                                                    "refined_min_clearance", "refine_time_s")]
    assert shown == filled  # every outcome column with data, none of the 16 bookkeeping columns first
    assert "stability interval per weight" in text
    stab = text[text.index("stability interval per weight"):text.index("failed runs")]
    for t in skyroute.TERMS:
        assert f">{t}<" in stab
    failed = text[text.index("failed runs (1)"):]
    assert "goal not reachable on the lattice" in failed and "NO_PATH" in failed
    assert "most sensitive" in text and "2 with a usable result, 1 failed" in text
    assert '{"' not in re.sub(r"<[^>]+>", " ", text)  # the summary is tables, not raw JSON
    assert text.count('src="data:image/png;base64,') == 2
    assert "0.08826" in _cells(text) and not any(_too_precise(c) for c in _cells(text))


def test_number_formatting():
    assert num(0.0882634567891234) == "0.08826" and num(12345.678) == "12346" and num(3) == "3"
    assert num(None) == "—" and num(True) == "yes" and num(2.5e-7) == "2.500e-07" and num(0.0) == "0"


def test_report_of_an_empty_folder_is_a_one_line_error(tmp_path):
    r = run_cli("report", tmp_path)
    assert r.returncode == 2 and r.stderr.startswith("error:") and "Traceback" not in r.stderr


@pytest.mark.slow
def test_report_renders_in_headless_chromium_without_console_errors(study_folder, tmp_path):
    names = ("chromium-headless-shell", "chromium", "chromium-browser", "google-chrome", "chrome")
    exe = next((shutil.which(n) for n in names if shutil.which(n)), None)
    if exe is None:
        pytest.skip("no Chromium on this machine")
    from skyroute.viz.view3d import write_view

    shutil.copy(study_folder / "tornado.png", tmp_path / "tornado.png")
    write_view(skyroute.load_scenario(EXAMPLES / "shapes_3d.toml"), tmp_path / "view3d.html")  # plotly runs in a frame
    for folder in (study_folder, tmp_path):
        page = build_report(folder)
        shot = tmp_path / f"shot_{folder.name}.png"
        r = subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu", "--enable-logging=stderr", "--v=0",
                            "--virtual-time-budget=5000", f"--screenshot={shot}", "--window-size=1200,2000", page.as_uri()],
                           capture_output=True, text=True, timeout=180)
        assert shot.is_file() and shot.stat().st_size > 10_000, r.stderr[-2000:]
        # Software WebGL in a headless shell logs performance notes; errors and exceptions fail the page.
        console = [line for line in r.stderr.splitlines() if ":CONSOLE" in line
                   and not any(k in line for k in ("WebGL", "GL Driver", "willReadFrequently"))]
        assert not console, console
