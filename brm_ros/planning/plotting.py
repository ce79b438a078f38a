"""Figures: the map, beacons, roadmap, plans and their predicted covariance ellipses."""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from brm_ros.core.ellipse import ellipse_polygon
from brm_ros.planning.roadmap.query import Query
from brm_ros.planning.search.plan import Plan, step_covariances

#: Colours per method in every figure.
METHOD_COLOURS = {"brm": "tab:blue", "brm-ekf": "tab:cyan", "minmax": "tab:purple", "shortest": "tab:red",
                  "bounded": "tab:olive",
                  "exact": "tab:green"}


def _axes_extent(world) -> list[float]:
    m = world.occupancy_map
    x0, y0, _ = m.origin
    width, height = m.size_m
    return [x0, x0 + width, y0, y0 + height]


def draw_world(ax, world, roadmap=None, show_roadmap: bool = True) -> None:
    """Map (obstacles dark, inflation light), beacons with their range, optional roadmap edges."""
    image = np.zeros(world.obstacles.shape + (3,))
    image[:] = 1.0
    image[world.inflated] = (0.85, 0.85, 0.85)
    image[world.obstacles] = (0.15, 0.15, 0.15)
    ax.imshow(image, origin="lower", extent=_axes_extent(world), interpolation="nearest")
    if roadmap is not None and show_roadmap and roadmap.edge_count:
        from matplotlib.collections import LineCollection

        a = roadmap.nodes[roadmap.edge_source]
        b = roadmap.nodes[roadmap.edge_target]
        ax.add_collection(LineCollection(np.stack([a, b], axis=1), colors=(0.6, 0.6, 0.6, 0.25),
                                         linewidths=0.4, zorder=1))
        ax.plot(roadmap.nodes[:, 0], roadmap.nodes[:, 1], ".", color="0.5", markersize=1.5, zorder=1)
    if len(world.beacons):
        ax.plot(world.beacons[:, 0], world.beacons[:, 1], "^", color="tab:orange", markersize=7,
                markeredgecolor="k", label="beacons", zorder=5)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def draw_plan(ax, plan: Plan, label: Optional[str] = None, colour: Optional[str] = None,
              step_positions: Optional[np.ndarray] = None, step_covariances: Optional[np.ndarray] = None,
              sigmas: Sequence[float] = (1.0, 3.0), every: int = 4, main: bool = True,
              risk_sigma: Optional[float] = None) -> None:
    """A plan's path and its 1σ / 3σ position ellipses (at waypoints, or every few EKF steps).

    ``main=False`` draws a comparison: dashed, thinner, beneath the main plan.
    ``risk_sigma`` = k additionally draws the k-σ ellipse of the collision
    bound (dashed) at every EKF step: for a plan admitted under δ, with
    k = sqrt(−2 ln δ), none of them reaches into an inflated obstacle.
    """
    colour = colour or METHOD_COLOURS.get(plan.method, "k")
    label = label or f"{plan.method}: uncertainty at goal {plan.goal_uncertainty:.3g}, {plan.length_m:.1f} m"
    ax.plot(plan.waypoints[:, 0], plan.waypoints[:, 1], "-o" if main else "--.", color=colour,
            markersize=3, linewidth=2.2 if main else 1.3, label=label, zorder=4.5 if main else 4)
    if step_positions is not None and len(step_positions):
        centres, covariances = step_positions[::every], step_covariances[::every]
    else:
        centres, covariances = plan.waypoints[:, :2], plan.covariances
    for centre, covariance in zip(centres, covariances):
        for sigma, alpha in zip(sigmas, (0.9, 0.45, 0.3)):
            outline = ellipse_polygon(centre, covariance[:2, :2], sigma)
            ax.plot(outline[:, 0], outline[:, 1], color=colour, linewidth=0.7, alpha=alpha, zorder=3)
    if risk_sigma:
        all_centres = step_positions if step_positions is not None and len(step_positions) else centres
        all_covariances = step_covariances if step_positions is not None and len(step_positions) else covariances
        for centre, covariance in zip(all_centres, all_covariances):
            outline = ellipse_polygon(centre, covariance[:2, :2], risk_sigma)
            ax.plot(outline[:, 0], outline[:, 1], color=colour, linewidth=0.5, linestyle="--",
                    alpha=0.6 if main else 0.35, zorder=3)


def plot_plans(path: str, query: Query, plans: Sequence[Plan], title: str = "",
               show_roadmap: bool = True, risk_sigma: Optional[float] = None) -> None:
    """Write a PNG: world, roadmap, and each plan with its ellipses along the path.

    ``risk_sigma`` = k adds each plan's k-σ ellipse at every EKF step (see :func:`draw_plan`).
    """
    # A Figure of its own (not pyplot): no global backend switch, nothing left open in a caller's session.
    from matplotlib.figure import Figure

    world = query.roadmap.world
    width, height = world.occupancy_map.size_m
    figure = Figure(figsize=(10, max(4.0, 10 * height / max(width, 1e-9)) + 0.8))
    ax = figure.subplots()
    draw_world(ax, world, query.roadmap, show_roadmap)
    for index, plan in enumerate(plans):
        positions, covariances = step_covariances(query, plan)
        draw_plan(ax, plan, step_positions=positions, step_covariances=covariances, main=index == 0,
                  risk_sigma=risk_sigma)
    ax.plot(*query.start_pose[:2], "s", color="k", markersize=8, label="start", zorder=6)
    ax.plot(*query.goal_xy, "*", color="gold", markeredgecolor="k", markersize=14, label="goal", zorder=6)
    ax.set_xlim(_axes_extent(world)[:2])
    ax.set_ylim(_axes_extent(world)[2:])
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=3, fontsize=8, frameon=False)
    ax.set_title(title or "Belief roadmap plans (1σ and 3σ position ellipses)")
    figure.tight_layout()
    figure.savefig(path, dpi=130)


def plot_pareto(path: str, plans: Sequence[Plan], title: str = "") -> None:
    """Write a figure of the trade-off curve: goal σ [m] against path length [m], one labelled point per plan."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    lengths = [p.length_m for p in plans]
    sigmas = [p.goal_sigma for p in plans]
    ax.plot(lengths, sigmas, "-", color="0.6", drawstyle="steps-post", zorder=1)
    for plan in plans:
        marker = "o" if plan.complete else "s"
        ax.plot(plan.length_m, plan.goal_sigma, marker, color="tab:blue", zorder=2)
        ax.annotate(plan.method, (plan.length_m, plan.goal_sigma), textcoords="offset points", xytext=(4, 4),
                    fontsize=8)
    ax.set_xlabel("path length [m]")
    ax.set_ylabel("goal σ = √tr Σxy [m]")
    ax.set_title(title or "trade-off: length against goal uncertainty (squares: exact stopped at its budget)",
                 fontsize=9)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
