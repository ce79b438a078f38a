"""Benchmark: the waypoint follower's heading corrections per metre driven (``roadmap.steering_per_meter``).

Drives the office plans (brm, shortest, minmax; as in
``python -m brm_ros.demo.office_experiment``) with the shipped simulator
(``config/brm_sim.yaml``: ground-truth steering, 10 Hz control) for
``--runs`` seeds each and prints, per plan, the total |T| of the periods in
which the robot drives (D > 0) divided by the distance driven: the value the
planner's prediction charges turn noise for
(:func:`brm_ros.core.motion_model.with_expected_steering`). Turns in place are
printed apart (the plan has them already).

    python benchmarks/bench_steering.py [--runs 10] [--steer-on ground_truth|odometry]
"""
from __future__ import annotations

import argparse
import sys

from brm_ros.nodes.schemas import load_node_parameters
from brm_ros.demo import office_experiment
from brm_ros.sim.settings import sim_settings_from
from brm_ros.sim.world import build_simulation, load_world


def steering_of(waypoints, seed: int, steer_on: str, max_steps: int = 8000) -> tuple[float, float, float]:
    """(|T| while driving, distance driven, |T| turning in place) of one run, rad and m."""
    settings = sim_settings_from({**load_node_parameters("brm_sim"), "seed": seed, "steer_on": steer_on})
    simulation = build_simulation(settings, load_world(settings))
    simulation.set_path(waypoints)
    steering = driven = in_place = 0.0
    for _ in range(max_steps):
        step = simulation.step()
        down, _, turn = step.control
        if down > 0:
            steering, driven = steering + abs(turn), driven + down
        else:
            in_place += abs(turn)
        if step.arrived:
            break
    return steering, driven, in_place


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--steer-on", default="ground_truth", choices=["ground_truth", "odometry"])
    args = parser.parse_args(argv)
    _, plans = office_experiment.plan_methods()
    print(f"{'plan':<9} {'length [m]':>10} {'steering [rad/m]':>16} {'in place [rad/run]':>18}")
    total_steering = total_driven = 0.0
    for method, plan in plans.items():
        runs = [steering_of(plan.waypoints, seed, args.steer_on) for seed in range(args.runs)]
        steering, driven = sum(r[0] for r in runs), sum(r[1] for r in runs)
        total_steering, total_driven = total_steering + steering, total_driven + driven
        print(f"{method:<9} {plan.length_m:>10.1f} {steering / driven:>16.4f} "
              f"{sum(r[2] for r in runs) / args.runs:>18.2f}")
    print(f"all plans: {total_steering / total_driven:.4f} rad/m ({args.runs} runs each, steering on {args.steer_on})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
