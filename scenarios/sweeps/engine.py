"""Batch runs: a process-pool executor with fault isolation (sweep definitions: scenarios.sweeps.spec).

The pool is loky's: its workers are fresh interpreters (fork + exec) that never run the caller's
`__main__` again, so a sweep started at module level in a script, from stdin, from `python -c` or
from a notebook works as it does from the CLI (multiprocessing's spawn re-imports `__main__`, and a
script without a main guard then dies in every worker).

Each run is independent (its own SUMO, its own seeded Generator), so runs may execute in any order
on any worker and give the same rows; the summary is sorted before it is written.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import math
import os
import signal
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from loky import ProcessPoolExecutor

from analysis.io import (
    read_series,
    remove_stray_temporaries,
    sumo_log_path,
    write_series,
    write_text_atomic,
    write_trajectories,
)
from analysis.store import (
    STATUS_OK,
    files_match,
    package_version,
    read_record,
    record_path,
    record_row,
    run_key,
    warn,
    write_record,
)
from scenarios.config import RunConfig, same_configuration
from scenarios.sweeps.interrupts import raise_if_stopped
from v2v_controller.validation import ConfigError

RUN_TIMEOUT_S = 3600.0
"""The default --run-timeout-s: a run still going after an hour is recorded as failed (the longest
shipped runs, density runs, take about a minute on one core of a shared 2-core machine)."""


STOPPED_GRACE_S = 10.0
"""A run times itself out inside its worker; a worker that has not answered this long after the
limit (stopped, or stuck in C code) is killed and replaced by the sweep."""


class RunTimeout(BaseException):
    """A run exceeded its time limit. A BaseException, like KeyboardInterrupt, so that no
    `except Exception` on the way (SUMO's adapter wraps its start-up errors) turns it into another
    error; execute_run records it as the run's failure."""


def trusted(out_dir: Path, key: str, config: RunConfig, trajectories: bool = False) -> bool:
    """Whether the store's record of a run can stand for the run: it parses, its key and
    configuration are this run's, its row has the schema and this run's id, it finished without
    error, its files are the ones it was written with, and its row is what its series gives again
    (its family's recheck). A record that fails a check is ignored with a one-line warning
    and the run runs again; a failed run or a missing record simply runs again.
    """
    record = read_record(out_dir, key)  # None if missing; if unreadable, with a warning
    if record is None:
        return False
    path = record_path(out_dir, key)
    if record["status"] != STATUS_OK and record["row"].get("error"):
        return False  # a failed run: run it again, nothing to warn about
    problem = _record_problem(out_dir, record, key, config)
    if problem:
        warn(f"{path}: {problem}; the run runs again")
        return False
    # Written without trajectories (or they changed): it runs again to record them, no warning.
    return not trajectories or files_match(out_dir, record, config.run_id(), trajectories=True)


def _record_problem(out_dir: Path, record: dict[str, Any], key: str, config: RunConfig) -> str:
    from scenarios.families import family_of

    family = family_of(config.run.scenario)
    row = record["row"]
    if record["key"] != key:
        return f"its key {record['key']!r} is not its file's"
    if not same_configuration(record["config"], config):
        return "its configuration is not the run's"
    if row.get("run_id") != config.run_id():
        return f"its row's run_id {row.get('run_id')!r} is not {config.run_id()!r}"
    if record["status"] != STATUS_OK or row.get("error"):
        return "its status and its error disagree"
    missing = [name for name in family.columns if name not in row]
    if missing:
        return f"its row lacks {', '.join(missing[:3])}" + (" ..." if len(missing) > 3 else "")
    if not files_match(out_dir, record, config.run_id()):
        return "its series is missing or not the one it was written with"
    try:
        wrong = family.recheck(config, read_series(out_dir, config.run_id()), record_row(record))
    except Exception as error:  # an unreadable series is a damaged record like any other
        return f"its series cannot be rechecked ({type(error).__name__})"
    return f"its row disagrees with its series in {', '.join(wrong)}" if wrong else ""


def _declared(family: Any, row: dict[str, Any]) -> dict[str, Any]:
    """The row in its family's column order; a row without a declared column is the family's bug,
    raised so that the run is recorded as failed, not written with a hole."""
    missing = [name for name in family.columns if name not in row]
    extra = [name for name in row if name not in family.columns]
    if missing or extra:
        raise RuntimeError(f"the {family.name} family's row lacks {missing} or has undeclared {extra}")
    return {name: row[name] for name in family.columns}


def failed_row(config: RunConfig, error: BaseException) -> dict[str, Any]:
    """A summary row for a run that failed: its identity, NaN results and the error."""
    from scenarios.families import family_of

    return family_of(config.run.scenario).failed_row(config, error)


def _record_failure(
    out_dir: Path, key: str, config: RunConfig, error: BaseException, traceback_text: str
) -> dict[str, Any]:
    """Record a run that failed outside `execute_run` (its worker died); return its row."""
    row = failed_row(config, error)
    write_record(out_dir, key, row, config.to_dict(), traceback_text)
    return row


def execute_run(
    config: RunConfig,
    out_dir: Path,
    cache_dir: Path | None = None,
    *,
    store_key: str | None = None,
    run_timeout_s: float | None = None,
    **run_options: Any,
) -> dict[str, Any]:
    """Run one configuration and write its series; never raises: a failure becomes its row.

    With a `store_key`, the run's record (row, error, traceback) is written last, atomically, so a
    killed sweep leaves only whole results. `run_timeout_s`: the run (and the writing of its files)
    is stopped with RunTimeout after this long (SIGALRM, in a process's main thread), and recorded
    as failed. `run_options` go to the family's run (scenarios.families).
    """
    traceback_text = ""
    series_file: Path | None = None
    trajectories_file: Path | None = None
    try:
        with _time_limit(run_timeout_s):
            # Imported here so that a worker process loads the runners (and SUMO) only when it runs.
            from scenarios.families import family_of

            family = family_of(config.run.scenario)
            result = family.run(config, cache_dir, **run_options)
            series_file = write_series(out_dir, result.run_id, result.series)
            if result.sumo_log:
                write_text_atomic(sumo_log_path(out_dir, result.run_id), result.sumo_log)
            if result.trajectories is not None:
                trajectories_file = write_trajectories(out_dir, result.run_id, result.trajectories)
            row = _declared(family, result.summary)
    except (Exception, RunTimeout) as error:  # fault isolation: one bad run must not take the sweep down
        row = failed_row(config, error)
        traceback_text = traceback.format_exc()
    if store_key is not None:
        write_record(
            out_dir, store_key, row, config.to_dict(), traceback_text, series_file, trajectories_file
        )
    return row


def sumo_notice(row: dict[str, Any]) -> str | None:
    """One line for a run in which SUMO dropped or teleported bodies (its log says which), else
    None: such a run did not simulate what its configuration asked for."""
    dropped, teleported = row.get("sumo_dropped"), row.get("sumo_teleported")
    counts = [
        f"{what} {int(n)} bod{'y' if n == 1 else 'ies'}"
        for what, n in (("dropped", dropped), ("teleported", teleported))
        if isinstance(n, int | float) and math.isfinite(n) and n > 0
    ]
    if not counts:
        return None
    return f"v2v-sim: run {row['run_id']}: SUMO {' and '.join(counts)} (runs/{row['run_id']}.sumo.log)"


def default_jobs() -> int:
    """The number of usable cores."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


@dataclass
class SweepProgress:
    """Runs done / failed / skipped with rate and ETA: a bar redrawn in place on a terminal, a plain
    line every `every_s` seconds (and at the end) otherwise, nothing when quiet.
    """

    total: int = 0
    skipped: int = 0
    done: int = 0
    failed: int = 0
    quiet: bool = False
    every_s: float = 2.0
    stream: TextIO = field(default_factory=lambda: sys.stderr)
    _started: float = field(default_factory=time.perf_counter)
    _last_line: float = -math.inf

    def start(self, total: int, skipped: int) -> None:
        """The sweep's size and how many runs the store already holds."""
        self.total, self.skipped = total, skipped
        self._started = time.perf_counter()
        self._show(force=True)

    def finished(self, row: dict[str, Any]) -> None:
        """One run ended (its final attempt)."""
        self.done += 1
        if row.get("error"):
            self.failed += 1
            if not self.quiet and not self._tty:
                print(f"run {row['run_id']} failed: {row['error']}", file=self.stream, flush=True)
        self._show()

    def close(self) -> None:
        """The last line."""
        self._show(force=True)
        if not self.quiet and self._tty:
            print(file=self.stream, flush=True)

    @property
    def _tty(self) -> bool:
        return bool(getattr(self.stream, "isatty", lambda: False)())

    def _show(self, force: bool = False) -> None:
        if self.quiet:
            return
        now = time.perf_counter()
        if not self._tty and not force and now - self._last_line < self.every_s:
            return
        self._last_line = now
        elapsed = now - self._started
        todo = self.total - self.skipped
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (todo - self.done) / rate if rate > 0 else math.nan
        count = f"[{self.skipped + self.done}/{self.total}]"
        text = (
            f"{count} {self.done} done, {self.failed} failed, {self.skipped} skipped"
            f"  {rate:.2f} runs/s, ETA {'-' if math.isnan(eta) else f'{eta:.0f} s'}"
        )
        if self._tty:
            width = 24
            filled = round(width * (self.skipped + self.done) / max(self.total, 1))
            print(
                f"\r[{'#' * filled}{'.' * (width - filled)}] {text}\x1b[K",
                end="",
                file=self.stream,
                flush=True,
            )
        else:
            print(text, file=self.stream, flush=True)


def run_many(
    configs: Sequence[RunConfig],
    out_dir: Path,
    jobs: int,
    cache_dir: Path | None = None,
    progress: SweepProgress | None = None,
    backend: str = "libsumo",
    force: bool = False,
    retries: int = 0,
    scheduler: str | None = None,
    trajectories: bool = False,
    run_timeout_s: float = RUN_TIMEOUT_S,
) -> list[dict[str, Any]]:
    """Run every configuration not yet in the store of `out_dir` (all of them with `force`), in
    `jobs` worker processes (in this process if jobs == 1), and return every run's row in the order
    of `configs`, from the store.

    A run that fails is run again up to `retries` times. A worker process that dies is replaced, and
    the runs it may have been running go back in the queue (each at most retries + 2 times in all:
    which of the runs in flight killed it cannot be told).

    `scheduler`: "tcp://HOST:PORT" sends the runs to a Dask distributed scheduler, "local" starts a
    Dask LocalCluster of `jobs` single-threaded worker processes. Workers must see `out_dir`.
    `trajectories`: every run also writes runs/<run_id>.trajectories.parquet (a run the store holds
    without them runs again).
    `run_timeout_s`: a run still going after this long is recorded as failed (RunTimeout) and its
    worker replaced (in processes and in this process; on Dask its own limits apply).

    A record the store holds is used only if `trusted` accepts it. SIGINT and SIGTERM (raised here
    as KeyboardInterrupt or another BaseException) end the workers before they propagate; a run cut
    short leaves no record, so it runs again on resume.
    """
    if jobs < 1:
        raise ConfigError("--jobs", jobs, "must be an integer >= 1")
    if retries < 0:
        raise ConfigError("--retries", retries, "must be an integer >= 0")
    if not run_timeout_s > 0:
        raise ConfigError("--run-timeout-s", run_timeout_s, "must be > 0")
    seen: set[str] = set()
    for config in configs:
        if config.run_id() in seen:
            raise ConfigError("sweep", config.run_id(), "two runs have the same configuration")
        seen.add(config.run_id())
    out_dir = out_dir.resolve()  # workers elsewhere (Dask) must find the same folder
    package = package_version()
    keys = [run_key(c.digest(), package) for c in configs]
    for path in remove_stray_temporaries(out_dir):
        warn(f"removed {path}, left by an earlier run that was killed")
    pending = [
        i for i, key in enumerate(keys) if force or not trusted(out_dir, key, configs[i], trajectories)
    ]
    options: dict[str, Any] = {"backend": backend, "trajectories": trajectories}
    if scheduler is None:
        options["run_timeout_s"] = run_timeout_s
    progress = progress if progress is not None else SweepProgress(quiet=True)
    progress.start(len(configs), len(configs) - len(pending))
    if pending:
        # Build the network once, before the workers start, so they do not all race to build it.
        from sumo_net import build_network

        for road in {configs[i].road for i in pending}:
            # A road netconvert rejects is not the sweep's failure: its runs fail and are recorded.
            with contextlib.suppress(Exception):
                build_network(road, cache_dir)
    queue = deque(pending)
    attempts: dict[int, int] = collections.defaultdict(int)

    def settle(i: int, row: dict[str, Any]) -> None:
        raise_if_stopped()  # its record is written; the store keeps it
        if row.get("error") and attempts[i] <= retries:
            queue.append(i)
        else:
            progress.finished(row)

    if scheduler is not None:
        _run_on_dask(scheduler, configs, keys, out_dir, jobs, cache_dir, options, queue, attempts, settle)
    elif jobs == 1:
        while queue:
            i = queue.popleft()
            attempts[i] += 1
            row = execute_run(configs[i], out_dir, cache_dir, store_key=keys[i], **options)
            if row.get("error", "").startswith(RunTimeout.__name__):
                attempts[i] = retries + 1  # a run that hangs is not tried again
            settle(i, row)
    else:
        _run_in_pool(
            configs, keys, out_dir, jobs, cache_dir, options, queue, attempts, settle, retries, run_timeout_s
        )
    progress.close()
    from scenarios.families import family_of

    rows = []
    for config, key in zip(configs, keys, strict=True):
        record = read_record(out_dir, key)
        if record is None:
            rows.append(
                failed_row(config, RuntimeError("no record was written for this run (internal error)"))
            )
            continue
        # A record's row is stored with sorted keys: back in its family's declared column order.
        row = record_row(record)
        rows.append({name: row.get(name, math.nan) for name in family_of(config.run.scenario).columns})
    return rows


@contextlib.contextmanager
def _time_limit(seconds: float | None) -> Any:
    """Raise RunTimeout in this (main) thread after `seconds` (SIGALRM); elsewhere, or with None,
    no limit."""
    if (
        seconds is None
        or threading.current_thread() is not threading.main_thread()
        or not hasattr(signal, "setitimer")
    ):
        yield
        return

    message = f"the run exceeded --run-timeout-s = {seconds:g} s"
    expired: list[bool] = []

    def expire(signum: int, frame: Any) -> None:
        expired.append(True)
        raise RunTimeout(message)

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    if expired:
        # The handler ran but its exception was lost: C code that checks for signals may clear it
        # (measured: the compiler, importing a module from source). The run still ran too long.
        raise RunTimeout(message)


def _end_workers(pool: ProcessPoolExecutor) -> None:
    """Stop a pool at once: no more runs start, and its worker processes are killed (SIGKILL also
    ends a stopped one) and reaped. A run cut short has written no record.
    """
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, kill_workers=True)
    for process in processes:
        with contextlib.suppress(Exception):
            os.kill(process.pid, signal.SIGKILL)  # loky's processes have no kill()
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(5)


