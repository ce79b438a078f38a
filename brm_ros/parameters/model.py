"""The shared model: ``motion.*`` (control noise) and ``range.*`` (UWB ranges).

The defaults are the fields of the core dataclasses
(:class:`~brm_ros.core.motion_model.ControlNoise`,
:class:`~brm_ros.core.range_model.RangeModel`, which stay numpy-only); this
module adds unit, admissible range and description. All three nodes declare
these parameters, and all three read them from one file,
``config/brm_model.yaml`` (a ``/**:`` section, passed as an extra
``--params-file``).
"""
from __future__ import annotations

from dataclasses import fields
from typing import Any, Mapping

from brm_ros.core.motion_model import ControlNoise
from brm_ros.core.range_model import RangeModel

from .spec import Section, block, dataclass_parameters

#: The start covariance the planner assumes without a belief, and the simulator draws from (m², m², rad²).
START_VARIANCES = [0.01, 0.01, 0.0025]
#: The start pose of the shipped office scenario (m, m, rad), shared by the simulator and the localizer.
START_POSE = [3.0, 12.0, 0.0]

#: unit, keyword arguments of :class:`Parameter` (bounds), description; by field name.
_MOTION = {
    "down_floor": ("m", {"low": 0.0}, "down-range std per step (only keeps R positive definite)"),
    "down_per_sqrt_meter": ("m/√m", {"low": 0.0}, "down-range std after driving 1 m (σ_D² grows linearly with ρ)"),
    "cross_floor": ("m", {"low": 0.0}, "cross-range std per step"),
    "cross_per_sqrt_meter": ("m/√m", {"low": 0.0}, "cross-range std after driving 1 m"),
    "turn_floor": ("rad", {"low": 0.0}, "heading std per step"),
    "turn_per_sqrt_meter": ("rad/√m", {"low": 0.0}, "heading std after driving 1 m"),
    "turn_per_sqrt_radian": ("rad/√rad", {"low": 0.0}, "heading std after turning 1 rad"),
}
_RANGE = {
    "bias_slope": ("m/m", {"low": -1.0, "low_open": True}, "range bias growth per metre of distance (μ_m)"),
    "bias_offset": ("m", {}, "range bias at zero distance (μ_c)"),
    "std_slope": ("m/m", {"low": 0.0}, "range noise std growth per metre (σ_m)"),
    "std_offset": ("m", {"low": 0.0, "low_open": True}, "range noise std at zero distance (σ_c)"),
    "max_range": ("m", {"low": 0.0, "low_open": True}, "no reading beyond this distance"),
    "line_of_sight": ("", {}, "occupied cells block a beacon (needs a map)"),
}


MOTION = Section(
    "motion", "Motion model (`motion.*`)",
    "Control-noise law W(u) = diag(σ_D², σ_C², σ_T²) of one step, ρ = distance of the step, |T| its turn: "
    "σ_D² = down_floor² + down_per_sqrt_meter² ρ, σ_C² = cross_floor² + cross_per_sqrt_meter² ρ, "
    "σ_T² = turn_floor² + turn_per_sqrt_meter² ρ + turn_per_sqrt_radian² |T| "
    "(`brm_ros.core.motion_model.ControlNoise`).",
    block("motion", *dataclass_parameters(ControlNoise, _MOTION)))

RANGE = Section(
    "range", "UWB range model (`range.*`)",
    "r = d + (bias_slope d + bias_offset) + N(0, (std_slope d + std_offset)²) "
    "(`brm_ros.core.range_model.RangeModel`).",
    block("range", *dataclass_parameters(RangeModel, _RANGE)))

#: Both model sections, in file order.
MODEL_SECTIONS = (MOTION, RANGE)
#: The dotted prefixes of the model parameters.
MODEL_PREFIXES = ("motion.", "range.")


def _section(params: Mapping[str, Any], prefix: str, cls):
    known = {f.name for f in fields(cls)}
    values = {}
    for key, value in params.items():
        if key.startswith(prefix + "."):
            name = key[len(prefix) + 1:]
            if name not in known:
                raise ValueError(f"{key}: unknown parameter (known: {', '.join(sorted(known))})")
            values[name] = value
    try:
        return cls(**values)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{prefix}.{error}") from None


def control_noise_from(params: Mapping[str, Any]) -> ControlNoise:
    """Build the :class:`ControlNoise` from ``motion.*`` parameters (defaults for the rest)."""
    return _section(params, "motion", ControlNoise)


def range_model_from(params: Mapping[str, Any]) -> RangeModel:
    """Build the :class:`RangeModel` from ``range.*`` parameters (defaults for the rest)."""
    return _section(params, "range", RangeModel)
