"""LQR PI control of one quadcopter: model following and servomechanism (eqs. 6-20).

Pure numerics: no rclpy here.

One design and one controller serve both schemes of the paper:

* **model following** (formation 2): the command r drives a reference model
  (eq. 4, :meth:`ReferenceModel.from_poles`) whose output y_r the plant follows;
* **servomechanism** (formation 1): the same law with the pass-through model
  (:meth:`ReferenceModel.passthrough`: A_r, B_r, C_r null, D_r = I), so
  ``y_r = r`` and the plant follows the command directly.

Design (:func:`design_lqr_pi`).  With ``A = blkdiag(A_q, A_r)``,
``B = [B_q; 0]``, ``C = [C_q, −C_r]``, ``D = D_q``, the augmented system of
eq. (11) in ``X̃ = [e_y; x_q; x_r]`` is::

    Ã = [[0, C], [0, A]],     B̃ = [[D], [B]]

and for the differentiated system ``ẇ = Ã w + B̃ v`` (eq. 13, ``w = dX̃/dt``,
``v = dΥ/dt``) the gain ``K = R⁻¹ B̃ᵀ P`` minimises (eqs. 14-16)::

    J = ∫₀^∞ (wᵀ Q w + vᵀ R v) dt,    Ãᵀ P + P Ã + Q − P B̃ R⁻¹ B̃ᵀ P = 0

so ``q_integral`` weighs the tracking error Δy = ė_y, ``q_plant`` the plant
state rates ẋ_q, ``q_reference`` the reference-model rates ẋ_r, and
``r_control`` the control rates Υ̇.  ``K = [K_I, K_xq, K_xr]`` (eq. 17) and the
control law (eq. 19, :class:`LqrPiController`) is::

    ė_y = y_q − y_r,     Υ = −K_I e_y − K_xq x_q − K_xr x_r
                           = K_I ∫ (y_r − y_q) dt − K_xq x_q − K_xr x_r

Actuator limits and anti-windup (not in the paper, :class:`LqrPiController` with
``limits``).  The paper's law assumes unlimited actuators.  Given the bounds
``Υ_min ≤ Υ ≤ Υ_max`` of the vehicle (``qf_model.control_bounds``), the law sends::

    Υ_v = −K_I e_y − K_xq x_q − K_xr x_r,     Υ = clip(Υ_v, Υ_min, Υ_max)

and integrates conditionally, in the control coordinates of the integrator.  The
increment of e_y over the hold, ``Δe = y_q nT − ∫ y_r dt``, moves the control by
``ΔΥ_I = −K_I Δe``; on each channel i where Υ_v is at or beyond a bound and ΔΥ_I,i
points further out (``Υ_v,i ≥ Υ_max,i`` and ``ΔΥ_I,i > 0``, or ``Υ_v,i ≤ Υ_min,i``
and ``ΔΥ_I,i < 0``) that part is dropped::

    ΔΥ'_I,i = 0 on those channels, ΔΥ_I,i elsewhere,     e_y ← e_y − K_I⁺ ΔΥ'_I

(K_I⁺ = K_I⁻¹ for the square quadcopter design).  Integration towards the inside
goes on, so the law leaves the bound as soon as the error changes sign, and the
other channels integrate exactly as before.  The rate form of the design (eq. 13,
R weighs Υ̇) is kept: the guard only removes the part of Υ̇ that the integrator would
spend against a bound.  Where no bound is reached the law is the paper's, bit for
bit (the guard does not touch e_y then).

Command feed-forward (not in the paper, ``feedforward`` = (M_x, M_u)).  The paper's law
sees only the command r, so a slot moving at speed v is followed with a steady lag
(the PI loop needs an error to move).  With feed-forward the reference generator
(:class:`~.reference_model.ReferenceGenerator`) gives ``Y = [y_r; ẏ_r; ÿ_r]`` from
the command r and its rates ṙ, r̈ (the virtual leader's velocity and acceleration),
the design model's inversion (``qf_model.reference_state_matrices``) gives the
reference state and input ``x_ref = M_x Y``, ``u_ref = M_u Y`` with
``ẋ_ref = A_q x_ref + B_q u_ref``, and the same gains act on the deviation::

    Υ = u_ref − K_I e_y − K_xq (x_q − x_ref),     ė_y = y_q − y_r

so ``δx = x_q − x_ref`` obeys the design's closed loop and goes to zero on a moving
slot.  For model following the rates enter the reference model, not the plant
loop: the model follows the command as ``ẋ_r = A_r (x_r − x_c) + ẋ_c``
(x_c = [r, ṙ] per output), whose error obeys ``ė = A_r e`` with the critically
damped poles, so a step of r (the join, ṙ = r̈ = 0) keeps 0 % overshoot and a ramp
is followed without lag; x_r is then a reference trajectory and ``K_xr x_r`` is not
used (x_ref carries it).  The servomechanism is the same law with the pass-through
generator (y_r = r).  A bumpless (re)start sets e_y so that Υ = 0 with the reference
at rest where it starts.  Without feed-forward the law is the paper's, unchanged.

Units: x_q as in :mod:`qf_model` ([x, ẋ, y, ẏ, z, ż, ψ, ψ̇, θ, θ̇,
φ, φ̇] in m, m/s, rad, rad/s; world ENU), y_q = y_r = r = [x, y, z, ψ]
[m, m, m, rad], e_y in [m·s, m·s, m·s, rad·s], Υ = [u − m g [N], τ_ψ, τ_θ,
τ_φ [rad/s²]].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final, NamedTuple

import numpy as np
import scipy.linalg  # type: ignore[import-untyped]
from numpy.typing import ArrayLike, NDArray

from qf_core.checks import finite_vector
from qf_core.vocabulary import Scheme

from .reference_model import (
    ControlDesignError,
    ControllerInputError,
    ReferenceGenerator,
    ReferenceModel,
    ReferenceModelError,
    ZeroOrderHold,
    check_hurwitz,
)

__all__ = [
    'DEFAULT_CONTROL_PERIOD',
    'DEFAULT_Q_INTEGRAL',
    'DEFAULT_Q_PLANT',
    'DEFAULT_Q_REFERENCE',
    'DEFAULT_REFERENCE_POLES',
    'DEFAULT_R_CONTROL',
    'ControlDesignError',
    'ControllerInputError',
    'DesignReport',
    'LawLayout',
    'LqrPiController',
    'LqrPiGains',
    'PlantMatrices',
    'ReferenceModelError',
    'augmented_system',
    'check_controllability',
    'check_design',
    'check_plant_matrices',
    'check_reference_model',
    'check_servo_rank_condition',
    'check_weights',
    'design_lqr_pi',
    'make_controller',
    'reference_model_for',
]

FloatArray = NDArray[np.float64]

#: (A_q, B_q, C_q, D_q) of eq. (5); ``qf_model.StateSpaceMatrices`` fits.
PlantMatrices = Sequence[ArrayLike]

# -- default weights --------------------------------------------------------------
#
# Shared by both schemes, so that the schemes differ only by the reference model
# as in the paper's comparison (K_I and K_xq come out identical; model following
# adds K_xr).  Q weighs w = d/dt [e_y; x_q; x_r] and R weighs dΥ/dt (eqs. 13-14).
# Chosen on the hover model of the 2 kg and 3 kg vehicles for a 100 Hz control
# rate, and checked on the nonlinear plant (test/unit/test_lqr_pi.py):
#
# * servo closed-loop poles: slowest real part -1.06 1/s (x, y), fastest
#   |s| = 2.3 1/s, far below the 100 Hz rate;
# * 10 m horizontal step: peak pitch/roll 0.39 rad (servo), 0.26 rad (model
#   following); 10 m in x and y with 5 m down at once: 0.46 rad (servo);
# * 5 m vertical step: thrust stays inside 0.45 m g ... 1.6 m g.

#: Diagonal of Q on the tracking-error rates Δy = ė_y for [x, y, z, ψ]
#: [1/m², 1/m², 1/m², 1/rad²].
DEFAULT_Q_INTEGRAL: Final[tuple[float, ...]] = (1.0, 1.0, 2.0, 2.0)
#: Diagonal of Q on ẋ_q, listed against the state [x, ẋ, y, ẏ, z, ż, ψ, ψ̇, θ, θ̇, φ, φ̇]
#: whose rate it weighs: 1 on the velocities ẋ, ẏ, ż and ψ̇ [s²/m², s²/rad²], 0.5 on the
#: horizontal accelerations ẍ = −g θ, ÿ = g φ [s⁴/m²], 2 on the tilt rates θ̇, φ̇ [s²/rad²].
DEFAULT_Q_PLANT: Final[tuple[float, ...]] = (
    1.0, 0.5, 1.0, 0.5, 1.0, 0.0, 1.0, 0.0, 2.0, 0.0, 2.0, 0.0)
#: Diagonal of Q on ẋ_r (a scalar is broadcast to every reference state).
#: x_r is not controllable, so this changes the cost only, never the gain.
DEFAULT_Q_REFERENCE: Final[float] = 0.0
#: Diagonal of R on the control rates Υ̇ = [u̇ [N/s], τ̇_ψ, τ̇_θ, τ̇_φ [rad/s³]].
DEFAULT_R_CONTROL: Final[tuple[float, ...]] = (0.01, 0.1, 0.5, 0.5)
#: Reference-model pole pair per tracked output [1/s]: critically damped (no
#: overshoot) and slower than every servo closed-loop pole (real part −1.06 1/s
#: or less), so model following is smoother and cheaper than the servomechanism.
DEFAULT_REFERENCE_POLES: Final[tuple[float, float]] = (-0.8, -0.8)
#: Control period T [s] of :class:`LqrPiController` when none is given: 100 Hz, the rate
#: the default weights were chosen for.
DEFAULT_CONTROL_PERIOD: Final[float] = 0.01


# -- checks -----------------------------------------------------------------------

def _matrix(value: ArrayLike, name: str) -> FloatArray:
    matrix = np.array(value, dtype=float)
    if matrix.ndim != 2:
        raise ControlDesignError(
            f'{name}: expected a 2-D matrix but found {matrix.ndim} dimensions')
    if not np.all(np.isfinite(matrix)):
        raise ControlDesignError(f'{name} must be finite')
    return matrix


def _check_shape(matrix: FloatArray, shape: tuple[int, int], name: str) -> None:
    if matrix.shape != shape:
        raise ControlDesignError(f'{name}: expected {shape} but found {matrix.shape}')


def check_plant_matrices(
        plant: PlantMatrices) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Normalise (A_q, B_q, C_q, D_q) to float matrices and check their shapes.

    :return: A_q (n_q, n_q), B_q (n_q, m_q), C_q (p_q, n_q), D_q (p_q, m_q).

    :raises ControlDesignError: If there are not four matrices, a shape is inconsistent ("expected
        ... but found ..."), an entry is not finite, or ``p_q > m_q``.
    """
    if len(plant) != 4:
        raise ControlDesignError(
            f'plant: expected (A_q, B_q, C_q, D_q) but found {len(plant)} matrices')
    a, b, c, d = (_matrix(value, name) for value, name in zip(plant, ('A_q', 'B_q', 'C_q', 'D_q')))
    n = a.shape[0]
    _check_shape(a, (n, n), 'A_q')
    m = b.shape[1]
    _check_shape(b, (n, m), 'B_q')
    p = c.shape[0]
    _check_shape(c, (p, n), 'C_q')
    _check_shape(d, (p, m), 'D_q')
    if p > m:
        raise ControlDesignError(
            f'the plant tracks {p} outputs with {m} inputs; LQR PI needs p_q <= m_q')
    return a, b, c, d


