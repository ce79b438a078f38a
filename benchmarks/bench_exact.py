"""Benchmark: the exact label-correcting search against brm on the 2,000-node map.

Same scenario as ``bench_roadmap.py`` (100 m × 100 m, 0.1 m cells, 40
rectangles, 30 beacons, 2,000 nodes, k = 10). Over random start / goal queries
(roadmap nodes at least ``--min-distance`` apart) it runs ``brm`` and then
``exact`` in the configurations below, and reports per configuration: how
often exact is strictly better than brm (goal uncertainty), the goal
uncertainty ratio exact / brm (median and best), the search time ratio
exact / brm (exact's time includes its own brm incumbent search), and how
often the search completed (proved optimality) within its label budget.

Configurations (``--budgets`` and ``--tolerances`` change them):

* default settings: label_budget 20,000, ε = 1e-5;
* no label budget, time limit 9 × the brm search time of that query
  (anytime: the best plan when time is up; packaging the plan adds a little);
* ε = 1e-4 (coarser dominance).

A last table runs brm with the collision-probability bound δ (``--delta``),
once per bound of :mod:`brm_ros.planning.search.collision_risk` (``block``, the
default, and the ``isotropic`` one it replaced, evaluated by the same table
code; each starts from empty tables), and reports how many queries stay
feasible, the time to fill the risk tables on first use versus later queries,
and the table entries computed.

    python benchmarks/bench_exact.py [--queries 20] [--seed 0]
    python benchmarks/bench_exact.py --samples 200      # same map, a 200-node roadmap
    python benchmarks/bench_exact.py --skip-exact       # only the collision-bound table
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np


from brm_ros.planning.search.collision_risk import BOUNDS
from brm_ros.planning.roadmap.query import attach_query
from brm_ros.planning.roadmap.belief_roadmap import PlanningError, RoadmapParams, build_roadmap
from brm_ros.planning.search.dispatch import plan_query
from brm_ros.planning.world.planning_world import PlanningWorld
from brm_ros.scenarios.synthetic import random_free_beacons, rectangles_map


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=2000)
    parser.add_argument("--k", type=int, default=10)
    parser.add_argument("--beacons", type=int, default=30)
    parser.add_argument("--queries", type=int, default=20)
    parser.add_argument("--min-distance", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--budget", type=int, default=20_000)
    parser.add_argument("--coarse-tolerance", type=float, default=1e-4)
    parser.add_argument("--delta", type=float, default=0.1)
    parser.add_argument("--skip-exact", action="store_true", help="skip the exact configurations")
    args = parser.parse_args(argv)

    start, goal = np.array([5.0, 5.0, 0.0]), np.array([95.0, 95.0])
    occupancy_map = rectangles_map(100.0, 0.1, obstacles=40, seed=args.seed,
                                   keep_clear=((start[0], start[1], 3.0), (goal[0], goal[1], 3.0)))
    beacons = random_free_beacons(occupancy_map, args.beacons, seed=args.seed + 1)
    world = PlanningWorld(occupancy_map, beacons)
    clock = time.perf_counter()
    roadmap = build_roadmap(world, RoadmapParams(samples=args.samples, k=args.k, seed=args.seed))
    print(f"map 100 m x 100 m, {args.beacons} beacons, {roadmap.node_count} nodes, {roadmap.edge_count} edges, "
          f"built in {time.perf_counter() - clock:.1f} s")
    covariance = np.diag([0.05, 0.05, 0.01])

    rng = np.random.default_rng(args.seed + 7)
    queries = []
    while len(queries) < args.queries:
        a, b = rng.choice(roadmap.node_count, 2, replace=False)
        if np.linalg.norm(roadmap.nodes[a] - roadmap.nodes[b]) < args.min_distance:
            continue
        query = attach_query(roadmap, [*roadmap.nodes[a] + 0.05, rng.uniform(-np.pi, np.pi)], roadmap.nodes[b] - 0.05)
        try:
            brm = plan_query(query, covariance, "brm")
        except PlanningError:
            continue
        queries.append((query, brm))
    # Best-of-two brm times (the first run of a query also warms caches).
    brm_times = [min(brm.search_s, plan_query(query, covariance, "brm").search_s) for query, brm in queries]

    configs = [] if args.skip_exact else [
        (f"budget {args.budget // 1000}k, eps 1e-5", lambda t: dict(label_budget=args.budget)),
        ("no budget, eps 1e-5, time limit 9x brm",
         lambda t: dict(label_budget=10 ** 9, max_planning_time=9 * t)),
        (f"budget {args.budget // 1000}k, eps {args.coarse_tolerance:g}",
         lambda t: dict(label_budget=args.budget, dominance_tolerance=args.coarse_tolerance)),
    ]
    print(f"\n{len(queries)} queries (start/goal >= {args.min_distance:.0f} m apart); brm search: "
          f"median {np.median(brm_times):.3f} s, max {np.max(brm_times):.3f} s")
    header = (f"{'exact configuration':<38} {'better':>7} {'gain if better':>14} {'ratio med':>9} {'ratio min':>9} "
              f"{'time/brm med':>12} {'time/brm max':>12} {'<=10x':>6} {'complete':>8} {'labels med':>10}")
    print(header)
    print("-" * len(header))
    for name, options in configs:
        ratios, times, complete, labels = [], [], [], []
        for (query, brm), t_brm in zip(queries, brm_times):
            try:
                exact = plan_query(query, covariance, "exact", **options(t_brm))
            except PlanningError as error:          # TIMEOUT before the incumbent: counts as no improvement
                ratios.append(1.0)
                times.append(np.inf)
                complete.append(False)
                labels.append(0)
                print(f"  query failed: {error}")
                continue
            ratios.append(exact.goal_uncertainty / brm.goal_uncertainty)
            times.append(exact.search_s / t_brm)
            complete.append(exact.complete)
            labels.append(exact.labels_created)
        ratios, times = np.array(ratios), np.array(times)
        better = int(np.sum(ratios < 1 - 1e-9))
        gain = f"{100 * np.mean(1 - ratios[ratios < 1 - 1e-9]):.2f} %" if better else "-"
        print(f"{name:<38} {better:>3d}/{len(queries):<3d} {gain:>14} {np.median(ratios):>9.4f} {ratios.min():>9.4f} "
              f"{np.median(times):>12.1f} {times.max():>12.1f} {int(np.sum(times <= 10)):>3d}/{len(queries):<2d} "
              f"{int(np.sum(complete)):>4d}/{len(queries):<3d} {int(np.median(labels)):>10d}")

    print(f"\ncollision bound delta = {args.delta:g} (brm), per bound (tables start empty):")
    for bound in BOUNDS:
        for query, _ in queries:                       # empty tables: the first query fills them
            query.caches.pop("collision_risk", None)
        roadmap.caches.pop("collision_risk", None)
        feasible, first, later, slower = 0, None, [], []
        for (query, brm), t_brm in zip(queries, brm_times):
            clock = time.perf_counter()
            try:
                plan = plan_query(query, covariance, "brm", max_collision_probability=args.delta,
                                  collision_bound=bound)
                feasible += 1
                slower.append(plan.goal_uncertainty / brm.goal_uncertainty)
            except PlanningError:
                pass
            seconds = time.perf_counter() - clock
            if first is None:
                first = seconds
            else:
                later.append(seconds / t_brm)
        entries = roadmap.caches["collision_risk"]["entry"][2].entries_computed
        print(f"  {bound:<9}: feasible {feasible}/{len(queries)}; goal uncertainty vs unconstrained brm: median "
              f"{np.median(slower) if slower else float('nan'):.3f}; first query {first:.2f} s (fills tables), "
              f"later queries {np.median(later):.1f}x brm time; {entries} table entries computed "
              f"({roadmap.edge_count} edges)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
