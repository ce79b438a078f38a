"""``range`` (paper Fig. 5b): true goal error after execution vs beacon maximum range, BRM vs shortest path.

See :mod:`.quality` for the design. The noise std stays at ``std_offset``;
the range model's ``max_range`` is swept.
"""
from __future__ import annotations

from . import quality

NAME = "range"
TITLE = "True goal error vs beacon maximum range (paper Fig. 5b)"


def config(quick: bool = False, seed: int = 2009, layouts=None, runs=None) -> quality.QualityConfig:
    if quick:
        base = quality.QualityConfig(NAME, "max_range", (5.0, 20.0), layouts=3, runs=1, seed=seed, **quality.QUICK)
    else:
        base = quality.QualityConfig(NAME, "max_range", (3.0, 5.0, 7.5, 10.0, 15.0, 20.0, 30.0),
                                     layouts=10, runs=2, seed=seed)
    return quality.replace(base, layouts=layouts, runs=runs)


def run(cfg: quality.QualityConfig, executor, out_dir: str):
    return quality.run_sweep(cfg, executor, out_dir, xlabel="beacon maximum range [m]", title=TITLE,
                             level_header="max range [m]")
