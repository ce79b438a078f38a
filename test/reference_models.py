"""Independent reference models for the tests, written from the formulas.

Nothing here imports ``brm_ros``: these are the equations of the notes
(``brm-notes.md`` §2, Prentice & Roy 2009 §8-9) and of the control-noise law
documented in the README ("The models") and in the motion model's docstring,
written as plain scalar code (``math``) with a loop per beacon and per
reading, so that a test comparing the library with them compares two
independent implementations.

Motion, control u = (D, C, T)::

    x' = x + D cos(θ + T/2) + C cos(θ + (T+π)/2)
    y' = y + D sin(θ + T/2) + C sin(θ + (T+π)/2)
    θ' = θ + T                      (wrapped to (-π, π])
    G = [[1, 0, -a], [0, 1, b], [0, 0, 1]],  a = Δy, b = Δx
    V = [[cos(θ+T/2), cos(θ+(T+π)/2), -a/2], [sin(θ+T/2), sin(θ+(T+π)/2), b/2], [0, 0, 1]]
    W = diag(σ_D², σ_C², σ_T²),  ρ = hypot(D, C)
        σ_D² = down_floor² + down_per_sqrt_meter² ρ
        σ_C² = cross_floor² + cross_per_sqrt_meter² ρ
        σ_T² = turn_floor² + turn_per_sqrt_meter² ρ + turn_per_sqrt_radian² |T|
    R = V W Vᵀ

Range to a beacon at distance d::

    r = d + μ_m d + μ_c (+ noise of std σ_m d + σ_c)
    H = (1 + μ_m) [cos β, sin β, 0],  β = atan2(y - y_b, x - x_b),  Q = (σ_m d + σ_c)²
    M = Σ over visible beacons of Hᵀ Q⁻¹ H     (visible: d ≤ max range, and in line of sight)

EKF step: Σ̄ = G Σ Gᵀ + R, then one Kalman-gain update per reading in the
Joseph form Σ = (I - K H) Σ̄ (I - K H)ᵀ + K Q Kᵀ, K = Σ̄ Hᵀ / (H Σ̄ Hᵀ + Q).

Line of sight on an occupancy grid (:func:`grid_line_of_sight`) is decided
per cell by clipping the segment against each occupied square, with a
tolerance: it answers True / False only when the answer does not change if
every square grows or shrinks by the tolerance, and None otherwise.

Parameters are read by name from a mapping (``"down_floor"`` or
``"motion.down_floor"``; ``"bias_slope"`` or ``"range.bias_slope"``) or from
any object with those attributes.
"""
from __future__ import annotations

import math
from fractions import Fraction
from typing import Callable, Iterable, Optional, Sequence

import numpy as np

NOISE_FIELDS = ("down_floor", "down_per_sqrt_meter", "cross_floor", "cross_per_sqrt_meter",
                "turn_floor", "turn_per_sqrt_meter", "turn_per_sqrt_radian")
RANGE_FIELDS = ("bias_slope", "bias_offset", "std_slope", "std_offset", "max_range")


def _parameter(source, name: str, prefix: str) -> float:
    if isinstance(source, dict):
        if name in source:
            return float(source[name])
        return float(source[f"{prefix}.{name}"])
    return float(getattr(source, name))


def noise_parameters(source) -> dict:
    """The seven control-noise coefficients, by name."""
    return {name: _parameter(source, name, "motion") for name in NOISE_FIELDS}


def range_parameters(source) -> dict:
    """The range-model coefficients μ_m, μ_c, σ_m, σ_c and the max range, by name."""
    return {name: _parameter(source, name, "range") for name in RANGE_FIELDS}


# ----------------------------------------------------------------------------- motion
def wrap(angle: float) -> float:
    """Angle in (-π, π]."""
    wrapped = math.fmod(float(angle) + math.pi, 2.0 * math.pi)
    if wrapped <= 0.0:
        wrapped += 2.0 * math.pi
    return wrapped - math.pi


def _headings(state, control):
    theta = float(state[2])
    turn = float(control[2])
    return theta + turn / 2.0, theta + (turn + math.pi) / 2.0


