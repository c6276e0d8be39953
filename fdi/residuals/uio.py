r"""Full-order unknown-input observer (UIO), discrete time.

The model is :math:`x_{k+1} = A x_k + B u_k + E d_k`, :math:`y_k = C x_k + D u_k`
with known inputs :math:`u` and unknown inputs :math:`d` (for the DC motor:
the load torque, which real drives rarely measure).  The observer of Chen
and Patton [1]_ (ch. 3, the full-order UIO)

.. math::

    z_{k+1} &= F z_k + T B u_k + K \tilde y_k, \qquad
    \hat x_k = z_k + H \tilde y_k, \qquad \tilde y_k = y_k - D u_k, \\
    H &= E (CE)^{+}, \quad T = I - HC, \quad A_1 = T A, \\
    F &= A_1 - K_1 C, \quad K_2 = F H, \quad K = K_1 + K_2

has the estimation error :math:`e = x - \hat x` with
:math:`e_{k+1} = F e_k`, *whatever* :math:`d` does, and the residual
(eqs. 3-4 of the seed paper)

.. math::

    r_k = \tilde y_k - C \hat x_k = (I - CH)\,\tilde y_k - C z_k = C e_k

is decoupled from the unknown input.  It exists iff
:math:`\operatorname{rank}(CE) = \operatorname{rank}(E)` and
:math:`(C, A_1)` is detectable; :math:`K_1` places the observable modes of
:math:`(C, A_1)` (pole placement on the dual pair, ``control.place``).  As a
*residual* generator it also needs :math:`\operatorname{rank}(CE) < p`:
otherwise :math:`I - CH = 0` and :math:`CT = 0`, so :math:`r \equiv 0`
(e.g. the DC motor with one sensor and the load unknown; in discrete time
:math:`CE \ne 0` there even for the current sensor, through the
zero-order hold).

References
----------
.. [1] J. Chen and R. J. Patton, *Robust Model-Based Fault Diagnosis for
   Dynamic Systems*, Kluwer, 1999, ch. 3 (full-order UIO; existence
   conditions).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import control
import numpy as np
from numpy.typing import NDArray

from fdi._validation import check_positive
from fdi.exceptions import ParameterError
from fdi.residuals.base import DiscreteModel, LinearForm, LinearResidualGenerator, discrete_model

__all__ = ["UnknownInputObserver"]

#: Relative singular-value level below which a direction of the observability
#: matrix of (C, A1) counts as unobservable (placing it would need gains ~ 1 / level).
_OBSERVABLE_RTOL = 1e-10
#: Default observer bandwidth as a fraction of the sampling rate.
_DEFAULT_BANDWIDTH_FRACTION = 1.0 / 20.0


def _fmt(z: complex) -> str:
    """Format a mode: real if its imaginary part is zero."""
    z = complex(z)
    return f"{z.real:.6g}" if z.imag == 0.0 else f"{z.real:.6g}{z.imag:+.6g}j"


def _butterworth(n: int, wc: float) -> NDArray[np.complex128]:
    """Continuous Butterworth pole pattern of order ``n`` and radius ``wc`` (left half plane)."""
    out = []
    for k in range(n // 2):
        theta = math.pi * (2 * k + n + 1) / (2 * n)
        p = complex(wc * math.cos(theta), wc * math.sin(theta))
        out += [p, p.conjugate()]
    if n % 2:
        out.append(complex(-wc, 0.0))
    return np.asarray(out, dtype=complex)


def _exact_pairs(z: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """Make conjugate pairs exact (``control.place`` compares them exactly).

    ``z`` is known to be closed under conjugation to rounding; each value with
    a positive imaginary part is kept with its exact conjugate, the values
    with a negligible imaginary part become real.
    """
    tol = 1e-12 * max(1.0, float(np.max(np.abs(z)))) if z.size else 0.0
    real = [complex(v.real, 0.0) for v in z if abs(v.imag) <= tol]
    upper = [complex(v) for v in z if v.imag > tol]
    out = real + [w for v in upper for w in (v, v.conjugate())]
    return np.asarray(out, dtype=complex)


class UnknownInputObserver(LinearResidualGenerator):
    r"""Full-order unknown-input observer (Chen and Patton, ch. 3), discrete form.

    See the module docstring for the equations.

    Parameters
    ----------
    fs : float, optional
        Sampling rate in Hz; required when ``fit`` is given a Plant.
    unknown_inputs : sequence of str
        Model inputs whose values are unknown (default ``("load",)``).  Their
        columns of :math:`B` form :math:`E`; they are not known inputs.
    poles : sequence of complex, optional
        *Continuous-time* observer poles (rad/s, negative real parts,
        complex ones in conjugate pairs), one per observable mode of
        :math:`(C, A_1)`; mapped to :math:`z = e^{p\,dt}`.
    bandwidth_hz : float, optional
        Alternative to ``poles``: a Butterworth pattern of radius
        :math:`2 \pi f_{bw}` (below the Nyquist frequency).  If neither is
        given: ``fs / 20`` (100 Hz at the motor's 2 kHz: faster than its
        4.7 ms mechanical mode, slower than its 0.26 ms electrical one).
    inputs : sequence of str, optional
        Known inputs (default: every model input not in ``unknown_inputs``).
    outputs : sequence of str, optional
        Outputs to use (default: all).

    Attributes
    ----------
    E_ : ndarray of shape (n, q)
        Unknown-input distribution (columns of the discrete :math:`B`).
    H_, T_ : ndarray of shapes (n, p) and (n, n)
        :math:`H = E (CE)^+`, :math:`T = I - HC`.
    A1_ : ndarray of shape (n, n)
        :math:`A_1 = T A`.
    K1_, K2_, K_ : ndarray of shape (n, p)
        Gains, :math:`K_2 = F H`, :math:`K = K_1 + K_2`.
    F_ : ndarray of shape (n, n)
        :math:`F = A_1 - K_1 C`, the error dynamics.
    poles_ : ndarray of shape (n,)
        Eigenvalues of ``F_`` (discrete).
    unobservable_modes_ : ndarray
        The unobservable modes of :math:`(C, A_1)` (discrete), kept in ``F_``.
    unknown_inputs_ : tuple of str
        Names of the unknown inputs.
    residual_names_ : tuple of str
        The output names: residual :math:`j` is the output error of output :math:`j`.
    model_ : DiscreteModel
        The discrete model with the known inputs only.
    form_ : LinearForm
        The observer as an LTI filter of ``[u; y]``.

    Notes
    -----
    *Discrete form.* Chen and Patton derive the UIO in continuous time; the
    discrete-time observer has the same matrices.  With
    :math:`e_k = x_k - \hat x_k = T x_k - z_k` (since :math:`\tilde y = Cx`):
    :math:`e_{k+1} = T A x_k + T E d_k - F z_k - K C x_k`.  :math:`T E = 0`
    because :math:`(CE)^+ CE` is the projector onto the row space of
    :math:`E` when :math:`\operatorname{rank}(CE) = \operatorname{rank}(E)`;
    and :math:`TA - FT - KC = (TA - K_1 C) H C - K_2 C = FHC - K_2 C = 0`,
    so :math:`e_{k+1} = F e_k`, stable iff every eigenvalue of :math:`F`
    lies strictly inside the unit circle.

    *Feedthrough.* :math:`D \ne 0` on the known inputs is handled by
    :math:`\tilde y = y - D u`; an unknown input with a nonzero column of
    :math:`D` reaches the outputs directly and is refused.

    *Start.* The observer starts at the equilibrium of the first sample: the
    unknown input is taken constant before :math:`t = 0`, equal to the
    least-squares value that explains :math:`y_0` at rest,
    :math:`x = (I - A)^{-1} (B u_0 + E d)`, :math:`\tilde y_0 = C x` (zero if
    :math:`y_0` agrees with zero unknown input; fitted to the outputs of
    :math:`y_0` that are not lost; zero when all are lost or :math:`I - A` is
    singular); then :math:`z_0 = T x`.  The records
    of this project start at equilibrium, so the residual is zero from the
    first sample of a healthy, noiseless record.

    *Lost samples.* The internal state is :math:`[z_k; q_k]`, where
    :math:`q` holds :math:`\tilde y` of the last valid sample.  At a sample
    with a NaN in ``y`` the residual is NaN and the observer is fed the
    prediction :math:`\hat{\tilde y}_k = C z_k + CH q_k`: the part
    :math:`(I - CH)\tilde y = C z + Ce` the model predicts, plus the part
    along :math:`CE`, which only the unknown input decides, held from the
    last valid sample.
    """

    def __init__(
        self,
        fs: float | None = None,
        unknown_inputs: Sequence[str] = ("load",),
        poles: Any = None,
        bandwidth_hz: float | None = None,
        inputs: Any = None,
        outputs: Any = None,
    ) -> None:
        self.fs = fs
        self.unknown_inputs = unknown_inputs
        self.poles = poles
        self.bandwidth_hz = bandwidth_hz
        self.inputs = inputs
        self.outputs = outputs

    # ------------------------------------------------------------------ fit
    def fit(self, plant: Any, U: Any = None, Y: Any = None) -> UnknownInputObserver:
        r"""Design the observer on ``plant``.

        Parameters
        ----------
        plant : control.StateSpace or Plant
            A discrete ``StateSpace``, or a Plant (then ``fs`` is required).
        U, Y : ignored
            Present for the scikit-learn ``fit`` signature.

        Returns
        -------
        UnknownInputObserver
            ``self``.

        Raises
        ------
        ParameterError
            If an unknown input is not a model input or is also named a
            known input, no known input is left, an unknown input reaches
            the outputs directly (:math:`D`), the unknown input is not
            decoupleable (:math:`\operatorname{rank}(CE) < \operatorname{rank}(E)`),
            :math:`(C, A_1)` is not detectable (the message names the mode),
            the residual would be identically zero
            (:math:`\operatorname{rank}(CE) = p`), or ``poles``/``bandwidth_hz`` are invalid.
        TypeError
            If ``unknown_inputs`` is a string or not a sequence of names.
        """
        unknown = self.unknown_inputs
        if isinstance(unknown, str):
            raise TypeError(
                f"unknown_inputs must be a sequence of names; found the string {unknown!r}"
            )
        try:
            unknown = tuple(unknown)
        except TypeError:
            raise TypeError(
                f"unknown_inputs must be a sequence of names; found {type(unknown).__name__}"
            ) from None
        if not all(isinstance(name, str) for name in unknown):
            raise TypeError(f"unknown_inputs must be a sequence of str; found {unknown!r}")
        if self.poles is not None and self.bandwidth_hz is not None:
            raise ParameterError(
                "give either poles or bandwidth_hz, not both; found "
                f"poles={self.poles!r} and bandwidth_hz={self.bandwidth_hz!r}"
            )
        if self.bandwidth_hz is not None:
            check_positive("bandwidth_hz", self.bandwidth_hz)
        full = discrete_model(plant, self.fs, outputs=self.outputs)
        for name in unknown:
            if name not in full.inputs:
                raise ParameterError(
                    f"Unknown input {name!r} in unknown_inputs is not a model input; "
                    f"expected one of {', '.join(full.inputs)}"
                )
        if self.inputs is None:
            known = [name for name in full.inputs if name not in unknown]
        else:
            if isinstance(self.inputs, str):
                raise TypeError(
                    f"inputs must be a sequence of names; found the string {self.inputs!r}"
                )
            known = list(self.inputs)
            both = [name for name in known if name in unknown]
            if both:
                raise ParameterError(
                    f"input {both[0]!r} is declared unknown (unknown_inputs); it cannot "
                    "also be a known input"
                )
        if not known:
            raise ParameterError(
                f"no known input is left: all of {', '.join(full.inputs)} are in unknown_inputs"
            )
        idx = [full.inputs.index(name) for name in unknown]
        DE = full.D[:, idx]
        if np.any(DE != 0.0):
            j = int(np.argmax(np.any(DE != 0.0, axis=0)))
            raise ParameterError(
                f"unknown input {unknown[j]!r} reaches the outputs directly (nonzero column "
                "of D); the full-order UIO needs D = 0 for the unknown inputs"
            )
        self.unknown_inputs_ = unknown
        self.E_ = full.B[:, idx]
        self._fit_model(plant, self.fs, known, self.outputs)
        return self

    def _observer_poles(self, n_obs: int, dt: float) -> NDArray[np.complex128]:
        """Discrete poles for the ``n_obs`` observable modes."""
        if self.poles is None:
            bw = (
                _DEFAULT_BANDWIDTH_FRACTION / dt
                if self.bandwidth_hz is None
                else float(self.bandwidth_hz)
            )
            if bw >= 0.5 / dt:
                raise ParameterError(
                    f"bandwidth_hz must be below the Nyquist frequency fs/2 = {0.5 / dt:g} Hz; "
                    f"found {bw:g}"
                )
            pc = _butterworth(n_obs, 2.0 * math.pi * bw)
        else:
            pc = np.atleast_1d(np.asarray(self.poles, dtype=complex)).reshape(-1)
            if pc.shape != (n_obs,):
                raise ParameterError(
                    f"Incompatible number of poles; expected {n_obs} (the observable modes "
                    f"of (C, A1)) but found {pc.size}"
                )
            if not np.all(np.isfinite(pc)) or np.any(pc.real >= 0.0):
                raise ParameterError(
                    "poles must be finite continuous-time poles with negative real parts; "
                    f"found {pc.tolist()}"
                )
            if np.any(np.abs(pc.imag) >= math.pi / dt):
                raise ParameterError(
                    "poles must have |imaginary part| below the Nyquist rate pi * fs = "
                    f"{math.pi / dt:g} rad/s (else they alias); found {pc.tolist()}"
                )
            if not np.allclose(np.sort_complex(pc), np.sort_complex(pc.conj())):
                raise ParameterError(
                    f"complex poles must come in conjugate pairs; found {pc.tolist()}"
                )
        return _exact_pairs(np.asarray(np.exp(pc * dt), dtype=complex))

    def _design(self, model: DiscreteModel) -> LinearForm:
        A, B, C, D = model.A, model.B, model.C, model.D
        E = self.E_
        n = model.nx
        p = C.shape[0]
        CE = C @ E
        rank_E = int(np.linalg.matrix_rank(E)) if E.size else 0
        rank_CE = int(np.linalg.matrix_rank(CE)) if CE.size else 0
        if rank_CE < rank_E:
            raise ParameterError(
                f"the unknown input is not decoupleable: rank(CE)={rank_CE} < "
                f"rank(E)={rank_E} for unknown inputs {', '.join(self.unknown_inputs_)} "
                f"and outputs {', '.join(model.outputs)}"
            )
        H = E @ np.linalg.pinv(CE) if E.size else np.zeros((n, p))
        T = np.eye(n) - H @ C
        A1 = T @ A

        # Observability staircase of (C, A1): V_o spans the observable directions, V_u the
        # unobservable subspace (A1-invariant), so in [V_o, V_u] coordinates
        # A1 = [[A_o, 0], [A_21, A_u]] and C = [C_o, 0].
        Ob = np.vstack([C @ np.linalg.matrix_power(A1, k) for k in range(n)])
        _, sv, Vt = np.linalg.svd(Ob)
        r = int(np.sum(sv > _OBSERVABLE_RTOL * sv[0])) if sv.size and sv[0] > 0 else 0
        Vo, Vu = Vt[:r].T, Vt[r:].T
        unobs = np.linalg.eigvals(Vu.T @ A1 @ Vu) if n - r else np.empty(0, dtype=complex)
        for lam in unobs:
            if abs(lam) >= 1.0:
                raise ParameterError(
                    f"(C, A1) is not detectable: its unobservable mode z = {_fmt(lam)} "
                    f"(|z| = {abs(lam):.6g}) is not strictly inside the unit circle, and no "
                    "gain K1 can move it (an invariant zero of the unknown input to the "
                    "outputs); measure other outputs or declare fewer unknown inputs"
                )
        if rank_CE >= p:
            raise ParameterError(
                f"the residual would be identically zero: rank(CE)={rank_CE} equals the number "
                f"of outputs p={p} ({', '.join(model.outputs)}), so decoupling the unknown "
                "input uses up every output; measure more outputs than unknown-input "
                "directions"
            )
        K1 = np.zeros((n, p))
        if r == n:  # observable: place on (A1, C) directly
            zp = self._observer_poles(n, model.dt)
            K1 = np.asarray(control.place(A1.T, C.T, zp), dtype=float).T
        elif r:  # detectable: place the observable block, keep the unobservable modes
            Ao = Vo.T @ A1 @ Vo
            Co = C @ Vo
            zp = self._observer_poles(r, model.dt)
            Lo = np.asarray(control.place(Ao.T, Co.T, zp), dtype=float).T
            K1 = Vo @ Lo
        F = A1 - K1 @ C
        K2 = F @ H
        K = K1 + K2

        self.H_ = H
        self.T_ = T
        self.A1_ = A1
        self.K1_ = K1
        self.K2_ = K2
        self.K_ = K
        self.F_ = F
        self.poles_ = np.linalg.eigvals(F)
        self.unobservable_modes_ = unobs
        self.residual_names_ = tuple(model.outputs)

        # LinearForm on w = [u; y], state xi = [z; q] (q = y - D u of the last valid sample).
        m = B.shape[1]
        I_CH = np.eye(p) - C @ H
        Ff = np.zeros((n + p, n + p))
        Ff[:n, :n] = F
        Gf = np.zeros((n + p, m + p))
        Gf[:n, :m] = T @ B - K @ D
        Gf[:n, m:] = K
        Gf[n:, :m] = -D
        Gf[n:, m:] = np.eye(p)
        Hf = np.hstack([-C, np.zeros((p, p))])
        Jf = np.hstack([-I_CH @ D, I_CH])
        # Lost sample: feed y_tilde_hat = C z + CH q; q is held.
        Fm = np.zeros((n + p, n + p))
        Fm[:n, :n] = F + K @ C
        Fm[:n, n:] = K @ C @ H
        Fm[n:, n:] = np.eye(p)
        Gm = np.zeros((n + p, m))
        Gm[:n] = T @ B
        return LinearForm(Ff, Gf, Hf, Jf, Fm, Gm)

    # ------------------------------------------------------------ signals
    def initial_state(
        self, u0: NDArray[np.float64], y0: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Equilibrium of the first sample (class Notes): ``[T x; y0 - D u0]``."""
        mdl = self.model_
        u0 = np.asarray(u0, dtype=float)
        y0 = np.asarray(y0, dtype=float)
        n = mdl.nx
        E = self.E_
        try:
            M = np.linalg.inv(np.eye(n) - mdl.A)
        except np.linalg.LinAlgError:  # integrator in the plant: start at zero
            M = None
        seen = np.isfinite(y0)
        if M is None:
            x = np.zeros(n)
        else:
            x = M @ mdl.B @ u0
            if E.size and np.any(seen):  # least squares on the outputs not lost
                gap = (y0 - mdl.D @ u0 - mdl.C @ x)[seen]
                d = np.linalg.lstsq((mdl.C @ M @ E)[seen], gap, rcond=None)[0]
                x = x + M @ E @ d
        q0 = np.where(seen, y0 - mdl.D @ u0, mdl.C @ x)
        return np.concatenate([self.T_ @ x, q0])
