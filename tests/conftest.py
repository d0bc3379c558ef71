"""Shared paths, helpers and fixtures of the test suite, and its hypothesis profiles.

Test modules import the constants and helpers with ``from conftest import EXAMPLES, example``: pytest
puts this folder on ``sys.path`` (rootdir-relative "prepend" imports, no ``__init__.py`` in the tree)
and registers this module as ``conftest``, so the import reuses it rather than loading a second copy.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from skyroute.core.plan import Termination

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
BUDGET = Termination(max_iterations=12)  # small: neither the planner contract nor the colony tests need converged colonies

# "default" keeps the plain `python -m pytest` run short; "thorough" (HYPOTHESIS_PROFILE=thorough) is the
# long search. Tests that set their own max_examples keep it under either profile: those whose examples
# are expensive (a plan or a refinement each) or whose count is what the test states.
settings.register_profile("default", max_examples=25, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("thorough", max_examples=500, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))
# Refinement's compiled kernels compute bit for bit what CasADi's virtual machine computes
# (tests/unit/test_refine_kernels.py); the rest of the suite runs on the virtual machine, so that it
# neither starts a compiler in the background per model structure nor writes to the user's cache.
os.environ.setdefault("SKYROUTE_KERNELS", "off")


def example(name: str):
    """The example scenario ``examples/<name>.toml``."""
    from skyroute.io import load_scenario

    return load_scenario(EXAMPLES / f"{name}.toml")


def write(folder: Path, text: str, name: str) -> Path:
    """Write ``text`` to ``folder / name`` (a scenario, study or judgments file) and return the path."""
    path = folder / name
    path.write_text(text)
    return path


def run_cli(*args, cwd: Path | str | None = None, env: dict | None = None) -> subprocess.CompletedProcess:
    """``skyroute ARGS`` through the real entry point (``skyroute.cli.main``), exit code and both streams.

    In this process rather than a child: a fresh interpreter spends about a second importing skyroute,
    which over the suite's ~60 CLI calls was a large share of the default run. What a child would start with is
    restored around the call: the working folder, the environment and limits (``--max-*`` options set
    both), Python's default warning filters and plain ``showwarning`` (pytest records warnings, a child
    prints them on stderr, which the tests read). Signals, memory caps and import side effects still
    need a real child process; those tests start one themselves.
    """
    from skyroute import limits
    from skyroute.cli import main

    argv = [str(a) for a in args]
    out, err = io.StringIO(), io.StringIO()
    saved_argv, saved_cwd, saved_env = sys.argv, os.getcwd(), dict(os.environ)
    saved_limits, saved_format = dict(limits.LIMITS), warnings.formatwarning
    code = 0
    try:
        sys.argv = ["skyroute", *argv]
        os.environ.update(env or {})
        if cwd is not None:
            os.chdir(cwd)
        with warnings.catch_warnings(), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            warnings.resetwarnings()
            for action, category in (("ignore", DeprecationWarning), ("ignore", PendingDeprecationWarning),
                                     ("ignore", ImportWarning), ("ignore", ResourceWarning)):
                warnings.simplefilter(action, category)
            warnings.showwarning = lambda message, category, filename, lineno, file=None, line=None: \
                sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))
            try:
                main()
            except SystemExit as exc:
                if isinstance(exc.code, str):  # sys.exit("message"): printed, exit status 1
                    err.write(exc.code + "\n")
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    finally:
        sys.argv = saved_argv
        os.chdir(saved_cwd)
        os.environ.clear()
        os.environ.update(saved_env)
        limits.LIMITS.clear()
        limits.LIMITS.update(saved_limits)
        warnings.formatwarning = saved_format
    return subprocess.CompletedProcess(["skyroute", *argv], code, out.getvalue(), err.getvalue())


def plan_with(name: str, problem, seed: int = 0, termination=BUDGET):
    """The plan of the registered planner ``name`` on ``problem``, by default on the short colony budget."""
    from skyroute.core.planners import make_planner

    return make_planner(name).plan(problem, termination=termination, seed=seed)


def unclipped_objective(cost, paths):
    """``total + penalty`` of each path (n_i, dim) without capping saturated terms: what the lattice
    search adds up edge by edge, i.e. ``cost.objective(p, clip=False)`` for all paths in one batch."""
    raw, attack, violations = cost.raw_batch(paths)
    _, _, total, penalty = cost.combine(raw, attack, violations, clip=False)
    return total + penalty


@pytest.fixture(scope="module")
def paper_2d():
    """The paper_2d example as a Problem on its 1 m lattice, built once per module (planners cache on it)."""
    from skyroute.core.problem import Problem

    return Problem.build(example("paper_2d"), resolution=1.0)
