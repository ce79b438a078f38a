"""The belief roadmap: sampled mean poses, edges, their one-step transfer functions, and queries on it.

Public names
------------
:class:`BeliefRoadmap`, :class:`RoadmapParams`, :func:`build_roadmap`
    The persistent graph and its build (paper Alg. 1; :mod:`.belief_roadmap`).
:func:`update_map`, :func:`update_beacons`
    Incremental updates that equal a full build bit for bit (:mod:`.incremental`).
:class:`Query`, :func:`attach_query`, :class:`AttachCache`
    A start and a goal attached to the roadmap for one search (:mod:`.query`).

Building blocks, one concept each: :mod:`.sampling` (where nodes go), :mod:`.edges` (the EKF steps of an edge
and their transfer functions in scattering form), :mod:`.turns` (turning in place at a node),
:mod:`.connectivity` (joining components of one free region), :mod:`.query_transfers` (compiled transfers of
a query's new edges).
"""
from brm_ros.planning.roadmap.belief_roadmap import BeliefRoadmap, RoadmapParams, build_roadmap
from brm_ros.planning.roadmap.incremental import update_beacons, update_map
from brm_ros.planning.roadmap.query import AttachCache, Query, attach_query

__all__ = ["AttachCache", "BeliefRoadmap", "Query", "RoadmapParams", "attach_query", "build_roadmap",
           "update_beacons", "update_map"]
