"""What joining roadmap components costs, and what it buys (issue #18).

For the bundled office and the generated maps of :mod:`brm_ros.scenarios.narrow_passages`
(doors just wider than the robot, warehouse aisles, dead ends; rotated origins), per
sampler: the build time with and without the join (median of ``--repeats`` builds, both
measured in this run), the join's own time, the bridge nodes added, and the share of
random reachable start/goal pairs planned with and without it. Then the demo's query on
the office for roadmap seeds 1..``--seeds``.

    python benchmarks/bench_connectivity.py              # ~3 min on 2 cores
    python benchmarks/bench_connectivity.py --quick      # fewer maps and seeds
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from brm_ros import BeliefPlanner
from brm_ros.planning.world.beacons import load_beacons_yaml
from brm_ros.planning.errors import PlanningError
from brm_ros.planning.world.occupancy_map import load_map_yaml
from brm_ros.planning.planner import (RoadmapParams, SearchParams, default_start_covariance, resolve_parameters,
                                      world_from_parameters)
from brm_ros.planning.roadmap.belief_roadmap import build_roadmap
from brm_ros.planning.search.compiled_search import warm_up
from brm_ros.resources import config_file
from brm_ros.scenarios.narrow_passages import GENERATORS


def reachable_pairs(world, rng, count):
    """Random start/goal cell centres in one free-space region (the planner's own flood fill)."""
    labels = world.free_regions()[0]
    free = np.argwhere(labels > 0)
    pairs = []
    for _ in range(count):
        a = free[rng.integers(len(free))]
        same = free[labels[free[:, 0], free[:, 1]] == labels[a[0], a[1]]]
        b = same[rng.integers(len(same))]
        pairs.append(world.occupancy_map.cell_to_world(np.stack([a, b])))
    return pairs


def measure(occupancy_map, beacons, sampler, seed, samples, repeats, queries):
    values = resolve_parameters(None, {"sampler": sampler, "seed": seed, "samples": samples})
    world = world_from_parameters(occupancy_map, beacons, values)
    params = RoadmapParams.from_parameters(values)
    off = RoadmapParams(**{**params.__dict__, "join_components": False})
    times = {True: [], False: []}
    joins = []
    for _ in range(repeats):
        for join in (False, True):
            clock = time.perf_counter()
            roadmap = build_roadmap(world, params if join else off)
            times[join].append(time.perf_counter() - clock)
            if join:
                joins.append(roadmap.timing.get("join", 0.0))
    planned = {}
    for join in (False, True):
        planner = BeliefPlanner(build_roadmap(world, params if join else off), SearchParams.from_parameters(values),
                                start_covariance=default_start_covariance(values))
        rng = np.random.default_rng(seed)
        ok = 0
        for start, goal in reachable_pairs(world, rng, queries):
            try:
                planner.plan((*start, 0.0), goal)
                ok += 1
            except PlanningError:
                pass
        planned[join] = ok
        if join:
            bridges, components = planner.roadmap.bridge_nodes, planner.roadmap.statistics()["components"]
    return {"off_s": statistics.median(times[False]), "on_s": statistics.median(times[True]),
            "join_ms": 1e3 * statistics.median(joins), "bridges": bridges, "components": components,
            "planned_off": planned[False], "planned_on": planned[True], "queries": queries}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--queries", type=int, default=20)
    parser.add_argument("--seeds", type=int, default=50, help="office demo query for roadmap seeds 1..N")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    warm_up()
    office = load_map_yaml(config_file("maps/office.yaml"))
    _, office_beacons = load_beacons_yaml(config_file("maps/office_beacons.yaml"))
    cases = [("office", office, office_beacons, 400)]
    for name, generate in GENERATORS.items():
        for map_seed in (range(1) if args.quick else range(3)):
            grid, beacons = generate(map_seed)
            cases.append((f"{name}#{map_seed}", grid, beacons, 150))
    print(f"{'map':<22} {'sampler':<13} {'nodes':>5} {'build off':>9} {'build on':>9} {'ratio':>6} "
          f"{'join ms':>7} {'bridges':>7} {'comp.':>5} {'planned off':>11} {'planned on':>10}")
    ratios, bridged_builds = [], []
    for label, grid, beacons, samples in cases:
        for sampler in ("medial_axis", "uniform"):
            for seed in ((1,) if args.quick else (1, 2)):
                row = measure(grid, beacons, sampler, seed, samples, args.repeats, args.queries)
                ratio = row["on_s"] / row["off_s"]
                ratios.append(ratio)
                if row["bridges"]:
                    bridged_builds.append(ratio)
                print(f"{label:<22} {sampler:<13} {samples:>5} {row['off_s']:>8.3f}s {row['on_s']:>8.3f}s "
                      f"{ratio:>6.3f} {row['join_ms']:>7.1f} {row['bridges']:>7d} {row['components']:>5d} "
                      f"{row['planned_off']:>5d}/{row['queries']:<5d} {row['planned_on']:>4d}/{row['queries']:<5d}",
                      flush=True)
    print(f"\nbuild time with / without the join: median {statistics.median(ratios):.3f}, max {max(ratios):.3f} "
          f"over {len(ratios)} builds; builds that needed bridges: median "
          f"{statistics.median(bridged_builds) if bridged_builds else float('nan'):.3f} ({len(bridged_builds)})")
    seeds = 10 if args.quick else args.seeds
    planned, bridged, failed = 0, 0, []
    for seed in range(1, seeds + 1):
        planner = BeliefPlanner.from_files(config_file("maps/office.yaml"), config_file("maps/office_beacons.yaml"),
                                           seed=seed)
        try:
            planner.plan((3.0, 12.0, 0.0), (37.0, 12.0))
            planned += 1
        except PlanningError as error:
            failed.append((seed, str(error)))
        bridged += planner.roadmap.bridge_nodes > 0
    print(f"office demo query (3, 12, 0) -> (37, 12): planned for {planned} of {seeds} roadmap seeds "
          f"({bridged} roadmaps needed bridge nodes){'; failed: ' + str(failed) if failed else ''}")


if __name__ == "__main__":
    main()
