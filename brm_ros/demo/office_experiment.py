"""Monte Carlo on the bundled office map: true final error of BRM vs shortest-path plans.

Both plans are made once on one persistent roadmap (the planner's point);
each is then executed ``runs`` times by the simulated robot (seeded: run i of
both methods uses seed i, so both face the same noise streams) with the EKF
localizer in the loop. This is the ROS-free core of the demo's three nodes
(`Simulation`, `StreamFusion` + `EkfLocalizer`), so hundreds of runs take
minutes instead of hours.

    python -m brm_ros.demo.office_experiment [--runs 20] [--out docs/office_experiment]
"""
from __future__ import annotations

import argparse
import csv
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from ..config import load_parameters
from ..core.motion_model import wrap_angle
from ..localization.ekf_localizer import EkfLocalizer
from ..localization.fusion import StreamFusion
from ..localization.settings import localizer_settings_from
from ..resources import config_file
from ..sim.settings import sim_settings_from
from ..sim.world import build_simulation, load_world

START = (3.0, 12.0, 0.0)
GOAL = (37.0, 12.0)


@dataclass
class Execution:
    method: str
    seed: int
    arrived: bool
    final_error: float        # |truth - belief| at the end, m
    goal_distance: float      # |truth - goal| at the end, m
    nees: float               # final NEES (3 dof)
    sim_time: float
    truth: np.ndarray         # (T, 2)


def execute(method: str, waypoints: np.ndarray, seed: int, max_time: float = 400.0) -> Execution:
    """Drive one plan once with the localizer in the loop."""
    sim_settings = sim_settings_from({**load_parameters(config_file("brm_sim.yaml"), "brm_sim"), "seed": seed})
    loc_settings = localizer_settings_from(load_parameters(config_file("brm_localizer.yaml"), "brm_localizer"))
    world = load_world(sim_settings)
    simulation = build_simulation(sim_settings, world)
    simulation.set_path(waypoints)
    localizer = EkfLocalizer(sim_settings.initial_pose, loc_settings.initial_covariance,
                             loc_settings.control_noise, loc_settings.range_model, loc_settings.gate)
    fusion = StreamFusion(localizer)
    fusion.set_beacons(world.beacons)
    fusion.on_odometry(simulation.time, simulation.robot.odometry_pose)
    truth = [simulation.robot.true_pose[:2]]
    step = None
    for _ in range(int(max_time / sim_settings.control_period)):
        step = simulation.step()
        if step.odometry_due:
            fusion.on_odometry(step.time, step.odometry_pose)
        if step.ranges is not None:
            for index, reading in zip(step.ranges.beacon_indices, step.ranges.ranges):
                fusion.on_range(step.time, int(index), float(reading))
        truth.append(step.true_pose[:2])
        if step.arrived:
            break
    error = step.true_pose - localizer.mean
    error[2] = wrap_angle(error[2])
    nees = float(error @ np.linalg.solve(localizer.covariance, error))
    return Execution(method, seed, bool(step.arrived), float(np.linalg.norm(error[:2])),
                     float(np.linalg.norm(step.true_pose[:2] - waypoints[-1, :2])), nees, float(step.time),
                     np.array(truth))


def _execute(args):
    return execute(*args)


def run(runs: int = 20, workers: int = 2, say=print):
    """Plan once per method, execute each ``runs`` times; returns (plans, executions).

    The results do not depend on ``workers``: run i of a method always uses seed i.
    """
    from ..planning.beacons import load_beacons_yaml
    from ..planning.occupancy_map import load_map_yaml
    from ..planning.planner import (BeliefPlanner, SearchParams, default_start_covariance,
                                    world_from_parameters)
    from ..planning.roadmap import RoadmapParams

    params = load_parameters()
    ids, beacons = load_beacons_yaml(config_file("maps/office_beacons.yaml"))
    world = world_from_parameters(load_map_yaml(config_file("maps/office.yaml")), beacons, params, beacon_ids=ids)
    planner = BeliefPlanner.build(world, RoadmapParams.from_parameters(params), SearchParams.from_parameters(params))
    query = planner.attach(START, GOAL)
    covariance = default_start_covariance(params)
    plans = {m: planner.plan(START, GOAL, covariance, method=m, query=query) for m in ("brm", "shortest")}
    jobs = [(m, plans[m].waypoints, seed) for seed in range(runs) for m in plans]
    executions = []
    if workers <= 1:
        results = map(_execute, jobs)
        pool = None
    else:
        from ..experiments.runner import safe_process_context
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=safe_process_context())
        results = pool.map(_execute, jobs)
    try:
        for done, result in enumerate(results, start=1):
            executions.append(result)
            if done % 10 == 0 or done == len(jobs):
                say(f"  {done}/{len(jobs)} runs")
    finally:
        if pool is not None:
            pool.shutdown()
    return plans, executions


