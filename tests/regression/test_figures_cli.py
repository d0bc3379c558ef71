"""CLI polish: the weights command on inconsistent judgments, plan --weights advice, flags in help, progress."""

from __future__ import annotations

import shutil
import tomllib

import numpy as np
import pytest
from conftest import EXAMPLES, run_cli

from skyroute.cli_tools import (
    DelayedStatus,
    ReportingTermination,
    judgment_text,
    repair_snippet,
    write_repaired,
)
from skyroute.weights.judgment_file import load_judgments
from skyroute.weights.judgments import weights_from_file

BAD = EXAMPLES / "judgments_inconsistent.toml"


def test_weights_stops_on_inconsistent_judgments_with_the_repair():
    r = run_cli("weights", BAD)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    err = " ".join(r.stderr.split())
    assert "inconsistent" in err and "CR 0.165" in err
    assert "length/threat" in err and "1/5" in err
    assert '"length/threat" = 4 # was "1/5"' in err  # the line to paste, in the file's own syntax
    assert f"skyroute weights {BAD} --repair" in err
    assert "suggest_repair()" not in err and "{'expert'" not in err  # no Python call, no dict dump
    assert r.stdout == ""  # no weights to use


def test_weights_accept_inconsistent_prints_the_weights():
    r = run_cli("weights", BAD, "--accept-inconsistent")
    assert r.returncode == 0
    assert "0.1376" in r.stdout and "inconsistent" in r.stdout


def test_weights_repair_writes_a_consistent_file(tmp_path):
    src = tmp_path / "j.toml"
    shutil.copy(BAD, src)
    r = run_cli("weights", src, "--repair")
    assert r.returncode == 0, r.stderr
    fixed = tmp_path / "j.repaired.toml"
    assert fixed.is_file()
    rep = weights_from_file(fixed)
    assert rep.consistent and rep.cr < 0.1
    # Independent path: the loaded matrix with the one judgment changed by hand.
    m = load_judgments(BAD).matrix.with_judgment("length", "threat", 4.0)
    assert np.allclose(m.values, load_judgments(fixed).matrix.values)
    assert "0.2000" in r.stdout  # the repaired judgments give Paper A's weights


def test_repair_of_an_expert_group_keeps_the_experts(tmp_path):
    src = tmp_path / "g.toml"
    src.write_text("""criteria = ["a", "b", "c"]

[[experts]]
name = "pilot"
weight = 2
[experts.judgments]
"a/b" = 2
"a/c" = "1/6"
"b/c" = 2
[[experts]]
name = "analyst"
[experts.judgments]
"a/b" = 2
"a/c" = 4
"b/c" = 2
""")
    rep = weights_from_file(src, on_inconsistent="accept")
    assert not rep.consistent and rep.repair
    out = write_repaired(src, rep)
    doc = tomllib.loads(out.read_text())
    assert [e["name"] for e in doc["experts"]] == ["pilot", "analyst"] and doc["experts"][0]["weight"] == 2
    assert weights_from_file(out).consistent
    assert "pilot" in repair_snippet(rep.repair)


def test_judgment_text():
    assert judgment_text(4.0) == "4" and judgment_text(0.2) == '"1/5"' and judgment_text(2 / 3) == '"2/3"'


def test_plan_with_inconsistent_weights_names_the_cli_step(tmp_path):
    r = run_cli("plan", EXAMPLES / "paper_2d.toml", "--weights", BAD, "--out", tmp_path)
    assert r.returncode == 2
    assert "suggest_repair()" not in r.stderr
    assert f"skyroute weights {BAD} --repair" in " ".join(r.stderr.split())


@pytest.mark.parametrize("command", [None, "plan", "weights", "simulate", "fly", "study", "export", "report", "validate"])
def test_help_shows_flags_as_flags(command):
    r = run_cli(*([command] if command else []), "--help")
    assert r.returncode == 0
    assert "<bool>" not in r.stdout
    assert "--help" in r.stdout


def test_reporting_termination_reports_every_iteration_and_changes_nothing():
    import skyroute
    from skyroute.core.plan import Termination

    s = skyroute.load_scenario(EXAMPLES / "paper_2d.toml")
    problem = skyroute.Problem.build(s, resolution=1.0)
    seen = []
    a = skyroute.plan(s, "aca", seed=3, resolution=1.0, problem=problem,
                      termination=ReportingTermination(max_iterations=6, report=lambda it, n: seen.append((it, n))))
    b = skyroute.plan(s, "aca", seed=3, resolution=1.0, problem=problem, termination=Termination(max_iterations=6))
    assert np.array_equal(a.waypoints, b.waypoints) and a.iterations == b.iterations == 6
    assert [it for it, _ in seen] == list(range(0, 7)) and {n for _, n in seen} == {6}


def test_delayed_status_stays_quiet_on_short_steps():
    from rich.console import Console

    console = Console(file=open("/dev/null", "w"), force_terminal=True)
    with DelayedStatus(console, "x", delay=60.0) as st:
        st.update("y")
    assert st._status is None and st.updates == 1 and st.text == "y"
    with DelayedStatus(console, "x", delay=0.0) as st:
        import time

        for _ in range(100):
            if st._status is not None:
                break
            time.sleep(0.01)
        assert st._status is not None  # a long step shows its spinner
