"""Run benchmark suites and regenerate the README's results section from their JSON.

    python -m benchmarks core [--quick]      # one suite -> benchmarks/results/core.json + core.md
    python -m benchmarks all [--quick]       # every suite (README untouched)
    python -m benchmarks readme              # rewrite README.md between the results markers

Figures in the README are generated from the committed JSON, never typed by hand.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent
RESULTS = ROOT / "results"
SUITES = ("cli", "core", "colony", "refine", "local", "online", "studies", "peers", "geo", "fuzz")
BEGIN, END = "<!-- benchmarks:begin -->", "<!-- benchmarks:end -->"
# Tables a suite's README summary shows beside its targets (the rest stay in results/SUITE.md).
SUMMARY_TABLES = {
    "cli": ("fresh-process wall time",),
    "peers": ("target: cost vs OMPL (Paper A weights)", "target: length vs BIT* (length-only weights)",
              "target: ACA vs pmp ACO"),
}


def _environment() -> dict:
    import numpy

    env = {"python": platform.python_version(), "machine": platform.machine(), "numpy": numpy.__version__}
    try:
        import os

        env["cores"] = os.cpu_count()
    except Exception:  # pragma: no cover
        pass
    return env


def reference_workload_s() -> float:
    """Seconds for a fixed pure-Python loop, best of 3: the host's speed at that moment.

    These 2-core machines share their host, and the same loop has run 50% slower from one minute to the
    next; recorded before and after each suite, it says whether a slow figure is the code or the host.
    """
    best = math.inf
    for _ in range(3):
        t0, acc = time.perf_counter(), 0
        for i in range(1_000_000):
            acc += i * i
        best = min(best, time.perf_counter() - t0)
    return round(best, 4)


def to_markdown(name: str, result: dict, *, summary: bool = False) -> str:
    """A markdown rendering: the targets list, then (unless ``summary``) each table of rows."""
    lines = [f"### {name}", ""]
    if result.get("description") and not summary:
        lines += [result["description"], ""]
    targets = result.get("targets") or []
    if targets:
        lines += ["| target | measured | met |", "|---|---|---|"]
        for t in targets:
            lines.append(f"| {t['target']} | {t['measured']} | {'yes' if t['met'] else '**missed**'} |")
        lines.append("")
    tables = result.get("tables") or {}
    if summary:
        tables = {t: tables[t] for t in SUMMARY_TABLES.get(name, ()) if t in tables}
    for title, rows in tables.items():
        if not rows:
            continue
        cols = list(rows[0].keys())
        lines += [f"**{title}**", "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        for r in rows:
            lines.append("| " + " | ".join(_fmt(r.get(c)) for c in cols) + " |")
        lines.append("")
    env = result.get("environment", {})
    if summary:
        lines.append(f"Full tables: [`benchmarks/results/{name}.md`](benchmarks/results/{name}.md). ")
    ref = env.get("reference workload s")
    host = f"; reference workload {ref[0]:.3g} s before, {ref[1]:.3g} s after (larger is a slower host)" if ref else ""
    lines.append(f"_run {result.get('date', '?')}, {result.get('elapsed_s', 0):.0f} s, "
                 f"Python {env.get('python')}, {env.get('cores')} cores, quick={result.get('quick')}{host}_")
    return "\n".join(lines) + "\n"


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return "" if v is None else str(v)


def run_suite(name: str, *, quick: bool = False) -> dict:
    if name not in SUITES:
        raise SystemExit(f"unknown suite {name!r}; choose one of {', '.join(SUITES)} or 'all'")
    module = importlib.import_module(f"benchmarks.suite_{name}")
    before = reference_workload_s()
    t0 = time.perf_counter()
    result = module.run(quick=quick)
    result["elapsed_s"] = time.perf_counter() - t0
    result["quick"] = quick
    result["date"] = time.strftime("%Y-%m-%d")
    result["environment"] = _environment() | {"reference workload s": [before, reference_workload_s()]}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{name}.json").write_text(json.dumps(result, indent=2, default=_default))
    (RESULTS / f"{name}.md").write_text(to_markdown(name, result))
    sys.stdout.write(to_markdown(name, result))
    return result


def _default(x):
    import numpy as np

    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return str(x)


def update_readme(readme: Path = ROOT.parent / "README.md") -> None:
    """Replace the README's results section with the markdown of every committed suite JSON."""
    parts = []
    for name in SUITES:
        path = RESULTS / f"{name}.json"
        if path.is_file():
            parts.append(to_markdown(name, json.loads(path.read_text()), summary=True))
    text = readme.read_text()
    if BEGIN not in text or END not in text:
        raise SystemExit(f"README.md lacks the markers {BEGIN} ... {END}")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    body = "\n".join(parts) if parts else "_no benchmark results committed yet_\n"
    readme.write_text(f"{head}{BEGIN}\n{body}{END}{tail}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("suite", help=f"one of {', '.join(SUITES)}, 'all' or 'readme'")
    ap.add_argument("--quick", action="store_true", help="small budgets (smoke run)")
    args = ap.parse_args(argv)
    if args.suite == "readme":
        update_readme()
        return
    names = SUITES if args.suite == "all" else (args.suite,)
    for name in names:
        if args.suite == "all" and not (ROOT / f"suite_{name}.py").is_file():
            continue
        run_suite(name, quick=args.quick)
    # The README is regenerated only on request (`readme`), so a quick or partial run never lands there by accident.


if __name__ == "__main__":
    main()
