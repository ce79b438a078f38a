"""One parameter, one block of parameters, one node's schema (ROS-free).

A :class:`Parameter` is declared once with its name, ROS type, default,
unit, admissible range and description, and whether it is fixed after
start-up (read-only). The same declaration

* declares the ROS parameter (:mod:`brm_ros.nodes.ros_parameters` builds the
  ``ParameterDescriptor`` from it),
* validates a value, from ROS, a params file, the CLI or the Python API
  alike (:meth:`Parameter.check`, :meth:`Schema.check`),
* documents it (:mod:`brm_ros.nodes.parameter_docs` writes ``doc/parameters.md``),

and the shipped YAML files are checked against it by the tests.
"""
from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, fields, replace
from typing import Any, Iterable, Iterator, Mapping, Optional

import numpy as np

from .covariance import covariance_from_list

#: The ROS 2 parameter types used here (``rcl_interfaces/msg/ParameterType`` names).
BOOL, INTEGER, DOUBLE, STRING, DOUBLE_ARRAY = "bool", "integer", "double", "string", "double_array"
TYPES = (BOOL, INTEGER, DOUBLE, STRING, DOUBLE_ARRAY)


@dataclass(frozen=True)
class Parameter:
    """Declaration of one parameter.

    Attributes
    ----------
    name : str
        Dotted ROS name (``motion.down_floor``).
    type : str
        One of :data:`TYPES`.
    default : Any
        Default value (of ``type``; ints are accepted for doubles).
    description : str
        One line, no unit (that is :attr:`unit`).
    unit : str
        SI unit (``m``, ``rad/√m``, ``s``, ``Hz``, ``%``); empty when none.
    low, high : float, optional
        Bounds of a number, or of every element of an array.
    low_open, high_open : bool
        Whether the bound itself is excluded (``> low`` instead of ``>= low``).
    choices : tuple of str
        Admissible values of a string (empty: any).
    lengths : tuple of int
        Admissible lengths of an array (empty: any).
    covariance : bool
        The array is a 3 × 3 covariance: 3 variances or 9 row-major entries,
        symmetric positive semi-definite (:func:`covariance_from_list`).
    pairs : bool
        The array is a flat list of (x, y) pairs (an even length).
    nonempty : bool
        A string must not be empty.
    read_only : bool
        Fixed after start-up: declared read-only, so ROS refuses a change.
    in_file : bool
        Whether the shipped YAML file holds it (``beacons`` does not: a ROS
        params file cannot hold an empty list).
    """

    name: str
    type: str
    default: Any
    description: str
    unit: str = ""
    low: Optional[float] = None
    high: Optional[float] = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple = ()
    lengths: tuple = ()
    covariance: bool = False
    pairs: bool = False
    nonempty: bool = False
    read_only: bool = False
    in_file: bool = True

    def __post_init__(self) -> None:
        if self.type not in TYPES:
            raise ValueError(f"{self.name}: unknown type {self.type!r} (one of {', '.join(TYPES)})")
        self.check(self.default)

    # ------------------------------------------------------------- validation
    def check(self, value: Any) -> Any:
        """The value as plain Python of this parameter's type, or ``ValueError`` naming the parameter.

        Ints are accepted for doubles (and integral floats for integers), as
        YAML and ``ros2 param set`` write ``1`` for ``1.0``; ROS arrays
        (``array.array``) become lists.
        """
        return _CHECKS[self.type](self, value)

    def _bounds(self, number: float) -> None:
        if self.low is not None and (number < self.low or (self.low_open and number == self.low)):
            raise ValueError(f"{self.name}: must be {'>' if self.low_open else '>='} {self.low:g}, got {number!r}")
        if self.high is not None and (number > self.high or (self.high_open and number == self.high)):
            raise ValueError(f"{self.name}: must be {'<' if self.high_open else '<='} {self.high:g}, got {number!r}")

    def _bool(self, value: Any) -> bool:
        if not isinstance(value, (bool, np.bool_)):
            raise ValueError(f"{self.name}: expected true or false, got {value!r}")
        return bool(value)

    def _integer(self, value: Any) -> int:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not math.isfinite(value) or not float(value).is_integer():
            raise ValueError(f"{self.name}: expected an integer, got {value!r}")
        number = int(value)
        self._bounds(number)
        return number

    def _double(self, value: Any) -> float:
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ValueError(f"{self.name}: expected a number, got {value!r}")
        number = float(value)
        if not math.isfinite(number):
            raise ValueError(f"{self.name}: must be finite, got {value!r}")
        self._bounds(number)
        return number

    def _string(self, value: Any) -> str:
        if not isinstance(value, str):
            raise ValueError(f"{self.name}: expected a string, got {value!r}")
        if self.nonempty and not value:
            raise ValueError(f"{self.name}: must not be empty")
        if self.choices and value not in self.choices:
            raise ValueError(f"{self.name}: expected one of {', '.join(self.choices)}, got {value!r}")
        return value

    def _double_array(self, value: Any) -> list:
        if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
            raise ValueError(f"{self.name}: expected a list of numbers, got {value!r}")
        items = list(value)
        if any(isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating))
               for v in items):
            raise ValueError(f"{self.name}: expected a list of numbers, got {items!r}")
        numbers = [float(v) for v in items]
        if self.lengths and len(numbers) not in self.lengths:
            raise ValueError(f"{self.name}: expected {' or '.join(map(str, self.lengths))} numbers, "
                             f"got {len(numbers)}")
        if self.pairs and len(numbers) % 2:
            raise ValueError(f"{self.name}: expected pairs x, y (an even count), got {len(numbers)} numbers")
        if not all(math.isfinite(v) for v in numbers):
            raise ValueError(f"{self.name}: values must be finite, got {items!r}")
        for number in numbers:
            self._bounds(number)
        if self.covariance:
            covariance_from_list(numbers, self.name)
        return numbers

    # ------------------------------------------------------------- documentation
    @property
    def block(self) -> str:
        """The prefix before the first dot (``motion``), or "" for a top-level name."""
        return self.name.split(".", 1)[0] if "." in self.name else ""

    def range_text(self) -> str:
        """Admissible values in words: ``> 0``, ``1 .. 100``, ``brm | minmax``, ``3 or 9 numbers``."""
        parts = []
        if self.choices:
            parts.append(" | ".join(self.choices))
        if self.lengths:
            parts.append(f"{' or '.join(map(str, self.lengths))} numbers")
        if self.pairs:
            parts.append("x, y pairs")
        if self.low is not None and self.high is not None:
            parts.append(f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}{')' if self.high_open else ']'}")
        elif self.low is not None:
            parts.append(f"{'>' if self.low_open else '≥'} {self.low:g}")
        elif self.high is not None:
            parts.append(f"{'<' if self.high_open else '≤'} {self.high:g}")
        if self.covariance:
            parts.append("PSD")
        if self.nonempty:
            parts.append("not empty")
        return ", ".join(parts)


