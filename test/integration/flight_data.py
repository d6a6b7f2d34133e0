"""Reading flown missions back for graph tests: positions on a common time grid."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from qf_analysis.data import RunData
from qf_analysis.loading import load_run

GRID_STEP = 0.1  # [s] common time grid for comparing quadcopters


def run(bag: Path) -> RunData:
    return load_run(bag)


def mission_time(data: RunData, formation: int, t: np.ndarray) -> np.ndarray:
    """Bag time [s] to the formation's mission time [s]."""
    return t - data.clocks[formation].offset


def positions_on_grid(data: RunData, agents: list[int], t: np.ndarray) -> np.ndarray:
    """(len(t), len(agents), 3) odometry positions interpolated at bag times ``t``."""
    out = np.empty((len(t), len(agents), 3))
    for k, agent in enumerate(agents):
        odom = data.quads[agent].odom
        for axis in range(3):
            out[:, k, axis] = np.interp(t, odom.t, odom.position[:, axis])
    return out


def flight_grid(data: RunData, formation: int, start: float, end: float) -> np.ndarray:
    """Bag times covering mission times [start, end) of ``formation``."""
    offset = data.clocks[formation].offset
    return np.arange(start + offset, end + offset, GRID_STEP)


def norm(v: np.ndarray) -> np.ndarray:
    return np.asarray(np.linalg.norm(v, axis=-1))
