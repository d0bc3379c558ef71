"""Running a study's pending runs serially, on a local process pool or on a Dask cluster.

Rows go to the results file (:class:`~skyroute.studies.results.ResultsFile`) as each chunk returns.
Local worker processes die with the driver: each holds the reading end of a pipe whose only writer
is the driver, and exits when it reads end-of-file (the driver exited, was killed, even by SIGKILL, or
interrupted the study). A SIGTERM to the driver during a study ends it like Ctrl-C: the chunks in
flight are abandoned and the results file stays consistent, so a rerun resumes.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import logging
import math
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..core.params import Interval, Options, check_option
from ..errors import BackendUnavailableError, ScenarioError
from .results import USABLE_STATUSES, ResultsFile
from .run import run_chunk
from .runspec import RunSpec

log = logging.getLogger(__name__)

# Runs per task: small enough to balance 2-8 workers and to lose little when a study is killed, big
# enough that submission and pickling stay far below a run's time.
MAX_CHUNK = 4
CHUNKS_PER_WORKER = 8


@dataclass(frozen=True)
class StudyRun:
    """What :func:`run_study` did.

    Attributes
    ----------
    path : the results CSV
    total : runs in the study
    already_done : runs found in the file and skipped
    ran : runs executed now
    no_path : executed runs without a usable path
    errors : executed runs whose row has status ERROR
    wall_time_s : time of this call (s)
    """

    path: Path
    total: int
    already_done: int
    ran: int
    no_path: int
    errors: int
    wall_time_s: float
    executor: str
    workers: int | None

    @property
    def complete(self) -> bool:
        return self.already_done + self.ran >= self.total


EXECUTORS = ("process", "dask", "serial")


def make_chunks(runs: Sequence[RunSpec], workers: int, chunk_size: int | None = None) -> list[tuple[RunSpec, ...]]:
    """Split runs into per-problem chunks (one scenario and resolution each), in study order.

    A chunk never mixes scenarios, so a worker builds each lattice at most once; chunks stay small
    (``MAX_CHUNK``, and about ``CHUNKS_PER_WORKER`` per worker) so the pool stays balanced to the end.
    """
    if chunk_size is None:
        chunk_size = max(1, min(MAX_CHUNK, math.ceil(len(runs) / (CHUNKS_PER_WORKER * max(1, workers)))))
    groups: dict[tuple, list[RunSpec]] = {}
    for spec in runs:
        groups.setdefault(spec.problem_key, []).append(spec)
    return [tuple(g[i : i + chunk_size]) for g in groups.values() for i in range(0, len(g), chunk_size)]


def run_study(
    study,
    out_path: str | os.PathLike,
    *,
    executor: str = "process",
    workers: int | None = None,
    cluster_address: str | None = None,
    progress: bool = True,
    max_runs: int | None = None,
    chunk_size: int | None = None,
) -> StudyRun:
    """Execute the runs of ``study`` not yet in ``out_path``, appending one CSV row per run.

    Parameters
    ----------
    study : Study
        Or any object whose ``runs()`` returns RunSpecs.
    out_path : the results CSV; created, or resumed if it exists
    executor : {"process", "dask", "serial"}
        A local ``ProcessPoolExecutor`` (default); Dask (``cluster_address`` or a ``LocalCluster`` of
        ``workers`` single-threaded worker processes); or in this process, in order.
    workers : number of local worker processes; default ``os.cpu_count()``
    cluster_address : scheduler of a running Dask cluster, e.g. ``tcp://10.0.0.5:8786`` (implies Dask)
    progress : show a rich progress bar with ETA on stderr
    max_runs : run at most this many of the pending runs (then stop; a rerun continues)
    chunk_size : runs per task; default see :func:`make_chunks`

    Raises
    ------
    ScenarioError
        A bad option, or an output file with other columns or locked by another study.
    BackendUnavailableError
        Dask requested but not installed (``pip install "skyroute[dask]"``).
    """
    t0 = time.perf_counter()
    executor = _check_options(executor, cluster_address, workers, max_runs, chunk_size)
    n_workers = 1 if executor == "serial" else (workers or os.cpu_count() or 1)
    runs = list(study.runs())
    counts = {"ran": 0, "no_path": 0, "errors": 0}
    with ResultsFile(out_path) as results, _sigterm_as_exit():
        pending = [r for r in runs if r.run_id not in results.done]
        already = len(runs) - len(pending)
        if max_runs is not None:
            pending = pending[:max_runs]
        chunks = make_chunks(pending, n_workers, chunk_size)
        label = getattr(study, "name", "study")
        log.info("%s: %d runs, %d already in %s, %d to run on %s", label, len(runs), already, results.path,
                 len(pending), executor)
        if pending:
            source = {"serial": _serial, "process": _process_pool, "dask": _dask}[executor]
            with _progress_bar(progress, label, len(pending), already) as advance:
                for rows in source(chunks, n_workers, cluster_address):
                    for row in rows:
                        if results.write(row):
                            counts["ran"] += 1
                            counts["errors"] += row["status"] == "ERROR"
                            counts["no_path"] += row["status"] not in USABLE_STATUSES
                    advance(len(rows))
    return StudyRun(Path(out_path), len(runs), already, counts["ran"], counts["no_path"], counts["errors"],
                    time.perf_counter() - t0, executor, None if executor == "dask" and cluster_address else n_workers)


def _check_options(executor, cluster_address, workers, max_runs, chunk_size) -> str:
    if cluster_address is not None:
        if executor not in ("dask", "process"):
            raise ScenarioError(f"a cluster address needs the dask executor, got executor={executor!r}", field="executor")
        executor = "dask"
    checks = (("executor", executor, Options(tuple(EXECUTORS))),
              ("workers", workers, Interval(int, 1, closed="left", allow_none=True)),
              ("max_runs", max_runs, Interval(int, 0, closed="left", allow_none=True)),
              ("chunk_size", chunk_size, Interval(int, 1, closed="left", allow_none=True)))
    for name, value, constraint in checks:
        try:
            check_option("run_study", name, value, constraint)
        except ValueError as exc:  # a study's options are part of what the user asked for, like its file
            raise ScenarioError(str(exc)) from None
    return executor


@contextlib.contextmanager
def _sigterm_as_exit():
    # SIGTERM's default action ends the driver without unwinding; as SystemExit it unwinds like
    # Ctrl-C: the pool is torn down and the results file closed. Only the main thread may install a
    # handler, and a handler the caller installed is left alone.
    main = threading.current_thread() is threading.main_thread()
    if not main or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        yield
        return

    def handler(signum, frame):
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _serial(chunks, workers, address) -> Iterator[list[dict]]:
    for chunk in chunks:
        yield run_chunk(chunk)


def _mp_context():
    # forkserver: workers fork from a clean server that preloaded skyroute, so they start fast and do
    # not inherit the driver's threads (rich's refresher, a Dask client); spawn where it is missing.
    methods = multiprocessing.get_all_start_methods()
    if "forkserver" in methods:
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload([run_chunk.__module__])
        return ctx
    return multiprocessing.get_context("spawn")


def watch_driver(lifeline) -> None:
    """Worker initializer: exit this process as soon as the driver's end of ``lifeline`` closes.

    The driver holds the only writing end; end-of-file means it is gone or gave the study up, and a
    worker then has nobody to return rows to. Blocking reads cost nothing while the driver lives.
    """

    def wait() -> None:
        try:
            while True:
                lifeline.recv_bytes()
        except (EOFError, OSError):
            pass
        os._exit(1)  # no cleanup to do: the driver owns the results file

    threading.Thread(target=wait, name="skyroute-lifeline", daemon=True).start()


def _process_pool(chunks, workers, address) -> Iterator[list[dict]]:
    ctx = _mp_context()
    lifeline, keep_alive = ctx.Pipe(duplex=False)
    pool = cf.ProcessPoolExecutor(max_workers=min(workers, len(chunks)), mp_context=ctx, initializer=watch_driver,
                                  initargs=(lifeline,))
    finished = False
    try:
        futures = [pool.submit(run_chunk, c) for c in chunks]
        for fut in cf.as_completed(futures):
            yield fut.result()
        finished = True
    finally:
        if not finished:
            keep_alive.close()  # interrupted or failed: workers exit now, not after their chunk
        # Queued chunks are dropped; on a normal end there are none and the workers exit cleanly.
        with contextlib.suppress(cf.process.BrokenProcessPool):
            pool.shutdown(wait=True, cancel_futures=True)
        keep_alive.close()
        lifeline.close()


def _dask(chunks, workers, address) -> Iterator[list[dict]]:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as exc:
        raise BackendUnavailableError(
            f'the dask executor needs dask.distributed ({exc}); install it with pip install "skyroute[dask]"'
        ) from None
    with contextlib.ExitStack() as stack:
        if address is not None:
            try:
                client = stack.enter_context(Client(address, timeout="20s"))
            except OSError as exc:
                raise ScenarioError(f"cannot reach the Dask scheduler at {address!r}: {exc}", field="cluster") from None
        else:
            cluster = stack.enter_context(LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                silence_logs=logging.ERROR,
            ))  # fmt: skip
            client = stack.enter_context(Client(cluster))
        futures = client.map(run_chunk, chunks, pure=False)
        try:
            for fut in as_completed(futures):
                yield fut.result()
        finally:
            client.cancel(futures)


@contextlib.contextmanager
def _progress_bar(enabled: bool, label: str, total: int, already: int):
    if not enabled:
        yield lambda n: None
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("runs"),
               TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())
    done = f" ({already} done before)" if already else ""
    with Progress(*columns, console=Console(stderr=True)) as bar:
        task = bar.add_task(f"{label}{done}", total=total)
        yield lambda n: bar.advance(task, n)


def runs_by_id(runs: Iterable[RunSpec]) -> dict[str, RunSpec]:
    """RunSpecs keyed by run_id (what a results file's rows refer to)."""
    return {r.run_id: r for r in runs}