def _weight_vector(value: ArrayLike, length: int, name: str) -> FloatArray:
    vector = np.array(value, dtype=float)
    if vector.ndim == 0:
        vector = np.full(length, float(vector))
    if vector.shape != (length,):
        raise ControlDesignError(f'{name}: expected {length} weights but found {vector.size}')
    return vector


def check_weights(q_integral: ArrayLike, q_plant: ArrayLike, q_reference: ArrayLike,
                  r_control: ArrayLike, *, n_outputs: int, n_plant_states: int,
                  n_reference_states: int, n_inputs: int) -> tuple[FloatArray, FloatArray]:
    """Build Q = diag(q_integral, q_plant, q_reference) and R = diag(r_control) and check them.

    A scalar weight is broadcast to the expected length.

    :return: Q, shape (p + n_q + n_r,)², positive semidefinite, and R, shape (m, m), positive
        definite.

    :raises ControlDesignError: "expected N weights but found M" on a wrong length; a NaN, infinite
        or negative Q weight (Q not positive semidefinite); a NaN, infinite, zero or negative R
        weight (R not positive definite).
    """
    parts = [
        _weight_vector(q_integral, n_outputs, 'q_integral'),
        _weight_vector(q_plant, n_plant_states, 'q_plant'),
        _weight_vector(q_reference, n_reference_states, 'q_reference'),
    ]
    for name, part in zip(('q_integral', 'q_plant', 'q_reference'), parts):
        bad = [(i, float(w)) for i, w in enumerate(part) if not np.isfinite(w) or w < 0.0]
        if bad:
            raise ControlDesignError(
                f'Q must be positive semidefinite: {name} needs finite weights >= 0 '
                f'but found (index, weight) {bad}')
    r = _weight_vector(r_control, n_inputs, 'r_control')
    bad = [(i, float(w)) for i, w in enumerate(r) if not np.isfinite(w) or w <= 0.0]
    if bad:
        raise ControlDesignError(
            f'R must be positive definite: r_control needs finite weights > 0 '
            f'but found (index, weight) {bad}')
    return np.diag(np.concatenate(parts)), np.diag(r)


