"""Plausibility checks on what an agent receives, and the count of refusals (pure).

Every input topic of the agent is checked before it reaches the core; a refused
message is dropped, counted (:class:`Refusals`, reported as
``AgentStatus.refused_inputs``) and logged, and nothing else happens. Refused are
NaN and infinite values (also by the converters), magnitudes no quadcopter of the
mission can have, and messages meant for another formation or from an agent that is
not a configured neighbour (relays) or watched neighbour (statuses). The bounds:

* positions: ``|x|, |y|, |z| ≤ MAX_POSITION`` [m; world];
* velocities: ``|ẋ|, |ẏ|, |ż| ≤ MAX_SPEED`` [m/s];
* angles: ``|ψ|, |θ|, |φ| ≤ MAX_ANGLE`` [rad]; rates ``≤ MAX_ANGULAR_RATE`` [rad/s];
* command mission time ``0 ≤ t ≤ MAX_MISSION_TIME`` [s].
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable
from typing import Final

import numpy as np
from numpy.typing import ArrayLike

from qf_core.checks import MAX_POSITION, position_problem
from qf_core.names import quad_namespace
from qf_model import PHI, PHI_DOT, PSI, PSI_DOT, THETA, THETA_DOT, X_DOT, Y_DOT, Z_DOT, X, Y, Z

from .failover.source_selection import Command

MAX_SPEED: Final = 100.0  # [m/s]
MAX_ANGLE: Final = 2.0 * math.pi  # [rad]
MAX_ANGULAR_RATE: Final = 100.0  # [rad/s]
MAX_MISSION_TIME: Final = 1.0e6  # [s]

_BOUNDS: Final = (
    ((X, Y, Z), MAX_POSITION, "position [m]"),
    ((X_DOT, Y_DOT, Z_DOT), MAX_SPEED, "velocity [m/s]"),
    ((PSI, THETA, PHI), MAX_ANGLE, "attitude [rad]"),
    ((PSI_DOT, THETA_DOT, PHI_DOT), MAX_ANGULAR_RATE, "angular rate [rad/s]"),
)


def state_problem(state: ArrayLike) -> str | None:
    """Why a measured state x_q (paper order) is refused, or None."""
    x = np.asarray(state, dtype=float)
    if not np.all(np.isfinite(x)):
        return f"state {x.tolist()} is not finite"
    for indices, bound, what in _BOUNDS:
        values = x[list(indices)]
        if np.max(np.abs(values)) > bound:
            return f"{what} {values.tolist()} is beyond ±{bound:g}"
    return None


def command_problem(command: Command, formation: int, own_formation: int) -> str | None:
    """Why a converted command is refused, or None.

    :param command: the command (finite already: :class:`Command` checks it).
    :param formation: the formation the message names.
    :param own_formation: the agent's formation.
    """
    if formation != own_formation:
        return f"meant for formation {formation}, this is formation {own_formation}"
    problem = position_problem(command.position, "virtual-leader position")
    if problem is None and command.offset is not None:
        problem = position_problem(command.offset, "formation offset")
    if problem is not None:
        return problem
    if abs(command.yaw) > MAX_ANGLE:
        return f"yaw {command.yaw:g} rad is beyond ±{MAX_ANGLE:g} rad"
    if not 0.0 <= command.mission_time <= MAX_MISSION_TIME:
        return f"mission time {command.mission_time:g} s is outside [0, {MAX_MISSION_TIME:g}] s"
    return None


def sender_problem(sender: int, allowed: Iterable[int], what: str) -> str | None:
    """Why a message from agent ``sender`` is refused (not one of ``allowed``), or None."""
    allowed = sorted(allowed)
    if sender not in allowed:
        return f"{what} from quad{sender}, expected one of {allowed or 'none'}"
    return None


class Refusals:
    """How many messages of each input were refused."""

    def __init__(self) -> None:
        self._counts: Counter[str] = Counter()

    def count(self, kind: str) -> int:
        """Count one refusal of input ``kind`` (``uplink``, ``relay``, ``odom``, ...);
        return the total so far for that input."""
        self._counts[kind] += 1
        return self._counts[kind]

    def of(self, kind: str) -> int:
        """Refusals of ``kind`` so far."""
        return self._counts[kind]

    @property
    def total(self) -> int:
        """Refusals of every input so far."""
        return sum(self._counts.values())


def relay_problem(relayed_by: int, relayer: ArrayLike, command: Command, formation: int,
                  neighbours: Iterable[int], own_formation: int) -> str | None:
    """Why a relayed command is refused, or None.

    :param relayed_by: the relaying quadcopter (global number).
    :param relayer: its position [m; world].
    :param command: the relayed command, converted.
    :param formation: the formation the relayed command names.
    :param neighbours: the agents this agent accepts relays from.
    :param own_formation: this agent's formation.
    """
    return (sender_problem(relayed_by, neighbours, "relay")
            or position_problem(relayer, "relayer position")
            or command_problem(command, formation, own_formation))


def neighbour_problem(agent: int, formation: int, position: ArrayLike, own_formation: int,
                      watched: Iterable[str]) -> str | None:
    """Why a watched neighbour's status is refused, or None (a NaN position is not checked:
    it means the neighbour has no odometry yet, and the caller ignores it).

    :param agent: the quadcopter the status names (global number).
    :param formation: the formation it names.
    :param position: the position it reports [m; world].
    :param own_formation: this agent's formation.
    :param watched: the namespaces this agent watches (``/formation1/quad2``, ...): a
        status naming any other quadcopter is refused, whatever topic it came on.
    """
    if formation != own_formation:
        return f"status of quad{agent} of formation {formation}"
    watched = sorted(watched)
    if quad_namespace(formation, agent) not in watched:
        return f"status naming quad{agent}, expected one of {watched or 'none'}"
    return position_problem(position, "neighbour position")
