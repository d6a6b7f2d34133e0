"""The kinds of qf node and their entry points: the one registry (stdlib only).

The bring-up names a node by its kind; the container builds it from
:attr:`EntryPoint.node_class`, a node alone in its process runs
:attr:`EntryPoint.module` (the same module ``ros2 run PACKAGE EXECUTABLE``
starts), and each package's ``setup.py`` declares its executables from
:func:`console_scripts`. So adding a kind is one entry here. This file
imports the standard library only: ``setup.py`` reads it by path at build time,
before any qf package is installed.
"""

from __future__ import annotations

from enum import StrEnum
from typing import NamedTuple


class NodeKind(StrEnum):
    """What a node of a run is; also its node name (``/formation1/quad2/agent``)."""

    PLANT = "plant"
    """The simulated quadcopter (the paper's nonlinear model)."""
    AGENT = "agent"
    """The quadcopter's flight controller (LQR PI) and failover."""
    GROUND_STATION = "ground_station"
    """A formation's ground station: its virtual leader and uplinks."""
    RECORDER = "recorder"
    """The run's recorder of the slow topics."""


class EntryPoint(NamedTuple):
    """Where a kind of node lives.

    :ivar package: its ROS package.
    :ivar module: its module; ``main()`` runs the node alone.
    :ivar node_class: the class a container builds (rclpy ``Node`` keyword arguments).
    :ivar executable: its name for ``ros2 run PACKAGE EXECUTABLE``.
    """

    package: str
    module: str
    node_class: str
    executable: str


ENTRY_POINTS: dict[NodeKind, EntryPoint] = {
    NodeKind.PLANT: EntryPoint("qf_plant_sim", "qf_plant_sim.plant_node", "PlantNode", "plant"),
    NodeKind.AGENT: EntryPoint("qf_agent", "qf_agent.agent_node", "AgentNode", "agent"),
    NodeKind.GROUND_STATION: EntryPoint("qf_ground_station",
                                        "qf_ground_station.ground_station_node",
                                        "GroundStationNode", "ground_station"),
    NodeKind.RECORDER: EntryPoint("qf_bag", "qf_bag.recorder_node", "Recorder", "recorder"),
}
"""Kind -> entry point, for every kind."""

QUADCOPTER_KINDS = (NodeKind.PLANT, NodeKind.AGENT)
"""The two nodes of one quadcopter."""


def console_scripts(package: str) -> list[str]:
    """``setup.py`` ``console_scripts`` of the node kinds in ``package``."""
    return [f"{e.executable} = {e.module}:main" for e in ENTRY_POINTS.values()
            if e.package == package]
