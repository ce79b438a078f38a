"""``ros2 launch brm_ros <file>`` with the real ROS 2 command line brings up a planner that answers.

The package is installed the way colcon installs it (``setup.py install`` with
scripts in ``lib/brm_ros`` and data in ``share/brm_ros``, see
:func:`packaging_fixtures.install_like_colcon`) into a temporary prefix that is
put first on ``AMENT_PREFIX_PATH``, as ``. install/setup.bash`` does. Then
``ros2 launch`` starts the nodes from that prefix and ``ros2 service call
/brm_planner/plan nav_msgs/srv/GetPlan`` must return a path.

These tests need the ``ros2`` command line with ``ros2 launch`` (ros2cli,
ros2launch, launch_ros) importable in this Python; ``.ci/run`` installs them
from ``../shared/ros2-tools`` when that folder exists. Without them they skip.
DDS discovery stays on loopback in the private domain conftest.py chose (the
child processes inherit both variables).
"""
from __future__ import annotations

import contextlib
import importlib.util
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Optional

import numpy as np
import pytest

from packaging_fixtures import copy_compiled_kernels, copy_project, install_like_colcon, require_build_tools

ROS2_MODULES = ("ros2cli", "ros2launch", "ros2service", "ros2topic", "launch_ros")
#: Discovery on a loaded machine can take seconds; a planner that builds its roadmap, a few more.
SERVICE_DEADLINE_S = 180.0
#: One ``ros2 service call`` (it waits for the service, then for the answer).
CALL_TIMEOUT_S = 60.0
SHUTDOWN_TIMEOUT_S = 20.0
START = (3.0, 12.0)
GOAL = (37.0, 12.0)
POINT = re.compile(r"position=geometry_msgs\.msg\.Point\(x=([-+0-9.eE]+), y=([-+0-9.eE]+)")
#: A position as ``ros2 action send_goal`` prints a result (YAML).
YAML_POINT = re.compile(r"position:\s+x: ([-+0-9.eE]+)\s+y: ([-+0-9.eE]+)")


def _ros2_command() -> Optional[list[str]]:
    """How to run ``ros2`` with this Python, or None when the command line is not installed."""
    if any(importlib.util.find_spec(name) is None for name in ROS2_MODULES):
        return None
    script = Path(sys.executable).with_name("ros2")
    if not script.is_file():
        found = shutil.which("ros2")
        if found is None:
            return None
        script = Path(found)
    # Run the script with this interpreter, whatever its shebang says: the
    # packages this Python sees are the ones the tests installed against.
    return [sys.executable, str(script)]


ROS2 = _ros2_command()
pytestmark = pytest.mark.skipif(
    ROS2 is None, reason="the ros2 command line with `ros2 launch` (ros2cli, ros2launch, launch_ros) is not "
                         "installed in this Python; ../shared/ros2-tools/install.sh .venv or a ROS 2 install "
                         "provides it")


@dataclass(frozen=True)
class ColconInstall:
    """A colcon-style install prefix and the environment of a shell that sourced it."""

    prefix: Path
    env: dict[str, str]


@pytest.fixture(scope="module")
def install(tmp_path_factory) -> ColconInstall:
    """This project installed as colcon does, and the environment that ``. install/setup.bash`` gives."""
    require_build_tools()
    root = tmp_path_factory.mktemp("colcon_like")
    prefix = root / "install" / "brm_ros"
    site_packages = install_like_colcon(copy_project(root / "src" / "brm_ros"), root / "build" / "brm_ros", prefix)
    for executable in ("brm_planner", "brm_sim", "brm_localizer"):
        assert (prefix / "lib" / "brm_ros" / executable).is_file(), executable
    # The launched planners load the checkout's compiled kernels when it has them, rather than
    # compile them first (test_install.py checks the first run of a fresh install).
    copy_compiled_kernels(site_packages)
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(filter(None, [str(prefix), os.environ.get("AMENT_PREFIX_PATH")]))
    env["PYTHONPATH"] = str(site_packages)
    env["ROS_LOG_DIR"] = str(root / "ros_log")
    env["PYTHONUNBUFFERED"] = "1"
    env.pop("PYTEST_CURRENT_TEST", None)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and env["ROS_DOMAIN_ID"]
    return ColconInstall(prefix, env)