_CHECKS = {
    BOOL: Parameter._bool,
    INTEGER: Parameter._integer,
    DOUBLE: Parameter._double,
    STRING: Parameter._string,
    DOUBLE_ARRAY: Parameter._double_array,
}


def block(prefix: str, *parameters: Parameter) -> tuple[Parameter, ...]:
    """Parameters with ``prefix.`` prepended to their names (``prefix`` "" keeps them)."""
    if not prefix:
        return tuple(parameters)
    return tuple(replace(p, name=f"{prefix}.{p.name}") for p in parameters)


@dataclass(frozen=True)
class Section:
    """A documented group of parameters (one concept: motion, range, roadmap, ...).

    Attributes
    ----------
    key : str
        Short name (``motion``).
    title : str
        Heading in the documentation.
    summary : str
        One paragraph for the documentation.
    parameters : tuple of Parameter
    """

    key: str
    title: str
    summary: str
    parameters: tuple


@dataclass(frozen=True)
class Schema:
    """Every parameter of one node, in sections.

    Attributes
    ----------
    node : str
        Node name (``brm_planner``).
    sections : tuple of Section
        The shared model sections first, then the node's own.
    params_file : str
        The shipped file of the node's own parameters (``brm_planner.yaml``).
    """

    node: str
    sections: tuple
    params_file: str
    _index: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        index: dict = {}
        for section in self.sections:
            for parameter in section.parameters:
                if parameter.name in index:
                    raise ValueError(f"{self.node}: parameter {parameter.name} declared twice")
                index[parameter.name] = parameter
        object.__setattr__(self, "_index", index)

    def __iter__(self) -> Iterator[Parameter]:
        return iter(self._index.values())

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def __getitem__(self, name: str) -> Parameter:
        return self._index[name]

    def __len__(self) -> int:
        return len(self._index)

    @property
    def names(self) -> tuple[str, ...]:
        """Every parameter name, in declaration order."""
        return tuple(self._index)

    @property
    def read_only(self) -> frozenset:
        """Names fixed after start-up."""
        return frozenset(p.name for p in self if p.read_only)

    def defaults(self) -> dict[str, Any]:
        """Every name with its default (lists copied)."""
        return {p.name: list(p.default) if isinstance(p.default, list) else p.default for p in self}

    def check_known(self, params: Mapping[str, Any]) -> None:
        """``ValueError`` for a name this node does not declare (a typo)."""
        unknown = sorted(set(params) - set(self._index))
        if unknown:
            raise ValueError(f"{self.node}: unknown parameter(s) {', '.join(unknown)}")

    def check(self, params: Mapping[str, Any]) -> dict[str, Any]:
        """Validate the given entries (unknown names refused); canonical values, same keys.

        Raises
        ------
        ValueError
            Naming the first unknown or bad parameter.
        """
        self.check_known(params)
        return {name: self._index[name].check(value) for name, value in params.items()}

    def complete(self, params: Mapping[str, Any]) -> dict[str, Any]:
        """:meth:`check` the entries and fill in the defaults of the others."""
        return {**self.defaults(), **self.check(params)}

    def section(self, key: str) -> Section:
        """The section called ``key``."""
        for section in self.sections:
            if section.key == key:
                return section
        raise KeyError(key)

    def with_parameter(self, section_key: str, parameter: Parameter) -> "Schema":
        """A copy with one more parameter in a section (a parameter is added in one place)."""
        sections = tuple(replace(s, parameters=(*s.parameters, parameter)) if s.key == section_key else s
                         for s in self.sections)
        return replace(self, sections=sections)


