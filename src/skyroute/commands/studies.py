"""``skyroute weights``, ``study``, ``report`` and ``bench``: judgments, studies of many runs, reports."""

from __future__ import annotations

import sys
from pathlib import Path

import typer
from rich.table import Table

from .common import (
    EXIT_BAD_INPUT,
    EXIT_RUN_ERRORS,
    MAX_POINTS_HELP,
    OUTSIDE_HELP,
    check_out,
    err_console,
    fail,
    out_console,
    save_json,
    set_limits,
)


def weights_cmd(
    file: Path = typer.Argument(..., help="judgments file (TOML)"),
    method: str = typer.Option("eigenvector", help="eigenvector | geometric_mean"),
    as_json: bool = typer.Option(False, "--json", help="print JSON for machines"),
    accept_inconsistent: bool = typer.Option(False, "--accept-inconsistent",
                                             help="print the weights of inconsistent judgments (CR >= 0.1) instead of stopping"),
    repair: bool = typer.Option(False, "--repair", help="write the suggested repair to NAME.repaired.toml and use it"),
    out: Path | None = typer.Option(None, help="with --repair: where to write the repaired judgments"),
) -> None:
    """AHP weights from expert judgments: weights, lambda_max, CI, CR; stops (exit 2) on inconsistent
    judgments and shows the repair to paste, or applies it with --repair."""
    from ..cli_tools import print_repair, write_repaired
    from ..weights.judgments import weights_from_file

    report = weights_from_file(file, method=method, on_inconsistent="accept")
    if repair and not report.consistent:
        written = write_repaired(file, report, out)
        err_console.print(f"wrote the repaired judgments to {written}", markup=False)
        file, report = written, weights_from_file(written, method=method, on_inconsistent="accept")
    data = report.to_dict()
    usable = report.consistent or accept_inconsistent
    if as_json:
        from ..encoding import dumps

        sys.stdout.write(dumps(data) + "\n")
    elif usable:
        _print_weights(data, method)
    if usable:
        return
    print_repair(err_console, file, report)
    raise typer.Exit(EXIT_BAD_INPUT)


def _print_weights(data: dict, method: str) -> None:
    table = Table(title=f"AHP weights ({method})")
    table.add_column("criterion")
    table.add_column("weight", justify="right")
    for name, w in data["weights"].items():
        table.add_row(name, f"{w:.4f}")
    out_console.print(table)
    ok = "[green]consistent[/green]" if data["consistent"] else "[red]inconsistent[/red]"
    out_console.print(f"lambda_max {data['lambda_max']:.4f}, CI {data['ci']:.4f}, CR {data['cr']:.4f}: {ok}")


def study(
    file: Path = typer.Argument(..., help="study file (TOML)"),
    local_cluster: int | None = typer.Option(None, help="run on a Dask LocalCluster of N worker processes"),
    cluster: str | None = typer.Option(None, help="run on a Dask scheduler, e.g. tcp://HOST:8786"),
    workers: int | None = typer.Option(None, help="local process-pool size (default: all cores)"),
    serial: bool = typer.Option(False, "--serial", help="run in this process (debugging)"),
    out: Path = typer.Option(Path("out"), help="output folder (results.csv is appended to and resumed)"),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="write tornado and scatter figures"),
    max_lattice_points: int | None = typer.Option(None, "--max-lattice-points", min=1, help=MAX_POINTS_HELP),
    allow_outside_paths: bool = typer.Option(False, "--allow-outside-paths", help=OUTSIDE_HELP),
) -> None:
    """A weight-sensitivity / Monte-Carlo study; rows stream to OUT/results.csv and a rerun resumes."""
    set_limits(max_lattice_points, allow_outside_paths)
    from ..studies import load_study, monte_carlo_stats, read_results, run_study, stability_intervals

    if local_cluster is not None and cluster is not None:
        fail("--local-cluster and --cluster are exclusive; give one")
    if local_cluster is not None and local_cluster < 1:
        fail(f"--local-cluster: need at least 1 worker, got {local_cluster}")
    st = load_study(file)
    check_out(out)
    csv_path = out / "results.csv"
    executor = "serial" if serial else ("dask" if (local_cluster or cluster) else "process")
    res = run_study(st, csv_path, executor=executor, workers=local_cluster or workers, cluster_address=cluster, progress=True)
    rows = read_results(csv_path)
    summary = {"study": str(file), "total_runs": res.total, "already_done": res.already_done, "ran": res.ran,
               "no_path": res.no_path, "errors": res.errors, "wall_time_s": res.wall_time_s, "complete": res.complete,
               "monte_carlo": monte_carlo_stats(rows, variant=None),
               "stability": stability_intervals(rows)}
    save_json(out / "summary_study.json", summary)
    out_console.print(f"study {st.name}: {res.ran} runs now, {res.already_done} already done, {res.total} in all "
                      f"({res.no_path} without path, {res.errors} errors); wrote {csv_path}")
    if plot and rows:
        from ..viz.study import plot_scatter, plot_tornado

        if any(r.get("variant_kind") == "oat" for r in rows):
            plot_tornado(rows, out / "tornado.png")
        plot_scatter(rows, out / "scatter.png")
    # Counted over the whole file: an errored row is never rerun, so a resumed study still reports it.
    errored = [r for r in rows if r["status"] == "ERROR"]
    if errored:
        first = (errored[0]["message"] or "")[:200]
        fail(f"{len(errored)} of {len(rows)} runs raised (status ERROR in {csv_path}; delete those rows to rerun "
              f"them); first: {first}", EXIT_RUN_ERRORS)


def report(folder: Path = typer.Argument(..., help="results folder (plan, trajectory, simulation or study)")) -> None:
    """Render a results folder into one self-contained report.html (figures embedded)."""
    from ..report import build_report

    path = build_report(folder)
    out_console.print(f"wrote {path}")


def bench(
    suite: str = typer.Argument(..., help="benchmark suite name (see `python -m benchmarks --help`)"),
    quick: bool = typer.Option(False, "--quick", help="small budget"),
) -> None:
    """Run a benchmark suite; writes JSON and markdown under benchmarks/results/."""
    import importlib.util
    import subprocess

    # The benchmarks live in the source checkout, not in the installed package: run them as their own
    # program (found on the path, never imported into this one).
    if not (Path.cwd() / "benchmarks" / "__main__.py").is_file() and importlib.util.find_spec("benchmarks") is None:
        fail("benchmarks are run from a source checkout: `python -m benchmarks SUITE` in the repository root")
    rc = subprocess.call([sys.executable, "-m", "benchmarks", suite, *(["--quick"] if quick else [])])
    if rc:
        raise typer.Exit(rc)
