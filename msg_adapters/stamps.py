"""``builtin_interfaces/Time`` <-> seconds.

ROS time here is non-negative: ``sec`` is an int32 in 0..2**31-1 and
``nanosec`` an integer in 0..999_999_999.  Arithmetic is done in integer
nanoseconds so adding a small offset to an epoch stamp (~1.7e9 s, where a
float64 resolves only ~0.2 us) loses nothing but the rounding of the offset.
"""
from __future__ import annotations

import math

from builtin_interfaces.msg import Time

from ._checks import finite_scalar

NANOSECONDS_PER_SECOND = 1_000_000_000
_MAX_SEC = 2**31 - 1


def _time_from_nanoseconds(total_ns: int, field: str) -> Time:
    """Build a ``Time`` from integer nanoseconds, checking the int32 ``sec`` range."""
    if total_ns < 0:
        raise ValueError(f"{field}: time must be non-negative, got {total_ns * 1e-9!r} s")
    sec, nanosec = divmod(total_ns, NANOSECONDS_PER_SECOND)
    if sec > _MAX_SEC:
        raise ValueError(f"{field}: {sec} s exceeds the int32 range of Time.sec")
    return Time(sec=int(sec), nanosec=int(nanosec))


def _time_to_nanoseconds(stamp: Time, field: str) -> int:
    """Integer nanoseconds of a ``Time``, validating its fields."""
    try:
        sec, nanosec = int(stamp.sec), int(stamp.nanosec)
    except (AttributeError, TypeError, ValueError):
        raise ValueError(f"{field}: expected a builtin_interfaces/Time, got {stamp!r}") from None
    if not 0 <= nanosec < NANOSECONDS_PER_SECOND:
        raise ValueError(f"{field}.nanosec: must lie in 0..999999999, got {nanosec}")
    return sec * NANOSECONDS_PER_SECOND + nanosec


def seconds_to_time(t: float) -> Time:
    """Convert seconds to a ``builtin_interfaces/Time``.

    Parameters
    ----------
    t : float
        Seconds, finite and >= 0.

    Returns
    -------
    builtin_interfaces.msg.Time
        ``sec = floor(t)``, ``nanosec`` the remainder rounded to the nearest ns.

    Raises
    ------
    ValueError
        If ``t`` is negative, non-finite or beyond the int32 ``sec`` range.
    """
    t = finite_scalar(t, "t")
    whole = math.floor(t)
    total_ns = whole * NANOSECONDS_PER_SECOND + round((t - whole) * NANOSECONDS_PER_SECOND)
    return _time_from_nanoseconds(total_ns, "t")


def time_to_seconds(stamp: Time) -> float:
    """Convert a ``builtin_interfaces/Time`` to float seconds.

    Raises
    ------
    ValueError
        If ``nanosec`` is outside 0..999999999.
    """
    return _time_to_nanoseconds(stamp, "stamp") / NANOSECONDS_PER_SECOND


def add_seconds(stamp: Time, dt: float) -> Time:
    """Return ``stamp + dt`` as a new ``Time`` (``stamp`` is not modified).

    Parameters
    ----------
    stamp : builtin_interfaces.msg.Time
    dt : float
        Offset in seconds (finite, may be negative); rounded to the nearest ns.

    Raises
    ------
    ValueError
        If ``dt`` is non-finite or the result is negative or overflows ``sec``.
    """
    dt = finite_scalar(dt, "dt")
    total_ns = _time_to_nanoseconds(stamp, "stamp") + round(dt * NANOSECONDS_PER_SECOND)
    return _time_from_nanoseconds(total_ns, "stamp + dt")
