"""Test-wide setup: keep DDS discovery on loopback before anything imports rclpy; schedule slow files first."""
import os
import sys

# DDS discovery must never leave this machine: loopback only, and a private
# domain so parallel runs do not see each other (1..101 are valid here).
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
# Under pytest-xdist each worker (gw0, gw1, ...) gets its own domain next to the run's, so two tests
# running at once never see each other's nodes.
_worker = os.environ.get("PYTEST_XDIST_WORKER", "")
if _worker.startswith("gw") and _worker[2:].isdigit():
    os.environ["ROS_DOMAIN_ID"] = str(1 + (int(os.environ["ROS_DOMAIN_ID"]) - 1 + int(_worker[2:])) % 101)
# Make the message classes check field types (an int in a float64 field is
# otherwise serialised as garbage by these wheels).
os.environ.setdefault("ROS_PYTHON_CHECK_FIELDS", "1")
# ament_index_python looks for share/ under AMENT_PREFIX_PATH; in a venv that is its root.
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

import matplotlib  # noqa: E402
import pytest  # noqa: E402

import kernel_warmup  # noqa: E402

matplotlib.use("Agg")


@pytest.fixture
def ros_context():
    """A private rclpy Context, initialised for one test and shut down after it (rclpy imported only here)."""
    import rclpy
    from rclpy.context import Context
    context = Context()
    rclpy.init(context=context)
    yield context
    rclpy.shutdown(context=context)


# ----------------------------------------------------------------------------- scheduling under pytest-xdist
#: The files that take longest: wall seconds on one worker, measured in a full run (3 workers on
#: 2 cores, load ~4 from other work: another job held one core, ``-p cpuplugin`` per test, December
#: 2026, after the round-2 cuts), longest first.
#: ``--dist loadfile`` hands files to the workers in collection order (pyproject sets
#: ``--no-loadscope-reorder``: xdist's default reorder puts files with many tests first, which
#: left these few-test files to the end, one worker finishing alone). Longest first, the workers
#: end at about the same time (361-365 s each in that run). Several of these mostly wait (child
#: processes, DDS discovery, a bag played in real time, a process pool), so a third worker on two
#: cores (:func:`pytest_xdist_auto_num_workers`) computes meanwhile. A file not listed runs after
#: these, in its usual order; a stale number only costs balance, never a result.
SLOW_FILES = {
    "test_experiments.py": 173,
    "test_launch.py": 85,
    "test_install.py": 82,
    "test_office_experiment.py": 78,
    "test_connectivity.py": 66,
    "test_fault_experiment.py": 57,
    "test_bag_replay_realtime.py": 53,
    "test_search.py": 43,
    "test_planner_node_nav2.py": 40,
    "test_collision_risk.py": 36,
    "test_sim_faults.py": 33,
    "test_localizer_consistency.py": 31,
    "test_bounded_search.py": 30,
    "test_bag_replay.py": 29,
    "test_exact_search.py": 27,
    "test_compiled_search.py": 23,
    "test_demo.py": 22,
    "test_localizer_faults.py": 17,
    "test_docs.py": 15,
    "test_collision.py": 14,
    "test_sim_nodes.py": 13,
    "test_planner_node.py": 11,
}


def pytest_collection_modifyitems(session, config, items):
    """Slow files first, longest first (a stable sort: within a file and among the rest the order stays)."""
    items.sort(key=lambda item: -SLOW_FILES.get(item.path.name, 0))


@pytest.hookimpl(optionalhook=True)         # a hook of pytest-xdist: unknown without it
def pytest_xdist_auto_num_workers(config):
    """``-n auto``: one worker more than cores (``--maxprocesses`` caps it): see :data:`SLOW_FILES`."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:          # not Linux
        cores = os.cpu_count() or 1
    return cores + 1


# ----------------------------------------------------------------------------- numba kernels compiled once
def pytest_configure(config):
    """The xdist controller starts the kernel warm-up (a cold cache only): :mod:`kernel_warmup`."""
    if not hasattr(config, "workerinput") and config.getoption("dist", "no") != "no":
        config.stash[_WARM_UP] = kernel_warmup.start(config.getoption("numprocesses", 0))


def pytest_unconfigure(config):
    warm_up = config.stash.get(_WARM_UP, None)
    if warm_up is not None:
        for failure in warm_up.finish():    # the workers compiled for themselves: slower, same results
            print(f"\nnote: {failure}", file=sys.stderr)


@pytest.hookimpl(tryfirst=True)
def pytest_runtestloop(session):
    """A worker, collection done, waits for the warm-up before running anything (a no-op without one). Here,
    not in a test's setup: the wait is no test's time, and no test's timeout."""
    if hasattr(session.config, "workerinput"):
        kernel_warmup.wait()


_WARM_UP = pytest.StashKey()
