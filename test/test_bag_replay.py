"""Replaying a recorded closed-loop bag into a fresh planner and localizer reproduces the run.

``test/data/replay_bag`` (written by ``tools/record_replay_bag.py``) is a
short closed-loop run: the goal, the planner's plan, the simulator's
odometry, ranges and ground truth, and every belief of the localizer, logged
in simulated time.  Its ``scenario.yaml`` names the parameter overrides of
the recording.

A fresh :class:`PlannerNode` and a fresh :class:`LocalizerNode` with those
parameters get the bag's *inputs* from :class:`brm_ros.bag.Player` (real DDS
inside this process), in two steps, as in the recording:

1. the world and the goal (``/map``, ``/beacons``, ``/goal_pose``), once the
   planner's roadmap is built: the planner plans from its current belief,
   the fresh localizer's start belief, which it gets on ``/belief``;
2. the drive (``/odom``, ``/uwb/range``, and ``/clock`` from the player).

The plans must equal the recorded ones (waypoints and arrival times to 1e-9,
predicted covariances to 1e-9 relative) and the beliefs the recorded
``/belief`` messages (means and covariances to 1e-9 relative, matched by
stamp).

Delivery order.  The two sensor topics reach the localizer in no fixed
order.  A range that arrives before the odometry of its stamp waits for it
(the localizer then publishes fewer intermediate beliefs than recorded,
which the comparison allows: the last belief of every stamp must equal the
recorded last one, and every replayed belief must be one of the recorded
beliefs of its stamp, in order).  A range that arrives after the odometry of
a *later* stamp, however, is applied at once, after that later prediction,
and changes the beliefs.  That happens whenever the localizer runs one
control period behind: rclpy's executors take one message per ready
subscription per round, odometry first.  On a loaded machine at 4x it
happens in most runs.  The player therefore reads the bag through a gate
that holds each odometry message until the localizer has taken every
earlier message (flow control, as a replay into a slow consumer needs; the
player is only delayed when the localizer is a whole period behind), and a
late range fails the test.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("rclpy", reason="rclpy is not installed (pip install -e '.[ros]')")

BAG = Path(__file__).resolve().parent / "data" / "replay_bag"
WORLD_AND_GOAL = ["/map", "/beacons", "/goal_pose"]
DRIVE = ["/odom", "/uwb/range"]
#: Generous: the machine may be shared and loaded.
TIMEOUT_S = 60.0
RTOL = 1e-9
#: Recorded on another machine: a few ulps of difference must pass (another CPU, BLAS, libm).
RECORDED_RTOL = 1e-12


def _stamp_ns(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _scenario() -> dict:
    return yaml.safe_load((BAG / "scenario.yaml").read_text())


def _planner_parameters(scenario: dict) -> dict:
    params = dict(scenario["planner"])
    if not Path(params["map_yaml"]).is_absolute():        # scenario.yaml: relative to the bag
        params["map_yaml"] = str((BAG / params["map_yaml"]).resolve())
    return params


@dataclass
class Plan:
    poses: np.ndarray                 # (K, 3)
    arrival_ns: np.ndarray            # (K,) relative to the plan's header
    covariances: np.ndarray           # (K, 3, 3), from ~/plan_covariance
    uncertainty: np.ndarray           # (K,)


@dataclass
class Run:
    plans: list = field(default_factory=list)          # non-empty plans, in order
    goal_beliefs: list = field(default_factory=list)   # (mean, covariance)
    beliefs: list = field(default_factory=list)        # (stamp_ns, mean, covariance), in order


def _plan_of(path, cloud) -> Plan:
    from msg_adapters import cloud_to_covariances, path_to_poses

    poses = path_to_poses(path)
    origin = _stamp_ns(path.header)
    arrival = np.array([_stamp_ns(pose.header) - origin for pose in path.poses], dtype=np.int64)
    cloud_poses, covariances, uncertainty = cloud_to_covariances(cloud)
    assert cloud_poses.shape[0] == poses.shape[0]
    return Plan(poses, arrival, covariances, uncertainty)


def load_recorded() -> Run:
    """Plans and beliefs of the recording."""
    from brm_ros.bag import BagReader
    from msg_adapters import pose_with_covariance_stamped_to_gaussian

    reader = BagReader(BAG)
    run = Run()
    paths = [m.message for m in reader.read_messages(["/brm_planner/plan"]) if len(m.message.poses)]
    clouds = [m.message for m in reader.read_messages(["/brm_planner/plan_covariance"]) if m.message.width]
    assert len(paths) == len(clouds) >= 1
    run.plans = [_plan_of(p, c) for p, c in zip(paths, clouds)]
    run.goal_beliefs = [pose_with_covariance_stamped_to_gaussian(m.message)
                        for m in reader.read_messages(["/brm_planner/goal_belief"])]
    for item in reader.read_messages(["/belief"]):
        mean, covariance = pose_with_covariance_stamped_to_gaussian(item.message)
        run.beliefs.append((_stamp_ns(item.message.header), mean, covariance))
    return run


@pytest.fixture(scope="module")
def recorded() -> Run:
    return load_recorded()


def _wait(condition, what: str, timeout_s: float = TIMEOUT_S) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")
        time.sleep(0.002)


class GatedReader:
    """A :class:`BagReader` for the :class:`Player` that holds each odometry message
    until ``caught_up(odometry_sent, ranges_sent)`` (see the module docstring)."""

    def __init__(self, reader, caught_up) -> None:
        self._reader = reader
        self._caught_up = caught_up
        self.held_s = 0.0          # waiting, mostly within the gap before the odometry is due anyway

    def __getattr__(self, name):
        return getattr(self._reader, name)

    def read_serialized(self, topics=None):
        sent = {"/odom": 0, "/uwb/range": 0}
        for item in self._reader.read_serialized(topics):
            if item.topic == "/odom" and not self._caught_up(sent["/odom"], sent["/uwb/range"]):
                start = time.monotonic()
                _wait(lambda: self._caught_up(sent["/odom"], sent["/uwb/range"]),
                      "the localizer to take the previous period's messages")
                self.held_s += time.monotonic() - start
            if item.topic in sent:
                sent[item.topic] += 1
            yield item


def replay(rate: float) -> tuple[Run, dict]:
    """Play the bag's inputs into a fresh planner and localizer; what they published."""
    import rclpy
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from nav_msgs.msg import Path as PathMessage
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import PointCloud2

    from brm_ros.bag import BagReader, Player
    from brm_ros.nodes.executors import PromptMultiThreadedExecutor
    from brm_ros.nodes.localizer_node import LocalizerNode
    from brm_ros.nodes.planner.node import PlannerNode
    from msg_adapters import pose_with_covariance_stamped_to_gaussian

    scenario = _scenario()
    reader = BagReader(BAG)
    counts = {t.name: t.message_count for t in reader.topics}
    expected_plans = sum(1 for m in reader.read_messages(["/brm_planner/plan"]) if len(m.message.poses))
    run = Run()
    info: dict = {"late_ranges": []}
    got: dict = {"paths": [], "clouds": [], "goal_beliefs": []}
    context = Context()
    rclpy.init(context=context)
    # The executor the nodes run on (brm_ros.nodes.entry.run_node); rclpy's stock one busy-spins while a
    # callback waits for a worker (ros2/rclpy#1452), which cost this replay a core for its whole length.
    executor = PromptMultiThreadedExecutor(num_threads=3, context=context)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    players, nodes = [], []
    try:
        planner = PlannerNode(context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in _planner_parameters(scenario).items()])
        nodes.append(planner)
        localizer = LocalizerNode(context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in scenario["localizer"].items()])
        nodes.append(localizer)

        # Every belief the localizer publishes: hooked at its publisher, since the topic
        # (latched, depth 1) may drop some on the way to a subscriber.
        publish = localizer._belief_pub.publish

        def keep_belief(message):
            mean, covariance = pose_with_covariance_stamped_to_gaussian(message)
            run.beliefs.append((_stamp_ns(message.header), mean, covariance))
            publish(message)

        localizer._belief_pub.publish = keep_belief
        localizer.publish_belief()      # the start belief again (the constructor's went out before the hook)

        # Ranges taken after the odometry of a later stamp (see the module docstring).
        fusion = localizer.fusion
        latest_odometry = [None]
        on_odometry, on_range = fusion.on_odometry, fusion.on_range

        def watch_odometry(stamp, pose):
            latest_odometry[0] = stamp if latest_odometry[0] is None else max(latest_odometry[0], stamp)
            return on_odometry(stamp, pose)

        def watch_range(stamp, beacon, reading):
            if latest_odometry[0] is not None and stamp < latest_odometry[0]:
                info["late_ranges"].append((stamp, latest_odometry[0]))
            return on_range(stamp, beacon, reading)

        fusion.on_odometry, fusion.on_range = watch_odometry, watch_range
        counters = fusion.counters

        def caught_up(odometry_sent: int, ranges_sent: int) -> bool:
            return (counters.odometry >= odometry_sent
                    and counters.ranges_processed + fusion.pending >= ranges_sent)

        probe = rclpy.create_node("replay_probe", context=context)
        nodes.append(probe)
        latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        probe.create_subscription(PathMessage, "/brm_planner/plan", got["paths"].append, latched)
        probe.create_subscription(PointCloud2, "/brm_planner/plan_covariance", got["clouds"].append, latched)
        probe.create_subscription(PoseWithCovarianceStamped, "/brm_planner/goal_belief",
                                  got["goal_beliefs"].append, latched)
        for node in nodes:
            executor.add_node(node)
        spinner.start()

        # Before the goal the planner needs its roadmap and its start belief (from the localizer).
        _wait(lambda: planner.state.graph is not None, "the planner's roadmap")
        _wait(lambda: planner.state.belief is not None, "the planner's start belief")
        info["planner_start_belief"] = (planner.state.belief.mean.copy(), planner.state.belief.covariance.copy())

        # 1. The world and the goal.
        world = Player(probe, reader, rate=rate, topics=WORLD_AND_GOAL)
        players.append(world)
        assert world.wait_for_subscribers(TIMEOUT_S), "no subscriber for the world or the goal"
        world.run()
        _wait(lambda: planner.plans_published >= expected_plans, "the plan")
        _wait(lambda: sum(1 for p in got["paths"] if p.poses) >= expected_plans
              and sum(1 for c in got["clouds"] if c.width) >= expected_plans
              and len(got["goal_beliefs"]) >= expected_plans, "the plan on the latched topics")
        _wait(lambda: fusion.beacons is not None, "the localizer's beacons")
        info["planned_from"] = planner.last_outcome.trigger

        # 2. The drive, with the bag's (simulated) time on /clock.
        gate = GatedReader(reader, caught_up)
        drive = Player(probe, gate, rate=rate, topics=DRIVE, publish_clock=True)
        players.append(drive)
        assert drive.wait_for_subscribers(TIMEOUT_S), "no subscriber for the odometry or the ranges"
        stats = drive.run()
        info["drive_wall_s"] = stats.wall_time_s
        info["published"] = dict(stats.published)
        info["held_s"] = gate.held_s
        _wait(lambda: counters.odometry == counts["/odom"] and counters.ranges_processed == counts["/uwb/range"],
              "the localizer to take every input")
        # Its last callback has returned once one more callback of its (mutually exclusive) group ran.
        done = threading.Event()
        barrier = localizer.create_guard_condition(done.set, callback_group=localizer.default_callback_group)
        barrier.trigger()
        assert done.wait(TIMEOUT_S), "the localizer's callbacks did not finish"
        info["replanned"] = planner.plans_published != expected_plans
        info["outcomes"] = dict(planner.outcomes)
    finally:
        for player in players:
            player.close()
        executor.shutdown()
        spinner.join(timeout=TIMEOUT_S)
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown(context=context)
    run.plans = [_plan_of(p, c) for p, c in zip([p for p in got["paths"] if p.poses],
                                                 [c for c in got["clouds"] if c.width])]
    run.goal_beliefs = [pose_with_covariance_stamped_to_gaussian(m) for m in got["goal_beliefs"]]
    return run, info


