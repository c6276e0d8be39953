"""The residual-generator interface (DESIGN.md) and the helpers every generator shares.

A residual generator is designed from a plant's *discrete* linear model: a
python-control ``StateSpace`` with ``dt > 0``, or a :class:`~fdi.plants.Plant`
together with the generator's ``fs`` (then ``plant.state_space(fs)``, the
zero-order-hold model, is used: a continuous-time gain is never put into a
discrete step).

Signals are ``(n_samples, n_signals)``: ``U`` holds the model's inputs in the
order of ``sys.input_labels`` (for the DC motor: commanded voltage, load
torque), ``Y`` the model's outputs in the order of ``sys.output_labels``
(current, speed).  ``inputs=``/``outputs=`` select subsets by name, so a
generator can ignore the load torque (real drives rarely measure it) or use
one sensor only.  :func:`record_signals` cuts ``U`` and ``Y`` out of a
:class:`~fdi.data.record.Record` by name.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import control
import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator

from fdi.data.record import Record
from fdi.exceptions import ParameterError, ShapeError
from fdi.residuals import _lti
from fdi.residuals._lti import STREAM_HEADER, lti_response, pack_stream, stream_step

__all__ = ["DiscreteModel", "ResidualGenerator", "discrete_model", "record_signals"]

_NDARRAY = np.ndarray
_F64 = np.dtype(np.float64)
_COPY = np.ndarray.copy  # called unbound: no bound method made per call
#: :data:`fdi.residuals._lti.STEP_ANY` once :func:`_load_step` has run (a global here
#: saves an attribute lookup per step).
_STEP_ANY: Any = None


def _load_step() -> None:
    """Compile (or load from numba's cache) the streaming step, once per process."""
    global _STEP_ANY
    if _STEP_ANY is None:
        stream_step()
        _STEP_ANY = _lti.STEP_ANY


class DiscreteModel:
    """A discrete LTI model with named signals: ``x+ = A x + B u``, ``y = C x + D u``."""

    def __init__(
        self,
        A: NDArray[np.float64],
        B: NDArray[np.float64],
        C: NDArray[np.float64],
        D: NDArray[np.float64],
        dt: float,
        inputs: Sequence[str],
        outputs: Sequence[str],
        states: Sequence[str],
    ) -> None:
        self.A = np.asarray(A, dtype=float)
        self.B = np.asarray(B, dtype=float)
        self.C = np.asarray(C, dtype=float)
        self.D = np.asarray(D, dtype=float)
        self.dt = float(dt)
        self.inputs = tuple(inputs)
        self.outputs = tuple(outputs)
        self.states = tuple(states)

    @property
    def nx(self) -> int:
        """Number of states."""
        return int(self.A.shape[0])

    def to_statespace(self) -> control.StateSpace:
        """Return the model as a python-control ``StateSpace``."""
        return control.ss(
            self.A,
            self.B,
            self.C,
            self.D,
            self.dt,
            inputs=list(self.inputs),
            outputs=list(self.outputs),
            states=list(self.states),
        )


def discrete_model(
    system: Any,
    fs: float | None = None,
    *,
    inputs: Sequence[str] | None = None,
    outputs: Sequence[str] | None = None,
) -> DiscreteModel:
    """Turn a plant or a ``StateSpace`` into a :class:`DiscreteModel`, selecting signals.

    Parameters
    ----------
    system : control.StateSpace or Plant
        A discrete ``StateSpace`` (``dt > 0``); a continuous one, discretised
        with a zero-order hold at ``fs``; or an object with ``state_space(fs)``
        (every :class:`~fdi.plants.Plant`).
    fs : float, optional
        Sampling rate, required for a plant; must match ``1/dt`` of a
        discrete ``StateSpace`` if both are given.
    inputs, outputs : sequence of str, optional
        Names of the inputs and outputs to keep (default: all).
    """
    if hasattr(system, "state_space") and not isinstance(system, control.StateSpace):
        if fs is None:
            raise ParameterError(
                f"fs is required to design on a plant ({type(system).__name__}); found None"
            )
        system = system.state_space(fs)
    if not isinstance(system, control.StateSpace):
        raise TypeError(
            f"system must be a control.StateSpace or a Plant; found {type(system).__name__}"
        )
    if not system.isdtime(strict=True):
        if fs is None:
            raise ParameterError(
                "fs is required to design on a continuous StateSpace (it is discretised with "
                "a zero-order hold at fs); found None"
            )
        if not (np.isfinite(fs) and fs > 0):
            raise ParameterError(f"fs must be finite and > 0; found {fs!r}")
        # Design in discrete time on the ZOH model: never a continuous gain in a discrete step.
        system = control.c2d(system, 1.0 / fs, "zoh")
    dt = float(system.dt)
    if fs is not None and abs(dt * fs - 1.0) > 1e-9:
        raise ParameterError(f"fs = {fs:g} Hz does not match the system's dt = {dt:g} s")
    in_names = list(system.input_labels)
    out_names = list(system.output_labels)

    def pick(kind: str, names: Sequence[str] | None, have: list[str]) -> list[int]:
        if names is None:
            return list(range(len(have)))
        if isinstance(names, str):
            raise TypeError(f"{kind} must be a sequence of names; found the string {names!r}")
        idx = []
        for name in names:
            if name not in have:
                raise ParameterError(
                    f"Unknown {kind[:-1]} {name!r}; expected one of {', '.join(have)}"
                )
            idx.append(have.index(name))
        if not idx:
            raise ParameterError(f"{kind} must name at least one signal; found none")
        return idx

    iu = pick("inputs", inputs, in_names)
    iy = pick("outputs", outputs, out_names)
    A = np.asarray(system.A, dtype=float)
    return DiscreteModel(
        A,
        np.asarray(system.B, dtype=float)[:, iu],
        np.asarray(system.C, dtype=float)[iy, :],
        np.asarray(system.D, dtype=float)[np.ix_(iy, iu)],
        dt,
        [in_names[i] for i in iu],
        [out_names[i] for i in iy],
        list(system.state_labels),
    )


def record_signals(
    record: Record, model: DiscreteModel
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Cut ``U`` (model inputs) and ``Y`` (model outputs) out of a record by name.

    Inputs are looked up in ``record.inputs``, outputs in ``record.channels``.
    """
    cols_u = []
    for name in model.inputs:
        if name not in record.inputs:
            raise ParameterError(
                f"Record has no input {name!r}; its inputs are {', '.join(record.inputs)}"
            )
        cols_u.append(record.inputs.index(name))
    cols_y = []
    for name in model.outputs:
        if name not in record.channels:
            raise ParameterError(
                f"Record has no channel {name!r}; its channels are {', '.join(record.channels)}"
            )
        cols_y.append(record.channels.index(name))
    return record.u[:, cols_u], record.y[:, cols_y]


class ResidualGenerator(BaseEstimator):
    """Base class of residual generators (scikit-learn estimator conventions).

    ``__init__`` stores arguments only; ``fit`` designs the generator and sets
    the fitted attributes (ending in ``_``); ``residuals`` is the vectorised
    batch path; ``reset``/``update`` is the streaming path, and looping
    ``update`` over a record gives the numbers of ``residuals``.  A NaN in
    ``y`` (lost sample) is handled in streaming by predicting without
    correcting: the step's ``missing_`` flag is set.
    """

    #: Names of the residuals, set by ``fit``.
    residual_names_: tuple[str, ...]
    model_: DiscreteModel

    def fit(self, plant: Any, U: Any = None, Y: Any = None) -> ResidualGenerator:
        """Design the generator on ``plant`` (a discrete ``StateSpace`` or a Plant)."""
        raise NotImplementedError

    def residuals(self, U: Any, Y: Any) -> NDArray[np.float64]:
        """Residuals of a whole record, shape ``(n_samples, n_residuals)``."""
        raise NotImplementedError

    def reset(self, x0: Any = None) -> ResidualGenerator:
        """Clear the streaming state (initial estimate ``x0``, default: see ``residuals``)."""
        raise NotImplementedError

    def update(self, u: Any, y: Any) -> NDArray[np.float64]:
        """One streaming step; returns the residual ``(n_residuals,)``."""
        raise NotImplementedError

    # ----------------------------------------------------------- helpers
    def _check_fitted(self) -> None:
        from sklearn.utils.validation import check_is_fitted

        check_is_fitted(self, "model_")

    def _check_signals(self, U: Any, Y: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Validate batch signals against the fitted model; returns float arrays."""
        self._check_fitted()
        m = self.model_
        U = np.asarray(U, dtype=float)
        Y = np.asarray(Y, dtype=float)
        if U.ndim != 2 or U.shape[1] != len(m.inputs):
            raise ShapeError(
                f"Incompatible dimensions of U; expected (n_samples, {len(m.inputs)}) for inputs "
                f"{', '.join(m.inputs)} but found {U.shape}"
            )
        if Y.ndim != 2 or Y.shape[1] != len(m.outputs):
            raise ShapeError(
                f"Incompatible dimensions of Y; expected (n_samples, {len(m.outputs)}) for "
                f"outputs {', '.join(m.outputs)} but found {Y.shape}"
            )
        if U.shape[0] != Y.shape[0]:
            raise ShapeError(
                f"U and Y must have the same number of samples; found {U.shape[0]} and "
                f"{Y.shape[0]}"
            )
        if not np.all(np.isfinite(U)):
            raise ParameterError("U must be finite (the known inputs); found NaN or inf")
        return U, Y

    def _check_sample(self, u: Any, y: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Validate one streaming sample (a NaN in ``y`` is allowed: a lost sample).

        ``u`` must be finite, as ``U`` of :meth:`_check_signals`: the streaming
        and the batch path accept the same known inputs.
        """
        m = self.model_
        u = np.asarray(u, dtype=float).reshape(-1)
        y = np.asarray(y, dtype=float).reshape(-1)
        if u.shape != (len(m.inputs),):
            raise ShapeError(
                f"Incompatible dimensions of u; expected ({len(m.inputs)},) but found {u.shape}"
            )
        if y.shape != (len(m.outputs),):
            raise ShapeError(
                f"Incompatible dimensions of y; expected ({len(m.outputs)},) but found {y.shape}"
            )
        if not np.all(np.isfinite(u)):
            raise ParameterError(
                f"u must be finite (the known inputs); found NaN or inf in {u.tolist()}"
            )
        return u, y

    def rest_state(self, u0: NDArray[np.float64]) -> NDArray[np.float64]:
        """State of the fitted model at rest under the constant input ``u0``."""
        m = self.model_
        try:
            return np.asarray(np.linalg.solve(np.eye(m.nx) - m.A, m.B @ u0), dtype=float)
        except np.linalg.LinAlgError:  # integrator in the plant: start at zero
            return np.zeros(m.nx)


class LinearForm:
    r"""A residual generator that is an LTI filter of ``w = [u; y]``.

    .. math::

        \xi_{k+1} = F \xi_k + G w_k, \qquad r_k = H \xi_k + J w_k

    and, at a sample whose ``y`` is missing (any NaN), the predict-only step
    :math:`\xi_{k+1} = F_m \xi_k + G_m u_k` with :math:`r_k` = NaN.

    Attributes
    ----------
    F, G, H, J : ndarray
        ``(nxi, nxi)``, ``(nxi, nu + ny)``, ``(nr, nxi)``, ``(nr, nu + ny)``.
    F_miss, G_miss : ndarray
        ``(nxi, nxi)`` and ``(nxi, nu)``.
    """

    def __init__(
        self,
        F: NDArray[np.float64],
        G: NDArray[np.float64],
        H: NDArray[np.float64],
        J: NDArray[np.float64],
        F_miss: NDArray[np.float64],
        G_miss: NDArray[np.float64],
    ) -> None:
        self.F = np.asarray(F, dtype=float)
        self.G = np.asarray(G, dtype=float)
        self.H = np.asarray(H, dtype=float)
        self.J = np.asarray(J, dtype=float)
        self.F_miss = np.asarray(F_miss, dtype=float)
        self.G_miss = np.asarray(G_miss, dtype=float)
        nxi = self.F.shape[0]
        for name, arr, rows in (
            ("G", self.G, nxi),
            ("H", self.H, None),
            ("F_miss", self.F_miss, nxi),
            ("G_miss", self.G_miss, nxi),
        ):
            if rows is not None and arr.shape[0] != rows:
                raise ShapeError(
                    f"Incompatible dimensions of {name}; expected {rows} rows but found "
                    f"{arr.shape}"
                )


class LinearResidualGenerator(ResidualGenerator):
    """Base of the generators that are LTI filters of ``[u; y]`` (:class:`LinearForm`).

    Subclasses implement ``_design(model) -> LinearForm`` (called by
    ``fit`` after :func:`discrete_model`) and ``initial_state(u0, y0)``;
    they get the batch path (vectorised, :func:`fdi.residuals._lti.lti_response`),
    the streaming path and the missing-sample rule from here.  A batch with
    NaN in ``Y`` runs the streaming loop so both paths always agree.
    """

    form_: LinearForm

    def _design(self, model: DiscreteModel) -> LinearForm:
        raise NotImplementedError

    def initial_state(
        self, u0: NDArray[np.float64], y0: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Filter state the streaming and batch paths start from, given the first sample.

        Parameters
        ----------
        u0 : ndarray of shape (n_inputs,)
            The first known input.
        y0 : ndarray of shape (n_outputs,)
            The first measurement.

        Returns
        -------
        ndarray of shape (n_filter_states,)
            The initial state of ``form_`` (the generator's own rule, e.g.
            the model's rest state under ``u0``).
        """
        raise NotImplementedError

    def _fit_model(self, plant: Any, fs: float | None, inputs: Any, outputs: Any) -> None:
        self.model_ = discrete_model(plant, fs, inputs=inputs, outputs=outputs)
        self.form_ = self._design(self.model_)
        self._xi: NDArray[np.float64] | None = None
        self._x0: NDArray[np.float64] | None = None
        self._stream = None

    def residuals(self, U: Any, Y: Any) -> NDArray[np.float64]:
        """Residuals of a whole record, ``(n_samples, n_residuals)`` (vectorised)."""
        U, Y = self._check_signals(U, Y)
        if U.shape[0] == 0:
            return np.empty((0, self.form_.H.shape[0]))
        xi0 = self.initial_state(U[0], Y[0])
        if np.all(np.isfinite(Y)):
            f = self.form_
            return lti_response(f.F, f.G, f.H, f.J, (U, Y), xi0)
        self.reset(xi0)
        return np.array([self.update(u, y) for u, y in zip(U, Y, strict=True)])

    #: The streaming buffer of :func:`fdi.residuals._lti.pack_stream` (filter state,
    #: last residual, matrices of ``form_``), or None before the first ``reset``
    #: or ``update`` and for a generator whose step is not ``form_`` (see
    #: :meth:`_streams_form`).
    _stream: NDArray[np.float64] | None = None

    def _streams_form(self) -> bool:
        """Whether :meth:`update` is the step of ``form_`` (the compiled kernel)."""
        return True

    def _new_stream(self) -> None:
        """Pack ``form_`` into a fresh streaming buffer, started at ``_xi`` if it is set."""
        if not self._streams_form():
            self._stream = None
            return
        _load_step()
        f = self.form_
        buf = pack_stream(f.F, f.G, f.H, f.J, f.F_miss, f.G_miss, len(self.model_.inputs))
        self._stream = buf
        nx, nr = f.F.shape[0], f.H.shape[0]
        self._r = buf[STREAM_HEADER + nx : STREAM_HEADER + nx + nr]
        xi = self._xi
        if xi is not None and xi.shape == (nx,):
            buf[STREAM_HEADER : STREAM_HEADER + nx] = xi
            buf[4] = 1.0

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Restore a pickled or copied generator; its streaming buffer is its own."""
        super().__setstate__(state)
        buf = self.__dict__.get("_stream")
        if buf is not None:
            # A new buffer (np.empty: the usual float64 dtype object, not the unpickled one).
            self._stream = new = np.empty(len(buf))
            new[:] = buf
            buf = new
            nx, nr = int(buf[0]), int(buf[3])
            self._r = buf[STREAM_HEADER + nx : STREAM_HEADER + nx + nr]

    def reset(self, x0: Any = None) -> LinearResidualGenerator:
        """Clear the streaming state.

        ``x0`` is the initial internal state; by default it is derived from the
        first sample, as in :meth:`residuals`.
        """
        self._check_fitted()
        self._xi = None if x0 is None else np.asarray(x0, dtype=float).reshape(-1).copy()
        self.missing_ = False
        self._new_stream()
        return self

    def update(self, u: Any, y: Any) -> NDArray[np.float64]:
        """Run one step; return the residual ``(n_residuals,)``.

        Parameters
        ----------
        u : array_like of shape (n_inputs,)
            Known inputs of this sample, finite: a NaN or inf raises
            :class:`~fdi.exceptions.ParameterError` before any state changes.
        y : array_like of shape (n_outputs,)
            Measurements of this sample.  A lost sample (NaN or inf in ``y``)
            gives a NaN residual, sets ``missing_`` and propagates the internal
            state by prediction only.

        Returns
        -------
        ndarray of shape (n_residuals,)
            A new array.

        Notes
        -----
        1-D float64 NumPy arrays ``u`` and ``y`` go straight to the
        compiled step (:func:`fdi.residuals._lti.stream_step`) on the buffer
        packed by :meth:`reset`; the first sample and any other input take
        the checked path (:meth:`_checked_update`), which converts or raises.
        Both give the numbers of :meth:`residuals`.
        """
        buf = self._stream
        # _STEP_ANY checks no type: it gets 1-D float64 arrays only.  The identity
        # test settles the usual dtype object; an equal one (unpickled data) is compared.
        if (
            buf is not None
            and type(u) is _NDARRAY is type(y)
            and u.ndim == 1 == y.ndim
            and ((du := u.dtype) is _F64 or du == _F64)
            and ((dy := y.dtype) is _F64 or dy == _F64)
        ):
            try:
                code = _STEP_ANY(buf, u, y)
            except TypeError:  # the kernel not loaded yet (a generator unpickled)
                code = -4
            if code == 0:
                self.missing_ = False
                return _COPY(self._r)
            if code == 1:
                self.missing_ = True
                return _COPY(self._r)
        return self._checked_update(u, y)

    def _checked_update(self, u: Any, y: Any) -> NDArray[np.float64]:
        """Run one step with every input rule checked (first sample, any input type)."""
        self._check_fitted()
        u, y = self._check_sample(u, y)
        buf = self._stream
        if buf is None:  # update after fit without reset
            self._new_stream()
            buf = self._stream
            assert buf is not None
        if buf[4] == 0.0:
            xi = self._xi if self._xi is not None else self.initial_state(u, y)
            nx = self.form_.F.shape[0]
            if xi.shape != (nx,):
                raise ShapeError(
                    f"Incompatible dimensions of x0; expected ({nx},) but found {xi.shape}"
                )
            buf[STREAM_HEADER : STREAM_HEADER + nx] = xi
            buf[4] = 1.0
        _load_step()
        # Writeable C-contiguous copies: the types of a signature whatever numba version.
        code = _STEP_ANY(buf, np.array(u), np.array(y))
        assert code in (0, 1)
        self.missing_ = code == 1
        return _COPY(self._r)
