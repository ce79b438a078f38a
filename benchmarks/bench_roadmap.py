"""Benchmark: roadmap build and searches on a 100 m × 100 m map.

Map 100 m × 100 m at 0.1 m resolution with 40 rectangular obstacles, 30
beacons, 2,000 nodes, k = 10 (issue goals: build ≤ 5 s, brm search ≤ 0.2 s,
brm-ekf / brm ≥ half the mean steps per edge, peak memory ≤ 1 GB). Prints
build time by phase, the search time of every method (best of --repeats, same
query), the brm-ekf / brm ratio measured in this run, and peak memory.

    python benchmarks/bench_roadmap.py [--samples 2000] [--repeats 3]
"""
from __future__ import annotations

import argparse
import resource
import sys
import time

import numpy as np


from brm_ros.planning.roadmap.query import attach_query
from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams, build_roadmap
from brm_ros.planning.search.dispatch import METHODS, plan_query
from brm_ros.planning.world.planning_world import PlanningWorld
from brm_ros.scenarios.synthetic import random_free_beacons, rectangles_map


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=2000)
    parser.add_argument("--k", type=int, default=10)
    parser.add_argument("--beacons", type=int, default=30)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    start, goal = np.array([5.0, 5.0, 0.0]), np.array([95.0, 95.0])
    occupancy_map = rectangles_map(100.0, 0.1, obstacles=40, seed=args.seed,
                                   keep_clear=((start[0], start[1], 3.0), (goal[0], goal[1], 3.0)))
    beacons = random_free_beacons(occupancy_map, args.beacons, seed=args.seed + 1)
    clock = time.perf_counter()
    world = PlanningWorld(occupancy_map, beacons)
    world_s = time.perf_counter() - clock
    clock = time.perf_counter()
    roadmap = build_roadmap(world, RoadmapParams(samples=args.samples, k=args.k, seed=args.seed))
    build_s = time.perf_counter() - clock
    print(f"map 1000x1000 cells (0.1 m), {args.beacons} beacons, {roadmap.node_count} nodes, "
          f"{roadmap.edge_count} directed edges, {roadmap.mean_steps_per_edge():.1f} EKF steps per edge")
    print(f"build: world masks {world_s:.2f} s | sample {roadmap.timing['sample']:.2f} s | "
          f"connect {roadmap.timing['connect']:.2f} s | transfers {roadmap.timing['transfers']:.2f} s | "
          f"total {build_s + world_s:.2f} s (goal ≤ 5 s)")

    query = attach_query(roadmap, start, goal)
    covariance = np.diag([0.05, 0.05, 0.01])
    results = {}
    for method in METHODS:
        plan_query(query, covariance, method)          # warm caches (padded EKF blocks, Dijkstra setup)
        best = np.inf
        for _ in range(args.repeats):
            plan = plan_query(query, covariance, method)
            best = min(best, plan.search_s)
        results[method] = (best, plan)
    print(f"{'method':<9} {'search [s]':>10} {'expansions':>10} {'goal tr Σ':>10} {'length [m]':>10}")
    for method, (seconds, plan) in results.items():
        print(f"{method:<9} {seconds:>10.4f} {plan.expansions:>10d} {plan.goal_uncertainty:>10.4g} "
              f"{plan.length_m:>10.1f}")
    brm, ekf = results["brm"], results["brm-ekf"]
    identical = brm[1].nodes == ekf[1].nodes and np.allclose(brm[1].covariances, ekf[1].covariances, rtol=1e-9)
    ratio = ekf[0] / brm[0]
    print(f"brm-ekf / brm = {ratio:.1f}x with {roadmap.mean_steps_per_edge():.1f} steps per edge "
          f"(goal ≥ {roadmap.mean_steps_per_edge() / 2:.1f}x); answers identical: {identical}")
    print(f"brm search {brm[0]:.3f} s (goal ≤ 0.2 s); build of all transfers = "
          f"{roadmap.timing['transfers'] / ekf[0]:.2f} brm-ekf searches")
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory (max RSS) {peak_mb:.0f} MB (goal ≤ 1024 MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
