"""The agent node's parameters: one table (see :mod:`qf_ros.parameters`).

Names, defaults, ranges and read-only flags are the user interface of
``/formation{F}/quad{i}/agent`` (docs/interfaces.md). Parameters that are not
read-only may be set at run time; only ``cut_relays_from`` (fault injection)
acts on a change, through the node's on-set callback.
"""

from __future__ import annotations

from dataclasses import dataclass

from qf_core.names import station_name
from qf_core.signing import agent_holder
from qf_core.subscriptions import AgentSubscriptions
from qf_ros.parameters import setting

from .control.lqr_pi import (
    DEFAULT_Q_INTEGRAL,
    DEFAULT_Q_PLANT,
    DEFAULT_Q_REFERENCE,
    DEFAULT_R_CONTROL,
    DEFAULT_REFERENCE_POLES,
)

_TIMEOUT = (0.01, 60.0)  # [s] range of the link timeouts


@dataclass(frozen=True)
class AgentSettings:
    """Parameters of one agent; field = parameter (name, type, default)."""

    formation: int = setting(1, "formation number", range=(1, 1000))
    agent: int = setting(1, "quadcopter number (global)", range=(1, 100000))
    scheme: str = setting(
        "servo", "control scheme: servo (LQR PI servomechanism) or model_following")
    mass: float = setting(2.0, "mass [kg]", range=(0.05, 100.0))
    formation_offset: tuple[float, ...] = setting(
        (0.0, 0.0, 0.0), "separation from the virtual leader [m; world]")
    control_rate: float = setting(
        100.0, "control rate [Hz]: the control timer (node clock) and the period the LQR PI "
        "law is discretised for", range=(10.0, 1000.0))
    relay_rate: float = setting(
        10.0, "rate at which direct commands are relayed to the neighbours [Hz]",
        range=(0.5, 200.0))
    status_rate: float = setting(10.0, "status rate [Hz]", range=(0.5, 200.0))
    q_integral: tuple[float, ...] = setting(
        DEFAULT_Q_INTEGRAL, "LQR weights on the tracking-error rate, eq. 14 "
        "(Q on w = [e_y dot, X dot]) [x y z yaw]")
    q_plant: tuple[float, ...] = setting(
        DEFAULT_Q_PLANT, "LQR weights on the plant state (12, paper order)")
    q_reference: tuple[float, ...] = setting(
        (DEFAULT_Q_REFERENCE,),
        "LQR weights on the reference-model state; one value is broadcast")
    r_control: tuple[float, ...] = setting(
        DEFAULT_R_CONTROL, "LQR weights on the control rate, eq. 14 (R on v = U dot) "
        "[thrust tau_yaw tau_pitch tau_roll]")
    reference_poles: tuple[float, ...] = setting(
        DEFAULT_REFERENCE_POLES,
        "reference-model poles per tracked output [rad/s] (model_following)")
    actuator_guard: bool = setting(
        True, "saturate the control to the actuator limits of the vehicle and integrate "
        "conditionally (anti-windup); false: the paper's unlimited law")
    feedforward: bool = setting(
        True, "command feed-forward: the slot moves with the virtual leader's velocity and "
        "acceleration and the law tracks the reference state they define; false: the "
        "paper's law (from the mission's formations[i].feedforward)")
    relay_neighbours: tuple[int, ...] = setting(
        (0,), "agents whose relays this agent accepts (0: none)")
    watch_namespaces: tuple[str, ...] = setting(
        ("",), "namespaces (/formationF/quadN) of agents whose status gives "
        "the nearest-neighbour distance")
    uplink_timeout: float = setting(
        0.5, "direct link stale after this long without a command [s]",
        range=_TIMEOUT, read_only=False)
    relay_timeout: float = setting(
        0.5, "relay stale after this long without a message [s]",
        range=_TIMEOUT, read_only=False)
    relay_command_max_age: float = setting(
        1.0, "a relayed command older than this is refused [s]", range=_TIMEOUT,
        read_only=False)
    neighbour_range: float = setting(
        150.0, "metric neighbour range delta, eq. 1 [m]", range=(0.1, 1e6), read_only=False)
    recover_hold: float = setting(
        1.0, "direct link must stay fresh this long before switching back [s]",
        range=(0.0, 60.0), read_only=False)
    land_timeout: float = setting(
        5.0, "with no source for this long the agent lands [s]", range=(0.1, 600.0),
        read_only=False)
    cut_relays_from: tuple[int, ...] = setting(
        (0,), "relay links cut (fault injection): relays from these agents are dropped",
        read_only=False)
    landing_rate: float = setting(
        0.5, "descent speed when landing [m/s]", range=(0.05, 5.0), read_only=False)
    rate_window: float = setting(
        1.0, "the achieved control rate is measured over this moving window [s; node clock]",
        range=(0.1, 60.0))
    overrun_land_timeout: float = setting(
        5.0, "in overrun (control rate below the minimum stable rate) the agent holds "
        "position, and lands once airborne this long in overrun [s]", range=(0.1, 600.0))
    odometry_timeout: float = setting(
        0.5, "odometry lost after this long without a valid one (plant dead or link down): "
        "no control, no relays, status odometry_lost [s]", range=_TIMEOUT)
    neighbour_timeout: float = setting(
        1.0, "a watched agent's status older than this no longer counts for the "
        "nearest-neighbour distance [s]", range=_TIMEOUT)
    lockstep: bool = setting(
        False, "lockstep sim time: inputs seen the step after their stamp, every tick "
        "acknowledged on /lockstep/ack")

    geofence_shape: str = setting(
        "none", "geofence shape: none, box or cylinder (from the mission's geofence)")
    geofence_bounds: tuple[float, ...] = setting(
        (0.0,), "geofence bounds [m; world]: box [x_min, x_max, y_min, y_max], "
        "cylinder [x_centre, y_centre, radius]")
    geofence_ceiling: float = setting(
        1000.0, "geofence ceiling [m; world z]; the ground is the floor", range=(0.1, 1e5))
    min_separation: float = setting(
        0.0, "run-time separation: closer than this to the nearest watched neighbour the "
        "agent holds its position [m] (0: off; from the mission's min_separation)",
        range=(0.0, 1e4))
    separation_hysteresis: float = setting(
        1.0, "the hold ends once the neighbour is min_separation plus this away [m]",
        range=(0.0, 100.0))

    key_file: str = setting(
        "", "file of the agent's own Ed25519 private key (docs/security.md): it signs "
        "the agent's relays")
    public_keys: str = setting(
        "", "folder of the run's public keys (docs/security.md): commands must be signed "
        "by the own station or its peer, relays by the relay neighbour named")
    peer_formation: int = setting(
        0, "formation of the hot-standby peer station, whose commands are accepted while "
        "it covers this formation (0: none)", range=(0, 1000))
    signing: bool = setting(
        True, "check command and relay signatures and sign relays; false: accept "
        "unsigned messages and relay unsigned (a warning at start-up says so)")
    signature_window: float = setting(
        2.0, "a command stamped further than this from the agent's clock is refused [s]",
        range=(0.05, 60.0))

    @property
    def neighbours(self) -> frozenset[int]:
        """Agents whose relays are accepted (``relay_neighbours`` without the 0s)."""
        return frozenset(n for n in self.relay_neighbours if n > 0)

    @property
    def trusted(self) -> tuple[str, ...]:
        """Whose signatures are accepted: the own station, the peer station, the relay
        neighbours (:func:`qf_core.signing.agent_holder`)."""
        stations = [station_name(f) for f in (self.formation, self.peer_formation) if f]
        return (*stations, *(agent_holder(n) for n in sorted(self.neighbours)))

    @property
    def watched(self) -> tuple[str, ...]:
        """Namespaces whose status is watched (``watch_namespaces`` without the empties)."""
        return tuple(n for n in self.watch_namespaces if n)

    def subscriptions(self) -> AgentSubscriptions:
        """What this agent subscribes to (:mod:`qf_core.subscriptions`): its uplink, the
        relays of its relay neighbours, the statuses it watches and its odometry."""
        return AgentSubscriptions.of(self.formation, self.agent, self.neighbours, self.watched)

    @property
    def control_period(self) -> float:
        """T = 1 / control_rate [s]."""
        return 1.0 / self.control_rate
