"""Monte Carlo on the bundled office map: the planner's predicted σ against executed runs.

The plans (BRM, PRM shortest path, min-max) are made once on one persistent
roadmap (the planner's point); each is then executed ``runs`` times by the
simulated robot (seeded: run i of every method uses seed i, so all face the
same noise streams) with the EKF localizer in the loop. This is the ROS-free
core of the demo's three nodes (`Simulation`, `StreamFusion` + `EkfLocalizer`),
so hundreds of runs take minutes instead of hours.

Every control period is recorded (truth, belief, covariance, follower target),
so the prediction is compared with the execution at the goal and along the
path (:mod:`brm_ros.demo.prediction`): predicted σ = sqrt(tr Σ_xy) of the plan
against the rms over runs of |true − believed| (the error the covariance
describes) and the localizer's own σ.

    python -m brm_ros.demo.office_experiment [--runs 20] [--methods brm shortest] [--out out/office_experiment]
        [--faults none|nlos|outliers|dropout|moved|odometry|all] [--steer-on auto|ground_truth|belief]
        [--localizer gated|plain|nlos]

writes ``runs.csv`` (one row per run), ``summary.csv`` (one per method),
``along_path.csv`` (every metre and every waypoint) and ``office_experiment.png``.

Failures (``--faults``, :mod:`.fault_sets`): the simulator gets the named
faults, wall contact always on. ``--steer-on auto`` keeps the shipped
ground-truth steering for ``none`` (today's experiment, bit for bit) and
steers on the localizer's belief otherwise: a robot that does not know where
it is then drives where it believes it should, and may hit a wall. Per method
the table counts ``collided`` (the true robot met an obstacle), ``lost`` (not
collided, and at the end |true − goal| > 1 m or the truth outside the final
belief's 3σ, i.e. squared Mahalanobis position distance > χ²₂(99.73 %) = 11.83)
and ``arrived`` (the follower reached the goal it believes in).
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
from scipy import stats

from brm_ros.nodes.schemas import load_node_parameters
from ..core.motion_model import wrap_angle
from ..core.walls import grid_wall_count
from ..localization.ekf_localizer import EkfLocalizer
from ..localization.fusion import StreamFusion
from ..localization.settings import localizer_settings_from
from brm_ros.planning.plotting import METHOD_COLOURS
from ..resources import config_file
from ..sim.settings import sim_settings_from
from ..sim.world import build_simulation, load_world
from .fault_sets import FAULT_SETS, LOCALIZERS, fault_overrides, localizer_overrides
from .figures import draw_sigma_profile
from .prediction import (AlongPath, Trace, along_path, position_sigma, predicted_profile,
                         targets_from_follower_indices)

START = (3.0, 12.0, 0.0)
GOAL = (37.0, 12.0)
#: Methods run by default (minmax is one more plan and as many runs).
METHODS = ("brm", "shortest", "minmax")
#: A run ending farther than this from the goal (m) is lost.
LOST_DISTANCE = 1.0
#: ... or with the truth outside the final belief's 3σ: squared Mahalanobis position distance above the
#: 99.73 % point of χ²(2) (the 2-D equivalent of 3σ).
LOST_MAHALANOBIS2 = float(stats.chi2.ppf(stats.chi2.cdf(9.0, 1), 2))
#: How the follower steers under faults (``--steer-on auto`` with a fault set other than none).
FAULT_STEERING = "belief"


def steering(faults: str, steer_on: Optional[str]) -> Optional[str]:
    """The follower's pose source of a run: ``steer_on``, else the sim file's (None) for ``none``, else belief."""
    if steer_on is not None:
        return steer_on
    return None if faults == "none" else FAULT_STEERING


def is_lost(true_xy, goal_xy, mean_xy, covariance_xy) -> bool:
    """Whether a run ends lost: farther than :data:`LOST_DISTANCE` from the goal, or the truth outside 3σ.

    Parameters
    ----------
    true_xy, goal_xy, mean_xy : array_like, shape (2,)
    covariance_xy : array_like, shape (2, 2)
        Final belief's position covariance.
    """
    true_xy, mean_xy = np.asarray(true_xy, float), np.asarray(mean_xy, float)
    error = true_xy - mean_xy
    mahalanobis2 = float(error @ np.linalg.solve(np.asarray(covariance_xy, float), error))
    return bool(np.linalg.norm(true_xy - np.asarray(goal_xy, float)) > LOST_DISTANCE
                or mahalanobis2 > LOST_MAHALANOBIS2)


@dataclass
class Execution:
    """One executed plan.

    Attributes
    ----------
    method : str
    seed : int
    arrived : bool
    final_error : float
        |true − believed| position at the end, m.
    goal_distance : float
        |true − goal| position at the end, m.
    nees : float
        Final NEES (3 dof) of the localizer's belief.
    sim_time : float
        Simulated seconds to arrival (or the limit).
    trace : Trace
        Truth, belief and follower target of every control period (the start first).
    sweeps : int
        UWB sweeps taken (with or without a beacon in range).
    readings_applied, readings_rejected : int
        Readings the localizer fused / its gate rejected.
    collided : bool
        The true robot met an obstacle (wall contact; the run ended there).
    lost : bool
        Not collided, and ended > 1 m from the goal or outside its belief's 3σ (:func:`is_lost`).
    faults : str
        Fault set of the run.
    """

    method: str
    seed: int
    arrived: bool
    final_error: float
    goal_distance: float
    nees: float
    sim_time: float
    trace: Trace
    sweeps: int = 0
    readings_applied: int = 0
    readings_rejected: int = 0
    collided: bool = False
    lost: bool = False
    faults: str = "none"

    @property
    def truth(self) -> np.ndarray:
        """True positions, shape (T, 2)."""
        return self.trace.truth[:, :2]

    @property
    def final_sigma(self) -> float:
        """The localizer's own sqrt(tr Σ_xy) at the end, m."""
        return float(self.trace.sigma[-1])


