"""Compiled segment kernels: the NLP's per-segment cost, gradient and Hessian as C, built in the background.

CasADi's virtual machine evaluates the per-segment SX functions (:mod:`.segment`) at 10-25 ns an
instruction; they are most of the function time of an IPOPT iteration. Compiled by the system's C
compiler, they run 3-8 times faster (a 2D Hessian block: 27 us -> 3.4 us, a cost 5.5 us -> 2 us).
Generating and compiling them takes 1-2 s per model structure, so it never holds up a solve: the model
starts on the virtual machine, and when that ``refine`` returns a background process (``python -m
skyroute.refine.kernels``) rebuilds the same segment functions, generates their C and compiles it; the
model switches to the library at the first solve after it appeared (the next ``refine``). The
library is kept on disk under a digest of the structure, the code that builds the functions and the
toolchain, so a later process loads it at once. The process that starts a build does no code
generation itself (it would add 20-30 ms to a first call).

The code is compiled at ``-O1`` without floating-point contraction (``-ffp-contract=off``) or fast-math: it
computes bit for bit what the virtual machine computes (the same operations in the same order, the same
libm), so a refinement's iterates, iteration count and result do not depend on whether or when the switch
happened. ``tests/unit/test_refine_kernels.py`` checks that equality.

IPOPT's CasADi interface differentiates the objective once when a solver is created; the library therefore
also holds the cost's Jacobian (``jac_segment_cost``), through which CasADi differentiates the external.

``SKYROUTE_KERNELS=off`` turns this off (no build is ever started); ``SKYROUTE_KERNELS=at-exit`` starts the
builds when the process exits, the CLI's default: its commands go on after a refinement (figures,
exports) and end before a build could serve them, and a build beside them slowed the quick start by
about 0.4 s on a 2-core host. ``SKYROUTE_CACHE_DIR`` moves the
libraries (default ``$XDG_CACHE_HOME/skyroute`` or ``~/.cache/skyroute``). Without a C compiler on the
``PATH`` (``$CC``, else ``cc``, ``gcc``, ``clang``) the virtual machine is used throughout.
"""

from __future__ import annotations

import atexit
import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

FLAGS = ("-O1", "-ffp-contract=off", "-fno-fast-math", "-fPIC", "-shared")
NAMES = ("segment_cost", "segment_grad", "segment_hess")
_SOURCES = ("segment.py", "ramps.py", "kernels.py")
"""The modules whose code decides the generated C: part of the digest, so an edited one builds anew."""
_BUILDS: dict[str, subprocess.Popen] = {}  # digest -> this process's running build
_QUEUE: dict[str, tuple[Path, dict]] = {}  # digest -> (folder, job) of builds to start (see flush)
_AT_EXIT = False
STALE_S = 600.0
"""A job file older than this (s) belongs to a build that died (a killed process): it holds no one off."""


def enabled() -> bool:
    return os.environ.get("SKYROUTE_KERNELS", "").strip().lower() not in ("0", "off", "no", "false")


def compiler() -> str | None:
    """The C compiler's path, or None (disabled, or none found)."""
    if not enabled():
        return None
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        path = shutil.which(name) if name else None
        if path:
            return path
    return None


def cache_dir() -> Path:
    """Where compiled kernels are kept."""
    root = os.environ.get("SKYROUTE_CACHE_DIR")
    if root:
        return Path(root) / "kernels"
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "skyroute" / "kernels"


def _structure(key) -> dict:
    """What of a ModelKey the segment functions depend on (not N, not the IPOPT options)."""
    d = asdict(key)
    return {k: d[k] for k in ("dim", "slots", "samples", "threats", "hills", "grid")}


def _digest(structure: dict, cc: str) -> str:
    import casadi

    h = hashlib.sha256(json.dumps(structure, sort_keys=True).encode())
    here = Path(__file__).resolve().parent
    for name in _SOURCES:
        h.update((here / name).read_bytes())
    h.update("\n".join([cc, " ".join(FLAGS), casadi.__version__, sys.platform, sys.version]).encode())
    return h.hexdigest()[:24]


