r"""Luenberger observer as a residual generator (eqs. 3-5 of the seed paper, discrete time).

The observer runs on the zero-order-hold model of the plant,
:math:`x_{k+1} = A x_k + B u_k`, :math:`y_k = C x_k + D u_k`, in prediction
form (:math:`\hat x_k` is the estimate of :math:`x_k` from the samples up to
:math:`k - 1`):

.. math::

    \hat y_k &= C \hat x_k + D u_k \qquad \text{(4)} \\
    r_k &= y_k - \hat y_k \qquad \text{(3)} \\
    \hat x_{k+1} &= A \hat x_k + B u_k + L (y_k - \hat y_k) \qquad \text{(5)}

The estimation error :math:`e_k = x_k - \hat x_k` of the healthy plant obeys
:math:`e_{k+1} = (A - L C) e_k`, so the residual :math:`r_k = C e_k` dies
out at the rate set by the eigenvalues of :math:`A - L C`; a fault that
enters through the fault matrices E, F of eqs. (1)-(2) keeps it away from
zero.

Two designs of :math:`L`:

* ``"place"`` (:func:`place_observer_gain`): continuous poles :math:`p_i`
  (rad/s) are mapped to :math:`z_i = e^{p_i\,\Delta t}` and placed on the
  discrete pair :math:`(A, C)` by duality, :math:`L^T = \mathrm{place}(A^T,
  C^T, z)`.  A continuous-time gain is never put into the discrete step.
* ``"lmi"`` (:func:`lmi_observer_gain`): a guaranteed decay rate
  :math:`\rho(A - L C) \le \alpha` with, optionally, a bounded gain
  :math:`\lVert L \rVert_2 \le \gamma`, from a linear matrix inequality solved
  with cvxpy.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any, Self

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from fdi.exceptions import ParameterError, ShapeError
from fdi.residuals.base import DiscreteModel, LinearForm, LinearResidualGenerator

__all__ = [
    "DEFAULT_BANDWIDTH_FRACTION",
    "LuenbergerObserver",
    "continuous_poles",
    "design_gain",
    "lmi_observer_gain",
    "observability_rank",
    "observer_form",
    "place_observer_gain",
]

#: Relative spacing of the poles generated from ``bandwidth_hz``.
_BANDWIDTH_SPREAD = 0.2
#: Default observer bandwidth of :class:`LuenbergerObserver`, as a fraction of the
#: sampling rate: ``bandwidth_hz = DEFAULT_BANDWIDTH_FRACTION * fs`` (fs/20).
DEFAULT_BANDWIDTH_FRACTION = 0.05
#: Margin of the decay-rate LMI (its left side must be >= eps I, with P >= I).
_LMI_EPS = 1e-7
#: The LMI is solved for decay * (1 - margin), so that the checked gain meets decay itself.
_LMI_ALPHA_MARGIN = 1e-6
#: Weight of tr(P)/n in the LMI objective (keeps P bounded).
_LMI_TRACE_WEIGHT = 1e-3
#: cvxpy solvers tried, in this order (the first one installed is used).
_LMI_SOLVERS = ("CLARABEL", "SCS")


def _check_pair(A: ArrayLike, C: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Validate the shapes of ``A`` (n, n) and ``C`` (p, n)."""
    A = np.asarray(A, dtype=float)
    C = np.asarray(C, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise ShapeError(
            f"Incompatible dimensions of A; expected a square matrix but found {A.shape}"
        )
    n = A.shape[0]
    if C.ndim != 2 or C.shape[1] != n or C.shape[0] == 0:
        raise ShapeError(
            f"Incompatible dimensions of C; expected (n_outputs, {n}) but found {C.shape}"
        )
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(C))):
        raise ParameterError("A and C must be finite; found NaN or inf")
    return A, C


def observability_rank(A: ArrayLike, C: ArrayLike) -> int:
    r"""Rank of the observability matrix :math:`[C; CA; \dots; CA^{n-1}]` (``control.obsv``).

    Parameters
    ----------
    A : array_like of shape (n, n)
        State matrix.
    C : array_like of shape (p, n)
        Output matrix.

    Returns
    -------
    int
        The rank; the pair is observable when it equals ``n``.
    """
    A, C = _check_pair(A, C)
    return int(np.linalg.matrix_rank(control.obsv(A, C)))


