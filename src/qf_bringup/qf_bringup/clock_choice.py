"""Which clock a run flies: ``run_mission.py --clock auto|wall|lockstep`` (pure, no rclpy).

On the wall clock every quadcopter's 100 Hz loop must get its CPU in real time; a
machine that cannot give it runs the loops slower, and a law designed for 100 Hz is
unstable below some rate (the agents then go into overrun: ``AgentStatus.mode``
``overrun``). Lockstep sim time does not depend on the machine: it only runs slower
than real time. ``auto`` (the default) measures this machine before anything flies
(:mod:`qf_bringup.calibration`) and chooses.

The estimate.  One quadcopter-period costs, in CPU time of one core::

    c = c_maths + D · c_msg                                        [s]

with c_maths the measured pure work of one period (the plant's step and
``AgentCore.step``, the mission's schemes), c_msg the measured cost of one rclpy
message (publish, wait, take and callback, in one process) and D
(:data:`MESSAGES_PER_STEP`) the rest of a quadcopter-period's work in a run counted in
such messages: executor wake-ups, odometry and control, their recording, status,
relays, the stations' uplinks, the recorder and the monitor. What other programs leave
of the cores is the lesser of the measurement's own CPU share s (CPU over wall time:
below 1 when something shared its core, a CPU hog beside it) and what the λ other
threads runnable on the machine meanwhile leave of its N cores::

    free = min(s, max(0, 1 − λ / N))                               [-]

The run needs and may use::

    need = N_q · f · c · L_layout    [cores]      budget = H · n · free   [cores]

for N_q quadcopters at f Hz, L the layout's cost relative to ``per-formation``
(:data:`LAYOUT_COST`), n the cores this process may run on (its affinity, so a
``taskset`` counts) and the headroom H (:data:`HEADROOM`). The machine holds the
rates when ``need <= budget``: ``auto`` flies ``wall`` then, else ``lockstep``.

Calibration (the 2-core development machine): in the bench of docs/performance.md (b)
a wall-clock run of the paper scenario, per-formation, used 1.58 ms of CPU per
quadcopter-period over all its processes (15.8 % of a core per quadcopter at 100 Hz);
on the same machine one loopback message takes 25 µs and the maths 55 µs
(:mod:`qf_bringup.calibration`, 2026-12-20), so D = (1580 − 55) / 25 ≈ 60. That run
held 99.4 % of its periods at 55 % of its two cores, and 14 quadcopters, which needed
more than the two cores, missed 34 %: H = 0.7 lies between. Re-measure D when the data
path changes (a later bench's CPU per quadcopter over today's loopback).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from qf_core.vocabulary import RunClock

__all__ = ["HEADROOM", "LAYOUT_COST", "MESSAGES_PER_STEP", "ClockChoice", "FleetLoad",
           "MachineFigures", "choose_clock", "wall_warning"]


MESSAGES_PER_STEP: Final = 60.0
"""D: a quadcopter-period of a run beyond its maths, in loopback messages (module
docstring)."""
HEADROOM: Final = 0.7
"""H: the share of its cores a wall-clock run may need and still hold its rates."""
LAYOUT_COST: Final[dict[str, float]] = {
    "per-formation": 1.0, "pool": 1.14, "per-quadcopter": 1.47, "per-node": 1.66}
"""L: CPU per quadcopter of each layout relative to per-formation (docs/performance.md
(b): 15.8, 18.1, 23.3 and 26.3 % of a core per quadcopter)."""


@dataclass(frozen=True)
class MachineFigures:
    """What the start-up measurement found (:func:`qf_bringup.calibration.measure`).

    :param maths_per_step: c_maths, CPU time of one quadcopter-period's maths [s].
    :param per_message: c_msg, CPU time of one loopback message [s].
    :param cores: n, the cores this process may run on.
    :param cpu_share: s, CPU time over wall time of the measurement [-]: below 1 when
        other processes shared its core.
    :param load: λ, other threads runnable on the machine during the measurement [-].
    :param machine_cores: N, the machine's cores.
    """

    maths_per_step: float
    per_message: float
    cores: int
    cpu_share: float = 1.0
    load: float = 0.0
    machine_cores: int = 1

    @property
    def per_step(self) -> float:
        """c = c_maths + D c_msg [s]."""
        return self.maths_per_step + MESSAGES_PER_STEP * self.per_message

    @property
    def free(self) -> float:
        """min(s, max(0, 1 − λ / N)) [-]: the share of the cores other programs leave."""
        return min(self.cpu_share, max(0.0, 1.0 - self.load / max(1, self.machine_cores)))

    @property
    def budget(self) -> float:
        """H n free [cores]."""
        return HEADROOM * self.cores * self.free


@dataclass(frozen=True)
class FleetLoad:
    """What a run asks of the machine.

    :param quadcopters: N.
    :param control_rate: f [Hz].
    :param layout: the process layout (resolved, not ``auto``).
    """

    quadcopters: int
    control_rate: float
    layout: str

    def need(self, figures: MachineFigures) -> float:
        """N f c L [cores]."""
        return (self.quadcopters * self.control_rate * figures.per_step
                * LAYOUT_COST.get(self.layout, max(LAYOUT_COST.values())))


@dataclass(frozen=True)
class ClockChoice:
    """The clock a run flies and why.

    :param requested: what ``--clock`` asked.
    :param clock: what is flown: :attr:`RunClock.WALL` or :attr:`RunClock.LOCKSTEP`.
    :param reason: one line: what was measured, against what.
    :param holds: whether the measurement says the machine holds the rates on the wall
        clock; None when nothing was measured.
    :param figures: the measurement, None when nothing was measured.
    :param load: what the run asks, None when nothing was measured.
    """

    requested: RunClock
    clock: RunClock
    reason: str
    holds: bool | None = None
    figures: MachineFigures | None = None
    load: FleetLoad | None = None

    def measurement(self) -> dict[str, float]:
        """The figures for ``summary.json`` (empty without a measurement): ms and cores."""
        f, load = self.figures, self.load
        if f is None or load is None:
            return {}
        return {"maths_per_step_ms": 1e3 * f.maths_per_step,
                "per_message_ms": 1e3 * f.per_message,
                "messages_per_step": MESSAGES_PER_STEP, "per_step_ms": 1e3 * f.per_step,
                "cores": float(f.cores), "cpu_share": f.cpu_share, "runnable_others": f.load,
                "machine_cores": float(f.machine_cores), "free_share": f.free,
                "need_cores": load.need(f), "budget_cores": f.budget}


def _figures_line(figures: MachineFigures, load: FleetLoad) -> str:
    """What was measured against what, in one clause."""
    f = figures
    cores = f"{f.cores} core{'s' if f.cores != 1 else ''}"
    return (f"{load.quadcopters} quadcopters at {load.control_rate:g} Hz need an estimated "
            f"{load.need(f):.2f} cores of CPU ({1e3 * f.per_step:.2f} ms per "
            f"quadcopter-period: maths {1e3 * f.maths_per_step:.3f} ms + "
            f"{MESSAGES_PER_STEP:g} x {1e3 * f.per_message:.3f} ms per message, "
            f"{load.layout} layout) against a budget of {f.budget:.2f} cores ({cores} x "
            f"{100 * HEADROOM:.0f} % headroom x {100 * f.free:.0f} % free: the measurement "
            f"got {100 * f.cpu_share:.0f} % of its core, {f.load:.1f} other threads runnable "
            f"on {f.machine_cores} cores)")


def choose_clock(requested: RunClock, figures: MachineFigures | None,
                 load: FleetLoad | None) -> ClockChoice:
    """The clock to fly for ``--clock requested`` and the measurement (module docstring).

    :param requested: ``--clock``.
    :param figures: the measurement; None when nothing was measured (``lockstep``).
    :param load: what the run asks; None with no measurement.
    :raises ValueError: for ``auto`` without a measurement.
    """
    if figures is None or load is None:
        if requested == RunClock.AUTO:
            raise ValueError("--clock auto needs a measurement of the machine")
        return ClockChoice(requested, requested, "as requested")
    holds = load.need(figures) <= figures.budget
    line = _figures_line(figures, load)
    if requested != RunClock.AUTO:
        return ClockChoice(requested, requested, f"as requested; {line}", holds, figures, load)
    if holds:
        return ClockChoice(requested, RunClock.WALL,
                           f"wall: this machine holds the rates: {line}", holds, figures, load)
    return ClockChoice(requested, RunClock.LOCKSTEP,
                       f"lockstep: this machine cannot hold the rates on the wall clock: "
                       f"{line}", holds, figures, load)


def wall_warning(choice: ClockChoice) -> str | None:
    """The warning for ``--clock wall`` forced on a machine that cannot hold the rates, or
    None (it can, or it was not measured)."""
    if choice.requested != RunClock.WALL or choice.holds is not False:
        return None
    assert choice.figures is not None and choice.load is not None
    return (f"warning: --clock wall on a machine that cannot hold the rates: "
            f"{_figures_line(choice.figures, choice.load)}. Expect control rates below "
            f"{choice.load.control_rate:g} Hz; an agent below the rate its design is stable "
            "at goes into overrun (holds, then lands). To fly the mission as planned: "
            "--clock lockstep (sim time), a smaller fleet, or fewer processes "
            "(--layout per-formation, and fewer other programs on the machine)")
