"""The report notebooks execute top to bottom on small budgets; their cells assert the key claims."""

from __future__ import annotations

import sys

import pytest
from conftest import ROOT

sys.path.insert(0, str(ROOT / "notebooks"))

from build import NOTEBOOKS, execute  # noqa: E402


# Executing a notebook costs 30-85 s on 2 cores; the default run stays short and `-m slow` runs them.
@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(NOTEBOOKS))
def test_notebook_executes(name, tmp_path, monkeypatch):
    monkeypatch.setenv("SKYROUTE_QUICK", "1")
    monkeypatch.setenv("SKYROUTE_NB_OUT", str(tmp_path))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = execute(ROOT / "notebooks" / name, cwd=ROOT / "notebooks", timeout=600)
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
    assert images, "every notebook shows at least one figure"
    assert any(p.suffix == ".png" for p in tmp_path.iterdir())
