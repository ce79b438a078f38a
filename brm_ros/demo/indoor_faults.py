"""The paper's indoor experiment (:mod:`brm_ros.experiments.indoor`) under the fault sets.

Same world, roadmap, plans and follower as ``brm-experiments indoor``
(rooms and corridors 70 m across, 1 m/s, one 0.2 m planner step per control
period, steering on the belief); each plan is executed under each fault set
of :mod:`.fault_sets` with :func:`brm_ros.experiments.execute.execute_plan`.
The beacon faults (dropout, moved) hit the beacon that the BRM plan expects
to read most often (computed from the plan, walls blocking), the indoor
analogue of the office's beacon 8. Rows have the keys of
:func:`.office_experiment.summarise` that :func:`.fault_experiment.format_failures` prints.
"""
from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from typing import Sequence

import numpy as np

from ..core.range_model import visible_beacons
from ..core.walls import grid_wall_count
from ..experiments import indoor
from ..experiments.examples import START_COVARIANCE, TURN_RATE, example_world
from ..experiments.execute import execute_plan, seed_int, trial_seed
from ..localization.nlos import NlosModel
from ..sim.contact import footprint_contact
from ..sim.controller import FollowerParameters
from ..sim.faults import FAULT_FIELDS, FaultParameters
from .fault_sets import LOCALIZERS, fault_overrides
from .office_experiment import is_lost, rms

#: ``brm_localizer`` gate of the plain variant, read from :data:`.fault_sets.LOCALIZERS`.
PLAIN_GATE = LOCALIZERS["plain"]["gate"]


def indoor_plans(methods: Sequence[str] = ("brm", "shortest"), drop_beacon=None):
    """The indoor experiment's configuration and one plan per method (as ``run_example`` makes them).

    ``drop_beacon``: plan without this beacon (the planner's answer once ``/beacons`` drops it).
    """
    from brm_ros.planning.roadmap.query import attach_query
    from brm_ros.planning.roadmap.belief_roadmap import RoadmapParams, build_roadmap
    from brm_ros.planning.search.dispatch import plan_query

    config = indoor.config()
    world, start, goal = example_world(config)
    if drop_beacon is not None:
        world = world.with_beacons(np.delete(world.beacons, drop_beacon, axis=0))
    params = RoadmapParams(samples=config.samples, sampler=config.sampler, k=config.k,
                           seed=seed_int(trial_seed(config.seed, 10 ** 6)), step_length=config.step_length,
                           turn_step=TURN_RATE * config.step_length / config.speed)
    query = attach_query(build_roadmap(world, params), start, goal)
    plans = {m: plan_query(query, START_COVARIANCE, m, measure="trace", block=config.measure_block)
             for m in methods}
    return config, plans


def most_read_beacon(world, waypoints, spacing_m: float = 0.2) -> int:
    """Index of the beacon visible (range and walls) from the most points every ``spacing_m`` along the path."""
    waypoints = np.asarray(waypoints, float)[:, :2]
    points = np.concatenate([np.linspace(a, b, max(int(np.hypot(*(b - a)) / spacing_m), 1) + 1)
                             for a, b in zip(waypoints[:-1], waypoints[1:])])
    visible = visible_beacons(points, world.beacons, world.range_model, world.line_of_sight)
    return int(np.argmax(visible.sum(axis=0)))


def indoor_faults(name: str, victim: int) -> FaultParameters:
    """Fault set ``name`` with its beacon faults aimed at beacon ``victim``."""
    overrides = fault_overrides(name)
    for key in ("faults.dropout_beacon", "faults.moved_beacon"):
        if key in overrides:
            overrides[key] = victim
    values = {field: overrides[f"faults.{field}"] for field in FAULT_FIELDS if f"faults.{field}" in overrides}
    return FaultParameters(**values)


