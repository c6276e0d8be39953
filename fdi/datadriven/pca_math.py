r"""PCA math: lagged and EWMA-filtered data, the PCA model and the T² and SPE limits.

The statistics and control limits of :mod:`fdi.datadriven.pca` (Chiang,
Russell & Braatz 2001, *Fault Detection and Diagnosis in Industrial Systems*,
ch. 4; Jackson & Mudholkar 1979 and Box 1954 for the SPE limit; Horn 1965 for
parallel analysis); that module's docstring states the model and the
equations.

Control limits for a per-sample false-alarm rate :math:`\alpha`

* :math:`T^2`, ``limit="f"`` (Tracy, Young & Mason 1992; Chiang et al. 2001,
  ch. 4): :math:`T^2_\alpha = \frac{a (n-1)(n+1)}{n (n-a)} F_{1-\alpha}(a, n-a)`;
  ``limit="chi2"``: :math:`\chi^2_{1-\alpha}(a)` (its large-:math:`n` limit);
* SPE, ``limit="jackson-mudholkar"`` (Jackson & Mudholkar 1979):

  .. math::

      Q_\alpha = \theta_1 \left[ \frac{c_\alpha \sqrt{2 \theta_2 h_0^2}}{\theta_1}
      + 1 + \frac{\theta_2 h_0 (h_0 - 1)}{\theta_1^2} \right]^{1/h_0},
      \quad \theta_i = \sum_{j=a+1}^{m} \lambda_j^i,
      \quad h_0 = 1 - \frac{2 \theta_1 \theta_3}{3 \theta_2^2},

  :math:`c_\alpha` the standard normal :math:`1-\alpha` quantile;
  ``limit="box"`` (Box 1954; Nomikos & MacGregor 1995):
  :math:`Q_\alpha = g\,\chi^2_{1-\alpha}(h)`, :math:`g = \theta_2/\theta_1`,
  :math:`h = \theta_1^2/\theta_2`;
* either statistic, ``limit="empirical"``: the :math:`1-\alpha` quantile of
  the statistic on the healthy fit data (pyod's rule; it absorbs the
  autocorrelation and non-normality that the distributional limits ignore).

Number of components ``n_components``: an int :math:`a`; a float in (0, 1),
the smallest :math:`a` whose components explain that fraction of the
variance; or ``"parallel"``, Horn's (1965) parallel analysis: keep the leading
components whose eigenvalue exceeds the 95th percentile (Glorfeld 1995) of the
eigenvalues of the same rank of ``n_draws`` standard-normal data sets of the
same size (seeded).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.signal import lfilter
from scipy.stats import chi2, f, norm

from fdi.exceptions import ParameterError, ShapeError

__all__ = [
    "EWMA_MODELS",
    "PCAModel",
    "ewma_filter",
    "fit_pca",
    "lagged",
    "parallel_analysis",
    "spe_limit",
    "t2_limit",
]


def lagged(
    X: NDArray[np.float64], lags: int, groups: NDArray[Any] | None = None
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    r"""Lagged rows :math:`[x_k, x_{k-1}, \dots, x_{k-l}]` (Ku et al. 1995).

    Parameters
    ----------
    X : ndarray of shape (n, m)
        Samples in time order.
    lags : int
        :math:`l \ge 0`.
    groups : ndarray of shape (n,), optional
        Record of each row; a lagged row never spans two records.

    Returns
    -------
    rows : ndarray of shape (n_ok, m (l + 1))
        The lagged vectors of the samples that have ``l`` predecessors.
    ok : ndarray of bool, shape (n,)
        Which samples ``rows`` belongs to.
    """
    n = X.shape[0]
    ok = np.zeros(n, dtype=bool)
    ok[lags:] = True
    if groups is not None and lags:
        g = np.asarray(groups)
        same = np.ones(n, dtype=bool)
        for j in range(1, lags + 1):
            same[j:] &= g[j:] == g[:-j]
        ok &= same
    idx = np.flatnonzero(ok)
    rows = np.concatenate([X[idx - j] for j in range(lags + 1)], axis=1)
    return rows, ok


#: The two models of the EWMA-filtered statistic (module docstring).
EWMA_MODELS = ("raw", "filtered")


def _check_ewma(value: Any) -> float:
    """Return the EWMA weight as a float in (0, 1], or raise."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(
            f"ewma must be a real number in (0, 1]; found {type(value).__name__} {value!r}"
        )
    lam = float(value)
    if not (math.isfinite(lam) and 0.0 < lam <= 1.0):
        raise ParameterError(f"ewma must lie in (0, 1] (1 = no filter); found {lam!r}")
    return lam


