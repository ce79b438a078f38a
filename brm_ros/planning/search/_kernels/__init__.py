"""The searches' compiled loops (private): numba kernels, imported on first use.

:mod:`.label_loop` is the loop of :mod:`brm_ros.planning.search.compiled_search`
(Alg. 2 / 3), :mod:`.bounded_loop` the loop of
:mod:`brm_ros.planning.search.bounded_search`. Importing either imports numba
(when available); nothing is compiled before a kernel's first call.
"""
