"""A process that hosts several qf nodes on one executor (composition).

    python -m qf_bringup.container SPEC.json

``SPEC.json`` is written by ``run_mission.py`` for composed layouts::

    {"executor": "lean",
     "nodes": [{"kind": "plant", "namespace": "/formation1/quad1",
                "parameters": {"formation": 1, "agent": 1, ...}}, ...],
     "plants_step_on_clock": true}

``plants_step_on_clock`` (lockstep, every plant's agent in the process): its plants
step on ``/clock``, one phase per step (:mod:`qf_lockstep.node_side`).

Every node keeps its own name, namespace and parameters, so the graph seen by
``ros2 node list`` is the same as with one process per node; only the
process boundaries change. The node classes hold no global state, so they
share one rclpy context and one executor (ros2/examples'
``composed.py``). A node whose parameters are refused stops the container with
exit code 2 before anything flies, naming the node.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from qf_core.node_kinds import ENTRY_POINTS, NodeKind
from qf_lockstep.node_clock import HostClockNode
from qf_lockstep.node_side import ProcessLockstep
from qf_ros.executor import LeanExecutor
from qf_ros.handoff import ProcessHandoff
from qf_ros.lifecycle import exit_quietly_on_stop_signals, leave_stop_signals_to_rclpy

from .node_spec import NodeSpec, SpecError

EXECUTORS = ("lean", "single", "events")
"""``lean``: :class:`qf_ros.executor.LeanExecutor`, rclpy's single-threaded order without
its per-wake Python overhead; ``single``: rclpy's SingleThreadedExecutor; ``events``:
rclpy.experimental.EventsExecutor."""


@dataclass(frozen=True)
class RecordSpec:
    """The topics a container records itself (:func:`qf_bringup.processes.record_where_produced`).

    :param bag: the run's bag folder.
    :param part: the name of the container's part of the bag.
    :param topics: the topics it records.
    """

    bag: str
    part: str
    topics: tuple[str, ...]


@dataclass(frozen=True)
class ContainerSpec:
    executor: str
    nodes: tuple[NodeSpec, ...]
    record: RecordSpec | None = None
    plants_step_on_clock: bool = False


def parse_spec(raw: object) -> ContainerSpec:
    """Check a decoded ``SPEC.json`` and return it typed.

    :raises SpecError: naming the field path of the first bad value.
    """
    if not isinstance(raw, dict):
        raise SpecError(f"spec: expected a mapping, found {type(raw).__name__}")
    executor = raw.get("executor", "lean")
    if executor not in EXECUTORS:
        raise SpecError(f"spec.executor: expected one of {', '.join(EXECUTORS)}, "
                        f"found {executor!r}")
    entries = raw.get("nodes")
    if not isinstance(entries, list) or not entries:
        raise SpecError("spec.nodes: expected a non-empty list of nodes")
    nodes = tuple(NodeSpec.from_json(entry, f"spec.nodes[{index}]")
                  for index, entry in enumerate(entries))
    one_phase = raw.get("plants_step_on_clock", False)
    if not isinstance(one_phase, bool):
        raise SpecError(f"spec.plants_step_on_clock: expected true or false, found {one_phase!r}")
    return ContainerSpec(executor, nodes, _record_spec(raw.get("record")), one_phase)


def _record_spec(raw: object) -> RecordSpec | None:
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise SpecError(f"spec.record: expected a mapping, found {type(raw).__name__}")
    bag, part, topics = raw.get("bag"), raw.get("part"), raw.get("topics")
    if not isinstance(bag, str) or not bag:
        raise SpecError(f"spec.record.bag: expected the bag folder, found {bag!r}")
    if not isinstance(part, str) or not part or "/" in part:
        raise SpecError(f"spec.record.part: expected a name without '/', found {part!r}")
    if not isinstance(topics, list) or not all(isinstance(t, str) for t in topics):
        raise SpecError(f"spec.record.topics: expected a list of topic names, found {topics!r}")
    return RecordSpec(bag, part, tuple(topics))


NodeFactory = Callable[..., Node]
"""A node class: it names itself and takes rclpy ``Node`` keyword arguments."""


def node_class(kind: NodeKind) -> NodeFactory:
    """The class a container builds for ``kind`` (:data:`qf_core.node_kinds.ENTRY_POINTS`)."""
    entry = ENTRY_POINTS[kind]
    cls: NodeFactory = getattr(importlib.import_module(entry.module), entry.node_class)
    return cls


def make_executor(kind: str, handoff: ProcessHandoff | None = None) -> Executor:
    """The executor ``kind``; only the lean one runs a local hand-off's queue."""
    if kind == "events":
        return EventsExecutor()
    if kind == "lean":
        return LeanExecutor(handoff=handoff)
    return SingleThreadedExecutor()