class Launched:
    """A ``ros2 launch`` running in its own process group, its output in a file."""

    def __init__(self, arguments: list[str], env: dict[str, str], log: Path) -> None:
        self.log = log
        self._handle = open(log, "w")
        self.process = subprocess.Popen(ROS2 + ["launch", "brm_ros", *arguments], env=env, cwd=log.parent,
                                        stdout=self._handle, stderr=subprocess.STDOUT, start_new_session=True)

    def output(self) -> str:
        return self.log.read_text(errors="replace")

    def stop(self) -> None:
        """SIGINT to the group (ros2 launch shuts its nodes down), then SIGKILL to whatever is left."""
        try:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.process.pid, signal.SIGINT)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.process.wait(SHUTDOWN_TIMEOUT_S)
        finally:
            # The nodes share the group: none may outlive the test.
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait(SHUTDOWN_TIMEOUT_S)
            self._handle.close()


@pytest.fixture
def launch(install, tmp_path) -> Iterator:
    started: list[Launched] = []

    def start(*arguments: str) -> Launched:
        launched = Launched(list(arguments), install.env, tmp_path / f"launch_{len(started)}.log")
        started.append(launched)
        return launched

    yield start
    for launched in started:
        launched.stop()


def _pose(x: float, y: float) -> str:
    return f"{{header: {{frame_id: map}}, pose: {{position: {{x: {x}, y: {y}}}, orientation: {{w: 1.0}}}}}}"