# ----------------------------------------------------------------------------- comparisons
def _relative_error(actual, expected) -> float:
    """max |actual - expected| / max |expected| (relative to the array's scale)."""
    expected = np.asarray(expected, dtype=float)
    scale = max(float(np.max(np.abs(expected))), 1e-300)
    return float(np.max(np.abs(np.asarray(actual, dtype=float) - expected))) / scale


def _same_belief(a, b) -> bool:
    return a[0] == b[0] and _relative_error(a[1], b[1]) <= RTOL and _relative_error(a[2], b[2]) <= RTOL


def check_planning(replayed: Run, recorded: Run, info: dict) -> None:
    """One plan, for the replayed goal, from the recorded start belief, equal to the recorded plan."""
    assert info["planned_from"] == "goal" and not info["replanned"], info
    mean, covariance = info["planner_start_belief"]
    assert _same_belief((0, mean, covariance), (0, recorded.beliefs[0][1], recorded.beliefs[0][2]))
    assert len(replayed.plans) == len(recorded.plans)
    for got, want in zip(replayed.plans, recorded.plans):
        assert got.poses.shape == want.poses.shape
        np.testing.assert_allclose(got.poses, want.poses, rtol=0, atol=1e-9)
        np.testing.assert_allclose(got.arrival_ns, want.arrival_ns, rtol=0, atol=1)     # 1 ns
        for k, (c_got, c_want) in enumerate(zip(got.covariances, want.covariances)):
            assert _relative_error(c_got, c_want) <= RTOL, f"predicted covariance at waypoint {k}"
        np.testing.assert_allclose(got.uncertainty, want.uncertainty, rtol=RTOL)
    assert len(replayed.goal_beliefs) == len(recorded.goal_beliefs)
    for (m_got, c_got), (m_want, c_want) in zip(replayed.goal_beliefs, recorded.goal_beliefs):
        assert _relative_error(m_got, m_want) <= RTOL and _relative_error(c_got, c_want) <= RTOL


