"""``brm-bag``: record, play and inspect rosbag2-compatible MCAP bags without rosbag2.

Usage::

    brm-bag record [-o OUT] [--duration S] (--all | TOPIC ...)
    brm-bag play BAG [--rate R] [--topics T ...] [--clock [HZ]] [--loop] [--delay S] [--keep-alive]
    brm-bag info BAG [--verbose]

``record`` and ``play`` join the ROS graph.  When ``ROS_AUTOMATIC_DISCOVERY_RANGE``
is unset they set it to ``LOCALHOST`` (and say so), keeping DDS discovery on
this machine; set it yourself (e.g. ``SUBNET``) to reach other hosts.
"""
from __future__ import annotations

import argparse
import logging
import math
import os
import signal
import sys
import threading
import time
from datetime import datetime
from typing import Any, Sequence

from brm_ros.bag.errors import BagError

_LOG = logging.getLogger("brm-bag")
DISCOVERY_VARIABLE = "ROS_AUTOMATIC_DISCOVERY_RANGE"


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return value


def _non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be zero or a positive number")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The ``brm-bag`` argument parser."""
    parser = argparse.ArgumentParser(
        prog="brm-bag", description="Record, play and inspect rosbag2 MCAP bags.")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    commands.required = True

    record = commands.add_parser("record", help="record topics into a new bag directory")
    record.add_argument("topics", nargs="*", metavar="TOPIC", help="topics to record")
    record.add_argument("-a", "--all", action="store_true", help="record every topic with a publisher")
    record.add_argument("-o", "--output", help="bag directory to create (default: rosbag2_<date>-<time>)")
    record.add_argument("--duration", type=_positive_float, metavar="S",
                        help="stop after S seconds (default: until Ctrl-C)")
    record.add_argument("--include-hidden", action="store_true",
                        help="with --all, also record hidden topics (a name part starting with _)")
    record.add_argument("--exclude", nargs="+", default=[], metavar="TOPIC", help="topics not to record")
    record.add_argument("--depth", type=int, default=1000, metavar="N",
                        help="subscription history depth; bursts larger than this are lost (default 1000)")
    record.add_argument("--compression", choices=("none", "zstd", "lz4"), default="none",
                        help="MCAP chunk compression (default: none, as rosbag2)")
    record.set_defaults(handler=_record)

    play = commands.add_parser("play", help="publish a bag's messages")
    play.add_argument("bag", metavar="BAG", help="bag directory or .mcap file")
    play.add_argument("-r", "--rate", type=_positive_float, default=1.0, help="speed factor (default 1.0)")
    play.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics")
    play.add_argument("--clock", nargs="?", type=_positive_float, const=40.0, default=None, metavar="HZ",
                      help="publish /clock with the bag time (at HZ while idle, default 40)")
    play.add_argument("-l", "--loop", action="store_true", help="play again and again until Ctrl-C")
    play.add_argument("-d", "--delay", type=_non_negative_float, default=0.0, metavar="S",
                      help="wait S seconds after creating publishers, so subscribers can connect")
    play.add_argument("--keep-alive", action="store_true",
                      help="after playing, keep the publishers up (latched topics stay available) until Ctrl-C")
    play.set_defaults(handler=_play)

    info = commands.add_parser("info", help="describe a bag")
    info.add_argument("bag", metavar="BAG", help="bag directory or .mcap file")
    info.add_argument("-v", "--verbose", action="store_true", help="also list offered QoS profiles")
    info.set_defaults(handler=_info)
    return parser


def ensure_local_discovery() -> None:
    """Default ``ROS_AUTOMATIC_DISCOVERY_RANGE`` to ``LOCALHOST`` (with a log line)."""
    if not os.environ.get(DISCOVERY_VARIABLE):
        os.environ[DISCOVERY_VARIABLE] = "LOCALHOST"
        _LOG.info("%s was unset; using LOCALHOST (DDS discovery stays on this machine)",
                  DISCOVERY_VARIABLE)


class _Ros:
    """A private rclpy context with one node and a single-threaded executor."""

    def __init__(self, node_name: str) -> None:
        ensure_local_discovery()
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context)
        try:
            self.node = rclpy.create_node(node_name, context=self.context)
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
        except BaseException:
            rclpy.shutdown(context=self.context)
            raise

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        if self.context.ok():
            self._rclpy.shutdown(context=self.context)


