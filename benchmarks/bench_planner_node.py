"""Benchmark: the brm_planner node over loopback DDS on the bundled office map.

The node runs in a child process (``python -m brm_ros.nodes.planner.node``
with the shipped ``config/brm_planner.yaml`` plus ``map_yaml`` /
``beacons_yaml`` of the office map, ``replan_on_belief`` on); this process is
the client. Discovery stays on loopback (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``).

1. ``~/plan`` round trip, and round trip minus the node's search time (issue
   14 goal: median <= 5 ms): sequential GetPlan calls from random free starts
   to the goal room; the node's per-request ``search_ms`` and ``planning_ms``
   (attach + search + following the path) come from its ``/diagnostics``
   status of that call (the one stamped with the response Path's header
   stamp), which the client waits for before the next call. Also the round
   trip of a call rejected before planning (goal in another frame): the ROS
   floor.
2. Replan for a new start belief on the persistent graph (issue 14 goal:
   median <= 30 ms): with an active ``/goal_pose``, publish a new ``belief``
   and time until the ``~/plan`` from that belief arrives (end to end), next
   to the node's planning time.

Imports the installed package (``pip install -e '.[ros]'``); the shipped
config comes from :func:`brm_ros.sim.settings.config_directory`. Prints the
load average before and after: the numbers are only comparable on an idle
machine.

    python benchmarks/bench_planner_node.py [--calls 100] [--replans 30] [--seed 0] [--no-markers]
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
import numpy as np
import yaml

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped  # noqa: E402
from nav_msgs.msg import Path as PathMsg  # noqa: E402
from nav_msgs.srv import GetPlan  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from brm_ros.nodes.schemas import load_node_parameters  # noqa: E402
from brm_ros.planning.world.beacons import load_beacons_yaml  # noqa: E402
from brm_ros.planning.world.occupancy_map import load_map_yaml  # noqa: E402
from brm_ros.planning.planner import world_from_parameters  # noqa: E402
from brm_ros.resources import config_file  # noqa: E402
from msg_adapters import gaussian_to_pose_with_covariance_stamped, path_to_poses, xytheta_to_pose  # noqa: E402

GOAL = (37.0, 12.0)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
DEEP = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
TIMEOUT = 120.0


def free_starts(count: int, seed: int) -> np.ndarray:
    """Random collision-free start poses on the office map (the robot radius of the shipped file)."""
    params = load_node_parameters("brm_planner")
    _, beacons = load_beacons_yaml(config_file("maps/office_beacons.yaml"))
    world = world_from_parameters(load_map_yaml(config_file("maps/office.yaml")), beacons, params)
    grid = world.occupancy_map
    rng = np.random.default_rng(seed)
    starts = []
    while len(starts) < count:
        xy = rng.uniform([0.0, 0.0], [grid.width * grid.resolution, grid.height * grid.resolution])
        if world.is_free(xy)[0] and np.hypot(*(xy - GOAL)) > 5.0:
            starts.append([xy[0], xy[1], rng.uniform(-np.pi, np.pi)])
    return np.array(starts)


class Client:
    def __init__(self) -> None:
        self.node = rclpy.create_node("brm_bench_client")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.client = self.node.create_client(GetPlan, "/brm_planner/plan")
        self.statuses: list = []
        self.plans: list = []
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, DEEP)
        self.node.create_subscription(PathMsg, "/brm_planner/plan",
                                      lambda m: self.plans.append((time.perf_counter(), m)), LATCHED)
        self.belief_pub = self.node.create_publisher(PoseWithCovarianceStamped, "belief", LATCHED)
        self.goal_pub = self.node.create_publisher(PoseStamped, "/goal_pose", 10)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        self.statuses.extend((stamp, status) for status in msg.status)

    def spin_until(self, condition, timeout: float = TIMEOUT, what: str = "condition") -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise TimeoutError(f"{what} not met within {timeout} s")
            self.executor.spin_once(timeout_sec=0.01)

    def call(self, start, goal=GOAL, goal_frame: str = "map") -> tuple[float, PathMsg]:
        request = GetPlan.Request()
        request.start = PoseStamped(header=Header(frame_id="map"), pose=xytheta_to_pose(np.asarray(start)))
        request.goal = PoseStamped(header=Header(frame_id=goal_frame),
                                   pose=xytheta_to_pose(np.array([*goal, 0.0])))
        clock = time.perf_counter()
        future = self.client.call_async(request)
        self.spin_until(future.done, what="~/plan answer")
        return time.perf_counter() - clock, future.result().plan

    def plan_status(self, since: int, trigger: str, stamp=None) -> dict:
        """Values of the first ``brm_planner: plan`` status with this trigger after index ``since``.

        With ``stamp`` (a Path's ``header.stamp``), the status of that very plan: the node stamps a
        plan's status with the plan's header. (Matching by order alone pairs a call with the status
        of the call before, which may still be in flight when the next call starts.)
        """
        key = None if stamp is None else (stamp.sec, stamp.nanosec)

        def find():
            for status_stamp, status in self.statuses[since:]:
                values = {kv.key: kv.value for kv in status.values}
                if (status.name == "brm_planner: plan" and values.get("trigger") == trigger
                        and (key is None or status_stamp == key)):
                    return values
            return None
        self.spin_until(lambda: find() is not None, what=f"/diagnostics status ({trigger})")
        return find()


def summary(name: str, values_ms: np.ndarray, goal_ms: float | None = None) -> str:
    text = (f"{name:<44} median {np.median(values_ms):8.2f} ms   p95 {np.percentile(values_ms, 95):8.2f} ms   "
            f"max {values_ms.max():8.2f} ms")
    if goal_ms is not None:
        text += f"   (goal <= {goal_ms:g} ms: {'met' if np.median(values_ms) <= goal_ms else 'NOT met'})"
    return text


def run(args) -> int:
    starts = free_starts(args.calls + args.replans + 5, args.seed)
    # The overrides in a node-section params file passed last: with the model file's "/**" section, rcl
    # lets the planner file's own values win over "-p" (see README, launch files).
    overrides = {"map_yaml": "maps/office.yaml", "beacons_yaml": "maps/office_beacons.yaml",
                 "replan_on_belief": True, "replan_min_interval": 0.0, "publish_markers": not args.no_markers}
    with tempfile.NamedTemporaryFile("w", prefix="bench_planner_", suffix=".yaml", delete=False) as file:
        yaml.safe_dump({"brm_planner": {"ros__parameters": overrides}}, file)
    command = [sys.executable, "-m", "brm_ros.nodes.planner.node", "--ros-args",
               "--params-file", str(config_file("brm_model.yaml")),
               "--params-file", str(config_file("brm_planner.yaml")),
               "--params-file", file.name,
               "--log-level", "brm_planner:=error"]
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())} (1, 5, 15 min) on {os.cpu_count()} cores")
    node_process = subprocess.Popen(command, env=os.environ.copy())
    rclpy.init()
    client = None
    try:
        client = Client()
        clock = time.perf_counter()
        client.spin_until(client.client.service_is_ready, what="~/plan service")
        ready = False
        while not ready:                                           # the first roadmap is being built
            ready = len(client.call(starts[0])[1].poses) > 0
            if not ready:
                client.executor.spin_once(timeout_sec=0.2)
        print(f"node up and office roadmap built in {time.perf_counter() - clock:.1f} s (child process)")
        for start in starts[1:5]:                                  # warm-up
            since = len(client.statuses)
            client.plan_status(since, "service", client.call(start)[1].header.stamp)

        round_trip, search, planning, failed = [], [], [], 0
        for start in starts[5:5 + args.calls]:
            since = len(client.statuses)
            seconds, path = client.call(start)
            values = client.plan_status(since, "service", path.header.stamp)
            if values["code"] != "OK":
                failed += 1
                continue
            round_trip.append(seconds * 1e3)
            search.append(float(values["search_ms"]))
            planning.append(float(values["planning_ms"]))
        round_trip, search, planning = map(np.array, (round_trip, search, planning))
        print(f"\n~/plan service, {len(round_trip)} sequential calls ({failed} start(s) not plannable):")
        print(summary("round trip", round_trip))
        print(summary("node search time (search_ms)", search))
        print(summary("node planning time (attach + search)", planning))
        print(summary("round trip - search time", round_trip - search, 5.0))
        print(summary("node planning - search (attach, follow path)", planning - search))
        print(summary("round trip - planning time (ROS overhead)", round_trip - planning))
        rejected = np.array([client.call(start, goal_frame="odom")[0] * 1e3 for start in starts[5:5 + args.calls]])
        print(summary("round trip of a rejected call (INVALID_FRAME)", rejected))

        client.belief_pub.publish(gaussian_to_pose_with_covariance_stamped(
            Header(frame_id="map"), starts[0], np.diag([0.01, 0.01, 0.0025])))
        goal = PoseStamped(header=Header(frame_id="map"), pose=xytheta_to_pose(np.array([*GOAL, 0.0])))
        client.spin_until(lambda: client.goal_pub.get_subscription_count() > 0, what="/goal_pose subscriber")
        since = len(client.statuses)
        client.goal_pub.publish(goal)
        client.plan_status(since, "goal")
        latency, node_planning, failed = [], [], 0
        for start in starts[5 + args.calls:]:
            since, count = len(client.statuses), len(client.plans)
            clock = time.perf_counter()
            client.belief_pub.publish(gaussian_to_pose_with_covariance_stamped(
                Header(frame_id="map"), start, np.diag([0.01, 0.01, 0.0025])))
            values = client.plan_status(since, "belief")
            if values["code"] != "OK":
                failed += 1
                continue

            def arrived():
                return any(np.allclose(path_to_poses(m)[0], start, atol=1e-9) for _, m in client.plans[count:])
            client.spin_until(arrived, what="replanned ~/plan")
            received, plan = next((t, m) for t, m in client.plans[count:]
                                  if np.allclose(path_to_poses(m)[0], start, atol=1e-9))
            values = client.plan_status(since, "belief", plan.header.stamp)
            latency.append((received - clock) * 1e3)
            node_planning.append(float(values["planning_ms"]))
        latency, node_planning = np.array(latency), np.array(node_planning)
        print(f"\nreplan on a new belief (persistent office roadmap), {len(latency)} beliefs "
              f"({failed} not plannable):")
        print(summary("node planning time (attach + search)", node_planning))
        print(summary("belief published -> ~/plan received", latency, 30.0))
        print(f"\nload average {' '.join(f'{x:.2f}' for x in os.getloadavg())} (1, 5, 15 min)")
    finally:
        if client is not None:
            client.node.destroy_node()
        rclpy.try_shutdown()
        node_process.send_signal(signal.SIGINT)
        try:
            node_process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            node_process.kill()
            node_process.wait()
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--calls", type=int, default=100, help="measured ~/plan calls")
    parser.add_argument("--replans", type=int, default=30, help="measured belief-triggered replans")
    parser.add_argument("--seed", type=int, default=0, help="random starts")
    parser.add_argument("--no-markers", action="store_true", help="run the node with publish_markers false")
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
