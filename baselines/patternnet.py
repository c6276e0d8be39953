r"""PatternNet: a shallow pattern-recognition network equivalent to MATLAB's ``patternnet``.

The network is the one Table 3 of the seed paper configures in MATLAB
(``patternnet(10)``): one hidden layer of ``hidden`` tansig units and a
softmax output layer with one unit per class,

.. math::

    a = \tanh(W_1 \tilde x + b_1), \qquad y = \operatorname{softmax}(W_2 a + b_2),

on inputs :math:`\tilde x` preprocessed as patternnet's default
``inputProcessFcns = {'removeconstantrows', 'mapminmax'}`` does (MATLAB
documentation of ``patternnet``, ``removeconstantrows``, ``mapminmax``):
features that are constant on the training data are removed, the others are
mapped to ``[-1, 1]`` by

.. math:: \tilde x = (y_{max} - y_{min}) \frac{x - x_{min}}{x_{max} - x_{min}} + y_{min}

with ``x_min, x_max`` taken over the training samples.  Targets are one-hot.

Data division follows ``dividerand`` (MATLAB documentation): a seeded random
permutation of the samples given to :meth:`PatternNet.fit`, cut into
``round(0.70 n)`` training, ``round(0.15 n)`` validation and the rest test
samples.  The *test* part of dividerand is held out and never used, neither
for training nor for early stopping (MATLAB only reports its error); keep a
separate test split (the ``fdi.data`` splits) for scoring.  Early stopping
counts validation failures as MATLAB's training loop does: an epoch whose
validation loss exceeds the best one so far increments the failure count, a
new best resets it, and training stops after ``max_fail`` consecutive
failures; the best-validation weights are restored.

Trainers
--------
``"trainlm"``
    Levenberg--Marquardt (Hagan & Menhaj 1994; MATLAB ``trainlm``) on the sum
    of squared errors of the softmax outputs against the one-hot targets,
    :math:`E = \sum_{n,k} (y_{nk} - t_{nk})^2`; this is what trainlm does, since
    it only supports ``mse``/``sse`` (it needs residuals for the Jacobian).
    The losses recorded in :attr:`PatternNet.history_` are the mean squared
    error ``E / (n K)``, the figure MATLAB's training record shows.  Each epoch
    solves :math:`\Delta x = -(J^T J + \mu I)^{-1} J^T e` with the analytic
    Jacobian of the residuals; a step that lowers the SSE is taken and
    :math:`\mu \leftarrow \mu\,\mu_{dec}`, otherwise :math:`\mu \leftarrow
    \mu\,\mu_{inc}` and the step is recomputed, until :math:`\mu > \mu_{max}`.
    :math:`J^T J` and :math:`J^T e` are summed from per-sample Kronecker
    factors without forming :math:`J` (``_Net.gauss_newton``), once per epoch;
    the :math:`\mu` retries only re-solve (Cholesky) and re-evaluate the SSE.
``"trainscg"``
    Scaled conjugate gradient (Møller 1993; MATLAB ``trainscg``, with its
    defaults ``sigma = 5e-5``, ``lambda = 5e-7``) on cross-entropy,
    patternnet's default performance function.
``"adam"``
    :class:`torch.optim.Adam` (float64) on cross-entropy, full batch: one Adam
    step per epoch on all training samples, so the epoch, the validation
    check and the history mean the same as for the other trainers.

Cross-entropy is normalised like MATLAB's performance functions, by the
number of target elements: :math:`-\sum_{n,k} t_{nk}\log y_{nk} / (n K)`.

Weights are initialised by the Nguyen--Widrow rule of MATLAB's ``initnw``
for the tansig hidden layer (inputs already scaled to ``[-1, 1]``); the
softmax output layer, whose transfer function has no finite active input
range, gets uniform random weights in ``[-1, 1]`` (``rands``), as initnw does
for such layers.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_factor, cho_solve
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.exceptions import NotFittedError
from sklearn.utils import check_random_state
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data
from threadpoolctl import threadpool_limits

from baselines._persist import read_bundle, write_bundle
from baselines.features import (
    DC_MOTOR_CHANNELS,
    PHYSICS,
    SampleVector,
    WindowFeatures,
    _motor_json,
    check_model_features,
    resolve_motor,
)
from fdi.exceptions import ParameterError, ShapeError
from fdi.metrics import model_flops

__all__ = ["PatternNet"]

try:  # numba is a dependency; the explicit-Jacobian numpy path is the fallback
    import numba

    _HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    _HAVE_NUMBA = False

_TRAINERS = ("trainlm", "trainscg", "adam")
#: The measured channels lead :data:`~baselines.features.DC_MOTOR_CHANNELS` (then the
#: known inputs): the default ``channels`` on that layout.
_DC_MOTOR_MEASURED = 5
_FEATURES = ("sample", "window")
_YMIN, _YMAX = -1.0, 1.0
#: Møller (1993) / MATLAB trainscg defaults.
_SCG_SIGMA, _SCG_LAMBDA = 5e-5, 5e-7
#: Samples per block of the structured J^T J: a block's per-sample factors
#: (about 330 float64 per sample) stay in L2 cache between kernel and GEMMs.
_GN_CHUNK = 256


def _softmax(z: NDArray[np.float64]) -> NDArray[np.float64]:
    z = z - z.max(axis=1, keepdims=True)  # shift for overflow safety; softmax is shift-invariant
    ez = np.exp(z)
    out: NDArray[np.float64] = ez / ez.sum(axis=1, keepdims=True)
    return out


def _sse(y: NDArray[np.float64], T: NDArray[np.float64]) -> float:
    """Sum of squared errors of outputs ``y`` against targets ``T``."""
    e = (y - T).ravel()
    return float(e @ e)


def _gn_rows_py(
    Xt: NDArray[np.float64],
    At: NDArray[np.float64],
    Yt: NDArray[np.float64],
    Tt: NDArray[np.float64],
    W2: NDArray[np.float64],
    lo: int,
    hi: int,
    U11: NDArray[np.float64],
    V11: NDArray[np.float64],
    U12: NDArray[np.float64],
    V12: NDArray[np.float64],
    U22: NDArray[np.float64],
    V22: NDArray[np.float64],
    g1: NDArray[np.float64],
    g2: NDArray[np.float64],
) -> None:  # pragma: no cover - compiled by numba; tested through _Net.gauss_newton
    r"""Per-sample factors of the structured :math:`J^T J` for samples ``lo:hi``.

    Feature-major ("transposed") layout throughout, so every inner loop runs
    over the samples of the block and vectorises: ``Xt`` (D, n), ``At`` (H, n),
    ``Yt`` and ``Tt`` (K, n) hold inputs, hidden activations, softmax outputs
    and targets.  Column ``r`` of ``U11, U12, U22`` receives, for sample
    ``s = lo + r``, the upper triangle of :math:`G_s^T G_s`, all of
    :math:`G_s^T S_s` and the upper triangle of :math:`S_s^T S_s`; column
    ``r`` of ``V11, V12, V22`` receives :math:`\tilde x_s \tilde x_s^T`,
    :math:`\tilde x_s \tilde a_s^T` and :math:`\tilde a_s \tilde a_s^T`
    (row-major), with :math:`S_s = \operatorname{diag}(y_s) - y_s y_s^T`,
    :math:`G_s = S_s W_2 \operatorname{diag}(1 - a_s^2)`.  ``g1`` (H, D+1) and
    ``g2`` (K, H+1) accumulate :math:`J^T e` in the augmented layout
    (:math:`J^T e` is backpropagation: :math:`(G_s^T e_s) \tilde x_s^T` and
    :math:`(S_s e_s) \tilde a_s^T`).
    """
    d, h, k = Xt.shape[0], At.shape[0], Yt.shape[0]
    c = hi - lo
    xa = np.empty((d + 1, c))
    aa = np.empty((h + 1, c))
    da = np.empty((h, c))
    G = np.empty((k, h, c))
    S = np.empty((k, k, c))
    ev = np.empty((k, c))
    ye = np.zeros(c)
    tmp = np.empty(c)
    for q in range(d):
        for r in range(c):
            xa[q, r] = Xt[q, lo + r]
    for r in range(c):
        xa[d, r] = 1.0
        aa[h, r] = 1.0
    for j in range(h):
        for r in range(c):
            v = At[j, lo + r]
            aa[j, r] = v
            da[j, r] = 1.0 - v * v
    for m in range(k):
        for r in range(c):
            ym = Yt[m, lo + r]
            em = ym - Tt[m, lo + r]
            ev[m, r] = em
            ye[r] += ym * em
        for l in range(k):  # noqa: E741 - output index
            if l == m:
                for r in range(c):
                    ym = Yt[m, lo + r]
                    S[m, m, r] = ym - ym * ym
            else:
                for r in range(c):
                    S[m, l, r] = -Yt[m, lo + r] * Yt[l, lo + r]
    for j in range(h):
        # G[m, j] = y_m (W2[m, j] - sum_l y_l W2[l, j]) (1 - a_j^2)
        for r in range(c):
            tmp[r] = 0.0
        for m in range(k):
            wmj = W2[m, j]
            for r in range(c):
                tmp[r] += Yt[m, lo + r] * wmj
        for m in range(k):
            wmj = W2[m, j]
            for r in range(c):
                G[m, j, r] = Yt[m, lo + r] * (wmj - tmp[r]) * da[j, r]
    for j in range(h):  # J^T e, layer 1
        for r in range(c):
            tmp[r] = 0.0
        for m in range(k):
            for r in range(c):
                tmp[r] += G[m, j, r] * ev[m, r]
        for q in range(d + 1):
            acc = 0.0
            for r in range(c):
                acc += tmp[r] * xa[q, r]
            g1[j, q] += acc
    for m in range(k):  # J^T e, layer 2: (S e)_m = y_m (e_m - y^T e)
        for r in range(c):
            tmp[r] = Yt[m, lo + r] * (ev[m, r] - ye[r])
        for j in range(h + 1):
            acc = 0.0
            for r in range(c):
                acc += tmp[r] * aa[j, r]
            g2[m, j] += acc
    row = 0
    for j in range(h):
        for jj in range(j, h):
            for r in range(c):
                U11[row, r] = G[0, j, r] * G[0, jj, r]
            for m in range(1, k):
                for r in range(c):
                    U11[row, r] += G[m, j, r] * G[m, jj, r]
            row += 1
        for l in range(k):  # noqa: E741
            o = j * k + l
            for r in range(c):
                U12[o, r] = G[0, j, r] * S[0, l, r]
            for m in range(1, k):
                for r in range(c):
                    U12[o, r] += G[m, j, r] * S[m, l, r]
    row = 0
    for l in range(k):  # noqa: E741
        for ll in range(l, k):
            for r in range(c):
                U22[row, r] = S[0, l, r] * S[0, ll, r]
            for m in range(1, k):
                for r in range(c):
                    U22[row, r] += S[m, l, r] * S[m, ll, r]
            row += 1
    for q in range(d + 1):
        for qq in range(d + 1):
            o = q * (d + 1) + qq
            for r in range(c):
                V11[o, r] = xa[q, r] * xa[qq, r]
        for j in range(h + 1):
            o = q * (h + 1) + j
            for r in range(c):
                V12[o, r] = xa[q, r] * aa[j, r]
    for j in range(h + 1):
        for jj in range(h + 1):
            o = j * (h + 1) + jj
            for r in range(c):
                V22[o, r] = aa[j, r] * aa[jj, r]


_gn_rows = (
    numba.njit(cache=True, nogil=True, boundscheck=False)(_gn_rows_py) if _HAVE_NUMBA else None
)


def _lm_step(
    jj: NDArray[np.float64], je: NDArray[np.float64], mu: float
) -> NDArray[np.float64] | None:
    r"""Levenberg--Marquardt step :math:`\Delta x = -(J^T J + \mu I)^{-1} J^T e`.

    Hagan & Menhaj (1994), sec. III, as MATLAB ``trainlm``.  Solved as
    MATLAB's ``-(jj + I*mu) \ je`` is: Cholesky first (the matrix is
    symmetric positive definite in exact arithmetic), a general LU solve where
    rounding makes it fail.  Returns ``None`` where the matrix is singular
    (the caller raises ``mu``).
    """
    n = jj.shape[0]
    A = jj.copy()
    A.flat[:: n + 1] += mu
    try:
        out: NDArray[np.float64] = -cho_solve(cho_factor(A, overwrite_a=True), je)
        return out
    except np.linalg.LinAlgError:
        pass
    A = jj.copy()
    A.flat[:: n + 1] += mu
    try:
        return np.asarray(-np.linalg.solve(A, je), dtype=np.float64)
    except np.linalg.LinAlgError:
        return None


class _Net:
    """Packed weights ``[W1.ravel(), b1, W2.ravel(), b2]`` of the D-H-K network."""

    def __init__(self, d: int, h: int, k: int) -> None:
        self.d, self.h, self.k = d, h, k
        self.sizes = (h * d, h, k * h, k)
        self.n_params = sum(self.sizes)
        self._gn_src: NDArray[np.intp] | None = None
        self._gn_inv: NDArray[np.intp] = np.arange(self.n_params)
        self._gn_bufs: dict[int, tuple[NDArray[np.float64], ...]] = {}

    def unpack(
        self, w: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        d, h, k = self.d, self.h, self.k
        i1, i2, i3 = h * d, h * d + h, h * d + h + k * h
        return w[:i1].reshape(h, d), w[i1:i2], w[i2:i3].reshape(k, h), w[i3:]

    def forward(
        self, w: NDArray[np.float64], X: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        W1, b1, W2, b2 = self.unpack(w)
        a = np.tanh(X @ W1.T + b1)
        return a, _softmax(a @ W2.T + b2)

    def sse(self, w: NDArray[np.float64], X: NDArray[np.float64], T: NDArray[np.float64]) -> float:
        return _sse(self.forward(w, X)[1], T)

    def residuals_jacobian(
        self,
        w: NDArray[np.float64],
        X: NDArray[np.float64],
        T: NDArray[np.float64],
        out: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        r"""Residuals ``e = y - t`` (n K,) and their Jacobian (n K, P), analytically.

        With :math:`S_n = \operatorname{diag}(y_n) - y_n y_n^T` the softmax
        Jacobian, :math:`\partial e_{nk}/\partial b_{2j} = S_{n,kj}`,
        :math:`\partial e_{nk}/\partial W_{2,jh} = S_{n,kj} a_{nh}` and, through
        :math:`G_n = S_n W_2 \operatorname{diag}(1 - a_n^2)`,
        :math:`\partial e_{nk}/\partial b_{1h} = G_{n,kh}`,
        :math:`\partial e_{nk}/\partial W_{1,hd} = G_{n,kh} x_{nd}`.
        """
        W2 = self.unpack(w)[2]
        a, y = self.forward(w, X)
        n, k, h, d = X.shape[0], self.k, self.h, self.d
        S = -y[:, :, None] * y[:, None, :]
        S[:, np.arange(k), np.arange(k)] += y
        G = np.einsum("nkj,jh->nkh", S, W2) * (1.0 - a**2)[:, None, :]
        # ``out`` lets the trainer reuse one buffer across epochs: a fresh (n K, P)
        # array every epoch costs more in page faults than the products themselves.
        if out is not None and out.shape == (n, k, self.n_params):
            J = out
        else:
            J = np.empty((n, k, self.n_params))
        i1, i2, i3 = h * d, h * d + h, h * d + h + k * h
        np.multiply(G[:, :, :, None], X[:, None, None, :], out=J[:, :, :i1].reshape(n, k, h, d))
        J[:, :, i1:i2] = G
        np.multiply(S[:, :, :, None], a[:, None, None, :], out=J[:, :, i2:i3].reshape(n, k, k, h))
        J[:, :, i3:] = S
        return (y - T).reshape(-1), J.reshape(n * k, self.n_params)

    def _gn_layout(self) -> tuple[tuple[int, int, int, int, int, int], NDArray[np.intp]]:
        """Block shapes of the structured products and the map from them to ``J^T J``.

        The products ``C11`` (upper pairs of hidden units x (D+1)^2), ``C12``
        (H K x (D+1)(H+1)) and ``C22`` (upper pairs of outputs x (H+1)^2) are
        stored back to back in one flat vector; ``src[p, q]`` is the position
        in it of ``(J^T J)[p, q]`` in the packed weight order (upper triangle
        mirrored, so the result is exactly symmetric).
        """
        d1, h, k, h1 = self.d + 1, self.h, self.k, self.h + 1
        n11, n22 = h * (h + 1) // 2, k * (k + 1) // 2
        shapes = (n11, d1 * d1, h * k, d1 * h1, n22, h1 * h1)
        if self._gn_src is None:
            sz = [shapes[0] * shapes[1], shapes[2] * shapes[3], shapes[4] * shapes[5]]
            idx = np.arange(sum(sz))
            c11 = idx[: sz[0]].reshape(n11, d1, d1)
            c12 = idx[sz[0] : sz[0] + sz[1]].reshape(h, k, d1, h1)
            c22 = idx[sz[0] + sz[1] :].reshape(n22, h1, h1)

            def full(c: NDArray[np.intp], m: int, q: int) -> NDArray[np.intp]:
                # sum_n A_n (x) B_n from its upper pairs i <= j: block (j, i) = block (i, j)^T
                f = np.empty((m, m, q, q), dtype=np.intp)
                iu, ju = np.triu_indices(m)
                f[iu, ju] = c
                f[ju, iu] = c.transpose(0, 2, 1)
                return f.transpose(0, 2, 1, 3).reshape(m * q, m * q)

            h11 = full(c11, h, d1)
            h12 = c12.transpose(0, 2, 1, 3).reshape(h * d1, k * h1)
            h22 = full(c22, k, h1)
            aug = np.block([[h11, h12], [h12.T, h22]])
            # augmented order [W1 | b1] (H, D+1), [W2 | b2] (K, H+1) -> packed order
            pk = np.arange(self.n_params)
            i1, i2, i3 = h * self.d, h * self.d + h, h * self.d + h + k * h
            W1i, b1i, W2i, b2i = pk[:i1].reshape(h, self.d), pk[i1:i2], pk[i2:i3], pk[i3:]
            W2i = W2i.reshape(k, h)
            perm = np.concatenate(
                [np.column_stack([W1i, b1i]).ravel(), np.column_stack([W2i, b2i]).ravel()]
            )
            inv = np.empty(self.n_params, dtype=np.intp)
            inv[perm] = np.arange(self.n_params)
            src = aug[np.ix_(inv, inv)]
            src = np.triu(src) + np.triu(src, 1).T
            self._gn_src = np.ascontiguousarray(src)
            self._gn_inv = inv
        return shapes, self._gn_src

    def forward_t(
        self, w: NDArray[np.float64], Xt: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`forward` feature-major: ``Xt`` (D, n) to ``a^T`` (H, n) and ``y^T`` (K, n).

        The softmax's max and sum then run over contiguous rows, several times
        faster than over the K columns of an (n, K) array.
        """
        W1, b1, W2, b2 = self.unpack(w)
        at = np.tanh(W1 @ Xt + b1[:, None])
        z = W2 @ at + b2[:, None]
        z -= z.max(axis=0)
        np.exp(z, out=z)
        z /= z.sum(axis=0)
        return at, z

    def gauss_newton(
        self,
        w: NDArray[np.float64],
        X: NDArray[np.float64],
        T: NDArray[np.float64],
        engine: str = "auto",
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        r"""``J^T J`` (P, P) and ``J^T e`` (P,) of the residuals, without forming ``J``.

        Per sample the residual Jacobian (see :meth:`residuals_jacobian`) is,
        in the augmented weights :math:`\Theta_1 = [W_1\,|\,b_1]`,
        :math:`\Theta_2 = [W_2\,|\,b_2]` flattened row-major,
        :math:`J_n = [G_n \otimes \tilde x_n^T,\; S_n \otimes \tilde a_n^T]`
        with :math:`\tilde x_n = [x_n; 1]`, :math:`\tilde a_n = [a_n; 1]`.  By
        the transpose and mixed-product rules of the Kronecker product (Horn &
        Johnson, *Topics in Matrix Analysis*, 1991, sec. 4.2),
        :math:`(A \otimes b^T)^T (C \otimes d^T) = (A^T C) \otimes (b d^T)`, so

        .. math::

            J^T J = \sum_n \begin{bmatrix}
                G_n^T G_n \otimes \tilde x_n \tilde x_n^T &
                G_n^T S_n \otimes \tilde x_n \tilde a_n^T \\
                \cdot & S_n^T S_n \otimes \tilde a_n \tilde a_n^T
            \end{bmatrix}:

        three GEMMs over the samples of small per-sample factors (for the
        default 5-10-4 network 5,830 multiply-adds per sample, against 21,840
        for ``J.T @ J`` on the (nK, P) Jacobian, and no (nK, P) array), done in
        cache-sized blocks of samples with the factors from a numba kernel.
        ``engine="numpy"`` (or no numba) forms ``J`` and takes ``J.T @ J``.

        Parameters
        ----------
        w : ndarray of shape (P,)
        X : ndarray of shape (n, D)
        T : ndarray of shape (n, K)
        engine : {"auto", "numba", "numpy"}

        Returns
        -------
        jj : ndarray of shape (P, P)
        je : ndarray of shape (P,)
        """
        if engine not in ("auto", "numba", "numpy"):
            raise ParameterError(f"engine must be 'auto', 'numba' or 'numpy'; found {engine!r}")
        if engine == "numba" and _gn_rows is None:  # pragma: no cover
            raise ParameterError("engine='numba' requested but numba is not importable")
        if engine == "numpy" or _gn_rows is None:
            e, J = self.residuals_jacobian(w, X, T)
            return J.T @ J, J.T @ e
        Xt = np.ascontiguousarray(X.T, dtype=np.float64)
        Tt = np.ascontiguousarray(T.T, dtype=np.float64)
        return self.gauss_newton_t(w, Xt, Tt, *self.forward_t(w, Xt))

    def gauss_newton_t(
        self,
        w: NDArray[np.float64],
        Xt: NDArray[np.float64],
        Tt: NDArray[np.float64],
        at: NDArray[np.float64],
        yt: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`gauss_newton` (numba engine) on feature-major arrays from :meth:`forward_t`."""
        assert _gn_rows is not None
        shapes, src = self._gn_layout()
        n = Xt.shape[1]
        c = min(_GN_CHUNK, n)
        bufs = self._gn_bufs.get(c)
        if bufs is None:
            bufs = tuple(np.empty((m, c)) for m in shapes)
            self._gn_bufs[c] = bufs
        U11, V11, U12, V12, U22, V22 = bufs
        o1 = shapes[0] * shapes[1]
        o2 = o1 + shapes[2] * shapes[3]
        flat = np.zeros(o2 + shapes[4] * shapes[5])
        C11 = flat[:o1].reshape(shapes[0], shapes[1])
        C12 = flat[o1:o2].reshape(shapes[2], shapes[3])
        C22 = flat[o2:].reshape(shapes[4], shapes[5])
        g1, g2 = np.zeros((self.h, self.d + 1)), np.zeros((self.k, self.h + 1))
        W2 = np.ascontiguousarray(self.unpack(w)[2])
        for lo in range(0, n, c):
            m = min(c, n - lo)
            _gn_rows(Xt, at, yt, Tt, W2, lo, lo + m, U11, V11, U12, V12, U22, V22, g1, g2)
            C11 += U11[:, :m] @ V11[:, :m].T
            C12 += U12[:, :m] @ V12[:, :m].T
            C22 += U22[:, :m] @ V22[:, :m].T
        je = np.concatenate([g1.ravel(), g2.ravel()])[self._gn_inv]
        return flat[src], je

    def ce_grad(
        self, w: NDArray[np.float64], X: NDArray[np.float64], T: NDArray[np.float64]
    ) -> tuple[float, NDArray[np.float64]]:
        """Cross-entropy (normalised by n K) and its gradient (backpropagation)."""
        W2 = self.unpack(w)[2]
        a, y = self.forward(w, X)
        norm = float(T.size)
        loss = float(-np.sum(T * np.log(np.maximum(y, 1e-300))) / norm)
        dz = (y - T) / norm  # d(loss)/d(softmax input) for one-hot targets
        da = (dz @ W2) * (1.0 - a**2)
        g = np.concatenate([(da.T @ X).ravel(), da.sum(0), (dz.T @ a).ravel(), dz.sum(0)])
        return loss, g

    def ce(self, w: NDArray[np.float64], X: NDArray[np.float64], T: NDArray[np.float64]) -> float:
        _, y = self.forward(w, X)
        return float(-np.sum(T * np.log(np.maximum(y, 1e-300))) / T.size)


def _as_tuple(v: Any) -> Any:
    return tuple(v) if isinstance(v, list) else v


class PatternNet(ClassifierMixin, BaseEstimator):
    """Shallow tansig-softmax classifier equivalent to MATLAB's ``patternnet`` (module docs).

    Parameters
    ----------
    hidden : int
        Number of tansig hidden units (Table 3: 10).
    trainer : {"trainlm", "trainscg", "adam"}
        Training algorithm (module docstring).
    features : {"sample", "window"}
        For 3-D windows: ``"sample"`` feeds the window-mean channel vector of
        :class:`~baselines.features.SampleVector` (Table 3's 5-neuron input),
        ``"window"`` the :class:`~baselines.features.WindowFeatures`.  A 2-D
        matrix ``(n_samples, n_features)`` is used as is (``channels``
        ignored).
    channels : sequence of int or None, default None
        Channels of the windows to use.  ``None``: all channels of ``X``,
        except on the DC-motor window layout (``channel_names`` is
        :data:`~baselines.features.DC_MOTOR_CHANNELS` and ``X`` has its
        seven channels), where it is the five measured channels
        ``(0, 1, 2, 3, 4)`` without the known inputs ``voltage_cmd`` and
        ``setpoint`` (Table 3's 5-neuron input).
    epochs : int
        Maximum number of epochs.
    max_fail : int
        Consecutive validation failures that stop training.
    mu, mu_dec, mu_inc, mu_max : float
        trainlm's damping and its schedule (MATLAB defaults).
    min_grad : float
        Stop when the gradient norm falls below this.
    goal : float
        Stop when the training loss reaches this.
    divide : tuple of 3 floats
        dividerand's train/validation/test ratios; the test part is unused.
    learning_rate : float
        Adam's step size.
    random_state : int, RandomState or None
        Seeds the division and the initial weights.
    n_threads : int or None, default 1
        Threads of the BLAS and OpenMP pools (``threadpoolctl``) and, for the
        ``adam`` trainer, of torch (``torch.set_num_threads``) during
        :meth:`fit`; the previous settings are restored.  ``None`` leaves them
        alone.  One thread is the default because every kernel of a network
        this small is too short to share: with idle pool threads spinning
        (OpenBLAS and OpenMP workers busy-wait after each parallel region)
        on cores that other processes also need, training is many times
        slower: on a 2-core machine shared with other jobs, ``adam`` 5-40x
        with two torch threads and ``trainlm`` 5-16x with two BLAS threads
        (the spinning is the cause: with ``OMP_WAIT_POLICY=PASSIVE`` two
        torch threads are as fast as one).
    fs : float
        Sampling rate for ``features="window"``.
    physics : {None, "dc-motor"}
        Append the DC-motor physics features of
        :class:`~baselines.features.WindowFeatures` (``features="window"``
        on 3-D windows only); with ``channels=()`` the model features
        (physics, residuals) are the only ones.
    residuals : bool or {"uio", "luenberger"}
        Append the model-residual features of
        :class:`~baselines.residual_features.ResidualFeatures` with this
        generator (``True``: ``"uio"``); same restriction as ``physics``.
    motor : DCMotorParams, str, mapping or None
        Motor parameters for ``physics`` and ``residuals``
        (:func:`~baselines.features.resolve_motor`); ``None``: ``DCMotorParams()``.
    channel_names : sequence of str
        Names of the window channels, in order, for ``physics`` and
        ``residuals`` (default :data:`~baselines.features.DC_MOTOR_CHANNELS`).

    Attributes
    ----------
    classes_ : ndarray
        Class labels.
    history_ : dict of str to list of float
        Per-epoch ``train_loss``, ``val_loss`` (and ``mu`` for trainlm), entry
        0 being the initial network.
    best_epoch_ : int
        Epoch of the returned (best-validation) weights.
    stop_reason_ : str
        ``"goal"``, ``"min_grad"``, ``"mu_max"``, ``"max_fail"`` or ``"epochs"``.
    n_epochs_ : int
        Epochs run.
    fit_time_ : float
        Seconds spent in :meth:`fit`.
    """

    def __init__(
        self,
        hidden: int = 10,
        trainer: str = "trainlm",
        features: str = "sample",
        channels: Sequence[int] | None = None,
        epochs: int = 1000,
        max_fail: int = 6,
        mu: float = 0.001,
        mu_dec: float = 0.1,
        mu_inc: float = 10.0,
        mu_max: float = 1e10,
        min_grad: float = 1e-7,
        goal: float = 0.0,
        divide: tuple[float, float, float] = (0.70, 0.15, 0.15),
        learning_rate: float = 1e-3,
        random_state: Any = None,
        n_threads: int | None = 1,
        fs: float = 2000.0,
        physics: str | None = None,
        residuals: bool | str = False,
        motor: Any = None,
        channel_names: Sequence[str] = DC_MOTOR_CHANNELS,
    ) -> None:
        self.hidden = hidden
        self.trainer = trainer
        self.features = features
        self.channels = channels
        self.epochs = epochs
        self.max_fail = max_fail
        self.mu = mu
        self.mu_dec = mu_dec
        self.mu_inc = mu_inc
        self.mu_max = mu_max
        self.min_grad = min_grad
        self.goal = goal
        self.divide = divide
        self.learning_rate = learning_rate
        self.random_state = random_state
        self.n_threads = n_threads
        self.fs = fs
        self.physics = physics
        self.residuals = residuals
        self.motor = motor
        self.channel_names = channel_names

    # ------------------------------------------------------------------ validation
    def _check_params(self) -> None:
        def is_int(v: Any, lo: int) -> bool:
            return bool(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= lo)

        if not is_int(self.hidden, 1):
            raise ParameterError(f"hidden must be an int >= 1; found {self.hidden!r}")
        if self.trainer not in _TRAINERS:
            raise ParameterError(f"trainer must be one of {_TRAINERS}; found {self.trainer!r}")
        if self.features not in _FEATURES:
            raise ParameterError(f"features must be one of {_FEATURES}; found {self.features!r}")
        if not is_int(self.epochs, 0):
            raise ParameterError(f"epochs must be an int >= 0; found {self.epochs!r}")
        if not is_int(self.max_fail, 1):
            raise ParameterError(f"max_fail must be an int >= 1; found {self.max_fail!r}")
        for name in ("mu", "mu_max", "learning_rate", "fs"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ParameterError(f"{name} must be a finite number > 0; found {v!r}")
        if not (0 < self.mu_dec < 1):
            raise ParameterError(f"mu_dec must be in (0, 1); found {self.mu_dec!r}")
        if not self.mu_inc > 1:
            raise ParameterError(f"mu_inc must be > 1; found {self.mu_inc!r}")
        for name in ("min_grad", "goal"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v >= 0):
                raise ParameterError(f"{name} must be a number >= 0; found {v!r}")
        div = np.asarray(self.divide, dtype=float) if np.ndim(self.divide) == 1 else None
        if div is None or div.shape != (3,) or (div < 0).any() or div[0] <= 0:
            raise ParameterError(
                "divide must be 3 ratios (train, val, test) >= 0 with train > 0; "
                f"found {self.divide!r}"
            )
        if self.n_threads is not None and not is_int(self.n_threads, 1):
            raise ParameterError(
                f"n_threads must be None or an int >= 1; found {self.n_threads!r}"
            )
        if self.physics is not None and self.physics not in PHYSICS:
            raise ParameterError(
                f"physics must be None or one of {PHYSICS}; found {self.physics!r}"
            )

    def _channels_for(self, n_channels: int) -> list[int] | None:
        """Return the ``channels`` to select from windows of ``n_channels`` (None: all).

        ``channels=None`` means all channels, except on the DC-motor window
        layout (class docstring), where it is the measured channels.
        """
        if self.channels is not None:
            return [int(c) for c in self.channels]
        names = tuple(self.channel_names)
        if names == DC_MOTOR_CHANNELS and n_channels == len(names):
            return list(range(_DC_MOTOR_MEASURED))
        return None

    def _window_features(self, n_channels: int) -> WindowFeatures:
        return WindowFeatures(
            channels=self._channels_for(n_channels),
            fs=self.fs,
            physics=self.physics,
            motor=self.motor,
            channel_names=self.channel_names,
            residuals=self.residuals,
        )

    def _features_2d(self, X: Any, *, fit: bool) -> NDArray[np.float64]:
        """Turn the input into the network's raw feature matrix."""
        if fit:
            check_model_features(self.physics, self.residuals, self.features, np.ndim(X))
            if not self._is_windows(X):
                self.transformer_: SampleVector | WindowFeatures | None = None
                self.input_ndim_ = 2
                return np.asarray(X, dtype=float)  # already validated by validate_data
            Xa = np.asarray(X, dtype=float)
            if Xa.shape[0] < 1:
                raise ShapeError(f"X must hold at least 1 window; found shape {Xa.shape}")
            tr: SampleVector | WindowFeatures
            if self.features == "sample":
                tr = SampleVector(channels=self._channels_for(Xa.shape[2]))
            else:
                tr = self._window_features(Xa.shape[2])
            tr.fit(Xa)
            self.transformer_ = tr
            self.input_ndim_ = 3
            self.n_features_in_ = Xa.shape[2]
            return np.asarray(tr.transform(Xa), dtype=float)
        if self.transformer_ is None:
            # 2-D: scikit-learn's validation (finite values, feature count, messages).
            return np.asarray(validate_data(self, X, reset=False), dtype=float)
        Xa = np.asarray(X, dtype=float)
        if Xa.ndim != 3:
            raise ShapeError(
                f"X must be windows (n_windows, window_len, n_channels) as in fit; "
                f"found shape {Xa.shape}"
            )
        if Xa.shape[-1] != self.n_features_in_:
            raise ShapeError(
                f"X has {Xa.shape[-1]} channels; expected {self.n_features_in_} as in fit"
            )
        return np.asarray(self.transformer_.transform(Xa), dtype=float)

    @staticmethod
    def _is_windows(X: Any) -> bool:
        nd = getattr(X, "ndim", None)
        if nd is None and isinstance(X, (list, tuple)):
            nd = np.asarray(X).ndim
        return nd == 3

    # ------------------------------------------------------------------ fitting
    def fit(self, X: Any, y: Any) -> PatternNet:
        """Divide the data (dividerand), scale (mapminmax) and train.

        Parameters
        ----------
        X : array-like of shape (n, n_features) or (n, window_len, n_channels)
        y : array-like of shape (n,)

        Returns
        -------
        self : PatternNet
        """
        self._check_params()
        t0 = time.perf_counter()
        if self._is_windows(X):
            y_arr = np.asarray(y)
            n_win = len(X)
            if y_arr.ndim != 1 or y_arr.shape[0] != n_win:
                raise ShapeError(
                    f"y must be 1-D with one label per window ({n_win}); found shape {y_arr.shape}"
                )
        else:
            X, y_arr = validate_data(self, X, y)
        check_classification_targets(y_arr)
        F = self._features_2d(X, fit=True)
        self.classes_, yi = np.unique(y_arr, return_inverse=True)
        if len(self.classes_) < 2:
            raise ParameterError(
                f"y must hold at least 2 classes; found {len(self.classes_)} class"
            )
        n = F.shape[0]
        rng = check_random_state(self.random_state)
        # dividerand: random permutation, round(r * n) per part, the test part unused.
        ratios = np.asarray(self.divide, dtype=float) / float(np.sum(self.divide))
        perm = rng.permutation(n)
        n_tr = max(1, round(ratios[0] * n))
        n_va = min(n - n_tr, round(ratios[1] * n))
        tr_idx, va_idx = perm[:n_tr], perm[n_tr : n_tr + n_va]
        self.divide_indices_ = {"train": tr_idx, "val": va_idx, "test": perm[n_tr + n_va :]}

        # removeconstantrows + mapminmax on the training part.
        Ft = F[tr_idx]
        xmin, xmax = Ft.min(axis=0), Ft.max(axis=0)
        keep = np.flatnonzero(xmax > xmin)  # removeconstantrows (max_range 0)
        if keep.size == 0:
            keep = np.arange(F.shape[1])[:1]  # keep one input so the network is defined
        self.keep_ = keep
        self.xoffset_ = xmin[keep]
        xrange = (xmax - xmin)[keep]
        # mapminmax: gain = (ymax - ymin) / (xmax - xmin); a zero range (only possible
        # here when every feature is constant) gets gain 1, as mapminmax does.
        self.gain_ = np.where(xrange > 0, (_YMAX - _YMIN) / np.where(xrange > 0, xrange, 1.0), 1.0)
        Z = self._mapminmax(F)
        k = len(self.classes_)
        T = np.eye(k)[yi]
        net = _Net(Z.shape[1], int(self.hidden), k)
        w0 = self._initnw(net, rng)
        with self._thread_limits():
            Xtr, Ttr, Xva, Tva = Z[tr_idx], T[tr_idx], Z[va_idx], T[va_idx]
            if self.trainer == "trainlm":
                w = self._train_lm(net, w0, Xtr, Ttr, Xva, Tva)
            elif self.trainer == "trainscg":
                w = self._train_scg(net, w0, Xtr, Ttr, Xva, Tva)
            else:
                w = self._train_adam(net, w0, Xtr, Ttr, Xva, Tva)
        self._set_weights(net, w)
        self.fit_time_ = time.perf_counter() - t0
        return self

    def _set_weights(self, net: _Net, w: NDArray[np.float64]) -> None:
        W1, b1, W2, b2 = net.unpack(w)
        self.W1_, self.b1_, self.W2_, self.b2_ = W1.copy(), b1.copy(), W2.copy(), b2.copy()
        self._fold()

    def _fold(self) -> None:
        # mapminmax folded into the first layer for the one-sample fast path.
        self._W1f = self.W1_ * self.gain_[None, :]
        self._b1f = self.b1_ + self.W1_ @ (_YMIN - self.xoffset_ * self.gain_)

    def _mapminmax(self, F: NDArray[np.float64]) -> NDArray[np.float64]:
        out: NDArray[np.float64] = (F[:, self.keep_] - self.xoffset_) * self.gain_ + _YMIN
        return out

    @staticmethod
    def _initnw(net: _Net, rng: np.random.RandomState) -> NDArray[np.float64]:
        """Nguyen--Widrow (MATLAB initnw) for the hidden layer, rands for the output layer."""
        h, d, k = net.h, net.d, net.k
        beta = 0.7 * h ** (1.0 / d)
        W1 = rng.uniform(-1.0, 1.0, size=(h, d))
        W1 *= beta / np.sqrt((W1**2).sum(axis=1, keepdims=True))
        b1 = beta * np.linspace(-1.0, 1.0, h) * np.sign(W1[:, 0]) if h > 1 else np.zeros(1)
        W2 = rng.uniform(-1.0, 1.0, size=(k, h))
        b2 = rng.uniform(-1.0, 1.0, size=k)
        return np.concatenate([W1.ravel(), b1, W2.ravel(), b2])

    @contextlib.contextmanager
    def _thread_limits(self) -> Iterator[None]:
        """``n_threads`` threads for BLAS/OpenMP (threadpoolctl) and torch, restored after."""
        if self.n_threads is None:
            yield
            return
        n = int(self.n_threads)
        with threadpool_limits(limits=n):
            if self.trainer != "adam":
                yield
                return
            import torch

            prev = torch.get_num_threads()
            torch.set_num_threads(n)
            try:
                yield
            finally:
                torch.set_num_threads(prev)

    def _early_stop(
        self, state: dict[str, Any], epoch: int, vloss: float, w: NDArray[np.float64]
    ) -> bool:
        """MATLAB's validation check; returns True when max_fail is reached."""
        if not state["has_val"]:
            state["best_w"], state["best_epoch"] = w.copy(), epoch
            return False
        if vloss < state["best_v"]:
            state["best_v"], state["best_w"], state["best_epoch"] = vloss, w.copy(), epoch
            state["fails"] = 0
        elif vloss > state["best_v"]:
            state["fails"] += 1
        return bool(state["fails"] >= self.max_fail)

    def _finish(
        self,
        state: dict[str, Any],
        hist: dict[str, list[float]],
        reason: str,
        w: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Record the training outcome; return the weights to keep.

        Without a validation split the final weights are kept, else the
        best-validation ones.
        """
        if not state["has_val"]:
            state["best_w"], state["best_epoch"] = w, len(hist["train_loss"]) - 1
        self.history_ = hist
        self.best_epoch_ = int(state["best_epoch"])
        self.stop_reason_ = reason
        self.n_epochs_ = len(hist["train_loss"]) - 1
        return np.asarray(state["best_w"])

    def _train_lm(
        self,
        net: _Net,
        w: NDArray[np.float64],
        X: NDArray[np.float64],
        T: NDArray[np.float64],
        Xv: NDArray[np.float64],
        Tv: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Levenberg--Marquardt as MATLAB trainlm (Hagan & Menhaj 1994).

        Per epoch: the stopping tests, then one :math:`J^T J` and :math:`J^T e`
        (:meth:`_Net.gauss_newton`, from the forward pass of the accepted
        step), then the mu loop, which only solves and evaluates trial SSEs.
        """
        nk, nkv = T.size, max(Tv.size, 1)
        mu = float(self.mu)
        if _gn_rows is not None:  # structured J^T J on feature-major arrays
            Xt, Tt = np.ascontiguousarray(X.T), np.ascontiguousarray(T.T)

            def fwd(v: NDArray[np.float64]) -> tuple[Any, float]:
                at, yt = net.forward_t(v, Xt)
                return (at, yt), _sse(yt, Tt)

            def gn(v: NDArray[np.float64], ay: Any) -> tuple[NDArray[np.float64], ...]:
                return net.gauss_newton_t(v, Xt, Tt, *ay)
        else:  # explicit Jacobian (no numba)

            def fwd(v: NDArray[np.float64]) -> tuple[Any, float]:
                return None, net.sse(v, X, T)

            def gn(v: NDArray[np.float64], ay: Any) -> tuple[NDArray[np.float64], ...]:
                return net.gauss_newton(v, X, T, engine="numpy")

        ay, sse = fwd(w)
        vloss = net.sse(w, Xv, Tv) / nkv if Tv.size else float("nan")
        hist: dict[str, list[float]] = {"train_loss": [sse / nk], "val_loss": [vloss], "mu": [mu]}
        state: dict[str, Any] = {
            "has_val": Tv.size > 0,
            "best_v": vloss,
            "best_w": w.copy(),
            "best_epoch": 0,
            "fails": 0,
        }
        reason = "epochs"
        for epoch in range(1, int(self.epochs) + 1):
            if sse / nk <= self.goal:
                reason = "goal"
                break
            jj, je = gn(w, ay)
            if np.linalg.norm(2.0 * je) < self.min_grad:  # gradient of the SSE is 2 J^T e
                reason = "min_grad"
                break
            accepted = False
            while mu <= self.mu_max:
                dx = _lm_step(jj, je, mu)
                if dx is None:
                    mu *= self.mu_inc
                    continue
                w2 = w + dx
                ay2, sse2 = fwd(w2)
                if sse2 < sse:
                    w, ay, sse = w2, ay2, sse2
                    mu = max(mu * self.mu_dec, 1e-20)  # MATLAB's floor on mu
                    accepted = True
                    break
                mu *= self.mu_inc
            if not accepted:
                reason = "mu_max"
                break
            vloss = net.sse(w, Xv, Tv) / nkv if Tv.size else float("nan")
            hist["train_loss"].append(sse / nk)
            hist["val_loss"].append(vloss)
            hist["mu"].append(mu)
            if self._early_stop(state, epoch, vloss, w):
                reason = "max_fail"
                break
        return self._finish(state, hist, reason, w)

    def _train_scg(
        self,
        net: _Net,
        w: NDArray[np.float64],
        X: NDArray[np.float64],
        T: NDArray[np.float64],
        Xv: NDArray[np.float64],
        Tv: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Scaled conjugate gradient, Møller (1993) steps 1-9, as MATLAB trainscg."""
        f, g = net.ce_grad(w, X, T)
        r = -g
        p = r.copy()
        lam, lam_bar, success = _SCG_LAMBDA, 0.0, True
        delta = 0.0
        vloss = net.ce(w, Xv, Tv) if Tv.size else float("nan")
        hist: dict[str, list[float]] = {"train_loss": [f], "val_loss": [vloss]}
        state: dict[str, Any] = {
            "has_val": Tv.size > 0,
            "best_v": vloss,
            "best_w": w.copy(),
            "best_epoch": 0,
            "fails": 0,
        }
        n_par = net.n_params
        reason = "epochs"
        for epoch in range(1, int(self.epochs) + 1):
            if f <= self.goal:
                reason = "goal"
                break
            if np.linalg.norm(g) < self.min_grad:
                reason = "min_grad"
                break
            p2 = float(p @ p)
            if success:  # step 2: second-order information by a finite difference
                sigma_k = _SCG_SIGMA / np.sqrt(p2)
                _, g_s = net.ce_grad(w + sigma_k * p, X, T)
                s = (g_s - g) / sigma_k
                delta = float(p @ s)
            # step 3: scale; step 4: make the Hessian approximation positive definite
            delta += (lam - lam_bar) * p2
            if delta <= 0:
                lam_bar = 2.0 * (lam - delta / p2)
                delta = -delta + lam * p2
                lam = lam_bar
            mu_k = float(p @ r)  # step 5
            alpha = mu_k / delta
            w_new = w + alpha * p
            f_new = net.ce(w_new, X, T)
            Delta = 2.0 * delta * (f - f_new) / mu_k**2  # step 6: comparison parameter
            if Delta >= 0:  # step 7: a successful reduction
                w, f = w_new, f_new
                r_old = r
                f, g = net.ce_grad(w, X, T)
                r = -g
                lam_bar, success = 0.0, True
                if epoch % n_par == 0:  # restart
                    p = r.copy()
                else:
                    beta = (float(r @ r) - float(r @ r_old)) / mu_k
                    p = r + beta * p
                if Delta >= 0.75:
                    lam = 0.25 * lam
            else:
                lam_bar, success = lam, False
            if Delta < 0.25:  # step 8
                lam = lam + delta * (1.0 - Delta) / p2
            lam = min(max(lam, 1e-300), 1e300)
            vloss = net.ce(w, Xv, Tv) if Tv.size else float("nan")
            hist["train_loss"].append(f)
            hist["val_loss"].append(vloss)
            if self._early_stop(state, epoch, vloss, w):
                reason = "max_fail"
                break
        return self._finish(state, hist, reason, w)

    def _train_adam(
        self,
        net: _Net,
        w: NDArray[np.float64],
        X: NDArray[np.float64],
        T: NDArray[np.float64],
        Xv: NDArray[np.float64],
        Tv: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Full-batch torch Adam (float64) on the normalised cross-entropy."""
        import torch

        W1, b1, W2, b2 = (torch.tensor(a.copy(), requires_grad=True) for a in net.unpack(w))
        params = [W1, b1, W2, b2]
        opt = torch.optim.Adam(params, lr=float(self.learning_rate))
        Xt, Tt = torch.from_numpy(X), torch.from_numpy(T)

        def loss_fn(Xa: torch.Tensor, Ta: torch.Tensor) -> torch.Tensor:
            z = torch.tanh(Xa @ W1.T + b1) @ W2.T + b2
            return -(Ta * torch.log_softmax(z, dim=1)).sum() / max(float(Ta.numel()), 1.0)

        def packed() -> NDArray[np.float64]:
            return np.concatenate([p.detach().numpy().ravel() for p in params])

        with torch.no_grad():
            f = float(loss_fn(Xt, Tt))
        vloss = net.ce(w, Xv, Tv) if Tv.size else float("nan")
        hist: dict[str, list[float]] = {"train_loss": [f], "val_loss": [vloss]}
        state: dict[str, Any] = {
            "has_val": Tv.size > 0,
            "best_v": vloss,
            "best_w": w.copy(),
            "best_epoch": 0,
            "fails": 0,
        }
        reason = "epochs"
        for epoch in range(1, int(self.epochs) + 1):
            if f <= self.goal:
                reason = "goal"
                break
            opt.zero_grad()
            loss = loss_fn(Xt, Tt)
            loss.backward()
            gnorm = float(
                np.sqrt(sum(float((p.grad**2).sum()) for p in params if p.grad is not None))
            )
            if gnorm < self.min_grad:
                reason = "min_grad"
                break
            opt.step()
            w = packed()
            f = net.ce(w, X, T)
            vloss = net.ce(w, Xv, Tv) if Tv.size else float("nan")
            hist["train_loss"].append(f)
            hist["val_loss"].append(vloss)
            if self._early_stop(state, epoch, vloss, w):
                reason = "max_fail"
                break
        return self._finish(state, hist, reason, w)

    # ------------------------------------------------------------------ inference
    def predict_proba(self, X: Any) -> NDArray[np.float64]:
        """Class probabilities (softmax outputs), bare numpy forward pass.

        Parameters
        ----------
        X : array-like of shape (n, n_features) or (n, window_len, n_channels)

        Returns
        -------
        ndarray of shape (n, n_classes)
        """
        check_is_fitted(self, "W1_")
        Z = self._mapminmax(self._features_2d(X, fit=False))
        a = np.tanh(Z @ self.W1_.T + self.b1_)
        return _softmax(a @ self.W2_.T + self.b2_)

    def predict(self, X: Any) -> NDArray[Any]:
        """Predicted class labels.

        Parameters
        ----------
        X : array-like of shape (n, n_features) or (n, window_len, n_channels)

        Returns
        -------
        ndarray of shape (n,)
        """
        proba = self.predict_proba(X)
        out: NDArray[Any] = self.classes_[np.argmax(proba, axis=1)]
        return out

    def predict_one(self, x: Any) -> Any:
        """Class label of one sample, with minimal overhead.

        Parameters
        ----------
        x : array-like
            For a model fitted on 2-D data, one feature row ``(n_features,)``;
            for ``features="sample"`` on windows, one sample's channel vector
            ``(n_channels,)`` (the window mean of one sample is itself); for
            ``features="window"``, one window ``(window_len, n_channels)``.

        Returns
        -------
        label
            Element of :attr:`classes_`.
        """
        try:
            W1f = self._W1f
        except AttributeError:
            raise NotFittedError(
                "This PatternNet instance is not fitted yet; call 'fit' before predict_one"
            ) from None
        if self.input_ndim_ == 3:
            if self.features == "window":
                return self.predict(np.asarray(x, dtype=float)[None])[0]
            assert self.transformer_ is not None
            x = np.asarray(x, dtype=float)
            if x.shape != (self.n_features_in_,):
                raise ShapeError(f"x must have shape ({self.n_features_in_},); found {x.shape}")
            x = x[self.transformer_.channels_]
        else:
            x = np.asarray(x, dtype=float)
            if x.shape != (self.n_features_in_,):
                raise ShapeError(f"x must have shape ({self.n_features_in_},); found {x.shape}")
        z = self.W2_ @ np.tanh(W1f @ x[self.keep_] + self._b1f) + self.b2_
        return self.classes_[int(z.argmax())]  # argmax of softmax = argmax of its input

    # ------------------------------------------------------------------ cost
    def flops(self) -> dict[str, Any]:
        """Operations per inference: eq. (12) and an honest count.

        Returns
        -------
        dict
            ``eq12``: :func:`fdi.metrics.model_flops` of the two layers;
            ``honest``: every arithmetic operation of one forward pass on a
            feature vector -- mapminmax (subtract, multiply, add per input),
            each layer's ``N_in N_out`` multiplies and ``N_in N_out`` adds
            (bias included), ``hidden`` tanh, and the softmax (max, K
            subtractions, K exp, K-1 adds, K divides), each transcendental
            counted as one operation; ``breakdown``: the parts.
        """
        check_is_fitted(self, "W1_")
        d, h, k = self.W1_.shape[1], self.W1_.shape[0], self.W2_.shape[0]
        br = {
            "mapminmax": 3 * d,
            "layer1_mac": 2 * d * h,
            "tanh": h,
            "layer2_mac": 2 * h * k,
            "softmax_max": k - 1,
            "softmax_sub": k,
            "softmax_exp": k,
            "softmax_sum": k - 1,
            "softmax_div": k,
        }
        return {
            "eq12": model_flops([(d, h), (h, k)]),
            "honest": int(sum(br.values())),
            "breakdown": br,
        }

    # ------------------------------------------------------------------ persistence
    def _meta_params(self) -> dict[str, Any]:
        p = self.get_params()
        if p["channels"] is not None:
            p["channels"] = [int(c) for c in p["channels"]]
        p["divide"] = [float(v) for v in p["divide"]]
        p["motor"] = _motor_json(p["motor"])
        p["channel_names"] = [str(c) for c in p["channel_names"]]
        if not (p["random_state"] is None or isinstance(p["random_state"], (int, np.integer))):
            p["random_state"] = None  # a RandomState object cannot be stored; see save()
        elif p["random_state"] is not None:
            p["random_state"] = int(p["random_state"])
        return p

    def save(self, path: str | os.PathLike[str]) -> None:
        """Save weights, scaling, classes and hyper-parameters (safetensors + JSON).

        A ``random_state`` that is a ``RandomState`` object is stored as ``None``.

        Parameters
        ----------
        path : path-like
        """
        check_is_fitted(self, "W1_")
        arrays: dict[str, NDArray[Any]] = {
            "W1": self.W1_,
            "b1": self.b1_,
            "W2": self.W2_,
            "b2": self.b2_,
            "keep": self.keep_.astype(np.int64),
            "xoffset": self.xoffset_,
            "gain": self.gain_,
        }
        for key, vals in self.history_.items():
            arrays[f"history.{key}"] = np.asarray(vals, dtype=float)
        numeric = self.classes_.dtype.kind in "biuf"
        if numeric:
            arrays["classes"] = self.classes_
        meta = {
            "params": self._meta_params(),
            "classes": None if numeric else [str(c) for c in self.classes_],
            "input_ndim": int(self.input_ndim_),
            "n_features_in": int(self.n_features_in_),
            "best_epoch": int(self.best_epoch_),
            "stop_reason": self.stop_reason_,
            "fit_time": float(self.fit_time_),
        }
        write_bundle(path, type(self).__name__, arrays, meta)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> PatternNet:
        """Load a model written by :meth:`save`; refuses tampered or foreign files.

        Parameters
        ----------
        path : path-like

        Returns
        -------
        PatternNet
        """
        arrays, meta = read_bundle(path, cls.__name__)
        params = {k: _as_tuple(v) for k, v in meta["params"].items()}
        if isinstance(params.get("motor"), dict):
            params["motor"] = resolve_motor(params["motor"])
        est = cls(**params)
        est.W1_, est.b1_, est.W2_, est.b2_ = arrays["W1"], arrays["b1"], arrays["W2"], arrays["b2"]
        est.keep_, est.xoffset_, est.gain_ = arrays["keep"], arrays["xoffset"], arrays["gain"]
        est.classes_ = (
            arrays["classes"] if meta["classes"] is None else np.asarray(meta["classes"])
        )
        est.history_ = {
            k.split(".", 1)[1]: v.tolist() for k, v in arrays.items() if k.startswith("history.")
        }
        est.input_ndim_ = int(meta["input_ndim"])
        est.n_features_in_ = int(meta["n_features_in"])
        est.best_epoch_, est.stop_reason_ = int(meta["best_epoch"]), str(meta["stop_reason"])
        est.n_epochs_ = len(est.history_["train_loss"]) - 1
        est.fit_time_ = float(meta["fit_time"])
        est.transformer_ = None
        if est.input_ndim_ == 3:
            # The feature transformers are stateless beyond the layout: refit on a dummy.
            dummy = np.zeros((1, 2, est.n_features_in_))
            tr: SampleVector | WindowFeatures
            if est.features == "sample":
                tr = SampleVector(channels=est._channels_for(est.n_features_in_))
            else:
                tr = est._window_features(est.n_features_in_)
            est.transformer_ = tr.fit(dummy)
        est._fold()
        return est

    # ------------------------------------------------------------------ ONNX
    def to_onnx(self, path: str | os.PathLike[str]) -> None:
        """Export the network (scaling included) as an ONNX graph, float32, opset 17.

        The graph takes the raw feature matrix ``(n, n_raw_features)`` (the
        output of the feature transformer for windows, the matrix itself for
        2-D input) and returns ``probabilities`` ``(n, n_classes)``.

        Parameters
        ----------
        path : path-like
        """
        import onnx
        from onnx import TensorProto, helper, numpy_helper

        check_is_fitted(self, "W1_")
        f32 = np.float32
        n_raw = self._n_raw_features()
        inits = [
            numpy_helper.from_array(self.keep_.astype(np.int64), "keep"),
            numpy_helper.from_array(self.xoffset_.astype(f32), "xoffset"),
            numpy_helper.from_array(self.gain_.astype(f32), "gain"),
            numpy_helper.from_array(np.array(_YMIN, dtype=f32), "ymin"),
            numpy_helper.from_array(self.W1_.T.astype(f32), "W1T"),
            numpy_helper.from_array(self.b1_.astype(f32), "b1"),
            numpy_helper.from_array(self.W2_.T.astype(f32), "W2T"),
            numpy_helper.from_array(self.b2_.astype(f32), "b2"),
        ]
        nodes = [
            helper.make_node("Gather", ["X", "keep"], ["xk"], axis=1),
            helper.make_node("Sub", ["xk", "xoffset"], ["xs"]),
            helper.make_node("Mul", ["xs", "gain"], ["xg"]),
            helper.make_node("Add", ["xg", "ymin"], ["xn"]),
            helper.make_node("MatMul", ["xn", "W1T"], ["h1"]),
            helper.make_node("Add", ["h1", "b1"], ["h2"]),
            helper.make_node("Tanh", ["h2"], ["a"]),
            helper.make_node("MatMul", ["a", "W2T"], ["z1"]),
            helper.make_node("Add", ["z1", "b2"], ["z"]),
            helper.make_node("Softmax", ["z"], ["probabilities"], axis=1),
        ]
        graph = helper.make_graph(
            nodes,
            "PatternNet",
            [helper.make_tensor_value_info("X", TensorProto.FLOAT, ["n", n_raw])],
            [
                helper.make_tensor_value_info(
                    "probabilities", TensorProto.FLOAT, ["n", len(self.classes_)]
                )
            ],
            inits,
        )
        model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
        model.ir_version = 8
        onnx.checker.check_model(model)
        onnx.save(model, str(path))

    def _n_raw_features(self) -> int:
        if self.transformer_ is None:
            return int(self.n_features_in_)
        if isinstance(self.transformer_, WindowFeatures):
            return len(self.transformer_.feature_names_)
        return len(self.transformer_.channels_)

    def onnx_predict_proba(self, path: str | os.PathLike[str], X: Any) -> NDArray[np.float64]:
        """Class probabilities from an exported graph, by onnxruntime.

        Parameters
        ----------
        path : path-like
            File written by :meth:`to_onnx`.
        X : array-like
            As for :meth:`predict_proba` (features are extracted in numpy).

        Returns
        -------
        ndarray of shape (n, n_classes)
        """
        import onnxruntime as ort  # type: ignore[import-untyped]

        check_is_fitted(self, "W1_")
        F = self._features_2d(X, fit=False).astype(np.float32)
        sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        (out,) = sess.run(["probabilities"], {"X": F})
        return np.asarray(out, dtype=float)

    def __sklearn_tags__(self) -> Any:
        """Tags: a classifier on 2-D (or 3-D window) float input, no sparse input."""
        tags = super().__sklearn_tags__()
        tags.input_tags.sparse = False
        return tags
