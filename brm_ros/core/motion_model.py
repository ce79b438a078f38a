"""Motion model of the robot (paper §8; doc/models.md).

State ``s = (x, y, θ)``; control ``u = (D, C, T)``: down-range distance, cross-range
distance and turn, applied as "half the turn, translate, the other half"::

    x' = x + D cos(θ + T/2) + C cos(θ + (T + π)/2)
    y' = y + D sin(θ + T/2) + C sin(θ + (T + π)/2)
    θ' = θ + T                      (wrapped to (-π, π])

Noise enters in control space, ``W = diag(σ_D², σ_C², σ_T²)``, and is mapped to
state space by ``R = V W Vᵀ`` with ``V = ∂g/∂u``. All functions broadcast over
leading batch dimensions.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from .validation import finite_array, nonnegative


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Wrap angles to (-π, π].

    Parameters
    ----------
    angle : array_like, shape (...)

    Returns
    -------
    ndarray, shape (...)
    """
    angle = np.asarray(angle, dtype=float)
    wrapped = np.mod(angle + np.pi, 2.0 * np.pi) - np.pi
    # mod maps +π to -π; the convention here keeps +π.
    return np.where(wrapped == -np.pi, np.pi, wrapped)


def wrap_angle_one(angle: float) -> float:
    """:func:`wrap_angle` of one Python float, without numpy's per-call overhead: the same bits (Python's
    float % is np.mod's). For the one-pose paths that run on every simulated step and odometry message."""
    wrapped = (angle + np.pi) % (2.0 * np.pi) - np.pi
    return np.pi if wrapped == -np.pi else wrapped


@dataclass(frozen=True)
class ControlNoise:
    """Control-noise law ``W(u) = diag(σ_D², σ_C², σ_T²)`` of one step.

    Variances grow linearly with the distance travelled ``ρ = hypot(D, C)``
    and the angle turned ``|T|`` (independent increments, a random walk), so
    the covariance after a path does not depend on how finely it is cut into
    EKF steps — the planner's 0.2 m steps and the simulator's control period
    predict the same spread::

        σ_D² = down_floor² + down_per_sqrt_meter²  · ρ
        σ_C² = cross_floor² + cross_per_sqrt_meter² · ρ
        σ_T² = turn_floor² + turn_per_sqrt_meter²  · ρ + turn_per_sqrt_radian² · |T|

    The floors are per step: tiny, they only keep ``R`` positive definite.
    (A law with σ proportional to ρ, the other usual choice, would make the
    prediction shrink as the step gets shorter.)

    Attributes
    ----------
    down_floor : float
        Down-range std per step, m.
    down_per_sqrt_meter : float
        Down-range std after 1 m, m/√m.
    cross_floor : float
        Cross-range std per step, m.
    cross_per_sqrt_meter : float
        Cross-range std after 1 m, m/√m.
    turn_floor : float
        Heading std per step, rad.
    turn_per_sqrt_meter : float
        Heading std after driving 1 m, rad/√m.
    turn_per_sqrt_radian : float
        Heading std after turning 1 rad, rad/√rad.
    """

    down_floor: float = 1e-4
    down_per_sqrt_meter: float = 0.02
    cross_floor: float = 1e-4
    cross_per_sqrt_meter: float = 0.01
    turn_floor: float = 1e-4
    turn_per_sqrt_meter: float = 0.01
    turn_per_sqrt_radian: float = 0.02

    def __post_init__(self) -> None:
        for field in fields(self):
            nonnegative(field.name, getattr(self, field.name))


def with_expected_steering(noise: ControlNoise, steering_per_meter: float) -> ControlNoise:
    """The law of a robot that also turns ``steering_per_meter`` (in total ``|T|``) per metre while driving.

    A path follower corrects its heading while it drives: small turns of zero
    mean that the planner's straight edges do not contain, each charged turn
    noise ``turn_per_sqrt_radian² |T|`` by the law. Expected over a step of
    length ρ they add ``turn_per_sqrt_radian² · steering_per_meter · ρ`` to
    σ_T², a term linear in ρ like ``turn_per_sqrt_meter² ρ``, so the planner
    charges them by driving with::

        turn_per_sqrt_meter' = sqrt(turn_per_sqrt_meter² + turn_per_sqrt_radian² · steering_per_meter)

    (the mean motion is unchanged: the corrections average out along a straight edge).

    Parameters
    ----------
    noise : ControlNoise
        The law of the executed motion (the simulator's and the localizer's).
    steering_per_meter : float
        Expected total ``|heading correction|`` per metre driven, rad/m (≥ 0; 0 returns ``noise``).

    Returns
    -------
    ControlNoise
    """
    steering_per_meter = nonnegative("steering_per_meter", steering_per_meter)
    if steering_per_meter == 0.0:
        return noise
    return replace(noise, turn_per_sqrt_meter=float(np.sqrt(
        noise.turn_per_sqrt_meter ** 2 + noise.turn_per_sqrt_radian ** 2 * steering_per_meter)))


