"""The shipped node parameters, read once per test process (the Monte Carlo tests build settings per run)."""
from __future__ import annotations

import functools

from brm_ros.nodes.schemas import load_node_parameters as _load_shipped


@functools.cache
def _shipped(node: str) -> dict:
    return _load_shipped(node)


def shipped_parameters(node: str) -> dict:
    """The shipped parameters of ``node``, a fresh dict each call, read once (~20 ms each: the
    Monte Carlo builds its settings per run, and the files do not change during the tests)."""
    return dict(_shipped(node))
