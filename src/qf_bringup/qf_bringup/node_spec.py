"""One node of a run: its kind, namespace and parameters (the one ``NodeSpec``).

The run builds these (:mod:`.processes`); a node alone in its process is started
from :meth:`NodeSpec.command`, and a container (:mod:`.container`) reads the
nodes it hosts back from its ``SPEC.json`` (:meth:`NodeSpec.as_json`,
:meth:`NodeSpec.from_json`). What a kind runs is :data:`qf_core.node_kinds.ENTRY_POINTS`.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from typing import Any

from qf_core.node_kinds import ENTRY_POINTS, EntryPoint, NodeKind


class SpecError(ValueError):
    """A container spec is malformed; the message names the field."""


@dataclass
class NodeSpec:
    """One node.

    :param kind: what it is; also its node name.
    :param namespace: e.g. ``/formation1/quad2``; ``/`` for none.
    :param parameters: ROS parameters (name -> bool, int, float, str or a list of one of them).
    :param formation: its formation (0: none, the recorder).
    :param agent: its quadcopter (0: none, a station or the recorder).
    """

    kind: NodeKind
    namespace: str
    parameters: dict[str, Any]
    formation: int = 0
    agent: int = 0

    @property
    def name(self) -> str:
        """The full node name, e.g. ``/formation1/quad2/agent``."""
        return f"{self.namespace.rstrip('/')}/{self.kind}"

    @property
    def entry(self) -> EntryPoint:
        return ENTRY_POINTS[self.kind]

    def command(self) -> list[str]:
        """The node alone in a process: ``python -m MODULE --ros-args ...``."""
        # the module runs as __main__ under qf_ros.bootstrap: a stop signal
        # during its imports ends it quietly (ros2 run starts the same module)
        args = [sys.executable, "-m", "qf_ros.bootstrap", self.entry.module,
                "--ros-args", "-r", f"__node:={self.kind}"]
        if self.namespace != "/":
            args += ["-r", f"__ns:={self.namespace}"]
        for key, value in self.parameters.items():
            args += ["-p", f"{key}:={json.dumps(value)}"]
        return args

    def as_json(self) -> dict[str, Any]:
        """The node as an entry of a container's ``SPEC.json``."""
        return {"kind": str(self.kind), "namespace": self.namespace,
                "parameters": self.parameters, "formation": self.formation,
                "agent": self.agent}

    @classmethod
    def from_json(cls, entry: object, path: str) -> NodeSpec:
        """An entry of ``SPEC.json`` checked and typed.

        :param path: the entry's place in the spec, for errors (``spec.nodes[2]``).
        :raises SpecError: naming the field path of the first bad value.
        """
        if not isinstance(entry, dict):
            raise SpecError(f"{path}: expected a mapping, found {type(entry).__name__}")
        kind = entry.get("kind")
        if kind not in tuple(NodeKind):
            raise SpecError(f"{path}.kind: expected one of {', '.join(NodeKind)}, "
                            f"found {kind!r}")
        namespace = entry.get("namespace", "/")
        if not isinstance(namespace, str) or not namespace.startswith("/"):
            raise SpecError(f"{path}.namespace: expected an absolute namespace, "
                            f"found {namespace!r}")
        parameters = entry.get("parameters", {})
        if not isinstance(parameters, dict):
            raise SpecError(f"{path}.parameters: expected a mapping, found {parameters!r}")
        numbers = []
        for field in ("formation", "agent"):
            value = entry.get(field, 0)
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise SpecError(f"{path}.{field}: expected a number >= 0, found {value!r}")
            numbers.append(value)
        return cls(NodeKind(kind), namespace, dict(parameters), *numbers)
