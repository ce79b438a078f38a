"""Benchmark in the style of Nav2's ``tools/planner_benchmarking``, through the action and Nav2's own client.

Nav2's planner benchmark draws random start/goal pairs on a map and reports,
per planner, the success rate, the path length and the ``planning_time`` of
the ``ComputePathToPose`` result. This does the same against ``brm_planner``
(a child process: ``python -m brm_ros.nodes.planner.node`` with the shipped
parameters files) with ``nav2_simple_commander.BasicNavigator`` as the
client (its ``_getPathImpl``, what ``getPath`` calls, for the full result),
for the planner ids ``brm``, ``minmax`` and ``shortest``, on

* ``office``: the bundled office map and its 9 beacons;
* ``field10`` / ``field20``: a generated 100 m x 100 m obstacle field at
  5 cm cells with ~10 % / ~20 % of the area in random rectangles, beacons on
  a 12 m grid with ~30 % of the grid points left out (gaps) and none inside
  an obstacle.

Reported per map and planner: success on *reachable* pairs (start and goal
free and connected in the inflated free space: scipy's connected components,
independent of the roadmap), median and p95 ``planning_time`` (the action
result: attach, search and the covariance follow-up), path length, predicted goal σ = sqrt(tr Σ_xy)
(the node's ``/diagnostics`` status of that plan, matched by the path's
stamp), and the action round trip − the node's search time (client clock
around ``_getPathImpl``: goal request, acceptance, result request, result),
and − ``planning_time`` (what ROS and the messages add: attach and the
covariance follow-up are in ``planning_time``, not in the search),
also with a plain ``ActionClient`` on a small node of its own (``brm`` only):
BasicNavigator's node holds ~20 action clients, all in every wait set it spins.

``--costmap-updates N``: the node on the Nav2 preset (``config/brm_planner_nav2.yaml``,
``/global_costmap/costmap``) with the office map as an inflated costmap;
a 0.5 m lethal box moves 0.5 m per message along the central corridor, and
each message's incremental roadmap update is timed (the node's ``build_s``
of its ``roadmap`` status, and publish -> that status at the client).

    python benchmarks/bench_nav2_action.py [--maps office field10 field20] [--pairs 40] [--seed 0]
                                           [--samples N] [--costmap-updates 20]

Needs ``nav2_msgs`` and ``nav2_simple_commander`` (``../shared/nav2-tools/install.sh .venv``).
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from PIL import Image
from scipy import ndimage

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))

import rclpy  # noqa: E402
from action_msgs.msg import GoalStatus  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import OccupancyGrid  # noqa: E402
from rclpy.logging import LoggingSeverity  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

try:
    from nav2_simple_commander.robot_navigator import BasicNavigator  # noqa: E402
except ImportError as error:                                           # pragma: no cover
    sys.exit(f"bench_nav2_action: needs nav2_simple_commander and nav2_msgs ({error}); "
             "run ../shared/nav2-tools/install.sh .venv")

from brm_ros.nodes.schemas import load_node_parameters
from brm_ros.parameters.files import load_parameters  # noqa: E402
from brm_ros.planning.world.beacons import load_beacons_yaml  # noqa: E402
from brm_ros.planning.world.occupancy_map import OccupancyMap, load_map_yaml  # noqa: E402
from brm_ros.planning.planner import world_from_parameters  # noqa: E402
from brm_ros.resources import config_file  # noqa: E402
from brm_ros.scenarios.synthetic import rectangles_map  # noqa: E402
from msg_adapters import map_to_occupancy_grid, path_to_poses, xytheta_to_pose  # noqa: E402

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
DEEP = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
TIMEOUT = 600.0
PLANNERS = ("brm", "minmax", "shortest")
#: Answers that mean "not ready yet" while the node starts.
NOT_READY = ("NO_MAP", "NO_BEACONS", "ROADMAP_BUILDING")


# ----------------------------------------------------------------------------- worlds
def obstacle_field(coverage: float, seed: int, size_m: float = 100.0, resolution: float = 0.05) -> OccupancyMap:
    """A square map with random rectangles (2-8 m sides) until ``coverage`` of the area is occupied."""
    count = 10
    while True:
        occupancy_map = rectangles_map(size_m, resolution, obstacles=count, seed=seed)
        if np.mean(occupancy_map.data == 100) >= coverage:
            return occupancy_map
        count += 5


def sparse_grid_beacons(occupancy_map: OccupancyMap, spacing: float, gap: float, seed: int) -> np.ndarray:
    """Beacons on a ``spacing`` grid, each left out with probability ``gap`` or when in an obstacle."""
    rng = np.random.default_rng(seed)
    size = occupancy_map.width * occupancy_map.resolution
    ticks = np.arange(spacing / 2, size, spacing)
    points = np.array([(x, y) for x in ticks for y in ticks])
    keep = rng.random(len(points)) >= gap
    cells = np.floor(points / occupancy_map.resolution).astype(int)
    keep &= occupancy_map.data[cells[:, 1], cells[:, 0]] == 0
    return points[keep]


def write_world(directory: Path, occupancy_map: OccupancyMap, beacons: np.ndarray) -> tuple[Path, Path]:
    """A map_server YAML + PGM and a beacons YAML."""
    pixels = np.where(np.flipud(occupancy_map.data) >= 65, 0, 254).astype(np.uint8)   # image rows top-down
    Image.fromarray(pixels).save(directory / "map.pgm")
    (directory / "map.yaml").write_text(yaml.safe_dump({
        "image": "map.pgm", "resolution": float(occupancy_map.resolution), "origin": [0.0, 0.0, 0.0],
        "negate": 0, "occupied_thresh": 0.65, "free_thresh": 0.196}))
    (directory / "beacons.yaml").write_text(yaml.safe_dump({"beacons": [[float(x), float(y)] for x, y in beacons]}))
    return directory / "map.yaml", directory / "beacons.yaml"


def world_files(name: str, seed: int, directory: Path) -> tuple[Path, Path]:
    if name == "office":
        return config_file("maps/office.yaml"), config_file("maps/office_beacons.yaml")
    coverage = {"field10": 0.10, "field20": 0.20}[name]
    occupancy_map = obstacle_field(coverage, seed)
    return write_world(directory, occupancy_map, sparse_grid_beacons(occupancy_map, 12.0, 0.3, seed + 1))


def random_pairs(map_yaml: Path, beacons_yaml: Path, count: int, seed: int) -> tuple[list, np.ndarray, float]:
    """Free start poses and goals at least 10 m apart; whether each pair is connected in free space."""
    params = load_node_parameters("brm_planner")
    _, beacons = load_beacons_yaml(beacons_yaml)
    world = world_from_parameters(load_map_yaml(map_yaml), beacons, params)
    grid = world.occupancy_map
    labels, _ = ndimage.label(~world.inflated)
    rng = np.random.default_rng(seed)
    size = np.array([grid.width, grid.height]) * grid.resolution
    origin = np.asarray(grid.origin[:2])

    def label(xy):
        col, row = np.floor((xy - origin) / grid.resolution).astype(int)
        return labels[row, col]

    pairs, reachable = [], []
    while len(pairs) < count:
        start, goal = origin + rng.uniform(0, size, 2), origin + rng.uniform(0, size, 2)
        if np.hypot(*(start - goal)) < 10.0 or not (world.is_free(start)[0] and world.is_free(goal)[0]):
            continue
        pairs.append((np.array([*start, rng.uniform(-np.pi, np.pi)]), goal))
        reachable.append(label(start) == label(goal))
    return pairs, np.array(reachable), float(np.mean(world.obstacles))


# ----------------------------------------------------------------------------- node and client
def start_node(overrides: dict, extra_files: tuple = ()) -> subprocess.Popen:
    with tempfile.NamedTemporaryFile("w", prefix="bench_nav2_", suffix=".yaml", delete=False) as file:
        yaml.safe_dump({"brm_planner": {"ros__parameters": overrides}}, file)
    files = [config_file("brm_model.yaml"), config_file("brm_planner.yaml"), *extra_files, file.name]
    command = [sys.executable, "-m", "brm_ros.nodes.planner.node", "--ros-args",
               *[a for f in files for a in ("--params-file", str(f))], "--log-level", "brm_planner:=error"]
    return subprocess.Popen(command, env=os.environ.copy())


def stop_node(process: subprocess.Popen) -> None:
    """SIGINT (ignored when this runs in the background of a shell), then SIGTERM, then SIGKILL."""
    for stop in (lambda: process.send_signal(signal.SIGINT), process.terminate, process.kill):
        stop()
        try:
            process.wait(10)
            return
        except subprocess.TimeoutExpired:
            continue


def stamped(xy, theta: float = 0.0) -> PoseStamped:
    return PoseStamped(header=Header(frame_id="map"), pose=xytheta_to_pose(np.array([xy[0], xy[1], theta])))


class Client:
    """``BasicNavigator`` plus a ``/diagnostics`` subscription on the same node."""

    def __init__(self) -> None:
        self.navigator = BasicNavigator("brm_bench_navigator")
        self.navigator.get_logger().set_level(LoggingSeverity.WARN)
        self.statuses: list = []
        self.navigator.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, DEEP)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        self.statuses.extend((time.perf_counter(), stamp, status) for status in msg.status)

    def spin_until(self, condition, timeout: float = TIMEOUT, what: str = "condition") -> None:
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise TimeoutError(f"{what} not met within {timeout} s")
            rclpy.spin_once(self.navigator, timeout_sec=0.01)

    def get_path(self, start, goal, planner_id: str):
        """(round trip [s], result, status) of one ``_getPathImpl``."""
        clock = time.perf_counter()
        result = self.navigator._getPathImpl(stamped(start[:2], start[2]), stamped(goal), planner_id, True)
        return time.perf_counter() - clock, result, self.navigator.status

    def plan_values(self, stamp) -> dict:
        key = (stamp.sec, stamp.nanosec)

        def find():
            for _, status_stamp, status in self.statuses:
                if status.name == "brm_planner: plan" and status_stamp == key:
                    return {kv.key: kv.value for kv in status.values}
            return None
        self.spin_until(lambda: find() is not None, 30.0, "/diagnostics status of the plan")
        return find()


class LeanClient:
    """A plain ``ActionClient`` on its own small node and executor: the action's floor without
    BasicNavigator's ~20 action clients in every wait set."""

    def __init__(self, client: Client) -> None:
        from nav2_msgs.action import ComputePathToPose
        from rclpy.action import ActionClient
        from rclpy.executors import SingleThreadedExecutor
        self.action = ComputePathToPose
        self.node = rclpy.create_node("brm_bench_lean_client")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.client = ActionClient(self.node, ComputePathToPose, "compute_path_to_pose")
        self.spin_until(self.client.server_is_ready)

    def spin_until(self, condition) -> None:
        deadline = time.monotonic() + TIMEOUT
        while not condition():
            if time.monotonic() > deadline:
                raise TimeoutError("lean client")
            self.executor.spin_once(timeout_sec=0.01)

    def get_path(self, start, goal, planner_id: str):
        goal_msg = self.action.Goal(start=stamped(start[:2], start[2]), goal=stamped(goal), planner_id=planner_id,
                                    use_start=True)
        clock = time.perf_counter()
        sent = self.client.send_goal_async(goal_msg)
        self.spin_until(sent.done)
        result = sent.result().get_result_async()
        self.spin_until(result.done)
        return time.perf_counter() - clock, result.result().result, result.result().status

    def destroy(self) -> None:
        self.client.destroy()
        self.executor.shutdown()
        self.node.destroy_node()


