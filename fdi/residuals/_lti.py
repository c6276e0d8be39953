r"""Fast batch simulation of a discrete LTI system (internal).

.. math::

    x_{k+1} = F x_k + G w_k, \qquad z_k = H x_k + J w_k, \qquad x_0 \text{ given}

over a whole record without a Python loop per sample.  The forced part is
written with the common denominator :math:`a(z) = \det(zI - F)` and the
numerator polynomials :math:`N_{ij}(z)` of :math:`H (zI - F)^{-1} G + J`
(``scipy.signal.ss2tf``): the numerators are applied as a few matrix products
(BLAS), the denominator by one ``scipy.signal.lfilter`` call along the time
axis (C).  The free response :math:`H F^k x_0` comes from the eigen
decomposition of ``F``.  This is exact in exact arithmetic and accurate for
the low-order, stable models of residual generators (``nx <= 8``); larger or
defective ``F`` fall back to a plain loop.

:func:`pack_stream` and :func:`stream_step` are the streaming counterpart:
one step of the same system (and of its predict-only variant for a lost
sample) in a compiled kernel whose only state is one packed buffer.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.signal
from numpy.typing import NDArray

__all__ = ["STEP_ANY", "STREAM_HEADER", "lti_response", "pack_stream", "stream_step"]

_MAX_ORDER = 8
_COND_MAX = 1e8


def _loop(F, G, H, J, W, x0):  # type: ignore[no-untyped-def]
    n = W.shape[0]
    Z = np.empty((n, H.shape[0]))
    x = x0.astype(float).copy()
    for k in range(n):
        Z[k] = H @ x + J @ W[k]
        x = F @ x + G @ W[k]
    return Z


def _modal_response(
    lam: NDArray[np.float64],
    V: NDArray[np.float64],
    G: NDArray[np.float64],
    H: NDArray[np.float64],
    J: NDArray[np.float64],
    W: NDArray[np.float64] | tuple[NDArray[np.float64], ...],
    x0: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Real distinct-mode path: ``z = V^-1 x`` turns ``F`` into ``diag(lam)``.

    Each mode is a first-order recursion ``z[k+1] = lam z[k] + d[k]`` run by
    ``lfilter``; the drive ``d`` and the output are matrix products.  ``W``
    may be given as column blocks (e.g. ``(U, Y)``) to avoid stacking them.
    """
    blocks = W if isinstance(W, tuple) else (W,)
    Vinv = np.linalg.inv(V)
    Gm = Vinv @ G
    D = None
    Z_out = None
    c = 0
    for Wb in blocks:
        cols = slice(c, c + Wb.shape[1])
        c += Wb.shape[1]
        d = Wb @ Gm[:, cols].T
        o = Wb @ J[:, cols].T
        D = d if D is None else D + d
        Z_out = o if Z_out is None else Z_out + o
    assert D is not None and Z_out is not None
    z0 = Vinv @ x0
    Z = np.empty_like(D)
    for i in range(lam.size):
        # lfilter gives y[k] = d[k] + lam y[k-1] = z[k+1]; shift by one sample.
        out, _ = scipy.signal.lfilter([1.0], [1.0, -lam[i]], D[:-1, i], zi=[lam[i] * z0[i]])
        Z[0, i] = z0[i]
        Z[1:, i] = out
    return np.asarray(Z @ (H @ V).T + Z_out, dtype=float)