def dataclass_parameters(cls, metadata: Mapping[str, tuple], exclude: Iterable[str] = ()) -> tuple[Parameter, ...]:
    """Parameters named after fields of the dataclass ``cls``, with its defaults and types.

    The dataclass owns the default (and checks the value when it is built);
    the declaration adds what ROS and the docs need.

    Parameters
    ----------
    cls : dataclass type
    metadata : mapping
        Field name → (unit, keyword arguments of :class:`Parameter` such as
        bounds or ``choices``, description), in the order to declare them.
    exclude : iterable of str
        Fields that are not parameters here. Every field with ``init=True``
        is in ``metadata`` or ``exclude``, so that a new field is declared or
        excluded on purpose.

    Returns
    -------
    tuple of Parameter
        Without prefix (see :func:`block`).
    """
    by_name = {f.name: f for f in fields(cls) if f.init}
    unknown = set(metadata) - set(by_name)
    undeclared = set(by_name) - set(metadata) - set(exclude)
    if unknown or undeclared:
        raise RuntimeError(f"{cls.__name__}: the schema and the dataclass disagree on "
                           f"{', '.join(sorted(unknown | undeclared))}")
    parameters = []
    for name, (unit, options, description) in metadata.items():
        default = by_name[name].default
        if default is MISSING:
            raise RuntimeError(f"{cls.__name__}.{name} has no default")
        kind = {bool: BOOL, int: INTEGER, float: DOUBLE, str: STRING}[type(default)]
        parameters.append(Parameter(name, kind, default, description, unit, **options))
    return tuple(parameters)


def frame_parameter(name: str, default: str, description: str) -> Parameter:
    """A read-only, non-empty frame id parameter."""
    return Parameter(name, STRING, default, description, nonempty=True, read_only=True)


def topic_parameter(name: str, default: str, description: str) -> Parameter:
    """A read-only, non-empty topic name parameter."""
    return Parameter(name, STRING, default, description, nonempty=True, read_only=True)