def _close_pool(pool: ProcessPoolExecutor, grace_s: float = 10.0) -> None:
    """Shut an idle pool down; a worker that does not exit within `grace_s` (a stopped one never
    reads the request to) is killed, so the sweep never waits on it."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False)
    until = time.monotonic() + grace_s
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(max(0.0, until - time.monotonic()))
            if process.is_alive():
                os.kill(process.pid, signal.SIGKILL)
                process.join(5)


def _run_on_dask(
    scheduler: str,
    configs: Sequence[RunConfig],
    keys: list[str],
    out_dir: Path,
    jobs: int,
    cache_dir: Path | None,
    options: dict[str, Any],
    queue: deque[int],
    attempts: dict[int, int],
    settle: Callable[[int, dict[str, Any]], None],
) -> None:
    """Run the queue on Dask distributed. A worker that dies has its runs rescheduled by Dask; a run
    that kills workers repeatedly comes back as KilledWorker and is recorded as failed.
    """
    try:
        from distributed import Client, as_completed
        from distributed.deploy.subprocess import SubprocessCluster
    except ImportError:
        raise ConfigError(
            "--scheduler", scheduler, "needs Dask distributed: pip install 'v2v-sim[dask]'"
        ) from None
    cluster = None
    try:
        if scheduler == "local":
            # One thread per worker: libsumo holds one simulation per process. Scheduler and workers
            # are subprocesses started by Dask's own command line (SubprocessCluster, marked
            # experimental), not multiprocessing's spawn: LocalCluster's spawned workers run the
            # caller's __main__ again, which fails a plain script without a main guard.
            cluster = SubprocessCluster(
                n_workers=jobs,
                worker_kwargs={"nthreads": 1},
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
            client = Client(cluster)
        else:
            client = Client(scheduler, timeout="10s")
    except Exception as error:  # unreachable, refused, or a scheme without its configuration (tls://)
        if cluster is not None:
            cluster.close()
        raise ConfigError("--scheduler", scheduler, f"cannot connect: {error}") from None
    try:

        def submit(i: int) -> Any:
            attempts[i] += 1
            return client.submit(
                execute_run, configs[i], out_dir, cache_dir, store_key=keys[i], **options,
                pure=False,
            )  # fmt: skip

        index: dict[Any, int] = {}
        running = as_completed()
        while queue:
            i = queue.popleft()
            future = submit(i)
            index[future] = i
            running.add(future)
        for future in running:
            i = index.pop(future)
            try:
                row = future.result()
            except Exception as error:  # KilledWorker and the like: the run's workers kept dying
                row = _record_failure(out_dir, keys[i], configs[i], error, traceback.format_exc())
            settle(i, row)
            while queue:  # retries of failed runs
                j = queue.popleft()
                again = submit(j)
                index[again] = j
                running.add(again)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _run_in_pool(
    configs: Sequence[RunConfig],
    keys: list[str],
    out_dir: Path,
    jobs: int,
    cache_dir: Path | None,
    options: dict[str, Any],
    queue: deque[int],
    attempts: dict[int, int],
    settle: Callable[[int, dict[str, Any]], None],
    retries: int,
    run_timeout_s: float = RUN_TIMEOUT_S,
) -> None:
    """Keep `jobs` workers busy, one run each, until the queue is empty. With no more runs in flight
    than workers, a run starts when it is submitted, so its deadline is honest; a run past it is
    recorded as failed and the pool replaced (the other runs in flight go back in the queue, their
    attempt not counted).
    """

    def new_pool() -> ProcessPoolExecutor:
        return ProcessPoolExecutor(max_workers=jobs)

    pool = new_pool()
    in_flight: dict[Future[dict[str, Any]], int] = {}
    deadline: dict[Future[dict[str, Any]], float] = {}
    try:
        while queue or in_flight:
            while queue and len(in_flight) < jobs:
                i = queue.popleft()
                attempts[i] += 1
                future = pool.submit(
                    execute_run, configs[i], out_dir, cache_dir, store_key=keys[i], **options
                )
                in_flight[future] = i
                deadline[future] = time.monotonic() + run_timeout_s + STOPPED_GRACE_S
            soonest = min(deadline[f] for f in in_flight)
            finished, _ = wait(
                in_flight, timeout=max(0.0, soonest - time.monotonic()), return_when=FIRST_COMPLETED
            )
            suspects = []
            for future in finished:
                i = in_flight.pop(future)
                deadline.pop(future)
                try:
                    settle(i, future.result())
                except BrokenProcessPool:
                    suspects.append(i)
            now = time.monotonic()
            expired = [f for f in in_flight if deadline[f] <= now and not f.done()]
            if expired:
                pool = _replace_after_timeout(
                    pool, new_pool, expired, in_flight, deadline, configs, keys, out_dir, queue,
                    attempts, settle, retries, run_timeout_s,
                )  # fmt: skip
                continue
            if suspects:
                # A worker died and took the pool down. Keep what finished; which of the others
                # killed it cannot be told, so each runs alone to find out.
                for future, i in list(in_flight.items()):
                    if future.done() and future.exception() is None:
                        settle(i, future.result())
                    else:
                        suspects.append(i)
                in_flight.clear()
                deadline.clear()
                _end_workers(pool)
                for i in sorted(suspects):
                    _run_alone(
                        i, configs, keys, out_dir, cache_dir, options, attempts, settle, retries,
                        run_timeout_s,
                    )  # fmt: skip
                pool = new_pool()
    except BaseException:
        # Ctrl-C, SIGTERM or a bug: end the workers now instead of leaving them running.
        _end_workers(pool)
        raise
    _close_pool(pool)


def _replace_after_timeout(
    pool: ProcessPoolExecutor,
    new_pool: Callable[[], ProcessPoolExecutor],
    expired: list[Future[dict[str, Any]]],
    in_flight: dict[Future[dict[str, Any]], int],
    deadline: dict[Future[dict[str, Any]], float],
    configs: Sequence[RunConfig],
    keys: list[str],
    out_dir: Path,
    queue: deque[int],
    attempts: dict[int, int],
    settle: Callable[[int, dict[str, Any]], None],
    retries: int,
    run_timeout_s: float,
) -> ProcessPoolExecutor:
    """Record the expired runs as failed, kill the pool's workers (which process runs which run
    cannot be told) and put the other runs in flight back in the queue."""
    for future in expired:
        i = in_flight.pop(future)
        deadline.pop(future)
        error = RunTimeout(f"the run exceeded --run-timeout-s = {run_timeout_s:g} s; its worker was replaced")
        attempts[i] = retries + 1  # a run that hangs is not tried again
        settle(i, _record_failure(out_dir, keys[i], configs[i], error, "run timed out"))
    _end_workers(pool)
    for future, i in list(in_flight.items()):
        if future.done() and not future.cancelled() and future.exception() is None:
            settle(i, future.result())
        else:
            attempts[i] -= 1
            queue.appendleft(i)
    in_flight.clear()
    deadline.clear()
    return new_pool()


def _run_alone(
    i: int,
    configs: Sequence[RunConfig],
    keys: list[str],
    out_dir: Path,
    cache_dir: Path | None,
    options: dict[str, Any],
    attempts: dict[int, int],
    settle: Callable[[int, dict[str, Any]], None],
    retries: int,
    run_timeout_s: float = RUN_TIMEOUT_S,
) -> None:
    """Run one suspect in a worker of its own: a death now is its own doing; after retries + 1 such
    deaths it is recorded as failed. Its attempt in the broken pool is not held against it.
    """
    deaths = 0
    while True:
        alone = ProcessPoolExecutor(max_workers=1)
        try:
            future = alone.submit(execute_run, configs[i], out_dir, cache_dir, store_key=keys[i], **options)
            try:
                row = future.result(timeout=run_timeout_s + STOPPED_GRACE_S)
            except TimeoutError:
                _end_workers(alone)
                error = RunTimeout(f"the run exceeded --run-timeout-s = {run_timeout_s:g} s")
                row = _record_failure(out_dir, keys[i], configs[i], error, "run timed out")
                attempts[i] = retries + 1
            except BrokenProcessPool:
                deaths += 1
                if deaths <= retries:
                    alone.shutdown(wait=False)
                    continue
                died = RuntimeError("the worker process running it died")
                row = _record_failure(
                    out_dir, keys[i], configs[i], died, "worker process died (killed or crashed)"
                )
                attempts[i] = retries + 1  # recorded: settle must not queue it again
        except BaseException:
            _end_workers(alone)
            raise
        alone.shutdown(wait=True)
        settle(i, row)
        return
