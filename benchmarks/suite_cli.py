"""The CLI as a user meets it: wall time of fresh ``skyroute`` processes on the example worlds, imports,
lattice, colony, refinement, verification, export and figures included.

Each command runs ``REPEATS`` times in a new process (median and first run reported); ``python -c
"import skyroute"`` runs beside them as the baseline of the same minutes, so a slow host shows in the
ratio column rather than in the code's figures. Every run gets an empty kernel cache
(``SKYROUTE_CACHE_DIR``), as on a new machine: refinement's compiled kernels are then built in the
background and rarely ready within the run (the next command starts only once that compile finished,
so it never competes for the CPU). The quick start runs once more with the kernels cached (a returning
user).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
REPEATS = 3
WORLDS = ("paper_2d", "shapes_2d", "paper_3d", "shapes_3d")


def _skyroute(*args: str) -> list[str]:
    return [sys.executable, "-m", "skyroute.cli", *args]


def _commands(out: Path) -> list[tuple[str, list[str]]]:
    cmds = [("import skyroute (baseline)", [sys.executable, "-c", "import skyroute"]),
            ("validate paper_2d", _skyroute("validate", "examples/paper_2d.toml"))]
    for w in WORLDS:
        cmds.append((f"plan {w} (aca)", _skyroute("plan", f"examples/{w}.toml", "--planner", "aca", "--out", str(out))))
        cmds.append((f"plan {w} (aca) --refine", _skyroute("plan", f"examples/{w}.toml", "--planner", "aca", "--refine",
                                                           "--out", str(out))))
    quick = _skyroute("plan", "examples/paper_2d.toml", "--planner", "aca", "--refine", "--plot", "--out", str(out))
    cmds.append(("quick start: plan paper_2d (aca) --refine --plot", quick))
    cmds.append((CACHED, quick))
    return cmds


CACHED = "quick start, kernels cached"


def _wall(cmd: list[str], cache: Path) -> tuple[float, int]:
    env = {**os.environ, "SKYROUTE_CACHE_DIR": str(cache)}
    env.pop("SKYROUTE_KERNELS", None)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False, env=env)
    elapsed = time.perf_counter() - t0
    end = time.perf_counter() + 120.0
    while list((cache / "kernels").glob("*.json")) and time.perf_counter() < end:  # a kernel build still running
        time.sleep(0.05)
    return elapsed, proc.returncode


def run(quick: bool = False) -> dict:
    repeats = 1 if quick else REPEATS
    out = Path(tempfile.mkdtemp(prefix="skyroute-cli-"))
    try:
        cmds = _commands(out)
        times: dict[str, list[float]] = {name: [] for name, _ in cmds}
        codes: dict[str, set[int]] = {name: set() for name, _ in cmds}
        warm = out / "warm-cache"
        _wall(cmds[-1][1], warm)  # fills the cache the "kernels cached" runs read
        for _ in range(repeats):  # interleaved, so a slow minute of the host touches every command alike
            for name, cmd in cmds:
                cold = Path(tempfile.mkdtemp(prefix="skyroute-kernels-"))
                t, rc = _wall(cmd, warm if name == CACHED else cold)
                shutil.rmtree(cold, ignore_errors=True)
                times[name].append(t)
                codes[name].add(rc)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    base = float(np.median(times[cmds[0][0]]))
    rows = [{"command": name, "median s": round(float(np.median(times[name])), 3), "first s": round(times[name][0], 3),
             "runs": len(times[name]), "x import": round(float(np.median(times[name])) / base, 2),
             "exit codes": ",".join(str(c) for c in sorted(codes[name]))} for name, _ in cmds]
    ok = all(r["exit codes"] == "0" for r in rows)
    targets = [{"target": "every command exits 0", "measured": "all 0" if ok else "see table", "met": ok}]
    return {"description": __doc__.strip().split("\n\n")[0].replace("\n", " "), "targets": targets,
            "tables": {"fresh-process wall time": rows}}
