"""Benchmark: attaching start and goal to the office roadmap (issue 14, item 2).

The shipped parameters and the bundled office map; ``--starts`` random free
start poses towards one goal (the node replanning for new beliefs), timed

* without a cache (both ends attached),
* with an :class:`~brm_ros.planning.roadmap.query.AttachCache` (the goal's end reused),

and, with ``--old-tree`` (a checkout before the change, run in a subprocess
with its PYTHONPATH), the attach there. Medians of wall time and of the
thread's CPU time (less sensitive to a shared machine), after a warm-up; the
cached queries are asserted equal to the uncached ones.

    python benchmarks/bench_attach.py [--starts 60] [--old-tree /tmp/brm-base]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap


#: Times attach_query in whichever package is importable; prints JSON. argv[1]: {"cache": bool, "starts": n}.
WORKER = textwrap.dedent('''
    import json, sys, time
    import numpy as np
    import brm_ros
    from brm_ros.planning.world.beacons import load_beacons_yaml
    from brm_ros.planning.world.occupancy_map import load_map_yaml
    from brm_ros.planning.planner import world_from_parameters
    from brm_ros.planning.roadmap.query import attach_query
    from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams, build_roadmap
    try:                                      # model file + planner file (this package)
        from brm_ros.nodes.schemas import load_node_parameters
        from brm_ros.resources import config_directory
        config, params = config_directory(), load_node_parameters("brm_planner")
    except ImportError:                       # an older checkout: one planner file
        from brm_ros.parameters.files import load_parameters
        from brm_ros.sim.settings import config_directory
        config = config_directory()
        params = load_parameters(config / "brm_planner.yaml")

    spec = json.loads(sys.argv[1])
    ids, beacons = load_beacons_yaml(config / "maps" / "office_beacons.yaml")
    world = world_from_parameters(load_map_yaml(config / "maps" / "office.yaml"), beacons, params, beacon_ids=ids)
    roadmap = build_roadmap(world, RoadmapParams.from_parameters(params))
    goal = np.array([37.0, 12.0])
    rng = np.random.default_rng(0)
    width, height = world.occupancy_map.size_m
    starts = []
    while len(starts) < spec["starts"] + 5:
        xy = rng.uniform([0.0, 0.0], [width, height])
        if world.is_free(xy)[0] and np.hypot(*(xy - goal)) > 5.0:
            starts.append([xy[0], xy[1], rng.uniform(-np.pi, np.pi)])
    options = {}
    if spec["cache"]:
        from brm_ros.planning.roadmap.query import AttachCache
        options["cache"] = AttachCache()
    for start in starts[:5]:
        attach_query(roadmap, start, goal, **options)
    wall, cpu, equal = [], [], True
    for start in starts[5:]:
        clock, thread = time.perf_counter(), time.thread_time()
        query = attach_query(roadmap, start, goal, **options)
        cpu.append(time.thread_time() - thread)
        wall.append(time.perf_counter() - clock)
        if spec["cache"]:
            plain = attach_query(roadmap, start, goal)
            equal = equal and all(np.array_equal(getattr(query, name), getattr(plain, name)) for name in
                                  ("extra_source", "extra_target", "extra_transfers", "end_information"))
    print(json.dumps({"package": brm_ros.__file__, "wall_ms": float(np.median(wall) * 1e3),
                      "cpu_ms": float(np.median(cpu) * 1e3), "equal": bool(equal)}))
''')


def run(spec: dict, tree: str | None = None) -> dict:
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = os.path.abspath(tree)
    with tempfile.TemporaryDirectory(prefix="speed-attach-") as cwd:
        out = subprocess.run([sys.executable, "-c", WORKER, json.dumps(spec)], env=env, capture_output=True,
                             text=True, cwd=cwd, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--starts", type=int, default=60)
    parser.add_argument("--old-tree", default=None, help="checkout of an older commit, for comparison")
    args = parser.parse_args(argv)
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())} (1, 5, 15 min) on {os.cpu_count()} cores")
    rows = [("attach, no cache", run({"cache": False, "starts": args.starts})),
            ("attach, goal end cached", run({"cache": True, "starts": args.starts}))]
    if args.old_tree:
        rows.append((f"attach at {args.old_tree}", run({"cache": False, "starts": args.starts}, args.old_tree)))
    print(f"office map, shipped parameters, {args.starts} new starts towards one goal (medians):")
    for name, result in rows:
        extra = "" if "equal" not in result or name != "attach, goal end cached" else \
            f"   same queries as uncached: {result['equal']}"
        print(f"{name:<36} wall {result['wall_ms']:7.2f} ms   cpu {result['cpu_ms']:7.2f} ms{extra}")
    if not rows[1][1]["equal"]:
        raise AssertionError("cached and uncached queries differ")
    return 0


if __name__ == "__main__":
    sys.exit(main())
