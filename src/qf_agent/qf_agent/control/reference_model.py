"""Reference model of the LQR PI model-following scheme (paper eq. 4).

Pure numerics: no rclpy here.

The reference model is the LTI system::

    ẋ_r = A_r x_r + B_r r(t)
    y_r = C_r x_r + D_r r(t)

driven by the command ``r`` [m, m, m, rad; world ENU, one entry per tracked
output] from the ground station (the virtual leader).  Its output ``y_r`` is
what the quadcopter's tracked outputs ``y_q`` are made to follow.  The
servomechanism scheme is the special case with A_r, B_r, C_r null and
D_r = I, so ``y_r = r`` (:meth:`ReferenceModel.passthrough`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg  # type: ignore[import-untyped]
from numpy.typing import ArrayLike, NDArray

from qf_core.checks import finite_vector, positive_number

FloatArray = NDArray[np.float64]


class ControlDesignError(ValueError):
    """A controller or reference-model design input is invalid or refused.

    Re-exported by :mod:`qf_agent.control.lqr_pi`, where the LQR PI checks raise it.
    """


class ReferenceModelError(ControlDesignError):
    """The reference model (A_r, B_r, C_r, D_r) is malformed or not Hurwitz."""


class ControllerInputError(ValueError):
    """A state or command given at run time is malformed or not finite."""


def check_hurwitz(eigenvalues: NDArray[np.complex128]) -> None:
    """Refuse a state matrix whose eigenvalues do not all have strictly negative real part.

    An empty set (the servomechanism's 0-state model) passes.

    :raises ReferenceModelError: Listing the eigenvalues [1/s].
    """
    if eigenvalues.size and not np.all(eigenvalues.real < 0.0):
        raise ReferenceModelError(
            'reference model A_r must be Hurwitz (all eigenvalues with strictly negative '
            f'real part) but its eigenvalues are {np.array2string(eigenvalues, precision=4)}')


def _as_matrix(value: ArrayLike, shape: tuple[int, int], name: str) -> FloatArray:
    matrix = np.array(value, dtype=float, ndmin=2) if np.size(value) else np.zeros(shape)
    if matrix.shape != shape:
        raise ReferenceModelError(f'{name}: expected {shape} but found {matrix.shape}')
    if not np.all(np.isfinite(matrix)):
        raise ReferenceModelError(f'{name} must be finite')
    matrix.flags.writeable = False
    return matrix


@dataclass(frozen=True, eq=False)
class ZeroOrderHold:
    """The reference model sampled with the command held over a fixed period (exact).

    With ``M = [[A_r, B_r, 0], [0, 0, 0], [C_r, D_r, 0]]`` and
    ``expm(M T) = [[Φ, Γ, 0], [0, I, 0], [Ψ_x, Ψ_r, I]]`` (Van Loan)::

        x_r(t + T) = Φ x_r(t) + Γ r,     ∫ₜ^{t+T} y_r dτ = Ψ_x x_r(t) + Ψ_r r

    Built once per design by :meth:`ReferenceModel.discretise`; :meth:`advance`
    is then two matrix products per period.

    :param period: T [s].
    :param phi: Φ, shape (n_r, n_r).
    :param gamma: Γ, shape (n_r, p).
    :param output_x: Ψ_x, shape (p, n_r) [s].
    :param output_r: Ψ_r, shape (p, p) [s].
    """

    period: float
    phi: FloatArray
    gamma: FloatArray
    output_x: FloatArray
    output_r: FloatArray

    def advance(self, x_r: FloatArray, r: FloatArray) -> tuple[FloatArray, FloatArray]:
        """x_r(t + T) and ∫ y_r dτ over the period [units of r · s], r held.

        :param x_r: reference-model state at t, shape (n_r,); not checked (hot path:
            the caller passes its own state and a command it has checked).
        :param r: command held over the period, shape (p,) [m, m, m, rad].
        """
        return self.phi @ x_r + self.gamma @ r, self.output_x @ x_r + self.output_r @ r


def zero_order_hold(a: FloatArray, b: FloatArray, c: FloatArray, d: FloatArray,
                    period: float) -> ZeroOrderHold:
    """Exact zero-order hold of ``ẋ = A x + B u``, ``y = C x + D u`` over ``period`` [s].

    :raises ControllerInputError: if ``period`` is not finite and > 0.
    """
    period = positive_number(period, 'period', ControllerInputError)
    n, m, p = a.shape[0], b.shape[1], c.shape[0]
    augmented = np.zeros((n + m + p, n + m + p))
    augmented[:n, :n] = a
    augmented[:n, n:n + m] = b
    augmented[n + m:, :n] = c
    augmented[n + m:, n:n + m] = d
    exponential = np.asarray(scipy.linalg.expm(augmented * period), dtype=float)
    return ZeroOrderHold(period, exponential[:n, :n].copy(), exponential[:n, n:n + m].copy(),
                         exponential[n + m:, :n].copy(), exponential[n + m:, n:n + m].copy())


@dataclass(frozen=True, eq=False)
class ReferenceModel:
    """LTI reference model (A_r, B_r, C_r, D_r) of eq. (4).

    :param A_r: State matrix; must be Hurwitz (all eigenvalues with strictly negative real part).
        ``n_r = 0`` is allowed (servomechanism). (shape (n_r, n_r))
    :param B_r: Command input matrix. (shape (n_r, p))
    :param C_r: Output matrix. (shape (p, n_r))
    :param D_r: Feedthrough from the command r to y_r. (shape (p, p))
    :raises ReferenceModelError: On inconsistent shapes, non-finite entries, or a non-Hurwitz A_r
        (the message lists the eigenvalues).
    """

    A_r: FloatArray
    B_r: FloatArray
    C_r: FloatArray
    D_r: FloatArray

    def __post_init__(self) -> None:
        d_r = np.array(self.D_r, dtype=float, ndmin=2)
        if d_r.ndim != 2 or d_r.shape[0] != d_r.shape[1] or d_r.shape[0] == 0:
            raise ReferenceModelError(
                f'D_r: expected a non-empty square (p, p) matrix but found {d_r.shape}')
        p = d_r.shape[0]
        n = int(np.shape(self.A_r)[0]) if np.size(self.A_r) else 0
        object.__setattr__(self, 'A_r', _as_matrix(self.A_r, (n, n), 'A_r'))
        object.__setattr__(self, 'B_r', _as_matrix(self.B_r, (n, p), 'B_r'))
        object.__setattr__(self, 'C_r', _as_matrix(self.C_r, (p, n), 'C_r'))
        object.__setattr__(self, 'D_r', _as_matrix(d_r, (p, p), 'D_r'))
        check_hurwitz(self.eigenvalues)

    # -- construction --------------------------------------------------------

    @classmethod
    def passthrough(cls, n_outputs: int) -> ReferenceModel:
        """Servomechanism case: A_r, B_r, C_r null (0 states), D_r = I, so y_r = r.

        :param n_outputs: Number p of tracked outputs (and commands).
        """
        if n_outputs < 1:
            raise ReferenceModelError(f'n_outputs must be >= 1 but found {n_outputs}')
        return cls(np.zeros((0, 0)), np.zeros((0, n_outputs)), np.zeros((n_outputs, 0)),
                   np.eye(n_outputs))

    @classmethod
    def from_poles(cls, poles: ArrayLike, n_outputs: int) -> ReferenceModel:
        """Second-order model per output, by pole placement on a double integrator.

        For each output i, with state ``x_r,i = [y_r,i, ẏ_r,i]``, the gain
        ``k_i = [a₀, a₁]`` placing the poles of ``[[0, 1], [0, 0]] − [0; 1] k_i``
        gives::

            ÿ_r,i = −a₀ y_r,i − a₁ ẏ_r,i + a₀ r_i

        i.e. ``A_r,i = [[0, 1], [−a₀, −a₁]]``, ``B_r,i = [0; a₀]`` (input scaled
        by a₀ for unit DC gain), ``C_r,i = [1, 0]``, ``D_r,i = 0``; the blocks
        are stacked block-diagonally.  Ackermann's formula on the double
        integrator gives the gain in closed form from the characteristic
        polynomial ``(s − p₁)(s − p₂) = s² + a₁ s + a₀``: ``a₁ = −(p₁ + p₂)``,
        ``a₀ = p₁ p₂`` (real for a real or conjugate pair); unlike
        ``place_poles`` it accepts the double real pole of a critically damped
        model.

        :param poles: Pole pair [1/s] for every output, or one pair per output; complex poles must
            come in conjugate pairs. (shape (2,) or (n_outputs, 2))
        :param n_outputs: Number p of tracked outputs.
        :raises ReferenceModelError: On a wrong shape, a pair that is not conjugate, or poles that
            do not give a Hurwitz A_r.
        """
        if n_outputs < 1:
            raise ReferenceModelError(f'n_outputs must be >= 1 but found {n_outputs}')
        pole_array = np.asarray(poles, dtype=complex)
        if pole_array.shape == (2,):
            pole_array = np.tile(pole_array, (n_outputs, 1))
        if pole_array.shape != (n_outputs, 2):
            raise ReferenceModelError(
                f'poles: expected (2,) or ({n_outputs}, 2) but found {np.shape(poles)}')
        if not np.all(np.isfinite(pole_array)):
            raise ReferenceModelError(f'poles must be finite but found {pole_array.tolist()}')
        double_integrator_a = np.array([[0.0, 1.0], [0.0, 0.0]])
        double_integrator_b = np.array([[0.0], [1.0]])
        blocks_a, blocks_b, blocks_c = [], [], []
        for pair in pole_array:
            both_real = bool(np.all(np.abs(pair.imag) <= 1e-12 * np.maximum(np.abs(pair), 1.0)))
            if not (both_real or np.isclose(pair[0], np.conj(pair[1]))):
                raise ReferenceModelError(
                    f'poles {pair.tolist()} must be real or a complex-conjugate pair')
            gain = np.array([[np.real(pair[0] * pair[1]), -np.real(pair[0] + pair[1])]])
            blocks_a.append(double_integrator_a - double_integrator_b @ gain)
            blocks_b.append(double_integrator_b * gain[0, 0])
            blocks_c.append(np.array([[1.0, 0.0]]))
        return cls(scipy.linalg.block_diag(*blocks_a), scipy.linalg.block_diag(*blocks_b),
                   scipy.linalg.block_diag(*blocks_c), np.zeros((n_outputs, n_outputs)))

    # -- properties ------------------------------------------------------------

    @property
    def n_states(self) -> int:
        """Number n_r of reference-model states (0 for the servomechanism)."""
        return int(self.A_r.shape[0])

    @property
    def n_outputs(self) -> int:
        """Number p of outputs y_r, equal to the number of commands r."""
        return int(self.D_r.shape[0])

    @property
    def eigenvalues(self) -> NDArray[np.complex128]:
        """Eigenvalues of A_r [1/s] (empty for the servomechanism)."""
        if self.n_states == 0:
            return np.zeros(0, dtype=complex)
        return np.asarray(np.linalg.eigvals(self.A_r), dtype=complex)

    @property
    def is_passthrough(self) -> bool:
        """True for the servomechanism case (no states, y_r = D_r r)."""
        return self.n_states == 0

    # -- evaluation ------------------------------------------------------------

    def output(self, x_r: ArrayLike, r: ArrayLike) -> FloatArray:
        """y_r = C_r x_r + D_r r [units of r]."""
        x, command = self._check(x_r, r)
        return self.C_r @ x + self.D_r @ command

    def derivative(self, x_r: ArrayLike, r: ArrayLike) -> FloatArray:
        """ẋ_r = A_r x_r + B_r r [units of x_r per s]."""
        x, command = self._check(x_r, r)
        return self.A_r @ x + self.B_r @ command

    def step(self, x_r: ArrayLike, r: ArrayLike, dt: float) -> FloatArray:
        """Exact x_r(t + dt) with r held constant over the step (zero-order hold).

        ``x_r(t + dt) = Φ x_r + Γ r`` with ``[[Φ, Γ], [0, I]] = expm([[A_r, B_r], [0, 0]] dt)``.
        """
        return self.advance(x_r, r, dt)[0]

    def advance(self, x_r: ArrayLike, r: ArrayLike, dt: float) -> tuple[FloatArray, FloatArray]:
        """Exact x_r(t + dt) and ∫ₜ^{t+dt} y_r dτ with r held over the step.

        From the exponential of the augmented matrix (:class:`ZeroOrderHold`)::

            expm([[A_r, B_r, 0], [0, 0, 0], [C_r, D_r, 0]] dt)

        applied to ``[x_r; r; 0]``.  It discretises afresh on every call; a loop
        with a fixed period keeps :meth:`discretise` once instead.

        :param x_r: Reference-model state at t. (shape (n_r,))
        :param r: Command held over the step [m, m, m, rad]. (shape (p,))
        :param dt: Step [s], > 0.
        :return: x_r(t + dt), shape (n_r,), and ∫ y_r dτ over the step, shape (p,) [units of r ·
            s].
        """
        x, command = self._check(x_r, r)
        return self.discretise(dt).advance(x, command)

    def discretise(self, period: float) -> ZeroOrderHold:
        """The zero-order hold of this model for a fixed ``period`` [s] (> 0).

        One :func:`scipy.linalg.expm` of the augmented matrix of
        :class:`ZeroOrderHold`, computed when called: call it once per design.

        :raises ControllerInputError: if ``period`` is not finite and > 0.
        """
        return zero_order_hold(self.A_r, self.B_r, self.C_r, self.D_r, period)

    def generator(self, feedforward: bool) -> ReferenceGenerator:
        """The reference generator of this model, with or without command feed-forward.

        See :class:`ReferenceGenerator`.

        :raises ReferenceModelError: with ``feedforward`` for a model whose states are
            not its outputs and their rates (``[C_r; C_r A_r]`` not invertible).
        """
        return ReferenceGenerator.of(self, feedforward)

    def steady_state(self, r: ArrayLike) -> FloatArray:
        """x_r with ẋ_r = 0 for a constant command: ``x_r = −A_r⁻¹ B_r r``."""
        command = finite_vector(r, self.n_outputs, 'r', ControllerInputError)
        if self.n_states == 0:
            return np.zeros(0)
        return np.asarray(-np.linalg.solve(self.A_r, self.B_r @ command), dtype=float)

    def dc_gain(self) -> FloatArray:
        """Steady-state gain ``D_r − C_r A_r⁻¹ B_r`` from r to y_r (p×p)."""
        if self.n_states == 0:
            return self.D_r.copy()
        return np.asarray(self.D_r - self.C_r @ np.linalg.solve(self.A_r, self.B_r), dtype=float)

    def _check(self, x_r: ArrayLike, r: ArrayLike) -> tuple[FloatArray, FloatArray]:
        return (finite_vector(x_r, self.n_states, 'x_r', ControllerInputError),
                finite_vector(r, self.n_outputs, 'r', ControllerInputError))


@dataclass(frozen=True, eq=False)
class ReferenceGenerator:
    """What the law tracks: y_r and its rates, from the reference model and the command.

    The generator has the reference model's state x_r and the input
    ``u = [r; ṙ; r̈]`` (3p entries: the command and its rates [m, m/s, m/s²; rad ...]),
    and gives ``Y = [y_r; ẏ_r; ÿ_r] = C_g x_r + D_g u`` (3p entries)::

        ẋ_r = A_r x_r + B_g u

    * **Paper** (no feed-forward): ``B_g = [B_r, 0, 0]``; the command's rates are
      not used (eq. 4).
    * **Feed-forward**: the model follows the moving command.  With the command state
      ``x_c = O⁻¹ [r; ṙ]``, ``O = [C_r; C_r A_r]`` (x_r holds each output and its
      rate), the model is driven as ``ẋ_r = A_r (x_r − x_c) + ẋ_c``, so the error
      ``x_r − x_c`` obeys ``ė = A_r e``: the same critically damped poles on a step of
      r (the join keeps 0 % overshoot) and no lag behind a ramp.  With
      ``O⁻¹ = [O₁, O₂]``: ``B_g = [−A_r O₁, O₁ − A_r O₂, O₂]``.
    * **Servomechanism** (pass-through, n_r = 0): ``Y = u`` with feed-forward
      (y_r = r), ``Y = [r; 0; 0]`` without.

    Rows of ``Y`` that the model does not give (ÿ_r of a model without feed-forward)
    are zero.  ``C_r B_g = 0`` for these models (relative degree 2), so ẏ_r and ÿ_r
    come from x_r and u as ``C_r A_r x_r`` and ``C_r A_r ẋ_r``.

    :ivar A: A_r, shape (n_r, n_r).
    :ivar B: B_g, shape (n_r, 3p).
    :ivar C: C_g, shape (3p, n_r).
    :ivar D: D_g, shape (3p, 3p).
    :ivar feedforward: whether the command's rates drive the model.
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray
    feedforward: bool

    @classmethod
    def of(cls, model: ReferenceModel, feedforward: bool) -> ReferenceGenerator:
        """The generator of ``model`` (see the class docstring).

        :raises ReferenceModelError: with ``feedforward`` for a model whose states are
            not its outputs and their rates.
        """
        p, n = model.n_outputs, model.n_states
        zeros = np.zeros((p, p))
        if n == 0:
            d = np.eye(3 * p) if feedforward else np.block(
                [[model.D_r, zeros, zeros], [zeros, zeros, zeros], [zeros, zeros, zeros]])
            return cls(model.A_r, np.zeros((0, 3 * p)), np.zeros((3 * p, 0)), d, feedforward)
        a, c = model.A_r, model.C_r
        if feedforward:
            observability = np.vstack([c, c @ a])
            if observability.shape != (n, n) or np.linalg.matrix_rank(observability) < n:
                raise ReferenceModelError(
                    'command feed-forward needs a reference model whose states are its '
                    f'outputs and their rates ([C_r; C_r A_r] of rank n_r = {n}), found '
                    f'shape {observability.shape}')
            inverse = np.linalg.inv(observability)
            o1, o2 = inverse[:, :p], inverse[:, p:]
            b = np.hstack([-a @ o1, o1 - a @ o2, o2])
        else:
            b = np.hstack([model.B_r, np.zeros((n, 2 * p))])
        c_g = np.vstack([c, c @ a, c @ a @ a])
        d_g = np.zeros((3 * p, 3 * p))
        d_g[:p, :p] = model.D_r
        d_g[2 * p:] = c @ a @ b
        return cls(a, b, c_g, d_g, feedforward)

    @property
    def n_outputs(self) -> int:
        """p, the number of tracked outputs."""
        return int(self.D.shape[0] // 3)

    def inputs(self, r: FloatArray, rates: FloatArray | None) -> FloatArray:
        """u = [r; ṙ; r̈] (rates None or ignored without feed-forward: zero), shape (3p,)."""
        u = np.zeros(3 * self.n_outputs)
        u[:self.n_outputs] = r
        if self.feedforward and rates is not None:
            u[self.n_outputs:] = rates.reshape(-1)
        return u

    def outputs(self, x_r: FloatArray, u: FloatArray) -> FloatArray:
        """Y = [y_r; ẏ_r; ÿ_r] = C_g x_r + D_g u, shape (3p,)."""
        return np.asarray(self.C @ x_r + self.D @ u, dtype=float)

    def discretise(self, period: float) -> ZeroOrderHold:
        """Zero-order hold of x_r and ∫ y_r dt over ``period`` [s] with u held."""
        p = self.n_outputs
        return zero_order_hold(self.A, self.B, self.C[:p], self.D[:p], period)