def spin(executor: Executor) -> None:
    """Run callbacks until shutdown.

    EventsExecutor.spin() of rclpy 7.1.6 runs no callback at all (and ignores
    SIGTERM), while its spin_once() works, so both executors spin by spin_once.
    """
    while rclpy.ok():
        executor.spin_once(timeout_sec=0.5)


def align_timers(nodes: Sequence[Node]) -> None:
    """Restart every running timer of ``nodes`` now, so timers of one period share a phase.

    Each node starts its timers when it is built, so in a container of seven
    quadcopters fourteen 100 Hz timers fire at fourteen different instants, and
    rclpy rebuilds its wait set over every entity of the process at each
    wake-up. In phase, one wake-up serves them all: on the wall clock the
    paper scenario (per-formation, 30 s, twice each, back to back) kept 93.2
    and 96.8 Hz per quadcopter with 1,651 and 753 missed periods, against 86.1
    and 88.5 Hz with 3,012 and 2,576. A timer on sim time restarts from the
    clock's time, 0 before the first ``/clock``, which is where it started.
    """
    for node in nodes:
        for timer in node.timers:
            if not timer.is_canceled():
                timer.reset()


def run_container(spec: ContainerSpec, args: Sequence[str] | None = None) -> int:
    """Build every node of ``spec`` on one executor and spin until shutdown.

    :return: 0 after a normal shutdown (Ctrl-C, SIGTERM via rclpy), 2 when a node
        refused its parameters (nothing was spun).
    """
    exit_quietly_on_stop_signals()  # quiet while the node classes import
    classes = [node_class(n.kind) for n in spec.nodes]  # import before init: no half-built graph
    recording = None
    if spec.record is not None:  # rosbags and mcap imported only where they are used, and
        from qf_bag.produced import ProducedTopics  # before rclpy: a stop now is quiet

        recording = ProducedTopics(Path(spec.record.bag), spec.record.part, spec.record.topics,
                                   rclpy.logging.get_logger("qf_container").error)
    leave_stop_signals_to_rclpy()
    rclpy.init(args=list(args) if args is not None else None)
    nodes: list[Node] = []
    # messages between the process's nodes are handed over in the process (lean executor)
    handoff = ProcessHandoff(recording) if spec.executor == "lean" else None
    try:
        executor = make_executor(spec.executor, handoff)
    except Exception:
        if rclpy.ok():
            raise
        if recording is not None:
            recording.close()
        return 0  # stopped before the executor was built
    shared = ProcessLockstep(spec.plants_step_on_clock)  # the process's lockstep participant
    try:
        for cls, entry in zip(classes, spec.nodes):
            overrides = [Parameter(k, value=v) for k, v in entry.parameters.items()]
            extra: dict[str, object] = (
                {"process_lockstep": shared, "handoff": handoff}
                if isinstance(cls, type) and issubclass(cls, HostClockNode) else {})
            try:
                node = cls(namespace=entry.namespace, parameter_overrides=overrides, **extra)
            except ValueError as error:
                rclpy.logging.get_logger("qf_container").fatal(
                    f"{entry.namespace.rstrip('/')}/{entry.kind}: {error}")
                return 2
            except Exception:
                if rclpy.ok():
                    raise
                return 0  # stopped while the nodes were being built
            nodes.append(node)
            executor.add_node(node)
        align_timers(nodes)
        try:
            spin(executor)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except Exception:
            if rclpy.ok():  # a callback cut off by the shutdown ends with it
                raise
    finally:
        for node in nodes:
            node.destroy_node()
        if recording is not None:
            recording.close()  # complete: the join at the end of the run copies it whole
        rclpy.try_shutdown()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args: list[str] = []
    if "--ros-args" in argv:
        at = argv.index("--ros-args")
        argv, ros_args = argv[:at], argv[at:]
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("spec", type=Path, help="container spec (JSON)")
    options = parser.parse_args(argv)
    try:
        spec = parse_spec(json.loads(options.spec.read_text()))
    except (OSError, json.JSONDecodeError, SpecError) as error:
        print(f"qf_container: {options.spec}: {error}", file=sys.stderr)
        return 2
    return run_container(spec, ["qf_container", *ros_args])


if __name__ == "__main__":
    raise SystemExit(main())
