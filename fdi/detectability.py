r"""Detectability of a fault, window by window: is the label in the signal.

The index answers, for every window of a record, how well an *ideal*
detector that knows the fault's exact signature could tell the window from a
fault-free one.  It is computed from a **paired run**: the same scenario and
seed without the fault, so that the signature is

.. math::

    d_{kc} = y^{clean}_{faulty,kc} - y^{clean}_{healthy,kc}

for sample :math:`k` and measured channel :math:`c`.  With independent
Gaussian measurement noise of variance :math:`\sigma_{kc}^2`, the log-likelihood
ratio of "fault" against "healthy" over a window :math:`W` is Gaussian with
mean :math:`\pm d^2/2` and variance :math:`d^2`, where (Kay 1998, *Fundamentals
of Statistical Signal Processing II*, sec. 4.3; Basseville & Nikiforov 1993,
sec. 2.2)

.. math::

    d^2_W = \sum_{k \in W} \sum_c \frac{d_{kc}^2}{\sigma_{kc}^2}.

The known-signature Neyman–Pearson test at false-alarm probability
:math:`\alpha` per window detects with probability
:math:`P_D = \Phi(\sqrt{d^2_W} - z_{1-\alpha})`, so :math:`P_D = 1/2` exactly at
the **limit** :math:`d^{2*} = z_{1-\alpha}^2` (:data:`D2_LIMIT`, 9.55 for
:math:`\alpha = 10^{-3}`).  The index is reported in multiples of that limit:
1 means the ideal detector finds the window's fault half the time.

**Nuisances.**  Some things no method can know: an unknown load level, the
initial winding temperature, the phase of a vibration.  A fault whose
signature an admissible change of those could produce carries no
information.  Each nuisance :math:`j` is given by its effect per unit,
:math:`n_j` (same shape as :math:`d`), and the interval its coefficient
may take, :math:`\theta_j \in [l_j, h_j]` (the range the data set draws it
from, relative to the paired run's value; :math:`\pm\infty` for an
unbounded one such as a phase).  The index uses the distance from the
signature to the set of nuisance effects (a matched-subspace detector with
a bounded nuisance, Scharf & Friedlander 1994):

.. math::

    d^2_W = \min_{l \le \theta \le h}
        \left\| \Sigma_W^{-1/2} \left(d_W - N_W \theta\right) \right\|^2,

a bounded linear least-squares problem per window
(``scipy.optimize.lsq_linear``).  With no nuisance it reduces to the sum
above; with an unbounded nuisance it is the energy of :math:`d` orthogonal
to :math:`n`; with a bounded one only what no admissible value explains
remains.  The nuisance effects are linearised at the paired run.

Special cases: a channel with zero noise variance on which the signature is
non-zero gives ``inf`` (a noiseless channel sees any change); a sample that is
missing (NaN) in the faulty run and present in the paired run gives ``inf``
(a dropout is its own evidence).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import lsq_linear
from scipy.stats import norm

from fdi.data.record import Record
from fdi.exceptions import ParameterError, ShapeError
from fdi.metrics import detection_probability

__all__ = [
    "D2_LIMIT",
    "FALSE_ALARM_PER_WINDOW",
    "Nuisance",
    "detection_probability",
    "window_detectability",
]

#: Per-window false-alarm probability of the ideal detector the limit refers to.
FALSE_ALARM_PER_WINDOW = 1e-3
#: The limit :math:`d^{2*} = z_{0.999}^2`: 50 % detection at 1e-3 false alarms per window.
D2_LIMIT = float(norm.ppf(1.0 - FALSE_ALARM_PER_WINDOW) ** 2)


@dataclass(frozen=True)
class Nuisance:
    """What no method can know: its effect per unit on the measured channels, and its range.

    Attributes
    ----------
    name : str
        What it is (for messages and documentation).
    effect : ndarray of shape (n_samples, n_channels)
        Change of the clean measured channels per unit of the coefficient,
        linearised at the paired run.
    low, high : ndarray of shape (n_windows,) or float
        Admissible range of the coefficient in each window (``-inf``/``inf``
        for an unbounded nuisance); must contain 0 (the paired run itself).
    """

    name: str
    effect: NDArray[np.float64]
    low: NDArray[np.float64] | float = -math.inf
    high: NDArray[np.float64] | float = math.inf


def _as_bounds(value: NDArray[np.float64] | float, n: int, name: str) -> NDArray[np.float64]:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    if np.any(np.isnan(arr)):
        raise ParameterError(f"nuisance {name!r} bounds must not be NaN")
    return arr


def window_detectability(
    faulty: Record,
    healthy: Record | None,
    *,
    starts: Sequence[int] | NDArray[np.int64],
    length: int,
    noise_var: NDArray[np.float64] | None = None,
    nuisances: Sequence[Nuisance] = (),
    channels: Sequence[str] | None = None,
) -> NDArray[np.float64]:
    r"""Return the detectability index of every window of ``faulty`` (module docstring).

    Parameters
    ----------
    faulty : Record
        The record whose windows are scored.  A record without faults gives 0
        for every window (no paired run needed).
    healthy : Record
        The paired fault-free run (same length and seed).  Required when
        ``faulty`` carries a fault.
    starts : sequence of int
        First sample of each window.
    length : int
        Samples per window.
    noise_var : ndarray of shape (n_channels,) or (n_samples, n_channels), optional
        Variance of what a method cannot predict on each channel: the
        measurement noise, plus any process noise of the channel.  Defaults
        to ``faulty.meta["noise_std"]`` squared.
    nuisances : sequence of Nuisance
        What no method can know, with its admissible range.
    channels : sequence of str, optional
        Measured channels the index may use (default all of ``faulty``'s).

    Returns
    -------
    ndarray of shape (n_windows,)
        :math:`d^2_W / d^{2*}`; ``inf`` where a noiseless channel or a
        dropout reveals the fault.
    """
    if not isinstance(faulty, Record):
        raise TypeError(f"faulty must be a Record; found {type(faulty).__name__}")
    st = np.asarray(starts, dtype=np.int64).reshape(-1)
    n = faulty.n_samples
    if isinstance(length, bool) or not isinstance(length, (int, np.integer)) or length < 1:
        raise ParameterError(f"length must be an int >= 1; found {length!r}")
    if st.size and (st.min() < 0 or st.max() + length > n):
        raise ParameterError(
            f"starts must keep every window inside the record's {n} samples; "
            f"found starts in [{st.min()}, {st.max()}] with length {length}"
        )
    if not faulty.faults:
        return np.zeros(st.size)
    if healthy is None:
        raise ParameterError(
            "healthy must be the paired fault-free run of the faulty record (same scenario "
            "and seed, no fault); found None"
        )
    if not isinstance(healthy, Record):
        raise TypeError(f"healthy must be a Record; found {type(healthy).__name__}")
    if healthy.n_samples != n or healthy.meta.get("seed") != faulty.meta.get("seed"):
        raise ParameterError(
            "healthy must be the paired run of faulty (same length and seed); found "
            f"{healthy.n_samples} samples, seed {healthy.meta.get('seed')!r} against "
            f"{n} samples, seed {faulty.meta.get('seed')!r}"
        )
    names = tuple(faulty.channels if channels is None else channels)
    unknown = [c for c in names if c not in faulty.channels]
    if unknown:
        raise ParameterError(
            f"channels must be measured channels of the record ({', '.join(faulty.channels)}); "
            f"found {', '.join(unknown)}"
        )
    cols = [faulty.channels.index(c) for c in names]
    p_all = len(faulty.channels)
    if noise_var is None:
        if "noise_std" not in faulty.meta:
            raise ParameterError("noise_var is required: faulty.meta has no 'noise_std'")
        noise_var = np.asarray(faulty.meta["noise_std"], dtype=float) ** 2
    var = np.asarray(noise_var, dtype=float)
    if var.shape not in ((p_all,), (n, p_all)):
        raise ShapeError(
            f"noise_var must have shape ({p_all},) or ({n}, {p_all}); found {var.shape}"
        )
    if np.any(var < 0) or np.any(np.isnan(var)):
        raise ParameterError("noise_var must be >= 0 and not NaN")
    var = np.broadcast_to(var, (n, p_all))[:, cols]
    yf = faulty.y_clean[:, cols]
    yh = healthy.y_clean[:, cols]
    missing = np.isnan(yf) & ~np.isnan(yh)
    d = np.where(np.isnan(yf) | np.isnan(yh), 0.0, yf - yh)
    noiseless = (var <= 0) & (np.abs(d) > 0)
    sd = np.sqrt(np.where(var > 0, var, 1.0))
    dw = np.where(var > 0, d / sd, 0.0)
    effects = []
    for nu in nuisances:
        e = np.asarray(nu.effect, dtype=float)
        if e.shape != (n, p_all):
            raise ShapeError(
                f"nuisance {nu.name!r} effect must have shape ({n}, {p_all}); found {e.shape}"
            )
        e = e[:, cols]
        effects.append(np.where(var > 0, np.nan_to_num(e) / sd, 0.0))
    lows = [_as_bounds(nu.low, st.size, nu.name) for nu in nuisances]
    highs = [_as_bounds(nu.high, st.size, nu.name) for nu in nuisances]
    for nu, lo, hi in zip(nuisances, lows, highs, strict=True):
        if np.any(lo > 0) or np.any(hi < 0):
            raise ParameterError(
                f"nuisance {nu.name!r} range must contain 0 (the paired run's own value)"
            )
    out = np.empty(st.size)
    for w, k in enumerate(st):
        sl = slice(int(k), int(k) + length)
        if missing[sl].any() or noiseless[sl].any():
            out[w] = math.inf
            continue
        b = dw[sl].reshape(-1)
        energy = float(b @ b)
        if energy == 0.0 or not effects:
            out[w] = energy
            continue
        A = np.column_stack([e[sl].reshape(-1) for e in effects])
        keep = np.linalg.norm(A, axis=0) > 1e-12 * max(1.0, math.sqrt(energy))
        if not keep.any():
            out[w] = energy
            continue
        lo = np.array([x[w] for x in lows])[keep]
        hi = np.array([x[w] for x in highs])[keep]
        res = lsq_linear(A[:, keep], b, bounds=(lo, hi), method="bvls")
        r = b - A[:, keep] @ res.x
        out[w] = min(energy, float(r @ r))
    return out / D2_LIMIT
