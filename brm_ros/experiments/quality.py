"""Plan quality by execution: BRM vs PRM shortest path (paper §9.3, Fig. 4-5).

Shared by the ``noise`` and ``range`` experiments, which differ only in the
range-model parameter they sweep.

Design
------
* **Map**: obstacle-free, ``size`` m a side (100 m full size), start
  ``(0.1 size, 0.5 size)`` heading east, goal ``(0.9 size, 0.5 size)``.
* **Beacons** (paper Fig. 4: "sampled along randomised trajectories between a
  start and goal location"): ``trajectories`` random polylines from start to
  goal, each through ``via`` points at evenly spaced fractions of the
  start→goal segment, displaced sideways by a uniform draw in
  ``±lateral·size``; a beacon every ``spacing`` m of arc length (random phase),
  jittered by N(0, ``jitter``²) per axis, kept inside the map; none within
  ``goal_clear`` (5 m) of the goal. The trajectories all end at the goal, so
  without that clearance the goal sits in the densest coverage of the map,
  every route re-localises on arrival and the arrival belief (what the route
  decides) hardly matters; with it, the goal sees only the few beacons
  beyond 5 m (at the default 6 m range) and the route shows.
* **Layouts and levels**: a trial is one (layout, level) pair. A layout (its
  beacons, the roadmap's nodes and the execution seeds) depends on the layout
  index only, so every level of the sweep sees the same beacons and the same
  noise streams (common random numbers): the curves differ by the swept
  parameter, not by the draw.
* **Plans**: a roadmap of ``samples`` uniform nodes, k nearest neighbours,
  0.2 m EKF steps; the BRM (Alg. 2, measure: trace of the position block of
  Σ, since the experiment scores position) and the PRM shortest path on the
  same roadmap and query.
* **Execution**: each plan is run ``runs`` times in closed loop
  (:func:`.execute.execute_plan`: the robot steers on its EKF belief, the
  simulator draws motion noise from the planner's law and ranges from the
  range model). The score is the *true* position error at the goal
  ``|true final position - goal|``. Both methods of a layout share the run
  seeds.
* **Range model**: the project's bias (known to the filter); noise std
  ``std_offset`` (``std_slope = 0``; 0.3 m when not swept); maximum range
  ``max_range`` (6 m when not swept); no walls, so no line-of-sight test.
* **Motion model**: the project's defaults (5 % / 2 % of distance down- and
  cross-range, 0.02 rad/m heading drift, 1 % of each turn). The planner
  models the turns the executor drives (``turn_step`` = the follower's turn
  rate × control period: one sweep per 0.2 rad of turning, as per 0.2 m of
  driving).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..core.motion_model import ControlNoise
from ..core.range_model import RangeModel
from brm_ros.planning.world.occupancy_map import OccupancyMap
from brm_ros.planning.roadmap.query import attach_query
from brm_ros.planning.roadmap.belief_roadmap import PlanningError, RoadmapParams, build_roadmap
from brm_ros.planning.search.dispatch import plan_query
from brm_ros.planning.world.planning_world import PlanningWorld
from .execute import EXPERIMENT_FOLLOWER, execute_plan, seed_int, trial_seed

METHODS = ("brm", "shortest")
START_COVARIANCE = np.diag([0.01, 0.01, 0.0025])


@dataclass(frozen=True)
class QualityConfig:
    """One sweep of the plan-quality experiment (see the module docstring)."""

    name: str                      # "noise" or "range"
    parameter: str                 # swept RangeModel field: "std_offset" or "max_range"
    levels: tuple                  # values of the swept parameter
    layouts: int                   # beacon layouts (independent trials per level)
    runs: int                      # executions of each plan per layout
    seed: int = 2009
    size: float = 100.0            # map side (m)
    resolution: float = 0.5        # grid cell (m); the map is obstacle-free
    trajectories: int = 3
    via: int = 3
    lateral: float = 0.4           # sideways spread of the via points, fraction of size
    lateral_min: float = 0.0       # if > 0: via points at least this far sideways (fraction), one side per polyline
    spacing: float = 8.0           # beacon spacing along a trajectory (m)
    jitter: float = 1.0            # beacon position jitter std (m)
    goal_clear: float = 5.0        # no beacon within this distance of the goal (m)
    samples: int = 500             # roadmap nodes
    k: int = 10
    step_length: float = 0.2
    turn_step: float = EXPERIMENT_FOLLOWER.max_turn_rate * 0.2 / EXPERIMENT_FOLLOWER.speed  # rad per sweep
    std_offset: float = 0.3        # noise std when not swept (m)
    max_range: float = 6.0         # max range when not swept (m)
    measure_block: str = "position"

    def range_model(self, level: float) -> RangeModel:
        values = {"std_offset": self.std_offset, "max_range": self.max_range, self.parameter: float(level)}
        return RangeModel(std_slope=0.0, line_of_sight=False, **values)

    @property
    def start(self) -> np.ndarray:
        return np.array([0.1 * self.size, 0.5 * self.size, 0.0])

    @property
    def goal(self) -> np.ndarray:
        return np.array([0.9 * self.size, 0.5 * self.size])


def trajectory_beacons(config: QualityConfig, rng: np.random.Generator) -> tuple[np.ndarray, list]:
    """Beacons dropped along random polylines from start to goal. Returns (beacons (B, 2), polylines)."""
    start, goal = config.start[:2], config.goal
    axis = goal - start
    normal = np.array([-axis[1], axis[0]]) / np.linalg.norm(axis)
    margin = 1.0
    beacons, polylines = [], []
    for _ in range(config.trajectories):
        fractions = np.linspace(0.0, 1.0, config.via + 2)
        points = start + fractions[:, None] * axis
        if config.lateral_min > 0:      # a clear detour: every via point of this polyline on one side
            side = 1.0 if len(polylines) % 2 == 0 else -1.0
            offsets = side * rng.uniform(config.lateral_min, config.lateral, config.via) * config.size
        else:
            offsets = rng.uniform(-config.lateral, config.lateral, config.via) * config.size
        points[1:-1] += offsets[:, None] * normal
        points = np.clip(points, margin, config.size - margin)
        polylines.append(points)
        segments = np.diff(points, axis=0)
        lengths = np.hypot(segments[:, 0], segments[:, 1])
        cumulative = np.concatenate([[0.0], np.cumsum(lengths)])
        for s in np.arange(rng.uniform(0.0, config.spacing), cumulative[-1], config.spacing):
            i = min(int(np.searchsorted(cumulative, s, side="right")) - 1, len(segments) - 1)
            point = points[i] + (s - cumulative[i]) / lengths[i] * segments[i]
            beacons.append(point + rng.normal(0.0, config.jitter, 2))
    beacons = np.clip(np.array(beacons).reshape(-1, 2), margin, config.size - margin)
    beacons = beacons[np.hypot(*(beacons - goal).T) > config.goal_clear]
    return beacons, polylines


def layout(config: QualityConfig, index: int) -> dict:
    """Beacons, polylines and the roadmap seed of one layout (a function of (seed, index) only)."""
    sequence = trial_seed(config.seed, index)
    beacon_seq, roadmap_seq, runs_seq = sequence.spawn(3)
    beacons, polylines = trajectory_beacons(config, np.random.default_rng(beacon_seq))
    return {"beacons": beacons, "polylines": polylines, "roadmap_seed": seed_int(roadmap_seq),
            "run_seeds": [seed_int(s) for s in runs_seq.spawn(config.runs)]}


@lru_cache(maxsize=4)
def _free_map(size: float, resolution: float) -> OccupancyMap:
    cells = int(round(size / resolution))
    return OccupancyMap(np.zeros((cells, cells), np.int8), resolution)


def plan_layout(config: QualityConfig, index: int, level: float):
    """PlanningWorld, query and the two plans of one (layout, level). Returns (world, query, {method: Plan}, layout)."""
    spec = layout(config, index)
    world = PlanningWorld(_free_map(config.size, config.resolution), spec["beacons"], ControlNoise(),
                  config.range_model(level), robot_radius=0.2)
    params = RoadmapParams(samples=config.samples, sampler="uniform", k=config.k, seed=spec["roadmap_seed"],
                           step_length=config.step_length, turn_step=config.turn_step)
    roadmap = build_roadmap(world, params)
    query = attach_query(roadmap, config.start, config.goal)
    plans = {method: plan_query(query, START_COVARIANCE, method, measure="trace", block=config.measure_block)
             for method in METHODS}
    return world, query, plans, spec


def quality_trial(task: tuple) -> list[dict]:
    """One (layout, level): plan with both methods and execute each plan ``runs`` times.

    ``task = (config, layout index, level index)``. Rows: one per (method, run).
    """
    config, index, level_index = task
    level = float(config.levels[level_index])
    try:
        world, query, plans, spec = plan_layout(config, index, level)
    except PlanningError as error:          # should not happen on an open map; recorded, not hidden
        return [{"layout": index, "level": level, "method": method, "run": -1, "error": str(error)}
                for method in METHODS]
    rows = []
    for method, plan in plans.items():
        predicted = float(np.sqrt(np.trace(plan.goal_covariance[:2, :2])))
        for run, seed in enumerate(spec["run_seeds"]):
            result = execute_plan(plan.waypoints, config.start, START_COVARIANCE, world.beacons, world.noise,
                                  world.range_model, seed,
                                  control_period=config.step_length / EXPERIMENT_FOLLOWER.speed)
            rows.append({
                "layout": index, "level": level, "method": method, "run": run,
                "goal_error_m": result.goal_error,
                "localization_error_m": result.localization_error,
                "predicted_std_m": predicted,
                "filter_std_m": result.predicted_position_std,
                "path_length_m": plan.length_m,
                "arrived": result.arrived,
                "steps": result.steps,
                "beacons": int(len(world.beacons)),
                "error": "",
            })
    return rows


def tasks(config: QualityConfig) -> list[tuple]:
    return [(config, index, level) for level in range(len(config.levels)) for index in range(config.layouts)]


def _rms(values) -> float:
    """Root mean square of ``values`` (nan when empty)."""
    values = np.asarray(values, float)
    return float(np.sqrt(np.mean(values ** 2))) if values.size else float("nan")


def _ratio(numerator: float, denominator: float) -> float:
    """``numerator / denominator``, nan when the denominator is not positive."""
    return float(numerator / denominator) if denominator > 0 else float("nan")


def _median_layout_ratio(subset: list[dict]) -> float:
    """Median over layouts of (predicted σ / rms |true − believed| over that layout's runs).

    A layout's own plan has one predicted σ; the ratio per layout compares like with like, and the median
    is robust to the occasional falsely converged run (error metres, σ centimetres) that decides the rms.
    """
    ratios = []
    for index in sorted({r["layout"] for r in subset}):
        rows = [r for r in subset if r["layout"] == index]
        ratios.append(_ratio(rows[0]["predicted_std_m"], _rms([r["localization_error_m"] for r in rows])))
    ratios = [r for r in ratios if np.isfinite(r)]
    return float(np.median(ratios)) if ratios else float("nan")


def summarise(config: QualityConfig, rows: list[dict]) -> list[dict]:
    """Per (level, method): mean, SEM (over layouts), quartiles of the true goal error; paired gap."""
    out = []
    for level in config.levels:
        per_method = {}
        for method in METHODS:
            subset = [r for r in rows if r["level"] == float(level) and r["method"] == method and r["run"] >= 0]
            errors = np.array([r["goal_error_m"] for r in subset])
            layouts = sorted({r["layout"] for r in subset})
            layout_means = np.array([np.mean([r["goal_error_m"] for r in subset if r["layout"] == i])
                                     for i in layouts])
            per_method[method] = layout_means
            out.append({
                "level": float(level), "method": method, "n_runs": int(errors.size), "n_layouts": len(layouts),
                "mean_goal_error_m": float(errors.mean()) if errors.size else float("nan"),
                "sem_goal_error_m": float(layout_means.std(ddof=1) / np.sqrt(len(layouts)))
                if len(layouts) > 1 else float("nan"),
                "median_goal_error_m": float(np.median(errors)) if errors.size else float("nan"),
                "q25_goal_error_m": float(np.percentile(errors, 25)) if errors.size else float("nan"),
                "q75_goal_error_m": float(np.percentile(errors, 75)) if errors.size else float("nan"),
                "mean_predicted_std_m": float(np.mean([r["predicted_std_m"] for r in subset])),
                "mean_localization_error_m": float(np.mean([r["localization_error_m"] for r in subset])),
                # Predicted vs executed: the planner's σ against the rms of |true − believed| at the goal
                # (what the predicted covariance describes); about 1 for a consistent prediction.
                "rms_localization_error_m": _rms([r["localization_error_m"] for r in subset]),
                "predicted_over_rms": _ratio(np.mean([r["predicted_std_m"] for r in subset]),
                                             _rms([r["localization_error_m"] for r in subset])),
                "median_predicted_over_rms": _median_layout_ratio(subset),
                "mean_path_length_m": float(np.mean([r["path_length_m"] for r in subset])),
                "arrived_fraction": float(np.mean([bool(r["arrived"]) for r in subset])),
                # A consistent filter's true error exceeds 3× its own σ (sqrt tr Σ_xy) in about 1 % of runs
                # (2-D Gaussian); far more means false convergence (range-only EKF ambiguity).
                "overconfident_fraction": float(np.mean([r["goal_error_m"] > 3 * r["filter_std_m"] for r in subset])),
            })
        gap = per_method["shortest"] - per_method["brm"]
        for row in out[-len(METHODS):]:
            row["paired_gap_m"] = float(gap.mean())
            row["paired_gap_sem_m"] = float(gap.std(ddof=1) / np.sqrt(gap.size)) if gap.size > 1 else float("nan")
    return out


def plot(config: QualityConfig, summary: list[dict], path: str, xlabel: str, title: str) -> None:
    """Left: mean ± SEM (the paper's statistic). Right: median and quartiles of the runs (robust)."""
    import matplotlib.pyplot as plt

    from brm_ros.planning.plotting import METHOD_COLOURS

    labels = {"brm": "BRM", "shortest": "PRM shortest path"}
    figure, axes = plt.subplots(1, 2, figsize=(12, 4.6))
    for method in METHODS:
        rows = [r for r in summary if r["method"] == method]
        x = np.array([r["level"] for r in rows])
        colour = METHOD_COLOURS[method]
        style = "-" if method == "brm" else "--"
        axes[0].errorbar(x, [r["mean_goal_error_m"] for r in rows],
                         yerr=np.nan_to_num([r["sem_goal_error_m"] for r in rows]), color=colour, marker="o",
                         capsize=3, linestyle=style, label=labels[method])
        axes[1].fill_between(x, [r["q25_goal_error_m"] for r in rows], [r["q75_goal_error_m"] for r in rows],
                             color=colour, alpha=0.18, linewidth=0)
        axes[1].plot(x, [r["median_goal_error_m"] for r in rows], color=colour, marker="o", linestyle=style,
                     label=f"{labels[method]}: median, quartile band")
        axes[1].plot(x, [r["mean_predicted_std_m"] for r in rows], color=colour, linestyle=":", linewidth=1,
                     label=f"{labels[method]}: planner's predicted σ")
    n = summary[0]["n_layouts"] if summary else 0
    axes[0].set_title(f"mean ± SEM over {n} layouts × {config.runs} runs", fontsize=10)
    axes[1].set_title("median and quartiles of the runs (robust to the few lost runs)", fontsize=10)
    for ax in axes:
        ax.set_xlabel(xlabel)
        ax.set_ylabel("true position error at goal [m]")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(path, dpi=130)
    plt.close(figure)


def plot_layout(config: QualityConfig, level: float, path: str, index: int = 0) -> None:
    """The paper's Fig. 4: one layout, its beacon trajectories and both plans with ellipses."""
    import matplotlib.pyplot as plt

    from brm_ros.planning.planner import step_covariances
    from brm_ros.planning.plotting import draw_plan, draw_world

    world, query, plans, spec = plan_layout(config, index, level)
    figure, ax = plt.subplots(figsize=(7.5, 7.8))
    draw_world(ax, world, query.roadmap, show_roadmap=True)
    for polyline in spec["polylines"]:
        ax.plot(polyline[:, 0], polyline[:, 1], ":", color="tab:orange", linewidth=1, alpha=0.8)
    for position, method in enumerate(("brm", "shortest")):
        positions, covariances = step_covariances(query, plans[method])
        draw_plan(ax, plans[method], step_positions=positions, step_covariances=covariances, every=10,
                  main=position == 0)
    ax.plot(*config.start[:2], "s", color="k", markersize=8, label="start", zorder=6)
    ax.plot(*config.goal, "*", color="gold", markeredgecolor="k", markersize=14, label="goal", zorder=6)
    ax.set_xlim(0, config.size)
    ax.set_ylim(0, config.size)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=2, fontsize=8, frameon=False)
    ax.set_title(f"Layout {index}: beacons along random start→goal trajectories (dotted); "
                 f"{config.parameter} = {level:g} m", fontsize=9)
    figure.tight_layout()
    figure.savefig(path, dpi=130)
    plt.close(figure)


def replace(config: QualityConfig, **changes) -> QualityConfig:
    return dataclasses.replace(config, **{k: v for k, v in changes.items() if v is not None})


__all__ = ["METHODS", "QualityConfig", "layout", "plan_layout", "plot", "plot_layout", "quality_trial",
           "replace", "summarise", "tasks", "trajectory_beacons"]


#: Overrides of the ``--quick`` size (besides fewer layouts, levels and runs): 300 nodes, and two beacon
#: trajectories that each detour at least 25 m to one side of the start-goal line. At the full design's
#: spread the executed gap between the plans is a few tenths of the error itself and cannot be resolved
#: with a handful of executions; with a clear detour the paper's effect is large (predicted σ at the goal
#: 2-8 m for the shortest path vs 0.1-0.4 m for the BRM over seeds 1-3 and 2009) and the quick run checks
#: the mechanism rather than a marginal statistic.
QUICK = dict(samples=300, trajectories=2, lateral_min=0.25)

SUMMARY_COLUMNS = [
    ("level", "LEVEL", "g"), ("method", "method", ""), ("n_runs", "runs", "d"),
    ("mean_goal_error_m", "mean goal error [m]", ".3f"), ("sem_goal_error_m", "± SEM", ".3f"),
    ("median_goal_error_m", "median [m]", ".3f"), ("mean_predicted_std_m", "predicted σ [m]", ".3f"),
    ("rms_localization_error_m", "rms |true−believed| [m]", ".3f"),
    ("predicted_over_rms", "predicted σ / rms", ".2f"), ("median_predicted_over_rms", "median per layout", ".2f"),
    ("mean_path_length_m", "path [m]", ".1f"), ("paired_gap_m", "gap shortest−BRM [m]", ".3f"),
    ("paired_gap_sem_m", "± SEM", ".3f"), ("overconfident_fraction", "error > 3σ_filter", ".2f"),
    ("arrived_fraction", "arrived", ".2f"),
]


def run_sweep(config: QualityConfig, executor, out_dir: str, xlabel: str, title: str, level_header: str):
    """Run every (layout, level) trial, then :func:`write_report`."""
    import time

    from .runner import run_trials

    started = time.perf_counter()
    results = run_trials(executor, quality_trial, tasks(config), label=config.name)
    return write_report(config, [row for trial in results for row in trial], out_dir, xlabel, title, level_header,
                        started)


def write_report(config: QualityConfig, rows: list[dict], out_dir: str, xlabel: str, title: str,
                 level_header: str, started: float):
    """trials.csv, summary.csv, summary.md, the figure and the example layout figure."""
    import os

    from .runner import finish, format_table, write_csv

    os.makedirs(out_dir, exist_ok=True)
    failed = [row for row in rows if row.get("error")]
    trials_csv = os.path.join(out_dir, "trials.csv")
    write_csv(trials_csv, rows)
    summary = summarise(config, [row for row in rows if not row.get("error")])
    summary_csv = os.path.join(out_dir, "summary.csv")
    write_csv(summary_csv, summary)
    figure = os.path.join(out_dir, f"{config.name}.png")
    plot(config, summary, figure, xlabel, title)
    files = [trials_csv, summary_csv, figure]
    if config.lateral_min != QUICK["lateral_min"]:   # the example layout (a re-plan) is skipped at --quick size
        example = os.path.join(out_dir, f"{config.name}_layout.png")
        plot_layout(config, float(config.levels[-1] if config.name == "noise" else config.levels[0]), example)
        files.append(example)
    columns = [(key, level_header if key == "level" else header, spec) for key, header, spec in SUMMARY_COLUMNS]
    table = format_table(summary, columns)
    notes = (f"{config.layouts} layouts × {config.runs} runs per plan and level; map {config.size:g} m, "
             f"{config.samples} nodes, {config.step_length:g} m steps, seed {config.seed}."
             + (f" {len(failed)} rows failed to plan." if failed else ""))
    return finish(config.name, out_dir, files, table, summary, started, notes)
