"""Turning in place at a node: the "turn" of "turn at the node, then drive straight".

The robot reaches a node with the heading of the edge it arrived on (at the
start: the requested start heading) and turns in place onto the next edge by

    T = wrap(θ_out − θ_in)           (−π, π]

the turn the waypoint follower really drives. Edge transfers hold only the
straight drive; the turn depends on the pair (arrival edge, next edge), so the
searches apply it when they expand a label, from the label's arrival heading
(a pure turn is a handful of 3 × 3 EKF steps: cheap next to keeping one
transfer per pair of edges).

How a turn is modelled, the same way the simulator drives it
-------------------------------------------------------------
A UWB sweep is taken every ``turn_step`` radians of turning (the turn rate
divided by the range rate; 1 rad/s at 2.5 Hz is 0.4 rad), as it is every
``step_length`` metres of driving. A turn of |T| therefore takes

    r = round(|T| / turn_step)

sweeps at the node (the expected count; a straight-through node, T = 0, takes
none: its reading was the last step of the arriving edge, counted once). The
turn is cut into n = max(r, 1) equal steps u = (0, 0, T/n), each followed by
one sweep when r ≥ 1 (T = 0 exactly: no step at all). A pure turn has D = C = 0,
so G = I exactly and R = V W(u) Vᵀ (heading noise σ_T² = turn_floor² +
turn_per_sqrt_radian² |T/n|, the per-step floors in x and y). With the
random-walk noise law the split into n steps changes the heading noise only
by the (tiny) per-step floors.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from brm_ros.core.star_product import _inverse
from brm_ros.core.motion_model import ControlNoise, linearize_motion, wrap_angle


def turn_angle(heading_in, heading_out) -> np.ndarray:
    """Turn in place from ``heading_in`` onto ``heading_out``, wrapped to (−π, π]. Shape (...)."""
    return wrap_angle(np.asarray(heading_out, float) - np.asarray(heading_in, float))


def turn_readings(turn, turn_step: float) -> np.ndarray:
    """UWB sweeps taken during a turn: round(|T| / turn_step). Shape (...), int."""
    return np.rint(np.abs(np.asarray(turn, float)) / turn_step).astype(np.int64)


def turn_step_count(turn, turn_step: float) -> np.ndarray:
    """EKF steps of a turn: max(sweeps, 1), and 0 for T = 0 exactly. Shape (...), int."""
    turn = np.asarray(turn, float)
    return np.where(turn == 0.0, 0, np.maximum(turn_readings(turn, turn_step), 1))


@dataclass(frozen=True)
class TurnSteps:
    """The EKF steps of one turn in place (for traces and re-propagation).

    Attributes
    ----------
    states_before, controls, states_after : ndarray, shape (n, 3)
        Pose before the step, control (0, 0, T/n), pose after; the headings
        run from θ_in to exactly θ_out.
    G, R, M : ndarray, shape (n, 3, 3)
        Motion Jacobian (the identity), process noise, information of the
        sweep after the step (zero when the turn takes no sweep).
    reads : ndarray of bool, shape (n,)
        Whether a sweep follows the step.
    """

    states_before: np.ndarray
    controls: np.ndarray
    states_after: np.ndarray
    G: np.ndarray
    R: np.ndarray
    M: np.ndarray
    reads: np.ndarray


def turn_steps(position, heading_in: float, heading_out: float, information, noise: ControlNoise,
               turn_step: float) -> TurnSteps:
    """The EKF steps of the turn at ``position`` from ``heading_in`` onto ``heading_out``.

    Parameters
    ----------
    position : array_like, shape (2,)
    heading_in, heading_out : float
        Headings before and after the turn (rad).
    information : array_like, shape (3, 3)
        M of one sweep at ``position``.
    noise : ControlNoise
    turn_step : float
        Radians turned per sweep.

    Returns
    -------
    TurnSteps
    """
    turn = float(turn_angle(heading_in, heading_out))
    count = int(turn_step_count(turn, turn_step))
    reads = np.full(count, bool(turn_readings(turn, turn_step) >= 1))
    delta = turn / count if count else 0.0
    raw = heading_in + np.arange(count + 1) * delta     # as propagate_turns linearises
    heading = wrap_angle(raw)
    heading[0] = heading_in                             # continuous with the step before ...
    heading[-1] = heading_out                           # ... and ends exactly on the next edge
    x, y = float(position[0]), float(position[1])
    before = np.column_stack([np.full(count, x), np.full(count, y), heading[:-1]])
    after = np.column_stack([np.full(count, x), np.full(count, y), heading[1:]])
    controls = np.column_stack([np.zeros(count), np.zeros(count), np.full(count, delta)])
    linearised = np.column_stack([np.zeros(count), np.zeros(count), raw[:-1]])
    _, G, R = linearize_motion(linearised.reshape(-1, 3), controls.reshape(-1, 3), noise)
    M = np.where(reads[:, None, None], np.asarray(information, float), 0.0)
    return TurnSteps(before.reshape(-1, 3), controls.reshape(-1, 3), after.reshape(-1, 3),
                     G.reshape(-1, 3, 3), R.reshape(-1, 3, 3), M.reshape(-1, 3, 3), reads)


def propagate_turns(covariances, heading_in, turn, information, noise: ControlNoise,
                    turn_step: float) -> np.ndarray:
    """Covariances after turning in place, for a batch of (belief, turn) pairs.

    The EKF steps of :func:`turn_steps`, all pairs advanced together and
    written out for a pure turn (the search's hot path): G = I, so the
    prediction adds R, whose x-y block is the floors rotated to the step's
    mid heading φ (V = [[cos φ, −sin φ, 0], [sin φ, cos φ, 0], [0, 0, 1]] when
    D = C = 0) and whose heading variance is turn_floor² +
    turn_per_sqrt_radian² |T/n|; the update is (I + Σ̄M)⁻¹Σ̄.

    Parameters
    ----------
    covariances : array_like, shape (B, 3, 3)
        Σ on arrival at the node.
    heading_in : array_like, shape (B,)
        Arrival heading (rad).
    turn : array_like, shape (B,)
        Turn T (rad, from :func:`turn_angle`).
    information : array_like, shape (B, 3, 3)
        M of one sweep at each pair's node.
    noise : ControlNoise
    turn_step : float

    Returns
    -------
    ndarray, shape (B, 3, 3)
        Σ facing the next edge, before driving it.
    """
    out = np.array(covariances, dtype=float, copy=True).reshape(-1, 3, 3)
    turn = np.asarray(turn, float).reshape(-1)
    count = turn_step_count(turn, turn_step)
    if not count.any():
        return out
    heading_in = np.broadcast_to(np.asarray(heading_in, float), turn.shape)
    information = np.broadcast_to(np.asarray(information, float), out.shape)
    order = np.argsort(-count, kind="stable")             # most steps first: the active pairs are a prefix
    count = count[order]
    moving = int(np.count_nonzero(count))
    order, count = order[:moving], count[:moving]
    current = out[order]
    delta = turn[order] / count
    start = heading_in[order]
    M = information[order]
    reads = turn_readings(turn[order], turn_step) >= 1
    down2, cross2 = noise.down_floor ** 2, noise.cross_floor ** 2
    heading_noise = noise.turn_floor ** 2 + noise.turn_per_sqrt_radian ** 2 * np.abs(delta)
    identity = np.eye(3)
    for k in range(int(count[0])):
        active = int(np.count_nonzero(count > k))
        phi = start[:active] + (k + 0.5) * delta[:active]
        c, s = np.cos(phi), np.sin(phi)
        block = current[:active]
        block[:, 0, 0] += down2 * c * c + cross2 * s * s
        block[:, 1, 1] += down2 * s * s + cross2 * c * c
        block[:, 0, 1] += (down2 - cross2) * c * s
        block[:, 1, 0] += (down2 - cross2) * c * s
        block[:, 2, 2] += heading_noise[:active]
        sweep = np.flatnonzero(reads[:active])
        if sweep.size:
            predicted = block[sweep]
            updated = _inverse(identity + predicted @ M[sweep]) @ predicted
            block[sweep] = 0.5 * (updated + np.swapaxes(updated, -1, -2))
    out[order] = current
    return out


__all__ = ["TurnSteps", "propagate_turns", "turn_angle", "turn_readings", "turn_step_count", "turn_steps"]
