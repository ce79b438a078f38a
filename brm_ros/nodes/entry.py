"""The console entry point shared by the nodes: init, spin until Ctrl-C, clean shutdown."""
from __future__ import annotations

import contextlib
import signal
import sys
import threading
from typing import Callable, Iterator, Optional

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node


def run_node(name: str, make_node: Callable[[], Node], args=None,
             make_executor: Optional[Callable[[], Executor]] = None) -> int:
    """Run one node until shutdown; bad parameters end it with one line on stderr.

    Parameters
    ----------
    name : str
        Executable name for the error line.
    make_node : callable
        Builds the node (after ``rclpy.init``); may raise ``ValueError`` for bad parameters.
    args : list of str, optional
        Command-line arguments (``--ros-args ...``).
    make_executor : callable, optional
        Executor factory (default single-threaded).

    Returns
    -------
    int
        0 on a normal shutdown, 1 on bad parameters.
    """
    rclpy.init(args=args)
    node = None
    executor = (make_executor or SingleThreadedExecutor)()
    try:
        node = make_node()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except _rclpy.RCLError:
        if rclpy.ok():                 # a real error; else a signal shut the context down mid-spin
            raise
    except ValueError as error:
        print(f"{name}: {error}", file=sys.stderr)
        return 1
    except RuntimeError:
        if rclpy.ok():                 # a real error; else Ctrl-C during start-up (the node could not start)
            raise
    finally:
        with _sigint_ignored():
            executor.shutdown()
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    return 0


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """SIGINT ignored while the node tears down (main thread only; restored afterwards).

    ``ros2 launch`` forwards Ctrl-C to its nodes and the terminal sends it to
    the whole process group, so a node gets two. The second tends to arrive
    during the teardown, after rclpy has given SIGINT back to Python: it
    raised KeyboardInterrupt out of ``destroy_node`` (a traceback, exit -2).
    The teardown takes milliseconds; ``ros2 launch`` still escalates to
    SIGTERM if it ever hangs.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        # (None: the previous handler was not set from Python, which cannot reinstall it; Python's own then)
        signal.signal(signal.SIGINT, previous if previous is not None else signal.default_int_handler)
