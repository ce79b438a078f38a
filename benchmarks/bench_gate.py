"""Benchmark: the localizer's χ²(1) gate under outliers and NLOS readings, to choose its value.

Runs the office route of test/test_localizer_consistency.py (simulator and
localizer, ROS-free, steering on the truth so that every gate sees the same
path) ``--runs`` times per (fault set, gate) and prints, at the end of the
route, the average NEES (3 dof; the 95 % bound of the average over the runs
is printed too), the rms |true − believed| and the share of readings the gate
rejected. Fault sets as in brm_ros/demo/fault_sets.py; a gate of 1e12 is a
plain EKF.

    python benchmarks/bench_gate.py [--runs 30] [--steps 400] [--range-rate 2.5]
"""
from __future__ import annotations

import argparse
import sys

import numpy as np
from scipy import stats

from brm_ros.nodes.schemas import load_node_parameters
from brm_ros.core.motion_model import wrap_angle
from brm_ros.core.walls import grid_wall_count
from brm_ros.demo.fault_sets import fault_overrides
from brm_ros.localization.ekf_localizer import EkfLocalizer
from brm_ros.localization.fusion import StreamFusion
from brm_ros.localization.nlos import NlosModel
from brm_ros.localization.settings import localizer_settings_from
from brm_ros.sim.settings import sim_settings_from
from brm_ros.sim.world import build_simulation, load_world

ROUTE = np.array([[3.0, 12.0], [3.0, 22.4], [12.0, 22.4], [12.0, 21.9]])
GATES = (4.0, 6.63, 9.0, 16.0, 25.0, 1e12)


def one_run(seed, world, steps, gate, faults, range_rate, nlos_aware=False):
    sim = sim_settings_from({**load_node_parameters("brm_sim"), "seed": seed, "range_rate": range_rate,
                             **{k: v for k, v in fault_overrides(faults).items() if k != "faults.wall_contact"}})
    loc = localizer_settings_from(load_node_parameters("brm_localizer"))
    simulation = build_simulation(sim, world)
    simulation.set_path(ROUTE)
    localizer = EkfLocalizer(sim.initial_pose, loc.initial_covariance, loc.control_noise, loc.range_model, gate,
                             nlos=NlosModel() if nlos_aware else None,
                             wall_count=grid_wall_count(world.grid, world.blocked) if nlos_aware else None)
    fusion = StreamFusion(localizer)
    fusion.set_beacons(world.beacons)
    fusion.on_odometry(simulation.time, simulation.robot.odometry_pose)
    for _ in range(steps):
        step = simulation.step()
        fusion.on_sweep(step.time, step.odometry_pose, *step.readings)
    error = step.true_pose - localizer.mean
    error[2] = wrap_angle(error[2])
    c = fusion.counters
    return (float(error @ np.linalg.solve(localizer.covariance, error)), float(np.hypot(*error[:2])),
            c.ranges_rejected / max(c.ranges_applied + c.ranges_rejected, 1))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=30)
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--range-rate", type=float, default=2.5)
    args = parser.parse_args(argv)
    world = load_world(sim_settings_from(load_node_parameters("brm_sim")))
    low, high = stats.chi2.ppf([0.025, 0.975], 3 * args.runs) / args.runs
    print(f"{args.runs} runs of {args.steps} steps, ranges at {args.range_rate} Hz; average-NEES 95 % bound "
          f"[{low:.2f}, {high:.2f}]")
    print(f"{'faults':<9} {'localizer':<10} {'gate':>7} {'NEES':>8} {'rms err [m]':>12} {'rejected':>9}")
    cases = [(faults, gate, False) for faults in ("none", "outliers", "nlos") for gate in GATES]
    cases += [("nlos", gate, True) for gate in (9.0, 16.0)]
    for faults, gate, aware in cases:
        results = np.array([one_run(seed, world, args.steps, gate, faults, args.range_rate, aware)
                            for seed in range(args.runs)])
        label = "nlos-aware" if aware else ("plain" if gate >= 1e11 else "gated")
        print(f"{faults:<9} {label:<10} {gate:>7.3g} {results[:, 0].mean():>8.2f} "
              f"{np.sqrt(np.mean(results[:, 1] ** 2)):>12.3f} {100 * results[:, 2].mean():>8.1f}%")
    return 0


if __name__ == "__main__":
    sys.exit(main())