def execute(method: str, waypoints: np.ndarray, seed: int, max_time: float = 400.0, faults: str = "none",
            steer_on: Optional[str] = None, localizer_variant: str = "gated") -> Execution:
    """Drive one plan once with the localizer in the loop.

    Parameters
    ----------
    method : str
        Label of the plan (kept in the result).
    waypoints : ndarray, shape (K, 2) or (K, 3)
    seed : int
        Simulator seed (initial pose draw, motion and range noise).
    max_time : float
        Simulated seconds before giving up.
    faults : str
        Fault set (:data:`.fault_sets.FAULT_SETS`).
    steer_on : str, optional
        Follower's pose source; None: the sim file's for ``none``, :data:`FAULT_STEERING` otherwise.
    localizer_variant : str
        :data:`.fault_sets.LOCALIZERS` key (gated, plain, nlos).

    Returns
    -------
    Execution
    """
    # What the nodes start with: config/brm_model.yaml, then each node's own file.
    sim_params = {**load_node_parameters("brm_sim"), "seed": seed, **fault_overrides(faults)}
    if steering(faults, steer_on) is not None:
        sim_params["steer_on"] = steering(faults, steer_on)
    sim_settings = sim_settings_from(sim_params)
    loc_settings = localizer_settings_from({**load_node_parameters("brm_localizer"),
                                            **localizer_overrides(localizer_variant)})
    world = load_world(sim_settings)
    simulation = build_simulation(sim_settings, world)
    simulation.set_path(waypoints)
    wall_count = (grid_wall_count(world.grid, world.blocked)
                  if loc_settings.nlos_aware and world.grid is not None else None)
    localizer = EkfLocalizer(sim_settings.initial_pose, loc_settings.initial_covariance,
                             loc_settings.control_noise, loc_settings.range_model, loc_settings.gate,
                             nlos=loc_settings.nlos, wall_count=wall_count)
    fusion = StreamFusion(localizer)
    fusion.set_beacons(world.beacons)
    fusion.on_odometry(simulation.time, simulation.robot.odometry_pose)
    truth, belief, covariance = [simulation.robot.true_pose], [localizer.mean], [localizer.covariance]
    follower_index = [simulation.follower.next_index]
    step = simulation.snapshot()
    sweeps = 0
    for _ in range(int(max_time / sim_settings.control_period)):
        step = simulation.step(localizer.mean)      # the belief steers only with steer_on = belief
        sweeps += step.ranges is not None
        fusion.on_sweep(step.time, step.odometry_pose if step.odometry_due else None, *step.readings)
        truth.append(step.true_pose)
        belief.append(localizer.mean)
        covariance.append(localizer.covariance)
        follower_index.append(simulation.follower.next_index)
        if step.arrived or step.collided:
            break
    # The index read after step i + 1 is the target of state i (targets_from_follower_indices).
    trace = Trace(np.array(truth), np.array(belief), np.array(covariance),
                  targets_from_follower_indices(follower_index))
    error = step.true_pose - localizer.mean
    error[2] = wrap_angle(error[2])
    nees = float(error @ np.linalg.solve(localizer.covariance, error))
    counters = fusion.counters
    goal = np.asarray(waypoints)[-1, :2]
    lost = not step.collided and is_lost(step.true_pose[:2], goal, localizer.mean[:2],
                                         localizer.covariance[:2, :2])
    return Execution(method, seed, bool(step.arrived), float(np.linalg.norm(error[:2])),
                     float(np.linalg.norm(step.true_pose[:2] - goal)), nees,
                     float(step.time), trace, sweeps, counters.ranges_applied, counters.ranges_rejected,
                     bool(step.collided), lost, faults)


