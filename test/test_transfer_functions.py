"""One-step transfer functions against the sequential EKF (the independent truth).

The reference filter (``trajectories.joseph_reference``) runs the textbook
predict / Kalman-gain (Joseph) update on the raw (H, Q) of every reading, one
step at a time; the transfers never see H or Q, only G, R and M.
"""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from brm_ros.core import star_product as sp
from brm_ros.core import symplectic as tr
from brm_ros.core.range_model import RangeModel
from trajectories import (information_reference, joseph_reference, random_covariance, random_trajectory,
                          relative_error)

TOLERANCE = 1e-9


@pytest.mark.parametrize("steps", [1, 2, 3, 7, 20, 64, 100, 257, 500])
def test_scattering_equals_sequential_ekf(steps):
    rng = np.random.default_rng(steps)
    trajectory = random_trajectory(rng, steps)
    S = sp.edge_scattering(trajectory.G, trajectory.R, trajectory.M)
    for _ in range(5):
        initial = random_covariance(rng)
        truth = joseph_reference(initial, trajectory)
        assert relative_error(sp.apply_scattering(S, initial), truth) < TOLERANCE


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), steps=st.integers(1, 500))
def test_scattering_equals_sequential_ekf_property(seed, steps):
    rng = np.random.default_rng(seed)
    trajectory = random_trajectory(rng, steps, beacons=int(rng.integers(0, 10)))
    initial = random_covariance(rng)
    S = sp.edge_scattering(trajectory.G, trajectory.R, trajectory.M)
    assert relative_error(sp.apply_scattering(S, initial), joseph_reference(initial, trajectory)) < TOLERANCE


def test_zero_start_covariance():
    # Σ0 = 0 (perfectly known start, paper §5.2): the result is the X block alone.
    rng = np.random.default_rng(11)
    trajectory = random_trajectory(rng, 120)
    S = sp.edge_scattering(trajectory.G, trajectory.R, trajectory.M)
    truth = joseph_reference(np.zeros((3, 3)), trajectory)
    assert relative_error(sp.apply_scattering(S, np.zeros((3, 3))), truth) < TOLERANCE
    np.testing.assert_allclose(sp.apply_scattering(S, np.zeros((3, 3))), S[:3, 3:], rtol=1e-15)


def test_nearly_singular_start_covariance():
    rng = np.random.default_rng(12)
    trajectory = random_trajectory(rng, 200)
    S = sp.edge_scattering(trajectory.G, trajectory.R, trajectory.M)
    for eigenvalues in ([1.0, 1e-12, 1e-6], [1e-14, 1e-14, 1.0], [0.5, 0.5, 0.0]):
        initial = random_covariance(rng, eigenvalues)
        initial = 0.5 * (initial + initial.T)
        truth = joseph_reference(initial, trajectory)
        assert relative_error(sp.apply_scattering(S, initial), truth) < TOLERANCE


def test_very_large_start_covariance_and_zero_information_limit():
    """Σ0 = 1e8 I is ≈ zero information (paper §5.2).

    The covariance-form Joseph filter cannot be the truth here: its first update
    subtracts quantities of size 1e8 to leave ones of size 1e-2, so float64 keeps
    only about 16 - 10 = 6 digits. The information-form filter (Λ0 = 1e-8 I,
    then Λ̄ = (I + ΦR)⁻¹Φ and Λ = Λ̄ + M) has no such cancellation and is used
    as the truth at 1e-9. Λ0 = 0 exactly goes through the information boundary.
    """
    rng = np.random.default_rng(13)
    trajectory = random_trajectory(rng, 150, beacons=8)
    S = sp.edge_scattering(trajectory.G, trajectory.R, trajectory.M)
    huge = 1e8 * np.eye(3)
    truth = information_reference(np.linalg.inv(huge), trajectory)
    assert relative_error(sp.apply_scattering(S, huge), truth) < TOLERANCE
    # The Joseph form agrees only to the digits float64 leaves it.
    assert relative_error(joseph_reference(huge, trajectory), truth) < 1e-5
    zero_information = information_reference(np.zeros((3, 3)), trajectory)
    assert relative_error(sp.apply_scattering_information(S, np.zeros((3, 3))), zero_information) < TOLERANCE
    # And Σ0 → ∞ approaches the zero-information boundary (first order in 1e-8).
    assert relative_error(sp.apply_scattering(S, huge), zero_information) < 1e-6


