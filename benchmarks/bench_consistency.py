"""Benchmark: the localizer's NEES along the consistency route at several range rates (issue #20, item 4).

The route and the setup of test/test_localizer_consistency.py (office map,
shipped simulator and localizer, steering on the truth, seeds from 100),
``--runs`` runs of ``--steps`` control periods at each ``--range-rates``
value. Prints the average NEES (3 dof) at the check steps against the
two-sided 95 % bound of the average over the runs (χ²(3N)/N), the share of
all steps (1 … --steps) whose average is inside it, and each run's NEES
averaged over the second half of the steps, as its mean over the runs ± its
standard error (runs are independent, steps of one run are not; 3 for a
consistent filter).

    python benchmarks/bench_consistency.py [--runs 300] [--steps 400] [--range-rates 2.5 5]

Measured (300 runs, seeds 100-399, doc/limitations.md): 2.5 Hz inside the
bound [2.73, 3.28] at every check step (2.95 … 3.24) and at 84 % of all steps,
second-half NEES 3.22 ± 0.08; 5 Hz 2.98 … 3.17, 96 %, 3.10 ± 0.07. Over the
first 90 seeds alone 2.5 Hz leaves its bound at step 300 (3.68 > 3.53).
"""
from __future__ import annotations

import argparse
import sys

import numpy as np
from scipy import stats

from brm_ros.core.motion_model import wrap_angle
from brm_ros.localization.ekf_localizer import EkfLocalizer
from brm_ros.localization.fusion import StreamFusion
from brm_ros.localization.settings import localizer_settings_from
from brm_ros.nodes.schemas import load_node_parameters
from brm_ros.sim.settings import sim_settings_from
from brm_ros.sim.world import build_simulation, load_world

ROUTE = np.array([[3.0, 12.0], [3.0, 22.4], [12.0, 22.4], [12.0, 21.9]])
CHECK_STEPS = (50, 100, 200, 300, 400)


def nees_along(seed: int, world, steps: int, range_rate: float) -> np.ndarray:
    """NEES after each of ``steps`` control periods of one run, shape (steps,)."""
    sim = sim_settings_from({**load_node_parameters("brm_sim"), "seed": seed, "range_rate": range_rate})
    loc = localizer_settings_from(load_node_parameters("brm_localizer"))
    simulation = build_simulation(sim, world)
    simulation.set_path(ROUTE)
    localizer = EkfLocalizer(sim.initial_pose, loc.initial_covariance, loc.control_noise, loc.range_model, loc.gate)
    fusion = StreamFusion(localizer)
    fusion.set_beacons(world.beacons)
    fusion.on_odometry(simulation.time, simulation.robot.odometry_pose)
    values = np.empty(steps)
    for k in range(steps):
        step = simulation.step()
        fusion.on_sweep(step.time, step.odometry_pose if step.odometry_due else None, *step.readings)
        error = step.true_pose - localizer.mean
        error[2] = wrap_angle(error[2])
        values[k] = error @ np.linalg.solve(localizer.covariance, error)
    return values


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=300)
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--range-rates", type=float, nargs="+", default=[2.5, 5.0])
    args = parser.parse_args(argv)
    world = load_world(sim_settings_from(load_node_parameters("brm_sim")))
    low, high = stats.chi2.ppf([0.025, 0.975], 3 * args.runs) / args.runs
    checks = [k for k in CHECK_STEPS if k <= args.steps]
    print(f"{args.runs} runs (seeds 100-{99 + args.runs}); average-NEES 95 % bound [{low:.2f}, {high:.2f}]")
    print(f"{'rate [Hz]':>9} " + " ".join(f"{'step ' + str(k):>9}" for k in checks)
          + f" {'inside':>7} {'2nd half ± se':>14}")
    for rate in args.range_rates:
        values = np.array([nees_along(seed, world, args.steps, rate) for seed in range(100, 100 + args.runs)])
        average = values.mean(axis=0)
        inside = np.mean((average >= low) & (average <= high))
        late = values[:, args.steps // 2:].mean(axis=1)
        late_text = f"{late.mean():.2f} ± {late.std(ddof=1) / np.sqrt(args.runs):.2f}"
        print(f"{rate:>9.2f} " + " ".join(f"{average[k - 1]:>9.2f}" for k in checks)
              + f" {100 * inside:>6.0f}% {late_text:>14}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
