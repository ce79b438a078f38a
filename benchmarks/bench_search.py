"""Benchmark: the belief searches on one roadmap, against a shortest-path search (issue 14).

For each map and roadmap size (default: the bundled office map and a
generated 100 m x 100 m map, 500 / 2,000 / 8,000 nodes, the shipped
parameters of ``config/brm_planner.yaml``), on the same roadmap and the same
start/goal pairs (far apart, random free positions):

* ``brm`` by the compiled loop (``plan_query(..., compiled=True)``);
* ``shortest``: scipy's (compiled) Dijkstra on edge lengths, then the
  covariance along its path;
* ``brm`` by the Python reference loop (``compiled=False``): the plans are
  asserted equal (same nodes and edges, covariances to 1e-12);
* ``brm-ekf``, the sequential-EKF baseline (same plans, asserted to 1e-9).

Then (#22) ``bounded`` at two bounds per pair, next to brm and shortest
(:func:`bounded_table`; ``--bounded-only`` runs just that section).

Times are ``Plan.search_s`` (the search only) and the whole ``plan_query``
call (search + covariance along the path + packaging), best of
``--repeats`` per pair, median over the pairs; every ratio is computed from
numbers of this run. Issue 14's goals: brm search <= 20x the Dijkstra search
at 2,000 nodes, <= 20 ms absolute.

Then, in fresh subprocesses: the first call's JIT compilation (empty
``NUMBA_CACHE_DIR``) against a later process loading the cached machine code,
for the compiled segment checks and the compiled search. With ``--old-tree``
(a checkout of the commit before heading-exact propagation, e.g.
``git worktree add /tmp/brm-old 2b3a1cf``), the reference loop's search time
now and then, on the same map, size and pairs (each tree's own parameters).

Imports the installed package (``pip install -e .``); prints the load average
(the numbers are only comparable on an idle machine).

    python benchmarks/bench_search.py [--sizes 500 2000 8000] [--maps office synthetic]
                                      [--pairs 3] [--repeats 3] [--old-tree /tmp/brm-old]
"""
from __future__ import annotations

import argparse
import inspect
import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time

import numpy as np

from brm_ros.planning.search import compiled_search
from brm_ros.planning.roadmap.query import attach_query
from brm_ros.planning.roadmap.belief_roadmap import PlanningError, RoadmapParams, build_roadmap
from brm_ros.planning.search.dispatch import plan_query
from brm_ros.planning.search.plan import step_covariances

COVARIANCE = np.diag([0.01, 0.01, 0.0025])
GOAL_RATIO = 20.0
GOAL_MS = 20.0
SCALE_RATIO = 10.0          # issue 22: brm / Dijkstra search at every roadmap size up to 20,000 nodes

def make_world(spec: dict):
    """A map with beacons and the shipped parameters: the bundled office map, the generated 100 m map with
    30 beacons, a generated 30 m x 50 m warehouse with 20 beacons (``--maps warehouse``), or the indoor /
    campus experiments' maps (``--maps indoor campus``).

    Its source also runs in the subprocesses (``spec`` = {"map": ..., "seed": ...}), so an older
    checkout builds the same world with its own parameters.
    """
    from brm_ros.planning.world.beacons import load_beacons_yaml
    from brm_ros.planning.world.occupancy_map import load_map_yaml
    from brm_ros.planning.planner import world_from_parameters
    from brm_ros.scenarios.synthetic import random_free_beacons, rectangles_map
    try:                                      # model file + planner file (this package)
        from brm_ros.nodes.schemas import load_node_parameters
        from brm_ros.resources import config_directory
        config, params = config_directory(), load_node_parameters("brm_planner")
    except ImportError:                       # an older checkout: one planner file
        from brm_ros.parameters.files import load_parameters
        from brm_ros.sim.settings import config_directory
        config = config_directory()
        params = load_parameters(config / "brm_planner.yaml")
    if spec["map"] == "office":
        ids, beacons = load_beacons_yaml(config / "maps" / "office_beacons.yaml")
        occupancy_map = load_map_yaml(config / "maps" / "office.yaml")
    elif spec["map"] == "indoor":             # the indoor experiment's map (paper Fig. 7)
        from brm_ros.experiments import maps
        occupancy_map, beacons, ids = maps.indoor_map(), maps.INDOOR_BEACONS, None
    elif spec["map"] == "warehouse":          # issue 22's 30 m x 50 m warehouse: racks, 1-1.5 m aisles
        from brm_ros.scenarios.narrow_passages import warehouse
        occupancy_map, beacons = warehouse(spec["seed"], resolution=0.05, size_m=(30.0, 50.0), rotated=False,
                                           beacons=20)
        ids = None
    elif spec["map"] == "campus":             # the campus experiment's quick 400 m map and street lights
        from brm_ros.experiments import campus, maps
        occupancy_map = maps.campus_map(size=400.0, resolution=1.0)
        lights = campus.street_light_positions(campus.street_lines(400.0))
        beacons = maps.clustered_beacons(occupancy_map, lights, per_cluster=1, spread=campus.STREET_LIGHT_SPREAD,
                                         seed=spec["seed"])
        ids = None
    else:
        occupancy_map = rectangles_map(100.0, 0.1, obstacles=40, seed=spec["seed"])
        beacons, ids = random_free_beacons(occupancy_map, 30, seed=spec["seed"] + 1), None
    return world_from_parameters(occupancy_map, beacons, params, beacon_ids=ids), params


