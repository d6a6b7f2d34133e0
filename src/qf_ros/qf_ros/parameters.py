"""Node parameters declared from one table, with descriptors and ranges.

The table of a node is a frozen dataclass whose fields are its parameters, the way
``generate_parameter_library`` turns one YAML table into declarations and a typed
struct in C++::

    @dataclass(frozen=True)
    class PlantSettings:
        mass: float = setting(2.0, "mass [kg]", range=(0.05, 100.0))
        initial_position: tuple[float, ...] = setting((0.0, 0.0, 0.0), "[m; world]")

    settings = declare_settings(node, PlantSettings)   # a PlantSettings

Each field gives one :class:`ParameterSpec`: the name (the field's), the default,
the type (the annotation: ``bool``, ``int``, ``float``, ``str`` or a
``tuple[T, ...]`` of one of them, declared as the matching ROS array), the
description with units, an optional inclusive range (integer or floating point,
from the type) and ``read_only`` (True unless said otherwise: parameters that may
change at run time say so, and the node checks the change in its on-set
callback). The settings object holds the values at declaration; later changes
reach the node only through its on-set callbacks.

Tables are read without rclpy (only :func:`declare_settings` needs it, and imports
it when called), so pure cores and their tests can take a settings object.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Final, TypeVar

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

if TYPE_CHECKING:
    from rclpy.node import Node

__all__ = [
    "ParameterError",
    "ParameterSpec",
    "declare_settings",
    "float_range",
    "int_range",
    "parameter_specs",
    "setting",
    "settings_from",
]

T = TypeVar("T")
S = TypeVar("S")

Scalar = bool | int | float | str
_SCALARS: Final[tuple[type, ...]] = (bool, int, float, str)
_SPEC_KEY: Final = "qf_parameter"


class ParameterError(ValueError):
    """A parameter value was refused (out of range, wrong type); the message names it."""


def float_range(low: float, high: float) -> list[FloatingPointRange]:
    """``floating_point_range`` of a descriptor: ``low <= value <= high``, any step."""
    return [FloatingPointRange(from_value=low, to_value=high, step=0.0)]


def int_range(low: int, high: int) -> list[IntegerRange]:
    """``integer_range`` of a descriptor: ``low <= value <= high``."""
    return [IntegerRange(from_value=low, to_value=high, step=1)]


@dataclass(frozen=True)
class _Entry:
    description: str
    range: tuple[float, float] | None
    read_only: bool


def setting(default: T, description: str, *, range: tuple[float, float] | None = None,
            read_only: bool = True) -> T:
    """One row of a settings table: a dataclass field that is also a parameter.

    :param default: the value when none is given; a tuple for an array parameter
        (it must not be empty: ROS infers the array type from its entries).
    :param description: what it is, with units and frame.
    :param range: inclusive ``(low, high)``; integer for ``int`` parameters.
    :param read_only: False for a parameter that may be set at run time.
    :return: the dataclass field (typed as the default, for the type checker).
    """
    entry = _Entry(description, range, read_only)
    return dataclasses.field(default=default, metadata={_SPEC_KEY: entry})  # type: ignore[no-any-return]


@dataclass(frozen=True)
class ParameterSpec:
    """Everything one parameter declaration needs.

    :param name: parameter name.
    :param default: default value, already of ``type`` (a tuple for arrays).
    :param type: element type: ``bool``, ``int``, ``float`` or ``str``.
    :param array: True for a ``tuple[type, ...]`` field (a ROS array parameter).
    :param description: with units and frame.
    :param range: inclusive bounds, or None.
    :param read_only: True when it cannot change after declaration.
    """

    name: str
    default: Scalar | tuple[Scalar, ...]
    type: type
    array: bool
    description: str
    range: tuple[float, float] | None
    read_only: bool

    def descriptor(self) -> ParameterDescriptor:
        """The ``ParameterDescriptor`` to declare the parameter with."""
        descriptor = ParameterDescriptor(description=self.description, read_only=self.read_only)
        if self.range is not None:
            low, high = self.range
            if self.type is int:
                descriptor.integer_range = int_range(int(low), int(high))
            else:
                descriptor.floating_point_range = float_range(float(low), float(high))
        return descriptor

    def convert(self, value: Any) -> Scalar | tuple[Scalar, ...]:
        """``value`` (as rclpy returns it) as this parameter's Python type."""
        if self.array:
            return tuple(self.type(v) for v in value)
        return self.type(value)  # type: ignore[no-any-return]

    def ros_default(self) -> Scalar | list[Scalar]:
        """The default as rclpy declares it (a list for arrays)."""
        return list(self.default) if isinstance(self.default, tuple) else self.default