@dataclass
class Row:
    planner: str
    reachable: int = 0
    succeeded: int = 0
    planning_ms: list = field(default_factory=list)
    round_trip_minus_search_ms: list = field(default_factory=list)
    round_trip_minus_planning_ms: list = field(default_factory=list)
    lean_minus_search_ms: list = field(default_factory=list)
    length_m: list = field(default_factory=list)
    sigma_m: list = field(default_factory=list)
    failures: dict = field(default_factory=dict)


def wait_until_planning(client: Client, pair) -> float:
    clock = time.perf_counter()
    while True:
        _, result, status = client.get_path(*pair, "")
        if status == GoalStatus.STATUS_SUCCEEDED or not any(code in result.error_msg for code in NOT_READY):
            return time.perf_counter() - clock
        rclpy.spin_once(client.navigator, timeout_sec=0.5)


def bench_map(client: Client, name: str, args, directory: Path) -> list[Row]:
    map_yaml, beacons_yaml = world_files(name, args.seed, directory)
    pairs, reachable, coverage = random_pairs(map_yaml, beacons_yaml, args.pairs + 3, args.seed)
    overrides = {"map_yaml": str(map_yaml), "beacons_yaml": str(beacons_yaml)}
    if args.samples:
        overrides["roadmap.samples"] = args.samples
    samples = overrides.get("roadmap.samples", load_node_parameters("brm_planner")["roadmap.samples"])
    process = start_node(overrides)
    try:
        ready_s = wait_until_planning(client, pairs[0])
        for pair in pairs[:3]:                                    # warm-up
            client.get_path(*pair, "")
        pairs, reachable = pairs[3:], reachable[3:]
        print(f"\n{name}: {coverage:.1%} obstacles (inflated), {samples} roadmap samples, {len(pairs)} pairs "
              f"({int(reachable.sum())} reachable); node up and roadmap built in {ready_s:.1f} s")
        rows = []
        for planner in PLANNERS:
            row = Row(planner, reachable=int(reachable.sum()))
            for pair, connected in zip(pairs, reachable):
                seconds, result, status = client.get_path(*pair, planner)
                if status != GoalStatus.STATUS_SUCCEEDED:
                    code = result.error_msg.split(":")[0]
                    row.failures[code] = row.failures.get(code, 0) + 1
                    continue
                values = client.plan_values(result.path.header.stamp)
                row.succeeded += int(connected)
                row.planning_ms.append(result.planning_time.sec * 1e3 + result.planning_time.nanosec * 1e-6)
                row.round_trip_minus_search_ms.append(seconds * 1e3 - float(values["search_ms"]))
                row.round_trip_minus_planning_ms.append(seconds * 1e3 - row.planning_ms[-1])
                poses = path_to_poses(result.path)
                row.length_m.append(float(np.sum(np.hypot(*np.diff(poses[:, :2], axis=0).T))))
                row.sigma_m.append(float(np.hypot(float(values["goal_sigma_x_m"]), float(values["goal_sigma_y_m"]))))
            rows.append(row)
        lean = LeanClient(client)
        try:
            for pair, connected in zip(pairs, reachable):
                seconds, result, status = lean.get_path(*pair, PLANNERS[0])
                if status == GoalStatus.STATUS_SUCCEEDED:
                    values = client.plan_values(result.path.header.stamp)
                    rows[0].lean_minus_search_ms.append(seconds * 1e3 - float(values["search_ms"]))
        finally:
            lean.destroy()
        return rows
    finally:
        stop_node(process)


