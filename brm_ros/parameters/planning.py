"""``roadmap.*`` (paper Alg. 1) and ``search.*`` (Alg. 2 / 3) parameters of the planner.

The defaults here are the node's and ``brm-plan``'s; the planning dataclasses
(:class:`~brm_ros.planning.roadmap.RoadmapParams`,
:class:`~brm_ros.planning.planner.SearchParams`) must agree, and a test checks
that they do. The choices (samplers, methods, measures) are checked against
the planning modules' tuples the same way. This module imports nothing from
:mod:`brm_ros.planning`, so the planning code may import it.
"""
from __future__ import annotations

from .spec import BOOL, DOUBLE, INTEGER, STRING, Parameter, Section, block

SAMPLERS = ("uniform", "medial_axis", "beacon_biased")
METHODS = ("brm", "brm-ekf", "minmax", "shortest", "exact", "bounded")
MEASURES = ("trace", "determinant", "max_eigenvalue")
MEASURE_BLOCKS = ("full", "position")

ROADMAP = Section(
    "roadmap", "Roadmap (`roadmap.*`, brm_planner)",
    "Roadmap construction (paper Alg. 1); a change rebuilds the roadmap in the background.",
    block(
        "roadmap",
        Parameter("samples", INTEGER, 400, "mean poses sampled in free space", low=1),
        Parameter("sampler", STRING, "medial_axis", "where the poses are sampled (medial_axis is the paper's)",
                  choices=SAMPLERS),
        Parameter("k", INTEGER, 10, "connect the k nearest neighbours ...", low=1),
        Parameter("connection_radius", DOUBLE, 0.0, "... or all within this radius (0 = k nearest only)", "m",
                  low=0.0),
        Parameter("seed", INTEGER, 1, "random seed: same seed, same roadmap", low=0),
        Parameter("robot_radius", DOUBLE, 0.2, "obstacles are inflated by this", "m", low=0.0),
        Parameter("unknown_is_occupied", BOOL, True, "unknown cells (-1) count as obstacles"),
        Parameter("occupied_min", INTEGER, 65, "a cell at or above this is an obstacle", "%", low=1, high=100),
        Parameter("step_length", DOUBLE, 0.2,
                  "driven between two UWB sweeps (speed / range rate): the EKF step along an edge", "m",
                  low=0.01),
        Parameter("turn_step", DOUBLE, 0.4, "turned in place between two UWB sweeps (turn rate / range rate)",
                  "rad", low=0.01),
        Parameter("tile_size", DOUBLE, 5.0, "side of the sampling tiles (own seed each): map changes resample "
                  "locally", "m", low=0.0, low_open=True),
        Parameter("join_components", BOOL, True, "join roadmap pieces that share a free-space region with bridge "
                  "nodes along grid paths, so every goal reachable in the map gets a path"),
    ))

SEARCH = Section(
    "search", "Belief search (`search.*`, brm_planner)",
    "Search method, uncertainty measure and constraints (paper Alg. 2 / 3); a change applies from the next "
    "request.",
    block(
        "search",
        Parameter("method", STRING, "brm", "search method", choices=METHODS),
        Parameter("measure", STRING, "trace", "uncertainty measure of a covariance", choices=MEASURES),
        Parameter("measure_block", STRING, "full", "measure on the full (x, y, θ) or the position (x, y) block",
                  choices=MEASURE_BLOCKS),
        Parameter("max_collision_probability", DOUBLE, 1.0,
                  "δ: at every EKF step the k-σ disc, k = √(-2 ln δ), must stay clear of inflated obstacles "
                  "(1 = off)", low=0.0, high=1.0, low_open=True),
        Parameter("length_weight", DOUBLE, 0.0, "exact: cost = uncertainty at goal + weight × length", "1/m",
                  low=0.0),
        Parameter("max_uncertainty", DOUBLE, 0.0, "exact: bound on the uncertainty at every node (0 = none)",
                  low=0.0),
        Parameter("dominance_tolerance", DOUBLE, 1e-5, "exact: ε of the PSD dominance test", "m², rad²",
                  low=0.0),
        Parameter("label_budget", INTEGER, 20000, "exact: labels before the best plan so far is returned", low=1),
        Parameter("max_edges", INTEGER, 0, "exact: only walks of at most this many edges (0 = no limit)", low=0),
        Parameter("max_position_sigma", DOUBLE, 0.0, "bounded: the shortest path whose position σ = √tr Σxy stays "
                  "≤ this after every EKF step (0 = unset; bounded requires it)", "m", low=0.0),
    ))