def call_plan_until_a_path(env: dict[str, str], launched: Launched, start: Optional[tuple] = None) -> list:
    """``ros2 service call /brm_planner/plan`` until it returns a non-empty path; its (x, y) points.

    An empty path is a valid answer while the roadmap is being built, so the
    call is repeated until the deadline.
    """
    request = f"{{goal: {_pose(*GOAL)}" + (f", start: {_pose(*start)}" if start else "") + "}"
    deadline = time.monotonic() + SERVICE_DEADLINE_S
    answers = []
    while time.monotonic() < deadline:
        assert launched.process.poll() is None, f"ros2 launch ended:\n{launched.output()[-4000:]}"
        try:
            result = subprocess.run(ROS2 + ["service", "call", "/brm_planner/plan", "nav_msgs/srv/GetPlan", request],
                                    env=env, capture_output=True, text=True, timeout=CALL_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            answers.append("(no answer: the service did not appear or did not answer in time)")
            continue
        answers.append(result.stdout[-1500:] + result.stderr[-1500:])
        # ros2 service call echoes the request first; the path is after "response:".
        _, _, response = result.stdout.partition("response:")
        points = [(float(x), float(y)) for x, y in POINT.findall(response)]
        if result.returncode == 0 and points:
            return points
        time.sleep(1.0)
    pytest.fail(f"no path from /brm_planner/plan within {SERVICE_DEADLINE_S:.0f} s; last answers:\n"
                + "\n".join(answers[-3:]) + f"\n--- ros2 launch output\n{launched.output()[-4000:]}")


def _assert_started_from_the_install(launched: Launched, install: ColconInstall, executables: list[str]) -> None:
    """Every node ``ros2 launch`` started runs the executable of the test's install prefix."""
    output = launched.output()
    for name in executables:
        match = re.search(rf"\[{name}-\d+\]: process started with pid \[(\d+)\]", output)
        assert match, f"{name} not started:\n{output[-3000:]}"
        cmdline = Path(f"/proc/{match.group(1)}/cmdline")
        if cmdline.exists():     # Linux: the command line of the running node
            arguments = cmdline.read_bytes().split(b"\0")
            expected = str(install.prefix / "lib" / "brm_ros" / name).encode()
            assert expected in arguments, arguments


def test_planner_launch_file_brings_up_the_plan_service(install, launch):
    launched = launch("brm_planner.launch.py", "map_yaml:=maps/office.yaml", "beacons_yaml:=maps/office_beacons.yaml")
    points = call_plan_until_a_path(install.env, launched, start=START)
    assert points[0] == pytest.approx(START) and points[-1] == pytest.approx(GOAL)
    assert len(points) >= 3          # the office's goal room is not in a straight line from the lobby
    _assert_started_from_the_install(launched, install, ["brm_planner"])
    output = launched.output()
    assert "map from maps/office.yaml" in output, output[-3000:]
    shipped_params = install.prefix / "share" / "brm_ros" / "config" / "brm_planner.yaml"
    assert f"(default: '{shipped_params}')" in _show_args(install.env, "brm_planner.launch.py")


def test_closed_loop_launch_file_plans_from_the_localizer_belief_on_simulated_time(install, launch):
    launched = launch("brm_closed_loop.launch.py")
    points = call_plan_until_a_path(install.env, launched)     # no start: the planner's current belief
    # The simulated robot starts near (3, 12) and stays until a plan is sent on /brm_planner/plan.
    assert abs(points[0][0] - START[0]) < 0.5 and abs(points[0][1] - START[1]) < 0.5, points[0]
    assert points[-1] == pytest.approx(GOAL)
    _assert_started_from_the_install(launched, install, ["brm_sim", "brm_localizer", "brm_planner"])
    clock = subprocess.run(ROS2 + ["topic", "echo", "--no-daemon", "--once", "/clock", "rosgraph_msgs/msg/Clock"],
                           env=install.env, capture_output=True, text=True, timeout=CALL_TIMEOUT_S)
    assert clock.returncode == 0 and "sec:" in clock.stdout, clock.stdout + clock.stderr
    output = launched.output()
    assert "map from /map, beacons from /beacons" in output, output[-3000:]


def _show_args(env: dict[str, str], launch_file: str) -> str:
    result = subprocess.run(ROS2 + ["launch", "brm_ros", launch_file, "--show-args"], env=env, capture_output=True,
                            text=True, timeout=CALL_TIMEOUT_S)
    assert result.returncode == 0, result.stderr
    return result.stdout


def _lifecycle(env: dict[str, str], *arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run(ROS2 + ["lifecycle", *arguments[:1], "--no-daemon", "--spin-time", "3", *arguments[1:]],
                          env=env,
                          capture_output=True, text=True, timeout=CALL_TIMEOUT_S)


def _lifecycle_state(env: dict[str, str], launched: Launched) -> str:
    """``ros2 lifecycle get /brm_planner`` once the node answers (its state label)."""
    deadline = time.monotonic() + SERVICE_DEADLINE_S
    answer = ""
    while time.monotonic() < deadline:
        assert launched.process.poll() is None, f"ros2 launch ended:\n{launched.output()[-4000:]}"
        result = _lifecycle(env, "get", "/brm_planner")
        answer = result.stdout + result.stderr
        if result.returncode == 0 and "[" in result.stdout:          # "unconfigured [1]"
            return result.stdout.split("[")[0].strip()
        time.sleep(1.0)
    pytest.fail(f"no lifecycle state from /brm_planner: {answer}\n{launched.output()[-3000:]}")


def test_nav2_launch_file_with_autostart_false_leaves_the_node_unconfigured_until_told(install, launch):
    launched = launch("brm_nav2.launch.py", "autostart:=false", "costmap:=false", "map_yaml:=maps/office.yaml",
                      "beacons_yaml:=maps/office_beacons.yaml")
    assert _lifecycle_state(install.env, launched) == "unconfigured"
    assert "autostart is false" in launched.output()
    for transition in ("configure", "activate"):
        for _ in range(10):             # "Node not found" until this call's own discovery has seen it
            result = _lifecycle(install.env, "set", "/brm_planner", transition)
            if "not found" not in result.stderr.lower():
                break
        assert result.returncode == 0 and "successful" in result.stdout.lower(), result.stdout + result.stderr
    assert _lifecycle_state(install.env, launched) == "active"
    points = call_plan_until_a_path(install.env, launched, start=START)
    assert points[0] == pytest.approx(START) and points[-1] == pytest.approx(GOAL)
    _assert_started_from_the_install(launched, install, ["brm_planner"])
    shipped = install.prefix / "share" / "brm_ros" / "config" / "brm_planner_nav2.yaml"
    assert f"(default: '{shipped}')" in _show_args(install.env, "brm_nav2.launch.py")
    if importlib.util.find_spec("nav2_msgs") is not None:            # the Nav2 action, from the command line
        goal = f"{{use_start: true, start: {_pose(*START)}, goal: {_pose(*GOAL)}}}"
        result = subprocess.run(ROS2 + ["action", "send_goal", "/compute_path_to_pose",
                                        "nav2_msgs/action/ComputePathToPose", goal],
                                env=install.env, capture_output=True, text=True, timeout=CALL_TIMEOUT_S)
        assert result.returncode == 0 and "SUCCEEDED" in result.stdout, result.stdout + result.stderr
        found = [(float(x), float(y)) for x, y in YAML_POINT.findall(result.stdout.partition("Result:")[2])]
        assert len(found) == len(points) and np.allclose(found, points, atol=1e-9), (found, points)
