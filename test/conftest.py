"""Test-wide setup: keep DDS discovery on loopback before anything imports rclpy."""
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