def indoor_trial(task: tuple) -> dict:
    """One run: ``task = (config, method, waypoints, run, faults, localizer_variant)``."""
    config, method, waypoints, run, faults, variant = task
    if variant not in ("gated", "plain", "nlos"):
        raise ValueError(f"localizer {variant!r}: the indoor runs know gated, plain and nlos (the simulated "
                         "robot and the localizer share one motion law there)")
    world, start, _ = example_world(config)
    follower = FollowerParameters(speed=config.speed, max_turn_rate=TURN_RATE, waypoint_tolerance=0.1,
                                  heading_tolerance=0.05)
    wall_count = grid_wall_count(world.occupancy_map, world.obstacles)
    touches = footprint_contact(world.occupancy_map, world.obstacles, faults.footprint_radius)
    result = execute_plan(waypoints, start, START_COVARIANCE, world.beacons, world.noise, world.range_model,
                          seed_int(trial_seed(config.seed, run)), line_of_sight=world.line_of_sight,
                          follower=follower, control_period=config.step_length / config.speed,
                          gate=PLAIN_GATE if variant == "plain" else 9.0, faults=faults, wall_count=wall_count,
                          touches=touches, nlos=NlosModel() if variant == "nlos" else None)
    truth, belief, covariance = result.true_poses[-1], result.believed_poses[-1], result.final_covariance
    error = truth - belief
    error[2] = (error[2] + np.pi) % (2 * np.pi) - np.pi
    return {"method": method, "run": run, "arrived": result.arrived, "collided": result.collided,
            "lost": not result.collided and is_lost(truth[:2], result.goal, belief[:2], covariance[:2, :2]),
            "final_error_m": result.localization_error, "localizer_sigma_m": result.predicted_position_std,
            "nees": float(error @ np.linalg.solve(covariance, error))}


def run_indoor(runs: int, sets: Sequence[str], localizers: Sequence[str], methods=("brm", "shortest"),
               workers: int = 2, say=print) -> list[dict]:
    """One row per (fault set, localizer, method), keys as :func:`.office_experiment.summarise` (a subset)."""
    from ..experiments.runner import safe_process_context

    config, plans = indoor_plans(methods)
    world, _, _ = example_world(config)
    victim = most_read_beacon(world, plans[methods[0]].waypoints)
    say(f"  indoor: beacon faults on beacon {victim} at {world.beacons[victim].round(1).tolist()}")
    rows = []
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=safe_process_context()) if workers > 1 else None
    try:
        for name in sets:
            these_plans = plans
            if name == "dropout-replanned":
                these_plans = indoor_plans(methods, drop_beacon=victim)[1]
            faults = indoor_faults("dropout" if name == "dropout-replanned" else name, victim)
            for variant in localizers:
                tasks = [(config, m, these_plans[m].waypoints, run, faults, variant)
                         for m in methods for run in range(runs)]
                results = list(pool.map(indoor_trial, tasks) if pool else map(indoor_trial, tasks))
                for m in methods:
                    everyone = [r for r in results if r["method"] == m]
                    mine = [r for r in everyone if not r["collided"]] or everyone   # as office_experiment.summarise
                    predicted = float(np.sqrt(np.trace(these_plans[m].goal_covariance[:2, :2])))
                    error = rms([r["final_error_m"] for r in mine])
                    rows.append({"world": "indoor", "faults": name, "localizer": variant, "method": m,
                                 "runs": len(everyone),
                                 "arrived": sum(r["arrived"] for r in everyone),
                                 "collided": sum(r["collided"] for r in everyone),
                                 "lost": sum(r["lost"] for r in everyone),
                                 "predicted_sigma_m": predicted, "rms_error_m": error, "ratio": predicted / error,
                                 "localizer_sigma_m": rms([r["localizer_sigma_m"] for r in mine]),
                                 "median_nees": float(np.median([r["nees"] for r in mine]))})
                say(f"  indoor {name} / {variant} done")
    finally:
        if pool is not None:
            pool.shutdown()
    return rows