def _segment_starts(n: int, groups: NDArray[Any] | None) -> NDArray[np.int64]:
    """Return the indices where a new record starts: 0 and every change of ``groups``."""
    if groups is None or n == 0:
        return np.zeros(1 if n else 0, dtype=np.int64)
    g = np.asarray(groups)
    return np.concatenate([[0], np.flatnonzero(g[1:] != g[:-1]) + 1]).astype(np.int64)


def ewma_filter(
    X: NDArray[np.float64], lam: float, groups: NDArray[Any] | None = None
) -> NDArray[np.float64]:
    r"""Multivariate EWMA of the rows of ``X`` (Lowry et al. 1992, Sec. 2), started at 0.

    :math:`\bar z_k = \lambda x_k + (1 - \lambda) \bar z_{k-1}`,
    :math:`\bar z_{-1} = 0`: the IIR filter ``scipy.signal.lfilter([lam],
    [1, lam - 1])`` along the rows, restarted where ``groups`` changes.

    Parameters
    ----------
    X : ndarray of shape (n, m)
        Rows in time order (no NaN: lost samples are removed before).
    lam : float
        :math:`\lambda \in (0, 1]`; 1 returns a copy of ``X``.
    groups : ndarray of shape (n,), optional
        Record of each row; the filter restarts at 0 at every change.

    Returns
    -------
    ndarray of shape (n, m)
        The filtered rows.
    """
    lam = _check_ewma(lam)
    X = np.asarray(X, dtype=float)
    if X.ndim != 2:
        raise ShapeError(f"X must be 2-D (n_samples, n_variables); found shape {X.shape}")
    if groups is not None and np.shape(groups) != (X.shape[0],):
        raise ShapeError(
            f"groups must have one entry per row of X ({X.shape[0]}); "
            f"found shape {np.shape(groups)}"
        )
    if lam == 1.0:
        return X.copy()
    out = np.empty_like(X)
    starts = _segment_starts(X.shape[0], groups)
    ends = np.append(starts[1:], X.shape[0])
    for a, b in zip(starts, ends, strict=True):
        out[a:b] = lfilter([lam], [1.0, lam - 1.0], X[a:b], axis=0)
    return out


def parallel_analysis(
    n: int,
    eigenvalues: NDArray[np.float64],
    *,
    n_draws: int = 50,
    quantile: float = 0.95,
    random_state: int = 0,
) -> int:
    """Return the number of components whose eigenvalue beats random data's (Horn 1965).

    A leading eigenvalue of the correlation matrix is kept while it exceeds
    the ``quantile`` of the eigenvalues of the same rank of ``n_draws``
    standard-normal data sets of shape ``(n, m)``: Horn's parallel analysis
    with Glorfeld's (1995) 95th-percentile rule, which keeps fewer noise
    components than Horn's mean.

    Parameters
    ----------
    n : int
        Number of samples behind ``eigenvalues``.
    eigenvalues : ndarray of shape (m,)
        Eigenvalues of the correlation matrix, in decreasing order.
    n_draws : int
        Random data sets drawn.
    quantile : float
        Quantile of the random eigenvalues to beat.
    random_state : int
        Seed of the draws.

    Returns
    -------
    int
        The number of leading eigenvalues above the reference (at least 1).
    """
    m = eigenvalues.size
    rng = np.random.default_rng(random_state)
    draws = np.empty((n_draws, m))
    for i in range(n_draws):
        Z = rng.standard_normal((n, m))
        draws[i] = np.sort(np.linalg.eigvalsh(np.corrcoef(Z, rowvar=False)))[::-1]
    ref = np.quantile(draws, quantile, axis=0)
    above = eigenvalues > ref
    a = int(np.argmin(above)) if not above.all() else m
    return max(1, a)


