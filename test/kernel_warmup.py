"""Compile the numba kernels once per test run, before the xdist workers need them.

numba caches compiled kernels next to their modules (``__pycache__/*.nbi``,
``*.nbc``) but has no cross-process lock: on a fresh clone every xdist worker,
and every child process a test starts (``ros2 launch``, the CLIs), compiled the
same kernels at once (~20 s of CPU each on this 2-core machine, for the
compiled search, bounded's loop and the collision kernels). Here the
controller starts two warm-up processes (the two halves, one per core) while
the workers collect, and each worker waits for them before its first test,
then loads the kernels from the cache in milliseconds.

Correctness never depends on the wait: a kernel not in the cache yet (a
warm-up that failed or was skipped) is compiled by whoever calls it, as
without this module. The wait is on file locks the warm-up processes hold
until they exit (inherited from the controller, so taken before any worker can
look), not on a time.

When the cache looks warm (every kernel module has an index written after its
source was last changed), nothing is started: a warm run pays nothing.
"""
from __future__ import annotations

import contextlib
import io
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Optional

try:
    import fcntl
except ImportError:         # not POSIX: no warm-up, every worker compiles for itself as before
    fcntl = None

REPO = Path(__file__).resolve().parents[1]
#: The environment variable naming the lock files a worker waits for (os.pathsep-separated).
LOCKS_VARIABLE = "BRM_ROS_TEST_KERNEL_LOCKS"
#: The modules that define numba kernels (``jit.njit``): what the cold-cache check looks at. One left out
#: only costs its compile per worker, never a result.
KERNEL_MODULES = (
    "brm_ros/planning/world/collision.py",
    "brm_ros/planning/world/distance_transform.py",
    "brm_ros/planning/world/planning_world.py",
    "brm_ros/planning/roadmap/connectivity.py",
    "brm_ros/planning/roadmap/_transfer_kernel.py",
    "brm_ros/planning/search/_kernels/label_loop.py",
    "brm_ros/planning/search/_kernels/bounded_loop.py",
)
#: The two halves (about 10 s of compiling each): run in parallel, one per core.
PARTS = ("search", "bounded")


def jit_disabled() -> bool:
    """``BRM_ROS_DISABLE_JIT`` as :func:`brm_ros.planning.jit.available` reads it (without importing numba)."""
    return os.environ.get("BRM_ROS_DISABLE_JIT", "") not in ("", "0")


def cache_looks_warm(repo: Path = REPO) -> bool:
    """Every kernel module has a numba index in its ``__pycache__`` newer than its source.

    A fresh clone has none; an edited kernel module is newer than all its
    indexes until a run compiles it again. ``NUMBA_CACHE_DIR`` puts the cache
    elsewhere: then this cannot tell, and says cold (a warm-up that only loads
    costs ~2 s of CPU).
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return False
    for relative in KERNEL_MODULES:
        source = repo / relative
        indexes = list((source.parent / "__pycache__").glob(f"{source.stem}.*.nbi"))
        if not indexes or max(p.stat().st_mtime for p in indexes) < source.stat().st_mtime:
            return False
    return True


class WarmUp:
    """The controller's side: the warm-up processes, each holding its lock until it exits."""

    def __init__(self) -> None:
        self.folder = Path(tempfile.mkdtemp(prefix="brm-ros-kernel-warmup-"))
        self.processes: list[tuple[str, subprocess.Popen]] = []
        locks = []
        for part in PARTS:
            lock = self.folder / f"{part}.lock"
            with open(lock, "w") as handle:
                # Taken here, before any worker exists; the child inherits the open file and with it the
                # lock, which the OS releases when the child exits (however it ends).
                fcntl.flock(handle, fcntl.LOCK_EX)
                log = open(self.folder / f"{part}.log", "w")
                process = subprocess.Popen([sys.executable, __file__, part], cwd=REPO, stdin=subprocess.DEVNULL,
                                           stdout=log, stderr=subprocess.STDOUT, pass_fds=(handle.fileno(),),
                                           env={**os.environ, "PYTHONPATH": _with_repo(os.environ)})
                log.close()
            self.processes.append((part, process))
            locks.append(str(lock))
        os.environ[LOCKS_VARIABLE] = os.pathsep.join(locks)     # the workers inherit it

    def finish(self) -> list[str]:
        """Collect the processes (stopping one still running: the run ended before any test waited for it)
        and remove the folder; returns the failures' logs."""
        failures = []
        for part, process in self.processes:
            if process.poll() is None:
                process.kill()          # numba replaces its cache files atomically: nothing half-written stays
                process.wait()
            elif process.returncode != 0:
                failures.append(f"kernel warm-up '{part}' exited {process.returncode}:\n"
                                + (self.folder / f"{part}.log").read_text()[-2000:])
        shutil.rmtree(self.folder, ignore_errors=True)
        return failures


def _with_repo(environment) -> str:
    paths = [str(REPO)] + [p for p in environment.get("PYTHONPATH", "").split(os.pathsep) if p]
    return os.pathsep.join(paths)


def start(numprocesses) -> Optional[WarmUp]:
    """In the xdist controller: start the warm-up when several workers are to come and the cache is cold."""
    if fcntl is None or not numprocesses or jit_disabled() or os.environ.get(LOCKS_VARIABLE) or cache_looks_warm():
        return None
    return WarmUp()


def wait() -> None:
    """In a worker: return once the warm-up processes (if any) have exited."""
    locks = os.environ.get(LOCKS_VARIABLE, "") if fcntl is not None else ""
    for lock in filter(None, locks.split(os.pathsep)):
        try:
            with open(lock) as handle:
                fcntl.flock(handle, fcntl.LOCK_SH)
        except OSError:             # the folder is gone: nothing to wait for
            pass


def compile_part(part: str) -> None:
    """Compile (or load) one half of the kernels with the argument types real calls use."""
    if part == "search":
        from brm_ros.cli.plan import run
        from brm_ros.planning.search import compiled_search
        compiled_search.warm_up()           # the label search and the attach's transfer composition
        # The collision, distance-transform, ray-march and flood-fill kernels, as a planner uses them.
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            assert run(["--json"]) == 0
        # The office's roadmap is connected: the bridge search's flood fill, on the types it is called with.
        import numpy as np
        from brm_ros.planning.roadmap import connectivity
        free = np.ones((3, 3), bool)
        assert connectivity._nearest_compiled(free, np.array([[0, 0]]), np.array([[2, 2]])) is not None
    elif part == "bounded":
        from brm_ros.planning.search import bounded_search
        bounded_search.warm_up()
    else:
        raise SystemExit(f"unknown part {part!r}; one of {PARTS}")


if __name__ == "__main__":
    compile_part(sys.argv[1])