def check_controllability(a_q: ArrayLike, b_q: ArrayLike) -> int:
    """Check that (A_q, B_q) is controllable.

    ``rank P = n_q`` with ``P = [B_q, A_q B_q, …, A_q^{n_q−1} B_q]`` (Section 3.2).

    :return: The rank of P (= n_q).

    :raises ControlDesignError: If the rank is below n_q; the message gives rank and n_q.
    """
    return _controllability_rank(_matrix(a_q, 'A_q'), _matrix(b_q, 'B_q'))


def _controllability_rank(a: FloatArray, b: FloatArray) -> int:
    """:func:`check_controllability` of matrices already checked."""
    n = a.shape[0]
    blocks = [b]
    for _ in range(n - 1):
        blocks.append(a @ blocks[-1])
    rank = int(np.linalg.matrix_rank(np.hstack(blocks)))
    if rank < n:
        raise ControlDesignError(
            f'(A_q, B_q) is not controllable: the controllability matrix has rank {rank} '
            f'but n_q = {n}')
    return rank


def check_servo_rank_condition(a_q: ArrayLike, b_q: ArrayLike, c_q: ArrayLike,
                               d_q: ArrayLike) -> int:
    """Check the servomechanism rank condition, eq. (20).

    ``rank [[A_q, B_q], [C_q, D_q]] = n_q + m_q``: no transmission zero at
    s = 0, so the integrators of e_y together with the plant are controllable.
    It holds for both schemes (the model-following augmented system adds only
    the stable, uncontrollable x_r).

    :return: The rank found (= n_q + m_q).

    :raises ControlDesignError: If the rank is below n_q + m_q; the message gives both.
    """
    return _servo_rank(*check_plant_matrices((a_q, b_q, c_q, d_q)))


def _servo_rank(a: FloatArray, b: FloatArray, c: FloatArray, d: FloatArray) -> int:
    """:func:`check_servo_rank_condition` of matrices already checked."""
    required = a.shape[0] + b.shape[1]
    rank = int(np.linalg.matrix_rank(np.block([[a, b], [c, d]])))
    if rank != required:
        raise ControlDesignError(
            f'servomechanism rank condition (eq. 20) fails: '
            f'rank [[A_q, B_q], [C_q, D_q]] = {rank} but n_q + m_q = {required}')
    return rank


def check_reference_model(reference_model: ReferenceModel,
                          n_outputs: int) -> NDArray[np.complex128]:
    """Check that the reference model is Hurwitz and has one output per tracked output.

    :return: Eigenvalues of A_r [1/s] (empty for the servomechanism).

    :raises ReferenceModelError: If the output count differs from p_q or A_r is not Hurwitz (the
        eigenvalues are in the message).
    """
    if reference_model.n_outputs != n_outputs:
        raise ReferenceModelError(
            f'reference model: expected {n_outputs} outputs but found {reference_model.n_outputs}')
    eigenvalues = reference_model.eigenvalues
    check_hurwitz(eigenvalues)
    return eigenvalues


@dataclass(frozen=True, eq=False)
class DesignReport:
    """Outcome of :func:`check_design`, for the node to log at start."""

    n_plant_states: int             #: n_q
    n_inputs: int                   #: m_q
    n_outputs: int                  #: p_q
    n_reference_states: int         #: n_r
    controllability_rank: int       #: rank of [B_q, A_q B_q, …]
    servo_rank: int                 #: rank of [[A_q, B_q], [C_q, D_q]] (eq. 20)
    reference_eigenvalues: NDArray[np.complex128]  #: eigenvalues of A_r [1/s]

    def summary(self) -> str:
        """One line stating each check and its figures."""
        eigenvalues = ('none (servomechanism, y_r = r)' if self.reference_eigenvalues.size == 0
                       else np.array2string(self.reference_eigenvalues, precision=3,
                                            max_line_width=1_000_000))
        return (f'controllable: rank {self.controllability_rank} = n_q {self.n_plant_states}; '
                f'eq. 20 rank {self.servo_rank} = n_q + m_q '
                f'{self.n_plant_states + self.n_inputs}; '
                f'p_q {self.n_outputs} <= m_q {self.n_inputs}; reference model Hurwitz, '
                f'n_r {self.n_reference_states}, eigenvalues {eigenvalues}; Q >= 0, R > 0')


def check_design(plant: PlantMatrices, reference_model: ReferenceModel, q_integral: ArrayLike,
                 q_plant: ArrayLike, q_reference: ArrayLike,
                 r_control: ArrayLike) -> tuple[DesignReport, FloatArray, FloatArray]:
    """Run every check :func:`design_lqr_pi` needs, in order, and report.

    Order: plant shapes; weights (Q ⪰ 0, R ≻ 0, lengths); controllability of
    (A_q, B_q); rank condition eq. (20); reference model Hurwitz with p_q
    outputs.

    :return: (DesignReport, Q, R).

    :raises ControlDesignError: At the first failing check, with what was expected and what was
        found.
    """
    return _check_design(check_plant_matrices(plant), reference_model, q_integral, q_plant,
                         q_reference, r_control)


