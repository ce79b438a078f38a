"""run_node's teardown: a second Ctrl-C (the terminal's, after ros2 launch's) does not cut it short.

``ros2 launch`` forwards SIGINT to its nodes, and a Ctrl-C in the terminal reaches
the whole process group: a node gets two. The second may arrive while the node
tears down, after rclpy has given SIGINT back to Python; the node must still finish
its teardown and exit 0 without a traceback. The child here is a real node on
:func:`brm_ros.nodes.entry.run_node`: a timer sends the first SIGINT, its
``destroy_node`` the second, deterministically inside the teardown.
"""
import os
import subprocess
import sys
import textwrap

import pytest

pytest.importorskip("rclpy", reason="the ROS 2 Python client (the [ros] extra) is not installed")

CHILD = textwrap.dedent("""
    import os, signal, sys
    from rclpy.node import Node
    from brm_ros.nodes.entry import run_node

    class Twice(Node):
        def __init__(self):
            super().__init__("entry_twice")
            self.create_timer(0.2, lambda: os.kill(os.getpid(), signal.SIGINT))   # the first Ctrl-C

        def destroy_node(self):
            os.kill(os.getpid(), signal.SIGINT)                                   # the second, mid-teardown
            super().destroy_node()
            print("torn down", flush=True)

    code = run_node("entry_twice", Twice, [])
    print("SIGINT handled again:", signal.getsignal(signal.SIGINT) is not signal.SIG_IGN, flush=True)
    sys.exit(code)
""")


def test_a_second_sigint_during_teardown_is_ignored_and_the_node_exits_cleanly():
    result = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=60,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    assert result.returncode == 0, result.stdout + result.stderr
    assert "torn down" in result.stdout and "Traceback" not in result.stderr, result.stderr
    assert "SIGINT handled again: True" in result.stdout        # run_node restores what it found
