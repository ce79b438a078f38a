"""The brm-bag command line: info in-process, record and play as real processes."""
from __future__ import annotations

import logging
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from brm_ros.bag import BagReader, BagWriter, QosProfileRecord
from brm_ros.cli import bag as cli
import ros_helpers

T0 = 1_700_000_000_000_000_000
TIMEOUT_S = 30.0


def small_bag(path: Path) -> Path:
    from nav_msgs.msg import OccupancyGrid
    from std_msgs.msg import String

    with BagWriter(path) as writer:
        writer.add_topic("/map", OccupancyGrid, qos=QosProfileRecord(depth=1, durability="transient_local"))
        grid = OccupancyGrid()
        grid.info.width, grid.info.height = 2, 1
        grid.data = [0, 100]
        writer.write("/map", grid, T0)
        for i in range(4):
            writer.write("/chatter", String(data=f"hello {i}"), T0 + (i + 1) * 250_000_000)
    return path


def test_info_prints_a_ros2_bag_info_summary(tmp_path, capsys):
    bag = small_bag(tmp_path / "demo")
    assert cli.main(["info", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "Files:             demo_0.mcap" in out
    assert "Storage id:        mcap" in out
    assert "Duration:          1.000000000s" in out
    assert "Messages:          5" in out
    assert f"({T0 // 10**9}.000000000)" in out  # start time, raw seconds
    assert "Topic information: Topic: /chatter | Type: std_msgs/msg/String | Count: 4 | " \
           "Serialization Format: cdr" in out
    assert "Topic: /map | Type: nav_msgs/msg/OccupancyGrid | Count: 1" in out
    assert cli.main(["info", "-v", str(bag / "demo_0.mcap")]) == 0
    assert "QoS: keep_last(1), reliable, transient_local" in capsys.readouterr().out


def test_info_reports_damage_with_a_failing_status(tmp_path, capsys):
    bag = small_bag(tmp_path / "demo")
    data = (bag / "demo_0.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    assert cli.main(["info", str(tmp_path / "cut.mcap")]) == 1
    assert "Problem:" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["record"], "name the topics to record, or use --all"),
    (["record", "--all", "/a"], "give topics or --all, not both"),
    (["play", "/no/such/bag"], "no bag at"),
    (["info", "/no/such/bag"], "no bag at"),
])
def test_bad_input_gives_a_clear_error(argv, message, capsys):
    assert cli.main(argv) == 1
    assert message in capsys.readouterr().err


def test_play_refuses_topics_the_bag_lacks_before_touching_ros(tmp_path, capsys):
    bag = small_bag(tmp_path / "demo")
    assert cli.main(["play", str(bag), "--topics", "/nope"]) == 1
    assert "no topic '/nope'" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["play", "x", "--rate", "0"], ["play", "x", "--rate", "fast"],
                                  ["record", "--duration", "-3", "/a"], ["frobnicate"]])
def test_malformed_arguments_are_usage_errors(argv):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv)
    assert exit_info.value.code == 2


def test_discovery_range_defaults_to_localhost(monkeypatch, caplog):
    monkeypatch.delenv(cli.DISCOVERY_VARIABLE, raising=False)
    with caplog.at_level(logging.INFO, logger="brm-bag"):
        cli.ensure_local_discovery()
    assert os.environ[cli.DISCOVERY_VARIABLE] == "LOCALHOST"
    assert "LOCALHOST" in caplog.text
    monkeypatch.setenv(cli.DISCOVERY_VARIABLE, "SUBNET")
    cli.ensure_local_discovery()
    assert os.environ[cli.DISCOVERY_VARIABLE] == "SUBNET"  # an explicit choice is kept


