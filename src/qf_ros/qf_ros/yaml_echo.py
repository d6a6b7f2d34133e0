"""Messages as YAML in the form ``ros2 topic echo`` prints them (pure, no rclpy).

Mirrors ``rosidl_runtime_py.convert.message_to_yaml``: fields in definition
order, nested messages as mappings, arrays as block lists, one ``---`` after
each message.
"""

from __future__ import annotations

import array
from collections import OrderedDict
from typing import Any

import yaml


class _Dumper(yaml.SafeDumper):
    pass


def _represent_ordered(dumper: yaml.SafeDumper, data: OrderedDict[str, Any]) -> yaml.Node:
    return dumper.represent_mapping("tag:yaml.org,2002:map", data.items())


_Dumper.add_representer(OrderedDict, _represent_ordered)


def to_ordered(value: Any, no_arr: bool = False) -> Any:
    """Plain Python values of a ROS message (or a field of one)."""
    if hasattr(value, "get_fields_and_field_types"):
        return OrderedDict(
            (name, to_ordered(getattr(value, name), no_arr))
            for name in value.get_fields_and_field_types()
        )
    if isinstance(value, (list, tuple, array.array)) or type(value).__name__ == "ndarray":
        if no_arr:
            return f"<sequence type: {type(value).__name__}, length: {len(value)}>"
        return [to_ordered(v, no_arr) for v in value]
    if isinstance(value, bytes):
        return list(value)
    if hasattr(value, "item"):  # numpy scalars
        return value.item()
    return value


def select_field(message: Any, path: str) -> Any:
    """The sub-field ``a.b.c`` of a message, as ``ros2 topic echo --field`` does.

    :raises ValueError: naming the part of the path that does not exist.
    """
    value = message
    for part in [p for p in path.split(".") if p]:
        if not hasattr(value, part):
            raise ValueError(f"field {path!r}: {type(value).__name__} has no field {part!r}")
        value = getattr(value, part)
    return value


def message_to_yaml(message: Any, no_arr: bool = False, flow_style: bool = False) -> str:
    data = to_ordered(message, no_arr)
    if not isinstance(data, OrderedDict):
        return yaml.dump(data, Dumper=_Dumper, default_flow_style=flow_style, width=10**6,
                         allow_unicode=True)
    return yaml.dump(data, Dumper=_Dumper, default_flow_style=flow_style, width=10**6,
                     allow_unicode=True, sort_keys=False)
