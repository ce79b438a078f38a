"""Running independent trials through a ``concurrent.futures`` executor, and writing results.

Every experiment is a list of independent trials, each a picklable
``(function, argument)`` pair whose result depends on the argument only (its
seed comes from the experiment seed and the trial index, see
:func:`brm_ros.experiments.execute.trial_seed`). So the numbers are the same
whether the trials run in this process, in local worker processes or on a
Dask cluster, and whatever the worker count or completion order.
"""
from __future__ import annotations

import csv
import math
import multiprocessing
import os
import sys
import time
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Optional, Sequence, TextIO


def safe_process_context():
    """A process start method that does not fork the caller.

    Forking a process that runs threads (DDS threads of rclpy, BLAS pools) can
    leave the child with locked state; it crashed worker processes in the test
    suite after ROS tests had run. ``forkserver`` forks from a clean server.
    """
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


class InlineExecutor(Executor):
    """Runs each submitted call at once in this process (``--workers 1``)."""

    def submit(self, fn, /, *args, **kwargs) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as error:  # noqa: BLE001 - handed to the caller through the future
            future.set_exception(error)
        return future


DASK_MISSING = ("--dask needs the optional 'dask' extra (dask.distributed): "
                "pip install 'brm_ros[dask]'  (or: pip install 'dask[distributed]')")


@contextmanager
def open_executor(workers: Optional[int] = None, dask_address: Optional[str] = None) -> Iterator[Executor]:
    """The executor the trials run on.

    Parameters
    ----------
    workers : int, optional
        Local worker processes (default: the CPU count); 1 runs the trials in
        this process.
    dask_address : str, optional
        Address of a Dask distributed scheduler (``tcp://host:8786``); the
        trials then run on its workers through ``Client.get_executor()``.

    Raises
    ------
    RuntimeError
        ``dask_address`` given but ``dask.distributed`` is not installed, or
        the scheduler cannot be reached.
    """
    if dask_address:
        try:
            from dask.distributed import Client
        except ImportError:
            raise RuntimeError(DASK_MISSING) from None
        try:
            client = Client(dask_address, timeout=30)
        except (OSError, TimeoutError) as error:
            raise RuntimeError(f"--dask {dask_address}: cannot connect to the scheduler ({error})") from None
        try:
            # pure=False: every trial runs, even if two had equal arguments.
            yield client.get_executor(pure=False)
        finally:
            client.close()
        return
    count = workers if workers else (os.cpu_count() or 1)
    if count <= 1:
        yield InlineExecutor()
        return
    with ProcessPoolExecutor(max_workers=count, mp_context=safe_process_context()) as pool:
        yield pool


@dataclass
class Progress:
    """Trials done / total on a stream (stderr), at most every ``interval`` seconds."""

    label: str
    total: int
    stream: TextIO = field(default_factory=lambda: sys.stderr)
    interval: float = 1.0
    done: int = 0
    _last: float = 0.0
    _start: float = field(default_factory=time.perf_counter)

    def update(self, count: int = 1) -> None:
        self.done += count
        now = time.perf_counter()
        if self.done >= self.total or now - self._last >= self.interval or self.done == count:
            self._last = now
            end = "\n" if self.done >= self.total else ("\r" if self.stream.isatty() else "\n")
            self.stream.write(f"{self.label}: {self.done}/{self.total} trials done "
                              f"({now - self._start:.1f} s){end}")
            self.stream.flush()


def run_trials(executor: Executor, function: Callable[[Any], Any], arguments: Sequence[Any],
               label: str = "trials", stream: Optional[TextIO] = None) -> list:
    """Run ``function(argument)`` for every argument; results in argument order.

    Progress (trials done / total) goes to ``stream`` (stderr by default).
    """
    progress = Progress(label, len(arguments), stream or sys.stderr)
    futures = {executor.submit(function, argument): index for index, argument in enumerate(arguments)}
    results: list = [None] * len(arguments)
    for future in as_completed(futures):
        results[futures[future]] = future.result()
        progress.update()
    if not arguments:
        progress.stream.write(f"{label}: 0/0 trials\n")
    return results


# --- output ---------------------------------------------------------------------------------

def write_csv(path: str, rows: Sequence[dict], columns: Optional[Sequence[str]] = None) -> None:
    """Rows of dicts as CSV (columns: the given ones, else the first row's keys)."""
    columns = list(columns or (rows[0].keys() if rows else []))
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({key: _csv_value(row.get(key)) for key in columns})


def _csv_value(value):
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return value


def read_csv(path: str) -> list[dict]:
    """Rows of a CSV written by :func:`write_csv`, numbers parsed back."""
    with open(path, newline="") as handle:
        return [{key: _parse(value) for key, value in row.items()} for row in csv.DictReader(handle)]


def _parse(value: str):
    for kind in (int, float):
        try:
            return kind(value)
        except ValueError:
            pass
    if value in ("True", "False"):
        return value == "True"
    return value


def format_table(rows: Sequence[dict], columns: Sequence[tuple[str, str, str]]) -> str:
    """A Markdown table: ``columns`` are (key, header, format spec)."""
    header = "| " + " | ".join(title for _, title, _ in columns) + " |"
    rule = "| " + " | ".join("---:" if spec else "---" for _, _, spec in columns) + " |"
    lines = [header, rule]
    for row in rows:
        cells = []
        for key, _, spec in columns:
            value = row.get(key, "")
            cells.append(format(value, spec) if spec and isinstance(value, (int, float)) else str(value))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


@dataclass
class Report:
    """What an experiment produced: its folder, files and the printed summary."""

    name: str
    out_dir: str
    files: list
    table: str
    summary: list
    elapsed_s: float = 0.0


def finish(name: str, out_dir: str, files: list, table: str, summary: list, started: float,
           notes: str = "") -> Report:
    """Write ``summary.md`` (the printed table) and package the :class:`Report`."""
    elapsed = time.perf_counter() - started
    text = f"{table}\n" + (f"\n{notes}\n" if notes else "")
    path = os.path.join(out_dir, "summary.md")
    with open(path, "w") as handle:
        handle.write(text)
    return Report(name, out_dir, [*files, path], text, summary, elapsed)


__all__ = ["DASK_MISSING", "InlineExecutor", "Progress", "Report", "finish", "format_table", "open_executor",
           "read_csv", "run_trials", "write_csv"]
