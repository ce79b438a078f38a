"""Benchmark: the timings the test suite used to assert, printed instead (issue #12).

Wall-clock bounds fail on a loaded or slower machine, so the tests now check
what the timings stood for deterministically (same answers, work counted,
schedules on a fake clock), and this script prints the times themselves:

- msg_adapters: a 2000 x 2000 OccupancyGrid converted both ways (was "< 0.5 s"
  each in test_msg_adapters);
- collision.segments_free: 20,000 segments on an office-sized 800 x 480 grid
  (was "< 20 s" in test_collision);
- speed experiment at --quick size: brm-ekf / brm search-time ratio per query
  (was "> 2" in test_experiments; the tests now assert equal expansions and
  the EKF steps per edge);
- bag playback at rate 2 on the ROS graph: the spread of the 11 ticks' send
  times and the player's wall time (was 0.4-1.0 s and 0.45-1.5 s in
  test_bag_live; the schedule is now tested on a fake clock). Skipped with
  --no-live or without rclpy.

The incremental-update vs full-rebuild times (was ``build_s < full_s`` in
test_planner_state) are printed by bench_incremental.py.

DDS discovery is kept on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE defaults
to LOCALHOST here).

    python benchmarks/bench_test_timings.py [--repeats N] [--no-live]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

T0 = 1_700_000_000_000_000_000


def best_of(repeats: int, run) -> float:
    best = np.inf
    for _ in range(max(1, repeats)):
        clock = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - clock)
    return best


def grid_conversion(repeats: int) -> None:
    from std_msgs.msg import Header

    from brm_ros.planning.world.occupancy_map import OccupancyMap
    from msg_adapters import map_to_occupancy_grid, occupancy_grid_to_map

    cells = np.random.default_rng(1).integers(-1, 101, size=(2000, 2000)).astype(np.int8)
    occupancy = OccupancyMap(cells, 0.05, (0.0, 0.0, 0.0), "map")
    header = Header(frame_id="map")
    message = map_to_occupancy_grid(occupancy, header)
    to_grid = best_of(repeats, lambda: map_to_occupancy_grid(occupancy, header))
    to_map = best_of(repeats, lambda: occupancy_grid_to_map(message))
    print(f"2000x2000 grid: map -> OccupancyGrid {to_grid * 1e3:.0f} ms, OccupancyGrid -> map "
          f"{to_map * 1e3:.0f} ms (best of {repeats}; the test used to require < 500 ms each)")


def segment_batch(repeats: int) -> None:
    from brm_ros.planning.world.collision import segments_free
    from brm_ros.planning.world.occupancy_map import OccupancyMap

    grid = OccupancyMap(np.zeros((480, 800), np.int8), 0.05)
    blocked = np.zeros((480, 800), bool)
    blocked[:, 400] = True
    rng = np.random.default_rng(0)
    p0 = rng.uniform([0.1, 0.1], [19.9, 23.9], size=(20000, 2))
    p1 = rng.uniform([0.1, 0.1], [39.9, 23.9], size=(20000, 2))
    seconds = best_of(repeats, lambda: segments_free(grid, blocked, p0, p1))
    print(f"segments_free, 20,000 segments on 800x480 cells: {seconds:.2f} s (best of {repeats}; "
          f"the test used to require < 20 s)")


def speed_ratio() -> None:
    from brm_ros.experiments import speed

    cfg = speed.config(quick=True)
    rows = [row for task in speed.tasks(cfg) for row in speed.speed_trial(task)]
    for row in rows:
        if row.get("error"):
            print(f"  speed {row['size_m']:.0f} m query {row['query']}: {row['error']}")
            continue
        print(f"  speed {row['size_m']:.0f} m query {row['query']}: brm {row['brm_search_s'] * 1e3:.2f} ms, "
              f"brm-ekf {row['brm_ekf_search_s'] * 1e3:.2f} ms, ratio {row['ratio']:.1f} "
              f"({row['steps_per_edge']:.1f} EKF steps per edge, {row['brm_expansions']} expansions)")
    ratios = [row["ratio"] for row in rows if not row.get("error")]
    if ratios:
        print(f"speed experiment (--quick): brm-ekf / brm search time {min(ratios):.1f}x to {max(ratios):.1f}x "
              f"(the test used to require > 2x)")


def live_playback() -> None:
    try:
        import rclpy
        import rclpy.subscription
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile
        from std_msgs.msg import String
    except ImportError as exc:
        print(f"bag playback: skipped (rclpy unavailable: {exc})")
        return
    from brm_ros.bag import BagReader, BagWriter, Player, QosProfileRecord

    with tempfile.TemporaryDirectory() as folder:
        with BagWriter(Path(folder) / "timed") as writer:
            writer.add_topic("/tick", String, qos=QosProfileRecord(depth=100))
            for i in range(11):
                writer.write("/tick", String(data=str(i)), T0 + i * 100_000_000)
        bag = BagReader(Path(folder) / "timed")
        context = Context()
        rclpy.init(context=context)
        executor = SingleThreadedExecutor(context=context)
        try:
            listener = rclpy.create_node("bench_listener", context=context)
            publisher_node = rclpy.create_node("bench_player", context=context)
            executor.add_node(listener)
            arrivals: list[float] = []
            if hasattr(rclpy.subscription, "MessageInfo"):
                def on_tick(_, info):
                    arrivals.append(info["source_timestamp"] / 1e9)
            else:
                def on_tick(_):
                    arrivals.append(time.monotonic())
            listener.create_subscription(String, "/tick", on_tick,
                                         QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST))
            player = Player(publisher_node, bag, rate=2.0)
            if not player.wait_for_subscribers(20.0):
                print("bag playback: no subscriber matched within 20 s")
                return
            deadline = time.monotonic() + 20.0
            while not listener.get_publishers_info_by_topic("/tick") and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.02)
            thread = threading.Thread(target=player.run)
            thread.start()
            deadline = time.monotonic() + 20.0
            while (len(arrivals) < 11 or thread.is_alive()) and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.02)
            thread.join()
            spread = arrivals[-1] - arrivals[0] if len(arrivals) >= 2 else float("nan")
            print(f"bag playback at rate 2 (1.0 s of bag): {len(arrivals)}/11 ticks, send-time spread "
                  f"{spread:.3f} s (ideal 0.500), player wall time {player.stats.wall_time_s:.3f} s")
            player.close()
        finally:
            executor.shutdown()
            rclpy.shutdown(context=context)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-live", action="store_true", help="skip the playback on the ROS graph")
    args = parser.parse_args(argv)
    grid_conversion(args.repeats)
    segment_batch(args.repeats)
    speed_ratio()
    if not args.no_live:
        live_playback()
    print("incremental update vs full rebuild: python benchmarks/bench_incremental.py")
    return 0


if __name__ == "__main__":
    sys.exit(main())
