"""Live recording and playback between nodes of one process (private rclpy context per test)."""
from __future__ import annotations

import threading
import time
from typing import Callable

import pytest

rclpy = pytest.importorskip("rclpy", reason="rclpy is not installed (pip install -e '.[ros]')")
import rclpy.subscription  # noqa: E402

from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from brm_ros.bag import BagReader, BagWriter, Player, QosProfileRecord, record  # noqa: E402
import ros_helpers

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
        return ros_helpers.spin_until(self.executor, condition, timeout_s)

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


class FakeClock:
    """Monotonic time that only moves when the player waits (replaces the player module's ``time``)."""

    def __init__(self) -> None:
        self.now_ns = 5_000_000_000

    def monotonic_ns(self) -> int:
        return self.now_ns

    def monotonic(self) -> float:
        return self.now_ns / 1e9


class FakeStop:
    """The player's stop event: ``wait(timeout)`` lets the fake clock run for that long."""

    def __init__(self, clock: FakeClock) -> None:
        self.clock = clock
        self.flag = False

    def wait(self, timeout: float) -> bool:
        self.clock.now_ns += int(round(timeout * 1e9))
        return self.flag

    def is_set(self) -> bool:
        return self.flag

    def set(self) -> None:
        self.flag = True

    def clear(self) -> None:
        self.flag = False


class FakeNode:
    """Just enough of a node for :class:`Player`: publishers that log (topic, fake time, data)."""

    def __init__(self, clock: FakeClock) -> None:
        self.clock = clock
        self.log: list[tuple[str, int, object]] = []

    def create_publisher(self, message_class, topic, qos):
        node = self

        class Publisher:
            def publish(self, data) -> None:
                node.log.append((topic, node.clock.now_ns, data))

            def get_subscription_count(self) -> int:
                return 1

        return Publisher()

    def destroy_publisher(self, publisher) -> None:
        pass


def ticking_bag(path):
    from std_msgs.msg import String

    with BagWriter(path) as writer:
        writer.add_topic("/tick", String, qos=QosProfileRecord(depth=100))
        for i in range(11):  # 1.0 s of bag time, a message every 0.1 s
            writer.write("/tick", String(data=str(i)), T0 + i * 100_000_000)
    return BagReader(path)


@pytest.mark.parametrize("rate", [0.5, 1.0, 2.0, 8.0])
def test_playback_schedule_scales_with_rate(tmp_path, monkeypatch, rate):
    """Publication times on a fake clock: offset / rate after the start, exactly (no wall clock involved)."""
    import brm_ros.bag.player as player_module

    clock = FakeClock()
    monkeypatch.setattr(player_module, "time", clock)
    node = FakeNode(clock)
    player = Player(node, ticking_bag(tmp_path / "timed"), rate=rate)
    player._stop = FakeStop(clock)
    started = clock.now_ns
    stats = player.run()
    ticks = [(t, data) for topic, t, data in node.log if topic == "/tick"]
    assert len(ticks) == 11
    assert [t - started for t, _ in ticks] == [int(i * 100_000_000 / rate) for i in range(11)]
    assert stats.published == {"/tick": 11} and stats.bag_time_ns == 1_000_000_000
    assert stats.wall_time_s == pytest.approx(1.0 / rate, abs=1e-9)


def test_playback_with_clock_never_runs_the_clock_ahead_of_the_next_message(tmp_path, monkeypatch):
    """/clock is bag time (start + rate × elapsed), capped at the next message's stamp when playback falls
    behind: here each publication takes 80 ms of the fake clock while messages are due every 50 ms."""
    import brm_ros.bag.player as player_module

    clock = FakeClock()
    monkeypatch.setattr(player_module, "time", clock)
    node = FakeNode(clock)
    player = Player(node, ticking_bag(tmp_path / "timed"), rate=2.0, publish_clock=True, clock_frequency_hz=100.0)
    player._stop = FakeStop(clock)
    publish_tick = [publisher for name, publisher in player._publishers.items() if name == "/tick"][0].publish

    def slow_publish(data):
        publish_tick(data)
        clock.now_ns += 80_000_000

    player._publishers["/tick"].publish = slow_publish
    started = clock.now_ns
    player.run()
    ticks_before, checked, capped = 0, 0, 0
    for topic, t, message in node.log:
        if topic == "/tick":
            ticks_before += 1
            continue
        stamp = message.clock.sec * 10**9 + message.clock.nanosec
        bag_now = T0 + 2 * (t - started)
        next_stamp = T0 + 100_000_000 * ticks_before
        assert stamp == min(bag_now, next_stamp), (t - started, stamp - T0)
        capped += stamp < bag_now
        checked += 1
    assert ticks_before == 11 and checked >= 11 and capped >= 5
    assert all(T0 <= m.clock.sec * 10**9 + m.clock.nanosec <= T0 + 1_000_000_000
               for topic, _, m in node.log if topic == "/clock")


def test_playback_on_the_graph_delivers_every_message_in_order(ros, tmp_path):
    """The same bag through DDS at rate 2: every tick arrives, in order; the player took at least the
    scaled bag time (a sleep never returns early; an upper bound would depend on the machine's load)."""
    from std_msgs.msg import String

    bag = ticking_bag(tmp_path / "timed")
    received: list[str] = []
    listener = ros.node("listener")
    listener.create_subscription(String, "/tick", lambda m: received.append(m.data),
                                 QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST))
    player = Player(ros.node("player"), bag, rate=2.0)
    assert player.wait_for_subscribers(DISCOVERY_TIMEOUT_S)
    assert ros.spin_until(lambda: len(listener.get_publishers_info_by_topic("/tick")) > 0)
    thread = threading.Thread(target=player.run)
    thread.start()
    assert ros.spin_until(lambda: len(received) == 11 and not thread.is_alive())
    thread.join()
    assert received == [str(i) for i in range(11)]
    assert player.stats.wall_time_s >= 0.5 - 1e-6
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
