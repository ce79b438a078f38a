"""``brm-demo``: the closed loop on the bundled office map, BRM vs shortest path.

Runs the planner, the simulated UWB/odometry robot and the EKF localizer as
ROS 2 nodes in this process (DDS on loopback only), sends the goal, drives to
arrival, records a bag of the BRM run, and writes a figure and a table.
"""
from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

from ..resources import config_file

#: The bundled office map and its beacons: the config folder of this install.
MAPS = config_file("maps/office.yaml").parent


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="brm-demo", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--goal", nargs=2, type=float, default=[37.0, 12.0], metavar=("X", "Y"))
    parser.add_argument("--methods", nargs="+", default=["brm", "shortest"])
    parser.add_argument("--seed", type=int, default=1, help="simulator seed (same for every method)")
    parser.add_argument("--out", default="out/demo", help="output folder (figure, table, bag)")
    parser.add_argument("--no-bag", action="store_true", help="do not record a bag")
    parser.add_argument("--max-sim-time", type=float, default=400.0, help="simulated seconds per run")
    args = parser.parse_args(argv)
    clock = time.perf_counter()
    try:
        from ..demo.closed_loop import plot_demo, run_demo, summary_table

        out = Path(args.out)
        results = run_demo(args.goal, args.methods, args.seed, out, record_bag=not args.no_bag,
                           max_sim_time_s=args.max_sim_time,
                           planner_overrides={"map_yaml": str(MAPS / "office.yaml"),
                                              "beacons_yaml": str(MAPS / "office_beacons.yaml")},
                           say=lambda text: print(text, file=sys.stderr, flush=True))
    except (RuntimeError, ValueError, OSError) as error:
        print(f"brm-demo: error: {error}", file=sys.stderr)
        return 1
    figure = out / "closed_loop.png"
    plot_demo(figure, results, MAPS / "office.yaml", MAPS / "office_beacons.yaml")
    with open(out / "summary.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["method", "plan_length_m", "predicted_goal_sigma_m", "localizer_sigma_m",
                         "true_final_error_m", "distance_to_goal_m", "sim_time_s", "arrived"])
        for r in results:
            writer.writerow([r.method, f"{r.length_m:.2f}", f"{r.predicted_goal_sigma:.4f}",
                             f"{r.final_localizer_sigma:.4f}", f"{r.final_estimation_error:.4f}",
                             f"{r.final_goal_error:.4f}", f"{r.sim_time_s:.1f}", r.arrived])
    # σ(s) of the figure's lower panels, every 0.5 m and at every waypoint.
    with open(out / "along_path.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["method", "s_m", "predicted_sigma_m", "localizer_sigma_m", "true_error_m"])
        for r in results:
            comparison = r.along_path(spacing_m=0.5)
            for row in zip(comparison.s, comparison.predicted, comparison.localizer_rms, comparison.error_rms):
                writer.writerow([r.method] + [f"{value:.4f}" for value in row])
    print(summary_table(results))
    print(f"figure: {figure}; tables: {out / 'summary.csv'}, {out / 'along_path.csv'}"
          + (f"; bag: {results[0].bag}" if results and results[0].bag else "")
          + f"; {time.perf_counter() - clock:.0f} s")
    return 0 if all(r.arrived for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