#: Reference-loop brm search times on one roadmap, in whichever package is importable (a subprocess).
REFERENCE_WORKER = inspect.getsource(make_world) + textwrap.dedent('''
    import inspect, json, sys, time
    import numpy as np
    import brm_ros
    from brm_ros.planning.roadmap.query import attach_query
    from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams, build_roadmap
    from brm_ros.planning.search.dispatch import plan_query

    spec = json.loads(sys.argv[1])
    world, params = make_world(spec)
    values = {k[len("roadmap."):]: v for k, v in params.items() if k.startswith("roadmap.")}
    known = set(inspect.signature(RoadmapParams).parameters)
    values = {k: v for k, v in values.items() if k in known}
    values["samples"] = spec["samples"]
    roadmap = build_roadmap(world, RoadmapParams(**values))
    options = {"compiled": False} if "compiled" in inspect.signature(plan_query).parameters else {}
    out = {"package": brm_ros.__file__, "nodes": roadmap.node_count, "edges": roadmap.edge_count, "pairs": []}
    for start, goal in spec["pairs"]:
        query = attach_query(roadmap, start, goal)
        best, plan = float("inf"), None
        for _ in range(spec["repeats"]):
            plan = plan_query(query, np.diag([0.01, 0.01, 0.0025]), "brm", **options)
            best = min(best, plan.search_s)
        out["pairs"].append({"search_s": best, "expansions": int(plan.expansions), "nodes": len(plan.nodes)})
    print(json.dumps(out))
''')

#: First-call cost of the compiled kernels in a fresh process (NUMBA_CACHE_DIR set by the caller).
JIT_WORKER = textwrap.dedent('''
    import json, time
    clock = time.perf_counter()
    import numpy as np
    from brm_ros.planning.world import collision
    from brm_ros.planning.search import compiled_search
    from brm_ros.planning.roadmap.query import attach_query
    from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams, build_roadmap
    from brm_ros.planning.search.dispatch import plan_query
    from brm_ros.planning.world.occupancy_map import OccupancyMap
    from brm_ros.planning.world.planning_world import PlanningWorld
    imported = time.perf_counter() - clock
    data = np.zeros((100, 200), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    data[40:60, 50:150] = 100
    world = PlanningWorld(OccupancyMap(data, 0.1, (0.0, 0.0, 0.0)), np.array([[5.0, 2.0], [15.0, 8.0], [10.0, 9.0]]))
    p0, p1 = np.array([[1.0, 1.0]]), np.array([[19.0, 9.0]])
    times = {"import_s": imported}
    for name in ("segments_first_s", "segments_second_s"):
        clock = time.perf_counter(); world.segments_free(p0, p1); times[name] = time.perf_counter() - clock
    roadmap = build_roadmap(world, RoadmapParams(sampler="uniform", samples=60, k=6, seed=1))
    query = attach_query(roadmap, [1.5, 1.5, 0.0], [18.5, 8.5])
    for name in ("search_first_s", "search_second_s"):
        clock = time.perf_counter()
        plan_query(query, np.diag([0.01, 0.01, 0.0025]), "brm", compiled=True)
        times[name] = time.perf_counter() - clock
    print(json.dumps(times))
''')