#: ``python -c`` program: brm-bag's main, with the recorder saying on stderr how many messages it has
#: written so far (so the test waits for the messages instead of sleeping and hoping they arrived).
COUNTING_RECORDER = """
import sys
from brm_ros.bag import recorder
from brm_ros.cli import bag

original = recorder.Recorder._on_message

def counting(self, topic, data):
    original(self, topic, data)
    print(f"test-hook: {self.message_count} messages written", file=sys.stderr, flush=True)

recorder.Recorder._on_message = counting
sys.exit(bag.main(sys.argv[1:]))
"""


class Process:
    """brm-bag in a child process (inheriting the loopback-only DDS settings), stderr watched."""

    def __init__(self, *args: str, cwd: Path, program: str | None = None) -> None:
        assert os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST"
        command = ["-c", program, *args] if program else ["-m", "brm_ros.cli.bag", *args]
        self.popen = subprocess.Popen([sys.executable, *command], cwd=cwd,
                                      stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      text=True, env=dict(os.environ))
        self.lines: queue.Queue[str] = queue.Queue()
        self.log: list[str] = []
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        for line in self.popen.stderr:
            self.lines.put(line)

    def wait_for_line(self, fragment: str, timeout_s: float = TIMEOUT_S) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.1)
            except queue.Empty:
                if self.popen.poll() is not None and self.lines.empty():
                    return False
                continue
            self.log.append(line)
            if fragment in line:
                return True
        return False

    def interrupt_and_wait(self) -> int:
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)
        try:
            return self.popen.wait(timeout=TIMEOUT_S)
        finally:
            self.kill()

    def kill(self) -> None:
        if self.popen.poll() is None:
            self.popen.kill()
            self.popen.wait()


@pytest.fixture
def ros():
    rclpy = pytest.importorskip("rclpy", reason="rclpy is not installed (pip install -e '.[ros]')")
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("cli_test", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def spin_until(condition, timeout_s=TIMEOUT_S) -> bool:
        return ros_helpers.spin_until(executor, condition, timeout_s)

    yield node, spin_until
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=context)


def test_record_process_stops_cleanly_on_ctrl_c(tmp_path, ros):
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import String

    node, spin_until = ros
    latched = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    publisher = node.create_publisher(String, "/chatter", latched)
    for i in range(3):
        publisher.publish(String(data=f"latched {i}"))
    recorder = Process("record", "-o", "recorded", "/chatter", cwd=tmp_path, program=COUNTING_RECORDER)
    try:
        assert recorder.wait_for_line("recording /chatter"), "".join(recorder.log)
        assert spin_until(lambda: publisher.get_subscription_count() > 0)
        # The latched messages have reached the recorder's writer (it says so), then Ctrl-C.
        assert recorder.wait_for_line("test-hook: 3 messages written"), "".join(recorder.log)
        assert recorder.interrupt_and_wait() == 0
    finally:
        recorder.kill()
    bag = BagReader(tmp_path / "recorded")
    assert (tmp_path / "recorded" / "metadata.yaml").is_file()
    assert [m.message.data for m in bag.read_messages()] == ["latched 0", "latched 1", "latched 2"]
    assert bag.topic("/chatter").offered_qos_profiles[0].durability == "transient_local"


def test_play_process_latches_and_keeps_alive_until_ctrl_c(tmp_path, ros):
    from nav_msgs.msg import OccupancyGrid
    from rclpy.qos import DurabilityPolicy, QoSProfile

    node, spin_until = ros
    bag = small_bag(tmp_path / "demo")
    maps = []
    node.create_subscription(OccupancyGrid, "/map", maps.append,
                             QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    player = Process("play", str(bag), "--rate", "4", "--clock", "--keep-alive", cwd=tmp_path)
    try:
        assert player.wait_for_line("Published 5 messages"), "".join(player.log)
        assert player.wait_for_line("Keeping publishers up")
        assert spin_until(lambda: len(maps) == 1), "/map did not latch from brm-bag play"
        assert list(maps[0].data) == [0, 100]
        assert player.popen.poll() is None  # still up
        assert player.interrupt_and_wait() == 0
    finally:
        player.kill()
