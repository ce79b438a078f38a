"""Benchmark: apply one precomputed edge transfer vs L sequential EKF steps.

Prints, for L in 10, 50, 100, 200, 500 steps, the time to get the covariance at
the end of an edge (a) from one start covariance and (b) for 1,000 edges at
once, by the scattering transfer (one star-product boundary application) and by
the sequential EKF (L predict/update steps), and their ratio, all measured in
this one run. Also prints the one-off cost of composing the transfer.

    python benchmarks/bench_transfer.py [--repeats N]
"""
from __future__ import annotations

import argparse
import sys
import timeit

import numpy as np


from brm_ros.core import ekf, star_product
from brm_ros.core.motion_model import ControlNoise, linearize_motion
from brm_ros.core.range_model import RangeModel, measurement_information


def straight_edges(count: int, steps: int, rng: np.random.Generator):
    """Per-step (G, R, M) of ``count`` straight edges of ``steps`` 0.2 m steps, shape (count, L, 3, 3)."""
    noise, model = ControlNoise(), RangeModel()
    beacons = rng.uniform(0, 50, size=(20, 2))
    start = np.column_stack([rng.uniform(10, 40, (count, 2)), rng.uniform(-np.pi, np.pi, count)])
    control = np.array([0.2, 0.0, 0.0])
    G, R, M = (np.empty((count, steps, 3, 3)) for _ in range(3))
    state = start
    for t in range(steps):
        state, G[:, t], R[:, t] = linearize_motion(state, control, noise)
        M[:, t] = measurement_information(state, beacons, model)
    return G, R, M


def best_time(function, repeats: int) -> float:
    timer = timeit.Timer(function)
    number, _ = timer.autorange()
    return min(timer.repeat(repeat=repeats, number=number)) / number


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--edges", type=int, default=1000)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    start = np.diag([0.05, 0.05, 0.01])
    print(f"{'L':>4} | {'one edge: transfer':>18} {'EKF':>10} {'ratio':>7} | "
          f"{args.edges} edges: {'transfer':>9} {'EKF':>10} {'ratio':>7} | {'compose':>9} {'goal':>6}")
    for steps in (10, 50, 100, 200, 500):
        G, R, M = straight_edges(args.edges, steps, rng)
        S = star_product.edge_scattering(G, R, M)                       # (E, 6, 6)
        S_one = S[0]
        G1, R1, M1 = G[0], R[0], M[0]

        def transfer_one():
            return star_product.apply_scattering(S_one, start, validate=False)

        def ekf_one():
            covariance = start
            for t in range(steps):
                covariance = ekf._update(ekf._predict(covariance, G1[t], R1[t]), M1[t])
            return covariance

        def transfer_batch():
            return star_product.apply_scattering(S, start, validate=False)

        def ekf_batch():
            covariance = np.broadcast_to(start, (args.edges, 3, 3))
            for t in range(steps):
                covariance = ekf._update(ekf._predict(covariance, G[:, t], R[:, t]), M[:, t])
            return covariance

        assert np.allclose(transfer_batch(), ekf_batch(), rtol=1e-9, atol=0)
        t_one, e_one = best_time(transfer_one, args.repeats), best_time(ekf_one, args.repeats)
        t_batch, e_batch = best_time(transfer_batch, args.repeats), best_time(ekf_batch, args.repeats)
        compose = best_time(lambda: star_product.edge_scattering(G1, R1, M1), args.repeats)
        goal = max(steps / 2, 100 if steps == 200 else 0)
        print(f"{steps:>4} | {t_one * 1e6:>15.1f} µs {e_one * 1e6:>7.0f} µs {e_one / t_one:>7.0f} | "
              f"{'':>{len(str(args.edges)) + 7}}{t_batch * 1e3:>6.2f} ms {e_batch * 1e3:>7.2f} ms "
              f"{e_batch / t_batch:>7.0f} | {compose * 1e6:>6.0f} µs {goal:>6.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