def _execute(args):
    method, waypoints, seed, faults, steer_on, localizer_variant = args
    return execute(method, waypoints, seed, faults=faults, steer_on=steer_on, localizer_variant=localizer_variant)


@dataclass
class MonteCarlo:
    """Plans of one query and their executions.

    Attributes
    ----------
    plans : dict of str to Plan
        One plan per method, in the order run.
    profiles : dict of str to PredictedProfile
        Each plan's prediction after every EKF step.
    executions : list of Execution
    """

    plans: dict
    profiles: dict
    executions: list

    def of(self, method: str) -> list[Execution]:
        """The executions of one method, in seed order."""
        return sorted((e for e in self.executions if e.method == method), key=lambda e: e.seed)

    def along_path(self, method: str, s=None) -> AlongPath:
        """Prediction vs execution of one method at ``s`` (default: every 0.2 m and every waypoint)."""
        profile = self.profiles[method]
        if s is None:
            s = np.union1d(np.arange(0.0, profile.length, 0.2), profile.waypoint_s)
        return along_path(profile, self.plans[method].waypoints, [e.trace for e in self.of(method)], s)


def plan_methods(methods: Sequence[str] = METHODS, drop_beacons: Sequence[int] = ()):
    """Build the office roadmap once and plan START → GOAL with each method.

    Parameters
    ----------
    methods : sequence of str
    drop_beacons : sequence of int
        Beacon indices the planner is told are gone (as when ``/beacons``
        drops a dead one): it plans without them.

    Returns
    -------
    query : Query
    plans : dict of str to Plan
    """
    from brm_ros.planning.world.beacons import load_beacons_yaml
    from brm_ros.planning.world.occupancy_map import load_map_yaml
    from brm_ros.planning.planner import (BeliefPlanner, SearchParams, default_start_covariance,
                                    world_from_parameters)
    from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams

    params = load_node_parameters("brm_planner")
    ids, beacons = load_beacons_yaml(config_file("maps/office_beacons.yaml"))
    if len(drop_beacons):
        keep = np.setdiff1d(np.arange(len(ids)), np.asarray(drop_beacons, dtype=int))
        ids, beacons = [ids[i] for i in keep], np.asarray(beacons)[keep]
    world = world_from_parameters(load_map_yaml(config_file("maps/office.yaml")), beacons, params, beacon_ids=ids)
    planner = BeliefPlanner.build(world, RoadmapParams.from_parameters(params), SearchParams.from_parameters(params))
    query = planner.attach(START, GOAL)
    covariance = default_start_covariance(params)
    return query, {m: planner.plan_attached(query, covariance, m) for m in methods}


