"""Compiled segment kernels: the NLP's per-segment gradient and Hessian blocks as C, built in the background.

CasADi's virtual machine evaluates the per-segment SX functions (:mod:`.segment`) at 10-25 ns an
instruction; they are most of the function time of an IPOPT iteration. Compiled by the system's C
compiler, the gradient and Hessian blocks run 4-8 times faster (a 2D Hessian block: 27 us -> 3.4 us).
A compile takes about a second of ``cc`` per model structure, so it never holds up a solve: the model
starts on the virtual machine, the compiler runs as a background process, and the model switches to the
library at the first solve after it appeared (a later corridor round, or the next ``refine``). Libraries
are kept on disk, named by a hash of their source, so a later process loads one at once.

The code is compiled at ``-O1`` without floating-point contraction (``-ffp-contract=off``) or fast-math: it
computes bit for bit what the virtual machine computes (the same operations in the same order, the same
libm), so a refinement's iterates, iteration count and result do not depend on whether or when the switch
happened. ``tests/unit/test_refine_kernels.py`` checks that equality on every model structure it builds.

The objective's value stays on the virtual machine: IPOPT's CasADi interface differentiates it once when a
solver is created, which an external function cannot be.

``SKYROUTE_KERNELS=off`` turns this off (no compiler is ever started); ``SKYROUTE_CACHE_DIR`` moves the
libraries (default ``$XDG_CACHE_HOME/skyroute`` or ``~/.cache/skyroute``). Without a C compiler on the
``PATH`` (``$CC``, else ``cc``, ``gcc``, ``clang``) the virtual machine is used throughout.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

FLAGS = ("-O1", "-ffp-contract=off", "-fno-fast-math", "-fPIC", "-shared")
_BUILDS: dict[str, subprocess.Popen] = {}  # digest -> this process's running compile
_FINISH = (
    "import os, subprocess, sys\n"
    "cmd, tmp, lib, src, failed = sys.argv[1:-4], *sys.argv[-4:]\n"
    "ok = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode == 0\n"
    "os.replace(tmp, lib) if ok else open(failed, 'w').close()\n"
    "os.path.exists(src) and os.remove(src)\n"
)
"""The background job: compile, then move the library into place (atomic, so a concurrent process never
loads half a file) or leave a marker that this source does not compile (no retry on every run). It runs in
its own session, so it finishes (and the cache fills) even when the process that started it exits first."""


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


class Kernels:
    """The compiled ``grad`` and ``hess`` of one structure's segment functions, once their library exists."""

    def __init__(self, ca, fns, cc: str):
        self._ca, self._fns = ca, fns
        cg = ca.CodeGenerator("skyroute_kernels.c", {"with_header": False})
        cg.add(fns.grad)
        cg.add(fns.hess)
        source = cg.dump()
        tag = "\n".join([source, cc, " ".join(FLAGS), ca.__version__, sys.platform])
        self.digest = hashlib.sha256(tag.encode()).hexdigest()[:24]
        folder = cache_dir()
        self.library = folder / f"{self.digest}.so"
        self._failed = folder / f"{self.digest}.failed"
        if self.library.exists() or self._failed.exists() or self.digest in _BUILDS:
            return
        try:
            folder.mkdir(parents=True, exist_ok=True)
            src = folder / f"{self.digest}.{os.getpid()}.c"
            tmp = folder / f"{self.digest}.{os.getpid()}.so.tmp"
            src.write_text(source)
            cmd = [cc, *FLAGS, str(src), "-o", str(tmp), "-lm"]
            _BUILDS[self.digest] = subprocess.Popen(
                [sys.executable, "-c", _FINISH, *cmd, str(tmp), str(self.library), str(src), str(self._failed)],
                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        except OSError:  # no writable cache, or the compiler cannot start: the virtual machine it is
            pass

    def pending(self) -> bool:
        """Whether this process's compile of the library is still running."""
        proc = _BUILDS.get(self.digest)
        return proc is not None and proc.poll() is None

    def ready(self):
        """The segment functions with the compiled ``grad`` and ``hess``, if the library is there; else None."""
        proc = _BUILDS.get(self.digest)
        if proc is not None:
            if proc.poll() is None:
                return None
            del _BUILDS[self.digest]
        if not self.library.exists():
            return None
        from dataclasses import replace

        ca, lib = self._ca, str(self.library)
        try:
            return replace(self._fns, grad=ca.external(self._fns.grad.name(), lib),
                           hess=ca.external(self._fns.hess.name(), lib))
        except RuntimeError:  # a library that does not load (another platform's, truncated): do without it
            return None


def start(ca, fns) -> Kernels | None:
    """Kernels for ``fns`` (SegmentFunctions), their compile started unless cached; None if disabled."""
    cc = compiler()
    return Kernels(ca, fns, cc) if cc else None


def wait(timeout: float = 60.0) -> bool:
    """Wait for this process's background compiles (benchmarks, tests); whether all have finished."""
    end = time.perf_counter() + timeout
    for proc in list(_BUILDS.values()):
        try:
            proc.wait(max(0.0, end - time.perf_counter()))
        except subprocess.TimeoutExpired:
            return False
    return True