def free_pairs(world, count: int, seed: int) -> list:
    """``count`` (start pose, goal) pairs of free positions at least 60 % of the map's diagonal apart."""
    rng = np.random.default_rng(seed)
    width, height = world.occupancy_map.size_m
    diagonal = np.hypot(width, height)

    def free_point():
        while True:
            xy = rng.uniform([0.0, 0.0], [width, height])
            if world.is_free(xy)[0]:
                return xy
    pairs = []
    while len(pairs) < count:
        start, goal = free_point(), free_point()
        if np.hypot(*(goal - start)) >= 0.6 * diagonal:
            pairs.append(([float(start[0]), float(start[1]), float(rng.uniform(-np.pi, np.pi))],
                          [float(goal[0]), float(goal[1])]))
    return pairs


def roadmap_parameters(params: dict, samples: int) -> RoadmapParams:
    """The shipped ``roadmap.*`` parameters with another sample count."""
    return RoadmapParams(**{**RoadmapParams.from_parameters(params).__dict__, "samples": int(samples)})


def best_of(query, method: str, repeats: int, **options):
    """(best search_s, best whole plan_query seconds, plan)."""
    best_search, best_total, plan = np.inf, np.inf, None
    for _ in range(repeats):
        clock = time.perf_counter()
        plan = plan_query(query, COVARIANCE, method, **options)
        best_total = min(best_total, time.perf_counter() - clock)
        best_search = min(best_search, plan.search_s)
    return best_search, best_total, plan


def covariance_gap(a, b) -> float:
    """Largest difference of two plans' covariances, relative to each waypoint's largest entry."""
    scale = np.abs(b.covariances).max(axis=(1, 2))
    return float((np.abs(a.covariances - b.covariances).max(axis=(1, 2)) / scale).max())


def same_plan(a, b, rtol: float) -> bool:
    """Same nodes and edges, covariances within ``rtol`` of each waypoint's scale (an entry near 0 is
    compared to its matrix, not to itself)."""
    return a.nodes == b.nodes and a.edges == b.edges and covariance_gap(a, b) <= rtol


def load() -> str:
    return " ".join(f"{value:.2f}" for value in os.getloadavg())