def summarise(plans, executions) -> list[dict]:
    rows = []
    for method, plan in plans.items():
        mine = [e for e in executions if e.method == method]
        errors = np.array([e.final_error for e in mine])
        rows.append({
            "method": method,
            "length_m": plan.length_m,
            "predicted_sigma_m": float(np.sqrt(np.trace(plan.goal_covariance[:2, :2]))),
            "mean_error_m": float(errors.mean()),
            "median_error_m": float(np.median(errors)),
            "p90_error_m": float(np.percentile(errors, 90)),
            "rms_error_m": float(np.sqrt(np.mean(errors ** 2))),
            "mean_nees": float(np.mean([e.nees for e in mine])),
            "arrived": sum(e.arrived for e in mine),
            "runs": len(mine),
        })
    return rows


def plot(path: Path, plans, executions) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..planning.plotting import METHOD_COLOURS, draw_world

    figure, (ax_map, ax_err) = plt.subplots(1, 2, figsize=(15, 5.2), gridspec_kw={"width_ratios": [2.2, 1]})
    draw_world(ax_map, _world())
    for method, plan in plans.items():
        colour = METHOD_COLOURS[method]
        for e in executions:
            if e.method == method:
                ax_map.plot(e.truth[:, 0], e.truth[:, 1], color=colour, alpha=0.25, linewidth=0.8)
        ax_map.plot(plan.waypoints[:, 0], plan.waypoints[:, 1], "--", color=colour, linewidth=1.5,
                    label=f"{method} plan ({plan.length_m:.0f} m)")
    ax_map.legend(loc="lower center", fontsize=8)
    ax_map.set_title("Executed paths (truth) of every run")
    data = [[e.final_error for e in executions if e.method == m] for m in plans]
    ax_err.boxplot(data, tick_labels=list(plans))
    for i, method in enumerate(plans, start=1):
        sigma = float(np.sqrt(np.trace(plans[method].goal_covariance[:2, :2])))
        ax_err.plot([i - 0.3, i + 0.3], [sigma, sigma], color=METHOD_COLOURS[method], linewidth=2,
                    label=f"{method}: predicted σ {sigma:.2f} m")
    ax_err.set_ylabel("true final position error |truth − belief| [m]")
    ax_err.set_title(f"{len(data[0])} seeded runs per method")
    ax_err.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def _world():
    from ..planning.beacons import load_beacons_yaml
    from ..planning.occupancy_map import load_map_yaml
    from ..planning.world import World

    return World(load_map_yaml(config_file("maps/office.yaml")),
                 load_beacons_yaml(config_file("maps/office_beacons.yaml"))[1])


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="out/office_experiment")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    clock = time.perf_counter()
    plans, executions = run(args.runs, args.workers, say=lambda t: print(t, file=sys.stderr))
    rows = summarise(plans, executions)
    with open(out / "runs.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["method", "seed", "arrived", "final_error_m", "goal_distance_m", "nees", "sim_time_s"])
        for e in executions:
            writer.writerow([e.method, e.seed, e.arrived, f"{e.final_error:.4f}", f"{e.goal_distance:.4f}",
                             f"{e.nees:.3f}", f"{e.sim_time:.1f}"])
    plot(out / "office_experiment.png", plans, executions)
    print(f"{'method':<9} {'plan [m]':>8} {'pred. σ [m]':>11} {'mean err [m]':>12} {'median':>7} {'p90':>6} "
          f"{'rms':>6} {'mean NEES':>9} {'arrived':>8}")
    for r in rows:
        print(f"{r['method']:<9} {r['length_m']:>8.1f} {r['predicted_sigma_m']:>11.3f} {r['mean_error_m']:>12.3f} "
              f"{r['median_error_m']:>7.3f} {r['p90_error_m']:>6.3f} {r['rms_error_m']:>6.3f} "
              f"{r['mean_nees']:>9.2f} {r['arrived']:>4}/{r['runs']}")
    print(f"({time.perf_counter() - clock:.0f} s; {out / 'runs.csv'}, {out / 'office_experiment.png'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
