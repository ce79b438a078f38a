"""``brm-plan``: plan offline on a map and beacon file, no ROS graph needed.

Examples
--------
    brm-plan --map config/maps/office.yaml --beacons config/maps/office_beacons.yaml \\
             --start 3 12 0 --goal 37 12 --compare shortest --plot plan.png
    brm-plan ... --json --trace > plan.json
    brm-plan ... --method exact --compare brm --max-collision-probability 0.01 --plot plan.png
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from brm_ros.nodes.schemas import load_node_parameters
from brm_ros.parameters.files import default_model_file, default_params_file
from brm_ros.nodes.schemas import node_schema
from ..parameters.covariance import covariance_matrix
from brm_ros.planning.world.beacons import load_beacons_yaml
from brm_ros.planning.world.occupancy_map import load_map_yaml
from brm_ros.planning.planner import (BeliefPlanner, PlanningError, SearchParams, default_start_covariance, plan_steps,
                                world_from_parameters)
from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams
from brm_ros.planning.search.collision_risk import sigma_multiplier
from brm_ros.planning.search.dispatch import METHODS, Plan
from ..resources import config_file

#: The bundled default scenario, relative to the config folder of the install.
DEFAULT_MAP = "maps/office.yaml"
DEFAULT_BEACONS = "maps/office_beacons.yaml"


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="brm-plan", description="Belief Roadmap planning on an occupancy map with UWB range beacons.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--map", default=str(config_file(DEFAULT_MAP)), help="Nav2 map_server YAML")
    parser.add_argument("--beacons", default=str(config_file(DEFAULT_BEACONS)),
                        help="beacons YAML (list of x, y, optional id)")
    parser.add_argument("--start", nargs=3, type=float, metavar=("X", "Y", "THETA"), default=[3.0, 12.0, 0.0],
                        help="start mean pose [m m rad]")
    parser.add_argument("--goal", nargs=2, type=float, metavar=("X", "Y"), default=[37.0, 12.0],
                        help="goal position [m]")
    parser.add_argument("--start-cov", nargs="+", type=float, metavar="V",
                        help="start covariance: 3 variances (xx yy θθ) or 9 numbers row-major "
                             "(default: default_start_covariance of the params file)")
    parser.add_argument("--method", choices=METHODS, help="search method (default: search.method)")
    parser.add_argument("--measure", choices=("trace", "determinant", "max_eigenvalue"),
                        help="uncertainty measure (default: search.measure)")
    parser.add_argument("--block", choices=("full", "position"), help="measure on the full or x-y covariance")
    parser.add_argument("--compare", nargs="+", choices=METHODS, default=[], metavar="METHOD",
                        help="also run these methods on the same roadmap and query")
    parser.add_argument("--max-collision-probability", type=float, default=None, metavar="DELTA",
                        help="every EKF step keeps its k-sigma disc, k = sqrt(-2 ln DELTA), clear of inflated "
                             "obstacles (probability of being in an obstacle <= DELTA per step); 1 = off; "
                             "applies to every method (default: search.max_collision_probability)")
    parser.add_argument("--length-weight", type=float, default=None, metavar="W",
                        help="exact: minimise uncertainty at goal + W * path length [per m]")
    parser.add_argument("--max-uncertainty", type=float, default=None, metavar="U",
                        help="exact: bound on the uncertainty measure at every node of the path")
    parser.add_argument("--dominance-tolerance", type=float, default=None, metavar="EPS",
                        help="exact: a label is dropped when another has covariance <= its own + EPS*I")
    parser.add_argument("--label-budget", type=int, default=None, metavar="N",
                        help="exact: stop after N labels and return the best plan so far (marked incomplete); "
                             "bounded: give up (TIMEOUT) after N labels")
    parser.add_argument("--max-edges", type=int, default=None, metavar="N",
                        help="exact: only walks of at most N edges")
    parser.add_argument("--max-position-sigma", type=float, default=None, metavar="S",
                        help="bounded: the shortest path whose position sigma sqrt(tr Sxy) stays <= S [m] after "
                             "every EKF step (default: search.max_position_sigma)")
    parser.add_argument("--pareto", action="store_true",
                        help="print the plans not dominated in (length, goal sigma): shortest, brm, minmax and exact "
                             "with length weights swept; with --plot, the trade-off figure")
    parser.add_argument("--params", default=None, help=f"ROS 2 params file (default: {default_params_file()})")
    parser.add_argument("--model", default=None,
                        help=f"shared motion/range model file, read before --params (default: {default_model_file()})")
    parser.add_argument("--samples", type=int, help="roadmap nodes (default: roadmap.samples)")
    parser.add_argument("--sampler", choices=("uniform", "medial_axis", "beacon_biased"))
    parser.add_argument("--k", type=int, help="nearest neighbours to connect (default: roadmap.k)")
    parser.add_argument("--seed", type=int, help="random seed (default: roadmap.seed)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--trace", action="store_true", help="with --json: add every EKF step along the plan")
    parser.add_argument("--plot", metavar="OUT.png", help="write a figure of map, roadmap, plans and ellipses")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return parser


def _start_covariance(values: Optional[Sequence[float]], params) -> np.ndarray:
    return default_start_covariance(params) if values is None else covariance_matrix(values, "--start-cov")


def plan_summary(plan: Plan) -> dict:
    """The JSON fields describing one plan."""
    return {
        "method": plan.method,
        "waypoints": plan.waypoints.tolist(),
        "covariances": plan.covariances.tolist(),
        "uncertainty": plan.uncertainty.tolist(),
        "goal_covariance": plan.goal_covariance.tolist(),
        "uncertainty_at_goal": plan.goal_uncertainty,
        "path_length_m": plan.length_m,
        "expansions": plan.expansions,
        "search_s": plan.search_s,
        "complete": plan.complete,
        "stop_reason": plan.stop_reason,
        "labels": plan.labels,
        "labels_created": plan.labels_created,
        "labels_pruned": plan.labels_pruned,
        "max_collision_probability": plan.max_collision_probability,
        "max_position_sigma": plan.max_position_sigma,
        "peak_sigma": plan.peak_sigma,
        "length_lower_bound_m": plan.length_lower_bound_m,
    }


def run(argv: Optional[Sequence[str]] = None) -> int:
    """Parse arguments, build, plan, report. Returns the exit status."""
    args = _parser().parse_args(argv)
    say = (lambda text: None) if (args.quiet or args.json) else (lambda text: print(text, file=sys.stderr))
    clock = time.perf_counter()
    params = load_node_parameters("brm_planner", args.params, args.model)   # model file, then --params
    for name, value in (("roadmap.samples", args.samples), ("roadmap.k", args.k), ("roadmap.seed", args.seed),
                        ("roadmap.sampler", args.sampler), ("search.method", args.method),
                        ("search.measure", args.measure), ("search.measure_block", args.block)):
        if value is not None:
            params[name] = value
    params = node_schema("brm_planner").check(params)      # the flags as the node would check them
    occupancy_map = load_map_yaml(args.map)
    ids, beacons = load_beacons_yaml(args.beacons)
    masks_clock = time.perf_counter()
    world = world_from_parameters(occupancy_map, beacons, params, beacon_ids=ids)
    masks_s = time.perf_counter() - masks_clock
    # Progress on stderr: every phase in the human-readable mode; with --json only for builds over a second.
    tell = (lambda text: None) if args.quiet else (lambda text: print(text, file=sys.stderr))
    roadmap_params = RoadmapParams.from_parameters(params)
    search = SearchParams.from_parameters(params)
    start_covariance = _start_covariance(args.start_cov, params)
    say(f"map {occupancy_map.width}x{occupancy_map.height} cells at {occupancy_map.resolution} m, "
        f"{len(beacons)} beacons; building roadmap of {roadmap_params.samples} nodes ...")

    if masks_s >= 1.0 or not args.json:
        tell(f"  obstacle masks (inflation, distance) in {masks_s:.2f} s")
    build_clock = time.perf_counter()

    def progress(phase: str, fraction: float) -> None:
        elapsed = time.perf_counter() - build_clock
        if not args.json or elapsed >= 1.0:
            tell(f"  [{fraction:4.0%}] {phase} after {elapsed:.2f} s")

    # The params file's search.* constraints, each overridden by its flag when given.
    flags = {name: getattr(args, name) for name in ("max_collision_probability", "length_weight", "max_uncertainty",
                                                    "dominance_tolerance", "label_budget", "max_edges",
                                                    "max_position_sigma")
             if getattr(args, name) is not None}
    search = dataclasses.replace(search, **flags)
    planner = BeliefPlanner.build(world, roadmap_params, search, progress, start_covariance=start_covariance,
                                  notice=lambda line: say(f"  {line}"))
    roadmap = planner.roadmap
    say(f"  {roadmap.node_count} nodes ({roadmap.bridge_nodes} of them bridges joining components), "
        f"{roadmap.edge_count} directed edges, "
        f"{roadmap.mean_steps_per_edge():.1f} EKF steps per edge, built in {planner.build_s:.2f} s")
    query = planner.attach(args.start, args.goal)

    if args.pareto:
        return _report_pareto(args, planner, query, start_covariance, say)

    def plan_with(method: str) -> Plan:
        return planner.plan_attached(query, search=method)

    plan = plan_with(search.method)
    # A comparison that fails (a time limit, no path) is reported as such; the main plan stands.
    others, failed = [], []
    for method in args.compare:
        if method == plan.method:
            continue
        try:
            others.append(plan_with(method))
        except PlanningError as error:
            failed.append({"method": method, "code": str(error.code), "message": error.detail})
    total = time.perf_counter() - clock

    if args.plot:
        from brm_ros.planning.plotting import plot_plans

        Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
        delta = search.max_collision_probability
        risk_sigma = sigma_multiplier(delta) if delta < 1 else None
        title = f"{Path(args.map).stem}: {plan.method} vs {', '.join(o.method for o in others) or '-'}"
        if risk_sigma:
            title += f" (collision probability <= {delta:g}: {risk_sigma:.2f}σ dashed)"
        plot_plans(args.plot, query, [plan, *others], title=title, risk_sigma=risk_sigma)
        say(f"figure written to {args.plot}")

    if args.json:
        document = plan_summary(plan)
        document["roadmap"] = roadmap.statistics()
        document["timing_s"] = {**{k: roadmap.timing.get(k, 0.0) for k in ("sample", "connect", "transfers",
                                                                            "join")},
                                "search": plan.search_s, "total": total}
        document["model"] = {key: value for key, value in sorted(params.items())}
        document["start_covariance"] = np.asarray(start_covariance).tolist()
        if others or failed:
            document["comparison"] = [plan_summary(o) for o in others] + failed
        if args.trace:
            document["steps"] = plan_steps(query, plan)
        print(json.dumps(document))
    else:
        print(f"{'method':<10} {'goal uncertainty':>17} {'goal σx [m]':>11} {'goal σy [m]':>11} "
              f"{'length [m]':>10} {'waypoints':>9} {'search [ms]':>11}")
        for p in [plan, *others]:
            sx, sy = np.sqrt(np.diag(p.goal_covariance)[:2])
            print(f"{p.method:<10} {p.goal_uncertainty:>17.5g} {sx:>11.4f} {sy:>11.4f} {p.length_m:>10.2f} "
                  f"{len(p.waypoints):>9d} {p.search_s * 1e3:>11.2f}")
            if not p.complete and p.length_lower_bound_m is not None:
                print(f"  {p.method}: label budget reached: a plan that keeps the bound, not proven the "
                      f"shortest (no such path is shorter than {p.length_lower_bound_m:.2f} m), "
                      f"{p.labels_created} labels")
            elif not p.complete:
                print(f"  {p.method}: search stopped early ({p.stop_reason}): best plan found so far, "
                      f"{p.labels_created} labels")
        for entry in failed:
            print(f"{entry['method']:<10} failed: {entry['code']}: {entry['message']}")
        joined = f" ({roadmap.bridge_nodes} bridge nodes join components)" if roadmap.bridge_nodes else ""
        print(f"roadmap: {roadmap.node_count} nodes{joined}, {roadmap.edge_count} edges; total {total:.2f} s")
    return 0


def _report_pareto(args, planner, query, start_covariance, say) -> int:
    """``--pareto``: the trade-off plans as a table or JSON (``pareto``: one plan summary each), and the figure."""
    from brm_ros.planning.search.pareto import pareto_plans

    plans = pareto_plans(query, start_covariance, label_budget=planner.search.label_budget)
    if args.plot:
        from brm_ros.planning.plotting import plot_pareto

        Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
        plot_pareto(args.plot, plans, title=f"{Path(args.map).stem}: length against goal σ")
        say(f"figure written to {args.plot}")
    if args.json:
        print(json.dumps({"pareto": [plan_summary(p) for p in plans]}))
        return 0
    print(f"{'plan':<16} {'length [m]':>10} {'goal σ [m]':>10} {'complete':>8}")
    for p in plans:
        print(f"{p.method:<16} {p.length_m:>10.2f} {p.goal_sigma:>10.4f} {str(p.complete):>8}")
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Console entry point: clear one-line errors, no tracebacks."""
    try:
        return run(argv)
    except PlanningError as error:
        print(f"brm-plan: error: {error}", file=sys.stderr)
        return 1
    except (ValueError, OSError) as error:
        print(f"brm-plan: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
