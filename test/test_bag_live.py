"""Live recording and playback between nodes of one process (private rclpy context per test)."""
from __future__ import annotations

import threading
import time
from typing import Callable

import pytest

rclpy = pytest.importorskip("rclpy")
import rclpy.subscription  # noqa: E402

from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from brm_ros.bag import BagReader, BagWriter, Player, QosProfileRecord, record  # noqa: E402

DISCOVERY_TIMEOUT_S = 20.0
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
T0 = 1_700_000_000_000_000_000


class Ros:
    """A private context, an executor, and helpers to spin until something holds."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes = []

    def node(self, name: str):
        node = rclpy.create_node(name, context=self.context)
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def spin_until(self, condition: Callable[[], bool], timeout_s: float = DISCOVERY_TIMEOUT_S) -> bool:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.02)
        return True

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.executor.shutdown()
        for node in self.nodes:
            node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture
def ros():
    session = Ros()
    yield session
    session.close()


def occupancy_grid(value: int):
    from nav_msgs.msg import OccupancyGrid
    grid = OccupancyGrid()
    grid.header.frame_id = "map"
    grid.info.width, grid.info.height, grid.info.resolution = 3, 2, 0.5
    grid.data = [value] * 6
    return grid


def test_record_latched_map_and_stream_then_replay_latches_to_a_late_subscriber(ros, tmp_path):
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import OccupancyGrid

    source = ros.node("source")
    map_publisher = source.create_publisher(OccupancyGrid, "/map", LATCHED)
    map_publisher.publish(occupancy_grid(100))  # published before the recorder exists: it must latch
    pose_publisher = source.create_publisher(PoseStamped, "/goal_pose", QoSProfile(depth=50))

    writer = BagWriter(tmp_path / "live")
    recorder = record(ros.node("recorder"), ["/map", "goal_pose"], writer, discovery_period_s=0.1)
    assert ros.spin_until(lambda: recorder.topics == ["/goal_pose", "/map"]), recorder.missing_topics
    assert ros.spin_until(lambda: pose_publisher.get_subscription_count() > 0)
    assert ros.spin_until(lambda: recorder.message_count >= 1)  # the latched map arrived
    for i in range(20):
        message = PoseStamped()
        message.header.frame_id = f"goal {i}"
        message.pose.position.x = float(i)
        pose_publisher.publish(message)
        ros.spin_for(0.01)
    assert ros.spin_until(lambda: recorder.message_count >= 21)
    recorder.stop()
    writer.close()

    bag = BagReader(tmp_path / "live")
    assert {t.name: t.message_count for t in bag.topics} == {"/map": 1, "/goal_pose": 20}
    (offered,) = bag.topic("/map").offered_qos_profiles
    assert offered.durability == "transient_local" and offered.reliability == "reliable"
    assert bag.topic("/goal_pose").offered_qos_profiles[0].durability == "volatile"
    decoded = list(bag.read_messages())
    assert decoded[0].message == occupancy_grid(100)
    assert [m.message.header.frame_id for m in decoded[1:]] == [f"goal {i}" for i in range(20)]
    assert all(a.stamp_ns <= b.stamp_ns for a, b in zip(decoded, decoded[1:]))

    # the source goes away; the player replays, and only then does a subscriber join
    map_publisher.destroy()
    ros.nodes.remove(source)
    ros.executor.remove_node(source)
    source.destroy_node()
    player = Player(ros.node("player"), bag, rate=5.0)
    stats = player.run()
    assert stats.published == {"/map": 1, "/goal_pose": 20}
    received = []
    late = ros.node("late_subscriber")
    late.create_subscription(OccupancyGrid, "/map", received.append, LATCHED)
    assert ros.spin_until(lambda: received), "the replayed /map did not latch to a late subscriber"
    assert received[0] == occupancy_grid(100)
    player.close()


def test_playback_timing_scales_with_rate(ros, tmp_path):
    from std_msgs.msg import String

    with BagWriter(tmp_path / "timed") as writer:
        writer.add_topic("/tick", String, qos=QosProfileRecord(depth=100))
        for i in range(11):  # 1.0 s of bag time, a message every 0.1 s
            writer.write("/tick", String(data=str(i)), T0 + i * 100_000_000)
    bag = BagReader(tmp_path / "timed")
    arrivals: list[float] = []
    listener = ros.node("listener")
    if hasattr(rclpy.subscription, "MessageInfo"):  # the send time, free of this thread's scheduling
        def on_tick(_, info):
            arrivals.append(info["source_timestamp"] / 1e9)
    else:
        def on_tick(_):
            arrivals.append(time.monotonic())
    listener.create_subscription(String, "/tick", on_tick, QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST))
    player = Player(ros.node("player"), bag, rate=2.0)
    assert player.wait_for_subscribers(DISCOVERY_TIMEOUT_S)
    assert ros.spin_until(lambda: len(listener.get_publishers_info_by_topic("/tick")) > 0)
    thread = threading.Thread(target=player.run)
    thread.start()
    assert ros.spin_until(lambda: len(arrivals) == 11 and not thread.is_alive())
    thread.join()
    spread = arrivals[-1] - arrivals[0]
    assert 0.4 <= spread <= 1.0, f"0.5 s expected at rate 2, got {spread:.3f} s"
    assert 0.45 <= player.stats.wall_time_s <= 1.5
    assert player.stats.bag_time_ns == 1_000_000_000
    player.close()


def test_clock_is_published_with_bag_time(ros, tmp_path):
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    with BagWriter(tmp_path / "clocked") as writer:
        for i in range(5):
            writer.write("/tick", String(data=str(i)), T0 + i * 50_000_000)
    bag = BagReader(tmp_path / "clocked")
    clocks = []
    listener = ros.node("clock_listener")
    listener.create_subscription(Clock, "/clock", lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec),
                                 QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    player = Player(ros.node("player"), bag, publish_clock=True, clock_frequency_hz=100.0)
    assert ros.spin_until(lambda: len(listener.get_publishers_info_by_topic("/clock")) > 0)
    assert player.wait_for_subscribers(DISCOVERY_TIMEOUT_S, topics=[])
    thread = threading.Thread(target=player.run)
    thread.start()
    assert ros.spin_until(lambda: not thread.is_alive() and len(clocks) >= 5)
    thread.join()
    assert player.stats.clock_messages >= 5
    assert all(T0 <= c <= T0 + 200_000_000 for c in clocks)
    assert clocks == sorted(clocks)
    player.close()


def test_record_all_skips_hidden_topics_and_stop_is_clean(ros, tmp_path):
    from std_msgs.msg import String

    source = ros.node("talker")
    visible = source.create_publisher(String, "/chatter", LATCHED)
    hidden = source.create_publisher(String, "/_internal", LATCHED)
    visible.publish(String(data="seen"))
    hidden.publish(String(data="hidden"))
    writer = BagWriter(tmp_path / "all")
    recorder = record(ros.node("recorder_all"), None, writer, discovery_period_s=0.1)
    assert ros.spin_until(lambda: "/chatter" in recorder.topics)
    assert ros.spin_until(lambda: recorder.message_count >= 1)
    recorder.stop()
    recorder.stop()
    writer.close()
    assert "/_internal" not in recorder.topics
    bag = BagReader(tmp_path / "all")
    assert [m.message.data for m in bag.read_messages(["/chatter"])] == ["seen"]


def test_player_rejects_bad_arguments(ros, tmp_path):
    from brm_ros.bag import BagError
    from std_msgs.msg import String

    with BagWriter(tmp_path / "b") as writer:
        writer.write("/a", String(data="x"), T0)
    bag = BagReader(tmp_path / "b")
    node = ros.node("player")
    for rate in (0, -1.0, float("nan"), float("inf")):
        with pytest.raises(BagError, match="rate"):
            Player(node, bag, rate=rate)
    with pytest.raises(BagError, match="no topic '/missing'"):
        Player(node, bag, topics=["/missing"])