TABLE_HEADER = ("| map | planner | success on reachable | median planning_time | p95 | mean length | "
                "median goal σ | round trip − search (median / p95): BasicNavigator | plain ActionClient | "
                "round trip − planning_time (BasicNavigator) | failures |\n"
                "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |")


def print_table(name: str, rows: list[Row]) -> None:
    for row in rows:
        planning = np.array(row.planning_ms) if row.planning_ms else np.array([np.nan])
        overhead = np.array(row.round_trip_minus_search_ms) if row.round_trip_minus_search_ms else np.array([np.nan])
        failures = ", ".join(f"{code} {n}" for code, n in sorted(row.failures.items())) or "—"
        lean = np.array(row.lean_minus_search_ms)
        lean_text = f"{np.median(lean):.1f} / {np.percentile(lean, 95):.1f} ms" if len(lean) else ""
        print(f"| {name} | {row.planner} | {row.succeeded}/{row.reachable} | {np.median(planning):.1f} ms | "
              f"{np.percentile(planning, 95):.1f} ms | {np.mean(row.length_m or [np.nan]):.1f} m | "
              f"{np.median(row.sigma_m or [np.nan]):.3f} m | {np.median(overhead):.1f} / "
              f"{np.percentile(overhead, 95):.1f} ms | {lean_text} | "
              f"{np.median(row.round_trip_minus_planning_ms or [np.nan]):.1f} ms | {failures} |")


