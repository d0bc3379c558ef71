"""Pieces of the command line that are not commands: progress display on long steps, and the repair
of inconsistent AHP judgments as text a user can paste or apply (``skyroute weights FILE --repair``)."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

from typer.core import TyperGroup

from .core.plan import Termination

# ---------------------------------------------------------------------------------------------
# Help.


def _flags_as_flags(params) -> None:
    # typer 0.2x shows "<bool>" after on/off flags; a flag takes no value, so it gets no type column.
    for p in params:
        if getattr(p, "is_flag", False) and p.metavar is None:
            p.metavar = ""


class FlagsGroup(TyperGroup):
    """The command group; its commands' help shows flags without a value type."""

    def get_params(self, ctx):
        params = super().get_params(ctx)
        _flags_as_flags(params)
        return params

    def get_command(self, ctx, name):
        cmd = super().get_command(ctx, name)
        if cmd is not None:
            _flags_as_flags(cmd.get_params(ctx))
        return cmd


# ---------------------------------------------------------------------------------------------
# Progress.


class DelayedStatus:
    """A rich spinner on ``console`` that appears only once a step has run ``delay`` s (short steps stay
    quiet); ``update(text)`` changes its line. A context manager; thread-safe."""

    def __init__(self, console, text: str, delay: float = 1.0):
        self.console, self.text, self.delay = console, text, delay
        self._status = None
        self._lock = threading.Lock()
        self._timer: threading.Timer | None = None
        self._closed = False
        self.updates = 0

    def __enter__(self) -> DelayedStatus:
        self._timer = threading.Timer(self.delay, self._show)
        self._timer.daemon = True
        self._timer.start()
        return self

    def _show(self) -> None:
        with self._lock:
            if self._closed or self._status is not None:
                return
            self._status = self.console.status(self.text)
            self._status.start()

    def update(self, text: str) -> None:
        with self._lock:
            self.text = text
            self.updates += 1
            if self._status is not None:
                self._status.update(text)

    def __exit__(self, *exc) -> None:
        with self._lock:
            self._closed = True
            if self._timer is not None:
                self._timer.cancel()
            if self._status is not None:
                self._status.stop()


@dataclass(frozen=True)
class ReportingTermination(Termination):
    """A :class:`Termination` that also reports each check to ``report(iteration, limit)``: the colony
    loops consult their termination once per iteration, so this shows their progress without a hook
    inside the planners. ``restart`` keeps the reporter."""

    report: object = field(default=None, repr=False, compare=False)
    _last: list = field(default_factory=lambda: [time.perf_counter(), -1], repr=False, compare=False)

    def restart(self) -> ReportingTermination:
        return ReportingTermination(self.max_iterations, self.stall_iterations, self.time_limit_s, report=self.report)

    def done(self, iteration: int, stall: int = 0) -> bool:
        if self.report is not None and iteration != self._last[1]:
            self._last[1] = iteration
            self.report(iteration, self.max_iterations)
        return super().done(iteration, stall)


# ---------------------------------------------------------------------------------------------
# Judgment repairs as text.


def judgment_text(value: float) -> str:
    """A judgment on the 1-9 scale as a file would hold it: ``4``, ``"1/5"``, or a decimal."""
    v = float(value)
    if v >= 1:
        return f"{round(v)}" if abs(v - round(v)) < 1e-9 else f"{v:.4g}"
    inv = 1.0 / v
    if abs(inv - round(inv)) < 1e-9:
        return f'"1/{round(inv)}"'
    frac = Fraction(v).limit_denominator(9)
    return f'"{frac.numerator}/{frac.denominator}"' if abs(float(frac) - v) < 1e-9 else f"{v:.4g}"


def repair_rows(repair) -> list[tuple[str, str, str, str]]:
    """``(expert, pair, current, suggested)`` per suggested change (expert "" for a single matrix)."""
    return [(c.expert or "", f"{c.i}/{c.j}", judgment_text(c.old).strip('"'), judgment_text(c.new).strip('"'))
            for c in repair]


