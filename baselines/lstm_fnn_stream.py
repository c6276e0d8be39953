"""Exact streaming inference of the LSTM-FNN classifier, one sample at a time.

:func:`_stream_step_py` runs one step of a fitted
:class:`baselines.lstm_fnn.LSTMFNN` on a new sample: the causal hold of
missing samples, the standardisation, the running block mean of the front
end, the LSTM cells of every layer, the running (online-softmax) attention
pool, the running window statistics, the head and the softmax, all in place
on preallocated float32 arrays.  :data:`_stream_step_nb` is the same
function compiled by numba (``None`` where numba does not import);
:class:`_NumpyStream` is the vectorised numpy fallback engine.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.lstm_fnn_network import _STATS_EPS

try:  # numba is a dependency; the numpy path is the documented fallback
    import numba

    _HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    _HAVE_NUMBA = False

#: dtype of the streaming kernels (the trained weights are float32).
_STREAM_DTYPE = np.float32


# --------------------------------------------------------------------------- streaming kernels
def _stream_step_py(
    v: NDArray[Any],
    idx: NDArray[Any],
    norm: NDArray[Any],
    ints: NDArray[Any],
    st64: NDArray[Any],
    x: NDArray[Any],
    W0: NDArray[Any],
    Wr: NDArray[Any],
    U: NDArray[Any],
    b: NDArray[Any],
    hc: NDArray[Any],
    gates: NDArray[Any],
    z: NDArray[Any],
    att: NDArray[Any],
    att_state: NDArray[Any],
    acc: NDArray[Any],
    hw: NDArray[Any],
    sizes: NDArray[Any],
    buf: NDArray[Any],
    out: NDArray[Any],
) -> None:
    """One streaming step: front end, LSTM cells of all layers, pooling, head, softmax.

    (In place; arrays are packed so that the call unboxes few arguments.)
    ``v`` is the raw sample, ``idx`` the selected channels, ``norm = (mean,
    1 / scale)``; ``ints = (downsample, use_stats, use_att, samples in the
    current block, samples since the reset)``; the rows of ``st64`` are
    ``last`` (the last valid value of each channel, NaN before the first),
    ``blk`` (the sum of the standardised samples of the current block),
    ``ssum``, ``ssq``, ``sdd`` (the running sums of the samples, their
    squares and the squared first differences, for the window statistics)
    and ``xprev`` (the previous sample); ``x`` receives the standardised
    input.  ``W0 (n_in, 4H)``: first-layer input weights transposed;
    ``Wr (L-1, H, 4H)`` the other layers'; ``U (L, H, 4H)`` recurrent weights
    transposed; ``b (L, 4H)`` summed biases ``b_ih + b_hh``; ``hc = (h, c,
    ht, ct)``, each ``(L, H)``: ``h, c`` the state after the last *complete*
    block.  Every sample runs the cells from ``(h, c)`` on the mean of the
    block so far into ``ht, ct``; the block's last sample commits them, so
    the output always equals the batch network on the prefix (whose last
    block may be partial).  The transposed layout makes the inner loop run
    over contiguous gate rows, so it vectorises without reassociating sums.
    ``att = (v_0..v_{H-1}, a)``, ``att_state = (running max, running
    normaliser)`` and ``acc (H,)`` the running weighted sum of the online
    softmax, committed like ``h``.  Head: ``sizes = (n_0, ..., n_K)``, ``hw``
    the flat concatenation of every layer's ``W^T (n_in, n_out)`` then bias;
    tanh between layers, softmax at the end, result in ``out``.
    """
    mean = norm[0]
    inv_scale = norm[1]
    k_ds = ints[0]
    use_stats = ints[1] != 0
    use_att = ints[2] != 0
    last = st64[0]
    blk = st64[1]
    ssum = st64[2]
    ssq = st64[3]
    sdd = st64[4]
    xprev = st64[5]
    h = hc[0]
    c = hc[1]
    ht = hc[2]
    ct = hc[3]
    if k_ds == 1:  # every sample completes its block: update the state in place
        ht = h
        ct = c
    # input: channel selection, causal hold of missing samples (training mean
    # for a leading gap), standardisation, block sum, running sums
    n_in = idx.shape[0]
    for k in range(n_in):
        val = v[idx[k]]
        if math.isfinite(val):
            last[k] = val
        elif math.isfinite(last[k]):
            val = last[k]
        else:
            val = mean[k]
        x[k] = (val - mean[k]) * inv_scale[k]
    ints[3] += 1
    ints[4] += 1
    for k in range(n_in):
        xk = x[k]
        blk[k] += xk
        if use_stats:
            ssum[k] += xk
            ssq[k] += xk * xk
            if ints[4] > 1:
                dk = xk - xprev[k]
                sdd[k] += dk * dk
            xprev[k] = xk
    inv_n = 1.0 / ints[3]
    commit = ints[3] == k_ds
    n_layers, H = h.shape
    G = 4 * H
    for layer in range(n_layers):
        for j in range(G):
            gates[j] = b[layer, j]
        if layer == 0:
            for k in range(n_in):
                xk = x[k] if k_ds == 1 else x.dtype.type(blk[k] * inv_n)
                for j in range(G):
                    gates[j] += W0[k, j] * xk
        else:
            for k in range(H):
                xk = ht[layer - 1, k]
                for j in range(G):
                    gates[j] += Wr[layer - 1, k, j] * xk
        for k in range(H):
            hk = h[layer, k]
            for j in range(G):
                gates[j] += U[layer, k, j] * hk
        for j in range(H):
            ig = 1.0 / (1.0 + math.exp(-gates[j]))
            fg = 1.0 / (1.0 + math.exp(-gates[H + j]))
            gg = math.tanh(gates[2 * H + j])
            og = 1.0 / (1.0 + math.exp(-gates[3 * H + j]))
            ct[layer, j] = fg * c[layer, j] + ig * gg
            ht[layer, j] = og * math.tanh(ct[layer, j])
    top = n_layers - 1
    if use_att:
        e = att[H]
        for k in range(H):
            e += att[k] * ht[top, k]
        m_old = att_state[0]
        m_new = max(m_old, e)
        shrink = math.exp(m_old - m_new)  # 0 on the first step (m_old = -inf)
        w = math.exp(e - m_new)
        s_new = att_state[1] * shrink + w
        inv = 1.0 / s_new
        for k in range(H):
            a_k = acc[k] * shrink + w * ht[top, k]
            z[k] = a_k * inv
            if commit:
                acc[k] = a_k
        if commit:
            att_state[0] = m_new
            att_state[1] = s_new
    else:
        for k in range(H):
            z[k] = ht[top, k]
    if commit:
        if k_ds > 1:
            for layer in range(n_layers):
                for j in range(H):
                    h[layer, j] = ht[layer, j]
                    c[layer, j] = ct[layer, j]
        for k in range(n_in):
            blk[k] = 0.0
        ints[3] = 0
    # head input: z, then (use_stats) every channel's window mean, standard
    # deviation and rms first difference; ping-pong in buf (2 rows)
    for k in range(H):
        buf[0, k] = z[k]
    if use_stats:
        inv_t = 1.0 / ints[4]
        for k in range(n_in):
            mu = ssum[k] * inv_t
            var = max(ssq[k] * inv_t - mu * mu, 0.0)
            buf[0, H + k] = mu
            buf[0, H + n_in + k] = math.sqrt(var + _STATS_EPS)
            buf[0, H + 2 * n_in + k] = math.sqrt(sdd[k] * inv_t + _STATS_EPS)
    n_dense = sizes.shape[0] - 1
    off = 0
    src = 0
    for layer in range(n_dense):
        n_i = sizes[layer]
        n_o = sizes[layer + 1]
        dst = 1 - src
        for j in range(n_o):
            buf[dst, j] = hw[off + n_i * n_o + j]
        for k in range(n_i):
            vk = buf[src, k]
            base = off + k * n_o
            for j in range(n_o):
                buf[dst, j] += hw[base + j] * vk
        if layer < n_dense - 1:
            for j in range(n_o):
                buf[dst, j] = math.tanh(buf[dst, j])
        off += n_i * n_o + n_o
        src = dst
    n_out = sizes[n_dense]
    mx = buf[src, 0]
    for j in range(1, n_out):
        mx = max(mx, buf[src, j])
    tot = 0.0
    for j in range(n_out):
        out[j] = math.exp(buf[src, j] - mx)
        tot += out[j]
    for j in range(n_out):
        out[j] = out[j] / tot


_stream_step_nb = (
    numba.njit(cache=True, nogil=True, boundscheck=False)(_stream_step_py) if _HAVE_NUMBA else None
)


def _sigmoid(a: NDArray[Any]) -> NDArray[Any]:
    return 1.0 / (1.0 + np.exp(-a))


class _NumpyStream:
    """Vectorised numpy version of :func:`_stream_step_py` (the fallback engine)."""

    def __init__(self, p: dict[str, Any]) -> None:
        self.p = p

    def step(self, x: NDArray[Any], s: dict[str, Any]) -> None:
        p = self.p
        h, c = s["hc"][0], s["hc"][1]
        n_layers, H = h.shape
        cnt = s["ints"][3:5]
        _, blk, ssum, ssq, sdd, xprev = s["st64"]
        cnt += 1
        blk += x
        if p["use_stats"]:
            x64 = x.astype(np.float64)
            ssum += x64
            ssq += x64**2
            if cnt[1] > 1:
                sdd += (x64 - xprev) ** 2
            xprev[:] = x64
        commit = int(cnt[0]) == p["k_ds"]
        inp = (blk / cnt[0]).astype(x.dtype)
        hs, cs = [], []
        for layer in range(n_layers):
            W = p["W0"] if layer == 0 else p["Wr"][layer - 1]
            g = p["b"][layer] + inp @ W + h[layer] @ p["U"][layer]
            c_new = _sigmoid(g[H : 2 * H]) * c[layer] + _sigmoid(g[:H]) * np.tanh(g[2 * H : 3 * H])
            inp = _sigmoid(g[3 * H :]) * np.tanh(c_new)
            hs.append(inp)
            cs.append(c_new)
        if p["use_att"]:
            att, st = p["att"], s["att_state"]
            e = float(att[:H] @ inp + att[H])
            m_new = max(float(st[0]), e)
            shrink = math.exp(float(st[0]) - m_new)
            w = math.exp(e - m_new)
            s_new = st[1] * shrink + w
            acc = s["acc"] * shrink + w * inp
            z = acc / s_new
            if commit:
                st[0], st[1] = m_new, s_new
                s["acc"][:] = acc
        else:
            z = inp
        if commit:
            h[:] = np.stack(hs)
            c[:] = np.stack(cs)
            blk[:] = 0.0
            cnt[0] = 0
        if p["use_stats"]:
            mu = ssum / cnt[1]
            sd = np.sqrt(np.maximum(ssq / cnt[1] - mu * mu, 0.0) + _STATS_EPS)
            rd = np.sqrt(sdd / cnt[1] + _STATS_EPS)
            z = np.concatenate([z, mu.astype(z.dtype), sd.astype(z.dtype), rd.astype(z.dtype)])
        for i, (Wt, bias) in enumerate(p["head"]):
            z = z @ Wt + bias
            if i < len(p["head"]) - 1:
                z = np.tanh(z)
        z = np.exp(z - z.max())
        s["out"][:] = z / z.sum()
