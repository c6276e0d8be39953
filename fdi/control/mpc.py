r"""Model predictive speed control with voltage, slew and current limits (cvxpy, OSQP).

At every sample the controller solves the quadratic programme (Maciejowski,
*Predictive Control with Constraints*, 2002, ch. 2-3; Rawlings, Mayne and
Diehl, *Model Predictive Control*, 2nd ed., 2017, sec. 1.5 for the offset-free
disturbance model)

.. math::

    \min_{v, \sigma}\ & \sum_{j=1}^{N} \left(\frac{\omega_j - r}{\omega_s}\right)^2
      + \rho \sum_{j=0}^{N-1} \left(\frac{v_j - v_{j-1}}{V_s}\right)^2
      + \mu \sum_{j=1}^{N} \sigma_j \\
    \text{s.t.}\ & x_{j+1} = A x_j + \hat\eta\, b_v v_j + b_T \hat T, \quad x_0 = \hat x_k, \\
    & |v_j| \le V_{max}, \quad |v_0 - v_{-1}| \le \Delta V_{max}, \quad
      |i_{j}| \le I_{max} + \sigma_j, \quad \sigma_j \ge 0,

on the exact ZOH model :math:`x = (i, \omega)` of the motor, with
:math:`v_{-1}` the previous command, the current limit soft (an exact
:math:`\ell_1` penalty :math:`\mu`, so the programme is always feasible), and
applies :math:`v_0` (receding horizon).  The state :math:`\hat x_k` and the
load :math:`\hat T` come from a Luenberger observer of the load-augmented
model (:func:`~fdi.control.estimators.augmented_motor_model`) on the
measured speed, driven by the applied voltage :math:`\hat\eta v`; the load
state makes the speed tracking offset-free.  :math:`\hat\eta` (drive
effectiveness), :math:`V_{max}`, :math:`\Delta V_{max}`, :math:`I_{max}`,
:math:`\hat x_k`, :math:`\hat T`, :math:`r` and :math:`v_{-1}` are
``cvxpy.Parameter`` objects: the problem is built and canonicalised once
(DPP) and each step only changes parameter values and re-solves, warm
started from the previous solution.  The wall time of every solve is kept in
``solve_times_ns_`` (``time.perf_counter_ns`` around ``Problem.solve``).
"""

from __future__ import annotations

import math
import time
import warnings
from typing import Any

import numpy as np

from fdi._validation import check_finite_number, check_positive
from fdi.control.estimators import StateEstimate, augmented_motor_model
from fdi.control.pid import _reference
from fdi.exceptions import ParameterError
from fdi.residuals.luenberger import LuenbergerObserver

__all__ = ["MPCController"]


def _value(parameter: Any) -> float:
    """Return the value of a scalar ``cvxpy.Parameter`` as a float."""
    return float(np.asarray(parameter.value, dtype=float))


#: Solvers accepted, in the order cvxpy names them.
_SOLVERS = ("OSQP", "CLARABEL")


