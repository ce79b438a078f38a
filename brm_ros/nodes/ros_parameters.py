"""Declare a node's parameters from its schema, and gate run-time changes (the one style of all nodes).

* :func:`declare_schema` declares every parameter of a
  :class:`~brm_ros.parameters.Schema` with its type, description,
  constraints and read-only flag (:func:`descriptor`) and returns the values
  (from ``--params-file``, ``-p`` or ``parameter_overrides``; an integer is
  accepted for a double).
* :func:`handle_parameter_changes` registers the callbacks that turn a
  ``ros2 param set`` into a call of the node's ``apply(changes)``: integers
  become doubles first, then ``apply`` either takes the change into effect
  or raises ``ValueError`` with the reason, which ROS returns as
  ``SetParametersResult(successful=False, reason=...)``. Read-only
  parameters are refused by ROS itself (their descriptor).
"""
from __future__ import annotations

from typing import Any, Callable, Optional

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.node import Node
from rclpy.parameter import Parameter as RosParameter

from brm_ros.parameters import BOOL, DOUBLE, DOUBLE_ARRAY, INTEGER, STRING, Parameter, Schema

_ROS_TYPES = {
    BOOL: RosParameter.Type.BOOL,
    INTEGER: RosParameter.Type.INTEGER,
    DOUBLE: RosParameter.Type.DOUBLE,
    STRING: RosParameter.Type.STRING,
    DOUBLE_ARRAY: RosParameter.Type.DOUBLE_ARRAY,
}

#: ``apply(changes)`` of a node: take the changes into effect (returning what to log, or None) or
#: raise ``ValueError`` with the reason.
Apply = Callable[[dict], Optional[str]]


def is_dynamically_typed(parameter: Parameter) -> bool:
    """An empty-list default has no ROS element type: such a parameter is declared dynamically typed."""
    return parameter.type == DOUBLE_ARRAY and not parameter.default


def descriptor(parameter: Parameter) -> ParameterDescriptor:
    """The ``ParameterDescriptor`` of a schema parameter (what ``ros2 param describe`` shows).

    The description starts with the unit in brackets; ``additional_constraints``
    holds the admissible values in words (the schema checks them).
    """
    unit = f"[{parameter.unit}] " if parameter.unit else ""
    dynamic = is_dynamically_typed(parameter)
    return ParameterDescriptor(
        name=parameter.name,
        type=0 if dynamic else _ROS_TYPES[parameter.type].value,
        description=unit + parameter.description + (" (read-only)" if parameter.read_only else ""),
        additional_constraints=parameter.range_text(),
        read_only=parameter.read_only,
        dynamic_typing=dynamic,
    )


def declare_schema(node: Node, schema: Schema) -> dict[str, Any]:
    """Declare every parameter of ``schema`` on ``node``; the values it starts with.

    Returns
    -------
    dict
        Name to value as ROS holds it (arrays as ``array.array``); the
        settings functions validate them as a whole.

    Raises
    ------
    ValueError
        A value of a type that cannot be converted (a string for a number),
        naming the parameter.
    """
    values = {}
    for parameter in schema:
        default = parameter.check(parameter.default)
        try:
            declared = node.declare_parameter(parameter.name, default, descriptor(parameter))
        except InvalidParameterTypeException as error:
            declared = _declare_converted(node, parameter, error)
        values[parameter.name] = declared.value
    return values


def _declare_converted(node: Node, parameter: Parameter, error: Exception):
    """Declare with an override of another type converted (``10`` for ``10.0``), or say why not."""
    probe = node.declare_parameter(parameter.name, parameter.check(parameter.default),
                                   ParameterDescriptor(dynamic_typing=True))
    given = probe.value
    node.undeclare_parameter(parameter.name)
    try:
        value = parameter.check(given)
    except ValueError:
        raise ValueError(f"{parameter.name}: wrong type ({error}); expected {parameter.type}, "
                         f"e.g. the default {parameter.default!r}") from None
    return node.declare_parameter(parameter.name, value, descriptor(parameter), ignore_override=True)


def converted(schema: Schema, parameters: list) -> list:
    """Parameters of a change with ints made doubles where the schema wants doubles (pre-set callback)."""
    result = []
    for ros_parameter in parameters:
        parameter = schema[ros_parameter.name] if ros_parameter.name in schema else None
        if parameter is not None and parameter.type in (DOUBLE, DOUBLE_ARRAY) and ros_parameter.type_ in (
                RosParameter.Type.INTEGER, RosParameter.Type.INTEGER_ARRAY):
            try:
                ros_parameter = RosParameter(ros_parameter.name, value=parameter.check(ros_parameter.value))
            except ValueError:
                pass                            # left as it is: refused with its reason
        result.append(ros_parameter)
    return result


def set_parameters_result(node: Node, schema: Schema, parameters: list, apply: Apply) -> SetParametersResult:
    """Run ``apply`` on the schema's parameters of a change; the result ROS returns."""
    changes = {p.name: p.value for p in parameters if p.name in schema}
    if not changes:
        return SetParametersResult(successful=True)
    try:
        summary = apply(changes)
    except ValueError as error:
        node.get_logger().warning(f"parameter change refused: {error}")
        return SetParametersResult(successful=False, reason=str(error))
    except Exception as error:  # noqa: BLE001 - the node must answer, whatever happened
        node.get_logger().error(f"parameter change failed: {type(error).__name__}: {error}")
        return SetParametersResult(successful=False, reason=f"internal error: {type(error).__name__}: {error}")
    if summary:
        node.get_logger().info(summary)
    return SetParametersResult(successful=True)


def handle_parameter_changes(node: Node, schema: Schema, apply: Apply) -> None:
    """Register the pre-set (int to double) and on-set (``apply``) callbacks; call after :func:`declare_schema`."""
    node.add_pre_set_parameters_callback(lambda parameters: converted(schema, parameters))
    node.add_on_set_parameters_callback(lambda parameters: set_parameters_result(node, schema, parameters, apply))


def refuse_read_only(schema: Schema, current: dict, changes: dict) -> None:
    """``ValueError`` for a change of a read-only parameter (ROS refuses it too; this covers direct calls)."""
    for name, value in changes.items():
        if name in schema and schema[name].read_only and not _same(value, current.get(name)):
            raise ValueError(f"{name}: read-only after start-up (restart the node to change it)")


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, (str, bool, int, float)) or isinstance(b, (str, bool, int, float)):
        return a == b and type(a) is type(b)
    try:
        return list(a) == list(b)
    except TypeError:
        return a == b
