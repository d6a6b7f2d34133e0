"""Command-source selection for one agent (paper, Sections 2-3).

Every agent receives the virtual-leader (VL) command from its formation's ground
station on its own uplink. When that link is lost, a neighbouring quadcopter
provides the command data *it* received directly from the ground station (a
``CommandRelay``). At one instant only one source is used. Neighbours are metric
(paper, eq. 1): agent ``j`` is a neighbour of agent ``i`` when

.. math:: \\|d\\|_2 = \\|p_i - p_j\\|_2 < \\delta,

with :math:`\\delta` the range of the communication medium.

:class:`SourceSelector` is the pure state machine behind the agent node. It never
reads a clock: every method takes ``now``, seconds on the node clock. The node
converts messages to :class:`Command`, feeds :meth:`SourceSelector.on_direct` and
:meth:`SourceSelector.on_relay` from its subscriptions and calls
:meth:`SourceSelector.select` once per control period.

Rules, in the order :meth:`SourceSelector.select` applies them
----------------------------------------------------------------
Freshness
    The *direct link* is fresh while the last accepted direct command arrived at
    most ``uplink_timeout`` ago. A *relayer* is fresh while its last relay arrived
    at most ``relay_timeout`` ago.
Ordering
    Commands of one station session are ordered by ``seq``; commands of different
    stations (a standby station took over) or sessions (a station restarted) by
    ``stamp``. On each channel (the uplink, each relayer) a command that is not
    newer than the channel's latest is ignored (duplicate or out of order); a
    command from a new station or session is accepted when it is stamped later,
    and its ``seq`` counts afresh. (The node lets only signed, fresh commands
    through to here: :mod:`qf_core.signing`.)
Relay acceptance
    A relay from agent ``j`` is acceptable only when ``j`` is a configured
    neighbour (directed relay graph), the relay is fresh, ``||p_own - p_j||_2 <
    delta``, the relayed command names a station, its age ``now - stamp`` is at
    most ``relay_command_max_age``, and it is not older than the command in use.
Priority
    1. The uplink, while it is the source in use and fresh.
    2. The uplink, when it is fresh and *established*: direct commands have kept
       arriving without a gap longer than ``uplink_timeout`` for at least
       ``recover_hold`` (hysteresis, so a flapping link does not chatter). The very
       first source ever taken is exempt: the first direct command is used at once.
    3. The relayer in use, while it stays acceptable (no chattering between relayers).
    4. Another acceptable relayer: the one with the newest command, then the lowest
       agent number.
    5. ``none``: the agent holds (hovers at the last commanded point); after
       ``land_timeout`` in ``none`` it lands. A source that becomes usable again
       (by the rules above) ends holding or landing.
Relaying
    An agent relays only the command it received on its own uplink, and only while
    that link is fresh (:meth:`SourceSelector.should_relay`), so relays never chain
    and cannot loop.

The selected command is passed through unchanged; the node adds the agent's
formation offset, so a switch between sources carrying the same VL command does not
move the tracked reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from qf_core.checks import finite_number, finite_vector, positive_number
from qf_core.state_machine import Freshness, StateMachine
from qf_core.vocabulary import AgentMode, CommandSource, relay_source, relayer_of

__all__ = [
    "Command",
    "Selection",
    "SourceSelectionConfig",
    "SourceSelector",
    "Transition",
]


def _point(value: ArrayLike, name: str) -> NDArray[np.float64]:
    """Return ``value`` as a float array of shape (3,), or raise ValueError.

    Only the shape is checked: a NaN entry means "position unknown", and the metric
    neighbour test (``||d||_2 < delta``) refuses it. A float array of shape (3,) is
    returned as it is (the agent's own position, every control period).
    """
    if isinstance(value, np.ndarray) and value.shape == (3,) and value.dtype.char == "d":
        return value
    point = np.asarray(value, dtype=float)
    if point.shape != (3,):
        raise ValueError(f"{name}: expected shape (3,) but found {point.shape}")
    return point


@dataclass(frozen=True)
class Command:
    """The fields of a ``VirtualLeaderCommand`` that source selection needs.

    :param station: node name of the issuing station, e.g. ``formation1/ground_station``;
        it changes when the standby station takes over the formation.
    :param seq: sequence number of the issuing station, one per command period.
    :param phase: mission phase (join, track, sweep, hover, land, done).
    :param mission_time: mission time of the command [s].
    :param position: virtual-leader position [m; world frame, ENU].
    :param yaw: virtual-leader yaw [rad; about world z].
    :param stamp: when the station issued the command [s; station clock, which in the
        simulation is the shared ROS clock].
    :param session: the issuing station's session id (random per station start; 0
        for a command without one).
    :param velocity: virtual-leader velocity [m/s; world frame, ENU] (feed-forward).
    :param acceleration: virtual-leader acceleration [m/s²; world frame, ENU].
    :param offset: the agent's own formation offset Δ_i in force [m; world frame], from
        the command's table; None when the command carries none (the agent flies its
        parameter ``formation_offset``).
    :param released: the command names members and this agent is not one of them: it
        has been released from the formation and lands.
    :raises ValueError: when ``position``, ``velocity``, ``acceleration`` or ``offset``
        does not have three finite entries, or
        ``seq`` is negative, or ``mission_time``, ``yaw`` or ``stamp`` is not finite.
    """

    station: str
    seq: int
    phase: str
    mission_time: float
    position: tuple[float, float, float]
    yaw: float
    stamp: float
    session: int = 0
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    acceleration: tuple[float, float, float] = (0.0, 0.0, 0.0)
    offset: tuple[float, float, float] | None = None
    released: bool = False

    def __post_init__(self) -> None:
        for name in ("position", "velocity", "acceleration"):
            object.__setattr__(self, name, _triple(getattr(self, name), f"Command.{name}"))
        if self.offset is not None:
            object.__setattr__(self, "offset", _triple(self.offset, "Command.offset"))
        if self.seq < 0:
            raise ValueError(f"Command.seq: expected an integer >= 0 but found {self.seq!r}")
        for name in ("mission_time", "yaw", "stamp"):
            finite_number(getattr(self, name), f"Command.{name}")


def _triple(value: ArrayLike, name: str) -> tuple[float, float, float]:
    """``value`` as three finite floats, or ValueError naming ``name``.

    A tuple of three floats with a finite sum (what the message conversion and
    ``dataclasses.replace`` give) is taken as it is; anything else goes through
    :func:`qf_core.checks.finite_vector` and its message.
    """
    if type(value) is tuple and len(value) == 3:
        x, y, z = value
        if (type(x) is float and type(y) is float and type(z) is float
                and math.isfinite(x + y + z)):
            return value
    fx, fy, fz = finite_vector(value, 3, name).tolist()
    return fx, fy, fz


def _same_session(a: Command, b: Command) -> bool:
    return a.station == b.station and a.session == b.session


def _is_newer(candidate: Command, reference: Command) -> bool:
    """True when ``candidate`` comes strictly after ``reference``.

    Same station and session: higher ``seq``. Otherwise (another station, or the
    station restarted with a new session): later ``stamp``.
    """
    if _same_session(candidate, reference):
        return candidate.seq > reference.seq
    return candidate.stamp > reference.stamp


def _is_not_older(candidate: Command, reference: Command) -> bool:
    """True when ``candidate`` is ``reference`` or comes after it (see :func:`_is_newer`)."""
    if _same_session(candidate, reference):
        return candidate.seq >= reference.seq
    return candidate.stamp >= reference.stamp


@dataclass(frozen=True)
class SourceSelectionConfig:
    """Parameters of :class:`SourceSelector`.

    :param uplink_timeout: the direct link is stale when no direct command was
        accepted for longer than this [s]; default 0.25 s, five 20 Hz command periods.
    :param relay_timeout: a relayer is stale when no relay from it arrived for longer
        than this [s].
    :param relay_command_max_age: a relayed command older than this (``now - stamp``)
        is refused [s]; default ``uplink_timeout + relay_timeout``.
    :param neighbours: agent numbers this agent accepts relays from (the in-edges of
        the directed relay graph, Figures 3 and 4 of the paper).
    :param delta: metric neighbour range delta of eq. 1 [m]; a relayer at distance
        ``>= delta`` is refused.
    :param recover_hold: after the direct link was lost, direct commands must keep
        arriving (no gap longer than ``uplink_timeout``) for this long before the
        uplink is used again [s].
    :param land_timeout: after this long with no source at all, the mode becomes
        ``landing`` [s].
    :raises ValueError: naming the field, when a value is out of range.
    """

    uplink_timeout: float = 0.25
    relay_timeout: float = 0.25
    relay_command_max_age: float = 0.5
    neighbours: frozenset[int] = field(default_factory=frozenset)
    delta: float = 60.0
    recover_hold: float = 0.5
    land_timeout: float = 5.0

    def __post_init__(self) -> None:
        for name in ("uplink_timeout", "relay_timeout", "relay_command_max_age", "delta",
                     "land_timeout"):
            positive_number(getattr(self, name), f"SourceSelectionConfig.{name}")
        if finite_number(self.recover_hold, "SourceSelectionConfig.recover_hold") < 0.0:
            raise ValueError(
                "SourceSelectionConfig.recover_hold: expected a finite number >= 0 "
                f"but found {self.recover_hold!r}"
            )
        try:
            neighbours = frozenset(self.neighbours)
        except TypeError:
            raise ValueError(
                "SourceSelectionConfig.neighbours: expected a set of agent numbers "
                f"but found {self.neighbours!r}"
            ) from None
        bad = sorted(
            (repr(n) for n in neighbours
             if not isinstance(n, int) or isinstance(n, bool) or n < 1),
        )
        if bad:
            raise ValueError(
                "SourceSelectionConfig.neighbours: expected agent numbers >= 1 "
                f"but found {', '.join(bad)}"
            )
        object.__setattr__(self, "neighbours", neighbours)


@dataclass(frozen=True)
class Transition:
    """A change of the command source.

    :param from_source: source in use before the change.
    :param to_source: source in use after the change.
    :param at: time of the change [s; node clock].
    :param reason: why, in a few words (for the log and the status).
    """

    from_source: str
    to_source: str
    at: float
    reason: str


class Selection(NamedTuple):
    """What :meth:`SourceSelector.select` decided for this control period (a named tuple:
    one is built every period, cheaply).

    :param source: ``ground_station``, ``relay:quadN`` or ``none``.
    :param command: the command in use: the source's latest command; while holding or
        landing the last command that was in use; None while waiting.
    :param mode: ``waiting``, ``tracking``, ``holding`` or ``landing``.
    :param command_age: ``now - command.stamp`` [s]; NaN when ``command`` is None.
    :param switched: the change of source made by this call, None when the source
        did not change.
    """

    source: str
    command: Command | None
    mode: AgentMode
    command_age: float
    switched: Transition | None = None

    @property
    def relayer(self) -> int | None:
        """Number of the relaying quadcopter in use, None when not on a relay."""
        return relayer_of(self.source)


@dataclass
class _Uplink:
    link: Freshness  # arrivals of accepted direct commands [s; node clock]
    latest: Command | None = None


@dataclass
class _Relay:
    latest: Command
    link: Freshness  # arrivals of relay messages from this relayer [s; node clock]
    position: NDArray[np.float64]  # relayer position [m; world frame]


class SourceSelector:
    """The command-source state machine of one agent (see the module docstring).

    :param config: timeouts, neighbour set and range; defaults when omitted.
    """

    def __init__(self, config: SourceSelectionConfig | None = None) -> None:
        self._config = config if config is not None else SourceSelectionConfig()
        self._uplink = _Uplink(Freshness(self._config.uplink_timeout))
        self._relays: dict[int, _Relay] = {}
        # The source in use; the time in `none` is the time spent holding.
        self._source: StateMachine[str] = StateMachine(CommandSource.NONE)
        self._in_use: Command | None = None

    # -- inputs ---------------------------------------------------------------------

    def on_direct(self, command: Command, now: float) -> bool:
        """Take a command that arrived on the agent's own uplink.

        :param command: the converted ``VirtualLeaderCommand``.
        :param now: arrival time [s; node clock].
        :return: True when accepted; False for a duplicate or out-of-order command
            (not newer than the latest accepted one), which also does not count as a
            sign of life of the link.
        """
        up = self._uplink
        if up.latest is not None and not _is_newer(command, up.latest):
            return False
        up.latest = command
        up.link.hear(now)
        return True

    def on_relay(self, relayed_by: int, relayer_position: ArrayLike, command: Command,
                 now: float) -> bool:
        """Take a ``CommandRelay`` that arrived from quadcopter ``relayed_by``.

        A relay repeating the relayer's latest command (same station and ``seq``)
        refreshes the relayer; the relayed command's own age bounds how long such
        repeats stay acceptable.

        :param relayed_by: number of the relaying quadcopter.
        :param relayer_position: its position when it sent the relay [m; world frame],
            shape (3,).
        :param command: the relayed command, as the relayer received it on its uplink.
        :param now: arrival time [s; node clock].
        :return: True when stored; False when ``relayed_by`` is not a configured
            neighbour, the command names no station, or it is older than the
            relayer's latest command (out of order).
        :raises ValueError: when ``relayer_position`` is not of shape (3,).
        """
        position = _point(relayer_position, "relayer_position")
        if relayed_by not in self._config.neighbours or not command.station:
            return False
        relay = self._relays.get(relayed_by)
        if relay is None:
            relay = self._relays[relayed_by] = _Relay(
                command, Freshness(self._config.relay_timeout), position)
        elif _is_newer(command, relay.latest):
            relay.latest = command
        elif not (_same_session(command, relay.latest) and command.seq == relay.latest.seq):
            return False
        relay.link.hear(now)
        relay.position = position
        return True

    # -- queries --------------------------------------------------------------------

    def direct_fresh(self, now: float) -> bool:
        """True when a direct command was accepted at most ``uplink_timeout`` ago.

        :param now: current time [s; node clock].
        """
        return self._uplink.link.fresh(now)

    def should_relay(self, now: float) -> bool:
        """Whether the agent may relay its own direct command now: only while its
        direct link is fresh (it never relays a relayed command).

        :param now: current time [s; node clock].
        """
        return self._uplink.latest is not None and self.direct_fresh(now)

    def relay_command(self, now: float) -> Command | None:
        """The command to put in this agent's ``CommandRelay`` now, None when it must
        not relay (see :meth:`should_relay`).

        :param now: current time [s; node clock].
        """
        return self._uplink.latest if self.should_relay(now) else None

    def relay_refusal(self, relayed_by: int, now: float, own_position: ArrayLike) -> str | None:
        """Why a relay from ``relayed_by`` is not acceptable now, None when it is.

        :param relayed_by: number of the relaying quadcopter.
        :param now: current time [s; node clock].
        :param own_position: this agent's position [m; world frame], shape (3,).
        :raises ValueError: when ``own_position`` is not of shape (3,).
        """
        return self._relay_refusal(relayed_by, now, _point(own_position, "own_position"))

    def _relay_refusal(self, relayed_by: int, now: float,
                       own: NDArray[np.float64]) -> str | None:
        cfg = self._config
        if relayed_by not in cfg.neighbours:
            return f"quad{relayed_by} is not a configured neighbour"
        relay = self._relays.get(relayed_by)
        if relay is None:
            return f"no relay heard from quad{relayed_by}"
        if not relay.link.fresh(now):
            return (f"relay stale ({relay.link.age(now):.3f} s > "
                    f"relay_timeout {cfg.relay_timeout} s)")
        distance = float(np.linalg.norm(own - relay.position))
        if not distance < cfg.delta:  # also refuses NaN
            return f"out of range (||d||_2 = {distance:.2f} m, delta {cfg.delta} m)"
        command_age = now - relay.latest.stamp
        if command_age > cfg.relay_command_max_age:
            return (f"relayed command stale ({command_age:.3f} s > "
                    f"relay_command_max_age {cfg.relay_command_max_age} s)")
        if self._in_use is not None and not _is_not_older(relay.latest, self._in_use):
            return "relayed command older than the command in use"
        return None

    def _uplink_established(self, now: float) -> bool:
        up = self._uplink
        if up.latest is None or not up.link.fresh(now):
            return False
        if self._in_use is None:  # very first source: no hysteresis
            return True
        if not _is_not_older(up.latest, self._in_use):
            return False
        fresh_for = up.link.fresh_for(now)
        return fresh_for is not None and fresh_for >= self._config.recover_hold

    # -- the decision ---------------------------------------------------------------

    def select(self, now: float, own_position: ArrayLike) -> Selection:
        """Choose the source and command for this control period.

        :param now: current time [s; node clock].
        :param own_position: this agent's position [m; world frame], shape (3,), for
            the metric neighbour test.
        :return: the selection; ``switched`` is set when the source changed.
        :raises ValueError: when ``own_position`` is not of shape (3,).
        """
        own = _point(own_position, "own_position")
        source, reason = self._choose(now, own, self._source.state)

        if source == CommandSource.GROUND_STATION:
            self._in_use = self._uplink.latest
        elif source != CommandSource.NONE:
            relayer = relayer_of(source)
            assert relayer is not None
            self._in_use = self._relays[relayer].latest
        # `none` keeps the last command in use: hover at the last commanded point.

        change = self._source.move(source, now, reason)
        switched = (None if change is None
                    else Transition(change.before, change.after, change.at, change.reason))
        if source != CommandSource.NONE:
            mode = AgentMode.TRACKING
        elif self._in_use is None:
            mode = AgentMode.WAITING
        else:
            held = self._source.time_in_state(now)
            assert held is not None  # a command is in use only after a source was: `none` entered
            mode = AgentMode.LANDING if held >= self._config.land_timeout else AgentMode.HOLDING
        command = self._in_use
        age = now - command.stamp if command is not None else math.nan
        return Selection(source, command, mode, age, switched)

    def _choose(self, now: float, own: NDArray[np.float64], previous: str) -> tuple[str, str]:
        """Return (source, reason for a change) by the priority rules."""
        if previous == CommandSource.GROUND_STATION and self.direct_fresh(now):
            return CommandSource.GROUND_STATION, ""
        if self._uplink_established(now):
            if self._in_use is None:
                return CommandSource.GROUND_STATION, "first command on the uplink"
            return CommandSource.GROUND_STATION, (
                f"uplink recovered (fresh for >= recover_hold {self._config.recover_hold} s)"
            )
        if previous == CommandSource.GROUND_STATION:
            why = f"uplink stale (> uplink_timeout {self._config.uplink_timeout} s)"
        else:
            why = ""

        current_relayer = relayer_of(previous)
        refusals: dict[int, str] = {}
        acceptable: list[int] = []
        for agent in sorted(self._relays):
            refusal = self._relay_refusal(agent, now, own)
            if refusal is None:
                acceptable.append(agent)
            else:
                refusals[agent] = refusal
        if current_relayer is not None and current_relayer in acceptable:
            return previous, ""
        if current_relayer is not None:
            why = f"quad{current_relayer} refused: " + refusals.get(
                current_relayer, f"no relay heard from quad{current_relayer}")
        if acceptable:
            best = max(acceptable, key=lambda a: (self._relays[a].latest.stamp, -a))
            return relay_source(best), _join(why, f"relay from quad{best} accepted")
        return CommandSource.NONE, _join(why, "no acceptable relay")


def _join(*parts: str) -> str:
    return "; ".join(p for p in parts if p)
