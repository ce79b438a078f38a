"""The parameter mechanism and what every node shares; the bottom layer beside :mod:`brm_ros.core`.

* :mod:`.spec` — :class:`Parameter`, :class:`Section`, :class:`Schema`: declare once, then declare to ROS,
  validate and document from it.
* :mod:`.model` — the shared ``motion.*`` / ``range.*`` sections (defaults from the core dataclasses) and the
  core objects built from them.
* :mod:`.covariance` — the one parser of a 3-or-9-value covariance.
* :mod:`.files` — reading ROS 2 parameters files without ROS.

Each node's own sections are declared by their owner: :mod:`brm_ros.planning.schema`,
:mod:`brm_ros.sim.schema`, :mod:`brm_ros.localization.schema`; :mod:`brm_ros.nodes.schemas` looks them up by
node name, :mod:`brm_ros.nodes.ros_parameters` declares them to ROS.
"""
from .covariance import covariance_from_list
from .model import MODEL_PREFIXES, MODEL_SECTIONS, MOTION, RANGE, control_noise_from, range_model_from
from .spec import BOOL, DOUBLE, DOUBLE_ARRAY, INTEGER, STRING, TYPES, Parameter, Schema, Section

__all__ = [
    "BOOL", "DOUBLE", "DOUBLE_ARRAY", "INTEGER", "MODEL_PREFIXES", "MODEL_SECTIONS", "MOTION", "Parameter", "RANGE",
    "STRING", "Schema", "Section", "TYPES", "control_noise_from", "covariance_from_list", "range_model_from",
]
