r"""Observer banks for sensor-fault isolation: the dedicated and the generalized observer scheme.

A bank runs several discrete Luenberger observers (:mod:`fdi.residuals.luenberger`)
side by side; observer :math:`i` is driven by a subset :math:`S_i` of the
outputs, and its residual is the full output-estimation error

.. math::

    r^{(i)}_k = y_k - C \hat x^{(i)}_k - D u_k, \qquad
    \hat x^{(i)}_{k+1} = A \hat x^{(i)}_k + B u_k
        + L_i \bigl(y_{S_i,k} - C_{S_i} \hat x^{(i)}_k - D_{S_i} u_k\bigr),

for *all* outputs, so the bank gives structured residuals (Frank 1990,
"Fault diagnosis in dynamic systems using analytical and knowledge-based
redundancy", *Automatica* 26(3); Chen and Patton 1999, *Robust Model-Based
Fault Diagnosis for Dynamic Systems*, ch. 2-3):

* **DOS** (dedicated observer scheme, Clark 1978): observer :math:`i` uses
  output :math:`i` only, :math:`S_i = \{i\}`.
* **GOS** (generalized observer scheme, Frank 1987): observer :math:`i` uses
  every output except :math:`i`, :math:`S_i = \{1..p\} \setminus \{i\}`.

Sensitivity to a fault on sensor :math:`j` (:meth:`signature`): a fault on
:math:`y_j` enters observer :math:`i` only through its input when
:math:`j \in S_i`; then it drives the estimate :math:`\hat x^{(i)}` and so,
in general, every residual of that observer.  When :math:`j \notin S_i` the
estimate is unaffected and the fault appears only in the residual on output
:math:`j` itself, through the :math:`y_j` term.  Hence residual
:math:`r^{(i)}_k` (observer :math:`i`, output :math:`k`) is sensitive to
sensor :math:`j` iff :math:`j \in S_i` or :math:`k = j`:

* DOS: iff :math:`i = j` or :math:`k = j`;
* GOS: iff :math:`i \ne j` or :math:`k = j`.

In the GOS the observer that excludes the faulty sensor is the one whose
residuals on the *other* outputs stay at zero; in the DOS it is the only
observer whose residuals all react.  The signature is structural ("in
theory"): a sensitive residual can still respond weakly, e.g. at low
frequency.

The whole bank is one :class:`~fdi.residuals.base.LinearForm`, the
sub-observers stacked block-diagonally, so the batch path is a single
:func:`~fdi.residuals._lti.lti_response` call.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Self

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from fdi.exceptions import ParameterError
from fdi.residuals.base import DiscreteModel, LinearForm, LinearResidualGenerator
from fdi.residuals.luenberger import DEFAULT_BANDWIDTH_FRACTION, design_gain, observer_form

__all__ = ["DedicatedObserverScheme", "GeneralizedObserverScheme", "SensorSignature"]


@dataclass(frozen=True)
class SensorSignature:
    """Boolean sensor-fault signature of a bank: named rows (residuals) and columns (sensors).

    A plain container; :class:`fdi.isolation.SignatureMatrix` takes it as
    ``SignatureMatrix(sig.values.astype(int), sig.rows, sig.columns)``.

    Attributes
    ----------
    values : ndarray of bool, shape (n_residuals, n_faults)
        ``values[r, f]`` is True when residual ``r`` is sensitive to fault ``f``.
    rows : tuple of str
        Residual names (``residual_names_`` of the generator).
    columns : tuple of str
        Fault names; for the sensor-fault signature of a bank, the name of
        the faulty sensor (an output name).
    """

    values: NDArray[np.bool_]
    rows: tuple[str, ...]
    columns: tuple[str, ...]

    def __getitem__(self, key: tuple[str, str]) -> bool:
        """Return the entry for ``(residual name, fault name)``."""
        row, col = key
        try:
            return bool(self.values[self.rows.index(row), self.columns.index(col)])
        except ValueError:
            raise KeyError(key) from None

    def column(self, fault: str) -> NDArray[np.bool_]:
        """Return the signature (one bool per residual) of ``fault``."""
        if fault not in self.columns:
            raise KeyError(fault)
        return np.asarray(self.values[:, self.columns.index(fault)], dtype=bool)

    def to_dict(self) -> dict[str, dict[str, bool]]:
        """Return ``{residual: {fault: sensitive}}``."""
        return {
            r: {c: bool(self.values[i, j]) for j, c in enumerate(self.columns)}
            for i, r in enumerate(self.rows)
        }


class _ObserverBank(LinearResidualGenerator):
    """Common part of the DOS and the GOS (module docstring)."""

    #: Prefix of the residual names.
    _scheme = "bank"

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

    # Subclasses: the output indices each observer uses, and its label.
    def _subsets(self, ny: int) -> list[list[int]]:
        raise NotImplementedError

    def _label(self, names: Sequence[str], i: int) -> str:
        raise NotImplementedError

    def fit(self, plant: Any, U: Any = None, Y: Any = None) -> Self:
        """Design one observer per output subset on ``plant``.

        Parameters
        ----------
        plant : Plant or control.StateSpace
            A plant (with ``fs``), a discrete ``StateSpace``, or a continuous
            ``StateSpace`` (with ``fs``; zero-order hold).
        U, Y : ignored
            Present for the scikit-learn API.

        Returns
        -------
        self
            Fitted.
        """
        self._fit_model(plant, self.fs, self.inputs, self.outputs)
        names = self.model_.outputs
        self.residual_names_ = tuple(
            f"{self._scheme}[{self._label(names, i)}]:{out}"
            for i in range(len(self.observer_outputs_))
            for out in names
        )
        return self

    def _design(self, model: DiscreteModel) -> LinearForm:
        ny = len(model.outputs)
        subsets = self._subsets(ny)
        gains: list[NDArray[np.float64]] = []
        forms: list[LinearForm] = []
        bandwidth = self.bandwidth_hz
        if self.design == "place" and self.poles is None and bandwidth is None:
            bandwidth = DEFAULT_BANDWIDTH_FRACTION / model.dt
        self.bandwidth_hz_ = bandwidth if self.design == "place" else None
        for i, idx in enumerate(subsets):
            used = [model.outputs[j] for j in idx]
            what = (
                f" for the {self._scheme.upper()} observer {self._label(model.outputs, i)} "
                f"(outputs used: {', '.join(used)})"
            )
            Ci = model.C[idx, :]
            Li = design_gain(
                model,
                design=self.design,
                poles=self.poles,
                bandwidth_hz=bandwidth,
                decay=self.decay,
                gain_bound=self.gain_bound,
                C=Ci,
                what=what,
            )
            # Embed the gain on the used outputs into a gain on all outputs (zero columns
            # for the unused ones): the sub-observer is then an ordinary observer of the
            # full model whose residual is the error on every output.
            L_full = np.zeros((model.nx, ny))
            L_full[:, idx] = Li
            gains.append(L_full)
            forms.append(observer_form(model, L_full))
        self.observer_outputs_ = tuple(tuple(model.outputs[j] for j in idx) for idx in subsets)
        self.L_ = tuple(gains)
        self.poles_ = tuple(np.linalg.eigvals(f.F) for f in forms)
        return LinearForm(
            F=scipy.linalg.block_diag(*[f.F for f in forms]),
            G=np.vstack([f.G for f in forms]),
            H=scipy.linalg.block_diag(*[f.H for f in forms]),
            J=np.vstack([f.J for f in forms]),
            F_miss=scipy.linalg.block_diag(*[f.F_miss for f in forms]),
            G_miss=np.vstack([f.G_miss for f in forms]),
        )

    def initial_state(
        self, u0: NDArray[np.float64], y0: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Every observer starts at the model's steady state under the first input ``u0``."""
        return np.tile(self.rest_state(u0), len(self.observer_outputs_))

    def _sensitive(self, i: int, k: int, j: int, subset: Sequence[int]) -> bool:
        # Residual of observer i on output k, fault on sensor j (module docstring).
        return j in subset or k == j

    def signature(self) -> SensorSignature:
        """Theoretical sensitivity of each residual to each sensor fault.

        Residual ``(observer i, output k)`` is sensitive to a fault on sensor
        ``j`` iff observer ``i`` uses output ``j`` or ``k == j`` (module
        docstring; Frank 1990, Chen and Patton 1999 ch. 2-3).

        Returns
        -------
        SensorSignature
            Rows ``residual_names_``, columns the output (sensor) names.
        """
        self._check_fitted()
        names = self.model_.outputs
        ny = len(names)
        subsets = self._subsets(ny)
        values = np.array(
            [
                [self._sensitive(i, k, j, subsets[i]) for j in range(ny)]
                for i in range(len(subsets))
                for k in range(ny)
            ],
            dtype=bool,
        )
        return SensorSignature(values=values, rows=self.residual_names_, columns=tuple(names))