def _require_observable(A: NDArray[np.float64], C: NDArray[np.float64], what: str) -> None:
    n = A.shape[0]
    rank = observability_rank(A, C)
    if rank < n:
        raise ParameterError(
            f"(A, C) is unobservable{what}: observability matrix rank expected {n} but found "
            f"{rank}; no gain L can place every pole of A - L C"
        )


def place_observer_gain(A: ArrayLike, C: ArrayLike, poles: ArrayLike) -> NDArray[np.float64]:
    r"""Observer gain that puts the eigenvalues of :math:`A - L C` at ``poles``.

    By duality, :math:`\mathrm{eig}(A - L C) = \mathrm{eig}(A^T - C^T L^T)`,
    so this is ``control.place(A.T, C.T, poles).T``.  It works for continuous
    or discrete matrices alike: the caller passes the poles in the right plane
    (left half plane for a continuous :math:`A`, unit disc for a discrete
    one).

    Parameters
    ----------
    A : array_like of shape (n, n)
        State matrix.
    C : array_like of shape (p, n)
        Output matrix.
    poles : array_like of shape (n,)
        Desired eigenvalues of :math:`A - L C`; complex ones in conjugate
        pairs.  A pole may be repeated at most ``p`` times (the limit of
        ``control.place``).

    Returns
    -------
    ndarray of shape (n, p)
        The gain :math:`L`.

    Raises
    ------
    ParameterError
        If (A, C) is unobservable (the observability matrix has rank < n), or
        the number of poles is not ``n``, or the poles cannot be placed.
    ShapeError
        If ``A`` or ``C`` has the wrong shape.
    """
    A, C = _check_pair(A, C)
    n = A.shape[0]
    p = np.atleast_1d(np.asarray(poles)).reshape(-1)
    if p.size != n:
        raise ParameterError(
            f"Wrong number of poles; expected {n} (one per state) but found {p.size}"
        )
    if not np.all(np.isfinite(p)):
        raise ParameterError("poles must be finite; found NaN or inf")
    _require_observable(A, C, "")
    try:
        K = control.place(A.T, C.T, p)
    except ValueError as exc:
        raise ParameterError(f"poles {p.tolist()} cannot be placed: {exc}") from exc
    return np.asarray(K, dtype=float).T