def _check_design(plant: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
                  reference_model: ReferenceModel, q_integral: ArrayLike, q_plant: ArrayLike,
                  q_reference: ArrayLike,
                  r_control: ArrayLike) -> tuple[DesignReport, FloatArray, FloatArray]:
    """:func:`check_design` of plant matrices already checked (:func:`check_plant_matrices`)."""
    a, b, c, d = plant
    n_q, m_q, p_q = a.shape[0], b.shape[1], c.shape[0]
    q, r = check_weights(q_integral, q_plant, q_reference, r_control, n_outputs=p_q,
                         n_plant_states=n_q, n_reference_states=reference_model.n_states,
                         n_inputs=m_q)
    controllability_rank = _controllability_rank(a, b)
    servo_rank = _servo_rank(a, b, c, d)
    eigenvalues = check_reference_model(reference_model, p_q)
    report = DesignReport(n_q, m_q, p_q, reference_model.n_states, controllability_rank,
                          servo_rank, eigenvalues)
    return report, q, r


def augmented_system(plant: PlantMatrices,
                     reference_model: ReferenceModel) -> tuple[FloatArray, FloatArray]:
    """Ã and B̃ of eq. (11) in the state X̃ = [e_y; x_q; x_r].

    ::

        A = [[A_q, 0], [0, A_r]],   B = [[B_q], [0]],   C = [C_q, −C_r],   D = D_q
        Ã = [[0_{p×p}, C], [0, A]],   B̃ = [[D], [B]]

    :return: Ã, shape (p + n_q + n_r,)², and B̃, shape (p + n_q + n_r, m).
    :raises ControlDesignError: On malformed plant matrices, or a reference model whose output
        count is not p (:class:`ReferenceModelError`).
    """
    matrices = check_plant_matrices(plant)
    p = matrices[2].shape[0]
    if reference_model.n_outputs != p:
        raise ReferenceModelError(
            f'reference model: expected {p} outputs but found {reference_model.n_outputs}')
    return _augmented(matrices, reference_model)


def _augmented(plant: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
               reference_model: ReferenceModel) -> tuple[FloatArray, FloatArray]:
    """:func:`augmented_system` of a plant and reference model already checked."""
    a_q, b_q, c_q, d_q = plant
    n_q, m_q, p = a_q.shape[0], b_q.shape[1], c_q.shape[0]
    n_r = reference_model.n_states
    size = p + n_q + n_r
    a_tilde = np.zeros((size, size))
    a_tilde[:p, p:p + n_q] = c_q
    a_tilde[:p, p + n_q:] = -reference_model.C_r
    a_tilde[p:p + n_q, p:p + n_q] = a_q
    a_tilde[p + n_q:, p + n_q:] = reference_model.A_r
    b_tilde = np.zeros((size, m_q))
    b_tilde[:p] = d_q
    b_tilde[p:p + n_q] = b_q
    return a_tilde, b_tilde


# -- design -----------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class LqrPiGains:
    """Result of :func:`design_lqr_pi`: the gain of eq. (17) and what it was designed for."""

    K: FloatArray          #: full gain [K_I, K_xq, K_xr], shape (m, p + n_q + n_r)
    K_I: FloatArray        #: K_I^e on e_y, shape (m, p)
    K_xq: FloatArray       #: K_p^{x_q} on x_q, shape (m, n_q)
    K_xr: FloatArray       #: K_p^{x_r} on x_r, shape (m, n_r)
    P: FloatArray          #: stabilising ARE solution (eq. 15)
    closed_loop_eigenvalues: NDArray[np.complex128]  #: eig(Ã − B̃ K) [1/s]
    A_tilde: FloatArray    #: Ã of eq. (11)
    B_tilde: FloatArray    #: B̃ of eq. (11)
    Q: FloatArray          #: state weight used
    R: FloatArray          #: control weight used
    plant: tuple[FloatArray, FloatArray, FloatArray, FloatArray]  #: (A_q, B_q, C_q, D_q)
    reference_model: ReferenceModel
    report: DesignReport

    @property
    def scheme(self) -> Scheme:
        """'servo' for the pass-through reference model, else 'model_following'."""
        return Scheme.SERVO if self.reference_model.is_passthrough else Scheme.MODEL_FOLLOWING


def design_lqr_pi(plant: PlantMatrices, reference_model: ReferenceModel, q_integral: ArrayLike,
                  q_plant: ArrayLike, q_reference: ArrayLike, r_control: ArrayLike) -> LqrPiGains:
    """Design the LQR PI gain K = [K_I, K_xq, K_xr] (eqs. 11-17).

    Builds Ã, B̃ (:func:`augmented_system`), solves the ARE (eq. 15)
    ``Ãᵀ P + P Ã + Q − P B̃ R⁻¹ B̃ᵀ P = 0`` with :func:`scipy.linalg.solve_continuous_are`
    (what :func:`control.lqr` does without slycot; python-control itself costs an
    agent process 100 MB and a second of start-up, so it is left to the tests) and
    returns ``K = R⁻¹ B̃ᵀ P`` (eq. 16) split as in eq. (17), with the closed-loop
    eigenvalues ``eig(Ã − B̃ K)``.  With
    ``ReferenceModel.passthrough`` this is the servomechanism design (K_xr
    empty); otherwise the model-following design.

    :param plant: Plant of eq. (5), e.g. ``qf_model.linear_model(params)``.
    :param reference_model: Eq. (4); its output count must equal p_q.
    :param q_integral: Diagonal of Q on the tracking-error rates Δy = ė_y. (shape (p_q,))
    :param q_plant: Diagonal of Q on the plant-state rates ẋ_q. (shape (n_q,))
    :param q_reference: Diagonal of Q on ẋ_r; it cannot change K (x_r is uncontrollable). (shape
        (n_r,) or scalar)
    :param r_control: Diagonal of R on the control rates Υ̇. (shape (m_q,))
    :return: LqrPiGains
    :raises ControlDesignError: Refused before solving if :func:`check_design` fails, or if the ARE
        has no stabilising solution.
    """
    return _design(check_plant_matrices(plant), reference_model, q_integral, q_plant,
                   q_reference, r_control)