def search_table(args) -> dict:
    """Section 1; returns {(map, samples): pairs} for the heading-exact comparison."""
    print("== searches on one roadmap (ms: best of %d per pair, median over %d pairs) ==" % (args.repeats, args.pairs))
    header = (f"{'map':<10}{'nodes':>6}{'edges':>7} | {'brm':>7}{'short':>7}{'ratio':>7} | {'brm*':>7}{'short*':>7}"
              f"{'ratio*':>7} | {'ref':>8}{'ref/brm':>8} | {'ekf':>8}{'ekf/brm':>8}")
    print("brm = compiled brm search, short = Dijkstra search, ratio = brm / short (search only);")
    print("* = whole plan_query (search + covariance along the path); ref = Python reference loop;")
    print("ekf = brm-ekf (sequential EKF, reference loop)")
    print(header)
    pairs_of: dict = {}
    verdicts, scaling = [], []
    for map_name in args.maps:
        spec = {"map": map_name, "seed": args.seed}
        world, params = make_world(spec)
        pairs = free_pairs(world, args.pairs, args.seed)
        for samples in args.sizes:
            clock = time.perf_counter()
            roadmap = build_roadmap(world, roadmap_parameters(params, samples))
            build_s = time.perf_counter() - clock
            rows, unreachable, connected = [], 0, []
            pairs_of[(map_name, samples)] = connected
            for start, goal in pairs:
                try:
                    query = attach_query(roadmap, start, goal)
                    short = best_of(query, "shortest", args.repeats)
                except PlanningError:                       # a roadmap in pieces (narrow doors, local k)
                    unreachable += 1
                    continue
                connected.append((start, goal))
                brm = best_of(query, "brm", args.repeats, compiled=True)
                ref = best_of(query, "brm", 1, compiled=False)
                assert same_plan(brm[2], ref[2], 1e-12), "compiled and reference brm plans differ"
                ekf = best_of(query, "brm-ekf", 1) if roadmap.node_count <= args.ekf_max_nodes else None
                if ekf is not None:
                    assert same_plan(brm[2], ekf[2], 1e-9), "brm and brm-ekf plans differ"
                rows.append([brm[0], short[0], brm[1], short[1], ref[0], np.nan if ekf is None else ekf[0]])
            if not rows:
                print(f"{map_name:<10}{roadmap.node_count:>6}{roadmap.edge_count:>7} | no pair is connected")
                continue
            rows = np.array(rows) * 1e3
            med = np.median(rows, axis=0)
            ratio = np.median(rows[:, 0] / rows[:, 1])
            ratio_total = np.median(rows[:, 2] / rows[:, 3])
            print(f"{map_name:<10}{roadmap.node_count:>6}{roadmap.edge_count:>7} | {med[0]:>7.2f}{med[1]:>7.2f}"
                  f"{ratio:>6.1f}x | {med[2]:>7.2f}{med[3]:>7.2f}{ratio_total:>6.1f}x | {med[4]:>8.1f}"
                  f"{np.median(rows[:, 4] / rows[:, 0]):>7.0f}x | {med[5]:>8.1f}"
                  f"{np.median(rows[:, 5] / rows[:, 4]):>7.1f}x   (build {build_s:.1f} s"
                  + (f"; {unreachable} of {len(pairs)} pairs not connected)" if unreachable else ")"))
            if samples == 2000:
                verdicts.append((map_name, ratio, med[0]))
            scaling.append((map_name, roadmap.node_count, ratio))
            args.measured.append((map_name, roadmap.node_count, float(med[0]), float(med[1]), float(ratio)))
    print("(ekf/brm is brm-ekf over the reference brm loop: both the same Python loop, EKF steps vs one "
          "transfer per edge)")
    for map_name, ratio, ms in verdicts:
        print(f"goal at 2,000 nodes on {map_name}: brm / Dijkstra search {ratio:.1f}x "
              f"(<= {GOAL_RATIO:g}x: {'met' if ratio <= GOAL_RATIO else 'NOT met'}), brm search {ms:.2f} ms "
              f"(<= {GOAL_MS:g} ms: {'met' if ms <= GOAL_MS else 'NOT met'})")
    if scaling:
        worst = max(scaling, key=lambda row: row[2])
        print(f"issue 22: brm <= {SCALE_RATIO:g}x Dijkstra at every size: "
              f"{'met' if worst[2] <= SCALE_RATIO else 'NOT met'} (largest {worst[2]:.1f}x, {worst[0]} at {worst[1]} "
              f"nodes; over: {', '.join(f'{m} {n} {r:.1f}x' for m, n, r in scaling if r > SCALE_RATIO) or 'none'})")
    return pairs_of


#: Map names in the figure.
MAP_NAMES = {"synthetic": "100 m map"}