def lmi_observer_gain(
    A: ArrayLike, C: ArrayLike, decay: float, gain_bound: float | None = None
) -> NDArray[np.float64]:
    r"""Discrete observer gain with a guaranteed decay rate and, optionally, a bounded norm.

    Finds :math:`P \succ 0` and :math:`Y` with (Boyd, El Ghaoui, Feron and
    Balakrishnan 1994, *Linear Matrix Inequalities in System and Control
    Theory*, SIAM, sec. 5.2 and 10.5, in their discrete-time form)

    .. math::

        \begin{bmatrix} \alpha^2 P & (P A - Y C)^T \\ P A - Y C & P \end{bmatrix}
        \succeq \epsilon I, \qquad P \succeq I,

    and sets :math:`L = P^{-1} Y`.  By the Schur complement the LMI says
    :math:`(A - L C)^T P (A - L C) \preceq \alpha^2 P`, so
    :math:`V(e) = e^T P e` shrinks by :math:`\alpha^2` per step and the
    spectral radius :math:`\rho(A - L C) \le \alpha`.

    Bounded gain: with :math:`P \succeq I`, :math:`\lVert P^{-1} \rVert_2 \le 1`,
    so :math:`\lVert Y \rVert_2 \le \gamma` implies :math:`\lVert L \rVert_2 \le
    \lVert P^{-1} \rVert_2 \lVert Y \rVert_2 \le \gamma`.  This is a
    sufficient condition only (conservative): infeasibility of the LMI does
    not prove that no such gain exists.

    The objective is :math:`\lVert Y \rVert_2 + 10^{-3}\,\mathrm{tr}(P)/n`:
    a small gain (when :math:`A` itself already decays at :math:`\alpha` the
    answer is :math:`L \approx 0`, an open-loop model), with a small weight on
    :math:`\mathrm{tr}(P)` that keeps :math:`P` bounded (on its own,
    :math:`\min \lVert Y \rVert_2` lets :math:`P` drift to condition numbers
    near :math:`10^5` and the solver to inaccurate solutions).  The LMI is
    solved for :math:`\alpha (1 - 10^{-6})` and the returned gain is checked
    against :math:`\alpha` itself, so solver tolerances cannot break the
    guarantee.  Solved with cvxpy using CLARABEL if it is installed, else SCS
    (a fixed order, so the result is deterministic).

    Parameters
    ----------
    A : array_like of shape (n, n)
        Discrete state matrix.
    C : array_like of shape (p, n)
        Output matrix.
    decay : float
        Required bound :math:`\alpha` on the spectral radius, ``0 < decay < 1``.
    gain_bound : float, optional
        Bound :math:`\gamma > 0` on the spectral norm of :math:`L`.

    Returns
    -------
    ndarray of shape (n, p)
        The gain :math:`L`; checked after solving: :math:`\rho(A - L C) \le \alpha`
        and :math:`\lVert L \rVert_2 \le \gamma`.

    Raises
    ------
    ParameterError
        If ``decay`` or ``gain_bound`` is out of range, if the LMI is
        infeasible for them, or if no installed solver could solve it.
    """
    import cvxpy as cp

    A, C = _check_pair(A, C)
    n, ny = A.shape[0], C.shape[0]
    alpha = _check_float("decay", decay)
    if not 0.0 < alpha < 1.0:
        raise ParameterError(f"decay must satisfy 0 < decay < 1; found {decay!r}")
    gamma = None if gain_bound is None else _check_float("gain_bound", gain_bound)
    if gamma is not None and gamma <= 0.0:
        raise ParameterError(f"gain_bound must be > 0; found {gain_bound!r}")
    solver = next((s for s in _LMI_SOLVERS if s in cp.installed_solvers()), None)
    if solver is None:  # pragma: no cover - cvxpy ships with CLARABEL and SCS
        raise ParameterError(
            f"design='lmi' needs one of the cvxpy solvers {', '.join(_LMI_SOLVERS)}; "
            f"found only {', '.join(cp.installed_solvers())}"
        )

    P = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, ny))
    X = P @ A - Y @ C
    a = alpha * (1.0 - _LMI_ALPHA_MARGIN)
    M = cp.bmat([[a**2 * P, X.T], [X, P]])
    # M is symmetric by construction; cvxpy wants the symmetry explicit for ">> 0".
    M = 0.5 * (M + M.T)
    constraints = [M >> _LMI_EPS * np.eye(2 * n), P >> np.eye(n)]
    gain = cp.sigma_max(Y)
    if gamma is not None:
        constraints.append(gain <= gamma)
    problem = cp.Problem(cp.Minimize(gain + _LMI_TRACE_WEIGHT * cp.trace(P) / n), constraints)
    what = f"decay = {alpha:g}" + ("" if gamma is None else f" and gain_bound = {gamma:g}")
    try:
        with warnings.catch_warnings():
            # An inaccurate solution is not trusted blindly: it is checked below.
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            problem.solve(solver=solver)
    except cp.error.SolverError as exc:  # pragma: no cover - solver crash
        raise ParameterError(f"The observer LMI for {what} could not be solved: {exc}") from exc
    if problem.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE) or P.value is None:
        rank = observability_rank(A, C)
        hint = "" if rank == n else f"; (A, C) is unobservable (rank {rank} < {n})"
        raise ParameterError(
            f"The observer LMI is infeasible for {what} (solver {solver}, status "
            f"{problem.status}){hint}: relax decay (closer to 1) or gain_bound (the LMI is a "
            "sufficient condition; a badly scaled model can also make it numerically infeasible)"
        )
    L = np.linalg.solve(np.asarray(P.value), np.asarray(Y.value))
    rho = float(np.max(np.abs(np.linalg.eigvals(A - L @ C))))
    norm = float(np.linalg.norm(L, 2))
    if rho > alpha or (gamma is not None and norm > gamma):
        raise ParameterError(
            f"The observer LMI for {what} was solved only inaccurately (solver {solver}, status "
            f"{problem.status}): found spectral radius {rho:.6g} and ||L||_2 = {norm:.6g}"
        )
    return np.asarray(L, dtype=float)


