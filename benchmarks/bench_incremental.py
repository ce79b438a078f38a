"""Benchmark: incremental roadmap updates vs a full rebuild (issue #8, part 3).

The roadmap benchmark's scenario (bench_roadmap.py): 100 m × 100 m at 0.1 m,
40 rectangles, 30 beacons, 2,000 nodes, k = 10. Two changes:

* one beacon moved by 3 m (update_beacons);
* a 2 m × 2 m box added to the map in open space (update_map).

For each: update time (best of --repeats) against a full rebuild of the changed
world (PlanningWorld construction included for the map change, since the update
builds the new world too), the fraction of transfers recomputed, and whether
the result equals the full rebuild exactly (goal: update ≤ 10 % of a rebuild).

    python benchmarks/bench_incremental.py [--samples 2000] [--repeats 3] [--sampler uniform]
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np


from brm_ros.planning.roadmap.incremental import update_beacons, update_map
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams, build_roadmap
from brm_ros.planning.world.planning_world import PlanningWorld
from brm_ros.scenarios.synthetic import random_free_beacons, rectangles_map

ARRAYS = ("nodes", "edge_source", "edge_target", "edge_length", "out_start", "transfers")
STEP_ARRAYS = ("lengths", "offsets", "states_before", "controls", "states_after", "G", "R", "M", "visible")


def identical(a, b) -> bool:
    """Same graph, bit for bit."""
    return (all(np.array_equal(getattr(a, n), getattr(b, n)) for n in ARRAYS)
            and all(np.array_equal(getattr(a.steps, n), getattr(b.steps, n)) for n in STEP_ARRAYS))


def best_of(repeats: int, run):
    best, result = np.inf, None
    for _ in range(repeats):
        clock = time.perf_counter()
        result = run()
        best = min(best, time.perf_counter() - clock)
    return best, result


def free_box(world: PlanningWorld, size_m: float, rng: np.random.Generator) -> tuple[int, int, int]:
    """(row, col, side) of a size_m × size_m block of free cells (with 1 m of free space around it)."""
    side = int(round(size_m / world.occupancy_map.resolution))
    pad = int(round(1.0 / world.occupancy_map.resolution))
    height, width = world.obstacles.shape
    for _ in range(1000):
        r, c = rng.integers(pad + 1, height - side - pad - 1), rng.integers(pad + 1, width - side - pad - 1)
        if not world.inflated[r - pad:r + side + pad, c - pad:c + side + pad].any():
            return int(r), int(c), side
    raise RuntimeError("no free box found")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--samples", type=int, default=2000)
    parser.add_argument("--k", type=int, default=10)
    parser.add_argument("--beacons", type=int, default=30)
    parser.add_argument("--sampler", default="uniform", choices=("uniform", "medial_axis"))
    parser.add_argument("--tile-size", type=float, default=RoadmapParams.tile_size)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    occupancy_map = rectangles_map(100.0, 0.1, obstacles=40, seed=args.seed,
                                   keep_clear=((5.0, 5.0, 3.0), (95.0, 95.0, 3.0)))
    beacons = random_free_beacons(occupancy_map, args.beacons, seed=args.seed + 1)
    world = PlanningWorld(occupancy_map, beacons)
    params = RoadmapParams(samples=args.samples, k=args.k, seed=args.seed, sampler=args.sampler,
                           tile_size=args.tile_size)
    build_s, roadmap = best_of(1, lambda: build_roadmap(world, params))
    print(f"map 1000x1000 cells (0.1 m), {args.beacons} beacons, sampler {args.sampler}, tiles "
          f"{params.tile_size:g} m: {roadmap.node_count} nodes, {roadmap.edge_count} directed edges, "
          f"{roadmap.mean_steps_per_edge():.1f} steps per edge; first build {build_s:.2f} s")
    rng = np.random.default_rng(args.seed + 7)

    # One beacon moved by 3 m (to a free cell).
    moved = beacons.copy()
    for _ in range(100):
        angle = rng.uniform(0, 2 * np.pi)
        candidate = moved[0] + 3.0 * np.array([np.cos(angle), np.sin(angle)])
        if world.contains(candidate[None])[0] and not world.obstacles[tuple(occupancy_map.world_to_cell(candidate))]:
            moved[0] = candidate
            break
    full_s, full = best_of(args.repeats, lambda: build_roadmap(world.with_beacons(moved), params,
                                                                density=roadmap.density))
    update_s, (updated, stats) = best_of(args.repeats, lambda: update_beacons(roadmap, moved))
    print(f"beacon move (3 m): update {update_s * 1e3:.0f} ms vs full rebuild {full_s:.2f} s "
          f"= {100 * update_s / full_s:.1f} % (goal ≤ 10 %); transfers recomputed "
          f"{stats.transfers_recomputed}/{stats.edge_count} = {100 * stats.transfer_fraction:.1f} %, "
          f"steps updated {stats.steps_updated}; identical to the rebuild: {identical(updated, full)}")

    # A 2 m × 2 m box added in open space.
    r, c, side = free_box(world, 2.0, rng)
    data = occupancy_map.data.copy()
    data[r:r + side, c:c + side] = 100
    changed_map = OccupancyMap(data, occupancy_map.resolution, occupancy_map.origin)

    def rebuild():
        return build_roadmap(PlanningWorld(changed_map, beacons), params, density=roadmap.density)

    full_s, full = best_of(args.repeats, rebuild)
    update_s, (updated, stats) = best_of(args.repeats, lambda: update_map(roadmap, changed_map))
    x, y = occupancy_map.cell_to_world(np.array([[r, c]]))[0] - occupancy_map.resolution / 2
    print(f"map change (2 m x 2 m box at x={x:.1f} m, y={y:.1f} m): update {update_s * 1e3:.0f} ms vs "
          f"full rebuild (world masks + build) {full_s:.2f} s = {100 * update_s / full_s:.1f} % (goal ≤ 10 %); "
          f"transfers recomputed {stats.transfers_recomputed}/{stats.edge_count} = "
          f"{100 * stats.transfer_fraction:.1f} %; identical to the rebuild: {identical(updated, full)}")
    print(f"  tiles resampled {stats.tiles_resampled}, nodes drawn {stats.nodes_resampled} "
          f"(dropped {stats.nodes_removed}), collision checks {stats.pairs_checked} "
          f"(kept pairs re-checked {stats.edges_rechecked}), sight lines re-checked "
          f"{stats.sight_lines_rechecked}, steps updated {stats.steps_updated}, directed edges "
          f"+{stats.edges_added}/-{stats.edges_removed}")
    print("  phases: " + ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in updated.timing.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
