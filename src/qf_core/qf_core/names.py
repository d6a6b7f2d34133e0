"""Names of qf's nodes and topics, in one place (see docs/interfaces.md).

Quadcopters are numbered globally as in the paper (formation 1: quad1-quad3,
formation 2: quad4-quad7), so ``quad5`` is unambiguous. Every name here is
absolute, so a node can be started in any namespace and still meet the others.
"""

from __future__ import annotations

WORLD_FRAME = "world"
TF_TOPIC = "/tf"
"""``tf2_msgs/msg/TFMessage``: plants' bodies and stations' virtual leaders, in ``world``."""
FAULT_REQUEST_TOPIC = "/qf/fault_request"
"""``std_msgs/String``, JSON ``{"id": ..., "fault": {...}}``: a live fault for run_mission
(``tools/qf_fault.py kill``); the fault mapping as in a mission's ``faults:``, without ``at``."""
FAULT_RESULT_TOPIC = "/qf/fault_result"
"""``std_msgs/String``, JSON ``{"id": ..., "ok": bool, "line": ...}``: run_mission's answer."""


def formation_namespace(formation: int) -> str:
    """``/formation{F}``."""
    return f"/formation{formation}"


def quad_namespace(formation: int, agent: int) -> str:
    """``/formation{F}/quad{i}``: the namespace of one quadcopter's nodes and topics."""
    return f"{formation_namespace(formation)}/quad{agent}"


def quad_topic(formation: int, agent: int, leaf: str) -> str:
    """A quadcopter's topic: ``odom``, ``control``, ``uplink``, ``relay``, ``status``."""
    return f"{quad_namespace(formation, agent)}/{leaf}"


def station_name(formation: int) -> str:
    """Name a ground station uses for itself in commands: ``formation{F}/ground_station``."""
    return f"formation{formation}/ground_station"


def station_status_topic(formation: int) -> str:
    """``/formation{F}/ground_station/status``: the station's heartbeat."""
    return f"/{station_name(formation)}/status"


def virtual_leader_topic(formation: int) -> str:
    """``/formation{F}/virtual_leader``."""
    return f"{formation_namespace(formation)}/virtual_leader"


def formation_markers_topic(formation: int) -> str:
    """``/formation{F}/markers``: slots, virtual leader and links for RViz/Foxglove."""
    return f"{formation_namespace(formation)}/markers"


def body_frame(agent: int) -> str:
    """Body frame of a quadcopter, the ``child_frame_id`` of its odometry."""
    return f"quad{agent}/base_link"


def tf_body_frame(formation: int, agent: int) -> str:
    """``formation{F}/quad{i}/base_link``: a quadcopter's body in the TF tree, under ``world``.

    Not the odometry's ``child_frame_id`` (:func:`body_frame`, recorded in every bag)."""
    return f"formation{formation}/quad{agent}/base_link"


def virtual_leader_frame(formation: int) -> str:
    """``formation{F}/virtual_leader``: a formation's virtual leader in the TF tree."""
    return f"formation{formation}/virtual_leader"


def reconfigure_service(formation: int) -> str:
    """``/formation{F}/ground_station/reconfigure`` (``qf_interfaces/srv/Reconfigure``)."""
    return f"/{station_name(formation)}/reconfigure"


def membership_service(formation: int) -> str:
    """``/formation{F}/ground_station/membership`` (``qf_interfaces/srv/Membership``)."""
    return f"/{station_name(formation)}/membership"


def hold_service(formation: int) -> str:
    """``/formation{F}/ground_station/hold`` (``std_srvs/srv/Trigger``)."""
    return f"/{station_name(formation)}/hold"


def agent_land_service(formation: int, agent: int) -> str:
    """``/formation{F}/quad{i}/agent/land`` (``std_srvs/srv/Trigger``), served by the
    station of formation F: the land reaches the agent as a signed command."""
    return f"{quad_namespace(formation, agent)}/agent/land"


def station_action(formation: int, action: str) -> str:
    """``/formation{F}/ground_station/{action}``: an action of the station of formation F
    (``action`` a :class:`~qf_core.vocabulary.StationAction`; types in
    ``qf_interfaces/action``)."""
    return f"/{station_name(formation)}/{action}"


LAND_ALL_SERVICE = "/qf/land_all"
"""``std_srvs/srv/Trigger``, served by the run's monitor: it publishes the land order."""
LAND_ORDER_TOPIC = "/qf/land_order"
"""``std_msgs/msg/Empty``, latched: every station that hears it lands what it commands."""

SCRIPT_CLOCK_ENV = "QF_CLOCK"
"""Set by ``run_mission.py --script`` for the script it starts: the run's clock,
``wall`` or ``lockstep`` (a :class:`~qf_core.vocabulary.RunClock`), which
``qf_client.Fleet`` sleeps on."""
