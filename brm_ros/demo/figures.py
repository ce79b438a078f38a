"""Panels shared by the demo's and the Monte Carlo's figures.

* :func:`draw_sigma_profile`: predicted σ(s) against the distance travelled
  along the plan, the localizer's own σ(s) and the true belief error
  |true − believed|(s) (rms over runs with a 10–90 % band, or one run's).
* :func:`draw_method_map`: one method on the map: its plan, predicted 1σ
  ellipses every few metres along it, the goal, the true and believed paths and
  the final error.

Every artist a reader would look for carries a ``gid`` (``"<method>:<what>"``)
so that tests can find it and check its data.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from .prediction import AlongPath, PredictedProfile

#: Line styles of the three σ(s) curves (the colour is the method's).
PREDICTED_STYLE = {"linestyle": "-", "linewidth": 2.0}
LOCALIZER_STYLE = {"linestyle": "--", "linewidth": 1.2}
ERROR_STYLE = {"linestyle": ":", "linewidth": 2.2}


def draw_sigma_profile(ax, method: str, profile: PredictedProfile, comparison: AlongPath,
                       colour: str) -> None:
    """Predicted σ(s), the localizer's σ(s) and |true − believed|(s) of one method.

    Parameters
    ----------
    ax : matplotlib Axes
    method : str
        Used in the labels and gids.
    profile : PredictedProfile
        Drawn at every EKF step (a turn in place is a vertical step at one ``s``).
    comparison : AlongPath
        The executed runs at ``comparison.s``; with more than one run the error
        is the rms with a 10–90 % band, with one run that run's error.
    colour : str
    """
    ax.plot(profile.s, profile.sigma, color=colour, gid=f"{method}:predicted",
            label="predicted σ (plan)", **PREDICTED_STYLE)
    many = comparison.runs > 1
    ax.plot(comparison.s, comparison.localizer_rms, color="k", gid=f"{method}:localizer",
            label="localizer σ" + (" (rms over runs)" if many else ""), **LOCALIZER_STYLE)
    ax.plot(comparison.s, comparison.error_rms, color=colour, alpha=0.9, zorder=3, gid=f"{method}:error",
            label="|true − believed|" + (f" (rms of {comparison.runs} runs)" if many else ""), **ERROR_STYLE)
    if many:
        ax.fill_between(comparison.s, comparison.error_low, comparison.error_high, color=colour, alpha=0.15,
                        linewidth=0, gid=f"{method}:error_band", label="|true − believed| 10–90 %")
    for s in profile.waypoint_s[1:-1]:
        ax.axvline(s, color="0.9", linewidth=0.6, zorder=0)
    final_predicted, final_error = float(profile.sigma[-1]), float(comparison.error_rms[-1])
    ratio = f" (ratio {final_predicted / final_error:.2f})" if many and final_error > 0 else ""
    ax.set_title(f"{method} at the goal: predicted σ {final_predicted:.2f} m,\n"
                 f"{'rms ' if many else ''}|true − believed| {final_error:.2f} m{ratio}", fontsize=10)
    ax.set_xlabel("distance travelled along the plan s [m] (grey: waypoints)")
    ax.set_ylabel("position σ = sqrt(tr Σxy) / error [m]")
    ax.set_xlim(0.0, max(profile.length, 1e-3))
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")


def ellipse_indices(profile: PredictedProfile, spacing_m: float) -> np.ndarray:
    """Steps at which to draw an ellipse: on arriving at s = 0, spacing, 2·spacing, …, and at the goal."""
    marks = np.append(np.arange(0.0, profile.length, spacing_m), profile.length)
    return np.unique(profile.index_at(marks))


def draw_method_map(ax, world, method: str, profile: PredictedProfile, waypoints, colour: str,
                    truth: Optional[np.ndarray] = None, belief: Optional[np.ndarray] = None,
                    spacing_m: float = 4.0, title: Optional[str] = None) -> None:
    """One method on the map: plan, 1σ ellipses every ``spacing_m`` metres, goal, executed paths, final error.

    Parameters
    ----------
    ax : matplotlib Axes
    world : PlanningWorld
        Map and beacons (:func:`brm_ros.planning.plotting.draw_world`).
    method : str
    profile : PredictedProfile
        Where the ellipses come from (predicted covariance on arriving at each mark).
    waypoints : array_like, shape (K, 2) or (K, 3)
    colour : str
    truth, belief : ndarray, shape (T, 2+), optional
        True and believed positions of one run; the last entries are the
        final true and believed positions.
    spacing_m : float
        Distance along the plan between ellipses.
    title : str, optional
    """
    from ..core.ellipse import ellipse_polygon
    from brm_ros.planning.plotting import draw_world

    draw_world(ax, world)
    waypoints = np.asarray(waypoints, float)
    # The plan as a wide light band under the (opaque) true path: visible where the robot left it.
    ax.plot(waypoints[:, 0], waypoints[:, 1], "-", color=colour, linewidth=6.0, alpha=0.3, zorder=4,
            solid_capstyle="round", solid_joinstyle="round", gid=f"{method}:plan",
            label=f"{method} plan ({profile.length:.1f} m)")
    for number, index in enumerate(ellipse_indices(profile, spacing_m)):
        outline = ellipse_polygon(profile.positions[index], profile.covariances[index][:2, :2], 1.0)
        ax.plot(outline[:, 0], outline[:, 1], color=colour, linewidth=1.0, alpha=0.9, zorder=3,
                gid=f"{method}:ellipse:{index}",
                label=f"predicted 1σ every {spacing_m:g} m" if number == 0 else None)
    if truth is not None and len(truth):
        ax.plot(truth[:, 0], truth[:, 1], "-", color=colour, linewidth=2.0, zorder=5,
                gid=f"{method}:truth", label="true path")
    if belief is not None and len(belief):
        ax.plot(belief[:, 0], belief[:, 1], ":", color="k", linewidth=1.0, zorder=5, gid=f"{method}:belief",
                label="believed (EKF) path")
    goal = waypoints[-1, :2]
    ax.plot(*goal, marker="*", markersize=15, color="gold", markeredgecolor="k", linestyle="none", zorder=7,
            gid=f"{method}:goal", label="goal")
    if truth is not None and belief is not None and len(truth) and len(belief):
        final_true, final_belief = np.asarray(truth)[-1, :2], np.asarray(belief)[-1, :2]
        error = float(np.linalg.norm(final_true - final_belief))
        ax.plot([final_true[0], final_belief[0]], [final_true[1], final_belief[1]], "-", color="crimson",
                linewidth=2.2, zorder=8, gid=f"{method}:final_error")
        ax.plot(*final_true, "o", color="crimson", markersize=6, zorder=8, gid=f"{method}:final_true",
                label=f"final true position (error {error:.2f} m)")
        ax.plot(*final_belief, "x", color="k", markersize=7, markeredgewidth=2, zorder=9,
                gid=f"{method}:final_belief", label="final belief")
    x0, y0 = world.occupancy_map.origin[:2]
    width, height = world.occupancy_map.size_m
    ax.set_xlim(x0, x0 + width)
    ax.set_ylim(y0, y0 + height)
    if title:
        ax.set_title(title, fontsize=10)
    ax.legend(loc="lower left", fontsize=7, framealpha=0.85)


def find_artist(figure, gid: str):
    """The artist with ``gid`` in ``figure`` (None if absent): tests and callers look panels up by it."""
    return next(iter(figure.findobj(lambda artist: artist.get_gid() == gid)), None)