def scaling_figure(measured: list, path: str) -> None:
    """Search time [ms] (brm solid, Dijkstra dashed) and their ratio against roadmap nodes, one colour per map."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    figure, (times, ratios) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for index, name in enumerate(dict.fromkeys(row[0] for row in measured)):
        rows = sorted(row[1:] for row in measured if row[0] == name)
        nodes, brm, short, ratio = (np.array(column) for column in zip(*rows))
        colour, name = f"C{index}", MAP_NAMES.get(name, name)
        times.loglog(nodes, brm, "o-", color=colour, label=f"{name}: brm")
        times.loglog(nodes, short, "s--", color=colour, label=f"{name}: Dijkstra")
        ratios.semilogx(nodes, ratio, "o-", color=colour, label=name)
        for axes in (times, ratios):
            axes.set_xticks(nodes, [f"{n:,}" for n in nodes])
            axes.minorticks_off()
    ratios.axhline(SCALE_RATIO, color="k", lw=0.8, ls=":", label=f"issue 22's goal ({SCALE_RATIO:g}x)")
    times.set(xlabel="roadmap nodes", ylabel="search time [ms] (best of repeats, median of pairs)",
              title="compiled brm search vs Dijkstra, same roadmap")
    ratios.set(xlabel="roadmap nodes", ylabel="brm / Dijkstra search time", ylim=(0, None), title="ratio")
    times.legend(fontsize=7)
    ratios.legend(fontsize=8)
    figure.savefig(path, dpi=110)
    print(f"figure: {path}")


def jit_costs() -> None:
    print("\n== first call: JIT compilation vs cached machine code (fresh processes) ==")
    with tempfile.TemporaryDirectory(prefix="speed-numba-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        runs = []
        for _ in range(2):
            out = subprocess.run([sys.executable, "-c", JIT_WORKER], env=env, capture_output=True, text=True,
                                 check=True, cwd=cache)
            runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    cold, warm = runs
    for label, first, second in (("segment checks (collision)", "segments_first_s", "segments_second_s"),
                                 ("compiled search", "search_first_s", "search_second_s")):
        print(f"{label:<28} first call: compile {cold[first]:.2f} s, cached load {warm[first] * 1e3:.0f} ms; "
              f"later call {min(cold[second], warm[second]) * 1e3:.2f} ms")
    print(f"{'import (numba included)':<28} {cold['import_s']:.2f} s (cold) / {warm['import_s']:.2f} s (cached)")


def heading_exact_cost(args, pairs_of: dict) -> None:
    print(f"\n== search-time cost of heading-exact propagation: reference loop now vs {args.old_tree} ==")
    for (map_name, samples), pairs in pairs_of.items():  # pairs connected on this roadmap
        if samples not in args.old_sizes or not pairs:
            continue
        spec = {"map": map_name, "seed": args.seed, "samples": samples, "pairs": pairs, "repeats": 2}
        results = {}
        for label, path in (("now", None), ("before", args.old_tree)):
            with tempfile.TemporaryDirectory(prefix="speed-old-") as cwd:
                env = dict(os.environ)
                if path is not None:
                    env["PYTHONPATH"] = os.path.abspath(path)
                out = subprocess.run([sys.executable, "-c", REFERENCE_WORKER, json.dumps(spec)], env=env,
                                     capture_output=True, text=True, cwd=cwd)
            if out.returncode != 0:
                print(f"{label}: failed\n{out.stderr[-2000:]}")
                return
            results[label] = json.loads(out.stdout.strip().splitlines()[-1])
        now, before = results["now"], results["before"]
        assert os.path.abspath(args.old_tree) in before["package"], before["package"]
        t_now = np.median([p["search_s"] for p in now["pairs"]]) * 1e3
        t_before = np.median([p["search_s"] for p in before["pairs"]]) * 1e3
        e_now = np.median([p["expansions"] for p in now["pairs"]])
        e_before = np.median([p["expansions"] for p in before["pairs"]])
        print(f"{map_name:<10} {samples:>5} samples: now {t_now:7.1f} ms ({now['edges']} edges, {e_now:.0f} expansions)"
              f"  before {t_before:7.1f} ms ({before['edges']} edges, {e_before:.0f} expansions)  "
              f"now / before {t_now / t_before:.2f}x, per expansion {(t_now / e_now) / (t_before / e_before):.2f}x")


def peak_sigma(query, plan) -> float:
    """Largest σ = √tr Σxy [m] after any EKF step of a plan (turns included)."""
    _, covariances = step_covariances(query, plan)
    return float(np.sqrt(covariances[:, 0, 0] + covariances[:, 1, 1]).max())


def bounded_table(args) -> None:
    """Section 2 (#22): brm, bounded at two bounds and shortest on the same roadmaps and pairs.

    The bounds come from each pair's own plans: S_loose = the larger of brm's and shortest's largest σ along
    their driven paths (shortest keeps it: bounded must return its length), S_tight = ``--tight`` x
    shortest's largest σ (shortest breaks it: a detour or a refusal).
    """
    print(f"\n== bounded (#22): time [ms] and length [m]; S_loose = max(peak σ of brm, of shortest), S_tight = "
          f"{args.tight:g} x peak σ of shortest; label budget {args.bounded_budget} ==")
    print(f"{'map':<10}{'nodes':>6} | {'brm ms':>7}{'brm m':>7} | {'S_loose':>7}{'ms':>8}{'m':>7} | {'S_tight':>7}"
          f"{'ms':>8}{'m / outcome':>24}{'labels':>8} | {'short ms':>8}{'short m':>8}")
    for map_name in args.maps:
        world, params = make_world({"map": map_name, "seed": args.seed})
        pairs = free_pairs(world, args.pairs, args.seed)
        for samples in args.sizes:
            roadmap = build_roadmap(world, roadmap_parameters(params, samples))
            for start, goal in pairs:
                try:
                    query = attach_query(roadmap, start, goal)
                    short = plan_query(query, COVARIANCE, "shortest")
                except PlanningError:
                    continue
                brm = plan_query(query, COVARIANCE, "brm", compiled=True)
                # (1 + 1e-9): the kernel's own steps may put shortest's peak a few ulp above the transfers'
                loose = max(peak_sigma(query, brm), peak_sigma(query, short)) * (1 + 1e-9)
                tight = args.tight * peak_sigma(query, short)
                cells = []
                for bound in (loose, tight):
                    clock = time.perf_counter()
                    try:
                        plan = plan_query(query, COVARIANCE, "bounded", max_position_sigma=bound,
                                          label_budget=args.bounded_budget)
                        outcome, labels = f"{plan.length_m:.2f}", plan.labels
                        if not plan.complete:           # the beam run's plan; the exact run's lower bound
                            outcome = f"{plan.length_m:.2f} (>= {plan.length_lower_bound_m:.2f})"
                    except PlanningError as error:
                        outcome, labels = error.code, 0
                    cells.append((bound, (time.perf_counter() - clock) * 1e3, outcome, labels))
                (s1, t1, o1, _), (s2, t2, o2, l2) = cells
                print(f"{map_name:<10}{roadmap.node_count:>6} | {brm.search_s * 1e3:>7.2f}{brm.length_m:>7.2f} | "
                      f"{s1:>7.3f}{t1:>8.1f}{o1:>7} | {s2:>7.3f}{t2:>8.1f}{o2:>24}{l2:>8} | "
                      f"{short.search_s * 1e3:>8.2f}{short.length_m:>8.2f}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", type=int, nargs="+", default=[500, 2000, 8000], help="roadmap samples")
    parser.add_argument("--maps", nargs="+", default=["office", "synthetic"], choices=["office", "synthetic", "warehouse", "indoor", "campus"])
    parser.add_argument("--pairs", type=int, default=3, help="start/goal pairs per roadmap")
    parser.add_argument("--repeats", type=int, default=3, help="runs per pair (best kept)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--ekf-max-nodes", type=int, default=8000, help="skip brm-ekf above this many nodes")
    parser.add_argument("--no-jit", action="store_true", help="skip the JIT compile / cached load section")
    parser.add_argument("--old-tree", default=None, help="checkout of the commit before heading-exact turns")
    parser.add_argument("--old-sizes", type=int, nargs="+", default=[2000], help="sizes for --old-tree")
    parser.add_argument("--no-bounded", action="store_true", help="skip the bounded section (#22)")
    parser.add_argument("--figure", default=None, help="save the search times and ratios against size (PNG)")
    parser.add_argument("--bounded-only", action="store_true", help="only the bounded section")
    parser.add_argument("--tight", type=float, default=0.95, help="S_tight as a fraction of shortest's peak σ")
    parser.add_argument("--bounded-budget", type=int, default=20000, help="bounded's label budget")
    args = parser.parse_args(argv)
    if not compiled_search.available():
        print("numba is not importable (or BRM_ROS_DISABLE_JIT is set): nothing to compare", file=sys.stderr)
        return 1
    print(f"load average {load()} (1, 5, 15 min) on {os.cpu_count()} cores")
    # warm the kernels (compiled or cached) outside the measurements
    world, params = make_world({"map": "office", "seed": 0})
    roadmap = build_roadmap(world, roadmap_parameters(params, 400))
    start, goal = free_pairs(world, 1, 1)[0]
    plan_query(attach_query(roadmap, start, goal), COVARIANCE, "brm", compiled=True)
    if args.bounded_only:
        bounded_table(args)
        return 0
    args.measured = []
    pairs_of = search_table(args)
    if args.figure:
        scaling_figure(args.measured, args.figure)
    if not args.no_bounded:
        bounded_table(args)
    if not args.no_jit:
        jit_costs()
    if args.old_tree:
        heading_exact_cost(args, pairs_of)
    print(f"\nload average {load()} (1, 5, 15 min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
