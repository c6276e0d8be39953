r"""Parity-space residuals (Chow–Willsky parity relations).

For the discrete model :math:`x_{k+1} = A x_k + B u_k`, :math:`y_k = C x_k + D u_k`
stack the outputs and the inputs of a window of :math:`s + 1` samples,

.. math::

    Y_s(k) = \begin{bmatrix} y_{k-s} \\ \vdots \\ y_k \end{bmatrix}
    = \mathcal{O}_s\, x_{k-s} + T_u\, U_s(k), \qquad
    \mathcal{O}_s = \begin{bmatrix} C \\ CA \\ \vdots \\ CA^s \end{bmatrix}, \qquad
    T_u = \begin{bmatrix}
        D      &        &        &   \\
        CB     & D      &        &   \\
        \vdots & \ddots & \ddots &   \\
        CA^{s-1}B & \cdots & CB  & D
    \end{bmatrix}

(the Toeplitz matrix of the Markov parameters).  Any :math:`W` with
:math:`W \mathcal{O}_s = 0` removes the unknown state, so the *parity
relations*

.. math::

    r_k = W \left( Y_s(k) - T_u\, U_s(k) \right)

are zero for the healthy, noiseless model whatever its state and inputs,
and react to sensor and actuator faults (Chow and Willsky [1]_; Gertler
[2]_, ch. 6).  :math:`W` spans the left null space of :math:`\mathcal{O}_s`
with orthonormal rows.  The residual is eq. (3) of the seed paper in its
parity form: the model's prediction of the window, made without a state
estimate.

References
----------
.. [1] E. Y. Chow and A. S. Willsky, "Analytical redundancy and the design of
   robust failure detection systems", IEEE Trans. Automatic Control 29(7),
   603-614, 1984.
.. [2] J. Gertler, *Fault Detection and Diagnosis in Engineering Systems*,
   Marcel Dekker, 1998, ch. 6 (parity equations).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from fdi.exceptions import ParameterError, ShapeError
from fdi.residuals.base import DiscreteModel, LinearForm, LinearResidualGenerator

__all__ = ["ParitySpace", "extended_observability", "markov_toeplitz"]


def extended_observability(
    A: NDArray[np.float64], C: NDArray[np.float64], order: int
) -> NDArray[np.float64]:
    r"""Return :math:`\mathcal{O}_s = [C; CA; \dots; CA^s]`, shape ``((s + 1) p, n)``.

    Parameters
    ----------
    A : ndarray of shape (n, n)
        State matrix.
    C : ndarray of shape (p, n)
        Output matrix.
    order : int
        The order :math:`s \ge 0`.
    """
    blocks = [np.asarray(C, dtype=float)]
    for _ in range(order):
        blocks.append(blocks[-1] @ A)
    return np.vstack(blocks)


def markov_toeplitz(
    A: NDArray[np.float64],
    B: NDArray[np.float64],
    C: NDArray[np.float64],
    D: NDArray[np.float64],
    order: int,
) -> NDArray[np.float64]:
    r"""Return the block lower-triangular Toeplitz matrix :math:`T_u` of the Markov parameters.

    Block :math:`(i, j)` is :math:`D` for :math:`i = j`, :math:`C A^{i-j-1} B`
    for :math:`i > j` and zero above the diagonal; shape ``((s + 1) p, (s + 1) m)``.

    Parameters
    ----------
    A, B, C, D : ndarray
        The discrete model.
    order : int
        The order :math:`s \ge 0`.
    """
    p, m = D.shape
    markov = [np.asarray(D, dtype=float)]
    AkB = np.asarray(B, dtype=float)
    for _ in range(order):
        markov.append(C @ AkB)
        AkB = A @ AkB
    T = np.zeros(((order + 1) * p, (order + 1) * m))
    for i in range(order + 1):
        for j in range(i + 1):
            T[i * p : (i + 1) * p, j * m : (j + 1) * m] = markov[i - j]
    return T


def _check_int(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an int >= {low} or None; found {value!r}")
    if value < low:
        raise ParameterError(f"{name} must be an int >= {low}; found {value!r}")
    return int(value)


class ParitySpace(LinearResidualGenerator):
    r"""Chow–Willsky parity relations of order :math:`s` (module docstring).

    .. math::

        r_k = W \left( Y_s(k) - T_u\, U_s(k) \right), \qquad
        W \mathcal{O}_s = 0, \quad W W^T = I

    Parameters
    ----------
    order : int, optional
        The order :math:`s \ge 1` (window of :math:`s + 1` samples).  Default:
        the smallest order with at least ``n_relations`` relations (at least
        one).
    fs : float, optional
        Sampling rate in Hz; required when ``fit`` is given a Plant.
    inputs, outputs : sequence of str, optional
        Model inputs and outputs to use, by name (default: all).
    n_relations : int, optional
        Number of relations (rows of :math:`W`) to keep; default: all
        :math:`(s + 1) p - \operatorname{rank} \mathcal{O}_s` of them.  The
        rows kept are the first ones of the orthonormal basis that
        ``scipy.linalg.null_space`` returns.
    scale : {None, "rated"} or sequence of float, optional
        Output scales :math:`\sigma_j`: the relations are designed on the
        outputs :math:`y_j / \sigma_j`.  ``None`` (default): the model's own
        units.  ``"rated"``: the plant's rated values (``plant.rated``, a
        Plant only).  A sequence: one positive scale per output.

    Attributes
    ----------
    order_ : int
        The order :math:`s` used.
    n_relations_ : int
        Number of relations, the rows of ``W_``.
    W_ : ndarray of shape (n_relations_, (s + 1) p)
        Parity matrix, orthonormal rows, :math:`W \mathcal{O}_s = 0`.
    O_ : ndarray of shape ((s + 1) p, n)
        Extended observability matrix of the *scaled* model
        (:math:`C` replaced by :math:`\Sigma^{-1} C`).
    T_u_ : ndarray of shape ((s + 1) p, (s + 1) m)
        Toeplitz matrix of the scaled model's Markov parameters.
    scale_ : ndarray of shape (p,)
        The output scales :math:`\sigma_j` (ones for ``scale=None``).
    residual_names_ : tuple of str
        ``("parity0", "parity1", ...)``.
    model_ : DiscreteModel
        The discrete model designed on.
    form_ : LinearForm
        The relations as an LTI filter of ``[u; y]`` (the shift register).

    Notes
    -----
    *Realisation.* The residual is an FIR filter of :math:`w = [u; y]`:
    :math:`r_k = \sum_{d=0}^{s} M_d\, w_{k-d}`.  The internal state is the
    shift register :math:`\xi_k = [w_{k-1}; \dots; w_{k-s}]`.  The batch
    path :meth:`residuals` evaluates the FIR sum directly (a few matrix
    products; the register's nilpotent transition matrix has no eigenvector
    basis, so the base class's modal batch path would fall back to a loop).

    *Start.* Before the first sample the plant is assumed at rest under the
    first sample's input, as the records of this project start at
    equilibrium: the register is filled with the first sample
    :math:`w_0` (lost entries of :math:`y_0` replaced by the model's
    steady-state output for :math:`u_0`).  The residual is then zero from the first
    sample on for a healthy, noiseless record.

    *Lost samples.* At a sample whose ``y`` has a NaN the residual is NaN and
    the register stores the model's prediction of :math:`y_k` instead: the
    least-squares estimate :math:`\hat x_{k-s} = \mathcal{O}_{s-1}^{+}
    (Y_{s-1} - T_{u,s-1} U_{s-1})` from the register, propagated to
    :math:`k`.  It is exact for a healthy noiseless record when
    :math:`\mathcal{O}_{s-1}` has full column rank (the observability index
    is at most :math:`s`, e.g. the DC motor with both sensors, or speed
    alone with :math:`s \ge 2`); otherwise it is the minimum-norm estimate.

    *Conditioning.* :math:`W` comes from an SVD of :math:`\mathcal{O}_s^T`
    (``scipy.linalg.null_space``, rank tolerance relative to the largest
    singular value), so its rows are orthonormal to rounding.  Orthonormal
    in which units, though, decides how the relations weigh the sensors:
    the DC motor's speed (hundreds of rad/s) and current (a few A) differ by
    about 100x.  In raw units white noise of the same size relative to each
    sensor's rated value reaches :math:`r` about 110x more from the speed sensor than from the
    current sensor (:math:`s` = 1, 2, 3); designed on outputs relative to
    their rated values (``scale="rated"``) the ratio is 10x, 1.7x and 1.4x,
    so one threshold does not ignore a sensor.  The response to a constant
    sensor bias is set by the physics instead (a speed error shows in the
    current equation through the back-EMF): 10-18x larger for speed with
    either choice.  Scaling changes neither the number of relations nor the
    healthy residual (zero).
    """

    def __init__(
        self,
        order: int | None = None,
        fs: float | None = None,
        inputs: Any = None,
        outputs: Any = None,
        n_relations: int | None = None,
        scale: Any = None,
    ) -> None:
        self.order = order
        self.fs = fs
        self.inputs = inputs
        self.outputs = outputs
        self.n_relations = n_relations
        self.scale = scale

    # ------------------------------------------------------------------ fit
    def fit(self, plant: Any, U: Any = None, Y: Any = None) -> ParitySpace:
        """Design the parity relations on ``plant``.

        Parameters
        ----------
        plant : control.StateSpace or Plant
            A discrete ``StateSpace``, or a Plant (then ``fs`` is required).
        U, Y : ignored
            Present for the scikit-learn ``fit`` signature.

        Returns
        -------
        ParitySpace
            ``self``.

        Raises
        ------
        ParameterError
            If ``order`` is below 1 or too small for ``n_relations`` (the
            message gives the order needed), ``n_relations`` is below 1, or
            ``scale`` is invalid.
        TypeError
            If ``order`` or ``n_relations`` is not an int.
        """
        if self.order is not None:
            _check_int("order", self.order, 1)
        if self.n_relations is not None:
            _check_int("n_relations", self.n_relations, 1)
        rated = getattr(plant, "rated", None)
        self._rated: Mapping[str, float] | None = rated if isinstance(rated, Mapping) else None
        self._fit_model(plant, self.fs, self.inputs, self.outputs)
        return self

    def _resolve_scale(self, model: DiscreteModel) -> NDArray[np.float64]:
        p = len(model.outputs)
        scale = self.scale
        if scale is None:
            return np.ones(p)
        if isinstance(scale, str):
            if scale != "rated":
                raise ParameterError(
                    f"scale must be None, 'rated' or a sequence of {p} positive numbers; "
                    f"found {scale!r}"
                )
            if self._rated is None:
                raise ParameterError(
                    "scale='rated' needs a Plant with rated values; found a StateSpace: "
                    "pass the output scales as a sequence instead"
                )
            missing = [name for name in model.outputs if name not in self._rated]
            if missing:
                raise ParameterError(
                    f"scale='rated': the plant has no rated value for {', '.join(missing)}"
                )
            values = np.array([float(self._rated[name]) for name in model.outputs])
        else:
            values = np.asarray(scale, dtype=float).reshape(-1)
            if values.shape != (p,):
                raise ShapeError(
                    f"Incompatible dimensions of scale; expected ({p},) for outputs "
                    f"{', '.join(model.outputs)} but found {np.shape(scale)}"
                )
        if not np.all(np.isfinite(values)) or np.any(values <= 0.0):
            raise ParameterError(f"scale must be finite and > 0; found {values.tolist()}")
        return values

    @staticmethod
    def _count(A: NDArray[np.float64], C: NDArray[np.float64], s: int) -> int:
        """Return the number of parity relations of order ``s``: rows minus rank of O_s."""
        Os = extended_observability(A, C, s)
        return int(Os.shape[0] - np.linalg.matrix_rank(Os))

    def _design(self, model: DiscreteModel) -> LinearForm:
        scale = self._resolve_scale(model)
        A, B = model.A, model.B
        C = model.C / scale[:, None]
        D = model.D / scale[:, None]
        p, m = D.shape
        nw = m + p
        need = 1 if self.n_relations is None else int(self.n_relations)
        if self.order is None:
            s = 1
            while self._count(A, C, s) < need:
                s += 1  # terminates: for s >= n - 1 each step adds p relations
        else:
            s = int(self.order)
            have = self._count(A, C, s)
            if have < need:
                s_need = s + 1
                while self._count(A, C, s_need) < need:
                    s_need += 1
                raise ParameterError(
                    f"order = {s} gives {have} parity relation{'s' * (have != 1)} "
                    f"(rank(O_{s}) = {(s + 1) * p - have} of {(s + 1) * p} rows); "
                    f"{need} relation{'s' * (need != 1)} need order >= {s_need}"
                )
        Os = extended_observability(A, C, s)
        Tu = markov_toeplitz(A, B, C, D, s)
        W = scipy.linalg.null_space(Os.T).T
        if self.n_relations is not None:
            W = W[:need]
        q = W.shape[0]
        self.order_ = s
        self.n_relations_ = q
        self.scale_ = scale
        self.O_ = Os
        self.T_u_ = Tu
        self.W_ = W
        self.residual_names_ = tuple(f"parity{i}" for i in range(q))

        # FIR taps M_d on w_{k-d} = [u_{k-d}; y_{k-d}] (raw units); block i = s - d of the window.
        WTu = W @ Tu
        taps = []
        for d in range(s + 1):
            i = s - d
            Mu = -WTu[:, i * m : (i + 1) * m]
            My = W[:, i * p : (i + 1) * p] / scale[None, :]
            taps.append(np.hstack([Mu, My]))
        nxi = s * nw
        F = np.zeros((nxi, nxi))
        F[nw:, :-nw] = np.eye(nxi - nw)  # shift: block d+1 <- block d
        G = np.zeros((nxi, nw))
        G[:nw] = np.eye(nw)
        H = np.hstack(taps[1:])
        J = taps[0]

        # Lost sample: register stores the prediction y_hat_k = P_xi xi_k + D u_k, from the
        # least-squares state x_hat_{k-s} fitted to the s samples in the register.
        O_past = Os[: s * p]
        T_past = Tu[: s * p, : s * m]
        last = Tu[s * p :, : s * m]  # C A^{s-1-j} B blocks of y_k on u_{k-s+j}
        CAs = Os[s * p :]
        P = CAs @ np.linalg.pinv(O_past)  # (p, s p)
        Py_win = P  # on the scaled outputs y(k-s..k-1) / scale
        Pu_win = last - P @ T_past  # on u(k-s..k-1)
        P_xi = np.zeros((p, nxi))
        for d in range(1, s + 1):
            i = s - d
            cols = slice((d - 1) * nw, d * nw)
            P_xi[:, cols] = np.hstack(
                [Pu_win[:, i * m : (i + 1) * m], Py_win[:, i * p : (i + 1) * p] / scale[None, :]]
            )
        P_xi = scale[:, None] * P_xi  # back to raw units
        F_miss = F.copy()
        F_miss[m:nw] = P_xi
        G_miss = np.zeros((nxi, m))
        G_miss[:m] = np.eye(m)
        G_miss[m:nw] = model.D
        return LinearForm(F, G, H, J, F_miss, G_miss)

    # ------------------------------------------------------------ signals
    def initial_state(
        self, u0: NDArray[np.float64], y0: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Register filled with the first sample (plant at rest before t = 0)."""
        u0 = np.asarray(u0, dtype=float)
        y0 = np.asarray(y0, dtype=float)
        if not np.all(np.isfinite(y0)):  # lost entries: the model's output at rest
            m = self.model_
            y0 = np.where(np.isfinite(y0), y0, m.C @ self.rest_state(u0) + m.D @ u0)
        return np.tile(np.concatenate([u0, y0]), self.order_)

    def residuals(self, U: Any, Y: Any) -> NDArray[np.float64]:
        """Residuals of a whole record, ``(n_samples, n_relations_)`` (vectorised FIR).

        Parameters
        ----------
        U : array_like of shape (n_samples, m)
            Known inputs in the order of ``model_.inputs``.
        Y : array_like of shape (n_samples, p)
            Measured outputs in the order of ``model_.outputs``; a NaN marks a
            lost sample (then the streaming loop is run, see the class Notes).

        Returns
        -------
        ndarray of shape (n_samples, n_relations_)
            Equal to looping :meth:`update` over the record after ``reset()``.
        """
        U, Y = self._check_signals(U, Y)
        if U.shape[0] == 0 or not np.all(np.isfinite(Y)):
            return super().residuals(U, Y)
        s = self.order_
        f = self.form_
        n = U.shape[0]
        nw = U.shape[1] + Y.shape[1]
        w = np.hstack([U, Y])
        wp = np.vstack([np.repeat(w[:1], s, axis=0), w])  # the register at rest, then data
        r = wp[s:] @ f.J.T
        for d in range(1, s + 1):
            r += wp[s - d : s - d + n] @ f.H[:, (d - 1) * nw : d * nw].T
        return np.asarray(r, dtype=float)
