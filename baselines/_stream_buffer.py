r"""Per-sample streaming of the window classifiers: a ring buffer and incremental features.

A window classifier (:class:`~baselines.svm.SVMClassifier`,
:class:`~baselines.knn.KNNClassifier`, :class:`~baselines.patternnet.PatternNet`)
decides on the last ``window_len`` samples.  Streamed one sample at a time,
its decision after sample :math:`t` is ``predict_proba`` of the window
:math:`x_{t-L+1}, \dots, x_t` (oldest first), the samples before the start
of the stream being NaN (missing).  A ring buffer that stores every sample
twice (:class:`SampleRing`) keeps that window as one contiguous slice;
:class:`WindowFeatureStream` turns it into the feature vector of
:class:`~baselines.features.WindowFeatures` and :class:`SampleVectorStream`
into that of :class:`~baselines.features.SampleVector`.

Incremental features
--------------------
The missing-sample rule of :mod:`baselines.features` holds the last valid
value.  Inside a window whose first sample is valid in every channel, that
is exactly the stream's own hold (the last valid value since the start of
the stream), so the filled window slides like the stream: one sample enters,
one leaves.  :class:`WindowFeatureStream` then keeps, per channel,

* the shifted power sums :math:`S_p = \sum_n (x_n - c)^p`, :math:`p = 1..4`,
  with the shift :math:`c` the window mean at the last refresh, which give
  the mean, RMS, standard deviation, skewness and kurtosis;
* the DFT of the window, updated by the sliding DFT
  :math:`X'_k = e^{2\pi i k / L}\,(X_k - x_{out} + x_{in})`, which gives the
  periodogram of the mean-removed window for :math:`k \ge 1` (the band
  energies and the dominant frequency);
* the peak :math:`\max |x_n|`, recomputed from the window only when the
  sample that leaves held it;
* the count of missing samples.

The sums are recomputed from the window (a *refresh*) every ``window_len``
samples, when the leaving sample carried more than a quarter of
:math:`S_2` or :math:`S_4` (a spike leaving: the subtraction would cancel),
and when the shift is more than one standard deviation off the mean, so the
rounding error stays far below the 1e-9 contract on the probabilities
(measured on the ``paper`` data set: features to about 1e-11 relative,
probabilities to about 1e-14).  One numba kernel does the per-sample work
(the rings, the sums, the block of per-channel features).  Channels that are
(nearly) constant over the window, where the features switch rules (the
flat-channel rule of the moments and of the dominant frequency) and the
periodogram is rounding noise, and channels whose periodogram maximum is
tied to 1e-8 (a step or an impulse: the dominant frequency is then decided
by rounding) are computed as :class:`~baselines.features.WindowFeatures`
does, from the window, with numpy's own summation order; a channel that is
exactly constant over the window reuses the row computed for its value.

Computed from the window at every sample, as the transformer does:

* every feature while some channel's first window sample is missing (the
  first ``window_len - 1`` samples of a stream, and while a dropout leaves
  the front of the window), where the missing-sample rule fills the leading
  gap with a later value;
* the DC-motor physics features (``physics="dc-motor"``: Savitzky--Golay
  derivatives, ratios of window means, correlations, the order analysis of
  the vibration) and the observer residuals (``residuals``): the observer
  restarts at every window's first sample, so none of its residuals carry
  over from one window to the next.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.features import SampleVector, WindowFeatures, _band_index, _channel_block
from fdi.data.windows import fill_missing
from fdi.exceptions import ParameterError, ShapeError

try:  # numba is a dependency; without it every step is the transformer on the window
    import numba

    _HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    _HAVE_NUMBA = False

__all__ = [
    "SampleRing",
    "SampleVectorStream",
    "WindowFeatureStream",
    "check_sample",
    "check_window_len",
    "make_feature_stream",
]

#: Relative standard deviation below which a channel's features come from the window.
_NEAR_FLAT = 1e-6

#: Relative gap below which two periodogram bins count as tied for the dominant frequency.
_TIE = 1e-8

#: A leaving sample that carries more than this share of S2 or S4 triggers a refresh.
_LEAVING_SHARE = 0.25


def check_sample(x_t: Any, n_channels: int) -> NDArray[np.float64]:
    """Return ``x_t`` as a float vector of ``n_channels`` values.

    Parameters
    ----------
    x_t : array-like of shape (n_channels,)
        One sample of every channel (NaN: missing).
    n_channels : int
        Channels seen in fit.

    Returns
    -------
    ndarray of shape (n_channels,)

    Raises
    ------
    ShapeError
        If ``x_t`` has another shape.
    """
    v = np.asarray(x_t, dtype=np.float64)
    if v.shape != (n_channels,):
        raise ShapeError(f"x_t must have shape ({n_channels},); found {v.shape}")
    return v


def check_window_len(window_len: Any) -> int:
    """Validate the window length of a stream (an int >= 2, as the window rules need).

    Parameters
    ----------
    window_len : int or None
        Samples per window; ``None`` when the model does not know it.

    Returns
    -------
    int

    Raises
    ------
    ParameterError
        For anything but an int >= 2.
    """
    if window_len is None:
        raise ParameterError(
            "the window length of the model is unknown (a model loaded from a file written "
            "before it was stored); pass reset_stream(window_len=...)"
        )
    if isinstance(window_len, bool) or not isinstance(window_len, (int, np.integer)):
        raise ParameterError(f"window_len must be an int >= 2; found {window_len!r}")
    if window_len < 2:
        raise ParameterError(f"window_len must be an int >= 2; found {window_len!r}")
    return int(window_len)


class SampleRing:
    """The last ``window_len`` samples of a stream, NaN before the stream's start.

    The samples are stored twice, at ``k`` and ``k + window_len`` of a
    ``(2 window_len, n_channels)`` array, so the window is always one
    contiguous slice (no copy).

    Parameters
    ----------
    window_len : int
        Samples in the window.
    n_channels : int
        Values per sample.
    """

    __slots__ = ("_buf", "_head", "window_len")

    def __init__(self, window_len: int, n_channels: int) -> None:
        self.window_len = int(window_len)
        self._buf = np.full((2 * self.window_len, n_channels), np.nan)
        self._head = 0

    def push(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        """Append sample ``v``; return (a copy of) the sample that left the window."""
        h = self._head
        old = self._buf[h].copy()
        self._buf[h] = v
        self._buf[h + self.window_len] = v
        self._head = (h + 1) % self.window_len
        return old

    def window(self) -> NDArray[np.float64]:
        """Return the window ``(window_len, n_channels)``, oldest sample first (a view)."""
        h = self._head
        out: NDArray[np.float64] = self._buf[h : h + self.window_len]
        return out


class SampleVectorStream:
    """Stream of the :class:`~baselines.features.SampleVector` of the last ``window_len`` samples.

    ``reduce="mean"``: a running sum of the held values (the stream's
    last valid value of every channel), refreshed from the window every
    ``window_len`` samples, divided by ``window_len``; while a channel's first
    window sample is missing, the transformer on the window.
    ``reduce="last"``: the held value, 0 for a channel with no valid sample
    in the window.  Either equals ``transformer.transform`` of the buffered
    window, to rounding.

    Parameters
    ----------
    transformer : SampleVector
        The fitted transformer.
    window_len : int
        Samples per window.

    Attributes
    ----------
    exact_steps : int
        Steps computed by the transformer on the window (a missing first sample).
    """

    def __init__(self, transformer: SampleVector, window_len: int) -> None:
        self.transformer = transformer
        self.window_len = int(window_len)
        self.sel = np.asarray(transformer.channels_, dtype=np.intp)
        c = self.sel.size
        self.ring = SampleRing(self.window_len, int(transformer.n_channels_))
        self.held = SampleRing(self.window_len, c)
        self.last = np.full(c, np.nan)
        self.n_missing = np.full(c, self.window_len, dtype=np.int64)
        self.total = np.zeros(c)
        self.since = 0
        self.dirty = True
        self.exact_steps = 0

    def update(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        """Append sample ``v`` ``(n_channels,)``; return the feature vector of the window."""
        old_raw = self.ring.push(v)
        vs = v[self.sel]
        valid = np.isfinite(vs)
        np.copyto(self.last, vs, where=valid)
        old = self.held.push(self.last)
        self.n_missing += (~valid).astype(np.int64) - ~np.isfinite(old_raw[self.sel])
        L = self.window_len
        if self.transformer.reduce == "last":
            out: NDArray[np.float64] = np.where(self.n_missing == L, 0.0, self.last)
            return out
        raw = self.ring.window()
        if not np.isfinite(raw[0, self.sel]).all():
            self.dirty = True
            self.exact_steps += 1
            out = self.transformer.transform(raw[None])[0]
            return out
        if self.dirty or self.since >= L:
            self.total = self.held.window().sum(axis=0)
            self.since = 0
            self.dirty = False
        else:
            self.total += self.last - old
            self.since += 1
        out = self.total / L
        return out


def _stream_step_py(
    v: Any,
    sel: Any,
    raw: Any,
    held: Any,
    ints: Any,
    last: Any,
    run: Any,
    n_missing: Any,
    old_held: Any,
    shift: Any,
    sums: Any,
    dre: Any,
    dim: Any,
    peak: Any,
    tw_re: Any,
    tw_im: Any,
    band: Any,
    freqs: Any,
    block: Any,
    near: Any,
) -> int:
    """One sample into the rings and, where it can, the sums; 0: block ready, 1: gap, 2: refresh.

    ``ints`` holds the ring head, the steps since the last refresh and the
    dirty flag (sums not valid).  Compiled by numba.
    """
    L = raw.shape[0] // 2
    c = sel.shape[0]
    h = ints[0]
    for j in range(c):
        if not np.isfinite(raw[h, sel[j]]):
            n_missing[j] -= 1
    for i in range(raw.shape[1]):
        raw[h, i] = v[i]
        raw[h + L, i] = v[i]
    for j in range(c):
        x = v[sel[j]]
        if np.isfinite(x):
            run[j] = run[j] + 1 if x == last[j] else 1
            last[j] = x
        else:
            n_missing[j] += 1
            run[j] = run[j] + 1 if last[j] == last[j] else 1
        old_held[j] = held[h, j]
        held[h, j] = last[j]
        held[h + L, j] = last[j]
    h = (h + 1) % L
    ints[0] = h
    for j in range(c):
        if not np.isfinite(raw[h, sel[j]]):
            ints[2] = 1
            return 1
    if ints[2] == 1 or ints[1] >= L:
        return 2
    for j in range(c):  # a leaving spike: the subtraction would cancel
        o = old_held[j] - shift[j]
        o2 = o * o
        if o2 > _LEAVING_SHARE * sums[1, j] or o2 * o2 > _LEAVING_SHARE * sums[3, j]:
            return 2
    F = dre.shape[0]
    for j in range(c):
        e = last[j] - shift[j]
        o = old_held[j] - shift[j]
        e2 = e * e
        o2 = o * o
        sums[0, j] += e - o
        sums[1, j] += e2 - o2
        sums[2, j] += e2 * e - o2 * o
        sums[3, j] += e2 * e2 - o2 * o2
        d = last[j] - old_held[j]
        for k in range(F):
            re = dre[k, j] + d
            im = dim[k, j]
            dre[k, j] = re * tw_re[k] - im * tw_im[k]
            dim[k, j] = re * tw_im[k] + im * tw_re[k]
        if abs(old_held[j]) >= peak[j]:
            pk = 0.0
            for n in range(h, h + L):
                pk = max(pk, abs(held[n, j]))
            peak[j] = pk
        else:
            peak[j] = max(peak[j], abs(last[j]))
    ints[1] += 1
    return 2 * _block_kernel(shift, sums, dre, dim, peak, band, freqs, L, block, near)


def _block_py(
    shift: Any,
    sums: Any,
    dre: Any,
    dim: Any,
    peak: Any,
    band: Any,
    freqs: Any,
    L: int,
    block: Any,
    near: Any,
) -> int:
    """Per-channel feature block from the sums and the DFT; 1 where the shift is stale.

    Row ``j`` of ``block`` gets mean, RMS, std, peak, crest, skewness,
    kurtosis, band energies and dominant frequency of channel ``j``;
    ``near[j]`` says that the row must come from the window instead (a
    nearly constant channel, or a tied periodogram maximum).  Compiled by numba.
    """
    c = shift.shape[0]
    F = dre.shape[0]
    nb = block.shape[1] - 8
    for j in range(c):
        mu = sums[0, j] / L
        s2 = sums[1, j] / L
        s3 = sums[2, j] / L
        s4 = sums[3, j] / L
        m2 = max(s2 - mu * mu, 0.0)
        mean = shift[j] + mu
        lim = _NEAR_FLAT * max(1.0, abs(mean))
        nr = m2 <= lim * lim
        if not nr and mu * mu > m2:
            return 1
        std = np.sqrt(m2)
        rms = np.sqrt(mean * mean + m2)
        m2s = 1.0 if nr else m2
        m3 = s3 - mu * (3.0 * s2 - 2.0 * mu * mu)
        m4 = s4 - mu * (4.0 * s3 - mu * (6.0 * s2 - 3.0 * mu * mu))
        block[j, 0] = mean
        block[j, 1] = rms
        block[j, 2] = std
        block[j, 3] = peak[j]
        block[j, 4] = peak[j] / max(rms, 1e-300)
        block[j, 5] = m3 / (m2s * np.sqrt(m2s))
        block[j, 6] = m4 / (m2s * m2s) - 3.0
        for b in range(nb):
            block[j, 7 + b] = 0.0
        total = 0.0
        top = 0.0  # bin 0, the mean-removed DC, is 0
        arg = 0
        for k in range(1, F):
            sp = dre[k, j] * dre[k, j] + dim[k, j] * dim[k, j]
            total += sp
            block[j, 7 + band[k]] += sp
            if sp > top:
                top = sp
                arg = k
        total = max(total, 1e-300)
        for b in range(nb):
            block[j, 7 + b] /= total
        block[j, 7 + nb] = freqs[arg]
        ties = 0
        bar = top * (1.0 - _TIE)
        for k in range(1, F):
            if dre[k, j] * dre[k, j] + dim[k, j] * dim[k, j] >= bar:
                ties += 1
        near[j] = nr or ties > 1
    return 0


if _HAVE_NUMBA:
    _jit = numba.njit(cache=True, nogil=True, boundscheck=False)
    _block_kernel: Any = _jit(_block_py)
    _stream_step_kernel: Any = _jit(_stream_step_py)
else:  # pragma: no cover - numba is a dependency
    _block_kernel = _stream_step_kernel = None


class WindowFeatureStream:
    """Stream of the :class:`~baselines.features.WindowFeatures` of the last samples.

    The per-channel features (:data:`~baselines.features.FEATURES` and the
    missing fractions) are updated incrementally by a numba kernel, the
    physics and residual features computed from the window (module
    docstring); every step returns what ``transformer.transform`` returns
    for the buffered window, to rounding.  Without numba every step is the
    transformer on the window.

    Parameters
    ----------
    transformer : WindowFeatures
        The fitted transformer.
    window_len : int
        Samples per window.

    Attributes
    ----------
    refreshes : int
        Steps whose per-channel sums were recomputed from the window.
    exact_steps : int
        Steps computed entirely by the transformer (a missing first sample).
    """

    def __init__(self, transformer: WindowFeatures, window_len: int) -> None:
        tr = transformer
        L = int(window_len)
        self.transformer = tr
        self.window_len = L
        self.sel = np.asarray(tr.channels_, dtype=np.intp)
        c = self.sel.size
        self.fs = float(tr.fs)
        self.n_bands = int(tr.n_bands)
        self.raw = np.full((2 * L, int(tr.n_channels_)), np.nan)
        self.held = np.full((2 * L, c), np.nan)  # the stream's hold-last-valid values of sel
        self.ints = np.array([0, 0, 1], dtype=np.int64)  # ring head, steps since refresh, dirty
        self.last = np.full(c, np.nan)
        self.run = np.zeros(c, dtype=np.int64)  # samples the held value has stayed the same
        self.n_missing = np.full(c, L, dtype=np.int64)
        self.old_held = np.zeros(c)
        F = L // 2 + 1
        angle = 2.0 * np.pi * np.arange(F) / L
        self.tw_re, self.tw_im = np.cos(angle), np.sin(angle)
        self.freqs = np.fft.rfftfreq(L, 1.0 / self.fs)
        self.band = _band_index(self.freqs, self.fs, self.n_bands).astype(np.int64)
        self.shift = np.zeros(c)
        self.sums = np.zeros((4, c))
        self.dre = np.zeros((F, c))
        self.dim = np.zeros((F, c))
        self.peak = np.zeros(c)
        self.block = np.zeros((c, 8 + self.n_bands))
        self.near = np.zeros(c, dtype=np.bool_)
        self.model_features = tr.physics is not None or tr.residuals_ is not None
        self.refreshes = 0
        self.exact_steps = 0
        self._constant_rows: dict[tuple[int, float], NDArray[np.float64]] = {}

    def window(self) -> NDArray[np.float64]:
        """Return the buffered raw window ``(window_len, n_channels)``, oldest first (a view)."""
        h = int(self.ints[0])
        out: NDArray[np.float64] = self.raw[h : h + self.window_len]
        return out

    def _held_window(self) -> NDArray[np.float64]:
        h = int(self.ints[0])
        out: NDArray[np.float64] = self.held[h : h + self.window_len]
        return out

    def _refresh(self, W: NDArray[np.float64]) -> None:
        """Recompute the shift, the power sums, the DFT and the peak from window ``W``."""
        self.shift[:] = W.mean(axis=0)
        D = W - self.shift
        D2 = D * D
        self.sums[:] = [D.sum(axis=0), D2.sum(axis=0), (D2 * D).sum(axis=0), (D2 * D2).sum(axis=0)]
        X = np.fft.rfft(W, axis=0)
        self.dre[:], self.dim[:] = X.real, X.imag
        self.peak[:] = np.abs(W).max(axis=0)
        self.ints[1] = 0
        self.ints[2] = 0
        self.refreshes += 1

    def _near_rows(self, cols: NDArray[np.intp], W: NDArray[np.float64]) -> None:
        """Overwrite the rows of channels ``cols`` by the transformer's own values.

        These are the (nearly) constant channels and those whose periodogram
        maximum is tied.  A channel constant over the window has the same
        features for the same value, kept in a small cache; the others are
        computed from the window.
        """
        block = self.block
        todo = []
        for j in cols.tolist():
            const = bool(self.run[j] >= self.window_len)
            row = self._constant_rows.get((j, float(W[0, j]))) if const else None
            if row is None:
                todo.append(j)
            else:
                block[j] = row
        if not todo:
            return
        rows = _exact_rows(W, todo, self.fs, self.n_bands)
        if len(self._constant_rows) > 64:
            self._constant_rows.clear()
        for j, row in zip(todo, rows, strict=True):
            block[j] = row
            if self.run[j] >= self.window_len:
                self._constant_rows[(j, float(W[0, j]))] = row.copy()

    def update(self, v: NDArray[np.float64]) -> NDArray[np.float64]:
        """Append sample ``v`` ``(n_channels,)``; return the feature vector of the window.

        Parameters
        ----------
        v : ndarray of shape (n_channels,)
            The new sample (NaN: missing), already validated.

        Returns
        -------
        ndarray of shape (n_features,)
            ``transformer.transform`` of the buffered window, to rounding.
        """
        step = _stream_step_kernel
        if step is None:  # pragma: no cover - numba is a dependency
            h = int(self.ints[0])
            L = self.window_len
            self.raw[h] = v
            self.raw[h + L] = v
            self.ints[0] = (h + 1) % L
            self.exact_steps += 1
            out: NDArray[np.float64] = self.transformer.transform(self.window()[None])[0]
            return out
        args = (self.shift, self.sums, self.dre, self.dim, self.peak, self.tw_re, self.tw_im)
        status = step(
            v, self.sel, self.raw, self.held, self.ints, self.last, self.run, self.n_missing,
            self.old_held, *args, self.band, self.freqs, self.block, self.near,
        )  # fmt: skip
        if status == 1:  # a leading gap: the window's fill differs from the stream's hold
            self.exact_steps += 1
            out = self.transformer.transform(self.window()[None])[0]
            return out
        W = self._held_window()
        if status == 2:
            self._refresh(W)
            status = _block_kernel(
                self.shift, self.sums, self.dre, self.dim, self.peak, self.band, self.freqs,
                self.window_len, self.block, self.near,
            )  # fmt: skip
            if status != 0:  # pragma: no cover - a fresh shift is the window mean
                self.exact_steps += 1
                out = self.transformer.transform(self.window()[None])[0]
                return out
        if self.near.any():
            self._near_rows(np.flatnonzero(self.near), W)
        parts = [self.block.ravel(), self.n_missing / self.window_len]
        if self.model_features:
            tr = self.transformer
            filled, _ = fill_missing(self.window()[None])
            if tr.physics is not None:
                parts.append(np.concatenate(tr._physics(filled)))
            if tr.residuals_ is not None:
                parts.append(tr.residuals_._features(filled)[0])
        return np.concatenate(parts)


def _exact_rows(
    W: NDArray[np.float64], cols: list[int], fs: float, n_bands: int
) -> NDArray[np.float64]:
    """Return rows ``cols`` of the per-channel block of window ``W`` ``(L, c)``, bit for bit.

    numpy reduces the time axis of a ``(1, L, c)`` array sample by sample
    for ``c >= 2`` and pairwise for ``c = 1``; the sub-window keeps at least
    two channels (a repeated one) where the window has them, so the rounding
    -- which decides the flat-channel rules -- is the transformer's.
    """
    if W.shape[1] == 1:
        out: NDArray[np.float64] = _channel_block(W[None], fs, n_bands)[0]
        return out
    sub = cols if len(cols) >= 2 else [cols[0], cols[0]]
    out = _channel_block(W[None][:, :, sub], fs, n_bands)[0][: len(cols)]
    return out


def make_feature_stream(
    transformer: Any, window_len: int
) -> WindowFeatureStream | SampleVectorStream:
    """Return the stream of a fitted feature transformer of windows.

    Parameters
    ----------
    transformer : WindowFeatures or SampleVector
        Fitted.
    window_len : int
        Samples per window.

    Returns
    -------
    WindowFeatureStream or SampleVectorStream
    """
    if isinstance(transformer, WindowFeatures):
        return WindowFeatureStream(transformer, window_len)
    return SampleVectorStream(transformer, window_len)