def run(runs: int = 20, workers: int = 2, methods: Sequence[str] = METHODS, say=print, faults: str = "none",
        steer_on: Optional[str] = None, localizer_variant: str = "gated", plans=None) -> MonteCarlo:
    """Plan once per method, execute each plan ``runs`` times (seeds 0 … runs − 1).

    The results do not depend on ``workers``: run i of a method always uses seed i.
    ``faults``, ``steer_on`` and ``localizer_variant`` as in :func:`execute`;
    ``plans``: ``(query, {method: Plan})`` from :func:`plan_methods`, to reuse.
    """
    fault_overrides(faults), localizer_overrides(localizer_variant)      # unknown names fail before planning
    query, plans = plan_methods(methods) if plans is None else plans
    profiles = {m: predicted_profile(query, plan) for m, plan in plans.items()}
    jobs = [(m, plans[m].waypoints, seed, faults, steer_on, localizer_variant) for seed in range(runs) for m in plans]
    executions = []
    if workers <= 1 or len(jobs) <= 1:
        results = map(_execute, jobs)
        pool = None
    else:
        from ..experiments.runner import safe_process_context
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=safe_process_context())
        # Chunks keep the per-task pickling overhead small next to a ~1 s run.
        results = pool.map(_execute, jobs, chunksize=max(1, len(jobs) // (4 * workers)))
    try:
        for done, result in enumerate(results, start=1):
            executions.append(result)
            if done % 20 == 0 or done == len(jobs):
                say(f"  {done}/{len(jobs)} runs")
    finally:
        if pool is not None:
            pool.shutdown()
    return MonteCarlo(plans, profiles, executions)


def rms(values) -> float:
    """Root mean square of ``values``."""
    return float(np.sqrt(np.mean(np.square(values))))


def summarise(experiment: MonteCarlo) -> list[dict]:
    """One row per method: the prediction and what the executions gave.

    ``ratio`` is predicted σ / rms |true − believed| at arrival (1 for a
    prediction that describes the executed belief error; the acceptance band
    is [0.8, 1.25]); the error, σ and NEES statistics are over the runs that
    did not collide (a collided run stops mid-route), the counts over all; ``localizer_sigma_m`` is sqrt(mean tr Σ_xy) of the
    localizer's own final covariance (what the executed filter believes).
    """
    rows = []
    for method, plan in experiment.plans.items():
        everyone = experiment.of(method)
        # A collided run ends mid-route: its error is not one at the goal. The error statistics are
        # over the runs that did not collide (all of them without wall contact or without a collision).
        mine = [e for e in everyone if not e.collided] or everyone
        errors = np.array([e.final_error for e in mine])
        profile = experiment.profiles[method]
        predicted = float(position_sigma(plan.goal_covariance))
        rows.append({
            "method": method,
            "length_m": plan.length_m,
            "predicted_sigma_m": predicted,
            "localizer_sigma_m": rms([e.final_sigma for e in mine]),
            "rms_error_m": rms(errors),
            "ratio": predicted / rms(errors),
            "mean_error_m": float(errors.mean()),
            "median_error_m": float(np.median(errors)),
            "p90_error_m": float(np.percentile(errors, 90)),
            "mean_goal_distance_m": float(np.mean([e.goal_distance for e in mine])),
            "mean_nees": float(np.mean([e.nees for e in mine])),
            "planned_readings": int(profile.readings.sum()),
            "mean_readings": float(np.mean([e.readings_applied + e.readings_rejected for e in mine])),
            "mean_rejected": float(np.mean([e.readings_rejected for e in mine])),
            "arrived": sum(e.arrived for e in everyone),
            "runs": len(everyone),
            "collided": sum(e.collided for e in everyone),
            "lost": sum(e.lost for e in everyone),
            "median_nees": float(np.median([e.nees for e in mine])),
        })
    return rows


def plot(path: Path, experiment: MonteCarlo) -> None:
    """Write :func:`make_figure` to ``path`` (PNG)."""
    import matplotlib.pyplot as plt

    figure = make_figure(experiment)
    figure.savefig(path, dpi=100)
    plt.close(figure)


def make_figure(experiment: MonteCarlo):
    """The Monte Carlo figure: executed paths, final errors vs prediction, σ(s) of every method.

    Top: the truth of every run on the map, and the final |true − believed|
    per method (box) with the predicted goal σ (bar) and the rms error (dot).
    Bottom, one panel per method: predicted σ(s), the localizer's σ(s) and the
    rms |true − believed|(s) over the runs with its 10–90 % band.
    """
    import matplotlib.pyplot as plt

    figure = plt.figure(figsize=(17, 10.5))
    methods = list(experiment.plans)
    # 12 columns: the map takes 8 and the box 4; the σ(s) panels share the bottom row.
    grid = figure.add_gridspec(2, 12, height_ratios=[1.15, 1])
    draw_runs_map(figure.add_subplot(grid[0, :8]), experiment)
    draw_final_errors(figure.add_subplot(grid[0, 8:]), experiment)
    width = 12 // len(methods)
    profile_axes = [figure.add_subplot(grid[1, width * i:width * (i + 1)]) for i in range(len(methods))]
    for ax in profile_axes[1:]:
        ax.sharey(profile_axes[0])
    for ax, method in zip(profile_axes, methods):
        draw_sigma_profile(ax, method, experiment.profiles[method], experiment.along_path(method),
                           METHOD_COLOURS.get(method, "k"))
    figure.tight_layout()
    return figure


def draw_runs_map(ax, experiment: MonteCarlo) -> None:
    """Every run's true path on the office map, with each plan dashed."""
    from brm_ros.planning.plotting import draw_world

    draw_world(ax, _world())
    for method in experiment.plans:
        for e in experiment.of(method):
            ax.plot(e.truth[:, 0], e.truth[:, 1], color=METHOD_COLOURS.get(method, "k"), alpha=0.12, linewidth=0.7)
    # Plans over all runs, the first method (brm) on top.
    for order, (method, plan) in enumerate(experiment.plans.items()):
        ax.plot(plan.waypoints[:, 0], plan.waypoints[:, 1], "--", color=METHOD_COLOURS.get(method, "k"),
                linewidth=1.8, zorder=6 - 0.1 * order, gid=f"{method}:plan",
                label=f"{method} plan ({plan.length_m:.0f} m)")
    ax.plot(*GOAL, marker="*", markersize=15, color="gold", markeredgecolor="k", linestyle="none", label="goal")
    ax.legend(loc="lower center", fontsize=8, ncol=len(experiment.plans) + 2)
    ax.set_title("True paths of every run (thin), plans (dashed)")


def draw_final_errors(ax, experiment: MonteCarlo) -> None:
    """Box of the final |true − believed| per method, predicted goal σ as a bar, rms error as a dot."""
    methods = list(experiment.plans)
    ax.boxplot([[e.final_error for e in experiment.of(m)] for m in methods], tick_labels=methods)
    for i, method in enumerate(methods, start=1):
        colour = METHOD_COLOURS.get(method, "k")
        predicted = float(position_sigma(experiment.plans[method].goal_covariance))
        error = rms([e.final_error for e in experiment.of(method)])
        ax.plot([i - 0.35, i + 0.35], [predicted, predicted], color=colour, linewidth=3, gid=f"{method}:predicted_goal",
                label=f"{method}: predicted σ {predicted:.2f} m")
        ax.plot(i, error, "D", color=colour, markeredgecolor="k", markersize=7, gid=f"{method}:rms_goal",
                label=f"{method}: rms error {error:.2f} m (×{predicted / error:.2f})")
    ax.set_ylabel("final |true − believed| [m]")
    ax.set_title(f"At the goal, {len(experiment.of(methods[0]))} seeded runs per method", fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3, axis="y")


def _world():
    from brm_ros.planning.world.beacons import load_beacons_yaml
    from brm_ros.planning.world.occupancy_map import load_map_yaml
    from brm_ros.planning.world.planning_world import PlanningWorld

    return PlanningWorld(load_map_yaml(config_file("maps/office.yaml")),
                 load_beacons_yaml(config_file("maps/office_beacons.yaml"))[1])


def along_path_rows(experiment: MonteCarlo, spacing_m: float = 1.0) -> list[dict]:
    """Prediction vs execution every ``spacing_m`` metres and at every waypoint, per method."""
    rows = []
    for method, profile in experiment.profiles.items():
        s = np.union1d(np.arange(0.0, profile.length, spacing_m), profile.waypoint_s)
        comparison = experiment.along_path(method, s)
        waypoint = {round(float(w), 9): k for k, w in enumerate(profile.waypoint_s)}
        for j, where in enumerate(s):
            rows.append({"method": method, "s_m": float(where), "waypoint": waypoint.get(round(float(where), 9), ""),
                         "predicted_sigma_m": float(comparison.predicted[j]),
                         "localizer_sigma_m": float(comparison.localizer_rms[j]),
                         "rms_error_m": float(comparison.error_rms[j]),
                         "p10_error_m": float(comparison.error_low[j]), "p90_error_m": float(comparison.error_high[j]),
                         "ratio": float(comparison.ratio[j])})
    return rows


def write_csv(path: Path, rows: list[dict]) -> None:
    """Rows of dicts (same keys) as CSV, floats with 4 decimals."""
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: f"{v:.4f}" if isinstance(v, float) else v for k, v in row.items()})