def _element_type(name: str, annotation: Any) -> tuple[type, bool]:
    if annotation in _SCALARS:
        return annotation, False
    args = typing.get_args(annotation)
    if (typing.get_origin(annotation) is tuple and len(args) == 2 and args[1] is Ellipsis
            and args[0] in _SCALARS):
        return args[0], True
    raise TypeError(f"parameter {name}: expected bool, int, float, str or tuple[T, ...] "
                    f"but found the annotation {annotation!r}")


def parameter_specs(settings: type) -> tuple[ParameterSpec, ...]:
    """The specs of a settings table, in field order.

    :param settings: a dataclass whose fields are made with :func:`setting`.
    :raises TypeError: on a field that is not a :func:`setting`, an unsupported
        annotation, an empty array default, or a range on a non-numeric parameter.
    """
    hints = typing.get_type_hints(settings)
    specs = []
    for f in dataclasses.fields(settings):
        entry = f.metadata.get(_SPEC_KEY)
        if not isinstance(entry, _Entry):
            raise TypeError(f"{settings.__name__}.{f.name} is not declared with setting()")
        element, array = _element_type(f.name, hints[f.name])
        if array and not f.default:
            raise TypeError(f"parameter {f.name}: an array default must not be empty")
        if entry.range is not None and element not in (int, float):
            raise TypeError(f"parameter {f.name}: a range needs an int or float parameter")
        spec = ParameterSpec(f.name, f.default, element, array,  # type: ignore[arg-type]
                             entry.description, entry.range, entry.read_only)
        specs.append(dataclasses.replace(spec, default=spec.convert(f.default)))
    return tuple(specs)


def declare_settings(node: Node, settings: type[S]) -> S:
    """Declare every parameter of the table ``settings`` on ``node``; return their values.

    Overrides (``-p``, ``--params-file``, ``parameter_overrides``) are checked against
    the descriptor by rclpy as usual.

    :param node: the node to declare on.
    :param settings: a settings table (see :func:`parameter_specs`).
    :return: a ``settings`` instance holding the declared values.
    :raises ParameterError: when an override is out of range or of the wrong type;
        the message names the node and the parameter.
    """
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    values: dict[str, Any] = {}
    for spec in parameter_specs(settings):
        try:
            parameter = node.declare_parameter(spec.name, spec.ros_default(), spec.descriptor())
        except (InvalidParameterValueException, InvalidParameterTypeException) as error:
            raise ParameterError(
                f"{node.get_name()}: parameter {spec.name} refused: {error}") from None
        values[spec.name] = spec.convert(parameter.value)
    return settings(**values)


def settings_from(settings: type[S], parameters: Mapping[str, Any]) -> S:
    """The values a node would declare from ``parameters`` (its overrides), without a node.

    For what is read of a node's settings before it runs (the bring-up reads its
    subscriptions from them); names not in the table are left out, missing ones
    take their defaults, and nothing is range-checked (the node does that).

    :param settings: a settings table (see :func:`parameter_specs`).
    :param parameters: parameter name -> value, as given to the node (lists for arrays).
    :return: a ``settings`` instance.
    """
    return settings(**{spec.name: spec.convert(parameters[spec.name])
                       for spec in parameter_specs(settings) if spec.name in parameters})
