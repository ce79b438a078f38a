"""``noise`` (paper Fig. 5a): true goal error after execution vs beacon noise std, BRM vs shortest path.

See :mod:`.quality` for the design. The range model's ``std_offset`` is the
noise std (``std_slope = 0``); the maximum range stays at ``max_range``.
"""
from __future__ import annotations

from . import quality

NAME = "noise"
TITLE = "True goal error vs beacon noise (paper Fig. 5a)"


def config(quick: bool = False, seed: int = 2009, layouts=None, runs=None) -> quality.QualityConfig:
    if quick:
        base = quality.QualityConfig(NAME, "std_offset", (0.1, 0.8), layouts=3, runs=1, seed=seed, **quality.QUICK)
    else:
        base = quality.QualityConfig(NAME, "std_offset", (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8),
                                     layouts=10, runs=2, seed=seed)
    return quality.replace(base, layouts=layouts, runs=runs)


def run(cfg: quality.QualityConfig, executor, out_dir: str):
    return quality.run_sweep(cfg, executor, out_dir, xlabel="beacon noise std σ [m]", title=TITLE,
                             level_header="noise std [m]")
