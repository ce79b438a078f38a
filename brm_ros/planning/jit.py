"""Whether the compiled (numba) kernels can be used, and the one way they are compiled.

numba is a dependency (PyPI wheels, no compiler needed), imported lazily (it
takes ~0.5 s) and optional at run time: where it cannot be imported, or with
``BRM_ROS_DISABLE_JIT=1``, :func:`available` is False and every caller uses
its numpy reference, with the same answers. Kernels are compiled with
``cache=True`` (machine code kept next to the module or in
``NUMBA_CACHE_DIR``): the first process after an install compiles, later
ones load in milliseconds.
"""
from __future__ import annotations

import os
from typing import Callable, Optional

_numba = None               # the numba module once imported
_unavailable: Optional[str] = None


def available() -> bool:
    """numba importable and ``BRM_ROS_DISABLE_JIT`` unset."""
    global _numba, _unavailable
    if _numba is None and _unavailable is None:
        if os.environ.get("BRM_ROS_DISABLE_JIT", "") not in ("", "0"):
            _unavailable = "disabled by BRM_ROS_DISABLE_JIT"
        else:
            try:
                import numba
                _numba = numba
            except ImportError as error:    # planning must not break without it
                _unavailable = str(error)
    return _numba is not None


def unavailable_reason() -> Optional[str]:
    """Why :func:`available` is False (None when it is True or not asked yet)."""
    return _unavailable


def njit(function: Optional[Callable] = None, *, ieee_division: bool = False):
    """``numba.njit(cache=True, nogil=True)``, as ``@njit`` or ``@njit(ieee_division=True)``; requires :func:`available`.

    ``ieee_division``: numba's "numpy" error model, x / 0 is ±inf or nan as in
    IEEE arithmetic instead of a ZeroDivisionError check before every
    division. Every other value has the same bits; a loop over independent
    candidates then has no branch per division, and is vectorised (the label
    loop's turn steps). For kernels whose divisors cannot be 0 on valid input.
    """
    if not available():
        raise RuntimeError(f"compiled kernels unavailable: {_unavailable}")
    options = {"cache": True, "nogil": True}
    if ieee_division:
        options["error_model"] = "numpy"
    if function is None:
        return _numba.njit(**options)
    return _numba.njit(**options)(function)


__all__ = ["available", "njit", "unavailable_reason"]
