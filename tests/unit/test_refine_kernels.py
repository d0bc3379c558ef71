"""Compiled segment kernels (:mod:`skyroute.refine.kernels`): bit for bit the virtual machine's values.

The model switches from CasADi's virtual machine to the compiled gradient and Hessian blocks whenever
their library appears, so a refinement's result may only be independent of that moment if both compute
exactly the same numbers. These tests need a C compiler; without one the library never uses kernels.
The rest of the suite runs with ``SKYROUTE_KERNELS=off`` (conftest), which by this equality is the same
computation.
"""

from __future__ import annotations

import importlib
from collections import OrderedDict

import numpy as np
import pytest
from conftest import EXAMPLES

ca = pytest.importorskip("casadi")

import skyroute  # noqa: E402
from skyroute.refine import kernels  # noqa: E402
from skyroute.refine.model import ModelKey, RefineNLP  # noqa: E402
from skyroute.refine.segment import segment_functions  # noqa: E402

model_module = importlib.import_module("skyroute.refine.model")

GRID = ((0.0, 10.0, 20.0), (0.0, 10.0), ((1.0, 2.0, 3.0), (4.0, 5.0, 6.0)))
KEYS = [
    ModelKey(2, 7, 3, 3, 1, 0, None, ()),  # 2D with a threat
    ModelKey(3, 6, 2, 3, 2, 2, None, ()),  # 3D over Gaussian hills
    ModelKey(3, 6, 2, 3, 0, 0, GRID, ()),  # 3D over a heightmap
]


@pytest.fixture
def enabled(tmp_path, monkeypatch):
    monkeypatch.setenv("SKYROUTE_KERNELS", "on")
    monkeypatch.setenv("SKYROUTE_CACHE_DIR", str(tmp_path))
    if kernels.compiler() is None:
        pytest.skip("no C compiler on the PATH: the virtual machine is used throughout")
    monkeypatch.setattr(model_module, "_CACHE", OrderedDict())  # models built here, not earlier in the session
    return tmp_path


@pytest.mark.parametrize("key", KEYS, ids=["2d-threat", "3d-hills", "3d-heightmap"])
def test_compiled_blocks_equal_the_virtual_machine_bit_for_bit(key, enabled):
    fns = segment_functions(ca, key)
    k = kernels.start(ca, fns, key)
    assert k is not None and kernels.wait(120.0)
    compiled = k.ready()
    assert compiled is not None and (enabled / "kernels" / f"{k.digest}.so").exists()
    assert not [p for p in (enabled / "kernels").iterdir() if p.suffix != ".so"]  # job and source removed
    rng = np.random.default_rng(5)
    for name in ("cost", "grad", "hess"):
        vm, cc = getattr(fns, name), getattr(compiled, name)
        for _ in range(20):
            args = [rng.normal(scale=rng.choice([0.1, 1.0, 30.0]), size=vm.size_in(i)) for i in range(vm.n_in())]
            args[5] = np.abs(args[5]) + 0.1  # the common parameters: scale, weights, widths > 0
            for a, b in zip(vm.call(args), cc.call(args), strict=True):
                a, b = np.asarray(a.full()), np.asarray(b.full())
                assert np.array_equal(a, b, equal_nan=True), np.max(np.abs(a - b))


def test_a_model_switches_to_the_library_and_its_solves_do_not_change(enabled):
    plan = skyroute.plan(skyroute.load_scenario(EXAMPLES / "paper_2d.toml"))
    first = skyroute.refine(plan)  # the compile runs in the background meanwhile
    assert kernels.wait(120.0)
    model = next(iter(model_module._CACHE.values()))
    again = skyroute.refine(plan)
    assert model.compiled  # switched at the first solve after the library appeared
    assert again.report.iterations == first.report.iterations
    assert np.array_equal(again.waypoints, first.waypoints)
    # and a new process (here: a new model) loads the library at once, without compiling
    model_module._CACHE.clear()
    third = skyroute.refine(plan)
    assert next(iter(model_module._CACHE.values())).compiled and not kernels._BUILDS
    assert np.array_equal(third.waypoints, first.waypoints)


def test_without_kernels_nothing_is_compiled_or_written(tmp_path, monkeypatch):
    monkeypatch.setenv("SKYROUTE_KERNELS", "off")
    monkeypatch.setenv("SKYROUTE_CACHE_DIR", str(tmp_path))
    assert kernels.compiler() is None
    assert kernels.start(ca, segment_functions(ca, KEYS[0]), KEYS[0]) is None
    assert not RefineNLP(KEYS[0]).compiled and not any(tmp_path.iterdir())


def test_a_compiler_that_fails_leaves_a_marker_and_the_virtual_machine(enabled, monkeypatch):
    monkeypatch.setenv("CC", "false")  # runs, exits 1
    fns = segment_functions(ca, KEYS[0])
    k = kernels.start(ca, fns, KEYS[0])
    assert kernels.wait(60.0) and k.ready() is None and not k.pending()
    assert (enabled / "kernels" / f"{k.digest}.failed").exists()
    model = RefineNLP(KEYS[0])
    model._switch_if_compiled()
    assert not model.compiled and model._kernels is None  # stops asking


def test_a_build_under_way_in_another_process_is_waited_for_not_repeated(enabled):
    digest = kernels._digest(kernels._structure(KEYS[0]), kernels.compiler())
    folder = enabled / "kernels"
    folder.mkdir(parents=True, exist_ok=True)
    job = folder / f"{digest}.99999.json"  # another process's build, just started
    job.write_text("{}")
    k = kernels.start(ca, segment_functions(ca, KEYS[0]), KEYS[0])
    assert k.digest == digest and digest not in kernels._BUILDS and k.pending() and k.ready() is None
    job.unlink()  # that build ended without a library: nothing is pending any more
    assert not k.pending()


def test_the_cli_starts_its_build_as_it_exits(enabled):
    import os
    import subprocess
    import sys
    import time

    env = {k: v for k, v in os.environ.items() if k != "SKYROUTE_KERNELS"}
    cmd = [sys.executable, "-m", "skyroute.cli", "plan", str(EXAMPLES / "paper_2d.toml"), "--refine",
           "--out", str(enabled / "out")]
    assert subprocess.run(cmd, env=env, capture_output=True).returncode == 0
    folder = enabled / "kernels"
    end = time.time() + 120
    while not list(folder.glob("*.so")) and time.time() < end:
        time.sleep(0.1)
    assert len(list(folder.glob("*.so"))) == 1 and not list(folder.glob("*.json"))
