"""The ``skyroute`` command line (typer + rich).

Exit codes: 0 success, 1 the run completed but found no usable path, 2 bad input (one line on stderr
naming the file, the field and the fix), 3 an internal error (one line; ``SKYROUTE_DEBUG=1`` for the
traceback), 4 a study completed but some of its runs raised (status ERROR in their rows; runs that
merely found no path do not count).
"""

from __future__ import annotations

import os
import sys

import typer

from .cli_tools import FlagsGroup
from .commands import flight, mission, planning, studies
from .commands.common import EXIT_BAD_INPUT, EXIT_INTERNAL, err_console
from .errors import SkyrouteError

app = typer.Typer(cls=FlagsGroup, add_completion=False, no_args_is_help=True,
                  help="UAV path planning that plans, then refines.")
# Registered in the order ``skyroute --help`` lists them.
app.command()(planning.validate)
app.command()(planning.plan)
app.command("weights")(studies.weights_cmd)
app.command()(flight.simulate)
app.command()(flight.fly)
app.command()(studies.study)
app.command()(mission.export)
app.command("import")(mission.import_mission)
app.command()(studies.report)
app.command()(studies.bench)


def _print_error(message: str) -> None:
    """One line of at most ~300 characters on stderr, whatever the input put into the message."""
    from .limits import one_line

    err_console.print(one_line(message), markup=False, overflow="ignore", crop=False)


def main() -> None:
    """Entry point: turns library errors into one line and an exit code, never a traceback."""
    import warnings

    # One line per warning ("warning: <message>"), like the errors, not Python's two-line format.
    warnings.formatwarning = lambda message, *args, **kwargs: f"warning: {message}\n"
    # Refinement's kernel builds start as the command ends, not beside its figures (refine/kernels.py).
    os.environ.setdefault("SKYROUTE_KERNELS", "at-exit")
    try:
        rc = app(standalone_mode=False)
        # Click returns the code of a typer.Exit raised inside a command instead of raising it.
        sys.exit(rc if isinstance(rc, int) else 0)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except SkyrouteError as exc:
        _print_error(f"error: {exc}")
        sys.exit(EXIT_BAD_INPUT)
    except (OSError, UnicodeError) as exc:  # a file the user named: unreadable, a folder, not text, disk full
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        _print_error(f"error: {where}{getattr(exc, 'strerror', None) or exc}")
        sys.exit(EXIT_BAD_INPUT)
    except MemoryError:
        _print_error("error: out of memory; use a coarser --resolution or a smaller world (see skyroute.limits)")
        sys.exit(EXIT_BAD_INPUT)
    except (KeyboardInterrupt, EOFError):
        err_console.print("interrupted", markup=False)
        sys.exit(130)
    except Exception as exc:  # click usage errors and the unexpected
        # typer vendors its own click: recognise its usage errors by interface, not by class.
        if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):
            hint = ""
            ctx = getattr(exc, "ctx", None)
            if ctx is not None:
                hint = f" (see `{ctx.command_path} --help`)"
            _print_error(f"error: {exc.format_message()}{hint}")
            sys.exit(EXIT_BAD_INPUT)
        if type(exc).__name__ == "Abort":
            sys.exit(130)
        if os.environ.get("SKYROUTE_DEBUG"):
            raise
        msg = str(exc).splitlines()[0] if str(exc) else ""
        _print_error(f"internal error: {type(exc).__name__}: {msg[:200]} (set SKYROUTE_DEBUG=1 for the traceback)")
        sys.exit(EXIT_INTERNAL)


if __name__ == "__main__":  # pragma: no cover
    main()
