"""Behaviour of the parameter table (qf_ros.parameters) on a real node.

Each node lives in a private rclpy Context, so no global state is touched.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

from qf_ros.parameters import ParameterError, declare_settings, parameter_specs, setting


@dataclass(frozen=True)
class Table:
    rate: float = setting(100.0, "loop rate [Hz]", range=(10.0, 1000.0))
    agent: int = setting(1, "quadcopter number", range=(1, 100))
    scheme: str = setting("servo", "control scheme")
    offset: tuple[float, ...] = setting((0.0, 0.0, 0.0), "offset [m; world]")
    cut: tuple[int, ...] = setting((0,), "links cut (0: none)", read_only=False)


@pytest.fixture
def context() -> Iterator[Context]:
    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


def make_node(context: Context, *overrides: Parameter) -> Node:
    return rclpy.create_node("table_test", context=context, parameter_overrides=list(overrides))


def test_specs_follow_the_table_with_types_ranges_and_read_only_flags() -> None:
    specs = {s.name: s for s in parameter_specs(Table)}
    assert list(specs) == ["rate", "agent", "scheme", "offset", "cut"]
    assert (specs["rate"].type, specs["rate"].array, specs["rate"].range) == (float, False,
                                                                              (10.0, 1000.0))
    assert (specs["offset"].type, specs["offset"].array) == (float, True)
    assert specs["agent"].descriptor().integer_range[0].to_value == 100
    assert specs["rate"].descriptor().floating_point_range[0].from_value == 10.0
    assert specs["scheme"].read_only and not specs["cut"].read_only


def test_declares_every_parameter_with_its_descriptor_and_returns_typed_settings(
        context: Context) -> None:
    node = make_node(context, Parameter("rate", value=50.0),
                     Parameter("offset", value=[1.0, 2.0, 3.0]))
    try:
        settings = declare_settings(node, Table)
        assert settings == Table(rate=50.0, agent=1, scheme="servo", offset=(1.0, 2.0, 3.0),
                                 cut=(0,))
        descriptor = node.describe_parameter("rate")
        assert descriptor.description == "loop rate [Hz]" and descriptor.read_only
        assert descriptor.floating_point_range[0].to_value == 1000.0
        assert node.get_parameter("cut").type_ == Parameter.Type.INTEGER_ARRAY
    finally:
        node.destroy_node()


def test_refuses_an_out_of_range_override_naming_the_parameter(context: Context) -> None:
    node = make_node(context, Parameter("rate", value=5000.0))
    try:
        with pytest.raises(ParameterError,
                           match="table_test: parameter rate refused.*out of range"):
            declare_settings(node, Table)
    finally:
        node.destroy_node()


def test_refuses_an_override_of_the_wrong_type_naming_the_parameter(context: Context) -> None:
    node = make_node(context, Parameter("agent", value="two"))
    try:
        with pytest.raises(ParameterError, match="parameter agent refused"):
            declare_settings(node, Table)
    finally:
        node.destroy_node()


def test_a_set_out_of_range_is_refused_with_the_name_and_read_only_ones_cannot_change(
        context: Context) -> None:
    node = make_node(context)
    try:
        declare_settings(node, Table)
        (result,) = node.set_parameters([Parameter("agent", value=500)])
        assert not result.successful and "agent" in result.reason
        (fixed,) = node.set_parameters([Parameter("rate", value=20.0)])
        assert not fixed.successful and "rate" in fixed.reason
        (dynamic,) = node.set_parameters([Parameter("cut", value=[2, 3])])
        assert dynamic.successful
        assert node.get_parameter("cut").value == [2, 3]
    finally:
        node.destroy_node()


def test_a_field_without_a_setting_is_refused() -> None:
    @dataclass(frozen=True)
    class Bad:
        rate: float = 1.0

    with pytest.raises(TypeError, match="Bad.rate is not declared with setting"):
        parameter_specs(Bad)
