"""Searches over a query: the BRM search (paper Alg. 2) and its alternatives, and the plan they return.

Public names
------------
:func:`plan_query`, :data:`METHODS`
    Run one method (brm, minmax, shortest, exact, ...) on a :class:`~brm_ros.planning.roadmap.Query`
    (:mod:`.dispatch`).
:class:`Plan`
    The path with the predicted covariance at every step (:mod:`.plan`).
:func:`make_measure`, :class:`Measure`
    How a covariance is scored (trace, determinant, ...; :mod:`.measures`).
:class:`SearchParams`
    The ``search.*`` settings, with their defaults (:mod:`.search_params`).
:class:`QueryRisk`
    The collision bound along edges (:mod:`.collision_risk`).

The searches, one per module: :mod:`.label_search` (the reference loop), :mod:`.compiled_search` (the same
search compiled; its kernels are private), :mod:`.exact_search`, :mod:`.baselines` (shortest path);
:mod:`.propagation` drives a covariance along a path.
"""
from brm_ros.planning.search.collision_risk import QueryRisk
from brm_ros.planning.search.dispatch import METHODS, plan_query
from brm_ros.planning.search.measures import Measure, make_measure
from brm_ros.planning.search.plan import Plan
from brm_ros.planning.search.search_params import SearchParams

__all__ = ["METHODS", "Measure", "Plan", "QueryRisk", "SearchParams", "make_measure", "plan_query"]
