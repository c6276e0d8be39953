"""Online diagnosis: generators and detectors one sample at a time, isolated from alarms.

:class:`OnlineDiagnoser` chains fitted linear residual generators and detectors,
compiles the whole chain into one fused kernel (:class:`_FusedChain`) and
isolates each sample's alarm pattern against a signature matrix.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fdi.decision.cusum import CUSUM
from fdi.exceptions import ParameterError, ShapeError
from fdi.isolation import UNKNOWN_CLASS, SignatureMatrix, isolate_class
from fdi.residuals.base import LinearResidualGenerator

__all__ = ["OnlineDiagnoser"]


class OnlineDiagnoser:
    """Residual generators and detectors one sample at a time, with isolation.

    Parameters
    ----------
    generators : sequence of ResidualGenerator
        Fitted generators; their residuals are concatenated.
    detectors : sequence of Detector
        One fitted detector per generator (on that generator's residuals).
    signature : SignatureMatrix, optional
        One row per generator (its detector's alarm), one column per fault,
        with the faults' classes (:class:`fdi.isolation.SignatureMatrix`);
        the class is isolated with :func:`fdi.isolation.isolate_class`
        (nearest column; -1 for a tie between classes or no signature).
    fused : bool, optional
        Use the compiled single-step kernel (numba) when every generator is
        linear and every detector a fixed-scale CUSUM; ``None`` (default)
        uses it whenever possible, ``False`` never (the generic path, one
        Python call per generator and detector).

    Attributes
    ----------
    alarm_ : bool
        Any detector alarming at the last step.
    fault_class_ : int
        0 when no alarm, else the isolated class (or -1).
    onset_ : int or None
        Sample index of the first alarm since the last reset.

    Notes
    -----
    Input rules of :meth:`update`, the same on the fused and the generic
    path, and the same as the batch path (``residuals`` of the generators,
    then the detectors' ``decision_function``):

    * ``u`` holds the ``n_inputs`` known inputs of the generators' models,
      ``y`` the ``n_outputs`` measurements, in the models' order: 1-D arrays
      or sequences of that length (a scalar where the length is 1).  Any
      other shape raises :class:`~fdi.exceptions.ShapeError` naming ``u`` or
      ``y``.
    * A non-finite entry of ``y`` (NaN or +-inf) is a lost sample: every
      generator predicts over it without correcting, and every detector
      statistic, the alarm pattern and the decision hold.  This is the rule
      of the generators' ``update`` and of a batch ``residuals`` over
      samples with non-finite ``Y``.
    * ``u`` is commanded, not measured: a NaN or inf in it raises
      :class:`~fdi.exceptions.ParameterError` naming ``u`` (the batch
      ``residuals`` refuses a non-finite ``U`` too), before any state
      changes, so the diagnoser goes on as if the sample had not been
      offered.
    """

    def __init__(
        self,
        generators: Sequence[Any],
        detectors: Sequence[Any],
        *,
        signature: SignatureMatrix | None = None,
        fused: bool | None = None,
    ) -> None:
        if len(generators) != len(detectors) or not generators:
            raise ParameterError(
                f"need one detector per generator; found {len(generators)} generators and "
                f"{len(detectors)} detectors"
            )
        self.generators = list(generators)
        self.detectors = list(detectors)
        if signature is not None:
            if not isinstance(signature, SignatureMatrix):
                raise TypeError(
                    f"signature must be a SignatureMatrix; found {type(signature).__name__}"
                )
            if signature.shape[0] != len(generators):
                raise ShapeError(
                    f"signature must have {len(generators)} rows (one per generator); found "
                    f"{signature.shape}"
                )
        self.signature = signature
        self._isolated: dict[bytes, int] = {}
        self._fused = (
            None if fused is False else _FusedChain.build(self.generators, self.detectors)
        )
        if fused is True and self._fused is None:
            raise ParameterError(
                "fused=True needs linear residual generators and CUSUM detectors with "
                "scale='fit' or 'none' (and numba); found another combination"
            )
        model = getattr(self.generators[0], "model_", None)
        self._sizes: tuple[int, int] | None = (
            None if model is None else (len(model.inputs), len(model.outputs))
        )
        self.reset()

    def reset(self) -> OnlineDiagnoser:
        """Clear every generator's and detector's state."""
        for g in self.generators:
            g.reset()
        for d in self.detectors:
            d.reset()
        if self._fused is not None:
            self._fused.reset()
        self.k_ = 0
        self.alarm_ = False
        self.fault_class_ = 0
        self.onset_: int | None = None
        self.pattern_ = np.zeros(len(self.generators), dtype=bool)
        return self

    def cusum_statistics(self) -> NDArray[np.float64] | None:
        r"""Return the CUSUM statistics after the last step, or None if a detector is no CUSUM.

        Every :math:`g^+` and :math:`g^-` of every residual channel of every
        detector, in an order fixed for the diagnoser (a view: copy it to
        keep it).  The sample at which an entry was last 0 is the CUSUM
        estimate of the change time (Page 1954; Basseville & Nikiforov,
        *Detection of Abrupt Changes*, 1993, sec. 2.2.2), as
        :attr:`~fdi.decision.CUSUM.statistics_` gives it for one detector.
        """
        if self._fused is not None:  # the hot path: no import, no copy
            return self._fused.g

        parts = []
        for d in self.detectors:
            if type(d) is not CUSUM:
                return None
            parts.append(d.statistics_)
        return np.concatenate(parts)

    def update(self, u: Any, y: Any) -> int:
        """Process one sample; return the current decision (0 healthy, else the class).

        Parameters
        ----------
        u : array_like of shape (n_inputs,)
            Known inputs of the sample, finite.
        y : array_like of shape (n_outputs,)
            Measurements of the sample; a NaN or inf entry marks a lost sample.

        Returns
        -------
        int
            0 when no detector alarms, else the isolated class (-1 when not
            isolated).

        Raises
        ------
        ShapeError
            If ``u`` or ``y`` does not hold one value per model input or output.
        ParameterError
            If ``u`` holds a NaN or inf.
        """
        fused = self._fused
        key: Any = None
        if fused is not None:
            code = fused.update(u, y)  # the alarm pattern's bits (0: no alarm)
            alarm = code > 0
            pattern = fused.pattern
            if fused.bits:
                key = code
        else:
            if self._sizes is not None:
                u = _check_input(u, self._sizes[0])
                y = _sample("y", y, self._sizes[1])
            pattern = self.pattern_
            for i, (g, d) in enumerate(zip(self.generators, self.detectors, strict=True)):
                score = d.update(np.atleast_1d(g.update(u, y)))
                pattern[i] = score > d.threshold_
            alarm = bool(pattern.any())
        self.pattern_ = pattern
        self.k_ += 1
        self.alarm_ = alarm
        if not alarm:
            self.fault_class_ = 0
            return 0
        if self.onset_ is None:
            self.onset_ = self.k_ - 1
        if self.signature is None:
            self.fault_class_ = UNKNOWN_CLASS
        else:
            if key is None:
                key = pattern.tobytes()  # few distinct patterns: isolate each once
            cls = self._isolated.get(key)
            if cls is None:
                cls = self._isolated[key] = int(isolate_class(pattern, self.signature))
            self.fault_class_ = cls
        return self.fault_class_


class _FusedChain:
    """All linear generators + fixed-scale CUSUMs in one compiled step (numba).

    Used by :class:`OnlineDiagnoser` when every generator is a
    :class:`~fdi.residuals.base.LinearResidualGenerator` and every detector a
    :class:`~fdi.decision.CUSUM` with ``scale="fit"`` or ``"none"``.  The
    stacked matrices are compiled into the kernel as constants, and the
    sample, the filter states, the CUSUM statistics and the alarm flags share
    one buffer, so a step is one call with one array argument (the dispatch
    of a compiled function costs about 0.1-0.2 us per array argument); it
    gives the numbers of the generic path (a test checks it).
    """

    def __init__(self, parts: list[dict[str, Any]]) -> None:
        from scipy.linalg import block_diag

        self.parts = parts
        self.nu, self.ny = parts[0]["nu"], parts[0]["ny"]
        nu, ny = self.nu, self.ny
        self._fill_u, self._fill_y = _filler(nu, 0), _filler(ny, nu)
        nr = sum(p["nr"] for p in parts)
        nxi = sum(p["F"].shape[0] for p in parts)
        n_gen = len(parts)
        # One buffer, the kernel's only argument: [u | y | filter states | CUSUM g | flags].
        self.buf = np.zeros(nu + ny + nxi + 2 * nr + n_gen)
        self._u, self._y = self.buf[:nu], self.buf[nu : nu + ny]
        self.xi = self.buf[nu + ny : nu + ny + nxi]
        self.g = self.buf[nu + ny + nxi : nu + ny + nxi + 2 * nr]
        self._flags = self.buf[nu + ny + nxi + 2 * nr :]
        self.pattern = np.zeros(n_gen, dtype=np.bool_)
        self._code = 0  # the code self.pattern was last set from
        #: Whether a step's code is the pattern's bit mask (bit i: generator i alarms),
        #: which then serves as its key; with more generators the code is only > 0.
        self.bits = len(parts) <= _MAX_BITS
        self.started = False
        self._step = _compile_chain(
            F=block_diag(*[p["F"] for p in parts]),
            G=np.vstack([p["G"] for p in parts]),  # every generator sees the same [u; y]
            H=block_diag(*[p["H"] for p in parts]),
            J=np.vstack([p["J"] for p in parts]),
            Fm=block_diag(*[p["Fm"] for p in parts]),
            Gm=np.vstack([p["Gm"] for p in parts]),
            loc=np.concatenate([p["loc"] for p in parts]),
            inv_scale=1.0 / np.concatenate([p["scale"] for p in parts]),
            drift=np.concatenate([np.full(p["nr"], p["drift"]) for p in parts]),
            h=np.array([p["h"] for p in parts]),
            owner=np.concatenate([np.full(p["nr"], i) for i, p in enumerate(parts)]),
            nu=nu,
            ny=ny,
        )

    @classmethod
    def build(cls, generators: Sequence[Any], detectors: Sequence[Any]) -> _FusedChain | None:

        try:
            import numba  # noqa: F401
        except ImportError:  # pragma: no cover - numba is a dependency
            return None
        parts = []
        for g, d in zip(generators, detectors, strict=True):
            if not isinstance(g, LinearResidualGenerator) or type(d) is not CUSUM:
                return None
            if d.scale not in ("fit", "none"):
                return None
            f = g.form_
            nr = f.H.shape[0]
            sc = d.scaler_
            parts.append(
                dict(
                    F=f.F,
                    G=f.G,
                    H=f.H,
                    J=f.J,
                    Fm=f.F_miss,
                    Gm=f.G_miss,
                    nu=len(g.model_.inputs),
                    ny=len(g.model_.outputs),
                    nr=nr,
                    loc=np.zeros(nr) if d.scale == "none" else np.asarray(sc.loc_, dtype=float),
                    scale=np.ones(nr) if d.scale == "none" else np.asarray(sc.scale_, dtype=float),
                    drift=float(d.drift),
                    h=float(d.threshold_),
                    gen=g,
                )
            )
        if len({(p["nu"], p["ny"]) for p in parts}) != 1:
            return None
        return cls(parts)

    def reset(self) -> None:
        self.g[:] = 0.0
        self._flags[:] = 0.0
        self.pattern[:] = False
        self._code = 0
        self.started = False

    def _set_pattern(self, code: int) -> None:
        """Set :attr:`pattern` from the flags of the last step, whose code is ``code``."""
        np.greater(self._flags, 0.0, out=self.pattern)
        self._code = code

    def update(self, u: Any, y: Any) -> int:
        """Run one step; return the alarm pattern's code (0: no alarm; see ``bits``).

        ``u`` and ``y`` follow the rules of :class:`OnlineDiagnoser`.
        """
        # Fast path: the sample is copied into the buffer (a sequence by unpacking, which
        # raises for a wrong length or a non-number; a float64 vector of the right
        # length by slice assignment) and the kernel returns -1 for a non-finite u
        # before any state changes.  Every refusal goes to the checked path, which
        # converts or raises naming what was wrong.
        if self.started:
            try:
                if type(u) is np.ndarray:
                    if u.shape != self._u.shape or u.dtype != np.float64:
                        return self._checked_update(u, y)
                    self._u[:] = u
                else:
                    self._fill_u(self.buf, u)
                if type(y) is np.ndarray:
                    if y.shape != self._y.shape or y.dtype != np.float64:
                        return self._checked_update(u, y)
                    self._y[:] = y
                else:
                    self._fill_y(self.buf, y)
            except (TypeError, ValueError):
                return self._checked_update(u, y)
            code = self._step(self.buf)
            if code >= 0:
                if code != self._code or not self.bits:
                    self._set_pattern(code)
                return int(code)
        return self._checked_update(u, y)

    def _checked_update(self, u: Any, y: Any) -> int:
        """Run the step with every input rule checked in Python (first sample, odd input)."""
        u = _check_input(u, self.nu)
        y = _sample("y", y, self.ny)
        if not self.started:
            self.xi[:] = np.concatenate([p["gen"].initial_state(u, y) for p in self.parts])
            self.started = True
        self._u[:] = u
        self._y[:] = y
        code = int(self._step(self.buf))
        self._set_pattern(code)
        return code


#: Most generators whose alarm pattern fits the bits of the kernel's int64 result.
_MAX_BITS = 62


def _filler(n: int, offset: int) -> Any:
    """Return ``fill(buf, values)``, which writes ``n`` values into ``buf[offset:]`` by unpacking.

    Unpacking raises ``ValueError`` for another number of values and ``TypeError``
    for a non-iterable; element assignment raises for a non-number.
    """
    i0, i1, i2, i3 = offset, offset + 1, offset + 2, offset + 3

    def fill1(b: NDArray[np.float64], v: Any) -> None:
        (b[i0],) = v

    def fill2(b: NDArray[np.float64], v: Any) -> None:
        b[i0], b[i1] = v

    def fill3(b: NDArray[np.float64], v: Any) -> None:
        b[i0], b[i1], b[i2] = v

    def fill4(b: NDArray[np.float64], v: Any) -> None:
        b[i0], b[i1], b[i2], b[i3] = v

    def fill_n(b: NDArray[np.float64], v: Any) -> None:
        if len(v) != n:
            raise ValueError("wrong length")
        b[offset : offset + n] = v

    return {1: fill1, 2: fill2, 3: fill3, 4: fill4}.get(n, fill_n)


def _sample(name: str, value: Any, n: int) -> NDArray[np.float64]:
    """Return one streaming sample as a float array ``(n,)`` (a scalar counts for n = 1)."""
    what = "inputs" if name == "u" else "outputs"
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(
            f"{name} must hold {n} numbers (one per model {what[:-1]}); found "
            f"{type(value).__name__} {value!r}"
        ) from exc
    if a.shape == (n,):
        return a
    if a.ndim == 0 and n == 1:
        return a.reshape(1)
    found = f"length {a.shape[0]}" if a.ndim == 1 else f"shape {a.shape}"
    raise ShapeError(
        f"Incompatible dimensions of {name}; expected ({n},), one value per model "
        f"{what[:-1]}, but found {found}"
    )


def _check_input(u: Any, n: int) -> NDArray[np.float64]:
    """Return the known inputs of one sample, checked: shape ``(n,)`` and finite."""
    u = _sample("u", u, n)
    if not np.all(np.isfinite(u)):
        raise ParameterError(
            f"u must be finite (the known inputs, commanded, not measured); found {u.tolist()}"
        )
    return u


#: Compiled steps by their constants: diagnosers built on the same fitted chain
#: share one kernel (a compilation takes seconds, a step microseconds).
_KERNELS: OrderedDict[tuple[Any, ...], Any] = OrderedDict()
_KERNELS_KEPT = 32


def _compile_chain(**c: Any) -> Any:
    """Return the fused step, the chain's matrices compiled in as constants (cached)."""
    key = tuple(
        (name, np.shape(v), np.asarray(v).dtype.str, np.asarray(v).tobytes())
        for name, v in sorted(c.items())
    )
    step = _KERNELS.get(key)
    if step is None:
        step = _KERNELS[key] = _build_kernel(**c)
        if len(_KERNELS) > _KERNELS_KEPT:
            _KERNELS.popitem(last=False)
    else:
        _KERNELS.move_to_end(key)
    return step


def _build_kernel(**c: Any) -> Any:
    """Compile the fused step with the chain's matrices as constants (numba closure)."""
    import numba

    F, G, H, J, Fm, Gm = c["F"], c["G"], c["H"], c["J"], c["Fm"], c["Gm"]
    loc, inv_scale, drift, h = c["loc"], c["inv_scale"], c["drift"], c["h"]
    owner = c["owner"].astype(np.int64)
    nu = int(c["nu"])
    ny_model = int(c["ny"])
    nx, nr = F.shape[0], H.shape[0]
    n_gen = h.shape[0]
    if n_gen <= _MAX_BITS:
        weight = np.array([1 << p for p in range(n_gen)], dtype=np.int64)
    else:
        weight = np.ones(n_gen, dtype=np.int64)

    vec = numba.types.Array(numba.float64, 1, "C")
    o_x = nu + ny_model
    o_g = o_x + nx
    o_p = o_g + 2 * nr

    @numba.njit(numba.int64(vec), cache=False)
    def step(buf):  # type: ignore[no-untyped-def]
        # buf = [u | y | filter states | CUSUM g+/g- | alarm flags (1.0 = alarm)].
        # Returns the pattern's code (bit p: generator p alarms; 0: no alarm); nothing
        # changes for -1 (a non-finite known input).
        u = buf[:nu]
        y = buf[nu:o_x]
        xi = buf[o_x:o_g]
        g = buf[o_g:o_p]
        pattern = buf[o_p:]
        for k in range(nu):
            if u[k] - u[k] != 0.0:  # NaN or +-inf
                return -1
        ny = y.shape[0]
        for j in range(ny):
            if y[j] - y[j] != 0.0:  # NaN or +-inf: lost sample, predict only, statistics hold
                new = np.empty(nx)
                for i in range(nx):
                    s = 0.0
                    for k in range(nx):
                        s += Fm[i, k] * xi[k]
                    for k in range(nu):
                        s += Gm[i, k] * u[k]
                    new[i] = s
                xi[:] = new
                code = 0
                for p in range(n_gen):
                    if pattern[p] > 0.0:
                        code += weight[p]
                return code
        r = np.empty(nr)
        for i in range(nr):
            s = 0.0
            for k in range(nx):
                s += H[i, k] * xi[k]
            for k in range(nu):
                s += J[i, k] * u[k]
            for k in range(ny):
                s += J[i, nu + k] * y[k]
            r[i] = s
        new = np.empty(nx)
        for i in range(nx):
            s = 0.0
            for k in range(nx):
                s += F[i, k] * xi[k]
            for k in range(nu):
                s += G[i, k] * u[k]
            for k in range(ny):
                s += G[i, nu + k] * y[k]
            new[i] = s
        xi[:] = new
        for p in range(n_gen):
            pattern[p] = 0.0
        for i in range(nr):
            z = (r[i] - loc[i]) * inv_scale[i]
            gp = g[2 * i] + z - drift[i]
            gm = g[2 * i + 1] - z - drift[i]
            g[2 * i] = gp if gp > 0.0 else 0.0
            g[2 * i + 1] = gm if gm > 0.0 else 0.0
            o = owner[i]
            if g[2 * i] > h[o] or g[2 * i + 1] > h[o]:
                pattern[o] = 1.0
        code = 0
        for p in range(n_gen):
            if pattern[p] > 0.0:
                code += weight[p]
        return code

    return step