def _check_state_control(state, control) -> tuple[np.ndarray, np.ndarray]:
    return (finite_array("state", state, trailing_shape=(3,)),
            finite_array("control", control, trailing_shape=(3,)))


def _translation(state: np.ndarray, control: np.ndarray):
    """Return the unit vectors of the down- and cross-range directions and (a, b)."""
    theta = state[..., 2]
    down, cross, turn = control[..., 0], control[..., 1], control[..., 2]
    heading_down = theta + 0.5 * turn
    heading_cross = theta + 0.5 * (turn + np.pi)
    cos_d, sin_d = np.cos(heading_down), np.sin(heading_down)
    cos_c, sin_c = np.cos(heading_cross), np.sin(heading_cross)
    # b = Δx and a = Δy of the step (the notes' a, b).
    b = down * cos_d + cross * cos_c
    a = down * sin_d + cross * sin_c
    return cos_d, sin_d, cos_c, sin_c, a, b


def motion(state, control) -> np.ndarray:
    """Apply the noise-free motion model g(s, u).

    Parameters
    ----------
    state : array_like, shape (..., 3)
        Poses (x, y, θ), metres and radians.
    control : array_like, shape (..., 3)
        Controls (D, C, T), metres and radians.

    Returns
    -------
    ndarray, shape (..., 3)
        Next poses, heading wrapped to (-π, π].
    """
    state, control = _check_state_control(state, control)
    if state.shape == control.shape == (3,):
        return _single_step(state, control, None)[0]
    *_, a, b = _translation(state, control)
    out = np.empty(np.broadcast_shapes(state.shape, control.shape))
    out[..., 0] = state[..., 0] + b
    out[..., 1] = state[..., 1] + a
    out[..., 2] = wrap_angle(state[..., 2] + control[..., 2])
    return out


def motion_jacobians(state, control) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians of g at (s, u): G = ∂g/∂s and V = ∂g/∂u.

    Parameters
    ----------
    state : array_like, shape (..., 3)
    control : array_like, shape (..., 3)

    Returns
    -------
    G : ndarray, shape (..., 3, 3)
        ``[[1, 0, -a], [0, 1, b], [0, 0, 1]]`` (det G = 1).
    V : ndarray, shape (..., 3, 3)
        ``[[cos(θ+T/2), cos(θ+(T+π)/2), -a/2], [sin(θ+T/2), sin(θ+(T+π)/2), b/2], [0, 0, 1]]``.
    """
    state, control = _check_state_control(state, control)
    cos_d, sin_d, cos_c, sin_c, a, b = _translation(state, control)
    shape = np.broadcast_shapes(state.shape, control.shape)[:-1]
    G = np.zeros(shape + (3, 3))
    G[..., 0, 0] = G[..., 1, 1] = G[..., 2, 2] = 1.0
    G[..., 0, 2] = -a
    G[..., 1, 2] = b
    V = np.zeros(shape + (3, 3))
    V[..., 0, 0], V[..., 0, 1], V[..., 0, 2] = cos_d, cos_c, -0.5 * a
    V[..., 1, 0], V[..., 1, 1], V[..., 1, 2] = sin_d, sin_c, 0.5 * b
    V[..., 2, 2] = 1.0
    return G, V


def control_noise_std(control, noise: ControlNoise) -> np.ndarray:
    """Standard deviations (σ_D, σ_C, σ_T) of the control noise for ``control``.

    Parameters
    ----------
    control : array_like, shape (..., 3)
    noise : ControlNoise

    Returns
    -------
    ndarray, shape (..., 3)
    """
    control = finite_array("control", control, trailing_shape=(3,))
    if control.shape == (3,):
        return np.array(_single_std(*control.tolist(), noise))
    travelled = np.hypot(control[..., 0], control[..., 1])
    turned = np.abs(control[..., 2])
    return np.sqrt(np.stack([
        noise.down_floor ** 2 + noise.down_per_sqrt_meter ** 2 * travelled,
        noise.cross_floor ** 2 + noise.cross_per_sqrt_meter ** 2 * travelled,
        noise.turn_floor ** 2 + noise.turn_per_sqrt_meter ** 2 * travelled + noise.turn_per_sqrt_radian ** 2 * turned,
    ], axis=-1))


def control_noise_covariance(control, noise: ControlNoise) -> np.ndarray:
    """Control-space noise covariance W(u) = diag(σ_D², σ_C², σ_T²).

    Parameters
    ----------
    control : array_like, shape (..., 3)
    noise : ControlNoise

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    std = control_noise_std(control, noise)
    W = np.zeros(std.shape + (3,))
    idx = np.arange(3)
    W[..., idx, idx] = std ** 2
    return W


