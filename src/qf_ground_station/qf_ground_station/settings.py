"""The ground station node's parameters: one table (see :mod:`qf_ros.parameters`).

Names, defaults, ranges and read-only flags are the user interface of
``/formation{F}/ground_station`` (docs/interfaces.md). ``cut_uplinks`` (fault
injection) may be set at run time and acts through the node's on-set callback.
"""

from __future__ import annotations

from dataclasses import dataclass

from qf_ros.parameters import setting


@dataclass(frozen=True)
class StationSettings:
    """Parameters of one ground station; field = parameter (name, type, default)."""

    mission_file: str = setting("", "mission YAML file")
    formation: int = setting(1, "formation this station owns", range=(1, 1000))
    peer_formation: int = setting(
        0, "formation of the peer station (0: no peer)", range=(0, 1000))
    command_rate: float = setting(20.0, "uplink command rate [Hz]", range=(1.0, 200.0))
    status_rate: float = setting(10.0, "heartbeat rate [Hz]", range=(1.0, 100.0))
    heartbeat_timeout: float = setting(
        0.5, "the peer is presumed dead after this long without a heartbeat [s]",
        range=(0.05, 30.0))
    handback_hold: float = setting(
        3.5, "a returning owner must be heard this long before hand-back [s]; "
        "longer than its discovery_grace, so it has finished listening", range=(0.0, 60.0))
    discovery_grace: float = setting(
        3.0, "after start, listen this long for a peer covering this formation "
        "before commanding it (DDS discovery of a new process) [s]", range=(0.0, 60.0))
    agent_wait_timeout: float = setting(
        60.0, "start without the agents that did not report after this long [s]",
        range=(0.0, 3600.0))
    agent_lost_timeout: float = setting(
        1.0, "an own agent heard from before is lost after this long without a status "
        "(GroundStationStatus.agents_lost) [s]", range=(0.05, 60.0))
    peer_start_wait: float = setting(
        5.0, "start without the peer when it is not ready after this long [s]",
        range=(0.0, 3600.0))
    join_duration: float = setting(
        20.0, "join leg of a quadcopter taken into the running formation: its slot flies "
        "from where it is to its offset over this long [s]", range=(1.0, 600.0))
    goal_speed: float = setting(
        2.0, "cruise speed of a go_to or follow_path goal that gives none (speed 0) [m/s]",
        range=(0.1, 50.0))
    takeoff_duration: float = setting(
        20.0, "climb of a takeoff goal that gives none (duration 0) [s]", range=(1.0, 600.0))
    goal_tolerance: float = setting(
        1.0, "a goal has arrived once the leader has and the formation's RMS slot error is "
        "within this [m]", range=(0.01, 100.0))
    goal_settle_timeout: float = setting(
        30.0, "a goal whose formation is not within goal_tolerance this long after its "
        "leader arrived ends aborted [s]", range=(0.0, 3600.0))
    feedback_rate: float = setting(5.0, "action feedback rate [Hz]", range=(0.5, 50.0))
    key_file: str = setting(
        "", "file of the station's own Ed25519 private key (docs/security.md): it signs "
        "the station's commands, to its own formation and to the peer's while covering "
        "it, and its heartbeats")
    public_keys: str = setting(
        "", "folder of the run's public keys (docs/security.md): the peer's heartbeats "
        "must be signed by the peer station")
    signing: bool = setting(
        True, "sign commands and heartbeats and check the peer's; false: run unsigned "
        "(a warning at start-up says so)")
    signature_window: float = setting(
        2.0, "a peer heartbeat stamped further than this from the station's clock is "
        "refused [s]", range=(0.05, 60.0))
    cut_uplinks: tuple[int, ...] = setting(
        (0,), "agents whose uplink is cut (fault injection; 0: none)", read_only=False)
    lockstep: bool = setting(
        False, "lockstep sim time: inputs seen the step after their stamp, every tick "
        "acknowledged on /lockstep/ack")
