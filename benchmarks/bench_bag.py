"""Benchmark: bag write/read rates through brm_ros.bag, and live play/record rates.

For a bag of N messages (default 10,000) cycling through five of the
project's message types (Odometry, PoseStamped, Range, a 10-pose PoseArray,
DiagnosticArray), prints messages per second for

- write: serialise each message and write it (BagWriter.write);
- write pre-serialised bytes (BagWriter.write_serialized);
- read serialised bytes (BagReader.read_serialized);
- read and decode (BagReader.read_messages);
- live play: Player publishing as fast as it can (rate 1e6), with no
  subscriber, and with one subscriber spun in the same process;
- live record: a publisher sending N messages in a burst, Recorder writing
  what arrives (reliable, keep-last 1000): rate over the time it took.

DDS discovery is kept on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE defaults
to LOCALHOST here).

    python benchmarks/bench_bag.py [--count N] [--no-live]
"""
from __future__ import annotations

import argparse
import os
import tempfile
import threading
import time
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from brm_ros.bag import BagReader, BagWriter  # noqa: E402 - after the discovery range is set

T0 = 1_700_000_000_000_000_000


def sample_cycle() -> list[tuple[str, object]]:
    """Five (topic, message) pairs of the project's types."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import Pose, PoseArray, PoseStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Range

    odom = Odometry(child_frame_id="base_link")
    odom.header.frame_id = "odom"
    odom.pose.covariance = [0.01 * i for i in range(36)]
    goal = PoseStamped()
    goal.header.frame_id = "map"
    goal.pose.position.x = 3.0
    beacons = PoseArray(poses=[Pose() for _ in range(10)])
    beacons.header.frame_id = "map"
    rng = Range(radiation_type=Range.INFRARED, min_range=0.25, max_range=30.0, range=4.5)
    status = DiagnosticArray(status=[DiagnosticStatus(name="brm/planner", message="ok",
                                                      values=[KeyValue(key="ms", value="3.2")])])
    return [("/odom", odom), ("/goal_pose", goal), ("/beacons", beacons), ("/uwb/range", rng),
            ("/diagnostics", status)]


def rate(count: int, seconds: float) -> str:
    return f"{count / seconds:>10,.0f} msg/s  ({count} in {seconds:.3f} s)"


def bench_files(count: int, directory: Path) -> Path:
    from rclpy.serialization import serialize_message

    cycle = sample_cycle()
    start = time.perf_counter()
    with BagWriter(directory / "written") as bag:
        for i in range(count):
            topic, msg = cycle[i % len(cycle)]
            bag.write(topic, msg, T0 + i * 1_000_000)
    write_s = time.perf_counter() - start
    size = (directory / "written" / "written_0.mcap").stat().st_size
    print(f"write (serialise + write)     {rate(count, write_s)}   file {size / 1024:.0f} KiB")

    payloads = [(topic, serialize_message(msg), type(msg)) for topic, msg in cycle]
    start = time.perf_counter()
    with BagWriter(directory / "raw") as bag:
        for topic, _, cls in payloads:
            bag.add_topic(topic, cls)
        for i in range(count):
            topic, data, _ = payloads[i % len(payloads)]
            bag.write_serialized(topic, data, T0 + i * 1_000_000)
    print(f"write pre-serialised bytes    {rate(count, time.perf_counter() - start)}")

    reader = BagReader(directory / "written")
    start = time.perf_counter()
    read = sum(1 for _ in reader.read_serialized())
    print(f"read serialised               {rate(read, time.perf_counter() - start)}")
    start = time.perf_counter()
    decoded = sum(1 for _ in reader.read_messages())
    print(f"read + decode                 {rate(decoded, time.perf_counter() - start)}")
    return directory / "written"


def _wait_until_still(counter, quiet_s: float = 0.5, timeout_s: float = 30.0) -> float:
    """Wait until ``counter()`` stops growing; return the perf_counter time of its last growth."""
    last_value, last_change = counter(), time.perf_counter()
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        time.sleep(0.02)
        value = counter()
        if value != last_value:
            last_value, last_change = value, time.perf_counter()
        elif time.perf_counter() - last_change > quiet_s:
            break
    return last_change


def bench_live(count: int, bag_path: Path, directory: Path) -> None:
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile

    from brm_ros.bag import Player, record

    context = Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    nodes = [rclpy.create_node(name, context=context)
             for name in ("bench_player", "bench_listener", "bench_talker", "bench_recorder")]
    for node in nodes:
        executor.add_node(node)
    player_node, listener, talker, recorder_node = nodes
    spinning = threading.Event()
    spinning.set()

    def spin() -> None:
        while spinning.is_set():
            executor.spin_once(timeout_sec=0.05)

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    try:
        reader = BagReader(bag_path)
        with Player(player_node, reader, rate=1e6) as player:
            stats = player.run()
        print(f"live play, no subscriber      {rate(stats.messages, stats.wall_time_s)}   (all 5 topics)")

        received = [0]
        listener.create_subscription(Odometry, "/odom", lambda _: received.__setitem__(0, received[0] + 1),
                                     QoSProfile(depth=1000))
        with Player(player_node, reader, rate=1e6, topics=["/odom"]) as player:
            player.wait_for_subscribers(20.0)
            stats = player.run()
            _wait_until_still(lambda: received[0])
        print(f"live play, 1 subscriber       {rate(stats.messages, stats.wall_time_s)}   "
              f"(/odom only; the in-process subscriber took {received[0]})")

        writer = BagWriter(directory / "live")
        recorder = record(recorder_node, ["/odom_live"], writer, discovery_period_s=0.1)
        publisher = talker.create_publisher(Odometry, "/odom_live", QoSProfile(depth=1000))
        deadline = time.monotonic() + 20.0
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        message = Odometry()
        start = time.perf_counter()
        for _ in range(count):
            publisher.publish(message)
        publish_s = time.perf_counter() - start
        last = _wait_until_still(lambda: recorder.message_count)
        recorder.stop()
        writer.close()
        print(f"live record, burst            {rate(recorder.message_count, last - start)}   "
              f"({count} published in {publish_s:.3f} s; history 1000, the rest of the burst is lost)")
    finally:
        spinning.clear()
        spinner.join()
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.shutdown(context=context)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=10_000, help="messages in the bag (default 10000)")
    parser.add_argument("--no-live", action="store_true", help="skip the rclpy play/record part")
    args = parser.parse_args()
    if args.count < 1:
        parser.error("--count must be positive")
    with tempfile.TemporaryDirectory() as temporary:
        directory = Path(temporary)
        print(f"bag of {args.count} messages (Odometry, PoseStamped, PoseArray, Range, DiagnosticArray)")
        bag_path = bench_files(args.count, directory)
        if not args.no_live:
            bench_live(args.count, bag_path, directory)


if __name__ == "__main__":
    main()