def _design(plant: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
            reference_model: ReferenceModel, q_integral: ArrayLike, q_plant: ArrayLike,
            q_reference: ArrayLike, r_control: ArrayLike) -> LqrPiGains:
    """:func:`design_lqr_pi` of plant matrices already checked: each check runs once."""
    report, q, r = _check_design(plant, reference_model, q_integral, q_plant, q_reference,
                                 r_control)
    a_q, b_q, c_q, d_q = plant
    a_tilde, b_tilde = _augmented(plant, reference_model)
    try:
        p_matrix = scipy.linalg.solve_continuous_are(a_tilde, b_tilde, q, r)
        k = np.linalg.solve(r, b_tilde.T @ p_matrix)
        closed_loop = np.linalg.eigvals(a_tilde - b_tilde @ k)
    except (ValueError, np.linalg.LinAlgError) as error:
        raise ControlDesignError(
            f'the Riccati equation (eq. 15) has no stabilising solution: {error}') from error
    k = np.asarray(k, dtype=float)
    eigenvalues = np.asarray(closed_loop, dtype=complex)
    if not np.all(eigenvalues.real < 0.0):
        raise ControlDesignError(
            'the LQR closed loop is not stable: eigenvalues '
            f'{np.array2string(eigenvalues, precision=4)}')
    p_out, n_q = c_q.shape[0], a_q.shape[0]
    return LqrPiGains(
        K=k, K_I=k[:, :p_out], K_xq=k[:, p_out:p_out + n_q], K_xr=k[:, p_out + n_q:],
        P=np.asarray(p_matrix, dtype=float), closed_loop_eigenvalues=eigenvalues,
        A_tilde=a_tilde, B_tilde=b_tilde, Q=q, R=r, plant=(a_q, b_q, c_q, d_q),
        reference_model=reference_model, report=report)


# -- controller -------------------------------------------------------------------

def _feedforward_matrices(feedforward: tuple[ArrayLike, ArrayLike], n_q: int, m_q: int,
                          p: int) -> tuple[FloatArray, FloatArray]:
    """Check (M_x, M_u) of the reference-state feed-forward: shapes (n_q, 3p), (m_q, 3p)."""
    if len(feedforward) != 2:
        raise ControllerInputError(
            f'feedforward: expected (M_x, M_u) but found {len(feedforward)} matrices')
    m_x, m_u = (np.asarray(m, dtype=float) for m in feedforward)
    for matrix, shape, name in ((m_x, (n_q, 3 * p), 'M_x'), (m_u, (m_q, 3 * p), 'M_u')):
        if matrix.shape != shape or not np.all(np.isfinite(matrix)):
            raise ControllerInputError(
                f'feedforward {name}: expected finite {shape} but found {matrix.shape}')
    return m_x, m_u


_FLOAT64: Final = np.dtype(np.float64)


def _finite(value: ArrayLike, length: int, name: str) -> FloatArray:
    """``value`` as a finite float vector of shape (length,), else :class:`ControllerInputError`.

    A float64 array of that shape is returned as it is once the sum of its entries is
    finite (finite entries have a finite sum; an overflow goes on to the full check,
    which then passes): one sum per vector rather than numpy's shape, cast and isfinite
    calls on each period.  Anything else goes through
    :func:`qf_core.checks.finite_vector` and its message.
    """
    if (isinstance(value, np.ndarray) and value.dtype is _FLOAT64 and value.shape == (length,)
            and math.isfinite(sum(value.tolist()))):
        return value
    return finite_vector(value, length, name, ControllerInputError)


class LawLayout(NamedTuple):
    """Where the parts of ``z = [e_y; x_r; x_q; u]`` and of ``S z`` are (:class:`LqrPiController`).

    :param control: rows of Υ_v (before the limits) in S z.
    :param state_rows: rows of the law's next state [e_y'; x_r'] in S z.
    :param state: columns of the law's state [e_y; x_r] in z.
    :param plant: columns of x_q in z.
    :param inputs: columns of the held input u (the command r, with feed-forward
        ``[r; ṙ; r̈]``) in z.
    """

    control: slice
    state_rows: slice
    state: slice
    plant: slice
    inputs: slice