def repair_snippet(repair) -> str:
    """The changes as lines to paste into the judgments file, grouped under the table each belongs to."""
    lines: list[str] = []
    current = object()
    for c in repair:
        if c.expert != current:
            current = c.expert
            lines.append("[judgments]" if c.expert is None else f"# in the [[experts]] table with name = {c.expert!r}:\n[experts.judgments]")
        lines.append(f'"{c.i}/{c.j}" = {judgment_text(c.new)}   # was {judgment_text(c.old)}')
    return "\n".join(lines)


def repaired_path(source: Path) -> Path:
    """Where ``--repair`` writes the revised judgments: beside the file, ``NAME.repaired.toml``."""
    source = Path(source)
    return source.with_name(source.stem + ".repaired.toml")


def write_repaired(source: Path, report, out: Path | None = None) -> Path:
    """Write the judgments of ``source`` with ``report.repair`` applied, as a judgments file (TOML).

    Judgments are written in the upper-triangle form (``[judgments]``, one key per pair), whatever the
    source's form; a group keeps its experts, names, weights and aggregation.
    """
    import tomli_w

    from .weights.judgment_file import load_judgments

    js = load_judgments(source)
    changes: dict[str | None, list] = {}
    for c in report.repair:
        changes.setdefault(c.expert, []).append(c)

    def revised(matrix, expert):
        for c in changes.get(expert, []):
            matrix = matrix.with_judgment(c.i, c.j, c.new)
        return {k: _toml_number(v) for k, v in matrix.upper_triangle().items()}

    doc: dict = {"criteria": list(js.criteria)}
    if js.group and None not in changes:
        doc["aggregation"] = js.aggregation
        doc["experts"] = [{"name": e.name, "weight": e.weight, "judgments": revised(e.matrix, e.name)} for e in js.experts]
    else:  # a single matrix, or a group whose aggregate only can be repaired
        doc["judgments"] = revised(js.matrix, None)
    head = "".join(f"# {c.expert + ': ' if c.expert else ''}{c.i}/{c.j} {judgment_text(c.old)} -> {judgment_text(c.new)}\n"
                   for c in report.repair)
    path = Path(out) if out is not None else repaired_path(source)
    path.write_text(f"# {Path(source).name} repaired by `skyroute weights --repair`:\n{head}\n" + tomli_w.dumps(doc))
    return path


def _toml_number(v: float):
    text = judgment_text(v)
    return text.strip('"') if text.startswith('"') else (int(text) if text.isdigit() else float(text))


def print_repair(console, file, report) -> None:
    """Print why inconsistent judgments stop, the suggested repair as a table and as lines to paste, and
    the command that applies it."""
    from rich.table import Table

    console.print(f"error: {file}: judgments are inconsistent (lambda_max {report.lambda_max:.4f}, CI {report.ci:.4f}, "
                      f"CR {report.cr:.3f} >= 0.1); no weights printed", markup=False)
    if report.repair:
        rows = repair_rows(report.repair)
        group = any(r[0] for r in rows)
        table = Table(title="suggested repair" + (f" (CR -> {report.repaired_cr:.3f})" if report.repaired_cr is not None else ""))
        for col in ("expert", "judgment", "current", "suggested")[0 if group else 1:]:
            table.add_column(col, justify="right" if col in ("current", "suggested") else "left")
        for row in rows:
            table.add_row(*(row if group else row[1:]))
        console.print(table)
        console.print("paste into the judgments file:", markup=False)
        console.print(repair_snippet(report.repair), markup=False, highlight=False)
    console.print(f"or apply it: skyroute weights {file} --repair   (or --accept-inconsistent to use the weights as they are)",
                      markup=False)


# ---------------------------------------------------------------------------------------------
# 3D results.


def write_3d_views(scenario, out: Path, *, plan, trajectory=None, flown=None, tracks_until=None) -> None:
    """A 3D result's side view (``side.png``, of the trajectory, else the flown path, else the plan) and
    interactive view (``view3d.html``)."""
    from .viz.side import plot_side
    from .viz.view3d import write_view

    route = next(w for w in (trajectory, flown, plan) if w is not None)
    what = "trajectory" if trajectory is not None else ("flown route" if flown is not None else "plan")
    plot_side(scenario, route, Path(out) / "side.png", title=f"{scenario.name}: {what}, side view")
    write_view(scenario, Path(out) / "view3d.html", plan=plan, trajectory=trajectory, flown=flown, tracks_until=tracks_until)