def run_rows(experiment: MonteCarlo) -> list[dict]:
    """One row per execution."""
    return [{"method": e.method, "seed": e.seed, "arrived": e.arrived, "final_error_m": e.final_error,
             "localizer_sigma_m": e.final_sigma, "goal_distance_m": e.goal_distance, "nees": e.nees,
             "sim_time_s": e.sim_time, "sweeps": e.sweeps, "readings_applied": e.readings_applied,
             "readings_rejected": e.readings_rejected, "collided": e.collided, "lost": e.lost,
             "faults": e.faults} for e in experiment.executions]


def format_table(rows: list[dict]) -> str:
    """The summary as a text table."""
    lines = [f"{'method':<9} {'plan [m]':>8} {'pred. σ':>8} {'loc. σ':>7} {'rms err':>8} {'ratio':>6} "
             f"{'mean err':>9} {'p90':>6} {'|true−goal|':>11} {'NEES':>5} {'readings':>13} {'arrived':>8} "
             f"{'collided':>8} {'lost':>5}"]
    for r in rows:
        lines.append(f"{r['method']:<9} {r['length_m']:>8.1f} {r['predicted_sigma_m']:>8.3f} "
                     f"{r['localizer_sigma_m']:>7.3f} {r['rms_error_m']:>8.3f} {r['ratio']:>6.2f} "
                     f"{r['mean_error_m']:>9.3f} {r['p90_error_m']:>6.3f} {r['mean_goal_distance_m']:>11.3f} "
                     f"{r['mean_nees']:>5.2f} {r['mean_readings']:>6.0f} / {r['planned_readings']:<4} "
                     f"{r['arrived']:>4}/{r['runs']} {r['collided']:>8} {r['lost']:>5}")
    lines.append("σ = sqrt(tr Σxy) [m]; ratio = predicted σ / rms |true − believed| at arrival; "
                 "readings: executed (mean) / planned; collided / lost: counts (lost: not collided, "
                 "> 1 m from the goal or outside the belief's 3σ)")
    return "\n".join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--methods", nargs="+", default=list(METHODS))
    parser.add_argument("--out", default="out/office_experiment")
    parser.add_argument("--faults", default="none", choices=list(FAULT_SETS),
                        help="simulated fault set (brm_ros/demo/fault_sets.py); default none")
    parser.add_argument("--steer-on", default="auto", choices=["auto", "ground_truth", "odometry", "belief"],
                        help="follower's pose: auto = the sim file's for --faults none, belief otherwise")
    parser.add_argument("--localizer", default="gated", choices=list(LOCALIZERS),
                        help="gated (shipped), plain (no gate) or nlos (gated, NLOS-aware on the map)")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    clock = time.perf_counter()
    steer_on = None if args.steer_on == "auto" else args.steer_on
    if args.faults != "none" or steer_on is not None or args.localizer != "gated":
        print(f"faults {args.faults}, steering on {steering(args.faults, steer_on) or 'the sim file'}, "
              f"localizer {args.localizer}")
    experiment = run(args.runs, args.workers, args.methods, say=lambda t: print(t, file=sys.stderr),
                     faults=args.faults, steer_on=steer_on, localizer_variant=args.localizer)
    rows = summarise(experiment)
    write_csv(out / "runs.csv", run_rows(experiment))
    write_csv(out / "summary.csv", rows)
    write_csv(out / "along_path.csv", along_path_rows(experiment))
    plot(out / "office_experiment.png", experiment)
    print(format_table(rows))
    for method in experiment.plans:
        # From 1 m on: before that, runs whose true start is drawn > 0.1 m from the start
        # waypoint first drive back to it, reading beacons the plan does not count.
        # Percentiles, not extremes: where a beacon comes into range σ drops by a factor
        # within one sweep, and runs cross that point up to a sweep (0.2 m) apart.
        comparison = experiment.along_path(method)
        ratio = comparison.ratio[comparison.s >= 1.0]
        inside = np.mean((ratio >= 0.8) & (ratio <= 1.25))
        print(f"{method}: predicted σ / rms error along the path (s ≥ 1 m, every 0.2 m): "
              f"5 % {np.percentile(ratio, 5):.2f}, median {np.median(ratio):.2f}, "
              f"95 % {np.percentile(ratio, 95):.2f}; {100 * inside:.0f} % of points in [0.8, 1.25]")
    print(f"({time.perf_counter() - clock:.0f} s; {out}/runs.csv, summary.csv, along_path.csv, office_experiment.png)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
