"""Torch networks of the LSTM-FNN classifier and the checks of its hyper-parameters.

:class:`_Net` is the model of :class:`baselines.lstm_fnn.LSTMFNN`: the front
end (block means of ``downsample`` samples, the ``window_stats`` of every
channel), the stacked LSTM, optional attention pooling and the ``tanh`` head,
returning logits; :class:`_Exportable` wraps it with the channel selection,
the standardisation and the softmax into the graph that ONNX export traces.
:func:`_double_net` keeps one float64 copy per fitted network for batch
inference.  :func:`_as_int_tuple`, :func:`_check_int` and :func:`_check_float`
validate the integer and float hyper-parameters of the estimator and of its
ONNX runtime.
"""

from __future__ import annotations

import copy
import math
import weakref
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from torch import nn
from torch.nn import functional as F

from fdi.exceptions import ParameterError

#: Double-precision copies of fitted networks for :meth:`LSTMFNN.predict_proba`,
#: keyed by the fitted network (a refit makes a new one; the estimator's own
#: attributes are left as they are).
_DOUBLE_NETS: weakref.WeakKeyDictionary[nn.Module, nn.Module] = weakref.WeakKeyDictionary()


def _double_net(net: nn.Module) -> nn.Module:
    """Return the float64 copy of ``net`` (made once per fitted network)."""
    twin = _DOUBLE_NETS.get(net)
    if twin is None:
        twin = copy.deepcopy(net).double().eval()
        _DOUBLE_NETS[net] = twin
    return twin


#: Added to the variance before the square root of ``window_stats`` (a
#: constant channel, e.g. the open-loop setpoint, has variance 0, where the
#: square root has no derivative).
_STATS_EPS = 1e-6

#: Statistics per channel that ``window_stats`` appends (mean, std, rms of the first difference).
_N_STATS = 3


# --------------------------------------------------------------------------- network
class _Net(nn.Module):
    """Front end + LSTM + optional attention pooling + tanh head; ``forward`` returns logits.

    Front end (:mod:`baselines.lstm_fnn`): ``downsample > 1`` averages non-overlapping
    blocks of that many samples (the last, partial block over the samples it
    has); ``window_stats`` appends every input channel's mean, standard
    deviation and rms first difference over the window to the head's input.
    """

    def __init__(
        self,
        n_in: int,
        hidden: int,
        num_layers: int,
        head: Sequence[int],
        n_classes: int,
        attention: bool,
        downsample: int = 1,
        window_stats: bool = False,
    ) -> None:
        super().__init__()
        self.downsample = int(downsample)
        self.window_stats = bool(window_stats)
        self.stats_eps = _STATS_EPS  # an attribute, so torch.jit.script can read it
        self.lstm = nn.LSTM(n_in, hidden, num_layers=num_layers, batch_first=True)
        self.attention = bool(attention)
        self.attn = nn.Linear(hidden, 1) if attention else None
        layers: list[nn.Module] = []
        prev = hidden + (_N_STATS * n_in if window_stats else 0)
        for width in head:
            layers += [nn.Linear(prev, int(width)), nn.Tanh()]
            prev = int(width)
        layers.append(nn.Linear(prev, n_classes))
        self.head = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        seq = x
        if self.downsample > 1:  # block means; ceil_mode keeps the partial last block
            k = self.downsample
            seq = F.avg_pool1d(x.transpose(1, 2), k, k, ceil_mode=True).transpose(1, 2)
        out, (h_n, _) = self.lstm(seq)  # (B, T', H), (L, B, H)
        if self.attn is not None:
            alpha = torch.softmax(self.attn(out).squeeze(-1), dim=1)  # (B, T')
            z = (alpha.unsqueeze(-1) * out).sum(dim=1)
        else:
            # the final top-layer state; h_n rather than out[:, -1] lets the
            # ONNX graph skip the whole-sequence output (see to_onnx)
            z = h_n[-1]
        if self.window_stats:
            mu = x.mean(dim=1)
            var = (x - mu.unsqueeze(1)).square().mean(dim=1)
            # first difference, 0 at t = 1 (torch.diff has no ONNX export)
            dx = torch.cat([torch.zeros_like(x[:, :1]), x[:, 1:] - x[:, :-1]], dim=1)
            msd = dx.square().mean(dim=1)
            z = torch.cat(
                [z, mu, torch.sqrt(var + self.stats_eps), torch.sqrt(msd + self.stats_eps)], dim=1
            )
        return self.head(z)


class _Exportable(nn.Module):
    """Full inference graph for ONNX: channel selection, standardisation, net, softmax."""

    def __init__(self, net: _Net, idx: list[int], mean: NDArray[Any], scale: NDArray[Any]):
        super().__init__()
        self.net = net
        self.register_buffer("idx", torch.tensor(idx, dtype=torch.long))
        self.register_buffer("mean", torch.from_numpy(np.asarray(mean, dtype=np.float32)))
        self.register_buffer("scale", torch.from_numpy(np.asarray(scale, dtype=np.float32)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        idx, mean, scale = (
            self.get_buffer("idx"),
            self.get_buffer("mean"),
            self.get_buffer("scale"),
        )
        z = (torch.index_select(x, 2, idx) - mean) / scale
        return torch.softmax(self.net(z), dim=-1)


# --------------------------------------------------------------------------- parameter checks
def _as_int_tuple(value: Any, name: str) -> tuple[int, ...]:
    try:
        out = tuple(int(v) for v in value)
    except TypeError as exc:
        raise ParameterError(
            f"{name} must be a sequence of positive ints; found {value!r}"
        ) from exc
    if any(v < 1 for v in out):
        raise ParameterError(f"{name} must be a sequence of positive ints; found {value!r}")
    return out


def _check_int(value: Any, name: str, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ParameterError(f"{name} must be an int >= {low}; found {value!r}")
    return int(value)


def _check_float(value: Any, name: str, low: float, high: float, *, incl_low: bool) -> float:
    ok = isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool)
    if ok:
        v = float(value)
        ok = math.isfinite(v) and (v >= low if incl_low else v > low) and v < high
    if not ok:
        bracket = "[" if incl_low else "("
        raise ParameterError(
            f"{name} must be a number in {bracket}{low}, {high}); found {value!r}"
        )
    return float(value)