class _TerminationFlag:
    """Turns SIGTERM into a flag (SIGINT stays KeyboardInterrupt)."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self._previous: Any = None

    def __enter__(self) -> "_TerminationFlag":
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGTERM, lambda *_: self.event.set())
        return self

    def __exit__(self, *exc_info: Any) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGTERM, self._previous)


def _record(args: argparse.Namespace) -> int:
    from brm_ros.bag.writer import BagWriter

    if args.all and args.topics:
        raise BagError("give topics or --all, not both")
    if not args.all and not args.topics:
        raise BagError("name the topics to record, or use --all")
    if args.depth < 1:
        raise BagError(f"--depth must be at least 1, got {args.depth}")
    output = args.output or datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
    writer = BagWriter(output, compression=args.compression)
    try:
        ros = _Ros("brm_bag_recorder")
    except BaseException:
        writer.close()
        raise
    from brm_ros.bag.recorder import Recorder

    recorder = None
    try:
        recorder = Recorder(ros.node, writer, None if args.all else args.topics,
                            include_hidden=args.include_hidden, exclude=args.exclude, depth=args.depth)
        print(f"Recording to {writer.path} (Ctrl-C to stop)", file=sys.stderr)
        deadline = None if args.duration is None else time.monotonic() + args.duration
        with _TerminationFlag() as terminated:
            while not terminated.event.is_set() and (deadline is None or time.monotonic() < deadline):
                ros.executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass  # Ctrl-C ends a recording normally
    finally:
        missing = recorder.missing_topics if recorder else []
        if recorder is not None:
            recorder.stop()
        ros.close()
        writer.close()
    for topic in missing:
        _LOG.warning("topic %s never appeared; nothing recorded for it", topic)
    print(f"Recorded {writer.message_count} messages on {len(writer.topics)} topics into {writer.path}",
          file=sys.stderr)
    return 0


def _play(args: argparse.Namespace) -> int:
    from brm_ros.bag.reader import BagReader

    reader = BagReader(args.bag)
    for problem in reader.problems:
        _LOG.warning("%s", problem)
    if args.topics:
        for topic in args.topics:
            reader.topic(topic)  # a clear error for a topic the bag does not have
    ros = _Ros("brm_bag_player")
    from brm_ros.bag.player import Player

    player = None
    try:
        player = Player(ros.node, reader, rate=args.rate, topics=args.topics,
                        publish_clock=args.clock is not None, clock_frequency_hz=args.clock or 40.0,
                        loop=args.loop)
        selected = sum(reader.topic(t).message_count for t in player.topics)
        print(f"Playing {reader.path}: {selected} messages on {len(player.topics)} topics, "
              f"{reader.duration_ns / 1e9:.3f} s at rate {args.rate:g}", file=sys.stderr)
        with _TerminationFlag() as terminated:
            watcher = threading.Thread(target=lambda: terminated.event.wait() and player.stop(), daemon=True)
            watcher.start()
            if args.delay:
                terminated.event.wait(args.delay)
            if terminated.event.is_set():
                return 0
            stats = player.run()
            print(f"Published {stats.messages} messages in {stats.wall_time_s:.3f} s", file=sys.stderr)
            if args.keep_alive and not terminated.event.is_set():
                print("Keeping publishers up (Ctrl-C to quit)", file=sys.stderr)
                while not terminated.event.wait(0.2):
                    pass
            terminated.event.set()  # release the watcher
    except KeyboardInterrupt:
        return 0
    finally:
        if player is not None:
            player.close()
        ros.close()
    return 0


def _info(args: argparse.Namespace) -> int:
    from brm_ros.bag.info import format_bag_info
    from brm_ros.bag.reader import BagReader

    reader = BagReader(args.bag)
    print(format_bag_info(reader, verbose=args.verbose))
    return 1 if reader.problems else 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``brm-bag``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not logging.getLogger().handlers:
        logging.basicConfig(level=logging.INFO, format="[brm-bag] %(levelname)s: %(message)s")
    try:
        return args.handler(args)
    except BagError as exc:
        print(f"brm-bag: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
