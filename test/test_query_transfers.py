"""The compiled step-by-step composition of a query's edge transfers against the numpy star products and the EKF."""
import numpy as np
import pytest

from brm_ros.planning.roadmap import query_transfers

from brm_ros.planning import jit
from brm_ros.planning.roadmap.edges import discretise_edges, edge_transfers
from planning_fixtures import random_world

pytestmark = pytest.mark.skipif(not jit.available(), reason="numba is not importable here")


def _ekf(covariance, G, R, M):
    """Predict Σ̄ = G Σ Gᵀ + R, update (Σ̄⁻¹ + M)⁻¹ written as Σ̄ − Σ̄ (I + M Σ̄)⁻¹ M Σ̄ (M may be singular)."""
    for g, r, m in zip(G, R, M):
        covariance = g @ covariance @ g.T + r
        covariance = covariance - covariance @ np.linalg.solve(np.eye(3) + m @ covariance, m @ covariance)
        covariance = 0.5 * (covariance + covariance.T)
    return covariance


def _apply(S, covariance):
    W, X, Y, Z = S[:3, :3], S[:3, 3:], S[3:, :3], S[3:, 3:]
    return X + W @ np.linalg.solve(np.eye(3) - covariance @ Y, covariance) @ Z


@pytest.mark.parametrize("seed", range(4))
def test_query_transfers_are_the_star_products_and_the_ekf(seed):
    world = random_world(seed, beacons=5)
    rng = np.random.default_rng(seed)
    free = []
    while len(free) < 24:
        xy = rng.uniform([0.5, 0.5], [19.5, 11.5])
        if world.is_free(xy)[0]:
            free.append(xy)
    free = np.array(free)
    steps = discretise_edges(world, free[:12], free[12:], 0.2)       # some dark steps (M = 0), some lit
    assert (~np.any(steps.M != 0.0, axis=(1, 2))).any() and np.any(steps.M != 0.0)
    fast = query_transfers.query_edge_transfers(steps)
    np.testing.assert_allclose(fast, edge_transfers(steps), rtol=1e-11, atol=1e-12)
    start = np.diag([0.3, 0.2, 0.05])
    for e in range(12):
        span = slice(steps.offsets[e], steps.offsets[e + 1])
        expected = _ekf(start, steps.G[span], steps.R[span], steps.M[span])
        np.testing.assert_allclose(_apply(fast[e], start), expected, rtol=1e-10, atol=1e-14)
