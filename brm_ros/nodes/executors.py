"""A ``MultiThreadedExecutor`` that hands each callback to a worker before it looks for more work.

rclpy's ``MultiThreadedExecutor`` (Kilted's rclpy 9.1 measured here, the same
code in Jazzy's 7.1; ros2/rclpy#1452, fixed in Rolling's rclpy 10.0.4 by
ros2/rclpy#1547) submits a ready callback
to its thread pool and goes straight back to its wait set. Until a worker has
*started* that callback, the executor yields the same task again on every
pass and ``rcl_wait`` returns at once: the spin thread busy-loops, submitting
the task over and over and holding the GIL, and the worker that should run the
callback cannot get it. Measured on the two-core development machine
(``benchmarks/bench_planner_node.py``): DDS had a new belief in the node's
reader 0.1-0.3 ms after it was written, the callback took it 1-1,000 ms later
(median 12-63 ms depending on the run), while the replan itself took ~8 ms.
Service requests and guard conditions pay the same toll, less visibly.

:class:`PromptMultiThreadedExecutor` gives its pool a ``submit`` that returns
only once a worker has begun the job (waiting on an event, the GIL released),
so the spin thread never re-submits a queued task and never spins while one
is queued. Callback groups, task handling and shutdown are rclpy's own; only
the hand-off waits. If all workers are busy, the spin thread waits for one to
be free instead of queueing more work (no callback could start earlier).
"""
from __future__ import annotations

import os
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Optional

from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor

#: The spin thread re-checks a hand-off this often [s] (a job cancelled by a pool shutdown never starts).
HANDOFF_POLL_S = 0.1


class HandoffThreadPool(ThreadPoolExecutor):
    """A thread pool whose :meth:`submit` returns once a worker has started the job."""

    def submit(self, fn, /, *args, **kwargs) -> Future:
        started = threading.Event()

        def run():
            started.set()
            return fn(*args, **kwargs)

        future = super().submit(run)
        while not started.wait(HANDOFF_POLL_S):
            if future.done():                     # cancelled: the pool is shutting down
                break
        return future


def default_thread_count() -> int:
    """CPUs this process may use (as rclpy's default), at least 2."""
    try:
        count = len(os.sched_getaffinity(0))
    except AttributeError:                        # not on Linux
        count = os.cpu_count() or 2
    return max(2, count)


class PromptMultiThreadedExecutor(MultiThreadedExecutor):
    """rclpy's ``MultiThreadedExecutor`` with a :class:`HandoffThreadPool` (module docstring).

    Parameters
    ----------
    num_threads : int, optional
        Workers (default :func:`default_thread_count`).
    context : rclpy.context.Context, optional
    """

    def __init__(self, num_threads: Optional[int] = None, *, context: Optional[Context] = None) -> None:
        num_threads = default_thread_count() if num_threads is None else int(num_threads)
        super().__init__(num_threads=num_threads, context=context)
        stock = getattr(self, "_executor", None)
        if isinstance(stock, ThreadPoolExecutor):     # rclpy's pool (no thread started yet): replace it
            stock.shutdown(wait=False)
            self._executor = HandoffThreadPool(num_threads)


__all__ = ["HANDOFF_POLL_S", "HandoffThreadPool", "PromptMultiThreadedExecutor", "default_thread_count"]
