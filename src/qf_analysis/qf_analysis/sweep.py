"""A flown sweep against the closed-loop frequency response of the design (pure, no rclpy).

A sweep leg commands the lateral offset ``A sin(ω τ)`` (ω = 2π / P, τ the time into the
leg) across the leg's line (docs/mission-format.md).  For each agent the lateral
position across the line of its slot, measured from odometry, is fitted over
τ ∈ [P, T] (past the first period's transient) by least squares to::

    y_lat(τ) ≈ a sin(ω τ) + b cos(ω τ) + c

so the measured amplitude ratio is ``√(a² + b²) / A`` and the phase lag
``−atan2(b, a)``.  Next to it, the prediction ``H(jω)`` of the law on its design model
(:mod:`qf_agent.control.closed_loop`) for the formation's scheme, mass and
feed-forward option, with the default weights the missions fly.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from qf_agent.control.closed_loop import amplitude_and_lag
from qf_agent.control.lqr_pi import make_controller
from qf_core.vocabulary import Phase
from qf_model import QuadcopterParameters, linear_model, reference_state_matrices

from .data import RunData

LATERAL_OUTPUT = 1
"""Tracked output whose response stands for the lateral axis (y; x has the same design)."""


def predicted(scheme: str, mass: float, feedforward: bool, period: float) -> tuple[float, float]:
    """(amplitude ratio, phase lag [deg]) of the design's closed loop at ω = 2π / period."""
    params = QuadcopterParameters(mass=mass)
    controller = make_controller(scheme, linear_model(params))
    matrices = reference_state_matrices(params) if feedforward else None
    ratio, lag = amplitude_and_lag(controller.gains, matrices, 2.0 * math.pi / period,
                                   LATERAL_OUTPUT)
    return ratio, math.degrees(lag)


def fit_sinusoid(tau: np.ndarray, lateral: np.ndarray, omega: float,
                 amplitude: float) -> tuple[float, float]:
    """(amplitude ratio, phase lag [deg]) of ``lateral`` [m] against ``amplitude`` sin(ω τ)."""
    basis = np.column_stack([np.sin(omega * tau), np.cos(omega * tau), np.ones(len(tau))])
    (a, b, _), *_ = np.linalg.lstsq(basis, lateral, rcond=None)
    return math.hypot(a, b) / amplitude, math.degrees(-math.atan2(b, a))


def sweep_rows(run: RunData) -> list[dict[str, Any]]:
    """Per sweep leg and agent: measured and predicted amplitude ratio and lag (module doc).

    Empty without the mission file (the leg geometry comes from it) or without sweeps.
    """
    mission = run.mission
    if mission is None:
        return []
    rows: list[dict[str, Any]] = []
    for plan in mission.formations:
        for index, leg in enumerate(plan.legs):
            if leg.phase != Phase.SWEEP or leg.period is None:
                continue
            start, end = np.asarray(leg.start, dtype=float), np.asarray(leg.end, dtype=float)
            d = end - start
            n = np.array([-d[1], d[0], 0.0]) / math.hypot(d[0], d[1])
            omega = 2.0 * math.pi / leg.period
            ratio_p, lag_p = predicted(plan.scheme, plan.mass, plan.feedforward, leg.period)
            for agent in plan.agents:
                quad = run.quads.get(agent.id)
                if quad is None or len(quad.odom.t) == 0:
                    continue
                tau = np.asarray(run.mission_time(plan.id, quad.odom.t), dtype=float) \
                    - leg.start_time
                keep = (tau >= leg.period) & (tau <= leg.duration)
                if np.count_nonzero(keep) < 10:
                    continue
                line = start + np.asarray(agent.offset) + np.outer(tau[keep] / leg.duration, d)
                lateral = (quad.odom.position[keep] - line) @ n
                ratio_m, lag_m = fit_sinusoid(tau[keep], lateral, omega, leg.amplitude)
                rows.append({"formation": plan.id, "agent": agent.id, "scheme": plan.scheme,
                             "feedforward": plan.feedforward, "leg": index,
                             "period_s": leg.period, "amplitude_m": leg.amplitude,
                             "ratio_measured": ratio_m, "ratio_predicted": ratio_p,
                             "lag_measured_deg": lag_m, "lag_predicted_deg": lag_p})
    return rows