class PCAModel:
    r"""A fitted PCA model (:func:`fit_pca`); attributes as in the module docstring.

    Attributes
    ----------
    mean_, scale_ : ndarray of shape (m_kept,)
        Autoscaling of the kept variables.
    keep_ : ndarray of int
        Indices of the variables kept (not constant on the fit data).
    eigenvalues_ : ndarray of shape (m_kept,)
        :math:`\lambda_1 \ge \dots \ge \lambda_m` of the autoscaled covariance.
    components_ : ndarray of shape (m_kept, a)
        Loadings :math:`P`.
    n_components_ : int
        :math:`a`.
    n_samples_ : int
        :math:`n`, rows the model was fitted on.
    """

    def __init__(
        self,
        mean: NDArray[np.float64],
        scale: NDArray[np.float64],
        keep: NDArray[np.int64],
        eigenvalues: NDArray[np.float64],
        vectors: NDArray[np.float64],
        a: int,
        n: int,
    ) -> None:
        self.mean_ = mean
        self.scale_ = scale
        self.keep_ = keep
        self.eigenvalues_ = eigenvalues
        self.components_ = vectors[:, :a]
        self.n_components_ = a
        self.n_samples_ = n

    def standardize(self, X: NDArray[np.float64]) -> NDArray[np.float64]:
        r"""Autoscaled kept variables :math:`\tilde x` of the rows of ``X`` (all ``m``)."""
        return np.asarray((X[:, self.keep_] - self.mean_) / self.scale_, dtype=float)

    def scores(self, X: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:math:`T^2` and SPE of the rows of ``X`` (all ``m`` variables)."""
        return self.scores_standardized(self.standardize(X))

    def scores_standardized(
        self, Z: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:math:`T^2` and SPE of autoscaled rows ``Z`` (:meth:`standardize`'s output)."""
        T = Z @ self.components_
        t2 = np.sum(T * T / self.eigenvalues_[: self.n_components_], axis=1)
        E = Z - T @ self.components_.T
        spe = np.sum(E * E, axis=1)
        return t2, spe

    def theta(self, i: int) -> float:
        r""":math:`\theta_i = \sum_{j > a} \lambda_j^i` (residual eigenvalues)."""
        lam = np.clip(self.eigenvalues_[self.n_components_ :], 0.0, None)
        return float(np.sum(lam**i))


def fit_pca(
    X: NDArray[np.float64],
    n_components: int | float | str,
    *,
    n_draws: int = 50,
    random_state: int = 0,
) -> PCAModel:
    """Fit the PCA model of the module docstring on healthy rows ``X``.

    Parameters
    ----------
    X : ndarray of shape (n, m)
        Healthy samples (rows), no NaN.
    n_components : int, float in (0, 1) or "parallel"
        Module docstring.
    n_draws, random_state
        Of the parallel analysis.

    Returns
    -------
    PCAModel
    """
    n = X.shape[0]
    if n < 3:
        raise ParameterError(f"fitting a PCA model needs at least 3 healthy samples; found {n}")
    mean = X.mean(axis=0)
    std = X.std(axis=0, ddof=1)
    keep = np.flatnonzero(std > 1e-10 * np.maximum(1.0, np.abs(mean)))
    if keep.size < 2:
        raise ParameterError(
            f"PCA needs at least 2 variables that vary on the healthy data; found {keep.size}"
        )
    Z = (X[:, keep] - mean[keep]) / std[keep]
    # Eigen-decomposition of the covariance (symmetric: eigh), largest first.
    lam, V = np.linalg.eigh(Z.T @ Z / (n - 1))
    order = np.argsort(lam)[::-1]
    lam, V = lam[order], V[:, order]
    # A fixed sign per loading (largest entry positive) so refits agree.
    V = V * np.where(V[np.argmax(np.abs(V), axis=0), np.arange(V.shape[1])] < 0, -1.0, 1.0)
    mk = keep.size
    if isinstance(n_components, str):
        if n_components != "parallel":
            raise ParameterError(
                f"n_components must be an int, a float in (0, 1) or 'parallel'; "
                f"found {n_components!r}"
            )
        a = parallel_analysis(n, lam, n_draws=n_draws, random_state=random_state)
    elif isinstance(n_components, (int, np.integer)) and not isinstance(n_components, bool):
        a = int(n_components)
        if not 1 <= a <= mk - 1:
            raise ParameterError(
                f"n_components must lie in [1, {mk - 1}] (kept variables minus one); found {a}"
            )
    elif isinstance(n_components, (float, np.floating)):
        frac = float(n_components)
        if not 0.0 < frac < 1.0:
            raise ParameterError(f"a float n_components must lie in (0, 1); found {frac!r}")
        cum = np.cumsum(lam) / np.sum(lam)
        a = int(np.searchsorted(cum, frac) + 1)
    else:
        raise TypeError(
            f"n_components must be an int, a float or 'parallel'; found "
            f"{type(n_components).__name__}"
        )
    a = min(a, mk - 1)
    if lam[a - 1] <= 1e-10 * lam[0]:  # numerically zero: T² would divide by rounding noise
        raise ParameterError(
            f"the healthy data have rank < {a}; found eigenvalue {lam[a - 1]:.3g} for "
            f"component {a}: lower n_components"
        )
    return PCAModel(mean[keep], std[keep], keep, lam, V, a, n)


def t2_limit(a: int, n: int, alpha: float, kind: str = "f") -> float:
    """Control limit of :math:`T^2` (module docstring), ``kind`` "f" or "chi2".

    Parameters
    ----------
    a : int
        Retained components.
    n : int
        Samples the model was fitted on.
    alpha : float
        Per-sample false-alarm rate.
    kind : {"f", "chi2"}
    """
    if kind == "chi2":
        return float(chi2.ppf(1.0 - alpha, a))
    if n <= a:
        raise ParameterError(f"the F limit needs more samples than components ({a}); found {n}")
    return float(a * (n - 1) * (n + 1) / (n * (n - a)) * f.ppf(1.0 - alpha, a, n - a))


def spe_limit(model: PCAModel, alpha: float, kind: str = "jackson-mudholkar") -> float:
    r"""Control limit of SPE (module docstring), ``kind`` "jackson-mudholkar" or "box".

    Parameters
    ----------
    model : PCAModel
        The fitted model (its residual eigenvalues give the :math:`\theta_i`).
    alpha : float
        Per-sample false-alarm rate.
    kind : {"jackson-mudholkar", "box"}
    """
    t1, t2, t3 = model.theta(1), model.theta(2), model.theta(3)
    if t1 <= 0.0 or t2 <= 0.0:
        raise ParameterError(
            "the SPE limit needs a residual subspace with positive variance; found "
            f"theta1={t1:.3g}, theta2={t2:.3g} (lower n_components)"
        )
    if kind == "box":
        g, h = t2 / t1, t1 * t1 / t2
        return float(g * chi2.ppf(1.0 - alpha, h))
    h0 = 1.0 - 2.0 * t1 * t3 / (3.0 * t2 * t2)
    c = float(norm.ppf(1.0 - alpha))
    inner = c * math.sqrt(2.0 * t2 * h0 * h0) / t1 + 1.0 + t2 * h0 * (h0 - 1.0) / (t1 * t1)
    return float(t1 * inner ** (1.0 / h0))