class MPCController:
    r"""Receding-horizon speed controller for a DC motor (module docstring).

    Parameters
    ----------
    motor : DCMotor
        The motor (its ``state_space(fs)`` and ``params``).
    fs : float
        Sampling rate in Hz.
    horizon : int
        :math:`N`, samples.
    rho : float
        Weight of the command moves.
    current_limit : float, optional
        :math:`I_{max}` in A (default 3x the rated current).
    voltage_limit : float, optional
        :math:`V_{max}` in V (default the rated voltage).
    slew_limit : float, optional
        :math:`\Delta V_{max}`, the largest step of the command between
        samples, V (default: unlimited, i.e. :math:`2 V_{max}`).
    penalty : float
        :math:`\mu`, weight of the current-limit violation.
    observer_hz : float
        Bandwidth of the state and load observer.
    measured : tuple of str
        Channels the observer corrects with, among ``("current", "speed")``;
        :meth:`update` takes ``y`` as a sequence in this order (a float when
        only one channel is used, e.g. ``("speed",)`` for
        :func:`fdi.simulate.simulate`, which feeds back the speed alone).
        Current and speed together give a far better state estimate at a
        given SNR (the current-limit prediction relies on it).
    solver : {"OSQP", "CLARABEL"}
        cvxpy solver.
    eps : float
        Absolute and relative tolerance passed to OSQP (scaled problem).
    max_iter : int
        OSQP iteration cap per solve (a real-time bound; the warm start
        usually needs far fewer).
    backend : {"cvxpy", "osqp"}
        ``"cvxpy"``: ``Problem.solve`` with the parameters each step.
        ``"osqp"``: the same canonical QP, read once from cvxpy
        (``Problem.get_problem_data``), whose data are affine in the
        parameters (DPP): the affine maps are probed once (and checked at a
        random point), and each step only the vectors ``q, l, u`` (and, when
        :math:`\hat\eta` changes, the constraint matrix) are updated in one
        persistent, warm-started OSQP solver.  It solves the very problem of
        the first backend (tested) without cvxpy's per-solve overhead, the
        role code generation (cvxpygen) plays for embedded MPC.

    Attributes
    ----------
    solve_times_ns_ : list of int
        Wall time of every solve since :meth:`reset`.
    solve_cpu_ns_ : list of int
        The thread's CPU time of every solve (the wall time less preemption).
    status_ : str
        Status of the last solve.
    failures_ : int
        Solves that did not return an optimal solution (the previous command
        was held).
    x_hat_ : ndarray of shape (3,)
        Observer estimate (current, speed, load) of the last sample.

    Notes
    -----
    Non-finite inputs of :meth:`update`:

    * a NaN or inf in any entry of the measurements ``y`` makes the whole
      sample lost: the observer predicts over it with the command it applied
      (no measurement update, so no non-finite value enters the estimate)
      and the QP is solved on that prediction, as a sampled controller
      whose time goes on must;
    * a NaN or inf reference ``r`` is refused with
      :class:`~fdi.exceptions.ParameterError` (the reference is commanded,
      not measured), before any state changes; :meth:`track` refuses it too.
    """

    def __init__(
        self,
        motor: Any,
        fs: float,
        *,
        horizon: int = 20,
        rho: float = 0.5,
        current_limit: float | None = None,
        voltage_limit: float | None = None,
        slew_limit: float | None = None,
        penalty: float = 10.0,
        observer_hz: float = 20.0,
        measured: tuple[str, ...] = ("current", "speed"),
        solver: str = "OSQP",
        eps: float = 1e-4,
        max_iter: int = 200,
        backend: str = "cvxpy",
    ) -> None:
        import cvxpy as cp

        self.fs = check_positive("fs", fs)
        if isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1:
            raise ParameterError(f"horizon must be an int >= 1; found {horizon!r}")
        if backend not in ("cvxpy", "osqp"):
            raise ParameterError(f"backend must be 'cvxpy' or 'osqp'; found {backend!r}")
        if backend == "osqp" and solver != "OSQP":
            raise ParameterError(f"backend='osqp' needs solver='OSQP'; found {solver!r}")
        self.backend = backend
        if solver not in _SOLVERS:
            raise ParameterError(
                f"solver must be one of {', '.join(repr(s) for s in _SOLVERS)}; found {solver!r}"
            )
        p = motor.params
        self.motor = motor
        self.horizon = horizon
        self.rho = check_positive("rho", rho)
        self.penalty = check_positive("penalty", penalty)
        self.solver = solver
        self.eps = check_positive("eps", eps)
        if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 1:
            raise ParameterError(f"max_iter must be an int >= 1; found {max_iter!r}")
        self.max_iter = max_iter
        v_lim = (
            p.V_rated if voltage_limit is None else check_positive("voltage_limit", voltage_limit)
        )
        i_lim = 3.0 * p.I_rated if current_limit is None else current_limit
        i_lim = check_positive("current_limit", i_lim)
        slew = 2.0 * v_lim if slew_limit is None else check_positive("slew_limit", slew_limit)

        sysd = motor.state_space(self.fs)
        A = np.asarray(sysd.A, dtype=float)
        B = np.asarray(sysd.B, dtype=float)
        self._A, self._bv, self._bt = A, B[:, 0], B[:, 1]
        self._w_scale = float(p.w_rated)
        self._v_scale = float(p.V_rated)
        self._ke, self._kt, self._R, self._b = float(p.Ke), float(p.Kt), float(p.R), float(p.b)

        # Scaled coordinates (current / I_rated, speed / w_rated, volts / V_rated, load /
        # T_rated) keep the QP well conditioned for OSQP's first-order iterations.
        S = np.diag([p.I_rated, p.w_rated])
        Sinv = np.linalg.inv(S)
        self._x_scale = np.array([p.I_rated, p.w_rated])
        self._t_scale = float(p.T_rated)
        An = Sinv @ A @ S
        bvn = Sinv @ B[:, 0] * self._v_scale
        btn = Sinv @ B[:, 1] * self._t_scale

        N = horizon
        self.x0 = cp.Parameter(2, name="x0")  # scaled
        self.load = cp.Parameter(name="load")  # scaled
        self.reference = cp.Parameter(name="reference")  # scaled
        self.v_prev = cp.Parameter(name="v_prev")  # scaled
        self.eta = cp.Parameter(nonneg=True, name="eta", value=1.0)
        self.v_max = cp.Parameter(nonneg=True, name="v_max", value=v_lim / self._v_scale)
        self.i_max = cp.Parameter(nonneg=True, name="i_max", value=i_lim / p.I_rated)
        self.dv_max = cp.Parameter(nonneg=True, name="dv_max", value=slew / self._v_scale)
        # Condensed prediction x_j = An^j x0 + sum_l An^(j-1-l) (eta bvn v_l + btn T): the
        # QP has the N moves and N slacks as its only variables.
        powers = [np.linalg.matrix_power(An, j) for j in range(N + 1)]
        Phi = np.array([powers[j] for j in range(1, N + 1)])  # (N, 2, 2)
        Gv = np.zeros((N, N, 2))
        Ht = np.zeros((N, 2))
        for j in range(N):
            for m in range(j + 1):
                Gv[j, m] = powers[j - m] @ bvn
                Ht[j] += powers[j - m] @ btn
        self._prediction = (Phi, Gv, Ht)
        self.problem, self._v = self._build(*self._parameters())
        if not self.problem.is_dpp():  # pragma: no cover - fixed formulation
            raise ParameterError(
                "the MPC problem is not DPP; parameters would be re-canonicalised"
            )
        self._theta = [
            self.x0,
            self.load,
            self.reference,
            self.v_prev,
            self.v_max,
            self.i_max,
            self.dv_max,
        ]
        self._osqp: Any = None
        self._osqp_eta = math.nan
        self._theta_now: np.ndarray | None = None
        if backend == "osqp":
            self._compile_osqp()
        measured = tuple(measured)
        if not measured or any(c not in ("current", "speed") for c in measured):
            raise ParameterError(
                f"measured must name channels among 'current', 'speed'; found {measured!r}"
            )
        self.measured = measured
        obs = LuenbergerObserver(
            fs=self.fs, bandwidth_hz=check_positive("observer_hz", observer_hz), outputs=measured
        ).fit(augmented_motor_model(motor, self.fs))
        self.estimator = StateEstimate(obs)
        self.reset()

    def _parameters(self) -> tuple[Any, ...]:
        """Return the cvxpy Parameters in the order :meth:`_build` takes them."""
        return (
            self.x0,
            self.load,
            self.reference,
            self.v_prev,
            self.eta,
            self.v_max,
            self.i_max,
            self.dv_max,
        )

    def _build(
        self,
        x0: Any,
        load: Any,
        reference: Any,
        v_prev: Any,
        eta: Any,
        v_max: Any,
        i_max: Any,
        dv_max: Any,
    ) -> tuple[Any, Any]:
        """Build the QP of the module docstring on parameters or constants (scaled units)."""
        import cvxpy as cp

        Phi, Gv, Ht = self._prediction
        N = self.horizon
        v = cp.Variable(N, name="v")
        sigma = cp.Variable(N, nonneg=True, name="sigma")
        i_pred = Phi[:, 0, :] @ x0 + eta * (Gv[:, :, 0] @ v) + Ht[:, 0] * load
        w_pred = Phi[:, 1, :] @ x0 + eta * (Gv[:, :, 1] @ v) + Ht[:, 1] * load
        cons = [v <= v_max, -v <= v_max]
        cons += [v[0] - v_prev <= dv_max, v_prev - v[0] <= dv_max]
        cons += [i_pred <= i_max + sigma, -i_pred <= i_max + sigma]
        dv = cp.hstack([v[0] - v_prev, v[1:] - v[:-1]])
        cost = (
            cp.sum_squares(w_pred - reference)
            + self.rho * cp.sum_squares(dv)
            + self.penalty * cp.sum(sigma)
        )
        return cp.Problem(cp.Minimize(cost), cons), v

    # -------------------------------------------------------- osqp backend
    def _set_theta(self, theta: np.ndarray) -> None:
        i = 0
        for par in self._theta:
            size = int(np.prod(par.shape)) if par.shape else 1
            chunk = theta[i : i + size]
            par.value = chunk.reshape(par.shape) if par.shape else float(chunk[0])
            i += size

    def _qp_data(self) -> dict[str, Any]:
        import cvxpy as cp

        data, _, _ = self.problem.get_problem_data(cp.OSQP)
        return data

    def _compile_osqp(self) -> None:
        """Probe the affine maps from the parameters to the canonical QP data (see ``backend``)."""
        import cvxpy as cp
        import osqp  # type: ignore[import-untyped]  # (no stubs; pyproject lists no override)
        import scipy.sparse as sp

        saved = [p.value for p in self._theta]
        eta_saved = _value(self.eta)
        n_theta = sum(int(np.prod(p.shape)) if p.shape else 1 for p in self._theta)
        base = np.zeros(n_theta)
        base[5:8] = 1.0  # v_max, i_max, dv_max: nonnegative (any value serves the maps)

        def vectors(
            theta: np.ndarray, eta: float
        ) -> tuple[dict[str, Any], np.ndarray, np.ndarray, np.ndarray]:
            self._set_theta(theta)
            self.eta.value = eta
            d = self._qp_data()
            return d, np.asarray(d["q"]), np.asarray(d["b"]), np.asarray(d["G"])

        d0, q0, b0, g0 = vectors(base, 1.0)
        cols = []
        for j in range(n_theta):
            e = base.copy()
            e[j] += 1.0
            _, q, b, g = vectors(e, 1.0)
            cols.append((q - q0, b - b0, g - g0))
        self._Mq = np.column_stack([c[0] for c in cols])
        self._Mb = np.column_stack([c[1] for c in cols])
        self._Mg = np.column_stack([c[2] for c in cols])
        self._q0 = q0 - self._Mq @ base
        self._b0 = b0 - self._Mb @ base
        self._g0 = g0 - self._Mg @ base
        # Constraint matrix: affine in eta on one fixed sparsity pattern.
        d_eta0, *_ = vectors(base, 0.0)
        A1 = sp.vstack([d0["A"], d0["F"]]).tocsc()
        A0 = sp.vstack([d_eta0["A"], d_eta0["F"]]).tocsc()
        pattern = (abs(A1) + abs(A0)).tocsc()
        pattern.data[:] = 1.0
        self._A0 = np.asarray(pattern.multiply(A0).tocsc()[pattern.nonzero()]).ravel()
        self._A1 = np.asarray(pattern.multiply(A1 - A0).tocsc()[pattern.nonzero()]).ravel()
        self._pattern = pattern
        P = sp.csc_matrix(d0["P"])
        if np.any(np.asarray(vectors(base, 0.5)[0]["P"].toarray()) != P.toarray()):
            raise ParameterError("the MPC's P depends on eta; the osqp backend needs it fixed")
        # Check the maps at a random point against cvxpy itself.
        rng = np.random.default_rng(0)
        probe = base + rng.uniform(0.1, 0.5, n_theta)
        dp, qp, bp, gp = vectors(probe, 0.7)
        ok = (
            np.allclose(qp, self._q0 + self._Mq @ probe, atol=1e-9)
            and np.allclose(bp, self._b0 + self._Mb @ probe, atol=1e-9)
            and np.allclose(gp, self._g0 + self._Mg @ probe, atol=1e-9)
            and np.allclose(
                sp.vstack([dp["A"], dp["F"]]).toarray(), self._A_at(0.7).toarray(), atol=1e-12
            )
        )
        if not ok:  # pragma: no cover - DPP guarantees affinity
            raise ParameterError("the MPC's canonical data are not affine in its parameters")
        self._col_v = int(d0[cp.settings.PARAM_PROB].var_id_to_col[self._v.id])
        self._n_eq = int(np.asarray(b0).size)
        for par, val in zip(self._theta, saved, strict=True):
            par.value = val
        self.eta.value = eta_saved
        A = self._A_at(eta_saved)
        self._osqp = osqp.OSQP()
        q, lo, hi = self._vectors_at(base)
        self._osqp.setup(
            sp.triu(P, format="csc"),
            q,
            A,
            lo,
            hi,
            verbose=False,
            eps_abs=self.eps,
            eps_rel=self.eps,
            max_iter=self.max_iter,
            warm_starting=True,
            polishing=False,
        )
        self._osqp_eta = eta_saved

    def _A_at(self, eta: float) -> Any:
        import scipy.sparse as sp

        rows, cols = self._pattern.nonzero()
        vals = self._A0 + eta * self._A1
        return sp.csc_matrix((vals, (rows, cols)), shape=self._pattern.shape)

    def _vectors_at(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q = self._q0 + self._Mq @ theta
        b = self._b0 + self._Mb @ theta
        g = self._g0 + self._Mg @ theta
        lo = np.concatenate([b, np.full(g.size, -np.inf)])
        return q, lo, np.concatenate([b, g])

    def _solve_osqp(self) -> tuple[str, float | None]:
        eta = _value(self.eta)
        if eta != self._osqp_eta:
            self._osqp.update(Ax=self._A_at(eta).data)
            self._osqp_eta = eta
        assert self._theta_now is not None  # set by update() before every solve
        q, lo, hi = self._vectors_at(self._theta_now)
        self._osqp.update(q=q, l=lo, u=hi)
        res = self._osqp.solve(raise_error=False)
        status = str(res.info.status).lower()
        if status in ("solved", "solved inaccurate"):
            status = "optimal" if status == "solved" else "optimal_inaccurate"
            return status, float(res.x[self._col_v])
        return status, None

    def fresh_problem(self) -> tuple[Any, Any]:
        """Build the same QP with the current parameter values as constants (no Parameter).

        Solving it from scratch each step (canonicalisation and a cold start)
        is the peer the parameterised, warm-started problem is measured
        against (``benchmarks/mpc_speed.py``).  Returns ``(problem, v)``
        with ``v`` the scaled moves; ``v.value[0] * V_rated`` is the command.
        """
        if self._osqp is not None and self._theta_now is not None:
            self._set_theta(self._theta_now)
        vals = [np.asarray(par.value, dtype=float) for par in self._parameters()]
        if not all(np.all(np.isfinite(v)) for v in vals):  # a None value reads as NaN
            raise ParameterError(
                "fresh_problem needs the parameter values of a step; call update() first"
            )
        return self._build(*[float(v) if v.ndim == 0 else v for v in vals])

    # ------------------------------------------------------------------ state
    def reset(self, u0: float | None = None) -> MPCController:
        """Clear the state; ``u0`` is the command in effect (bumpless start)."""
        self.u_ = 0.0 if u0 is None else check_finite_number("u0", u0)
        self._started = False
        self.solve_times_ns_: list[int] = []
        self.solve_cpu_ns_: list[int] = []
        self.status_ = "not solved"
        self.failures_ = 0
        self.x_hat_ = np.zeros(3)
        return self

    def _rest_state(self, u: float, y: float) -> np.ndarray:
        """Return the current and load that hold speed ``y`` at rest under the applied voltage."""
        v = _value(self.eta) * u
        i = (v - self._ke * y) / self._R
        return np.array([i, y, self._kt * i - self._b * y])

    def _measurements(self, y: Any) -> tuple[np.ndarray, float]:
        """``y`` as the observer's output vector, and the measured speed in it (NaN if lost)."""
        arr = np.asarray(y, dtype=float).reshape(-1)
        if arr.shape != (len(self.measured),):
            raise ParameterError(
                f"y must hold the measured {', '.join(self.measured)} ({len(self.measured)} "
                f"values); found shape {np.shape(y)}"
            )
        speed = float(arr[self.measured.index("speed")]) if "speed" in self.measured else math.nan
        return arr, speed

    def track(self, u: float, r: float, y: Any) -> MPCController:
        """Take over from another controller whose command is ``u`` (bumpless transfer).

        The observer starts at the rest state consistent with ``u`` and the
        measured speed in ``y`` (the reference ``r`` when no speed is
        measured or it is lost); the previous-command parameter is ``u``, so
        the slew limit bounds the first step.
        """
        u = check_finite_number("u", u)
        r = _reference(r)
        _, speed = self._measurements(y)
        self.u_ = u
        speed = speed if math.isfinite(speed) else float(r)
        self.estimator.reset(self._rest_state(u, speed))
        self._started = True
        return self

    def set_limits(
        self,
        *,
        voltage: float | None = None,
        current: float | None = None,
        slew: float | None = None,
        effectiveness: float | None = None,
    ) -> MPCController:
        """Change limits or the input effectiveness (parameter values only, no rebuild)."""
        if voltage is not None:
            self.v_max.value = check_positive("voltage", voltage) / self._v_scale
        if current is not None:
            self.i_max.value = check_positive("current", current) / self._x_scale[0]
        if slew is not None:
            self.dv_max.value = check_positive("slew", slew) / self._v_scale
        if effectiveness is not None:
            self.eta.value = check_positive("effectiveness", effectiveness)
        return self

    # ------------------------------------------------------------------ step
    def update(self, r: float, y: Any) -> float:
        """Return the command for reference ``r`` and the measurements ``y``.

        ``y`` holds the channels of ``measured`` in order (a float for one).
        A NaN or inf in ``y`` is a lost sample (the observer predicts over
        it); a non-finite ``r`` raises :class:`~fdi.exceptions.ParameterError`
        (class Notes).
        """
        r = _reference(r)
        arr, _ = self._measurements(y)
        if not np.all(np.isfinite(arr)):  # lost sample: the observer predicts over it
            arr = np.full_like(arr, np.nan)
        if not self._started:
            self.track(self.u_, r, arr)
        x = self.estimator.correct(arr)
        self.x_hat_ = x.copy()
        vmax = _value(self.v_max) * self._v_scale
        # The previous command inside the limits keeps the slew constraint feasible.
        v_prev = min(max(self.u_, -vmax), vmax)
        theta = np.array(
            [
                x[0] / self._x_scale[0],
                x[1] / self._x_scale[1],
                x[2] / self._t_scale,
                r / self._w_scale,
                v_prev / self._v_scale,
                vmax / self._v_scale,
                _value(self.i_max),
                _value(self.dv_max),
            ]
        )
        c0 = time.thread_time_ns()
        t0 = time.perf_counter_ns()
        v_scaled: float | None = None
        if self._osqp is not None:
            # Parameter objects are only synchronised on demand (fresh_problem): setting
            # a cvxpy Parameter validates its value, which costs more than the solve.
            self._theta_now = theta
            status, v_scaled = self._solve_osqp()
        else:
            self._set_theta(theta)
            kwargs: dict[str, Any] = {"solver": self.solver, "warm_start": True}
            if self.solver == "OSQP":
                kwargs.update(eps_abs=self.eps, eps_rel=self.eps, max_iter=self.max_iter)
            try:
                with warnings.catch_warnings():
                    # An inaccurate solve is reported in status_, not as a warning per sample.
                    warnings.simplefilter("ignore", UserWarning)
                    self.problem.solve(**kwargs)
                status = str(self.problem.status)
            except Exception as exc:  # solver error: hold the command (counted)
                status = f"error: {type(exc).__name__}"
            if self._v.value is not None:
                v_scaled = float(self._v.value[0])
        self.solve_times_ns_.append(time.perf_counter_ns() - t0)
        self.solve_cpu_ns_.append(time.thread_time_ns() - c0)
        self.status_ = status
        v0 = None if v_scaled is None else v_scaled * self._v_scale
        if status not in ("optimal", "optimal_inaccurate") or v0 is None or not math.isfinite(v0):
            self.failures_ += 1
            v0 = self.u_
        # The solver meets the constraints to its tolerance; the applied command meets
        # the voltage and slew limits exactly.
        dv = _value(self.dv_max) * self._v_scale
        u = min(max(v0, -vmax, v_prev - dv), vmax, v_prev + dv)
        self.estimator.predict([_value(self.eta) * u])
        self.u_ = u
        return u

    def __repr__(self) -> str:
        return (
            f"MPCController(horizon={self.horizon}, rho={self.rho:g}, fs={self.fs:g}, "
            f"v_max={_value(self.v_max) * self._v_scale:g}, "
            f"i_max={_value(self.i_max) * self._x_scale[0]:g}, "
            f"solver={self.solver!r}, backend={self.backend!r})"
        )