# ----------------------------------------------------------------------------- costmap updates
def office_costmap(box_xy=None) -> OccupancyGrid:
    """The office map as a Nav2 costmap (99 within 0.2 m of a wall, 50 to 0.5 m), with a 0.5 m lethal box."""
    office = load_map_yaml(config_file("maps/office.yaml"))
    lethal = office.data >= 65
    if box_xy is not None:
        lo = np.floor((np.asarray(box_xy) - 0.25) / office.resolution).astype(int)
        hi = np.floor((np.asarray(box_xy) + 0.25) / office.resolution).astype(int)
        lethal[lo[1]:hi[1], lo[0]:hi[0]] = True
    distance = ndimage.distance_transform_edt(~lethal) * office.resolution
    data = np.select([lethal, distance <= 0.2, distance <= 0.5], [100, 99, 50], 0).astype(np.int8)
    data[office.data < 0] = -1
    msg = map_to_occupancy_grid(OccupancyMap(data, office.resolution, office.origin, "map"), Header(frame_id="map"))
    msg.info.resolution = float(np.float32(msg.info.resolution))
    return msg


def bench_costmap(client: Client, updates: int) -> None:
    preset = config_file("brm_planner_nav2.yaml")
    topic = load_parameters(preset, "brm_planner")["map_topic"]
    process = start_node({"beacons_yaml": str(config_file("maps/office_beacons.yaml"))}, (preset,))
    publisher = client.navigator.create_publisher(OccupancyGrid, topic, LATCHED)
    try:
        client.spin_until(lambda: publisher.get_subscription_count() > 0, 60.0, "costmap subscriber")

        def ready_status(since: int, generation: int):
            for received, _, status in client.statuses[since:]:
                values = {kv.key: kv.value for kv in status.values}
                if (status.name == "brm_planner: roadmap" and values.get("event") == "ready"
                        and int(values["generation"]) == generation):
                    return received, values
            return None

        since = len(client.statuses)
        publisher.publish(office_costmap())
        client.spin_until(lambda: ready_status(since, 1) is not None, TIMEOUT, "first roadmap")
        full_s = float(ready_status(since, 1)[1]["build_s"])
        node_s, end_to_end_s = [], []
        for step in range(updates):
            since = len(client.statuses)
            msg = office_costmap((12.0 + 0.5 * step, 12.0))          # along the central corridor
            clock = time.perf_counter()
            publisher.publish(msg)
            client.spin_until(lambda: ready_status(since, step + 2) is not None, TIMEOUT, "updated roadmap")
            received, values = ready_status(since, step + 2)
            node_s.append(float(values["build_s"]))
            end_to_end_s.append(received - clock)
        node_ms, end_ms = np.array(node_s) * 1e3, np.array(end_to_end_s) * 1e3
        print(f"\ncostmap updates on the office map (Nav2 preset, {topic}), a 0.5 m box moved 0.5 m per message, "
              f"{updates} messages; full build {full_s:.2f} s")
        print(f"  incremental update (node build_s): median {np.median(node_ms):.0f} ms, p95 "
              f"{np.percentile(node_ms, 95):.0f} ms, max {node_ms.max():.0f} ms")
        print(f"  publish -> roadmap in use (client): median {np.median(end_ms):.0f} ms, p95 "
              f"{np.percentile(end_ms, 95):.0f} ms")
    finally:
        stop_node(process)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", nargs="+", default=["office", "field10", "field20"],
                        choices=["office", "field10", "field20"])
    parser.add_argument("--pairs", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--samples", type=int, default=0, help="roadmap.samples (0: the shipped value)")
    parser.add_argument("--costmap-updates", type=int, default=0)
    args = parser.parse_args(argv)
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())} (1, 5, 15 min) on {os.cpu_count()} cores")
    rclpy.init()
    client = Client()
    try:
        with tempfile.TemporaryDirectory(prefix="bench_nav2_") as directory:
            tables = []
            for name in args.maps:
                folder = Path(directory) / name
                folder.mkdir()
                tables.append((name, bench_map(client, name, args, folder)))
            print("\n" + TABLE_HEADER)
            for name, rows in tables:
                print_table(name, rows)
        if args.costmap_updates:
            bench_costmap(client, args.costmap_updates)
    finally:
        client.navigator.destroy_node()
        rclpy.try_shutdown()
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())} (1, 5, 15 min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