def _block_response(
    F: NDArray[np.float64],
    G: NDArray[np.float64],
    H: NDArray[np.float64],
    J: NDArray[np.float64],
    W: NDArray[np.float64],
    x0: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Return the outputs of one coupled block (see :func:`lti_response`).

    Parameters
    ----------
    F, G, H, J : ndarray
        Shapes ``(nx, nx)``, ``(nx, nw)``, ``(nz, nx)``, ``(nz, nw)``.
    W : ndarray of shape (n, nw)
        Inputs, one row per sample.
    x0 : ndarray of shape (nx,)
        Initial state.

    Returns
    -------
    ndarray of shape (n, nz)
    """
    n, nw = W.shape
    nx = F.shape[0]
    nz = H.shape[0]
    if n == 0:
        return np.empty((0, nz))
    if nx == 0:
        return W @ J.T
    lam, V = np.linalg.eig(F)
    if nx > _MAX_ORDER or np.linalg.cond(V) > _COND_MAX:
        return _loop(F, G, H, J, W, x0)
    if np.all(np.abs(lam.imag) <= 1e-12 * np.maximum(1.0, np.abs(lam.real))):
        return _modal_response(lam.real, V.real, G, H, J, W, x0)
    # Numerators N[m] (nz, nw) of z^-m, common denominator a (monic, nx + 1 terms).
    N = np.empty((nx + 1, nz, nw))
    a = np.real(np.poly(F))
    for j in range(nw):
        num, _ = scipy.signal.ss2tf(F, G[:, j : j + 1], H, J[:, j : j + 1])
        N[:, :, j] = np.atleast_2d(num).T
    v = W @ N[0].T
    for m in range(1, nx + 1):
        v[m:] += W[:-m] @ N[m].T
    Z = scipy.signal.lfilter([1.0], a, v, axis=0)
    if np.any(x0):
        # Free response H F^k x0 = (H V) diag(lam^k) (V^-1 x0).
        # For a stable F it dies out: only compute it until |lam|^k < 1e-18.
        c = np.linalg.solve(V, x0.astype(complex))
        rho = float(np.max(np.abs(lam)))
        m = n if rho >= 1.0 or rho == 0.0 else min(n, int(np.ceil(-41.4 / np.log(rho))) + 1)
        if rho == 0.0:
            m = min(n, nx + 1)
        powers = lam[None, :] ** np.arange(m)[:, None]
        Z[:m] = Z[:m] + ((powers * c[None, :]) @ (H @ V).T).real
    return np.asarray(Z, dtype=float)


def _stack(W: NDArray[np.float64] | tuple[NDArray[np.float64], ...]) -> NDArray[np.float64]:
    return np.hstack(W) if isinstance(W, tuple) else W


def _blocks(F: NDArray[np.float64]) -> list[NDArray[np.intp]]:
    """Index sets of the decoupled diagonal blocks of ``F`` (connected components)."""
    import scipy.sparse
    import scipy.sparse.csgraph

    coupled = scipy.sparse.csr_matrix((F != 0) | (F.T != 0))
    n_comp, label = scipy.sparse.csgraph.connected_components(coupled, directed=False)
    return [np.flatnonzero(label == c) for c in range(n_comp)]


def lti_response(
    F: NDArray[np.float64],
    G: NDArray[np.float64],
    H: NDArray[np.float64],
    J: NDArray[np.float64],
    W: NDArray[np.float64] | tuple[NDArray[np.float64], ...],
    x0: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Return the outputs ``z[0..n-1]`` of the system in the module docstring.

    A block-diagonal ``F`` (an observer bank) is split into its decoupled
    blocks, each run separately: a common denominator of the whole bank
    would repeat its poles and lose accuracy, and would exceed the order
    limit of the polynomial path.

    Parameters
    ----------
    F, G, H, J : ndarray
        Shapes ``(nx, nx)``, ``(nx, nw)``, ``(nz, nx)``, ``(nz, nw)``.
    W : ndarray of shape (n, nw), or a tuple of column blocks
        Inputs, one row per sample; ``(U, Y)`` avoids stacking them.
    x0 : ndarray of shape (nx,)
        Initial state.

    Returns
    -------
    ndarray of shape (n, nz)
    """
    if F.shape[0] == 0:
        return np.asarray(_stack(W) @ J.T, dtype=float)
    # Distinct real modes with well-conditioned eigenvectors (most observers and
    # banks of them): the modal path handles the whole system in one pass.
    lam, V = np.linalg.eig(F)
    if (
        F.shape[0] <= 4 * _MAX_ORDER
        and np.all(np.abs(lam.imag) <= 1e-12 * np.maximum(1.0, np.abs(lam.real)))
        and np.linalg.cond(V) < _COND_MAX
    ):
        return _modal_response(lam.real, V.real, G, H, J, W, x0)
    W = _stack(W)
    blocks = _blocks(F)
    if len(blocks) == 1:
        return _block_response(F, G, H, J, W, x0)
    Z = W @ J.T
    zero_j = np.zeros_like(J)
    for idx in blocks:
        Z += _block_response(F[np.ix_(idx, idx)], G[idx], H[:, idx], zero_j, W, x0[idx])
    return np.asarray(Z, dtype=float)


# ------------------------------------------------------------------ streaming
#: Entries before the filter state in a :func:`pack_stream` buffer:
#: ``[n_states, n_inputs, n_outputs, n_residuals, started]``.
STREAM_HEADER = 5

_STEP: Any = None
#: The step of :func:`stream_step` for any 1-D float64 ``u`` and ``y`` (writeable or
#: not, any stride), without type dispatch: call it only with such arrays.
STEP_ANY: Any = None


def pack_stream(
    F: NDArray[np.float64],
    G: NDArray[np.float64],
    H: NDArray[np.float64],
    J: NDArray[np.float64],
    F_miss: NDArray[np.float64],
    G_miss: NDArray[np.float64],
    n_inputs: int,
) -> NDArray[np.float64]:
    """Return the buffer :func:`stream_step` runs on, not started (state zero).

    Layout: the header (:data:`STREAM_HEADER` entries), the state ``xi``
    ``(nx,)``, the residual ``r`` ``(nz,)``, a scratch state ``(nx,)``, then
    ``F, G, H, J, F_miss, G_miss`` row by row.

    Parameters
    ----------
    F, G, H, J : ndarray
        Shapes ``(nx, nx)``, ``(nx, nu + ny)``, ``(nz, nx)``, ``(nz, nu + ny)``.
    F_miss, G_miss : ndarray
        Shapes ``(nx, nx)`` and ``(nx, nu)``: the step of a lost sample.
    n_inputs : int
        ``nu``, the number of known inputs (the first columns of ``G`` and ``J``).

    Returns
    -------
    ndarray of shape (n_buffer,)
        The packed buffer (float64, C-contiguous).
    """
    nx, nz = F.shape[0], H.shape[0]
    ny = G.shape[1] - n_inputs
    head = np.array([nx, n_inputs, ny, nz, 0.0])
    parts = [head, np.zeros(nx), np.zeros(nz), np.zeros(nx)]
    parts += [np.ascontiguousarray(a, dtype=float).ravel() for a in (F, G, H, J, F_miss, G_miss)]
    return np.concatenate(parts)


def stream_step() -> Any:
    """Return the compiled step on a :func:`pack_stream` buffer (numba, compiled once).

    ``step(buf, u, y) -> int`` takes float64 vectors ``u`` and ``y`` of any
    stride, both writeable or both read-only (any other argument type raises
    ``TypeError``, which costs tens of microseconds; :data:`STEP_ANY` is the
    same step for any mix, without the type check) and returns

    * ``0``: a step with ``y``: ``r = H xi + J w``, ``xi <- F xi + G w``, ``w = [u; y]``;
    * ``1``: a lost sample (a NaN or inf in ``y``): ``r`` = NaN,
      ``xi <- F_miss xi + G_miss u``;
    * ``-1``: a NaN or inf in ``u``; ``-2``: ``u`` or ``y`` of another length;
      ``-3``: the buffer is not started.  Nothing changes for these.

    Each matrix-vector product is a plain sum over the columns, in order
    (the result may differ from NumPy's ``@`` in the last bits); ``r`` is
    left in the buffer after the state.
    """
    global _STEP
    if _STEP is None:
        import numba

        vec = numba.types.Array(numba.float64, 1, "C")
        any_ = numba.types.Array(numba.float64, 1, "A")
        ro = numba.types.Array(numba.float64, 1, "A", readonly=True)
        sigs = [numba.int64(vec, any_, any_), numba.int64(vec, ro, ro)]

        @numba.njit(sigs, cache=True)
        def step(buf, u, y):  # type: ignore[no-untyped-def]
            nx = int(buf[0])
            nu = int(buf[1])
            ny = int(buf[2])
            nz = int(buf[3])
            if u.shape[0] != nu or y.shape[0] != ny:
                return -2
            if buf[4] == 0.0:
                return -3
            for k in range(nu):
                if u[k] - u[k] != 0.0:  # NaN or +-inf
                    return -1
            nw = nu + ny
            o_x = 5
            o_r = o_x + nx
            o_n = o_r + nz
            o_f = o_n + nx
            o_g = o_f + nx * nx
            o_h = o_g + nx * nw
            o_j = o_h + nz * nx
            o_fm = o_j + nz * nw
            o_gm = o_fm + nx * nx
            lost = False
            for k in range(ny):
                if y[k] - y[k] != 0.0:
                    lost = True
            if lost:
                for i in range(nx):
                    a = 0.0
                    for k in range(nx):
                        a += buf[o_fm + i * nx + k] * buf[o_x + k]
                    b = 0.0
                    for k in range(nu):
                        b += buf[o_gm + i * nu + k] * u[k]
                    buf[o_n + i] = a + b
                for i in range(nz):
                    buf[o_r + i] = np.nan
                code = 1
            else:
                for i in range(nz):
                    a = 0.0
                    for k in range(nx):
                        a += buf[o_h + i * nx + k] * buf[o_x + k]
                    b = 0.0
                    for k in range(nu):
                        b += buf[o_j + i * nw + k] * u[k]
                    for k in range(ny):
                        b += buf[o_j + i * nw + nu + k] * y[k]
                    buf[o_r + i] = a + b
                for i in range(nx):
                    a = 0.0
                    for k in range(nx):
                        a += buf[o_f + i * nx + k] * buf[o_x + k]
                    b = 0.0
                    for k in range(nu):
                        b += buf[o_g + i * nw + k] * u[k]
                    for k in range(ny):
                        b += buf[o_g + i * nw + nu + k] * y[k]
                    buf[o_n + i] = a + b
                code = 0
            for i in range(nx):
                buf[o_x + i] = buf[o_n + i]
            return code

        global STEP_ANY
        STEP_ANY = _entry_point(step, sigs[1].args)
        _STEP = step
    return _STEP


def _entry_point(dispatcher: Any, args: tuple[Any, ...]) -> Any:
    """Return the compiled function of one signature, called without type dispatch.

    It skips the dispatcher's type matching (about a third of the cost of a
    call) and so checks nothing: its caller must pass exactly the types of
    ``args`` (for an array: an ``np.ndarray`` of that dtype and ``ndim``).
    Falls back to the dispatcher itself if numba keeps no such entry.
    """
    try:
        return dispatcher.overloads[args].entry_point
    except (AttributeError, KeyError):  # pragma: no cover - another numba layout
        return dispatcher