def check_beliefs(replayed: Run, recorded: Run, info: dict) -> None:
    """Beliefs matched by stamp (see the module docstring)."""
    assert not info["late_ranges"], f"ranges taken after a later odometry (stamp, odometry): {info['late_ranges']}"

    def by_stamp(beliefs):
        groups: dict = {}
        for belief in beliefs:
            groups.setdefault(belief[0], []).append(belief)
        return groups

    want, got = by_stamp(recorded.beliefs), by_stamp(replayed.beliefs)
    assert sorted(got) == sorted(want), "beliefs at other stamps than recorded"
    for stamp, recorded_group in want.items():
        replayed_group = got[stamp]
        assert _same_belief(replayed_group[-1], recorded_group[-1]), f"last belief at {stamp * 1e-9:.1f} s"
        position = 0                       # each replayed belief is a recorded one, in order
        for belief in replayed_group:
            while position < len(recorded_group) and not _same_belief(belief, recorded_group[position]):
                position += 1
            assert position < len(recorded_group), f"a belief at {stamp * 1e-9:.1f} s not in the recording"
            position += 1


# ----------------------------------------------------------------------------- tests
def test_bag_holds_one_small_closed_loop_run(recorded):
    from brm_ros.bag import BagReader

    reader = BagReader(BAG)
    counts = {t.name: t.message_count for t in reader.topics}
    assert reader.size_bytes < 2_000_000
    assert counts["/goal_pose"] == 1 and counts["/map"] == 1 and counts["/beacons"] == 1
    assert counts["/odom"] > 100 and counts["/uwb/range"] > 100
    assert len(recorded.beliefs) == counts["/belief"]
    # Log time is simulated time: the bag ends at the last odometry stamp.
    last_odometry = max(_stamp_ns(m.message.header) for m in reader.read_messages(["/odom"]))
    assert abs(reader.end_time_ns - last_odometry) < 1000
    # The plan starts at the recorded start belief and ends at the scenario's goal.
    np.testing.assert_allclose(recorded.plans[0].poses[0, :2], recorded.beliefs[0][1][:2], atol=1e-6)
    np.testing.assert_allclose(recorded.plans[0].poses[-1, :2], _scenario()["goal"], atol=1e-9)