def _check_float(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ParameterError(f"{name} must be a real number; found {value!r}")
    v = float(value)
    if not np.isfinite(v):
        raise ParameterError(f"{name} must be finite; found {value!r}")
    return v


def continuous_poles(
    poles: ArrayLike | None, bandwidth_hz: float | None, n: int, fs: float
) -> NDArray[np.complex128]:
    r"""Continuous observer poles (rad/s) from ``poles`` or ``bandwidth_hz`` (exactly one).

    ``bandwidth_hz`` gives the real poles
    :math:`-2\pi f_{bw} \cdot [1, 1.2, 1.4, \dots]` (distinct, so ``place``
    accepts them with a single output).

    Parameters
    ----------
    poles : array_like of shape (n,), optional
        Continuous poles in rad/s, in the open left half plane, complex ones in
        conjugate pairs, below the Nyquist rate :math:`|\mathrm{Im}\,p| < \pi f_s`.
    bandwidth_hz : float, optional
        Observer bandwidth in Hz.
    n : int
        Number of states (poles needed).
    fs : float
        Sampling rate of the discrete model, Hz.

    Returns
    -------
    ndarray of shape (n,)
        The poles (complex dtype).
    """
    if (poles is None) == (bandwidth_hz is None):
        found = "both" if poles is not None else "neither"
        raise ParameterError(
            f"Give exactly one of poles and bandwidth_hz for design='place'; found {found}"
        )
    if bandwidth_hz is not None:
        bw = _check_float("bandwidth_hz", bandwidth_hz)
        if bw <= 0.0:
            raise ParameterError(f"bandwidth_hz must be > 0; found {bandwidth_hz!r}")
        if bw >= 0.5 * fs:
            raise ParameterError(
                f"bandwidth_hz must be below the Nyquist frequency fs/2 = {0.5 * fs:g} Hz; "
                f"found {bw:g}"
            )
        return np.asarray(
            -2.0 * np.pi * bw * (1.0 + _BANDWIDTH_SPREAD * np.arange(n)), dtype=complex
        )
    try:
        p = np.atleast_1d(np.asarray(poles, dtype=complex)).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"poles must be a sequence of numbers; found {poles!r}") from exc
    if p.size != n:
        raise ParameterError(
            f"Wrong number of poles; expected {n} (one per state) but found {p.size}"
        )
    if not np.all(np.isfinite(p)):
        raise ParameterError("poles must be finite; found NaN or inf")
    if np.any(p.real >= 0.0):
        raise ParameterError(
            "poles are continuous (rad/s) and must have a negative real part (a stable "
            f"observer); found {p.tolist()}"
        )
    if np.any(np.abs(p.imag) >= np.pi * fs):
        raise ParameterError(
            f"poles must have |imag| < pi fs = {np.pi * fs:g} rad/s (below Nyquist) to map "
            f"to z = exp(p dt) without aliasing; found {p.tolist()}"
        )
    if not np.allclose(np.sort_complex(p), np.sort_complex(p.conj()), rtol=1e-12, atol=0.0):
        raise ParameterError(f"complex poles must come in conjugate pairs; found {p.tolist()}")
    return p


def design_gain(
    model: DiscreteModel,
    *,
    design: str,
    poles: ArrayLike | None,
    bandwidth_hz: float | None,
    decay: float | None,
    gain_bound: float | None,
    C: NDArray[np.float64] | None = None,
    what: str = "",
) -> NDArray[np.float64]:
    """Observer gain on a discrete model (shared by the observer and the banks).

    Parameters
    ----------
    model : DiscreteModel
        The discrete model.
    design : {"place", "lmi"}
        Design mode (see :class:`LuenbergerObserver`).
    poles, bandwidth_hz, decay, gain_bound
        As in :class:`LuenbergerObserver`.
    C : ndarray, optional
        Output matrix to design on (default ``model.C``): the rows a
        sub-observer of a bank uses.
    what : str
        Text naming the observer in error messages.

    Returns
    -------
    ndarray of shape (n, p)
        The gain.
    """
    C = model.C if C is None else C
    if design == "place":
        if decay is not None or gain_bound is not None:
            raise ParameterError(
                "decay and gain_bound are used only with design='lmi'; found "
                f"decay={decay!r}, gain_bound={gain_bound!r} with design='place'"
            )
        p = continuous_poles(poles, bandwidth_hz, model.nx, 1.0 / model.dt)
        _require_observable(model.A, C, what)
        z = np.exp(p * model.dt)  # continuous pole p -> discrete pole exp(p dt) (ZOH)
        return place_observer_gain(model.A, C, z)
    if design == "lmi":
        if poles is not None or bandwidth_hz is not None:
            raise ParameterError(
                "poles and bandwidth_hz are used only with design='place'; found "
                f"poles={poles!r}, bandwidth_hz={bandwidth_hz!r} with design='lmi'"
            )
        if decay is None:
            raise ParameterError("design='lmi' needs decay (0 < decay < 1); found None")
        try:
            return lmi_observer_gain(model.A, C, decay, gain_bound)
        except ParameterError as exc:
            if not what:
                raise
            raise ParameterError(f"{exc} ({what.strip()})") from exc
    raise ParameterError(f"Unknown design {design!r}; expected 'place' or 'lmi'")


