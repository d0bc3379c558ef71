"""Shared paths, helpers and fixtures of the test suite, and its hypothesis profiles.

Test modules import the constants and helpers with ``from conftest import EXAMPLES, example``: pytest
puts this folder on ``sys.path`` (rootdir-relative "prepend" imports, no ``__init__.py`` in the tree)
and registers this module as ``conftest``, so the import reuses it rather than loading a second copy.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"

# "default" keeps the plain `python -m pytest` run short; "thorough" (HYPOTHESIS_PROFILE=thorough) is the
# long search. Tests that set their own max_examples keep it under either profile: they are the ones
# whose examples are expensive (a plan or a refinement each).
settings.register_profile("default", max_examples=25, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("thorough", max_examples=500, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


def example(name: str):
    """The example scenario ``examples/<name>.toml``."""
    from skyroute.io import load_scenario

    return load_scenario(EXAMPLES / f"{name}.toml")


def write(folder: Path, text: str, name: str) -> Path:
    """Write ``text`` to ``folder / name`` (a scenario, study or judgments file) and return the path."""
    path = folder / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def paper_2d():
    """The paper_2d example as a Problem on its 1 m lattice, built once per module (planners cache on it)."""
    from skyroute.core.problem import Problem

    return Problem.build(example("paper_2d"), resolution=1.0)
