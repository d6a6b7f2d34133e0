"""One agent's decisions without messages: the core of the agent node (pure, no rclpy).

Every control period T (:meth:`AgentCore.step`), with the latest odometry state
x_q, the failover core picks the command source (own uplink, a neighbour's relay
or none), guidance turns the command into the tracked reference
r = [p_VL + Δ_i, ψ_VL] (or holds, lands, stops) and the LQR PI law gives Υ with
bumpless restarts (:class:`~qf_agent.control.restart.RestartingController`). The
core also decides when a direct command is relayed and assembles the status.
Times are seconds on the node clock, passed in.

It also knows its rate (:mod:`qf_agent.rate_guard`): the lowest control rate its
design is stable at, sampled (:func:`~qf_agent.control.sampled_stability.stability_bound`,
``min_stable_rate``), the rate it achieves over a moving window of its steps, the
period the law is discretised for (the achieved one once it drifts from the design
period: :meth:`LqrPiController.retime`), and overrun below the stable rate: mode
``overrun``, holding position, then landing (the guidance's own hold and landing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Final, NamedTuple

import numpy as np
from numpy.typing import NDArray

from qf_core.signing import Gate, Keyring, Signer
from qf_core.state_machine import Change
from qf_core.vocabulary import AgentMode, CommandSource, Refusal, Scheme
from qf_mission.geofence import fence_from_parameters
from qf_model import (
    POSITION_INDICES,
    PSI,
    QuadcopterParameters,
    control_bounds,
    linear_model,
    reference_state_matrices,
)

from .control import lqr_pi
from .control.restart import RestartingController
from .control.sampled_stability import StabilityBound, stability_bound
from .failover.source_selection import (
    Command,
    SourceSelectionConfig,
    SourceSelector,
    Transition,
)
from .guidance import SlotGuidance
from .input_checks import Refusals
from .neighbours import NearestNeighbour
from .rate_guard import OverrunGuard, RateState, RateWindow, law_period
from .separation_guard import SeparationGuard
from .settings import AgentSettings

FloatArray = NDArray[np.float64]
Vector3 = tuple[float, float, float]

RELAY_PERIOD_SLACK: Final = 0.9
"""A direct command up to 10 % of the relay period early is still relayed."""
MAX_STEP: Final = 0.1
"""Longest time one control period integrates [s]. A timer that fell behind (a starved
process: rcl skips the missed periods) or periods without odometry advance the law and
the landing reference by the whole periods that went by, up to this; after a longer gap
(a stalled process or plant) the law integrates only this much. A law discretised for
an achieved period longer than this (:func:`~qf_agent.rate_guard.law_period`)
integrates one such period."""
_POSITION: Final = slice(POSITION_INDICES[0], POSITION_INDICES[-1] + 1,
                         POSITION_INDICES[1] - POSITION_INDICES[0])
"""[x, y, z] of x_q as a slice (POSITION_INDICES are evenly spaced): a view, not a copy."""
_AIRBORNE: Final = frozenset({AgentMode.TRACKING, AgentMode.HOLDING, AgentMode.LANDING})
"""Modes in which guidance gives the law a reference to fly."""
_NAN3: Final[Vector3] = (math.nan, math.nan, math.nan)
_ZERO3: Final[Vector3] = (0.0, 0.0, 0.0)


def _vector(values: FloatArray) -> Vector3:
    return float(values[0]), float(values[1]), float(values[2])


@dataclass(frozen=True)
class AgentReport:
    """What one agent reports (``AgentStatus``); positions and errors [m; world].

    Without a slot ``commanded_position`` and ``formation_error`` are zero; without
    a running law ``reference`` is the slot (zero without one) and
    ``tracking_error`` is zero; without odometry ``position`` and ``yaw`` are NaN.
    """

    agent: int
    formation: int
    scheme: str
    command_source: str
    mode: str
    station: str
    phase: str
    command_age: float  #: [s]
    commanded_position: Vector3
    reference: Vector3
    position: Vector3
    yaw: float  #: [rad]
    tracking_error: Vector3
    formation_error: Vector3
    control_effort: float  #: ||Υ||_2 (mixed units: N and rad/s²)
    nearest_neighbour: int
    nearest_neighbour_distance: float  #: [m]; NaN without a neighbour
    geofence_clamped: bool = False  #: the tracked slot was moved into the geofence
    separation_hold: bool = False  #: holding position: a neighbour within min_separation
    refused_inputs: int = 0  #: input messages refused so far (:mod:`.input_checks`)
    refused_unsigned: int = 0  #: commands refused since start, per reason
    refused_bad_signature: int = 0
    refused_replayed: int = 0
    refused_out_of_window: int = 0
    odometry_age: float = math.nan  #: [s] since the latest odometry; NaN before the first
    odometry_lost: bool = False  #: no odometry for odometry_timeout: position is NaN
    control_rate: float = math.nan  #: [Hz] achieved over the rate window; NaN before
    min_stable_rate: float = math.nan  #: [Hz] the lowest rate the design is stable at
    law_period: float = math.nan  #: [s] the period the law is discretised for now


class Period(NamedTuple):
    """What one control period decided, for the node to publish and log (a named tuple:
    one is built every period, cheaply).

    :param control: Υ to send, None to send nothing.
    :param switched: the change of command source made this period, if any.
    :param mode_change: (before, after) when the flight mode changed this period.
    :param refused: why the law refused this period (it restarts at the next), or None.
    :param rate_change: the change of overrun state made this period, if any.
    """

    control: FloatArray | None
    switched: Transition | None
    mode_change: tuple[str, str] | None
    refused: str | None
    rate_change: Change[RateState] | None = None

    def log_lines(self, agent: int) -> tuple[list[str], list[str]]:
        """(warnings, notes) to log for quadcopter ``agent``: a switch to no source warns."""
        warnings: list[str] = []
        notes: list[str] = []
        if self.switched is not None:
            t = self.switched
            text = f"quad{agent}: command source {t.from_source} -> {t.to_source} ({t.reason})"
            (warnings if t.to_source == CommandSource.NONE else notes).append(text)
        if self.mode_change is not None:
            notes.append(f"quad{agent}: mode {self.mode_change[0]} -> {self.mode_change[1]}")
        if self.rate_change is not None:
            c = self.rate_change
            if c.after == RateState.HOLDING:
                warnings.append(f"quad{agent}: OVERRUN: {c.reason}: holding position")
            elif c.after == RateState.LANDING:
                warnings.append(f"quad{agent}: overrun: {c.reason}: landing")
            else:
                notes.append(f"quad{agent}: overrun over: {c.reason}")
        return warnings, notes


UPLINK: Final = "uplink"
"""The replay-window channel of the own uplink (a relayer's channel is its number)."""


class AgentCore:
    """Source selection, guidance and control of one quadcopter, fed by the node.

    :param settings: the agent's parameters.
    :param keys: the agent's own private key, which signs its relays (:attr:`signer`),
        and the public keys commands and relays must be signed with (:attr:`gate`,
        :attr:`AgentSettings.trusted`); None: signing is off.
    :raises ValueError: on a refused design or configuration (the reason is in the
        message: rank tests, Q/R, Hurwitz, timeouts, offset).
    """

    def __init__(self, settings: AgentSettings,
                 keys: tuple[Signer, Keyring] | None = None) -> None:
        s = settings
        self.signer: Signer | None = None if keys is None else keys[0]  # signs the relays
        keyring = None if keys is None else keys[1]
        self.gate = Gate(keyring, s.signature_window)  # the node admits every command through it
        self.agent, self.formation, self.scheme = s.agent, s.formation, s.scheme
        self.selector = SourceSelector(SourceSelectionConfig(
            uplink_timeout=s.uplink_timeout, relay_timeout=s.relay_timeout,
            relay_command_max_age=s.relay_command_max_age, neighbours=s.neighbours,
            delta=s.neighbour_range, recover_hold=s.recover_hold, land_timeout=s.land_timeout))
        quad = QuadcopterParameters(mass=s.mass)
        law = lqr_pi.make_controller(
            s.scheme, linear_model(quad), period=s.control_period,
            q_integral=s.q_integral, q_plant=s.q_plant,
            q_reference=s.q_reference[0] if len(s.q_reference) == 1 else s.q_reference,
            r_control=s.r_control,
            reference_poles=s.reference_poles if s.scheme == Scheme.MODEL_FOLLOWING else None,
            limits=control_bounds(quad) if s.actuator_guard else None,
            feedforward=reference_state_matrices(quad) if s.feedforward else None)
        self.controller = RestartingController(law, [-quad.mass * quad.gravity, 0.0, 0.0, 0.0])
        self.stability: StabilityBound = stability_bound(law)  # refuses a law unstable at T
        self.rate = RateWindow(s.rate_window)
        self.overrun = OverrunGuard(self.stability.min_stable_rate, s.overrun_land_timeout)
        self._flown: AgentMode = AgentMode.WAITING  # what guidance flew last period
        self.guidance = SlotGuidance(s.formation_offset, quad.ground_height, s.landing_rate,
                                     feedforward=s.feedforward,
                                     max_extrapolation=s.relay_command_max_age)
        self.neighbours = NearestNeighbour(s.agent, s.neighbour_timeout)
        self.geofence = fence_from_parameters(s.geofence_shape, s.geofence_bounds,
                                              s.geofence_ceiling, quad.ground_height)
        self.separation_guard = SeparationGuard(s.min_separation, s.separation_hysteresis)
        self._geofence_clamped = False
        self.refusals = Refusals()
        self.period = law.period
        self._relay_period = RELAY_PERIOD_SLACK / s.relay_rate
        self._state: FloatArray | None = None
        self._state_new = False  # odometry arrived since the previous period
        self._odometry_at: float | None = None  # when the latest odometry arrived [s]
        self._odometry_timeout = s.odometry_timeout
        self._odometry_reported_lost = False  # what the last warning line said
        self._last_step: float | None = None
        self._last_relay: float | None = None
        self._mode: str = AgentMode.WAITING
        self._source: str = CommandSource.NONE  # what the selector starts with
        self._command_age = math.nan
        self._command: Command | None = None
        self._slot: FloatArray | None = None
        self._control = np.zeros(4)

    def odometry_lost(self, now: float) -> bool:
        """Whether odometry came before but none for ``odometry_timeout`` up to ``now`` [s]."""
        return self._odometry_at is not None and now - self._odometry_at > self._odometry_timeout

    def warning_lines(self, now: float) -> list[str]:
        """Warnings to log now: odometry lost or back, and refused commands (at most one
        line per second and reason).

        :param now: [s; node clock].
        """
        lost = self.odometry_lost(now)
        lines = []
        if lost != self._odometry_reported_lost:
            self._odometry_reported_lost = lost
            lines.append(f"quad{self.agent}: odometry lost: none for "
                         f"{self._odometry_timeout:g} s (plant dead or link down); no control, "
                         "no relays" if lost else f"quad{self.agent}: odometry back")
        return lines + [f"quad{self.agent}: refused {count} {refusal} message(s) on the "
                f"{'uplink' if channel == UPLINK else f'relay from quad{channel}'} "
                f"claiming to be from {station!r}"
                for refusal, count, station, channel in self.gate.due(now)]

    @property
    def design_summary(self) -> str:
        """One line on the checks the design passed (:meth:`DesignReport.summary`) and the
        rates it is stable at (:meth:`StabilityBound.summary`)."""
        return (f"{self.controller.controller.gains.report.summary()}; "
                f"{self.stability.summary()}")

    @property
    def position(self) -> FloatArray | None:
        """Latest measured position [m; world], None before the first odometry."""
        return None if self._state is None else self._state[_POSITION].copy()

    def on_odometry(self, state: FloatArray, now: float) -> None:
        """Take a measured plant state x_q (finite, paper order); the next period uses it.

        After odometry was lost the law is stopped, so it restarts bumplessly from this
        state (a restarted plant may be somewhere else, at rest).

        :param now: arrival time [s; node clock].
        """
        if self.odometry_lost(now):
            self.controller.stop()
            self.rate.reset()  # the loop stopped for want of odometry, not for want of CPU
        self._state, self._state_new, self._odometry_at = state, True, now

    def local(self, command: Command) -> Command:
        """``command`` with its stamp on this agent's clock (:meth:`Gate.local`): the
        station's clock may differ, and every age and order below compares stamps."""
        return replace(command, stamp=self.gate.local(command.station, command.stamp))

    def on_uplink(self, command: Command, now: float) -> FloatArray | None:
        """Take a command from the own uplink; say whether to relay it now.

        It is relayed at most once per relay period, once a position is known and
        while the own uplink is fresh (:meth:`SourceSelector.should_relay`).

        :param command: the converted ``VirtualLeaderCommand``.
        :param now: arrival time [s; node clock].
        :return: the relayer position [m; world] to relay it with, or None.
        """
        self.selector.on_direct(command, now)
        position = self.position
        due = self._last_relay is None or now - self._last_relay >= self._relay_period
        fresh = position is not None and not self.odometry_lost(now)  # no stale positions
        if due and fresh and self.selector.should_relay(now):
            self._last_relay = now
            return position
        return None

    def step(self, now: float) -> Period | None:
        """One control period at ``now`` [s].

        A period runs on odometry that arrived since the previous one: with none
        (the plant is late, or this process was starved and has not taken it yet)
        it sends nothing and integrates nothing, the plant holds the last Υ, and
        the next period integrates the time that went by. A law fed the same
        measurement again while the vehicle moves on would wind up its integrators
        on a state that is no longer true.

        :return: what the period decided, or None when it did not run.
        """
        state = self._state
        if state is None or not self._state_new:
            return None
        self._state_new = False
        self.rate.add(now)
        rate, law = self.rate.rate, self.controller.controller
        law.retime(law_period(rate, self.period, law.period))
        periods = self._periods_since_last_step(now, law.period)
        position = state[_POSITION]
        selection = self.selector.select(now, position)
        airborne = self._flown in _AIRBORNE  # the law flew a reference last period
        rate_change = self.overrun.update(rate, airborne, now)
        if airborne and rate_change is not None and rate_change.after == RateState.HOLDING:
            self.guidance.hold_here(position, float(state[PSI]))  # stop where it is
        flown = self.overrun.mode(selection.mode, on_ground=self._flown == AgentMode.WAITING)
        guidance = self.guidance.update(flown, selection.command, position,
                                        periods * law.period, selection.command_age)
        before, self._flown = self._mode, guidance.mode
        overrun = self.overrun.overrun and guidance.mode != AgentMode.LANDED
        self._mode = AgentMode.OVERRUN if overrun else guidance.mode
        self._source = selection.source
        slot = guidance.commanded_slot
        if slot is None and flown != selection.mode and selection.command is not None:
            slot = self.guidance.slot(selection.command)  # kept on the ground: still its slot
        self._command_age, self._slot = selection.command_age, slot
        self._command = selection.command
        mode_change = (before, self._mode) if self._mode != before else None
        reference = self._guarded(guidance.reference, guidance.mode, position, now)
        rates = guidance.rates if reference is guidance.reference else None  # guard: at rest
        try:
            control = self.controller.step(state, reference, guidance.mode, periods, rates)
        except ValueError as error:
            return Period(None, selection.switched, mode_change, str(error), rate_change)
        if control is not None:
            self._control = control
        return Period(control, selection.switched, mode_change, None, rate_change)

    def _guarded(self, reference: FloatArray | None, mode: str, position: FloatArray,
                 now: float) -> FloatArray | None:
        """The reference after the run-time guards: separation hold, then the geofence.

        The separation guard acts while tracking or holding (not landing); the fence
        clamp acts on every reference, so it has the last word.
        """
        if reference is None:
            self.separation_guard.reset()
            self._geofence_clamped = False
            return None
        guard = self.separation_guard
        if guard.enabled and mode in (AgentMode.TRACKING, AgentMode.HOLDING):
            nearest, _ = self.neighbours.nearest(position, now)
            reference = guard.update(
                reference, position, self.neighbours.position_of(nearest, now)).reference
        else:  # a guard that is off holds nothing (SeparationGuard.update)
            guard.reset()
        if self.geofence is None:
            return reference
        clamped = self.geofence.clamp(reference[:3])
        self._geofence_clamped = clamped.tolist() != reference[:3].tolist()
        return np.array([*clamped, reference[3]]) if self._geofence_clamped else reference

    def _periods_since_last_step(self, now: float, period: float) -> int:
        """Whole law periods ``period`` [s] since the previous step: 1 on time, at most
        MAX_STEP (at least one period)."""
        last, self._last_step = self._last_step, now
        if last is None:
            return 1
        return max(1, min(round((now - last) / period), round(MAX_STEP / period)))

    def report(self, now: float) -> AgentReport:
        """The status at ``now`` [s], from the latest period and odometry."""
        state, slot = self._state, self._slot
        lost = self.odometry_lost(now)
        position = _NAN3 if state is None or lost else _vector(state[_POSITION])
        here = np.array(position)
        commanded, formation_error, reference, tracking_error = _ZERO3, _ZERO3, _ZERO3, _ZERO3
        if slot is not None:
            commanded = reference = _vector(slot)
            formation_error = _vector(here - slot[:3])
        y_r = self.controller.reference_output
        if y_r is not None:
            reference, tracking_error = _vector(y_r), _vector(here - y_r[:3])
        command = self._command
        nearest, distance = self.neighbours.nearest(here, now)
        return AgentReport(
            agent=self.agent, formation=self.formation, scheme=self.scheme,
            command_source=self._source, mode=self._mode,
            station=command.station if command is not None else "",
            phase=command.phase if command is not None else "",
            command_age=float(self._command_age), commanded_position=commanded,
            reference=reference, position=position,
            yaw=math.nan if state is None else float(state[PSI]),
            tracking_error=tracking_error, formation_error=formation_error,
            control_effort=float(np.linalg.norm(self._control)),
            nearest_neighbour=nearest, nearest_neighbour_distance=distance,
            geofence_clamped=self._geofence_clamped,
            separation_hold=self.separation_guard.holding,
            refused_inputs=self.refusals.total,
            refused_unsigned=self.gate.counts[Refusal.UNSIGNED],
            refused_bad_signature=self.gate.counts[Refusal.BAD_SIGNATURE],
            refused_replayed=self.gate.counts[Refusal.REPLAYED],
            refused_out_of_window=self.gate.counts[Refusal.OUT_OF_WINDOW],
            odometry_age=math.nan if self._odometry_at is None else now - self._odometry_at,
            odometry_lost=lost, control_rate=self.rate.rate,
            min_stable_rate=self.stability.min_stable_rate,
            law_period=self.controller.controller.period)