def test_zero_information_without_observability_is_an_error():
    trajectory = random_trajectory(np.random.default_rng(0), 5, beacons=0)
    S = sp.edge_scattering(trajectory.G, trajectory.R, trajectory.M)
    with pytest.raises(ValueError, match="unbounded"):
        sp.apply_scattering_information(S, np.zeros((3, 3)))


@pytest.mark.parametrize("steps", [1, 5, 20, 50])
def test_symplectic_form_holds_on_short_edges(steps):
    rng = np.random.default_rng(100 + steps)
    trajectory = random_trajectory(rng, steps)
    zeta = tr.edge_transfer(trajectory.G, trajectory.R, trajectory.M)
    S = sp.edge_scattering(trajectory.G, trajectory.R, trajectory.M)
    for _ in range(3):
        initial = random_covariance(rng)
        truth = joseph_reference(initial, trajectory)
        assert relative_error(tr.apply_transfer(zeta, initial), truth) < 1e-9
        # Both factored forms agree where both are well conditioned.
        assert relative_error(tr.apply_transfer(zeta, initial), sp.apply_scattering(S, initial)) < 1e-9


def test_one_step_transfer_is_symplectic():
    rng = np.random.default_rng(5)
    trajectory = random_trajectory(rng, 10)
    J = tr.symplectic_form(3)
    zetas = tr.one_step_transfer(trajectory.G, trajectory.R, trajectory.M)
    for zeta in zetas:
        np.testing.assert_allclose(zeta.T @ J @ zeta, J, atol=1e-10)


def test_symplectic_form_breaks_down_where_scattering_does_not():
    """Documents the paper's form failing: long edge, strong ranges (σ = 5 cm).

    The product of 500 symplectic ζ has condition number ~1e24; B C⁻¹ is then
    wrong by tens of percent, or C is singular to working precision, while the
    scattering form stays at round-off.
    """
    rng = np.random.default_rng(3)
    model = RangeModel(max_range=15.0, std_offset=0.05, std_slope=0.0)
    trajectory = random_trajectory(rng, 500, beacons=10, model=model)
    zeta = tr.edge_transfer(trajectory.G, trajectory.R, trajectory.M)
    S = sp.edge_scattering(trajectory.G, trajectory.R, trajectory.M)
    initial = random_covariance(rng)
    truth = joseph_reference(initial, trajectory)
    assert np.linalg.cond(zeta) > 1e20
    assert relative_error(sp.apply_scattering(S, initial), truth) < 1e-12
    try:
        symplectic_error = relative_error(tr.apply_transfer(zeta, initial), truth)
    except ValueError:  # C singular to working precision: the strongest form of failure
        symplectic_error = np.inf
    assert symplectic_error > 1e-2


