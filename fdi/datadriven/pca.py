r"""PCA and dynamic PCA monitoring: Hotelling's :math:`T^2` and the SPE (Q) statistic.

The classical data-driven detectors of process monitoring (Chiang, Russell &
Braatz 2001, *Fault Detection and Diagnosis in Industrial Systems*, ch. 4; the
TEP comparison of their ch. 10).  A model is fitted on healthy data only.

Model
-----
Each of the :math:`m` variables is autoscaled with the healthy mean and
standard deviation, :math:`\tilde x = (x - \hat\mu) / \hat\sigma`
(variables that are constant on the healthy data are left out).  The sample
covariance of the :math:`n` healthy rows,
:math:`S = \tilde X^\top \tilde X / (n - 1) = V \Lambda V^\top` with
:math:`\lambda_1 \ge \dots \ge \lambda_m`, gives the loadings
:math:`P = V_{:, 1..a}` of the first :math:`a` principal components.

Statistics (per sample, higher = more abnormal)

.. math::

    T^2 = \tilde x^\top P \Lambda_a^{-1} P^\top \tilde x, \qquad
    \mathrm{SPE} = Q = \lVert (I - P P^\top)\,\tilde x \rVert^2 .

Control limits for a per-sample false-alarm rate :math:`\alpha` (F, chi-square,
Jackson-Mudholkar, Box and empirical) and the choice of the number of
components (an int, an explained fraction or parallel analysis) are in
:mod:`fdi.datadriven.pca_math`.

Dynamic PCA (Ku, Storer & Georgakis 1995) runs the same model on the
lagged vectors :math:`[x_k^\top, x_{k-1}^\top, \dots, x_{k-l}^\top]^\top`
(``lags`` = :math:`l`); the first :math:`l` samples of a record have no score.

EWMA-filtered statistics (``ewma`` = :math:`\lambda < 1`; MEWMA on PCA, as in
Wikström et al. 1998).  A small persistent mean shift in few variables is
hidden in the per-sample noise; the multivariate EWMA of Lowry, Woodall,
Champ & Rigdon (1992, *Technometrics* 34:46-53, Sec. 2) averages it out
first.  The autoscaled (lagged) rows are filtered,

.. math::

    \bar z_k = \lambda \tilde x_k + (1 - \lambda)\, \bar z_{k-1}, \qquad
    \bar z_{-1} = 0 \ \text{(the healthy mean)},

restarted at the start of every record (and of every group of ``fit`` and
:meth:`PCAT2.calibrate`); lost samples are skipped, as by every detector.
For independent rows with covariance :math:`\Sigma`, Lowry et al. give
:math:`\operatorname{cov}\bar z_k = \frac{\lambda}{2-\lambda}
[1 - (1-\lambda)^{2(k+1)}]\,\Sigma \to \frac{\lambda}{2-\lambda}\Sigma`,
so the statistics of :math:`\bar z` are scaled by the inverse of the
asymptotic factor,

.. math::

    T^2_{\lambda} = \frac{2-\lambda}{\lambda}\,
    \bar z^\top P \Lambda_a^{-1} P^\top \bar z, \qquad
    \mathrm{SPE}_{\lambda} = \frac{2-\lambda}{\lambda}\,
    \lVert (I - P P^\top)\,\bar z \rVert^2,

which keeps their nominal scale for white data (``ewma=1`` is the plain
statistic, bit for bit).  Real process data are autocorrelated, and then the
variance of :math:`\bar z` exceeds :math:`\frac{\lambda}{2-\lambda}\Sigma`:
the F, chi-square, Jackson-Mudholkar and Box limits are only nominal for the
filtered statistic.  The honest limit is a healthy quantile on healthy data
that were *not* used to fit the model: :meth:`PCAT2.calibrate` (and
:meth:`PCASPE.calibrate`) sets ``threshold_`` so.

The scaling :math:`\frac{2-\lambda}{\lambda}` assumes white rows.  With
``ewma_model="filtered"`` the statistic uses the covariance of the filtered
process itself, as Lowry et al.'s MEWMA statistic
:math:`\bar z^\top \Sigma_{\bar z}^{-1} \bar z` does, with
:math:`\Sigma_{\bar z}` estimated: a second PCA model is fitted on the
filtered healthy rows (each record's first :math:`\lceil 4/\lambda \rceil`
filtered rows, the filter's start-up, left out) and gives :math:`T^2` and SPE
of :math:`\bar z` unscaled.  On autocorrelated data this matters: a slow
variable's filtered spread is far above :math:`\frac{\lambda}{2-\lambda}`
of its raw one, a white variable's is not, and the white-noise scaling buries
a small shift of a white variable under the slow ones (measured on the
Tennessee Eastman process, IDV 5: ``benchmarks/tep_study.py``).

Two faces:

* :class:`PCAT2` and :class:`PCASPE`: :class:`fdi.decision.Detector`\ s on
  samples ``(n_samples, n_variables)`` in time order (``fit``,
  ``decision_function``, ``predict``, streaming ``update``; ``calibrate`` for
  a threshold from separate healthy data; ``ewma`` for the filtered
  statistic);
* :class:`PCAWindowDetector`: the harness's window-classifier face
  (``fit(X, y)`` on windows; only the healthy windows are used), registered
  as ``pca-t2``, ``pca-spe``, ``dpca-t2`` and ``dpca-spe``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Self

import numpy as np
from numpy.typing import NDArray
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.validation import check_is_fitted

from fdi._validation import as_residuals, check_int, valid_rows
from fdi.datadriven.pca_math import (
    EWMA_MODELS,
    PCAModel,
    _check_ewma,
    _segment_starts,
    ewma_filter,
    fit_pca,
    lagged,
    spe_limit,
    t2_limit,
)
from fdi.decision.base import (
    Detector,
    StatisticState,
    check_false_alarm_rate,
    empirical_threshold,
)
from fdi.exceptions import ParameterError, ShapeError

__all__ = [
    "PCASPE",
    "PCAT2",
    "PCAWindowDetector",
    "dpca_spe",
    "dpca_t2",
    "pca_spe",
    "pca_t2",
]

T2_LIMITS = ("f", "chi2", "empirical")
SPE_LIMITS = ("jackson-mudholkar", "box", "empirical")
STATISTICS = ("t2", "spe")


# ------------------------------------------------------------------ Detector face
class _LagState:
    """Streaming state: the last ``lags + 1`` samples and the EWMA of the autoscaled rows."""

    def __init__(self, det: _PCABase) -> None:
        self.det = det
        self.buf: list[NDArray[np.float64]] = []
        self.lam = _check_ewma(det.ewma)
        self.filt: NDArray[np.float64] | None = None

    def update(self, z: NDArray[np.float64]) -> float:
        lags = int(self.det.lags)
        self.buf.append(np.asarray(z, dtype=float))
        if len(self.buf) > lags + 1:
            self.buf.pop(0)
        if len(self.buf) < lags + 1:
            return math.nan
        row = np.concatenate(self.buf[::-1])[None, :]
        if self.lam == 1.0:
            return float(self.det._stat(row)[0])
        zs = self.det.model_.standardize(row)
        prev = np.zeros_like(zs) if self.filt is None else self.filt
        self.filt = self.lam * zs + (1.0 - self.lam) * prev
        return float(self.det._stat_standardized(self.filt)[0])


class _PCABase(Detector):
    """Shared machinery of :class:`PCAT2` and :class:`PCASPE`."""

    _statistic = "t2"
    _limits: tuple[str, ...] = T2_LIMITS
    # The detector pipeline's standardisation is off: the model autoscales
    # with the healthy mean and standard deviation itself (module docstring).
    scale = "none"
    scale_window = 500
    scale_guard = 100
    scale_refresh = 25

    def __init__(
        self,
        *,
        n_components: int | float | str = "parallel",
        lags: int = 0,
        limit: str = "f",
        false_alarm_rate: float = 0.01,
        n_draws: int = 50,
        random_state: int = 0,
        ewma: float = 1.0,
        ewma_model: str = "raw",
    ) -> None:
        self.n_components = n_components
        self.lags = lags
        self.limit = limit
        self.false_alarm_rate = false_alarm_rate
        self.n_draws = n_draws
        self.random_state = random_state
        self.ewma = ewma
        self.ewma_model = ewma_model

    def fit(self, R: Any, y: Any = None, groups: Any = None) -> Self:
        """Fit the PCA model and ``threshold_`` on healthy samples.

        Parameters
        ----------
        R : array_like, shape (n_samples, n_variables)
            Healthy samples in time order (NaN rows are lost samples).
        y : None
            Ignored.
        groups : array_like, shape (n_samples,), optional
            Record of each row when ``R`` concatenates several records: the
            lagged rows of dynamic PCA never span two records, and the EWMA
            restarts at every record.

        Returns
        -------
        Self
        """
        self._fit_groups: NDArray[Any] | None = None
        if groups is not None:
            Ra = np.asarray(R, dtype=float)
            self._fit_groups = _check_groups(Ra, groups)[valid_rows(Ra)]
        try:
            super().fit(R)
        finally:
            self._fit_groups = None
        self.threshold_source_ = self.limit
        return self

    def calibrate(self, R: Any, groups: Any = None) -> Self:
        r"""Set ``threshold_`` to the healthy :math:`1-\alpha` quantile of the score on ``R``.

        ``R`` must be healthy data that the model was **not** fitted on
        (e.g. validation runs): the quantile of the fit data is optimistic, and
        the distributional limits are only nominal for autocorrelated data and
        for the EWMA-filtered statistic (module docstring).  Every record is
        scored from its start (:meth:`decision_function`'s rule: the first
        ``lags`` samples and lost samples carry no score and are left out).

        Parameters
        ----------
        R : array_like, shape (n_samples, n_variables)
            Healthy samples in time order (NaN rows are lost samples).
        groups : array_like, shape (n_samples,), optional
            Record of each row when ``R`` concatenates several records (each
            scored from its own start); default: ``R`` is one record.

        Returns
        -------
        Self
            With ``threshold_``, ``n_calibration_`` (scores it rests on) and
            ``threshold_source_ = "calibration"``.
        """
        check_is_fitted(self, "threshold_")
        far = check_false_alarm_rate(self.false_alarm_rate)
        Ra = as_residuals("R", R, self.n_residuals_)
        g = np.zeros(Ra.shape[0]) if groups is None else _check_groups(Ra, groups)
        values, first = np.unique(g, return_index=True)
        parts = []
        for v in values[np.argsort(first)]:
            Z = self.scaler_.transform(Ra[g == v])
            Zv = Z[valid_rows(Z)]
            if Zv.shape[0]:
                s = self._batch_scores(np.ascontiguousarray(Zv))
                parts.append(s[np.isfinite(s)])
        scores = np.concatenate(parts) if parts else np.empty(0)
        self.threshold_ = empirical_threshold(scores, far)
        self.n_calibration_ = int(scores.size)
        self.threshold_source_ = "calibration"
        self.reset()
        return self

    def _check_params(self) -> None:
        check_int("lags", self.lags, 0)
        check_int("n_draws", self.n_draws, 1)
        _check_ewma(self.ewma)
        if self.ewma_model not in EWMA_MODELS:
            raise ParameterError(
                f"ewma_model must be one of {', '.join(repr(s) for s in EWMA_MODELS)}; "
                f"found {self.ewma_model!r}"
            )
        if not isinstance(self.limit, str) or self.limit not in self._limits:
            raise ParameterError(
                f"limit must be one of {', '.join(repr(s) for s in self._limits)}; "
                f"found {self.limit!r}"
            )

    def _stat(self, rows: NDArray[np.float64]) -> NDArray[np.float64]:
        t2, spe = self.model_.scores(rows)
        return t2 if self._statistic == "t2" else spe

    def _stat_standardized(self, filt: NDArray[np.float64]) -> NDArray[np.float64]:
        """Statistic of EWMA-filtered autoscaled rows (module docstring)."""
        fm = getattr(self, "filter_model_", None)
        if fm is not None:
            t2, spe = fm.scores(filt)
            return t2 if self._statistic == "t2" else spe
        lam = float(self.ewma)
        t2, spe = self.model_.scores_standardized(filt)
        return ((2.0 - lam) / lam) * (t2 if self._statistic == "t2" else spe)

    def _stat_model(self) -> PCAModel:
        """Return the model the statistic and its limits use (the filtered one if fitted)."""
        fm: PCAModel | None = getattr(self, "filter_model_", None)
        return self.model_ if fm is None else fm

    def _fit_statistic(self, Z: NDArray[np.float64]) -> None:
        rows, ok = lagged(Z, int(self.lags), self._fit_groups)
        self.model_ = fit_pca(
            rows, self.n_components, n_draws=int(self.n_draws), random_state=self.random_state
        )
        self.filter_model_: PCAModel | None = None
        lam = _check_ewma(self.ewma)
        if self.ewma_model == "filtered" and lam < 1.0:
            g = None if self._fit_groups is None else self._fit_groups[ok]
            filt = ewma_filter(self.model_.standardize(rows), lam, g)
            keep = np.ones(filt.shape[0], dtype=bool)
            burn = math.ceil(4.0 / lam)
            for a in _segment_starts(filt.shape[0], g):
                keep[a : a + burn] = False
            if int(keep.sum()) < 2 * filt.shape[1]:
                raise ParameterError(
                    f"ewma_model='filtered' needs at least {2 * filt.shape[1]} filtered healthy "
                    f"rows after each record's first {burn}; found {int(keep.sum())}"
                )
            self.filter_model_ = fit_pca(
                filt[keep],
                self.n_components,
                n_draws=int(self.n_draws),
                random_state=self.random_state,
            )
        self.n_components_ = self._stat_model().n_components_

    def _batch_scores(self, Z: NDArray[np.float64]) -> NDArray[np.float64]:
        groups = getattr(self, "_fit_groups", None)
        if groups is not None and groups.shape[0] != Z.shape[0]:
            groups = None
        rows, ok = lagged(Z, int(self.lags), groups)
        out = np.full(Z.shape[0], np.nan)
        lam = _check_ewma(self.ewma)
        if lam == 1.0:
            out[ok] = self._stat(rows)
        else:
            g = None if groups is None else groups[ok]
            filt = ewma_filter(self.model_.standardize(rows), lam, g)
            out[ok] = self._stat_standardized(filt)
        return out

    def _new_state(self) -> StatisticState:
        return _LagState(self)

    def _analytic(self, far: float) -> float:
        raise NotImplementedError

    def _calibrate(self, scores: NDArray[np.float64], far: float) -> float:
        if self.limit == "empirical":
            return empirical_threshold(scores, far)
        return self._analytic(far)


def _check_groups(R: NDArray[np.float64], groups: Any) -> NDArray[Any]:
    """Return ``groups`` as a 1-D array with one entry per row of ``R``, or raise."""
    g = np.asarray(groups).reshape(-1)
    n = R.shape[0] if R.ndim else 0
    if R.ndim != 2 or g.shape[0] != n:
        raise ShapeError(
            f"groups must have one entry per row of R ({n}); found shape {np.shape(groups)}"
        )
    return g


class PCAT2(_PCABase):
    r"""Hotelling's :math:`T^2` of a (dynamic) PCA model (module docstring).

    Parameters
    ----------
    n_components : int, float in (0, 1) or "parallel"
        Retained components :math:`a` (module docstring).
    lags : int
        :math:`l`: 0 for PCA, > 0 for dynamic PCA.
    limit : {"f", "chi2", "empirical"}
        Control limit ``threshold_``.
    false_alarm_rate : float
        Per-sample rate :math:`\alpha` the limit is set for, in (0, 0.5).
    n_draws, random_state : int
        Parallel analysis draws and their seed.
    ewma : float
        :math:`\lambda \in (0, 1]` of the EWMA filter before the statistic
        (module docstring); 1 (default): no filter.  With :math:`\lambda < 1`
        the ``limit`` is only nominal: use :meth:`calibrate`.
    ewma_model : {"raw", "filtered"}
        With :math:`\lambda < 1`: the raw model with the white-noise scaling
        :math:`(2-\lambda)/\lambda` (default), or a model of the filtered
        healthy rows (the MEWMA covariance estimated; module docstring).

    Attributes
    ----------
    model_ : PCAModel
        The model of the (lagged) autoscaled rows.
    filter_model_ : PCAModel or None
        The model of the filtered rows (``ewma_model="filtered"``), else None.
    n_components_ : int
        Components of the model the statistic uses.
    threshold_ : float
    threshold_source_ : str
        Where ``threshold_`` comes from: the ``limit`` of ``fit`` or
        ``"calibration"`` (:meth:`calibrate`).
    """

    _statistic = "t2"
    _limits = T2_LIMITS

    def _analytic(self, far: float) -> float:
        kind = "chi2" if self.limit == "chi2" else "f"
        m = self._stat_model()
        return t2_limit(m.n_components_, m.n_samples_, far, kind)


class PCASPE(_PCABase):
    r"""The squared prediction error (Q) of a (dynamic) PCA model (module docstring).

    Parameters
    ----------
    n_components : int, float in (0, 1) or "parallel"
        Retained components :math:`a`.
    lags : int
        :math:`l`: 0 for PCA, > 0 for dynamic PCA.
    limit : {"jackson-mudholkar", "box", "empirical"}
        Control limit ``threshold_``.
    false_alarm_rate : float
        Per-sample rate :math:`\alpha`, in (0, 0.5).
    n_draws, random_state : int
        Parallel analysis draws and their seed.
    ewma : float
        :math:`\lambda \in (0, 1]` of the EWMA filter before the statistic
        (module docstring); 1 (default): no filter.  With :math:`\lambda < 1`
        the ``limit`` is only nominal: use :meth:`calibrate`.
    ewma_model : {"raw", "filtered"}
        With :math:`\lambda < 1`: the raw model with the white-noise scaling
        :math:`(2-\lambda)/\lambda` (default), or a model of the filtered
        healthy rows (the MEWMA covariance estimated; module docstring).

    Attributes
    ----------
    model_ : PCAModel
        The model of the (lagged) autoscaled rows.
    filter_model_ : PCAModel or None
        The model of the filtered rows (``ewma_model="filtered"``), else None.
    n_components_ : int
        Components of the model the statistic uses.
    threshold_ : float
    threshold_source_ : str
        Where ``threshold_`` comes from: the ``limit`` of ``fit`` or
        ``"calibration"`` (:meth:`calibrate`).
    """

    _statistic = "spe"
    _limits = SPE_LIMITS

    def __init__(
        self,
        *,
        n_components: int | float | str = "parallel",
        lags: int = 0,
        limit: str = "jackson-mudholkar",
        false_alarm_rate: float = 0.01,
        n_draws: int = 50,
        random_state: int = 0,
        ewma: float = 1.0,
        ewma_model: str = "raw",
    ) -> None:
        super().__init__(
            n_components=n_components,
            lags=lags,
            limit=limit,
            false_alarm_rate=false_alarm_rate,
            n_draws=n_draws,
            random_state=random_state,
            ewma=ewma,
            ewma_model=ewma_model,
        )

    def _analytic(self, far: float) -> float:
        return spe_limit(self._stat_model(), far, self.limit)


# ------------------------------------------------------------------ window face
class PCAWindowDetector(ClassifierMixin, BaseEstimator):
    r"""A (dynamic) PCA statistic as a binary window classifier for the harness.

    ``fit(X, y)`` fits the PCA model on the samples of the healthy windows
    (``y == 0``; all windows when ``y`` is None); a window's score is the mean
    (``reduce="mean"``) or the last value (``"last"``) of the per-sample
    statistic over the window (dynamic PCA: over its samples with ``lags``
    predecessors inside the window), and the window is called faulty
    (class 1) when its score exceeds ``threshold_``, the :math:`1-\alpha`
    quantile of the healthy training windows' scores (the distributional
    limits hold for single samples, not for window means).

    Parameters
    ----------
    statistic : {"t2", "spe"}
        Hotelling's :math:`T^2` or the SPE.
    n_components : int, float in (0, 1) or "parallel"
        Retained components.
    lags : int
        0 for PCA, > 0 for dynamic PCA (< window length).
    false_alarm_rate : float
        Window false-alarm rate :math:`\alpha` of the threshold.
    reduce : {"mean", "last"}
        Window score from the per-sample statistic.
    channels : sequence of int, optional
        Window channels to use (default all; constant ones are left out).
    n_draws, random_state : int
        Parallel analysis draws and their seed.

    Attributes
    ----------
    model_ : PCAModel
    threshold_ : float
    classes_ : ndarray, ``[0, 1]``
    """

    def __init__(
        self,
        statistic: str = "t2",
        n_components: int | float | str = "parallel",
        lags: int = 0,
        false_alarm_rate: float = 0.01,
        reduce: str = "mean",
        channels: Sequence[int] | None = None,
        n_draws: int = 50,
        random_state: int = 0,
    ) -> None:
        self.statistic = statistic
        self.n_components = n_components
        self.lags = lags
        self.false_alarm_rate = false_alarm_rate
        self.reduce = reduce
        self.channels = channels
        self.n_draws = n_draws
        self.random_state = random_state

    def _windows(self, X: Any) -> NDArray[np.float64]:
        W = np.asarray(X, dtype=float)
        if W.ndim != 3:
            raise ShapeError(
                f"X must be windows of shape (n_windows, window_len, n_channels); found {W.shape}"
            )
        if hasattr(self, "n_channels_") and W.shape[2] != self.n_channels_:
            raise ShapeError(f"X has {W.shape[2]} channels; expected {self.n_channels_} as in fit")
        if not np.isfinite(W).all():
            raise ParameterError("X must be finite (fill lost samples first); found NaN or inf")
        return W

    def _rows(self, W: NDArray[np.float64]) -> NDArray[np.float64]:
        """Lagged rows of every window: ``(n_windows, L - lags, c (lags + 1))``."""
        sel = W[:, :, self.channels_]
        L, lg = sel.shape[1], int(self.lags)
        return np.concatenate([sel[:, lg - j : L - j, :] for j in range(lg + 1)], axis=2)

    def _scores(self, W: NDArray[np.float64]) -> NDArray[np.float64]:
        R = self._rows(W)
        n, k, d = R.shape
        t2, spe = self.model_.scores(R.reshape(n * k, d))
        s = (t2 if self.statistic == "t2" else spe).reshape(n, k)
        return s.mean(axis=1) if self.reduce == "mean" else s[:, -1]

    def fit(self, X: Any, y: Any = None) -> Self:
        """Fit the model and the window threshold on the healthy windows.

        Parameters
        ----------
        X : array_like, shape (n_windows, window_len, n_channels)
        y : array_like, shape (n_windows,), optional
            Window classes; 0 marks the healthy windows used.

        Returns
        -------
        Self
        """
        if not isinstance(self.statistic, str) or self.statistic not in STATISTICS:
            raise ParameterError(f"statistic must be 't2' or 'spe'; found {self.statistic!r}")
        if self.reduce not in ("mean", "last"):
            raise ParameterError(f"reduce must be 'mean' or 'last'; found {self.reduce!r}")
        for k in ("n_channels_", "channels_"):
            self.__dict__.pop(k, None)
        W = self._windows(X)
        lags = check_int("lags", self.lags, 0)
        if lags >= W.shape[1]:
            raise ParameterError(f"lags must be < the window length {W.shape[1]}; found {lags}")
        far = float(self.false_alarm_rate)
        if not 0.0 < far < 0.5:
            raise ParameterError(f"false_alarm_rate must lie in (0, 0.5); found {far!r}")
        if y is not None:
            yv = np.asarray(y).reshape(-1)
            if yv.shape[0] != W.shape[0]:
                raise ShapeError(f"y must have {W.shape[0]} entries; found {yv.shape[0]}")
            W = W[yv == 0]
            if W.shape[0] == 0:
                raise ParameterError("fit needs healthy windows (y == 0); found none")
        self.n_channels_ = int(np.asarray(X).shape[2])
        c = self.n_channels_
        if self.channels is None:
            self.channels_ = list(range(c))
        else:
            self.channels_ = [int(i) for i in self.channels]
            if not self.channels_ or any(not 0 <= i < c for i in self.channels_):
                raise ParameterError(
                    f"channels must be indices in [0, {c}); found {list(self.channels)!r}"
                )
        R = self._rows(W)
        self.model_ = fit_pca(
            R.reshape(-1, R.shape[2]),
            self.n_components,
            n_draws=int(self.n_draws),
            random_state=int(self.random_state),
        )
        self.threshold_ = empirical_threshold(self._scores(W), far)
        self.classes_ = np.array([0, 1])
        return self

    def decision_function(self, X: Any) -> NDArray[np.float64]:
        """Window scores, higher = more abnormal.

        Parameters
        ----------
        X : array_like, shape (n_windows, window_len, n_channels)

        Returns
        -------
        ndarray, shape (n_windows,)
        """
        check_is_fitted(self, "threshold_")
        return self._scores(self._windows(X))

    def predict(self, X: Any) -> NDArray[np.int_]:
        """1 (fault) where the window score exceeds ``threshold_``, else 0.

        Parameters
        ----------
        X : array_like, shape (n_windows, window_len, n_channels)

        Returns
        -------
        ndarray of int, shape (n_windows,)
        """
        return (self.decision_function(X) > self.threshold_).astype(int)


# ------------------------------------------------------------------ registry factories
def _tag(label: str, description: str) -> Any:
    def deco(fn: Any) -> Any:
        fn.fdi_family = "learned"
        fn.fdi_label = label
        fn.fdi_description = description
        return fn

    return deco


@_tag("PCA-T²", "PCA, Hotelling T² of the window (healthy-quantile threshold), fault vs healthy")
def pca_t2(**params: Any) -> PCAWindowDetector:
    """:class:`PCAWindowDetector` with ``statistic="t2"`` (registry name ``pca-t2``)."""
    return PCAWindowDetector(**{"statistic": "t2", **params})


@_tag("PCA-SPE", "PCA, SPE (Q) of the window (healthy-quantile threshold), fault vs healthy")
def pca_spe(**params: Any) -> PCAWindowDetector:
    """:class:`PCAWindowDetector` with ``statistic="spe"`` (registry name ``pca-spe``)."""
    return PCAWindowDetector(**{"statistic": "spe", **params})


@_tag("DPCA-T²", "Dynamic PCA (2 lags), Hotelling T² of the window, fault vs healthy")
def dpca_t2(**params: Any) -> PCAWindowDetector:
    """:class:`PCAWindowDetector` with ``statistic="t2", lags=2`` (``dpca-t2``)."""
    return PCAWindowDetector(**{"statistic": "t2", "lags": 2, **params})


@_tag("DPCA-SPE", "Dynamic PCA (2 lags), SPE (Q) of the window, fault vs healthy")
def dpca_spe(**params: Any) -> PCAWindowDetector:
    """:class:`PCAWindowDetector` with ``statistic="spe", lags=2`` (``dpca-spe``)."""
    return PCAWindowDetector(**{"statistic": "spe", "lags": 2, **params})