class LqrPiController:
    """LQR PI control law of eq. (19), for both schemes.

    State: the integrated tracking error e_y (eq. 10, ``ė_y = y_q − y_r``)
    and the reference-model state x_r (eq. 4).  The controller runs at a fixed
    period T; each :meth:`update` returns::

        Υ = −K_I e_y − K_xq x_q − K_xr x_r

    from the values at the start of the period, then advances over T (or
    whole multiples of it, after a late period) with Υ and r held: x_r
    exactly (:class:`ZeroOrderHold`, computed once here) and
    ``e_y ← e_y + y_q T − ∫ y_r dt`` (y_q held, ∫ y_r exact).  The
    servomechanism is this same class with ``ReferenceModel.passthrough``
    (no x_r, ``y_r = r``).  Without ``limits`` Υ is not saturated here (the
    plant's actuator limits apply); with them Υ is clipped to the limits and
    e_y is integrated conditionally (anti-windup, module docstring).

    One product per period.  Everything the law computes in a period is linear in
    ``z = [e_y; x_r; x_q; u]`` (u = r for the paper's law, ``[r; ṙ; r̈]`` with
    feed-forward, held over the period), so for n periods held (n T = T_n) it is one
    matrix S_n, built once per design and n (:meth:`_law_map`)::

        [Υ_v; y_r; C_q x_q; e_y'; x_r'] = S_n z,

        S_n = [[F_e,  F_r,   F_x,     F_u ],      Υ_v = Υ before the limits
               [0,    C_y,   0,       D_y ],      y_r at the start of the period
               [0,    0,     C_q,     0   ],
               [I,   −Ψ_x,   T_n C_q, −Ψ_u],      e_y + y_q T_n − ∫ y_r dt  (D_q = 0)
               [0,    Φ,     0,       Γ   ]]      x_r(t + T_n)

    with the hold (Φ, Γ, Ψ_x, Ψ_u) of :class:`ZeroOrderHold` over T_n and, for the
    paper's law, ``F_e = −K_I``, ``F_r = −K_xr``, ``F_x = −K_xq``, ``F_u = 0``,
    ``C_y = C_r``, ``D_y = D_r``; with feed-forward ``L = M_u + K_xq M_x``,
    ``F_r = L C_g``, ``F_u = L D_g``, ``C_y, D_y`` the y_r rows of C_g, D_g (module
    docstring).  A plant with feedthrough (D_q ≠ 0) adds ``T_n D_q Υ`` to e_y' after the
    limits.  The state (e_y, x_r) lives in z between periods; inputs are checked once
    per period by one sum (:func:`_finite`).

    :param gains: From :func:`design_lqr_pi`.
    :param period: Control period T [s], > 0 (0.01 s at 100 Hz).
    :param limits: (Υ_min, Υ_max), shape (m_q,) each, Υ_min < Υ_max, in the units of Υ
        (``qf_model.control_bounds(params)``); None for the paper's unlimited law.
    :raises ControllerInputError: If ``period`` is not finite and > 0, or the limits are malformed.
    """

    def __init__(self, gains: LqrPiGains, period: float = DEFAULT_CONTROL_PERIOD,
                 limits: tuple[ArrayLike, ArrayLike] | None = None,
                 feedforward: tuple[ArrayLike, ArrayLike] | None = None) -> None:
        self._gains = gains
        m_q = gains.K_I.shape[0]
        self._limits: tuple[FloatArray, FloatArray] | None = None
        self._bounds: list[tuple[float, float]] | None = None  # (Υ_min,i, Υ_max,i) per channel
        if limits is not None:
            lower = finite_vector(limits[0], m_q, 'lower control limit', ControllerInputError)
            upper = finite_vector(limits[1], m_q, 'upper control limit', ControllerInputError)
            if not np.all(lower < upper):
                raise ControllerInputError(
                    f'control limits: expected lower < upper but found {lower.tolist()} '
                    f'and {upper.tolist()}')
            self._limits = (lower, upper)
            self._bounds = list(zip(lower.tolist(), upper.tolist()))
        self._k_i_inverse = np.linalg.pinv(gains.K_I)
        self._saturated: tuple[bool, ...] = (False,) * m_q
        a_q, _, c_q, d_q = gains.plant
        self._c_q = c_q
        self._d_q = d_q
        self._feedthrough = bool(np.any(d_q))
        self._n_q = a_q.shape[0]
        self._m = m_q
        self._model = gains.reference_model
        self._p = p = c_q.shape[0]
        self._feedforward: tuple[FloatArray, FloatArray] | None = None
        self._generator = self._model.generator(feedforward is not None)
        if feedforward is None:
            self._hold = self._model.discretise(period)
            self._held_model: ReferenceModel | ReferenceGenerator = self._model
        else:
            self._feedforward = _feedforward_matrices(feedforward, self._n_q, m_q, p)
            self._hold = self._generator.discretise(period)
            self._held_model = self._generator
        n_r, n_u = self._model.n_states, self._hold.gamma.shape[1]
        # z = [e_y; x_r; x_q; u] (class docstring)
        self._x_slice = slice(p + n_r, p + n_r + self._n_q)
        self._r_slice = slice(self._x_slice.stop, self._x_slice.stop + p)
        self._rates_slice = slice(self._r_slice.stop, self._x_slice.stop + n_u)
        self._z = np.zeros(self._x_slice.stop + n_u)
        self._state_rows = slice(m_q + 2 * p, m_q + 3 * p + n_r)  # e_y', x_r' in S_n z
        self._maps: dict[int, FloatArray] = {1: self._law_map(1)}
        self._y_r = np.zeros(p)
        self._y_q = np.zeros(p)
        self._initialised = False

    def _law_map(self, periods: int) -> FloatArray:
        """S_n of the class docstring for ``periods`` = n periods held (built once per n)."""
        return self._law_for(self._hold if periods == 1
                             else self._held_model.discretise(periods * self._hold.period))

    def _law_for(self, hold: ZeroOrderHold) -> FloatArray:
        """S of the class docstring for the hold ``hold`` (over T_n = ``hold.period``)."""
        gains, p, m = self._gains, self._p, self._m
        n_r = self._model.n_states
        e, r = slice(0, p), slice(p, p + n_r)
        x, u = self._x_slice, slice(self._r_slice.start, self._z.size)
        if self._feedforward is None:
            f_r = -gains.K_xr
            f_u = np.zeros((m, u.stop - u.start))
            c_y, d_y = self._model.C_r, self._model.D_r
        else:
            m_x, m_u = self._feedforward
            lift = m_u + gains.K_xq @ m_x  # L = M_u + K_xq M_x
            f_r, f_u = lift @ self._generator.C, lift @ self._generator.D
            c_y, d_y = self._generator.C[:p], self._generator.D[:p]
        rows_u, rows_y, rows_q = slice(0, m), slice(m, m + p), slice(m + p, m + 2 * p)
        rows_e, rows_r = slice(m + 2 * p, m + 3 * p), slice(m + 3 * p, m + 3 * p + n_r)
        law = np.zeros((m + 3 * p + n_r, self._z.size))
        law[rows_u, e], law[rows_u, r], law[rows_u, x], law[rows_u, u] = (
            -gains.K_I, f_r, -gains.K_xq, f_u)
        law[rows_y, r], law[rows_y, u] = c_y, d_y
        law[rows_q, x] = self._c_q
        law[rows_e, e] = np.eye(p)
        law[rows_e, r], law[rows_e, x], law[rows_e, u] = (
            -hold.output_x, hold.period * self._c_q, -hold.output_r)
        law[rows_r, r], law[rows_r, u] = hold.phi, hold.gamma
        law.flags.writeable = False
        return law

    @property
    def layout(self) -> LawLayout:
        """Where the parts of z and of S z are (:class:`LawLayout`)."""
        m, p, n_r = self._m, self._p, self._model.n_states
        return LawLayout(control=slice(0, m), state_rows=self._state_rows,
                         state=slice(0, p + n_r), plant=self._x_slice,
                         inputs=slice(self._r_slice.start, self._z.size))

    def sampled_law(self, period: float) -> FloatArray:
        """S of the class docstring for a hold of ``period`` [s], any period > 0 (not only
        whole multiples of T); its rows and columns are those of :attr:`layout`.

        Built afresh on each call (one ``expm``), for analyses of the law at other
        periods (:mod:`.sampled_stability`); :meth:`update` keeps its own maps.

        :raises ControllerInputError: if ``period`` is not finite and > 0.
        """
        return self._law_for(self._held_model.discretise(period))

    def retime(self, period: float) -> None:
        """Run the law at the control period ``period`` [s] from the next :meth:`update` on.

        The hold (Φ, Γ, Ψ_x, Ψ_u) and the maps S_n are built again for the new T (n T
        held after a late period); the gains and the state (e_y, x_r) are kept, so the
        law goes on without a bump. For a loop whose achieved period is not the one it
        was built for (a loaded machine): its integrator and reference model then follow
        the time that really passes. Nothing is done when ``period`` is T already.

        :raises ControllerInputError: if ``period`` is not finite and > 0.
        """
        if period == self._hold.period:
            return
        self._hold = self._held_model.discretise(period)
        self._maps = {1: self._law_map(1)}

    @property
    def gains(self) -> LqrPiGains:
        """The design this controller runs."""
        return self._gains

    @property
    def scheme(self) -> Scheme:
        """'servo' or 'model_following'."""
        return self._gains.scheme

    @property
    def period(self) -> float:
        """Control period T [s]: the time each :meth:`update` advances."""
        return self._hold.period

    @property
    def feedforward(self) -> bool:
        """Whether the law uses reference-state feed-forward (False: the paper's law)."""
        return self._feedforward is not None

    @property
    def limits(self) -> tuple[FloatArray, FloatArray] | None:
        """(Υ_min, Υ_max) the law saturates to, None for the paper's unlimited law."""
        return None if self._limits is None else (self._limits[0].copy(),
                                                  self._limits[1].copy())

    @property
    def saturated(self) -> NDArray[np.bool_]:
        """Per control channel, whether the last update's Υ was held at a limit."""
        return np.array(self._saturated, dtype=bool)

    @property
    def initialised(self) -> bool:
        """Whether :meth:`reset` (explicitly or through the first update) has run."""
        return self._initialised

    @property
    def integrated_error(self) -> FloatArray:
        """e_y = ∫ (y_q − y_r) dt [m·s, m·s, m·s, rad·s]."""
        return self._z[:self._p].copy()

    @property
    def reference_state(self) -> FloatArray:
        """x_r, the reference-model state (empty for the servomechanism)."""
        return self._z[self._p:self._x_slice.start].copy()

    @property
    def reference_output(self) -> FloatArray:
        """y_r [m, m, m, rad] at the time of the last state given (reset or update)."""
        return np.array(self._y_r)

    @property
    def tracking_error(self) -> FloatArray:
        """Δy = y_q − y_r [m, m, m, rad] at the time of the last state given."""
        return np.asarray(self._y_q - self._y_r, dtype=float)

    def reset(self, x_q: ArrayLike, r: ArrayLike | None = None) -> None:
        """Bumpless start from the plant state x_q.

        x_r is set to the steady state whose output is the current output
        (``r₀`` with ``y_r = y_q = C_q x_q``), so the reference model starts
        where the vehicle is and moves smoothly towards the commands that
        follow; then e_y solves ``K_I e_y = −K_xq x_q − K_xr x_r`` so that
        ``Υ = 0`` at this state (least squares if K_I is not square).

        :param x_q: Plant state [m, m/s, rad, rad/s; world ENU]. (shape (n_q,))
        :param r: Command at the start [m, m, m, rad]; only used for y_r in the servomechanism (y_r
            = r).  Default: the current output. (shape (p_q,), optional)
        :raises ControllerInputError: If x_q or r is malformed or not finite.
        :raises ControlDesignError: If K_I is singular.
        """
        x = _finite(x_q, self._n_q, 'x_q')
        y_q = self._c_q @ x
        command = y_q if r is None else _finite(r, self._p, 'r')
        r0 = np.linalg.solve(self._model.dc_gain(), y_q)
        x_r = self._model.steady_state(r0)
        if self._feedforward is None:
            rhs = -(self._gains.K_xq @ x + self._gains.K_xr @ x_r)
        else:  # Υ = 0 with the reference at rest where it starts (ẏ_r = ÿ_r = 0)
            outputs = self._generator.outputs(x_r, self._generator.inputs(command, None))
            outputs[self._p:] = 0.0
            x_ref, u_ref = self._feedforward[0] @ outputs, self._feedforward[1] @ outputs
            rhs = u_ref - self._gains.K_xq @ (x - x_ref)
        k_i = self._gains.K_I
        if k_i.shape[0] == k_i.shape[1]:
            try:
                e_y = np.linalg.solve(k_i, rhs)
            except np.linalg.LinAlgError as error:
                raise ControlDesignError(f'K_I is singular, no bumpless start: {error}') from error
        else:
            e_y = np.linalg.lstsq(k_i, rhs, rcond=None)[0]
        z = self._z
        z[:self._p], z[self._p:self._x_slice.start], z[self._x_slice] = e_y, x_r, x
        self._y_q = y_q
        self._y_r = self._model.output(x_r, command if self._model.is_passthrough else r0)
        self._initialised = True

    def control(self, x_q: ArrayLike) -> FloatArray:
        """Υ = −K_I e_y − K_xq x_q − K_xr x_r for the present e_y, x_r (no advance)."""
        x = _finite(x_q, self._n_q, 'x_q')
        gains, z = self._gains, self._z
        return np.asarray(-(gains.K_I @ z[:self._p] + gains.K_xq @ x
                            + gains.K_xr @ z[self._p:self._x_slice.start]), dtype=float)

    def update(self, x_q: ArrayLike, r: ArrayLike, periods: int = 1,
               rates: ArrayLike | None = None) -> FloatArray:
        """Control for this period (eq. 19), then advance e_y and x_r by ``periods`` T.

        The first call on an uninitialised controller resets it bumplessly
        from ``x_q`` (:meth:`reset`).  A loop that was late by whole periods
        (a starved process) passes how many periods went by since its last
        update, so that e_y and x_r follow the time that passed, with Υ, y_q and r
        held over it (the zero-order hold over ``periods`` T, S_n of the class
        docstring, built the first time n occurs).

        :param x_q: Plant state now [m, m/s, rad, rad/s; world ENU]. (shape (n_q,))
        :param r: Command [m, m, m, rad], held over the period. (shape (p_q,))
        :param periods: Whole periods T to advance, >= 1 (default 1).
        :param rates: [ṙ; r̈] of the command [m/s, m/s, m/s, rad/s; m/s², ..., rad/s²],
            shape (2, p_q), for the feed-forward law (None: at rest); ignored by the
            paper's law.
        :return: Υ = [u − m g [N], τ_ψ, τ_θ, τ_φ [rad/s²]] to hold over the period.
        :raises ControllerInputError: If x_q or r is malformed or not finite, or ``periods`` is
            below 1.
        """
        x = _finite(x_q, self._n_q, 'x_q')
        command = _finite(r, self._p, 'r')
        if periods < 1:
            raise ControllerInputError(f'periods must be >= 1 but found {periods!r}')
        if not self._initialised:
            self.reset(x, command)
        z = self._z
        z[self._x_slice] = x
        z[self._r_slice] = command
        if self._feedforward is not None:
            z[self._rates_slice] = 0.0 if rates is None else _finite(
                np.asarray(rates, dtype=float).reshape(-1), 2 * self._p, 'rates')
        law = self._maps.get(periods)
        if law is None:
            law = self._maps[periods] = self._law_map(periods)
        out = law @ z
        m, p = self._m, self._p
        self._y_r, self._y_q = out[m:m + p], out[m + p:m + 2 * p]
        if self._bounds is None and not self._feedthrough:  # the paper's law
            z[:self._x_slice.start] = out[self._state_rows]
            return out[:m]
        unlimited = out[:m].tolist()
        if self._bounds is None:
            upsilon = unlimited
        else:
            upsilon = [min(max(v, low), high) for v, (low, high) in zip(unlimited, self._bounds)]
        state = out[self._state_rows]
        if self._feedthrough:  # y_q = C_q x_q + D_q Υ
            held = self._d_q @ np.array(upsilon)
            self._y_q = self._y_q + held
            state[:p] += (periods * self._hold.period) * held
        if self._bounds is not None:
            self._saturated = tuple(v >= high or v <= low
                                    for v, (low, high) in zip(unlimited, self._bounds))
            if any(self._saturated):
                kept = self._conditional_increment(unlimited, state[:p] - z[:p])
                if kept is not None:
                    state[:p] = z[:p] + kept
        z[:self._x_slice.start] = state
        return np.array(upsilon)

    def _conditional_increment(self, unlimited: list[float],
                               increment: FloatArray) -> FloatArray | None:
        """Δe without its part that drives a saturated channel further out (anti-windup);
        None when no part does (Δe stays as it is)."""
        assert self._bounds is not None
        push = -(self._gains.K_I @ increment)  # ΔΥ_I
        outward = [(v >= high and dv > 0.0) or (v <= low and dv < 0.0)
                   for v, dv, (low, high) in zip(unlimited, push.tolist(), self._bounds)]
        if not any(outward):
            return None
        return np.asarray(-(self._k_i_inverse @ np.where(outward, 0.0, push)), dtype=float)