class DedicatedObserverScheme(_ObserverBank):
    r"""Dedicated observer scheme (DOS): one observer per output, driven by that output only.

    Observer :math:`i` is a Luenberger observer
    (:class:`~fdi.residuals.luenberger.LuenbergerObserver`, same design options)
    on the pair :math:`(A, c_i)`; its residuals are :math:`y - C \hat x^{(i)} - D u`
    on every output.  A fault on sensor
    :math:`j` affects every residual of observer :math:`j` and the residual on
    output :math:`j` of the other observers (:meth:`signature`).

    Parameters
    ----------
    fs : float, optional
        Sampling rate in Hz (required for a plant or a continuous ``StateSpace``).
    design : {"place", "lmi"}
        Design of each observer, as in ``LuenbergerObserver``.
    poles : array_like of shape (n_states,), optional
        Continuous poles (rad/s) of every observer, mapped to :math:`e^{p\,\Delta t}`.
    bandwidth_hz : float, optional
        Observer bandwidth, poles :math:`-2\pi f_{bw} [1, 1.2, \dots]`.  With
        neither ``poles`` nor ``bandwidth_hz`` (``design="place"``), every
        observer is placed at :data:`~fdi.residuals.luenberger.DEFAULT_BANDWIDTH_FRACTION`
        times the model's sampling rate (fs/20), as ``LuenbergerObserver`` is.
    decay, gain_bound : float, optional
        For ``design="lmi"``.
    inputs, outputs : sequence of str, optional
        Model inputs and outputs used (default: all).

    Attributes
    ----------
    L_ : tuple of ndarray of shape (n_states, n_outputs)
        Gain of each observer on all outputs (zero columns for unused outputs).
    poles_ : tuple of ndarray
        Discrete eigenvalues of each observer's :math:`A - L C`.
    observer_outputs_ : tuple of tuple of str
        The outputs each observer is driven by.
    bandwidth_hz_ : float or None
        The bandwidth designed with (``bandwidth_hz`` or its default); None
        with ``poles`` or ``design="lmi"``.
    residual_names_ : tuple of str
        ``"dos[<driving output>]:<residual output>"``, observer-major, e.g.
        ``"dos[speed]:current"``: observer driven by speed, error on current.
    model_, form_
        The discrete model and the stacked filter.
    """

    _scheme = "dos"

    def _subsets(self, ny: int) -> list[list[int]]:
        return [[i] for i in range(ny)]

    def _label(self, names: Sequence[str], i: int) -> str:
        return names[i]