class LuenbergerObserver(LinearResidualGenerator):
    r"""Discrete Luenberger observer; the residual is the output-estimation error.

    Equations (3)-(5) of the seed paper on the zero-order-hold model
    (module docstring):

    .. math::

        r_k = y_k - C \hat x_k - D u_k, \qquad
        \hat x_{k+1} = A \hat x_k + B u_k + L r_k

    As a :class:`~fdi.residuals.base.LinearForm` of :math:`w = [u; y]`:
    :math:`F = A - L C`, :math:`G = [B - L D,\ L]`, :math:`H = -C`,
    :math:`J = [-D,\ I]`; a lost sample (NaN in ``y``) is predicted with the
    model alone, :math:`\hat x_{k+1} = A \hat x_k + B u_k`.

    Parameters
    ----------
    fs : float, optional
        Sampling rate in Hz; required to design on a :class:`~fdi.plants.Plant`
        or a continuous ``StateSpace`` (discretised with a zero-order hold).
    design : {"place", "lmi"}
        ``"place"``: pole placement at ``poles`` or from ``bandwidth_hz``
        (at most one of them; with neither, the default bandwidth of
        ``bandwidth_hz``).  ``"lmi"``: spectral radius of
        :math:`A - L C` at most ``decay``, with :math:`\lVert L \rVert_2 \le`
        ``gain_bound`` if given (:func:`lmi_observer_gain`).
    poles : array_like of shape (n_states,), optional
        *Continuous* observer poles in rad/s (left half plane); each is
        mapped to the discrete pole :math:`z = e^{p\,\Delta t}`.
    bandwidth_hz : float, optional
        Observer bandwidth: continuous poles
        :math:`-2\pi f_{bw} \cdot [1, 1.2, 1.4, \dots]`.  Default (with
        ``design="place"`` and no ``poles``):
        :data:`DEFAULT_BANDWIDTH_FRACTION` times the model's sampling rate,
        :math:`f_{bw} = f_s / 20` (see Notes).
    decay : float, optional
        For ``design="lmi"``: required bound on the discrete spectral radius,
        ``0 < decay < 1`` (the error shrinks at least by this factor per sample).
    gain_bound : float, optional
        For ``design="lmi"``: bound on the spectral norm of ``L``.
    inputs, outputs : sequence of str, optional
        Names of the model inputs and outputs to use (default: all).

    Attributes
    ----------
    L_ : ndarray of shape (n_states, n_outputs)
        Observer gain of the discrete step.
    bandwidth_hz_ : float or None
        The bandwidth designed with (``bandwidth_hz`` or its default); None
        when ``poles`` or ``design="lmi"`` set the gain.
    poles_ : ndarray of shape (n_states,)
        Discrete eigenvalues of :math:`A - L C`.
    model_ : DiscreteModel
        The discrete model designed on.
    form_ : LinearForm
        The filter of ``[u; y]`` that computes the residuals.
    residual_names_ : tuple of str
        The output names: one residual per output.
    missing_ : bool
        Whether the last streaming step had a lost sample.

    Notes
    -----
    Default bandwidth: :math:`f_{bw} = f_s/20`, with :math:`f_s = 1/\Delta t`
    of the discrete model (``fs``, or the ``dt`` of a discrete
    ``StateSpace``).  It depends on the sampling rate only, so it is valid
    for any plant: the slowest pole sits a decade below the Nyquist
    frequency (discrete pole :math:`e^{-2\pi/20} = 0.73`) and the fastest
    of the :math:`n`, :math:`(1 + 0.2(n-1)) f_s/20`, stays below Nyquist
    for up to 45 states, so the ZOH map :math:`z = e^{p\Delta t}` does not
    alias; the estimation error decays with a time constant of at most
    :math:`20/(2\pi) \approx 3.2` samples.  The
    maxon motor at 2 kHz gets 100 Hz, between its mechanical (36 Hz) and
    electrical (577 Hz) poles; the three-tank system at 1 Hz gets 0.05 Hz,
    8.6 times its fastest pole.  A chosen ``bandwidth_hz`` or ``poles``
    trades noise on the residual (faster) against fault sensitivity at low
    frequency (slower).

    Examples
    --------
    >>> from fdi.plants.dc_motor import DCMotor
    >>> obs = LuenbergerObserver(fs=2000.0, bandwidth_hz=50.0).fit(DCMotor())
    >>> obs.residual_names_
    ('current', 'speed')
    """

    def __init__(
        self,
        *,
        fs: float | None = None,
        design: str = "place",
        poles: Sequence[complex] | NDArray[Any] | None = None,
        bandwidth_hz: float | None = None,
        decay: float | None = None,
        gain_bound: float | None = None,
        inputs: Sequence[str] | None = None,
        outputs: Sequence[str] | None = None,
    ) -> None:
        self.fs = fs
        self.design = design
        self.poles = poles
        self.bandwidth_hz = bandwidth_hz
        self.decay = decay
        self.gain_bound = gain_bound
        self.inputs = inputs
        self.outputs = outputs

    def fit(self, plant: Any, U: Any = None, Y: Any = None) -> Self:
        """Design the observer gain on ``plant``.

        Parameters
        ----------
        plant : Plant or control.StateSpace
            A plant (with ``fs``), a discrete ``StateSpace``, or a continuous
            ``StateSpace`` (with ``fs``; discretised with a zero-order hold by
            ``control.c2d``).
        U, Y : ignored
            Present for the scikit-learn API; the design uses the model only.

        Returns
        -------
        LuenbergerObserver
            ``self``, fitted.
        """
        self._fit_model(plant, self.fs, self.inputs, self.outputs)
        self.residual_names_ = tuple(self.model_.outputs)
        return self

    def _design(self, model: DiscreteModel) -> LinearForm:
        bandwidth = self.bandwidth_hz
        if self.design == "place" and self.poles is None and bandwidth is None:
            bandwidth = DEFAULT_BANDWIDTH_FRACTION / model.dt
        self.bandwidth_hz_ = bandwidth if self.design == "place" else None
        L = design_gain(
            model,
            design=self.design,
            poles=self.poles,
            bandwidth_hz=bandwidth,
            decay=self.decay,
            gain_bound=self.gain_bound,
        )
        self.L_ = L
        self.poles_ = np.linalg.eigvals(model.A - L @ model.C)
        return observer_form(model, L)

    def initial_state(
        self, u0: NDArray[np.float64], y0: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Start at the model's steady state under the first input ``u0``.

        ``y0`` is not used: a record that starts at rest (as
        :func:`fdi.simulate.simulate` does) then gives a zero residual from
        the first sample on.
        """
        return self.rest_state(u0)


def observer_form(model: DiscreteModel, L: NDArray[np.float64]) -> LinearForm:
    r"""Return the :class:`~fdi.residuals.base.LinearForm` of a prediction-form observer.

    .. math::

        \hat x_{k+1} = (A - L C) \hat x_k + [B - L D,\ L]\, w_k, \qquad
        r_k = -C \hat x_k + [-D,\ I]\, w_k, \qquad w_k = [u_k; y_k]

    Parameters
    ----------
    model : DiscreteModel
        The discrete model.
    L : ndarray of shape (n_states, n_outputs)
        The gain.

    Returns
    -------
    LinearForm
        The filter; a lost sample is predicted by :math:`\hat x_{k+1} = A \hat x_k + B u_k`.
    """
    A, B, C, D = model.A, model.B, model.C, model.D
    ny = C.shape[0]
    if L.shape != (model.nx, ny):
        raise ShapeError(
            f"Incompatible dimensions of L; expected {(model.nx, ny)} but found {L.shape}"
        )
    return LinearForm(
        F=A - L @ C,
        G=np.hstack([B - L @ D, L]),
        H=-C,
        J=np.hstack([-D, np.eye(ny)]),
        F_miss=A,
        G_miss=B,
    )
