"""Network math of the PatternNet classifier: forward pass, losses, Jacobians, LM step.

:class:`_Net` packs the weights ``[W1.ravel(), b1, W2.ravel(), b2]`` of the
D-H-K tansig-softmax network of :class:`baselines.patternnet.PatternNet` and
evaluates it: the forward pass (sample-major and feature-major), the sum of
squared errors and the normalised cross-entropy with its gradient, the
residual Jacobian, and the Gauss--Newton products :math:`J^T J` and
:math:`J^T e` that ``trainlm`` needs, summed from per-sample Kronecker
factors (the numba kernel :data:`_gn_rows`, ``None`` where numba does not
import) without forming :math:`J`.  :func:`_lm_step` solves one
Levenberg--Marquardt step.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_factor, cho_solve

from fdi.exceptions import ParameterError

try:  # numba is a dependency; the explicit-Jacobian numpy path is the fallback
    import numba

    _HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    _HAVE_NUMBA = False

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