class GeneralizedObserverScheme(_ObserverBank):
    r"""Generalized observer scheme (GOS): observer :math:`i` uses every output but :math:`i`.

    Its residuals are :math:`y - C \hat x^{(i)} - D u` on every output.  A
    fault on sensor :math:`j` affects every residual of the observers
    :math:`i \ne j` and only the residual on output :math:`j` of observer
    :math:`j` (:meth:`signature`), so it is isolated by the one observer
    whose other residuals stay quiet.  Needs at least two outputs.

    Parameters
    ----------
    fs : float, optional
        Sampling rate in Hz (required for a plant or a continuous ``StateSpace``).
    design : {"place", "lmi"}
        Design of each observer, as in ``LuenbergerObserver``.
    poles : array_like of shape (n_states,), optional
        Continuous poles (rad/s) of every observer, mapped to :math:`e^{p\,\Delta t}`.
    bandwidth_hz : float, optional
        Observer bandwidth, poles :math:`-2\pi f_{bw} [1, 1.2, \dots]`.  With
        neither ``poles`` nor ``bandwidth_hz`` (``design="place"``), every
        observer is placed at :data:`~fdi.residuals.luenberger.DEFAULT_BANDWIDTH_FRACTION`
        times the model's sampling rate (fs/20), as ``LuenbergerObserver`` is.
    decay, gain_bound : float, optional
        For ``design="lmi"``.
    inputs, outputs : sequence of str, optional
        Model inputs and outputs used (default: all).

    Attributes
    ----------
    L_ : tuple of ndarray of shape (n_states, n_outputs)
        Gain of each observer on all outputs (a zero column for the excluded output).
    poles_ : tuple of ndarray
        Discrete eigenvalues of each observer's :math:`A - L C`.
    observer_outputs_ : tuple of tuple of str
        The outputs each observer is driven by.
    bandwidth_hz_ : float or None
        The bandwidth designed with (``bandwidth_hz`` or its default); None
        with ``poles`` or ``design="lmi"``.
    residual_names_ : tuple of str
        ``"gos[~<excluded output>]:<residual output>"``, observer-major, e.g.
        ``"gos[~speed]:current"``: observer driven by all outputs but speed,
        error on current.
    model_, form_
        The discrete model and the stacked filter.
    """

    _scheme = "gos"

    def _subsets(self, ny: int) -> list[list[int]]:
        if ny < 2:
            raise ParameterError(
                "The generalized observer scheme needs at least 2 outputs (observer i uses all "
                f"outputs but i); found {ny}"
            )
        return [[j for j in range(ny) if j != i] for i in range(ny)]

    def _label(self, names: Sequence[str], i: int) -> str:
        return "~" + names[i]
