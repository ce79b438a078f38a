"""Why a plan request failed: Nav2-style failure codes and the error that carries them."""
from __future__ import annotations

from enum import Enum


class FailureCode(str, Enum):
    """Reasons a plan request cannot be served (a ``str``, so ``code == "NO_VALID_PATH"`` holds)."""

    START_OUTSIDE_MAP = "START_OUTSIDE_MAP"
    START_OCCUPIED = "START_OCCUPIED"
    GOAL_OUTSIDE_MAP = "GOAL_OUTSIDE_MAP"
    GOAL_OCCUPIED = "GOAL_OCCUPIED"
    NO_VALID_PATH = "NO_VALID_PATH"
    TIMEOUT = "TIMEOUT"
    INVALID_POSE = "INVALID_POSE"
    INVALID_START_COVARIANCE = "INVALID_START_COVARIANCE"
    INVALID_PARAMETER = "INVALID_PARAMETER"
    UNKNOWN_METHOD = "UNKNOWN_METHOD"

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)


class PlanningError(Exception):
    """A request that cannot be served.

    Not a ``ValueError``: a caller that catches bad input (``except ValueError``)
    must not swallow a ``TIMEOUT`` or ``NO_VALID_PATH`` by accident.

    Attributes
    ----------
    code : FailureCode
    detail : str
        What went wrong, for a person.
    """

    def __init__(self, code: str | FailureCode, message: str) -> None:
        self.code = FailureCode(code)
        self.detail = message
        super().__init__(f"{self.code}: {message}")


def no_path(risk=None, what: str = "") -> PlanningError:
    """NO_VALID_PATH, saying which collision bound (a :class:`~.collision_risk.QueryRisk`) was in force."""
    if risk is not None and risk.active:
        return PlanningError("NO_VALID_PATH", f"no path keeps the collision probability per step <= "
                                              f"{risk.delta:g} (k = {risk.k:.3g} sigma clear of obstacles){what}")
    return PlanningError("NO_VALID_PATH", f"the goal is not reachable on the roadmap{what}")


__all__ = ["FailureCode", "PlanningError", "no_path"]
