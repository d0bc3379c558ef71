"""What every command shares: the consoles, the exit codes, the one-line failure, output folders and limits."""

from __future__ import annotations

import os
from pathlib import Path

import typer
from rich.console import Console

out_console = Console()
err_console = Console(stderr=True, highlight=False, soft_wrap=True)

EXIT_OK, EXIT_NO_PATH, EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_RUN_ERRORS = 0, 1, 2, 3, 4


def fail(message: str, code: int = EXIT_BAD_INPUT) -> None:
    from ..limits import one_line

    err_console.print(one_line(f"error: {message}"), markup=False)
    raise typer.Exit(code)


def save_json(path: Path, data: dict) -> None:
    from ..encoding import write_json

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json(path, data)
    except OSError as exc:
        fail(f"--out: cannot write {path}: {exc.strerror or exc}")


def check_out(out: Path, option: str = "--out") -> None:
    """Before any work: ``out`` is (or can be made) a writable folder with room for a small file."""
    if out.exists() and not out.is_dir():
        fail(f"{option}: {out} exists and is not a folder; give a folder name")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".skyroute-write-test-{os.getpid()}"
        with open(probe, "wb") as f:
            f.write(b"\0" * 4096)
            f.flush()
            os.fsync(f.fileno())
        probe.unlink()
    except OSError as exc:
        fail(f"{option}: cannot write to {out}: {exc.strerror or exc}; give a writable folder")


def shown(text: str, width: int = 80) -> str:
    """A user-given name for rich output: one line, cut, with markup escaped (``[bold]`` in a name is text)."""
    from rich.markup import escape

    from ..limits import one_line

    return escape(one_line(str(text), width))


def set_limits(max_lattice_points: int | None, allow_outside_paths: bool) -> None:
    from .. import limits
    from ..core.meshio import allow_outside_paths as allow

    limits.override("lattice_points", max_lattice_points)
    if allow_outside_paths:
        allow(True)


MAX_POINTS_HELP = "largest lattice (grid points; default 5,000,000 and a 4 GB memory estimate), see skyroute.limits"
OUTSIDE_HELP = "let mesh files lie outside the scenario's folder"
