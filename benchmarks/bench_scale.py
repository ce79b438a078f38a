"""Benchmark: site-scale maps at 5 cm — build time per phase, peak memory, bytes kept (issue #24).

Generated obstacle fields (a border wall and random rectangles, seeded, 40
rectangles and 23 beacons per hectare, like a public 100 m benchmark map) of
50, 100, 200 and 500 m at 5 cm (1 M to 100 M cells), roadmaps of 400, 2,000
and 8,000 nodes. Every (map, nodes) case runs in its own child process, so
that the peak resident set size (``ru_maxrss`` of the child) is that of the
case alone: the world masks, the roadmap build and one query (attach start
and goal, the default search, a trace of the plan).

Printed per case: cells, edges, steps per edge, CPU seconds per phase (world
masks, sample, connect, transfers, join, query) and in all, the wall-clock
total, peak RSS, and the MB kept per structure (the world's grids, transfers,
edge geometry, sampling state, graph, caches; per-step data only if something
materialised it). The build is single-threaded, so CPU time is what an idle
machine's clock would show; on a shared machine it is the steadier number.
``--json`` keeps every field (wall seconds per phase too); ``--plot`` draws
memory and time against cells and edges (``--replot JSON`` redraws). Goals (issue #24): 200 m at 8,000
nodes ≤ 8 s and ≤ 1 GB, at 400 nodes ≤ 400 MB; transfers at 8,000 nodes on
200 m ≤ 4 s; 500 m at 8,000 nodes < 4 GB.

    python benchmarks/bench_scale.py [--sizes 50 100 200 500] [--nodes 400 2000 8000]
                                     [--json out.json] [--plot out.png] [--replot out.json]
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np

RESOLUTION = 0.05
#: Rectangles and beacons per hectare (the 100 m benchmark map: 40 rectangles, 23 beacons).
OBSTACLES_PER_HA, BEACONS_PER_HA = 40.0, 23.0


def obstacle_field(size_m: float, seed: int):
    """The seeded map and beacons of a ``size_m`` square field (no full-size temporaries beyond the grid)."""
    from brm_ros.scenarios.synthetic import rectangles_map

    hectares = (size_m / 100.0) ** 2
    occupancy_map = rectangles_map(size_m, RESOLUTION, obstacles=int(round(OBSTACLES_PER_HA * hectares)), seed=seed)
    rng = np.random.default_rng(seed + 1)
    count = max(3, int(round(BEACONS_PER_HA * hectares)))
    cells = occupancy_map.data.shape[0]
    picked = []
    while len(picked) < count:                 # rejection sampling: np.argwhere(free) would be 16 B per cell
        rc = rng.integers(1, cells - 1, size=(4 * count, 2))
        rc = rc[occupancy_map.data[rc[:, 0], rc[:, 1]] == 0]
        picked.extend(map(tuple, rc[:count - len(picked)]))
    beacons = occupancy_map.cell_to_world(np.array(picked, float))
    return occupancy_map, beacons


def nbytes(value, seen=None) -> int:
    """Bytes of the numpy arrays reachable from ``value`` (dataclass fields, dicts, tuples), each counted once."""
    seen = set() if seen is None else seen
    if isinstance(value, np.ndarray):
        base = value if value.base is None else value.base
        if id(base) in seen or not isinstance(base, np.ndarray):
            return 0
        seen.add(id(base))
        return int(base.nbytes)
    if isinstance(value, dict):
        return sum(nbytes(v, seen) for v in value.values())
    if isinstance(value, (tuple, list)):
        return sum(nbytes(v, seen) for v in value)
    if hasattr(value, "__dict__"):
        return sum(nbytes(v, seen) for v in vars(value).values())
    return 0


def structure_bytes(roadmap) -> dict:
    """Persistent bytes of the roadmap by structure (MB)."""
    world = roadmap.world
    seen: set = set()
    out = {}
    for name, value in vars(world).items():               # masks, squared distances, regions (once computed)
        out[f"world.{name.strip('_')}"] = nbytes(value, seen)
    out["transfers"] = nbytes(roadmap.transfers, seen)
    out["geometry"] = nbytes(getattr(roadmap, "geometry", None), seen)
    # Per-step arrays: none unless something materialised them (before #24 the roadmap kept them all).
    out["steps"] = nbytes(getattr(roadmap.steps, "_all", roadmap.steps), seen)
    out["sampling"] = nbytes(roadmap.sampling, seen)
    out["graph"] = sum(nbytes(getattr(roadmap, n), seen) for n in ("nodes", "edge_source", "edge_target",
                                                                      "edge_length", "out_start"))
    out["caches"] = nbytes(roadmap.caches, seen) + nbytes(roadmap._node_sweep, seen) + nbytes(roadmap._tree, seen)
    return {k: v / 1e6 for k, v in out.items()}


def run_case(size_m: float, samples: int, seed: int) -> dict:
    """One case in this process: build, one query, the trace; times, peak RSS and bytes kept.

    Seconds are wall clock (``seconds``) and this process's CPU time
    (``cpu_seconds``; the build is single-threaded, so on an idle machine the
    two agree, and on a shared one the CPU time is the better measure).
    """
    from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams, build_roadmap
    from brm_ros.planning.world.planning_world import PlanningWorld

    clock = time.perf_counter()
    occupancy_map, beacons = obstacle_field(size_m, seed)
    map_s = time.perf_counter() - clock
    phase_cpu = {}                                  # CPU clock when each phase reported done

    def progress(phase: str, fraction: float) -> None:
        if phase == "transfers" and fraction < 1.0:
            return
        phase_cpu[phase] = time.process_time()

    load = os.getloadavg()[0]
    clock, cpu = time.perf_counter(), time.process_time()
    world = PlanningWorld(occupancy_map, beacons)
    world_s, world_cpu = time.perf_counter() - clock, time.process_time() - cpu
    clock, cpu = time.perf_counter(), time.process_time()
    roadmap = build_roadmap(world, RoadmapParams(samples=samples, seed=seed), progress)
    build_s, build_end = time.perf_counter() - clock, time.process_time()
    cpu_phases, previous = {}, cpu
    for phase in ("sample", "connect", "transfers"):
        cpu_phases[phase], previous = phase_cpu[phase] - previous, phase_cpu[phase]
    cpu_phases["join"] = build_end - previous
    query_cpu = time.process_time()
    query_s, plan_info = _query(roadmap, size_m)
    query_cpu = time.process_time() - query_cpu
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return {"size_m": size_m, "cells": int(occupancy_map.data.size), "beacons": len(beacons),
            "nodes": roadmap.node_count, "edges": roadmap.edge_count,
            "steps_per_edge": roadmap.mean_steps_per_edge(),
            "seconds": {"map (generate)": map_s, "world": world_s,
                        **{k: float(v) for k, v in roadmap.timing.items()}, "build": build_s, "query": query_s,
                        "total": world_s + build_s + query_s},
            "cpu_seconds": {"world": world_cpu, **cpu_phases, "build": build_end - cpu, "query": query_cpu,
                            "total": world_cpu + build_end - cpu + query_cpu},
            "load_average": [load, os.getloadavg()[0]],
            "peak_rss_mb": usage.ru_maxrss / 1024.0, "kept_mb": structure_bytes(roadmap), **plan_info}


def _query(roadmap, size_m: float) -> tuple[float, dict]:
    """Attach a start and goal near opposite corners, plan with the default method, trace the plan."""
    from brm_ros.planning.errors import PlanningError
    from brm_ros.planning.roadmap.query import attach_query
    from brm_ros.planning.search.dispatch import plan_query
    from brm_ros.planning.search.plan import plan_steps

    clock = time.perf_counter()
    free = roadmap.nodes[roadmap.components() == np.bincount(roadmap.components()).argmax()]
    start = free[np.argmin(free.sum(axis=1))]
    goal = free[np.argmax(free.sum(axis=1))]
    try:
        query = attach_query(roadmap, np.array([start[0], start[1], 0.0]), goal)
        plan = plan_query(query, np.diag([0.05, 0.05, 0.01]))
        trace = plan_steps(query, plan)
        info = {"goal_uncertainty": float(plan.goal_uncertainty), "trace_steps": len(trace)}
    except PlanningError as error:
        info = {"plan_error": str(error)}
    return time.perf_counter() - clock, info


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=float, nargs="+", default=[50, 100, 200, 500])
    parser.add_argument("--nodes", type=int, nargs="+", default=[400, 2000, 8000])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", help="write the results here")
    parser.add_argument("--plot", help="plot memory and time against cells and edges to this image")
    parser.add_argument("--replot", metavar="JSON", help="only plot the results of an earlier --json")
    parser.add_argument("--child", nargs=2, metavar=("SIZE", "NODES"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(run_case(float(args.child[0]), int(args.child[1]), args.seed)))
        return 0
    if args.replot:
        with open(args.replot, encoding="utf-8") as stream:
            plot(json.load(stream), args.plot or "bench_scale.png")
        return 0

    # Compile (or load from numba's cache) every kernel once, outside the measured cases.
    subprocess.run([sys.executable, __file__, "--child", "20", "100"], capture_output=True, env=os.environ)
    results = []
    header = (f"{'map':>6} {'cells':>6} {'nodes':>6} {'edges':>7} {'st/e':>5} {'world':>6} {'sample':>6} "
              f"{'conn':>6} {'transf':>6} {'join':>6} {'query':>6} {'total':>6} {'wall':>6} {'RSS MB':>7}  kept MB")
    print("CPU seconds per phase (wall: the total by the clock)")
    print(header)
    for size in args.sizes:
        for nodes in args.nodes:
            child = subprocess.run([sys.executable, __file__, "--child", str(size), str(nodes), "--seed",
                                    str(args.seed)], capture_output=True, text=True, env=os.environ)
            if child.returncode != 0:
                print(f"{size:>5.0f}m {nodes:>6}: failed ({child.returncode}): {child.stderr.strip()[-300:]}")
                results.append({"size_m": size, "nodes_requested": nodes, "failed": child.stderr[-2000:]})
                continue
            r = json.loads(child.stdout.strip().splitlines()[-1])
            r["nodes_requested"] = nodes
            results.append(r)
            s = r["cpu_seconds"]
            kept = ", ".join(f"{k} {v:.0f}" for k, v in r["kept_mb"].items() if v >= 0.5)
            print(f"{size:>5.0f}m {r['cells'] / 1e6:>5.0f}M {r['nodes']:>6} {r['edges']:>7} "
                  f"{r['steps_per_edge']:>5.1f} {s['world']:>6.2f} {s['sample']:>6.2f} {s['connect']:>6.2f} "
                  f"{s['transfers']:>6.2f} {s['join']:>6.2f} {s['query']:>6.2f} {s['total']:>6.2f} "
                  f"{r['seconds']['total']:>6.2f} {r['peak_rss_mb']:>7.0f}  {kept}", flush=True)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as stream:
            json.dump(results, stream, indent=1)
    if args.plot:
        plot(results, args.plot)
    return 0


def plot(results: list, path: str) -> None:
    """Peak RSS and CPU time (world + build + query): against cells (a line per node count) and against
    edges (a line per map size)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in results if "failed" not in r]
    figure, axes = plt.subplots(2, 2, figsize=(10, 7.5))
    lines = (("cells", "nodes_requested", "{} nodes", "grid cells (5 cm)"),
             ("edges", "size_m", "{:.0f} m map", "directed edges"))
    for column, (x, group, label, xlabel) in enumerate(lines):
        for key in sorted({r[group] for r in ok}):
            rows = sorted((r for r in ok if r[group] == key), key=lambda r: r[x])
            axes[0, column].plot([r[x] for r in rows], [r["peak_rss_mb"] for r in rows], "o-", label=label.format(key))
            axes[1, column].plot([r[x] for r in rows], [r["cpu_seconds"]["total"] for r in rows], "o-",
                                 label=label.format(key))
        axes[0, column].set(xscale="log", yscale="log", xlabel=xlabel, ylabel="peak RSS [MB]")
        axes[1, column].set(xscale="log", yscale="log", xlabel=xlabel, ylabel="world + build + query [CPU s]")
    for ax in axes.flat:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small")
    figure.suptitle("Site-scale maps at 5 cm (benchmarks/bench_scale.py)")
    figure.tight_layout()
    figure.savefig(path, dpi=100)


if __name__ == "__main__":
    sys.exit(main())