def motion(state, control) -> np.ndarray:
    """g(s, u)."""
    x, y = float(state[0]), float(state[1])
    down, cross, turn = (float(v) for v in control)
    down_heading, cross_heading = _headings(state, control)
    return np.array([x + down * math.cos(down_heading) + cross * math.cos(cross_heading),
                     y + down * math.sin(down_heading) + cross * math.sin(cross_heading),
                     wrap(float(state[2]) + turn)])


def _a_b(state, control):
    down, cross = float(control[0]), float(control[1])
    down_heading, cross_heading = _headings(state, control)
    a = down * math.sin(down_heading) + cross * math.sin(cross_heading)
    b = down * math.cos(down_heading) + cross * math.cos(cross_heading)
    return a, b


def motion_G(state, control) -> np.ndarray:
    """G = ∂g/∂s."""
    a, b = _a_b(state, control)
    return np.array([[1.0, 0.0, -a],
                     [0.0, 1.0, b],
                     [0.0, 0.0, 1.0]])


def motion_V(state, control) -> np.ndarray:
    """V = ∂g/∂u."""
    a, b = _a_b(state, control)
    down_heading, cross_heading = _headings(state, control)
    return np.array([[math.cos(down_heading), math.cos(cross_heading), -a / 2.0],
                     [math.sin(down_heading), math.sin(cross_heading), b / 2.0],
                     [0.0, 0.0, 1.0]])


def control_variances(control, noise) -> tuple[float, float, float]:
    """(σ_D², σ_C², σ_T²) of the control-noise law."""
    p = noise_parameters(noise)
    travelled = math.hypot(float(control[0]), float(control[1]))
    turned = abs(float(control[2]))
    return (p["down_floor"] ** 2 + p["down_per_sqrt_meter"] ** 2 * travelled,
            p["cross_floor"] ** 2 + p["cross_per_sqrt_meter"] ** 2 * travelled,
            p["turn_floor"] ** 2 + p["turn_per_sqrt_meter"] ** 2 * travelled
            + p["turn_per_sqrt_radian"] ** 2 * turned)


def control_noise_W(control, noise) -> np.ndarray:
    """W(u) = diag(σ_D², σ_C², σ_T²)."""
    W = np.zeros((3, 3))
    for i, variance in enumerate(control_variances(control, noise)):
        W[i, i] = variance
    return W


def process_noise_R(state, control, noise) -> np.ndarray:
    """R = V W Vᵀ."""
    V = motion_V(state, control)
    return V @ control_noise_W(control, noise) @ V.T


# ----------------------------------------------------------------------------- range
def expected_range(distance: float, model) -> float:
    """h = d + μ_m d + μ_c."""
    p = range_parameters(model)
    return distance + p["bias_slope"] * distance + p["bias_offset"]


def range_std(distance: float, model) -> float:
    """σ = σ_m d + σ_c."""
    p = range_parameters(model)
    return p["std_slope"] * distance + p["std_offset"]


def range_jacobian(state, beacon, model) -> tuple[np.ndarray, float]:
    """H (3,) = (1 + μ_m) [cos β, sin β, 0] and Q = σ(d)² for one beacon."""
    p = range_parameters(model)
    dx, dy = float(state[0]) - float(beacon[0]), float(state[1]) - float(beacon[1])
    distance = math.hypot(dx, dy)
    bearing = math.atan2(dy, dx)
    H = np.array([(1.0 + p["bias_slope"]) * math.cos(bearing), (1.0 + p["bias_slope"]) * math.sin(bearing), 0.0])
    return H, range_std(distance, model) ** 2


def visible_beacons(position, beacons, model,
                    line_of_sight: Optional[Callable[[Sequence[float], Sequence[float]], bool]] = None) -> list:
    """Indices of the beacons within max range (and in sight, when ``line_of_sight(p, b)`` is given)."""
    max_range = range_parameters(model)["max_range"]
    seen = []
    for index, beacon in enumerate(beacons):
        distance = math.hypot(float(position[0]) - float(beacon[0]), float(position[1]) - float(beacon[1]))
        if distance == 0.0 or distance > max_range:
            continue
        if line_of_sight is not None and not line_of_sight(position, beacon):
            continue
        seen.append(index)
    return seen


