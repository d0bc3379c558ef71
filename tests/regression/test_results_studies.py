"""Studies (issue 18): options checked before any run, exit codes that tell errors from no-path runs,
workers that die with their driver, and a resumed run that loses and duplicates nothing."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
from conftest import EXAMPLES, run_cli

from skyroute.errors import ScenarioError
from skyroute.studies import MAX_RUNS, load_study, read_results, run_study

WALLED_GOAL = """
name = "walled-goal"
[bounds]
min = [0, 0]
max = [20, 20]
[start]
position = [1, 1]
[goal]
position = [10, 10]
[[obstacles]]
type = "annulus"
center = [10, 10]
r_inner = 2.0
r_outer = 4.0
"""


def study_file(folder: Path, body: str, scenario: str = "paper_2d.toml") -> Path:
    """A study file in ``folder`` beside a copy of the example scenario (or the given TOML text)."""
    if scenario.endswith(".toml"):
        (folder / "world.toml").write_text((EXAMPLES / scenario).read_text())
    else:
        (folder / "world.toml").write_text(scenario)
    path = folder / "study.toml"
    planners = "" if "planners =" in body else 'planners = ["lattice"]\n'
    path.write_text('name = "t"\nscenarios = ["world.toml"]\n' + planners + body)
    return path


# ------------------------------------------------------------------------------ checked up front


@pytest.mark.parametrize(("body", "field"), [
    ('refine = true\n[refine_options]\nstages = ["bogus"]\n', "refine_options.stages"),
    ('refine = true\n[refine_options]\nstages = ["nlp", "resample"]\n', "refine_options.stages"),
    ('refine = true\n[refine_options]\nmax_rounds = 0\n', "refine_options.max_rounds"),
    ('refine = true\n[refine_options]\nn_waypoints = 2\n', "refine_options.n_waypoints"),
    ("seeds = 1000000000\n", "seeds"),
    ("[weights.dirichlet]\nn = 1000000000\nconcentration = 50.0\n", "weights.dirichlet.n"),
    ("[planner_params.lattice]\nbogus = 1\n", "planner_params.lattice"),
])  # fmt: skip
def test_bad_options_fail_the_study_file_before_any_run(tmp_path, body, field):
    path = study_file(tmp_path, body)
    with pytest.raises(ScenarioError) as err:
        load_study(path)
    assert err.value.field == field and err.value.source == str(path)
    proc = run_cli("study", str(path), "--out", str(tmp_path / "out"), "--serial", "--no-plot", cwd=tmp_path)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and field in proc.stderr
    assert not (tmp_path / "out" / "results.csv").exists()  # nothing ran


def test_a_study_past_the_run_limit_is_refused_by_its_size(tmp_path):
    # 600,000 seeds x 2 weight variants are 1.2 M runs: refused before a single RunSpec is made.
    path = study_file(tmp_path, "seeds = 600000\n[weights.one_at_a_time]\nfactors = [0.5]\nterms = [\"length\"]\n")
    with pytest.raises(ScenarioError, match=f"1200000 runs .* limit {MAX_RUNS}") as err:
        load_study(path)
    assert err.value.field == "study"


# ------------------------------------------------------------------------------------ exit codes


def test_errored_runs_exit_4_with_their_count_and_no_path_runs_do_not(tmp_path):
    # 1 mm on a 20 m world is 4e8 lattice points: every run raises inside (status ERROR).
    errored = study_file(tmp_path, "resolution = 0.001\nseeds = [0, 1]\n")
    proc = run_cli("study", str(errored), "--out", str(tmp_path / "err"), "--serial", "--no-plot", cwd=tmp_path)
    assert proc.returncode == 4, proc.stderr
    # (each failed run also logs a warning line as it happens; the verdict is the last line)
    assert proc.stderr.strip().splitlines()[-1].startswith("error: 2 of 2 runs raised")
    rows = read_results(tmp_path / "err" / "results.csv")
    assert [r["status"] for r in rows] == ["ERROR", "ERROR"]
    # Resumed, nothing runs again, and the errors are still reported.
    again = run_cli("study", str(errored), "--out", str(tmp_path / "err"), "--serial", "--no-plot", cwd=tmp_path)
    assert again.returncode == 4 and "2 of 2 runs raised" in again.stderr

    walled = tmp_path / "walled"
    walled.mkdir()
    no_path = study_file(walled, "resolution = 0.5\n", scenario=WALLED_GOAL)
    proc = run_cli("study", str(no_path), "--out", str(walled / "out"), "--serial", "--no-plot", cwd=walled)
    assert proc.returncode == 0, proc.stderr
    assert "1 without path, 0 errors" in proc.stdout
    assert [r["status"] for r in read_results(walled / "out" / "results.csv")] == ["NO_PATH"]


def test_a_run_that_raises_is_counted_as_an_error(tmp_path):
    specs = load_study(study_file(tmp_path, "resolution = 1.0\nseeds = [0, 1, 2]\n")).runs()
    # The scenario changes after the runs were defined: each run refuses the file it finds.
    (tmp_path / "world.toml").write_text((tmp_path / "world.toml").read_text() + "\n# edited\n")

    class Defined:
        name = "defined"

        def runs(self):
            return specs

    res = run_study(Defined(), tmp_path / "rows.csv", executor="serial", progress=False)
    assert (res.ran, res.errors, res.no_path) == (3, 3, 3)
    assert all("changed since the study was loaded" in r["message"] for r in read_results(tmp_path / "rows.csv"))


# ----------------------------------------------------------------------- workers die with the driver


def _session(sid: int) -> list[int]:
    out = []
    for p in psutil.process_iter():
        try:
            if os.getsid(p.pid) == sid:
                out.append(p.pid)
        except (ProcessLookupError, PermissionError):
            pass
    return out


def _rows_written(path: Path) -> int:
    return max(0, len(path.read_bytes().splitlines()) - 1) if path.exists() else 0


# SIGKILL is the hard case (no handler runs); SIGTERM and SIGINT unwind and run with the slow tests.
@pytest.mark.parametrize("sig", [signal.SIGKILL, pytest.param(signal.SIGTERM, marks=pytest.mark.slow),
                                 pytest.param(signal.SIGINT, marks=pytest.mark.slow)], ids=lambda s: s.name)
def test_workers_die_with_their_driver_and_a_resumed_study_is_complete(tmp_path, sig):
    # 6 colony runs of ~1 s on 2 workers: interrupted after the first row, well before the last.
    path = study_file(tmp_path, 'planners = ["aco"]\nresolution = 1.0\nseeds = 6\n')
    out = tmp_path / "out"
    driver = subprocess.Popen([sys.executable, "-m", "skyroute.cli", "study", str(path), "--workers", "2",
                               "--out", str(out), "--no-plot"], cwd=tmp_path, start_new_session=True,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        # Wait until both workers run (forkserver + 2 workers + resource tracker) and a row is in.
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and driver.poll() is None:
            if len(psutil.Process(driver.pid).children(recursive=True)) >= 3 and _rows_written(out / "results.csv"):
                break
            time.sleep(0.1)
        assert driver.poll() is None, "the study ended before it could be interrupted"
        os.kill(driver.pid, sig)
        driver.wait(timeout=60)
        deadline = time.monotonic() + 5.0  # the target: nothing of the study alive 5 s after the signal
        while _session(driver.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _session(driver.pid) == []
    finally:
        for pid in _session(driver.pid):  # never leave strays behind a failed assertion
            os.kill(pid, signal.SIGKILL)
    study = load_study(path)
    before = _rows_written(out / "results.csv")
    assert 0 < before < len(study.runs())
    res = run_study(study, out / "results.csv", executor="serial", progress=False)
    rows = read_results(out / "results.csv")
    assert res.already_done == before and res.ran == len(study.runs()) - before and res.errors == 0
    assert sorted(r["run_id"] for r in rows) == sorted(spec.run_id for spec in study.runs())
    assert _rows_written(out / "results.csv") == len(rows)  # no line twice, none partial