def test_ragged_batches_equal_individual_edges():
    rng = np.random.default_rng(21)
    lengths = np.array([1, 7, 3, 40, 1, 16, 9])
    trajectories = [random_trajectory(rng, n) for n in lengths]
    G, R, M = (np.concatenate([getattr(t, a) for t in trajectories]) for a in "GRM")
    batched = sp.edge_scattering_ragged(G, R, M, lengths, chunk_steps=50)  # forces several chunks
    zetas = tr.edge_transfers_ragged(G, R, M, lengths)
    for i, t in enumerate(trajectories):
        np.testing.assert_allclose(batched[i], sp.edge_scattering(t.G, t.R, t.M), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(zetas[i], tr.edge_transfer(t.G, t.R, t.M), rtol=1e-12, atol=1e-15)


def test_apply_batched_over_edges_and_start_covariances():
    rng = np.random.default_rng(22)
    trajectories = [random_trajectory(rng, 30) for _ in range(4)]
    S = np.stack([sp.edge_scattering(t.G, t.R, t.M) for t in trajectories])      # (4, 6, 6)
    starts = np.stack([random_covariance(rng) for _ in range(5)])                # (5, 3, 3)
    out = sp.apply_scattering(S[:, None], starts[None])                          # (4, 5, 3, 3)
    assert out.shape == (4, 5, 3, 3)
    for i, t in enumerate(trajectories):
        for j, start in enumerate(starts):
            assert relative_error(out[i, j], joseph_reference(start, t)) < TOLERANCE


# --- algebra of the star product ---------------------------------------------------------------

def _random_layer(rng):
    trajectory = random_trajectory(rng, int(rng.integers(1, 6)))
    return sp.edge_scattering(trajectory.G, trajectory.R, trajectory.M)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_star_product_is_associative(seed):
    rng = np.random.default_rng(seed)
    a, b, c = (_random_layer(rng) for _ in range(3))
    left = sp.star(sp.star(a, b), c)
    right = sp.star(a, sp.star(b, c))
    np.testing.assert_allclose(left, right, rtol=1e-9, atol=1e-12 * np.abs(left).max())


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_star_product_identity(seed):
    a = _random_layer(np.random.default_rng(seed))
    identity = np.eye(6)
    np.testing.assert_array_equal(sp.star(identity, a), a)
    np.testing.assert_array_equal(sp.star(a, identity), a)


def test_layers_are_the_ekf_half_steps():
    rng = np.random.default_rng(7)
    initial = random_covariance(rng)
    trajectory = random_trajectory(rng, 1)
    G, R, M = trajectory.G[0], trajectory.R[0], trajectory.M[0]
    after_prediction = sp.star(sp.covariance_boundary(initial), sp.prediction_layer(G, R))[:3, 3:]
    np.testing.assert_allclose(after_prediction, G @ initial @ G.T + R, rtol=1e-13)
    after_update = sp.star(sp.covariance_boundary(after_prediction), sp.update_layer(M))[:3, 3:]
    np.testing.assert_allclose(after_update, np.linalg.inv(np.linalg.inv(after_prediction) + M), rtol=1e-9)
    # "Update, then predict" is [[G, R], [-M, Gᵀ]] (paper §6; doc/models.md).
    np.testing.assert_allclose(sp.star(sp.update_layer(M), sp.prediction_layer(G, R)),
                               np.block([[G, R], [-M, G.T]]), atol=1e-15)
    # The closed-form step layer is S^C ⋆ S^M.
    np.testing.assert_allclose(sp.step_layer(G, R, M), sp.star(sp.prediction_layer(G, R), sp.update_layer(M)),
                               rtol=1e-12, atol=1e-15)
    # The boundary-layer formula equals the star product with S0.
    S = sp.step_layer(G, R, M)
    np.testing.assert_allclose(sp.apply_scattering(S, initial),
                               sp.star(sp.covariance_boundary(initial), S)[:3, 3:], rtol=1e-13)


# --- bad input ----------------------------------------------------------------------------------

@pytest.mark.parametrize("bad,match", [
    (np.full((3, 3), np.nan), "NaN"),
    (np.diag([1.0, -0.5, 1.0]), "positive semi-definite"),
    (np.array([[1.0, 0.5, 0], [0.0, 1, 0], [0, 0, 1]]), "symmetric"),
    (np.eye(2), "shape"),
])
def test_bad_start_covariance_is_rejected_by_name(bad, match):
    S = np.eye(6)
    for apply in (sp.apply_scattering, tr.apply_transfer):
        with pytest.raises(ValueError, match=match) as error:
            apply(S, bad)
        assert "initial" in str(error.value)


def test_non_finite_transfer_is_rejected():
    S = np.eye(6)
    S[0, 0] = np.inf
    with pytest.raises(ValueError, match="S"):
        sp.apply_scattering(S, np.eye(3))