def measurement_information(state, beacons, model, visible: Optional[Iterable[int]] = None,
                            line_of_sight=None) -> np.ndarray:
    """M = Σ_i H_iᵀ H_i / Q_i over the visible beacons (by default: from max range and ``line_of_sight``)."""
    if visible is None:
        visible = visible_beacons(state, beacons, model, line_of_sight)
    M = np.zeros((3, 3))
    for index in visible:
        H, Q = range_jacobian(state, beacons[index], model)
        M += np.outer(H, H) / Q
    return M


# ----------------------------------------------------------------------------- EKF
def predict(covariance, G, R) -> np.ndarray:
    """Σ̄ = G Σ Gᵀ + R."""
    G = np.asarray(G, dtype=float)
    return G @ np.asarray(covariance, dtype=float) @ G.T + np.asarray(R, dtype=float)


def joseph_update(covariance, H, Q: float) -> tuple[np.ndarray, np.ndarray]:
    """One scalar reading: (Σ⁺, K) with K = Σ Hᵀ / (H Σ Hᵀ + Q), Σ⁺ = (I - K H) Σ (I - K H)ᵀ + K Q Kᵀ."""
    covariance = np.asarray(covariance, dtype=float)
    H = np.asarray(H, dtype=float).reshape(-1)
    innovation_variance = float(H @ covariance @ H) + float(Q)
    K = covariance @ H / innovation_variance
    I_KH = np.eye(H.size) - np.outer(K, H)
    return I_KH @ covariance @ I_KH.T + float(Q) * np.outer(K, K), K


def ekf_step(covariance, state, control, noise, beacons=(), model=None, visible: Iterable[int] = (),
             reading_pose=None):
    """One planning-style step: predict at ``state`` with ``control``, then read each visible beacon
    (indices into ``beacons``) at the new mean, or at ``reading_pose`` when given, one Joseph update per
    reading. Returns (new mean, Σ)."""
    after = motion(state, control)
    at = after if reading_pose is None else np.asarray(reading_pose, dtype=float)
    covariance = predict(covariance, motion_G(state, control), process_noise_R(state, control, noise))
    for index in visible:
        H, Q = range_jacobian(at, beacons[index], model)
        covariance, _ = joseph_update(covariance, H, Q)
    return after, covariance


# ----------------------------------------------------------------------------- line of sight on a grid
def _clip_hits(p, q, x0, x1, y0, y1) -> np.ndarray:
    """Does the segment p-q meet the closed boxes [x0, x1] × [y0, y1]? (Liang-Barsky clipping;
    x0 ... y1 are arrays, one box each.)"""
    t0 = np.zeros(np.shape(x0))
    t1 = np.ones(np.shape(x0))
    hits = np.ones(np.shape(x0), dtype=bool)
    for delta, low, high, start in ((q[0] - p[0], x0, x1, p[0]), (q[1] - p[1], y0, y1, p[1])):
        if delta == 0.0:
            hits &= (low <= start) & (start <= high)
            continue
        a, b = (low - start) / delta, (high - start) / delta
        t0, t1 = np.maximum(t0, np.minimum(a, b)), np.minimum(t1, np.maximum(a, b))
    return hits & (t0 <= t1)


def _in_boxes(point, x0, x1, y0, y1) -> np.ndarray:
    return (x0 <= point[0]) & (point[0] <= x1) & (y0 <= point[1]) & (point[1] <= y1)


