"""Example trajectories (paper Figs. 7-8): one map, BRM vs PRM shortest path, plotted and executed.

Shared by ``indoor`` and ``campus``. The roadmap and the two plans are
computed once (deterministic by seed); the figure shows both plans with their
predicted 1σ/3σ ellipses (:func:`brm_ros.planning.plotting.plot_plans`). The
trials are ``runs`` closed-loop executions of each plan
(:func:`.execute.execute_plan`, the robot steering on its EKF belief, walls
blocking the radio): the true error at the goal, the localizer's own σ there,
and whether the true trajectory ever entered an obstacle cell (the
simulator does not stop the robot at walls; a lost robot "drives through"
them, which is what the collision column counts).
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import numpy as np

from ..core.motion_model import ControlNoise
from ..core.range_model import RangeModel
from brm_ros.planning.roadmap.query import attach_query
from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams, build_roadmap
from brm_ros.planning.search.dispatch import plan_query
from brm_ros.planning.world.planning_world import PlanningWorld
from ..sim.controller import FollowerParameters
from .execute import execute_plan, seed_int, trial_seed
from .runner import finish, format_table, run_trials, write_csv

#: Default plans of an example (``ExampleConfig.methods``); the first is drawn solid.
METHODS = ("brm", "shortest")
START_COVARIANCE = np.diag([0.01, 0.01, 0.0025])
#: The follower's turn rate (rad/s): with one sweep per control period, the planner's turn_step is
#: TURN_RATE × control period, as its step_length is speed × control period.
TURN_RATE = 1.0


@dataclass(frozen=True)
class ExampleConfig:
    name: str
    quick: bool
    seed: int
    runs: int
    samples: int
    sampler: str
    k: int
    step_length: float
    robot_radius: float
    max_range: float
    speed: float                    # follower speed (m/s); control period = step_length / speed
    measure_block: str = "full"
    layouts: int = 1                # one map (the CLI's --layouts is ignored here)
    methods: tuple = METHODS        # the first is drawn solid, the others dashed


#: name -> function(config) -> (PlanningWorld, start pose (3,), goal (2,)); filled by the experiment modules.
WORLD_BUILDERS: dict[str, Callable] = {}


@lru_cache(maxsize=4)
def example_world(config: ExampleConfig):
    """The world of an example (built once per process; workers rebuild it from the config)."""
    return WORLD_BUILDERS[config.name](config)


def range_model(config: ExampleConfig) -> RangeModel:
    return RangeModel(max_range=config.max_range, line_of_sight=True)


def make_world(config: ExampleConfig, occupancy_map, beacons) -> PlanningWorld:
    return PlanningWorld(occupancy_map, beacons, ControlNoise(), range_model(config), robot_radius=config.robot_radius)


def execution_trial(task: tuple) -> dict:
    """One closed-loop run of one plan: ``task = (config, method, waypoints, run)``."""
    config, method, waypoints, run = task
    world, start, _ = example_world(config)
    seed = seed_int(trial_seed(config.seed, run))            # both methods share the run's noise streams
    follower = FollowerParameters(speed=config.speed, max_turn_rate=TURN_RATE, waypoint_tolerance=0.1,
                                  heading_tolerance=0.05)
    result = execute_plan(waypoints, start, START_COVARIANCE, world.beacons, world.noise, world.range_model, seed,
                          line_of_sight=world.line_of_sight, follower=follower,
                          control_period=config.step_length / config.speed)
    cells = world.occupancy_map.world_to_cell(result.true_poses[:, :2])
    height, width = world.obstacles.shape
    inside = (cells[:, 0] >= 0) & (cells[:, 0] < height) & (cells[:, 1] >= 0) & (cells[:, 1] < width)
    hit = bool((~inside).any() or world.obstacles[cells[inside, 0], cells[inside, 1]].any())
    return {"method": method, "run": run, "goal_error_m": result.goal_error,
            "localization_error_m": result.localization_error, "filter_std_m": result.predicted_position_std,
            "entered_obstacle": hit, "arrived": result.arrived, "steps": result.steps,
            "ranges_applied": result.ranges_applied}


def run_example(config: ExampleConfig, executor, out_dir: str, title: str):
    started = time.perf_counter()
    os.makedirs(out_dir, exist_ok=True)
    world, start, goal = example_world(config)
    params = RoadmapParams(samples=config.samples, sampler=config.sampler, k=config.k,
                           seed=seed_int(trial_seed(config.seed, 10 ** 6)), step_length=config.step_length,
                           turn_step=TURN_RATE * config.step_length / config.speed)
    clock = time.perf_counter()
    roadmap = build_roadmap(world, params)
    build_s = time.perf_counter() - clock
    query = attach_query(roadmap, start, goal)
    plans = {m: plan_query(query, START_COVARIANCE, m, measure="trace", block=config.measure_block)
             for m in config.methods}
    figure = os.path.join(out_dir, f"{config.name}.png")
    from brm_ros.planning.plotting import plot_plans

    names = {"brm": "BRM", "minmax": "min-max BRM", "shortest": "PRM shortest path"}
    others = ", ".join(names[m] for m in config.methods[1:])
    plot_plans(figure, query, [plans[m] for m in config.methods],
               title=f"{title}: {names[config.methods[0]]} (solid) vs {others} (dashed), 1σ/3σ ellipses",
               show_roadmap=not config.name == "campus")
    tasks = [(config, m, plans[m].waypoints, run) for m in config.methods for run in range(config.runs)]
    rows = run_trials(executor, execution_trial, tasks, label=config.name)
    trials_csv = os.path.join(out_dir, "trials.csv")
    write_csv(trials_csv, rows)
    summary = []
    from brm_ros.planning.planner import step_covariances

    for m in config.methods:
        plan = plans[m]
        _, steps = step_covariances(query, plan)
        subset = [r for r in rows if r["method"] == m]
        errors = np.array([r["goal_error_m"] for r in subset])
        summary.append({
            "method": m, "path_length_m": plan.length_m, "waypoints": len(plan.waypoints),
            "predicted_trace": plan.goal_uncertainty,
            "predicted_std_m": float(np.sqrt(np.trace(plan.goal_covariance[:2, :2]))),
            "max_predicted_std_m": float(np.sqrt(steps[:, 0, 0] + steps[:, 1, 1]).max()) if len(steps) else 0.0,
            "search_s": plan.search_s, "runs": len(subset),
            "mean_goal_error_m": float(errors.mean()), "median_goal_error_m": float(np.median(errors)),
            "max_goal_error_m": float(errors.max()),
            "mean_filter_std_m": float(np.mean([r["filter_std_m"] for r in subset])),
            # Predicted vs executed: the plan's σ at the goal against the rms of |true − believed| there.
            "rms_localization_error_m": float(np.sqrt(np.mean([r["localization_error_m"] ** 2 for r in subset]))),
            "median_localization_error_m": float(np.median([r["localization_error_m"] for r in subset])),
            "entered_obstacle_fraction": float(np.mean([r["entered_obstacle"] for r in subset])),
            "arrived_fraction": float(np.mean([r["arrived"] for r in subset])),
        })
    for row in summary:
        row["predicted_over_rms"] = (row["predicted_std_m"] / row["rms_localization_error_m"]
                                     if row["rms_localization_error_m"] > 0 else float("nan"))
    summary_csv = os.path.join(out_dir, "summary.csv")
    write_csv(summary_csv, summary)
    profile = os.path.join(out_dir, f"{config.name}_sigma.png")
    plot_sigma_profile(profile, query, [plans[m] for m in config.methods], summary, rows,
                       f"{title}: predicted σ along each plan vs the executed error at the goal")
    columns = [("method", "method", ""), ("path_length_m", "path [m]", ".1f"),
               ("predicted_std_m", "predicted σ at goal [m]", ".3f"),
               ("max_predicted_std_m", "max predicted σ on the way [m]", ".3f"), ("search_s", "search [s]", ".3f"),
               ("runs", "runs", "d"), ("mean_goal_error_m", "mean true goal error [m]", ".3f"),
               ("median_goal_error_m", "median [m]", ".3f"), ("max_goal_error_m", "max [m]", ".3f"),
               ("rms_localization_error_m", "rms |true−believed| at goal [m]", ".3f"),
               ("predicted_over_rms", "predicted σ / rms", ".2f"),
               ("entered_obstacle_fraction", "runs entering an obstacle", ".2f"),
               ("arrived_fraction", "arrived", ".2f")]
    width, height = world.occupancy_map.size_m
    notes = (f"Map {width:g} m × {height:g} m at {world.occupancy_map.resolution:g} m, {len(world.beacons)} beacons "
             f"(range {config.max_range:g} m, walls block), {roadmap.node_count} nodes ({config.sampler}), "
             f"{roadmap.edge_count} directed edges, {roadmap.mean_steps_per_edge():.1f} steps of "
             f"{config.step_length:g} m per edge; roadmap build {build_s:.1f} s; seed {config.seed}.")
    return finish(config.name, out_dir, [trials_csv, summary_csv, figure, profile],
                  format_table(summary, columns), summary, started, notes)


def plot_sigma_profile(path: str, query, plans: list, summary: list[dict], rows: list[dict], title: str) -> None:
    """Predicted position σ = sqrt(tr Σ_xy) against distance travelled, one line per plan.

    At each plan's end: the rms of the executed |true − believed| at the goal (filled marker) and every
    run's own |true − believed| (small dots), so prediction and execution can be compared at a glance.

    Parameters
    ----------
    path : str
        PNG to write.
    query : Query
        The attached query the plans were searched on.
    plans : list of Plan
    summary : list of dict
        One row per plan (same order), with ``method`` and ``rms_localization_error_m``.
    rows : list of dict
        The execution trials (``method``, ``localization_error_m``).
    title : str
    """
    import matplotlib.pyplot as plt

    from brm_ros.planning.planner import step_covariances
    from brm_ros.planning.plotting import METHOD_COLOURS

    figure, ax = plt.subplots(figsize=(10, 4.4))
    for plan, row in zip(plans, summary):
        method = row["method"]
        colour = METHOD_COLOURS.get(method, None)
        positions, covariances = step_covariances(query, plan)
        positions = np.vstack([query.start_pose[None, :2], positions])
        travelled = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(positions, axis=0).T))])
        sigma = np.sqrt(np.concatenate([[np.trace(plan.covariances[0][:2, :2])],
                                        covariances[:, 0, 0] + covariances[:, 1, 1]]))
        ax.plot(travelled, sigma, color=colour, linewidth=1.4,
                label=f"{method}: predicted σ (goal {sigma[-1]:.2f} m, max {sigma.max():.2f} m)")
        runs = [r["localization_error_m"] for r in rows if r["method"] == method]
        ax.plot(np.full(len(runs), travelled[-1]), runs, ".", color=colour, alpha=0.5, markersize=4)
        ax.plot(travelled[-1], row["rms_localization_error_m"], "D", color=colour, markeredgecolor="k",
                markersize=7, label=f"{method}: executed rms |true − believed| at goal "
                                    f"{row['rms_localization_error_m']:.2f} m ({len(runs)} runs)")
    ax.set_yscale("log")
    ax.set_xlabel("distance travelled [m]")
    ax.set_ylabel("position σ / error [m]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(title, fontsize=9)
    figure.tight_layout()
    figure.savefig(path, dpi=130)
    plt.close(figure)


__all__ = ["ExampleConfig", "WORLD_BUILDERS", "example_world", "execution_trial", "make_world", "plot_sigma_profile",
           "run_example"]
