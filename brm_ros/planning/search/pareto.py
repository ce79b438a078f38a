"""The trade-off curve: plans not dominated in (path length, goal σ), so a user sees what each extra metre buys.

Candidates on one query: ``shortest`` (the short end), ``brm`` (the paper's
least-uncertain plan; also on the x-y block, ``"brm (x-y trace)"``),
``minmax``, and ``exact`` on the position block
(goal σ² = tr Σxy) with a length weight w swept over a geometric series —
each w gives the plan minimising σ²_goal + w · length, i.e. a point where the
curve's slope is −w. A candidate is kept when no other is at most as long
and at most as uncertain at the goal and strictly better in one of them.

This is the non-dominated set of these candidates, not a proof that no other
roadmap walk lies below the curve: ``exact`` stops at its label budget on
the bundled maps (its plans are then marked ``complete = False``), and the
scalarisation only reaches the convex hull of the true front.
"""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from brm_ros.planning.errors import PlanningError
from brm_ros.planning.roadmap.query import Query
from brm_ros.planning.search.dispatch import plan_query
from brm_ros.planning.search.plan import Plan

#: Length weights [m² of σ² per m] of the ``exact`` candidates: from "length almost free" to "length dear".
DEFAULT_WEIGHTS = (1e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1)


def non_dominated(plans: Sequence[Plan]) -> list[Plan]:
    """The plans no other one dominates in (length [m], goal σ [m]), shortest first.

    Of plans equal in both, the first given is kept.

    Parameters
    ----------
    plans : sequence of Plan

    Returns
    -------
    list of Plan
        Strictly increasing length, strictly decreasing goal σ.
    """
    order = sorted(range(len(plans)), key=lambda i: (plans[i].length_m, plans[i].goal_sigma, i))
    front: list[Plan] = []
    for i in order:
        plan = plans[i]
        if not front or plan.goal_sigma < front[-1].goal_sigma:
            if front and plan.length_m == front[-1].length_m:
                front[-1] = plan                 # same length, less uncertain: the earlier one is dominated
            else:
                front.append(plan)
    return front


def pareto_plans(query: Query, start_covariance, weights: Sequence[float] = DEFAULT_WEIGHTS, *,
                 label_budget: int = 20_000, max_planning_time: Optional[float] = None) -> list[Plan]:
    """Plans on the (length, goal σ) trade-off curve of one query, shortest first.

    Parameters
    ----------
    query : Query
    start_covariance : array_like, shape (3, 3)
    weights : sequence of float
        Length weights w > 0 of the ``exact`` candidates (σ²_goal + w · length).
    label_budget : int
        ``exact``'s label budget per candidate.
    max_planning_time : float, optional
        Seconds per candidate search.

    Returns
    -------
    list of Plan
        :func:`non_dominated` of the candidates (an ``exact`` one's
        ``method`` reads ``"exact w=<weight>"``); the first is ``shortest``'s
        plan (nothing is shorter), the last the least uncertain at the goal.

    Raises
    ------
    PlanningError
        NO_VALID_PATH when the goal is not reachable (from ``shortest``).
    """
    if any(not np.isfinite(w) or w <= 0 for w in weights):
        raise PlanningError("INVALID_PARAMETER", f"pareto: length weights must be finite and > 0, got {list(weights)}")
    candidates = [plan_query(query, start_covariance, "shortest", max_planning_time=max_planning_time)]
    for method in ("brm", "minmax"):
        candidates.append(plan_query(query, start_covariance, method, max_planning_time=max_planning_time))
    position = plan_query(query, start_covariance, "brm", "trace", "position", max_planning_time=max_planning_time)
    position.method = "brm (x-y trace)"
    candidates.append(position)
    for weight in weights:
        try:
            plan = plan_query(query, start_covariance, "exact", "trace", "position",
                              max_planning_time=max_planning_time, length_weight=float(weight),
                              label_budget=label_budget)
        except PlanningError as error:
            if error.code not in ("TIMEOUT", "NO_VALID_PATH"):
                raise
            continue
        plan.method = f"exact w={weight:g}"          # which point of the sweep (a label, not a METHODS name)
        candidates.append(plan)
    return non_dominated(candidates)


__all__ = ["DEFAULT_WEIGHTS", "non_dominated", "pareto_plans"]
