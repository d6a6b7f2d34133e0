"""State, control and output vectors of the paper's quadcopter model: named indices.

Conventions
-----------
* World frame E is ENU with z up; positions in m, velocities in m/s.
* Euler angles in rad: yaw ψ about z, pitch θ about y, roll φ about x; rates in
  rad/s.
* State vector, in the paper's order (Section 3.1)::

      x_q = [x, ẋ, y, ẏ, z, ż, ψ, ψ̇, θ, θ̇, φ, φ̇]

* Control vector, eq. (3)::

      Υ = [u − m g, τ_ψ, τ_θ, τ_φ]

  ``u − m g`` is the thrust deviation from hover in N; ``τ_ψ, τ_θ, τ_φ`` are
  the angular accelerations of eq. (2) (ψ̈ = τ_ψ, θ̈ = τ_θ, φ̈ = τ_φ) in rad/s².
* Outputs: the tracked performance outputs ``y_q = [x, y, z, ψ]`` (C_q of
  eq. 5) and the paper's six-component output vector ``[x, y, z, ψ, θ, φ]``.

Pure numerics: no rclpy here.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

import numpy as np

from qf_core.checks import FloatArray

# State indices.
X: Final = 0            #: x [m; world]
X_DOT: Final = 1        #: ẋ [m/s; world]
Y: Final = 2            #: y [m; world]
Y_DOT: Final = 3        #: ẏ [m/s; world]
Z: Final = 4            #: z [m; world, up]
Z_DOT: Final = 5        #: ż [m/s; world, up]
PSI: Final = 6          #: yaw ψ [rad]
PSI_DOT: Final = 7      #: ψ̇ [rad/s]
THETA: Final = 8        #: pitch θ [rad]
THETA_DOT: Final = 9    #: θ̇ [rad/s]
PHI: Final = 10         #: roll φ [rad]
PHI_DOT: Final = 11     #: φ̇ [rad/s]

# Control indices.
THRUST: Final = 0       #: u − m g [N]
TAU_PSI: Final = 1      #: τ_ψ [rad/s²]
TAU_THETA: Final = 2    #: τ_θ [rad/s²]
TAU_PHI: Final = 3      #: τ_φ [rad/s²]

N_STATES: Final = 12
N_CONTROLS: Final = 4

#: Indices of the position [x, y, z] [m; world ENU] in the state vector.
POSITION_INDICES: Final[tuple[int, ...]] = (X, Y, Z)
#: Indices of the tracked outputs [x, y, z, ψ] in the state vector.
TRACKED_OUTPUT_INDICES: Final[tuple[int, ...]] = (X, Y, Z, PSI)
#: Indices of the paper's outputs [x, y, z, ψ, θ, φ] in the state vector.
MEASURED_OUTPUT_INDICES: Final[tuple[int, ...]] = (X, Y, Z, PSI, THETA, PHI)


def hover_state(position: Sequence[float] = (0.0, 0.0, 0.0), yaw: float = 0.0) -> FloatArray:
    """x_q of a vehicle at rest and level at ``position`` with yaw ``yaw``.

    ``[x, 0, y, 0, z, 0, ψ, 0, 0, 0, 0, 0]``: an equilibrium of eq. (2) under
    hover thrust (Υ = 0), one of the points the hover linearisation holds at.

    :param position: [x, y, z] [m; world ENU].
    :param yaw: ψ [rad].
    :return: x_q [m, m/s, rad, rad/s; world ENU].
    """
    state = np.zeros(N_STATES)
    state[list(POSITION_INDICES)] = position
    state[PSI] = yaw
    return state


def tracked_output_matrix() -> FloatArray:
    """C_q selecting the tracked performance outputs [x, y, z, ψ] (4×12)."""
    return _selection_matrix(TRACKED_OUTPUT_INDICES)


def measured_output_matrix() -> FloatArray:
    """Output matrix of the paper's six outputs [x, y, z, ψ, θ, φ] (6×12).

    Not usable as C_q of the LQR PI design: six tracked outputs exceed the four
    inputs (``p_q ≤ m_q`` in Section 3.2), although the 18×16 matrix of the
    rank test eq. (20) also has rank 16 with it.
    """
    return _selection_matrix(MEASURED_OUTPUT_INDICES)


def _selection_matrix(indices: tuple[int, ...]) -> FloatArray:
    matrix = np.zeros((len(indices), N_STATES))
    for row, index in enumerate(indices):
        matrix[row, index] = 1.0
    return matrix
