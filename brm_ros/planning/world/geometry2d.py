"""Small 2-D geometry predicates on batches (cells or metres): points, segments, boxes, triangles.

Used by the incremental roadmap updates to find the edges and sight lines a
map change can touch; conservative where noted.
"""
from __future__ import annotations

import numpy as np


def point_segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(S, P) distance from each point to each segment a[s] → b[s]."""
    d = b - a
    squared = np.einsum("ij,ij->i", d, d)
    rel = points[None, :, :] - a[:, None, :]
    t = np.clip(np.einsum("spj,sj->sp", rel, d) / np.where(squared > 0, squared, 1.0)[:, None], 0.0, 1.0)
    closest = a[:, None, :] + t[..., None] * d[:, None, :]
    return np.linalg.norm(points[None, :, :] - closest, axis=-1)


def segments_meet_boxes(p: np.ndarray, q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(S,) bool: segment p[s] → q[s] meets any of the boxes."""
    meets = np.zeros(len(p), dtype=bool)
    for k in range(len(lo)):
        rest = np.flatnonzero(~meets)
        if len(rest) == 0:
            break
        meets[rest] = segments_meet_boxes_pairwise(p[rest], q[rest], lo[k][None], hi[k][None])
    return meets


def segments_meet_boxes_pairwise(p, q, lo, hi) -> np.ndarray:
    """(S,) bool: segment p[s] → q[s] meets box [lo[s], hi[s]] (Liang–Barsky; lo, hi broadcast)."""
    t0 = np.zeros(len(p))
    t1 = np.ones(len(p))
    ok = np.ones(len(p), dtype=bool)
    for axis in range(2):
        d = q[:, axis] - p[:, axis]
        low = np.broadcast_to(lo[..., axis], d.shape)
        high = np.broadcast_to(hi[..., axis], d.shape)
        flat = d == 0
        ok &= ~flat | ((p[:, axis] >= low) & (p[:, axis] <= high))
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (low - p[:, axis]) / d
            tb = (high - p[:, axis]) / d
        enter = np.where(flat, -np.inf, np.minimum(ta, tb))
        leave = np.where(flat, np.inf, np.maximum(ta, tb))
        t0 = np.maximum(t0, enter)
        t1 = np.minimum(t1, leave)
    return ok & (t0 <= t1)


def point_box_distance(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    gap = np.maximum(np.maximum(lo - points, points - hi), 0.0)
    return np.hypot(gap[:, 0], gap[:, 1])


def box_box_distance(lo_a: np.ndarray, hi_a: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    gap = np.maximum(np.maximum(lo - hi_a, lo_a - hi), 0.0)
    return np.hypot(gap[:, 0], gap[:, 1])


def triangles_meet_box(a: np.ndarray, b: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(S,) bool: triangle (a, b, c)[s] meets the box (separating axis test; degenerate triangles are fine)."""
    center, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    meets = ((np.maximum(np.maximum(a, b), c) >= lo) & (np.minimum(np.minimum(a, b), c) <= hi)).all(axis=1)
    for p, q in ((a, b), (b, c), (c, a)):
        normal = np.column_stack([q[:, 1] - p[:, 1], p[:, 0] - q[:, 0]])
        pa, pb, pc = (np.einsum("ij,ij->i", v, normal) for v in (a, b, c))
        box_center = normal @ center
        box_radius = np.abs(normal) @ half
        low = np.minimum(np.minimum(pa, pb), pc)
        high = np.maximum(np.maximum(pa, pb), pc)
        meets &= (high >= box_center - box_radius) & (low <= box_center + box_radius)
    return meets


__all__ = ["box_box_distance", "point_box_distance", "point_segment_distance", "segments_meet_boxes", "segments_meet_boxes_pairwise", "triangles_meet_box"]