def _beliefs_fed_directly() -> list:
    """Every belief of a fresh localizer node whose callbacks are called in bag order (no transport)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from brm_ros.bag import BagReader
    from brm_ros.nodes.executors import PromptMultiThreadedExecutor
    from brm_ros.nodes.localizer_node import LocalizerNode
    from msg_adapters import pose_with_covariance_stamped_to_gaussian

    context = Context()
    rclpy.init(context=context)
    beliefs = []
    try:
        node = LocalizerNode(context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in _scenario()["localizer"].items()])
        publish = node._belief_pub.publish

        def keep(message):
            mean, covariance = pose_with_covariance_stamped_to_gaussian(message)
            beliefs.append((_stamp_ns(message.header), mean, covariance))
            publish(message)

        node._belief_pub.publish = keep
        node.publish_belief()
        handlers = {"/beacons": node._on_beacons, "/odom": node._on_odometry, "/uwb/range": node._on_range}
        for item in BagReader(BAG).read_messages(list(handlers)):
            handlers[item.topic](item.message)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    return beliefs


@pytest.fixture(scope="module")
def fed_directly() -> list:
    """One run of :func:`_beliefs_fed_directly`, shared by the two tests below (the second makes another)."""
    return _beliefs_fed_directly()


def test_localizer_fed_the_bag_directly_reproduces_every_recorded_belief(recorded, fed_directly):
    """Without transport (the node's callbacks called in bag order) every recorded belief comes out."""
    beliefs = fed_directly
    assert len(beliefs) == len(recorded.beliefs)
    # The recording was made on another machine: its floating point may differ by an ulp (another CPU's
    # BLAS kernels). Equal to 1e-12 of each array's scale, and the stamps exactly.
    for k, (got, want) in enumerate(zip(beliefs, recorded.beliefs)):
        assert got[0] == want[0], k
        assert _relative_error(got[1], want[1]) <= RECORDED_RTOL, (k, got[1], want[1])
        assert _relative_error(got[2], want[2]) <= RECORDED_RTOL, (k, got[2], want[2])


def test_localizer_fed_the_bag_directly_twice_gives_the_same_beliefs_bit_for_bit(fed_directly):
    """Determinism within one machine: two runs of this process agree to the last bit."""
    first, second = fed_directly, _beliefs_fed_directly()
    assert len(first) == len(second) > 100
    for a, b in zip(first, second):
        assert a[0] == b[0]
        np.testing.assert_array_equal(a[1], b[1])
        np.testing.assert_array_equal(a[2], b[2])


# The replay at the recorded rate (1x) is test_bag_replay_realtime.py: it waits out the
# bag's ~40 s of simulated time, and in a file of its own another worker computes meanwhile.


def test_replay_at_four_times_the_rate_gives_the_same_plans_and_beliefs(recorded):
    replayed, info = replay(rate=4.0)
    check_planning(replayed, recorded, info)
    check_beliefs(replayed, recorded, info)
    # No wall-clock bound on the drive: the gate holds the player until the
    # localizer has taken each period, so on a loaded machine a 4x replay can
    # take longer than the recording. What the test asserts is that the rate
    # does not change the plans and beliefs.
    assert info["drive_wall_s"] > 0.0, info