class Kernels:
    """The compiled ``cost``, ``grad`` and ``hess`` of one structure's segment functions, once built."""

    def __init__(self, ca, fns, key, cc: str):
        self._ca, self._fns = ca, fns
        structure = _structure(key)
        self.digest = _digest(structure, cc)
        folder = cache_dir()
        self.library = folder / f"{self.digest}.so"
        self._failed = folder / f"{self.digest}.failed"
        if (self.library.exists() or self._failed.exists() or self.digest in _BUILDS or self.digest in _QUEUE
                or self._building_elsewhere(folder)):
            return
        _QUEUE[self.digest] = (folder, {"structure": structure, "cc": cc, "digest": self.digest})

    def _building_elsewhere(self, folder: Path) -> bool:
        """Whether another process's build of this library is under way (its job file is recent): the
        workers of a study all need the same library, and one build serves them all."""
        now = time.time()
        try:
            return any(now - job.stat().st_mtime < STALE_S for job in folder.glob(f"{self.digest}.*.json"))
        except OSError:
            return False

    def pending(self) -> bool:
        """Whether a build of the library is queued or still running (this process's or another's)."""
        proc = _BUILDS.get(self.digest)
        return (self.digest in _QUEUE or (proc is not None and proc.poll() is None)
                or self._building_elsewhere(self.library.parent))

    def ready(self):
        """The segment functions with the compiled ``cost``, ``grad``, ``hess``; None until the library exists."""
        proc = _BUILDS.get(self.digest)
        if proc is not None:
            if proc.poll() is None:
                return None
            del _BUILDS[self.digest]
        if not self.library.exists():
            return None
        ca, lib = self._ca, str(self.library)
        try:
            cost, grad, hess = (ca.external(name, lib) for name in NAMES)
            return replace(self._fns, cost=cost, grad=grad, hess=hess)
        except RuntimeError:  # a library that does not load (truncated, another platform's): do without it
            return None


def start(ca, fns, key) -> Kernels | None:
    """Kernels for the segment functions ``fns`` of ModelKey ``key`` (queued unless cached), or None."""
    cc = compiler()
    return Kernels(ca, fns, key, cc) if cc else None


def flush() -> None:
    """Start the queued builds (at process exit with ``SKYROUTE_KERNELS=at-exit``). ``refine`` calls
    this as it returns: started with the model, a build ran beside the first call on the machine's other
    core and slowed it (2D first calls: median 0.45 -> 0.52 s on a 2-core host), while the first call
    rarely lasts long enough to use it."""
    global _AT_EXIT
    if os.environ.get("SKYROUTE_KERNELS", "").strip().lower() != "at-exit":
        _start_queued()
    elif not _AT_EXIT:
        _AT_EXIT = True
        atexit.register(_start_queued)


def _start_queued() -> None:
    while _QUEUE:
        digest, (folder, spec) = _QUEUE.popitem()
        try:
            folder.mkdir(parents=True, exist_ok=True)
            job = folder / f"{digest}.{os.getpid()}.json"
            job.write_text(json.dumps(spec))
            # Its own session: the build finishes (and the cache fills) even if this process exits first.
            _BUILDS[digest] = subprocess.Popen(
                [sys.executable, "-m", "skyroute.refine.kernels", str(job)], stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        except OSError:  # no writable cache, or no process can start: the virtual machine it is
            pass


def wait(timeout: float = 120.0) -> bool:
    """Start the queued builds and wait for this process's background builds (benchmarks, tests); whether
    all have finished."""
    _start_queued()
    end = time.perf_counter() + timeout
    for proc in list(_BUILDS.values()):
        try:
            proc.wait(max(0.0, end - time.perf_counter()))
        except subprocess.TimeoutExpired:
            return False
    return True


def build(job: Path) -> bool:
    """The background build: the segment functions of the job's structure as C, compiled, moved into place
    (atomically, so a concurrent process never loads half a file), or a marker that they do not compile
    (so no later process retries). Removes the job file and the source last: a job file that exists is a
    build in progress."""
    from types import SimpleNamespace

    import casadi as ca

    from .segment import segment_functions

    spec = json.loads(job.read_text())
    fns = segment_functions(ca, SimpleNamespace(**spec["structure"]))  # all of a ModelKey they read
    folder, digest = job.parent, spec["digest"]
    src, tmp = folder / f"{job.stem}.c", folder / f"{job.stem}.so.tmp"
    ok = False
    try:
        cg = ca.CodeGenerator("skyroute_kernels.c", {"with_header": False})
        cg.add(fns.cost)
        cg.add(fns.cost.jacobian())  # "jac_segment_cost": CasADi differentiates the external through it
        cg.add(fns.grad)
        cg.add(fns.hess)
        src.write_text(cg.dump())
        run = subprocess.run([spec["cc"], *FLAGS, str(src), "-o", str(tmp), "-lm"], stdin=subprocess.DEVNULL,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
        ok = run.returncode == 0 and tmp.exists()
        if ok:
            os.replace(tmp, folder / f"{digest}.so")
        else:
            (folder / f"{digest}.failed").touch()
    finally:
        for leftover in (tmp, src, job):
            leftover.unlink(missing_ok=True)
    return ok


if __name__ == "__main__":
    sys.exit(0 if build(Path(sys.argv[1])) else 1)