# -- schemes ----------------------------------------------------------------------

def reference_model_for(scheme: str, n_outputs: int,
                        reference_poles: ArrayLike | None = None) -> ReferenceModel:
    """Reference model of a scheme: pass-through for 'servo', poles for 'model_following'.

    :raises ControlDesignError: On an unknown scheme (the message lists the known ones), or poles
        given for 'servo'.
    """
    if scheme == Scheme.SERVO:
        if reference_poles is not None:
            raise ControlDesignError(
                "reference_poles apply to 'model_following' only, not 'servo'")
        return ReferenceModel.passthrough(n_outputs)
    if scheme == Scheme.MODEL_FOLLOWING:
        poles = DEFAULT_REFERENCE_POLES if reference_poles is None else reference_poles
        return ReferenceModel.from_poles(poles, n_outputs)
    raise ControlDesignError(
        f'unknown control scheme {scheme!r}; known schemes: {", ".join(Scheme)}')


def make_controller(scheme: str, plant: PlantMatrices, *,
                    period: float = DEFAULT_CONTROL_PERIOD,
                    q_integral: ArrayLike | None = None,
                    q_plant: ArrayLike | None = None, q_reference: ArrayLike | None = None,
                    r_control: ArrayLike | None = None,
                    reference_poles: ArrayLike | None = None,
                    limits: tuple[ArrayLike, ArrayLike] | None = None,
                    feedforward: tuple[ArrayLike, ArrayLike] | None = None) -> LqrPiController:
    """Design and build the controller of a scheme ('servo' or 'model_following').

    ``feedforward`` = (M_x, M_u) (``qf_model.reference_state_matrices``) turns on the
    reference-state feed-forward (module docstring); None keeps the paper's law.

    ``limits`` = (Υ_min, Υ_max) turns on saturation and anti-windup
    (:class:`LqrPiController`); None keeps the paper's unlimited law.

    Weights left as None take the module defaults (``DEFAULT_*``, defined for
    the 12-state, 4-input, 4-output quadcopter plant); ``reference_poles``
    (model following only) defaults to ``DEFAULT_REFERENCE_POLES``; ``period``
    is the control period T [s] (:class:`LqrPiController`).

    :raises ControlDesignError: On an unknown scheme (listing the known ones) or a refused design.
    """
    matrices = check_plant_matrices(plant)  # the one check of the plant of this design
    model = reference_model_for(scheme, matrices[2].shape[0], reference_poles)
    gains = _design(
        matrices, model,
        DEFAULT_Q_INTEGRAL if q_integral is None else q_integral,
        DEFAULT_Q_PLANT if q_plant is None else q_plant,
        DEFAULT_Q_REFERENCE if q_reference is None else q_reference,
        DEFAULT_R_CONTROL if r_control is None else r_control)
    return LqrPiController(gains, period, limits, feedforward)
