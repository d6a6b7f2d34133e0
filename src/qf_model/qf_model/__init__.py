"""The paper's quadcopter model, shared by the agent (design model) and the simulator.

Nonlinear model eq. (2) with actuator limits, its hover linearisation eq. (5),
the parameters of one vehicle and the named indices of the state, control and
output vectors.  Pure numerics: no rclpy in this package.
"""

from .dynamics import (
    StateSpaceMatrices,
    linear_derivative,
    linear_model,
    nonlinear_derivative,
    saturate_control,
)
from .parameters import PlantParameterError, QuadcopterParameters
from .state import (
    MEASURED_OUTPUT_INDICES,
    N_CONTROLS,
    N_STATES,
    PHI,
    PHI_DOT,
    POSITION_INDICES,
    PSI,
    PSI_DOT,
    TAU_PHI,
    TAU_PSI,
    TAU_THETA,
    THETA,
    THETA_DOT,
    THRUST,
    TRACKED_OUTPUT_INDICES,
    X_DOT,
    Y_DOT,
    Z_DOT,
    X,
    Y,
    Z,
    measured_output_matrix,
    tracked_output_matrix,
)

__all__ = [
    'MEASURED_OUTPUT_INDICES',
    'N_CONTROLS',
    'N_STATES',
    'PHI',
    'PHI_DOT',
    'POSITION_INDICES',
    'PSI',
    'PSI_DOT',
    'TAU_PHI',
    'TAU_PSI',
    'TAU_THETA',
    'THETA',
    'THETA_DOT',
    'THRUST',
    'TRACKED_OUTPUT_INDICES',
    'X',
    'X_DOT',
    'Y',
    'Y_DOT',
    'Z',
    'Z_DOT',
    'PlantParameterError',
    'QuadcopterParameters',
    'StateSpaceMatrices',
    'linear_derivative',
    'linear_model',
    'nonlinear_derivative',
    'measured_output_matrix',
    'saturate_control',
    'tracked_output_matrix',
]