def process_noise(state, control, noise: ControlNoise) -> np.ndarray:
    """State-space process noise R = V W(u) Vᵀ.

    Parameters
    ----------
    state : array_like, shape (..., 3)
    control : array_like, shape (..., 3)
    noise : ControlNoise

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    return linearize_motion(state, control, noise)[2]


def linearize_motion(state, control, noise: ControlNoise) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Next mean, G and R for one step: everything the covariance prediction needs.

    Parameters
    ----------
    state : array_like, shape (..., 3)
    control : array_like, shape (..., 3)
    noise : ControlNoise

    Returns
    -------
    next_state : ndarray, shape (..., 3)
    G : ndarray, shape (..., 3, 3)
    R : ndarray, shape (..., 3, 3)
    """
    state, control = _check_state_control(state, control)
    if state.shape == control.shape == (3,):
        return _single_step(state, control, noise)
    G, V = motion_jacobians(state, control)
    W = control_noise_covariance(control, noise)
    return motion(state, control), G, V @ W @ np.swapaxes(V, -1, -2)


def _single_step(state: np.ndarray, control: np.ndarray, noise: ControlNoise | None):
    """:func:`linearize_motion` of one checked pose and control, shape (3,) each (``noise`` None: the mean only).

    The simulator and the localizer take one step at a time, where the
    batched functions' array overhead (validation five times, zero-filled
    (3, 3) arrays, 0-d arithmetic) cost ~80 µs a step. The same floating-point
    operations in the same order, on Python floats, with numpy's own cos, sin,
    hypot and matmul: the same bits as the batched path on any machine (a
    test checks it).
    """
    x, y, theta = state.tolist()
    down, cross, turn = control.tolist()
    cos_d, cos_c = np.cos((theta + 0.5 * turn, theta + 0.5 * (turn + np.pi))).tolist()
    sin_d, sin_c = np.sin((theta + 0.5 * turn, theta + 0.5 * (turn + np.pi))).tolist()
    b = down * cos_d + cross * cos_c
    a = down * sin_d + cross * sin_c
    next_state = np.array((x + b, y + a, wrap_angle_one(theta + turn)))
    if noise is None:
        return next_state, None, None
    std_d, std_c, std_t = _single_std(down, cross, turn, noise)
    G = np.array(((1.0, 0.0, -a), (0.0, 1.0, b), (0.0, 0.0, 1.0)))
    V = np.array(((cos_d, cos_c, -0.5 * a), (sin_d, sin_c, 0.5 * b), (0.0, 0.0, 1.0)))
    W = np.array(((std_d * std_d, 0.0, 0.0), (0.0, std_c * std_c, 0.0), (0.0, 0.0, std_t * std_t)))
    return next_state, G, V @ W @ np.swapaxes(V, -1, -2)


def _single_std(down: float, cross: float, turn: float, noise: ControlNoise) -> tuple[float, float, float]:
    """:func:`control_noise_std` of one control, as floats (the same operations, see :func:`_single_step`)."""
    travelled, turned = float(np.hypot(down, cross)), abs(turn)
    return (math.sqrt(noise.down_floor ** 2 + noise.down_per_sqrt_meter ** 2 * travelled),
            math.sqrt(noise.cross_floor ** 2 + noise.cross_per_sqrt_meter ** 2 * travelled),
            math.sqrt(noise.turn_floor ** 2 + noise.turn_per_sqrt_meter ** 2 * travelled
                      + noise.turn_per_sqrt_radian ** 2 * turned))