def _cells_holding(point, resolution: float, origin_xy) -> tuple[set, set]:
    """Rows and columns of the closed squares that hold ``point``, in exact decimal arithmetic.

    The numbers are taken as the decimals they were written as (``repr``: a
    beacon file's 16.0 or 0.175, a map's 0.05), so a point on a grid line is in
    both neighbouring squares, exactly.
    """
    def lines(value, offset):
        u = (Fraction(repr(float(value))) - Fraction(repr(float(offset)))) / Fraction(repr(float(resolution)))
        return {u.numerator // u.denominator - 1, u.numerator // u.denominator} if u.denominator == 1 \
            else {math.floor(u)}
    return lines(point[1], origin_xy[1]), lines(point[0], origin_xy[0])


def grid_line_of_sight(obstacles: np.ndarray, resolution: float, origin_xy, p, b,
                       tolerance: float) -> Optional[bool]:
    """Is the straight segment from ``p`` to beacon ``b`` clear of obstacle cells?

    ``obstacles[row, col]`` is cell (col, row) of a grid whose lower-left corner
    is ``origin_xy`` (no rotation). A cell is the closed square it covers; a
    cell that contains either end of the segment does not block (a beacon
    mounted in a wall, a robot next to one). Both ends must lie inside the grid.

    Which squares hold the beacon ``b`` is decided exactly (its coordinates as
    written, :func:`_cells_holding`); the rest within a tolerance: the answer is
    True (clear) or False (blocked) when it holds for every grid whose squares
    are up to ``tolerance`` metres larger or smaller (and ``p`` anywhere within
    that distance), and None when it does not (the segment grazes a square, or
    ``p`` lies on a square's edge, within the tolerance).
    """
    height, width = obstacles.shape
    ox, oy = float(origin_xy[0]), float(origin_xy[1])
    p = (float(p[0]), float(p[1]))
    b = (float(b[0]), float(b[1]))
    eps = float(tolerance)
    margin = eps / resolution
    for point in (p, b):
        u, v = (point[0] - ox) / resolution, (point[1] - oy) / resolution
        if not (margin < u < width - margin and margin < v < height - margin):
            return None
    # Only the obstacle cells in the segment's bounding box (grown by the tolerance) can matter.
    c0 = max(int(math.floor((min(p[0], b[0]) - eps - ox) / resolution)), 0)
    c1 = min(int(math.floor((max(p[0], b[0]) + eps - ox) / resolution)), width - 1)
    r0 = max(int(math.floor((min(p[1], b[1]) - eps - oy) / resolution)), 0)
    r1 = min(int(math.floor((max(p[1], b[1]) + eps - oy) / resolution)), height - 1)
    rows, cols = np.nonzero(obstacles[r0:r1 + 1, c0:c1 + 1])
    rows, cols = rows + r0, cols + c0
    beacon_rows, beacon_cols = _cells_holding(b, resolution, origin_xy)
    holds_beacon = np.isin(rows, list(beacon_rows)) & np.isin(cols, list(beacon_cols))
    x0 = ox + cols * resolution
    y0 = oy + rows * resolution
    x1, y1 = x0 + resolution, y0 + resolution
    grown = (x0 - eps, x1 + eps, y0 - eps, y1 + eps)
    shrunk = (x0 + eps, x1 - eps, y0 + eps, y1 - eps)
    touched = _clip_hits(p, b, *grown)                          # may touch the square
    end_surely_inside = holds_beacon | _in_boxes(p, *shrunk)
    end_maybe_inside = holds_beacon | _in_boxes(p, *grown)
    may_block = touched & ~end_surely_inside
    surely_blocks = may_block & _clip_hits(p, b, *shrunk) & ~end_maybe_inside
    if surely_blocks.any():
        return False                                            # through a square, whatever its exact size
    return None if may_block.any() else True


def read_map_obstacles(yaml_path, occupied_min: int = 65, unknown_is_occupied: bool = True):
    """Obstacle cells of a map_server map (YAML + image), read directly with PIL.

    Occupancy p = (255 - v) / 255 (or v / 255 when ``negate``) of the image's
    grey value v; trinary: p > occupied_thresh is occupied (100), p < free_thresh
    is free (0), otherwise unknown. Rows are flipped so that row 0 is the
    bottom of the map. Returns (obstacles (H, W) bool, resolution, origin (x, y)).
    """
    from pathlib import Path

    import yaml
    from PIL import Image

    yaml_path = Path(yaml_path)
    meta = yaml.safe_load(yaml_path.read_text())
    assert meta.get("mode", "trinary") == "trinary", "only trinary maps are read here"
    image = Image.open(yaml_path.parent / meta["image"]).convert("L")
    grey = np.asarray(image, dtype=float)[::-1]
    occupancy = grey / 255.0 if int(meta.get("negate", 0)) else (255.0 - grey) / 255.0
    occupied = occupancy > float(meta["occupied_thresh"])
    free = occupancy < float(meta["free_thresh"])
    unknown = ~occupied & ~free
    assert 1 <= occupied_min <= 100, "trinary cells are 0 / 100: occupied_min picks the occupied ones"
    obstacles = occupied.copy()
    if unknown_is_occupied:
        obstacles = obstacles | unknown
    return obstacles, float(meta["resolution"]), (float(meta["origin"][0]), float(meta["origin"][1]))


# ----------------------------------------------------------------------------- a plan's EKF trace
def replay_trace(steps, start_covariance, noise, model, beacons: dict, line_of_sight=None,
                 range_tolerance: float = 1e-9) -> dict:
    """Re-run the filter along a ``--trace`` (``plan_steps``) from what a trace promises, and check it.

    A step promises ``pose_before``, ``control``, ``pose_after``, ``covariance``
    (after the step), ``sweep`` (whether a UWB sweep follows it) and
    ``visible_beacons`` (ids). Everything else is rebuilt
    here: g(pose_before, control) must be pose_after; G and R = V W Vᵀ come
    from pose_before and control; the readings at pose_after from the beacon
    positions (``beacons``: id -> (x, y)), the max range and
    ``line_of_sight(p, b) -> True / False / None`` (None: too close to call).
    The visible set must equal the trace's wherever visibility is decided
    here; a pair that is too close to call (within ``range_tolerance`` of the
    max range, or ``line_of_sight`` None) takes the trace's answer and is
    counted. Each step is one predict and one Joseph update per reading, in
    the beacons' order; the covariance must match the trace's after every step
    (relative 1e-9 of its largest entry), so any wrong G, R or M shows at once.

    Returns a dict: ``covariances`` (after each step, the reference's),
    ``pairs`` (step, beacon) decided here, ``in_range`` pairs within range,
    ``blocked`` of them out of sight, ``undecided`` pairs, and ``readings``
    (updates applied).
    """
    max_range = range_parameters(model)["max_range"]
    ids = list(beacons)
    covariance = np.array(start_covariance, dtype=float)
    covariances, pairs, blocked, in_range, undecided, readings = [], 0, 0, 0, 0, 0
    previous_after = None
    for k, step in enumerate(steps):
        before = np.asarray(step["pose_before"], dtype=float)
        control = np.asarray(step["control"], dtype=float)
        after = np.asarray(step["pose_after"], dtype=float)
        predicted_pose = motion(before, control)
        assert np.allclose(predicted_pose[:2], after[:2], rtol=0, atol=1e-9), (k, predicted_pose, after)
        assert abs(wrap(predicted_pose[2] - after[2])) < 1e-9, (k, predicted_pose, after)
        if previous_after is not None:          # one continuous trajectory, headings included
            assert np.allclose(previous_after[:2], before[:2], rtol=0, atol=1e-9), (k, previous_after, before)
            assert abs(wrap(previous_after[2] - before[2])) < 1e-9, (k, previous_after, before)
        previous_after = after
        claimed = set(int(i) for i in step["visible_beacons"])
        assert claimed <= set(ids), (k, claimed)
        sweep = bool(step["sweep"])
        assert sweep or not claimed, (k, "readings without a sweep")
        visible = []
        for index, beacon_id in enumerate(ids if sweep else []):
            beacon = beacons[beacon_id]
            distance = math.hypot(after[0] - beacon[0], after[1] - beacon[1])
            if abs(distance - max_range) <= range_tolerance or distance <= range_tolerance:
                decided = None
            elif distance > max_range:
                decided = False
            else:
                in_range += 1
                decided = True if line_of_sight is None else line_of_sight(after[:2], beacon)
                if decided is False:
                    blocked += 1
            if decided is None:
                undecided += 1
                decided = beacon_id in claimed
            else:
                pairs += 1
                assert decided == (beacon_id in claimed), \
                    (f"step {k}: beacon {beacon_id} at {distance:.3f} m is {'in' if decided else 'out of'} "
                     f"sight by the reference, the trace says the opposite", after.tolist())
            if decided:
                visible.append(index)
        readings += len(visible)
        _, covariance = ekf_step(covariance, before, control, noise, [beacons[i] for i in ids], model, visible,
                                 reading_pose=after)
        reported = np.asarray(step["covariance"], dtype=float)
        scale = float(np.abs(covariance).max())
        assert np.abs(reported - covariance).max() <= 1e-9 * scale, (k, reported, covariance)
        covariances.append(covariance)
    return {"covariances": covariances, "pairs": pairs, "blocked": blocked, "in_range": in_range,
            "undecided": undecided, "readings": readings}
