# Over 700 lines: SignatureMatrix (design, analysis) and the isolation rules that read it.
r"""Fault signature matrices and structured-residual isolation.

A **fault signature matrix** :math:`S` has one row per residual and one column
per fault; :math:`S_{ij} = 1` when residual :math:`i` reacts to fault
:math:`j` (Gertler 1998, *Fault Detection and Diagnosis in Engineering
Systems*, ch. 7, structured residuals; Blanke et al. 2016, ch. 5).  It comes
from the structure of the model (:meth:`SignatureMatrix.from_structural`,
MSO sets as tests), from the transfer of each fault to each residual of a
linear residual generator (:meth:`SignatureMatrix.from_model`), or from
paired faulty/healthy simulations (:meth:`SignatureMatrix.from_simulation`);
:meth:`SignatureMatrix.agrees_with` compares two of them.

Isolation (:func:`isolate`) compares a binary alarm pattern :math:`a`
(one bit per residual, from a detector) with the columns :math:`s_j` of the
matrix by the Hamming distance

.. math::

    d_j(a) = \sum_i |a_i - S_{ij}|, \qquad \hat{\jmath} = \arg\min_j d_j(a)

(an exact match has :math:`d = 0`).  Rules: a pattern without any alarm gives
:data:`NO_ALARM`; only the columns of detectable faults (at least one 1)
compete; a tie for the minimum, or a minimum above ``max_distance``, gives
:data:`UNKNOWN` (the isolator does not guess between faults the pattern
cannot tell apart).  :func:`isolate_class` maps the winner to the project's
fault classes (:data:`fdi.faults.FAULT_CLASSES`) and resolves a tie when all
tied faults belong to the same class.

Isolability (:func:`isolability_report`, single faults): fault :math:`f_i`
is *isolable from* :math:`f_j` when some residual is sensitive to
:math:`f_i` and not to :math:`f_j`, i.e. some row has :math:`S_{ri} = 1` and
:math:`S_{rj} = 0`.  This is the "no exoneration" notion of the Fault
Diagnosis Toolbox; column matching (:func:`isolate`) can also tell apart two
faults whose columns merely differ.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import control
import numpy as np
from numpy.typing import NDArray

from fdi._validation import check_choice, check_in_range, check_nonnegative, check_positive
from fdi.exceptions import ParameterError, ShapeError
from fdi.faults import CLASS_NAMES, FAULT_CLASSES
from fdi.residuals.base import LinearForm, LinearResidualGenerator
from fdi.structural import StructuralModel

__all__ = [
    "NO_ALARM",
    "UNKNOWN",
    "UNKNOWN_CLASS",
    "IsolabilityReport",
    "Isolator",
    "SignatureMatrix",
    "isolability_report",
    "isolate",
    "isolate_class",
    "isolate_covering",
]

#: Result of :func:`isolate` for a pattern without any alarm.
NO_ALARM = -1
#: Result of :func:`isolate` for an ambiguous pattern (tie, or too far from every column).
UNKNOWN = -2
#: Result of :func:`isolate_class` when the tied faults belong to different classes.
UNKNOWN_CLASS = -1

_METHODS = ("dc", "hinf")
_STATISTICS = ("peak", "final")


def _names(what: str, names: Sequence[str] | None, n: int, prefix: str) -> tuple[str, ...]:
    if names is None:
        return tuple(f"{prefix}{k + 1}" for k in range(n))
    if isinstance(names, str):
        raise TypeError(f"{what} must be a sequence of names; found the string {names!r}")
    out = tuple(names)
    if len(out) != n:
        raise ShapeError(f"Incompatible length of {what}; expected {n} names but found {len(out)}")
    for name in out:
        if not isinstance(name, str) or not name:
            raise TypeError(f"{what} must hold non-empty strings; found {name!r}")
    if len(set(out)) != n:
        dup = sorted({x for x in out if out.count(x) > 1})
        raise ParameterError(f"{what} must be unique; found duplicates {', '.join(dup)}")
    return out


def _class_of(fault: str, value: Any) -> int:
    if isinstance(value, str):
        if value not in FAULT_CLASSES or value == "healthy":
            raise ParameterError(
                f"Unknown fault class {value!r} for fault {fault!r}; expected one of "
                f"{', '.join(CLASS_NAMES[1:])} or their numbers 1-{len(CLASS_NAMES) - 1}"
            )
        return FAULT_CLASSES[value]
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise TypeError(
            f"The class of fault {fault!r} must be an int or a class name; found "
            f"{type(value).__name__} {value!r}"
        )
    if not 1 <= int(value) < len(CLASS_NAMES):
        raise ParameterError(
            f"The class of fault {fault!r} must lie in 1-{len(CLASS_NAMES) - 1} "
            f"({', '.join(CLASS_NAMES[1:])}); found {int(value)}"
        )
    return int(value)


class SignatureMatrix:
    """Binary fault signature matrix: residuals x faults.

    Parameters
    ----------
    matrix : array_like of shape (n_residuals, n_faults)
        Entries 0/1 (or bool): 1 when the residual reacts to the fault.
    residuals : sequence of str, optional
        Residual (row) names; default ``r1, r2, ...``.
    faults : sequence of str, optional
        Fault (column) names; default ``f1, f2, ...``.
    classes : mapping of str to int or str, optional
        Fault name -> fault class (an int 1-5 of
        :data:`fdi.faults.FAULT_CLASSES`, or its name, e.g. ``"sensor"``);
        needed by :func:`isolate_class`.  Must cover every fault.
    gains : array_like of shape (n_residuals, n_faults), optional
        The numbers the entries were decided from (signed DC gains, H-infinity
        norms, simulated reactions), kept for inspection.

    Attributes
    ----------
    matrix : ndarray of int, shape (n_residuals, n_faults)
    residuals, faults : tuple of str
    classes : dict of str to int or None
    gains : ndarray of float or None
    """

    def __init__(
        self,
        matrix: Any,
        residuals: Sequence[str] | None = None,
        faults: Sequence[str] | None = None,
        *,
        classes: Mapping[str, int | str] | None = None,
        gains: Any = None,
    ) -> None:
        arr = np.asarray(matrix)
        if arr.ndim != 2:
            raise ShapeError(
                f"Incompatible dimensions of matrix; expected (n_residuals, n_faults) but found "
                f"{arr.shape}"
            )
        if arr.shape[0] == 0 or arr.shape[1] == 0:
            raise ShapeError(
                f"matrix must have at least one residual and one fault; found shape {arr.shape}"
            )
        if arr.dtype.kind not in "biuf" or not np.all((arr == 0) | (arr == 1)):
            raise ParameterError("matrix entries must be 0 or 1; found other values")
        self.matrix: NDArray[np.int_] = arr.astype(int)
        nr, nf = self.matrix.shape
        self.residuals: tuple[str, ...] = _names("residuals", residuals, nr, "r")
        self.faults: tuple[str, ...] = _names("faults", faults, nf, "f")
        self.classes: dict[str, int] | None = None
        if classes is not None:
            if not isinstance(classes, Mapping):
                raise TypeError(
                    f"classes must be a mapping of fault name to class; found "
                    f"{type(classes).__name__}"
                )
            extra = [f for f in classes if f not in self.faults]
            if extra:
                raise ParameterError(
                    f"classes names unknown faults {', '.join(map(str, extra))}; expected "
                    f"names among {', '.join(self.faults)}"
                )
            missing = [f for f in self.faults if f not in classes]
            if missing:
                raise ParameterError(
                    f"classes must give a class to every fault; missing {', '.join(missing)}"
                )
            self.classes = {f: _class_of(f, classes[f]) for f in self.faults}
        self.gains: NDArray[np.float64] | None = None
        if gains is not None:
            g = np.asarray(gains, dtype=float)
            if g.shape != self.matrix.shape:
                raise ShapeError(
                    f"Incompatible dimensions of gains; expected {self.matrix.shape} but found "
                    f"{g.shape}"
                )
            self.gains = g

    # ------------------------------------------------------------ basics
    @property
    def shape(self) -> tuple[int, int]:
        """``(n_residuals, n_faults)``."""
        return (len(self.residuals), len(self.faults))

    def __repr__(self) -> str:
        return (
            f"SignatureMatrix({len(self.residuals)} residuals x {len(self.faults)} faults: "
            f"{', '.join(self.faults)})"
        )

    def column(self, fault: str) -> NDArray[np.int_]:
        """Return the signature (column) of one fault, shape ``(n_residuals,)``."""
        if fault not in self.faults:
            raise ParameterError(
                f"Unknown fault {fault!r}; expected one of {', '.join(self.faults)}"
            )
        return self.matrix[:, self.faults.index(fault)].copy()

    def detectable(self) -> NDArray[np.bool_]:
        """Whether each fault makes at least one residual react, shape ``(n_faults,)``."""
        return np.asarray(self.matrix.any(axis=0), dtype=bool)

    def isolability(self) -> NDArray[np.bool_]:
        """Single-fault isolability: ``[i, j]`` True when fault i is isolable from fault j.

        Fault i is isolable from fault j when some residual reacts to i and not
        to j (module docstring); the diagonal is False.

        Returns
        -------
        ndarray of bool, shape (n_faults, n_faults)
        """
        S = self.matrix.astype(bool)
        out = (S[:, :, None] & ~S[:, None, :]).any(axis=0)
        np.fill_diagonal(out, False)
        return np.asarray(out, dtype=bool)

    def class_array(self) -> NDArray[np.int_]:
        """Fault class of each column, shape ``(n_faults,)``; requires ``classes``."""
        if self.classes is None:
            raise ParameterError(
                "This signature matrix has no fault classes; build it with classes={fault: class}"
            )
        return np.array([self.classes[f] for f in self.faults], dtype=int)

    def labels(self, indices: Any) -> NDArray[np.str_]:
        """Fault names of :func:`isolate` results (``"none"`` and ``"unknown"`` for the flags).

        Parameters
        ----------
        indices : int or array_like of int
            Results of :func:`isolate`.

        Returns
        -------
        ndarray of str, the shape of ``indices``
        """
        idx = np.asarray(indices)
        if idx.dtype.kind not in "iu":
            raise TypeError(f"indices must be integers; found dtype {idx.dtype}")
        bad = (idx < UNKNOWN) | (idx >= len(self.faults))
        if np.any(bad):
            raise ParameterError(
                f"indices must be fault columns 0-{len(self.faults) - 1}, NO_ALARM ({NO_ALARM}) "
                f"or UNKNOWN ({UNKNOWN}); found {idx[bad].ravel()[0]}"
            )
        table = np.array([*self.faults, "unknown", "none"])
        # -1 -> "none" (last), -2 -> "unknown" (second to last) by negative indexing.
        return np.asarray(table[idx], dtype=str)

    # ------------------------------------------------------------ comparison
    def _aligned(self, other: SignatureMatrix) -> NDArray[np.int_]:
        if not isinstance(other, SignatureMatrix):
            raise TypeError(f"other must be a SignatureMatrix; found {type(other).__name__}")
        if set(other.faults) != set(self.faults):
            raise ParameterError(
                f"Cannot compare signature matrices of different faults; expected "
                f"{', '.join(self.faults)} but found {', '.join(other.faults)}"
            )
        if set(other.residuals) != set(self.residuals):
            raise ParameterError(
                f"Cannot compare signature matrices of different residuals; expected "
                f"{', '.join(self.residuals)} but found {', '.join(other.residuals)}"
            )
        rows = [other.residuals.index(r) for r in self.residuals]
        cols = [other.faults.index(f) for f in self.faults]
        return other.matrix[np.ix_(rows, cols)]

    def differences(self, other: SignatureMatrix) -> list[tuple[str, str, int, int]]:
        """Entries where two matrices of the same residuals and faults disagree.

        Rows and columns are matched by name, not position.

        Returns
        -------
        list of (residual, fault, this entry, other entry)
        """
        theirs = self._aligned(other)
        rows, cols = np.nonzero(self.matrix != theirs)
        return [
            (self.residuals[i], self.faults[j], int(self.matrix[i, j]), int(theirs[i, j]))
            for i, j in zip(rows.tolist(), cols.tolist(), strict=True)
        ]

    def agrees_with(self, other: SignatureMatrix) -> bool:
        """Return True when both matrices have the same 0/1 entries (matched by name)."""
        return not self.differences(other)

    def to_markdown(self) -> str:
        """Return the matrix as a Markdown table (with a class row when classes are known)."""
        head = "| residual | " + " | ".join(self.faults) + " |"
        sep = "|---|" + "---|" * len(self.faults)
        lines = [head, sep]
        lines += [
            f"| {r} | " + " | ".join(str(v) for v in row) + " |"
            for r, row in zip(self.residuals, self.matrix.tolist(), strict=True)
        ]
        if self.classes is not None:
            lines.append(
                "| *class* | "
                + " | ".join(CLASS_NAMES[self.classes[f]] for f in self.faults)
                + " |"
            )
        return "\n".join(lines)

    # ------------------------------------------------------------ constructors
    @classmethod
    def from_structural(
        cls, model: Any, *, classes: Mapping[str, int | str] | None = None
    ) -> SignatureMatrix:
        """Signature of the MSO sets of a structural model, one test per MSO set.

        Parameters
        ----------
        model : fdi.structural.StructuralModel
            Rows are its :meth:`~fdi.structural.StructuralModel.mso_sets`, named
            ``MSO1, MSO2, ...`` in that order.
        classes : mapping, optional
            Fault classes (see the class docstring).
        """
        if not isinstance(model, StructuralModel):
            raise TypeError(f"model must be a StructuralModel; found {type(model).__name__}")
        if not model.faults:
            raise ParameterError("model has no faults; expected faults={fault: equation}")
        S = model.fault_signature()
        if S.shape[0] == 0:
            raise ParameterError(
                "model has no MSO set (structural redundancy 0): no residual can be built"
            )
        names = [f"MSO{k + 1}" for k in range(S.shape[0])]
        return cls(S, names, model.faults, classes=classes)

    @classmethod
    def from_model(
        cls,
        source: Any,
        fault_directions: Mapping[str, Any],
        *,
        method: str = "dc",
        rtol: float = 1e-8,
        n_freq: int = 512,
        residuals: Sequence[str] | None = None,
        classes: Mapping[str, int | str] | None = None,
    ) -> SignatureMatrix:
        r"""Signature of a linear residual generator, from the transfer of each fault.

        The generator is the LTI filter of :class:`~fdi.residuals.base.LinearForm`,
        :math:`\xi^+ = F \xi + G w,\ r = H \xi + J w` with :math:`w = [u; y]`.  A
        fault :math:`f_j` that enters :math:`w` along the direction
        :math:`d_j` (:math:`w = w_{consistent} + d_j f_j`) reaches the
        residuals through

        .. math::

            T_j(z) = H (zI - F)^{-1} G d_j + J d_j

        computed with python-control on ``control.ss(F, G @ d, H, J @ d, dt)``.
        The gain of residual :math:`i` is the DC gain :math:`T_{ij}(1)`
        (signed; ``method="dc"``) or the H-infinity norm
        :math:`\max_\theta |T_{ij}(e^{j\theta})|` (``method="hinf"``, evaluated
        on ``n_freq`` log-spaced frequencies plus 0 and Nyquist: a lower bound
        that misses at most a peak narrower than the grid).  The entry is 1
        when the gain exceeds ``rtol`` times the reference
        :math:`\max_k |T^w_{ik}| \cdot \|d_j\|_\infty`, the largest gain of the
        residual from any single column of :math:`w` times the size of the
        direction: structural zeros of the design come out at rounding level
        (:math:`\sim 10^{-16}`) of that reference.

        Only faults that enter through :math:`w` are covered: additive sensor
        faults on outputs and additive faults on the recorded actuator command.
        A fault acting on the plant elsewhere is given as a dynamic direction
        (a discrete ``StateSpace`` from the fault to :math:`w`, e.g. the
        plant's transfer from the fault to :math:`y` stacked under zeros for
        :math:`u`).

        Parameters
        ----------
        source : LinearResidualGenerator or LinearForm
            A fitted linear residual generator (its ``form_``, ``model_`` and
            ``residual_names_`` are used), or a bare :class:`LinearForm`.
        fault_directions : mapping of str to direction
            Fault name -> how it enters :math:`w`:

            * a signal name (fitted generator only): an output name is an
              additive sensor fault, :math:`d = +e_{n_u + j}`; an input name is
              an additive fault on the actuator command, :math:`d = -e_i`
              (the plant receives :math:`u_i + f` while the generator is fed
              the command :math:`u_i`, so :math:`w` lags the consistent value
              by :math:`f`);
            * an int: column ``k`` of :math:`w`, :math:`d = +e_k`;
            * an array of length :math:`n_u + n_y`: the direction itself;
            * a discrete ``control.StateSpace`` with one input and
              :math:`n_u + n_y` outputs: a dynamic direction.
        method : {"dc", "hinf"}
            Which gain decides an entry (see above).
        rtol : float
            Relative tolerance of a nonzero entry (> 0).
        n_freq : int
            Frequencies of the H-infinity grid (>= 16).
        residuals : sequence of str, optional
            Row names; default the generator's ``residual_names_`` or ``r1, ...``.
        classes : mapping, optional
            Fault classes (see the class docstring).

        Returns
        -------
        SignatureMatrix
            With ``gains`` the signed DC gains or the H-infinity norms.
        """
        from sklearn.utils.validation import check_is_fitted

        check_choice("method", method, _METHODS)
        rtol = check_positive("rtol", rtol)
        if isinstance(n_freq, bool) or not isinstance(n_freq, int | np.integer) or n_freq < 16:
            raise ParameterError(f"n_freq must be an int >= 16; found {n_freq!r}")
        inputs: tuple[str, ...] = ()
        outputs: tuple[str, ...] = ()
        dt = 1.0
        dt_given = False
        if isinstance(source, LinearForm):
            form = source
        elif isinstance(source, LinearResidualGenerator):
            check_is_fitted(source, "form_")
            form = source.form_
            inputs, outputs = tuple(source.model_.inputs), tuple(source.model_.outputs)
            dt = float(source.model_.dt)
            dt_given = True
            if residuals is None:
                residuals = getattr(source, "residual_names_", None)
        else:
            raise TypeError(
                f"source must be a fitted LinearResidualGenerator or a LinearForm; found "
                f"{type(source).__name__}"
            )
        if not isinstance(fault_directions, Mapping) or not fault_directions:
            raise ParameterError(
                "fault_directions must be a non-empty mapping of fault name to direction"
            )
        F, G, H, J = form.F, form.G, form.H, form.J
        nr, nw = H.shape[0], G.shape[1]
        if J.shape != (nr, nw):
            raise ShapeError(
                f"Incompatible dimensions of J; expected ({nr}, {nw}) but found {J.shape}"
            )
        rho = float(np.max(np.abs(np.linalg.eigvals(F)))) if F.size else 0.0
        if rho >= 1.0:
            raise ParameterError(
                f"The generator's F must be Schur stable for a DC gain or an H-infinity norm; "
                f"found spectral radius {rho:.6g}"
            )
        # z on the unit circle: theta = 0 (DC) only, or a log grid up to Nyquist.
        if method == "dc":
            z = np.array([1.0 + 0.0j])
        else:
            theta = np.concatenate([[0.0], np.geomspace(1e-4 * np.pi, np.pi, int(n_freq))])
            z = np.exp(1j * theta)

        def gains(sys: Any) -> NDArray[Any]:
            # (n_out, n_in, n_z) frequency response, python-control evaluates the transfer.
            return np.asarray(sys(z, squeeze=False))

        def reduce(resp: NDArray[Any]) -> NDArray[np.float64]:
            if method == "dc":
                return np.asarray(np.real(resp[..., 0]), dtype=float)
            return np.asarray(np.abs(resp).max(axis=-1), dtype=float)

        full = control.ss(F, G, H, J, dt)
        ref = np.abs(reduce(gains(full))).max(axis=1)  # (nr,)

        names = list(fault_directions)
        g = np.empty((nr, len(names)))
        tol = np.empty((nr, len(names)))
        for j, fault in enumerate(names):
            spec = fault_directions[fault]
            if isinstance(spec, control.StateSpace):
                if not spec.isdtime(strict=True):
                    raise ParameterError(
                        f"The direction of fault {fault!r} must be a discrete StateSpace; "
                        f"found a continuous one"
                    )
                if spec.ninputs != 1 or spec.noutputs != nw:
                    raise ShapeError(
                        f"Incompatible dimensions of the direction of fault {fault!r}; expected "
                        f"1 input and {nw} outputs but found {spec.ninputs} and {spec.noutputs}"
                    )
                if dt_given and spec.dt is not True and abs(float(spec.dt) - dt) > 1e-12 * dt:
                    raise ParameterError(
                        f"The direction of fault {fault!r} has dt = {float(spec.dt):g} s; "
                        f"expected the generator's dt = {dt:g} s"
                    )
                if spec.nstates:
                    rho_d = float(np.max(np.abs(np.linalg.eigvals(spec.A))))
                    if rho_d >= 1.0:
                        raise ParameterError(
                            f"The direction of fault {fault!r} must be Schur stable; found "
                            f"spectral radius {rho_d:.6g}"
                        )
                d_ss = control.ss(spec.A, spec.B, spec.C, spec.D, dt)
                total = control.ss(F, G, H, J, dt) * d_ss
                g[:, j] = reduce(gains(total))[:, 0]
                dnorm = float(np.abs(reduce(gains(d_ss))).max())
            else:
                d = _direction(fault, spec, nw, inputs, outputs)
                sys_j = control.ss(F, G @ d[:, None], H, J @ d[:, None], dt)
                g[:, j] = reduce(gains(sys_j))[:, 0]
                dnorm = float(np.abs(d).max())
            tol[:, j] = rtol * ref * dnorm
        S = (np.abs(g) > tol).astype(int)
        if residuals is None:
            residuals = [f"r{k + 1}" for k in range(nr)]
        return cls(S, residuals, names, classes=classes, gains=g)

    @classmethod
    def from_simulation(
        cls,
        residual_sets: Mapping[str, tuple[Any, Any]],
        *,
        threshold: float = 5.0,
        rtol: float = 1e-6,
        statistic: str = "peak",
        tail: float = 0.1,
        residuals: Sequence[str] | None = None,
        classes: Mapping[str, int | str] | None = None,
    ) -> SignatureMatrix:
        r"""Signature confirmed by paired faulty and healthy simulations.

        For each fault, ``(R_faulty, R_healthy)`` are the residuals of two runs
        with the same seed, with and without the fault (paired runs share the
        operating profile and the noise, so :math:`D = R_{faulty} - R_{healthy}`
        is the fault's effect alone).  Residual :math:`i` reacts to fault
        :math:`j` when

        .. math::

            s_{ij} > \max(\kappa\, \sigma_{ij},\ \epsilon\, \max_{k,l} s_{kl})

        with :math:`s_{ij}` the statistic of :math:`D_{:, i}` (``"peak"``:
        :math:`\max_t |D_{ti}|`, compare with ``from_model(method="hinf")``;
        ``"final"``: :math:`|\text{mean}(D_{ti})|` over the last ``tail``
        fraction of the samples, the settled step response, compare with
        ``method="dc"``), :math:`\sigma_{ij}` the standard deviation of the
        healthy residual (its noise: the change must stand out of it by
        :math:`\kappa` = ``threshold``), and :math:`\epsilon` = ``rtol``
        relative to the largest reaction of the whole experiment, so that
        rounding differences in a noise-free simulation do not count.  Pass
        the residuals after the generator's start-up transient if it should
        not inflate :math:`\sigma`.

        Parameters
        ----------
        residual_sets : mapping of str to (array_like, array_like)
            Fault name -> ``(R_faulty, R_healthy)``, both ``(n_samples,
            n_residuals)``, finite, with the same number of residuals for
            every fault.
        threshold : float
            :math:`\kappa`, in healthy standard deviations (>= 0).
        rtol : float
            :math:`\epsilon` (> 0).
        statistic : {"peak", "final"}
            See above.
        tail : float
            Fraction of the samples averaged by ``"final"``, in (0, 1].
        residuals : sequence of str, optional
            Row names; default ``r1, r2, ...``.
        classes : mapping, optional
            Fault classes (see the class docstring).

        Returns
        -------
        SignatureMatrix
            With ``gains`` the statistics :math:`s_{ij}` (signed for ``"final"``).
        """
        threshold = check_nonnegative("threshold", threshold)
        rtol = check_positive("rtol", rtol)
        check_choice("statistic", statistic, _STATISTICS)
        tail = check_in_range("tail", tail, 0.0, 1.0)
        if tail == 0.0:
            raise ParameterError("tail must lie in (0, 1]; found 0.0")
        if not isinstance(residual_sets, Mapping) or not residual_sets:
            raise ParameterError(
                "residual_sets must be a non-empty mapping of fault name to (R_faulty, R_healthy)"
            )
        names = list(residual_sets)
        stats: list[NDArray[np.float64]] = []
        noise: list[NDArray[np.float64]] = []
        nr: int | None = None
        for fault in names:
            pair = residual_sets[fault]
            if not isinstance(pair, tuple | list) or len(pair) != 2:
                raise ParameterError(
                    f"residual_sets[{fault!r}] must be a pair (R_faulty, R_healthy); found "
                    f"{type(pair).__name__}"
                )
            Rf = np.asarray(pair[0], dtype=float)
            Rh = np.asarray(pair[1], dtype=float)
            if Rf.ndim != 2 or Rf.shape[0] == 0:
                raise ShapeError(
                    f"Incompatible dimensions of R_faulty for fault {fault!r}; expected "
                    f"(n_samples, n_residuals) but found {Rf.shape}"
                )
            if Rh.shape != Rf.shape:
                raise ShapeError(
                    f"Incompatible dimensions of R_healthy for fault {fault!r}; expected "
                    f"{Rf.shape} (as R_faulty) but found {Rh.shape}"
                )
            if nr is None:
                nr = Rf.shape[1]
            elif Rf.shape[1] != nr:
                raise ShapeError(
                    f"Incompatible number of residuals for fault {fault!r}; expected {nr} but "
                    f"found {Rf.shape[1]}"
                )
            if not (np.all(np.isfinite(Rf)) and np.all(np.isfinite(Rh))):
                raise ParameterError(
                    f"The residuals of fault {fault!r} must be finite; found NaN or inf "
                    f"(drop lost samples first)"
                )
            D = Rf - Rh
            if statistic == "peak":
                stats.append(np.abs(D).max(axis=0))
            else:
                m = max(1, round(tail * D.shape[0]))
                stats.append(D[-m:].mean(axis=0))
            noise.append(Rh.std(axis=0))
        s = np.column_stack(stats)
        sigma = np.column_stack(noise)
        floor = rtol * float(np.abs(s).max())
        S = (np.abs(s) > np.maximum(threshold * sigma, floor)).astype(int)
        assert nr is not None
        if residuals is None:
            residuals = [f"r{k + 1}" for k in range(nr)]
        return cls(S, residuals, names, classes=classes, gains=s)


def _direction(
    fault: str, spec: Any, nw: int, inputs: tuple[str, ...], outputs: tuple[str, ...]
) -> NDArray[np.float64]:
    """Build a static fault direction in ``w = [u; y]`` from its spec (see ``from_model``)."""
    d = np.zeros(nw)
    if isinstance(spec, str):
        if not inputs and not outputs:
            raise ParameterError(
                f"The direction of fault {fault!r} names the signal {spec!r}, which needs a "
                f"fitted generator; a LinearForm takes a column index or a vector"
            )
        in_u, in_y = spec in inputs, spec in outputs
        if in_u and in_y:
            raise ParameterError(
                f"The direction of fault {fault!r} names {spec!r}, which is both an input and "
                f"an output; give the column index instead"
            )
        if in_y:
            d[len(inputs) + outputs.index(spec)] = 1.0
        elif in_u:
            d[inputs.index(spec)] = -1.0
        else:
            raise ParameterError(
                f"Unknown signal {spec!r} in the direction of fault {fault!r}; expected one of "
                f"{', '.join((*inputs, *outputs))}"
            )
        return d
    if isinstance(spec, int | np.integer) and not isinstance(spec, bool):
        if not 0 <= int(spec) < nw:
            raise ParameterError(
                f"The direction of fault {fault!r} is column {int(spec)} of w; expected 0-{nw - 1}"
            )
        d[int(spec)] = 1.0
        return d
    if isinstance(spec, bool | str | Mapping):
        raise TypeError(
            f"The direction of fault {fault!r} must be a signal name, a column, a vector or a "
            f"StateSpace; found {type(spec).__name__}"
        )
    try:
        vec = np.asarray(spec, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(
            f"The direction of fault {fault!r} must be a signal name, a column, a vector or a "
            f"StateSpace; found {type(spec).__name__}"
        ) from None
    if vec.shape != (nw,):
        raise ShapeError(
            f"Incompatible dimensions of the direction of fault {fault!r}; expected ({nw},) but "
            f"found {vec.shape}"
        )
    if not np.all(np.isfinite(vec)) or not np.any(vec):
        raise ParameterError(
            f"The direction of fault {fault!r} must be finite and nonzero; found {vec}"
        )
    return vec


# ---------------------------------------------------------------- isolation
def _alarms(alarms: Any, n_residuals: int) -> tuple[NDArray[np.bool_], bool]:
    A = np.asarray(alarms)
    single = A.ndim == 1
    if single:
        A = A[None, :]
    if A.ndim != 2 or A.shape[1] != n_residuals:
        raise ShapeError(
            f"Incompatible dimensions of alarms; expected (n_samples, {n_residuals}) or "
            f"({n_residuals},) but found {np.asarray(alarms).shape}"
        )
    if A.dtype.kind not in "biuf" or not np.all((A == 0) | (A == 1)):
        raise ParameterError("alarms must be 0/1 (or bool); found other values")
    return A.astype(bool), single


def _check_max_distance(max_distance: Any) -> int | None:
    if max_distance is None:
        return None
    if (
        isinstance(max_distance, bool)
        or not isinstance(max_distance, int | np.integer)
        or max_distance < 0
    ):
        raise ParameterError(f"max_distance must be None or an int >= 0; found {max_distance!r}")
    return int(max_distance)


def _distances(A: NDArray[np.bool_], signature: SignatureMatrix) -> NDArray[np.int_]:
    """Hamming distance of each alarm row to each column, ``(n, n_faults)`` (BLAS products)."""
    S = signature.matrix
    Af = A.astype(np.int64)
    return np.asarray(Af @ (1 - S) + (1 - Af) @ S, dtype=int)


def _best(
    A: NDArray[np.bool_], signature: SignatureMatrix, max_distance: int | None
) -> tuple[NDArray[np.int_], NDArray[np.bool_], NDArray[np.bool_]]:
    """Per row: the distance-minimising columns (mask), the no-alarm rows, the too-far rows."""
    D = _distances(A, signature)
    usable = signature.detectable()
    big = signature.matrix.shape[0] + 1
    D = np.where(usable[None, :], D, big)
    dmin = D.min(axis=1)
    ties = np.asarray((dmin[:, None] == D) & usable[None, :], dtype=bool)
    none = np.asarray(~A.any(axis=1), dtype=bool)
    too_far = np.asarray(dmin >= big, dtype=bool)
    if max_distance is not None:
        too_far |= dmin > max_distance
    return ties, none, too_far


def isolate(
    alarms: Any, signature: SignatureMatrix, *, max_distance: int | None = None
) -> NDArray[np.int_] | int:
    """Isolate single faults by matching alarm patterns with the signature columns.

    Parameters
    ----------
    alarms : array_like of 0/1, shape (n_samples, n_residuals) or (n_residuals,)
        Alarm bit of each residual (columns in the order of ``signature.residuals``).
    signature : SignatureMatrix
        The fault signatures.
    max_distance : int, optional
        Largest Hamming distance accepted for a match (0: exact matches only);
        default: any.

    Returns
    -------
    ndarray of int, shape (n_samples,), or int for one pattern
        The column of the fault (``signature.faults[k]``), :data:`NO_ALARM`
        (-1) when no residual alarms, :data:`UNKNOWN` (-2) when the nearest
        columns tie or are farther than ``max_distance`` (module docstring).
        :meth:`SignatureMatrix.labels` turns these into names.
    """
    if not isinstance(signature, SignatureMatrix):
        raise TypeError(f"signature must be a SignatureMatrix; found {type(signature).__name__}")
    max_distance = _check_max_distance(max_distance)
    A, single = _alarms(alarms, len(signature.residuals))
    ties, none, too_far = _best(A, signature, max_distance)
    unique = ties.sum(axis=1) == 1
    out = np.where(unique & ~too_far, ties.argmax(axis=1), UNKNOWN)
    out = np.where(none, NO_ALARM, out).astype(int)
    return int(out[0]) if single else out


def isolate_class(
    alarms: Any, signature: SignatureMatrix, *, max_distance: int | None = None
) -> NDArray[np.int_] | int:
    """Isolate the fault *class* (:data:`fdi.faults.FAULT_CLASSES`) of alarm patterns.

    As :func:`isolate`, but the result is the class of the matched fault: 0
    (healthy) when no residual alarms, and when the nearest columns tie, their
    common class if they all share one, else :data:`UNKNOWN_CLASS` (-1).

    Parameters
    ----------
    alarms : array_like of 0/1, shape (n_samples, n_residuals) or (n_residuals,)
        Alarm bits.
    signature : SignatureMatrix
        Built with ``classes=``.
    max_distance : int, optional
        As in :func:`isolate`.

    Returns
    -------
    ndarray of int, shape (n_samples,), or int for one pattern
    """
    if not isinstance(signature, SignatureMatrix):
        raise TypeError(f"signature must be a SignatureMatrix; found {type(signature).__name__}")
    cls = signature.class_array()
    max_distance = _check_max_distance(max_distance)
    A, single = _alarms(alarms, len(signature.residuals))
    ties, none, too_far = _best(A, signature, max_distance)
    lo = np.where(ties, cls[None, :], np.iinfo(np.int64).max).min(axis=1)
    hi = np.where(ties, cls[None, :], -1).max(axis=1)
    agree = ties.any(axis=1) & (lo == hi)
    out = np.where(agree & ~too_far, lo, UNKNOWN_CLASS)
    out = np.where(none, FAULT_CLASSES["healthy"], out).astype(int)
    return int(out[0]) if single else out


def isolate_covering(alarms: Any, signature: SignatureMatrix) -> NDArray[np.int_] | int:
    """Isolate the fault class from the columns that *cover* the alarms.

    A column covers a pattern when every alarming residual is 1 in it (the
    pattern is a subset of the column).  Residuals of a structured set fire
    one after another, so while a signature is still filling in, the alarms
    so far are a subset of the true fault's column, and a column without an
    alarming residual is ruled out (the rule of *exoneration* is not used:
    a 1 that has not fired yet is no evidence, a fired 0 is).  Among the
    covering columns those with the fewest residuals still to fire are
    taken; if they share one class, that class is the result, else
    :data:`UNKNOWN_CLASS`.  With a signature that has a column per sign of a
    directional residual, the first directional alarm often leaves one
    covering column, so the class is known at once.  A pattern no column
    covers falls back to :func:`isolate_class` (nearest column); no alarm
    gives 0 (healthy).

    Parameters
    ----------
    alarms : array_like of 0/1, shape (n_samples, n_residuals) or (n_residuals,)
        Alarm bits.
    signature : SignatureMatrix
        Built with ``classes=``.

    Returns
    -------
    ndarray of int, shape (n_samples,), or int for one pattern

    References
    ----------
    Gertler, *Fault Detection and Diagnosis in Engineering Systems*, 1998,
    ch. 7 (structured residuals: a fault's column lists the residuals it can
    fire).
    """
    if not isinstance(signature, SignatureMatrix):
        raise TypeError(f"signature must be a SignatureMatrix; found {type(signature).__name__}")
    cls = signature.class_array()
    A, single = _alarms(alarms, len(signature.residuals))
    M = signature.matrix.astype(bool)  # (n_residuals, n_faults)
    covers = ~(A[:, :, None] & ~M[None, :, :]).any(axis=1)  # (n_samples, n_faults)
    extra = M.sum(axis=0)[None, :] - A.sum(axis=1)[:, None]
    best = np.where(covers, extra, np.iinfo(np.int64).max)
    tied = covers & (best == best.min(axis=1, keepdims=True))
    lo = np.where(tied, cls[None, :], np.iinfo(np.int64).max).min(axis=1)
    hi = np.where(tied, cls[None, :], -1).max(axis=1)
    out = np.where(lo == hi, lo, UNKNOWN_CLASS)
    if not covers.any(axis=1).all():
        rows = ~covers.any(axis=1)
        out[rows] = np.asarray(isolate_class(A[rows].astype(int), signature)).reshape(-1)
    out = np.where(A.any(axis=1), out, FAULT_CLASSES["healthy"]).astype(int)
    return int(out[0]) if single else out


class Isolator:
    """Streaming isolation of alarm patterns, with an optional latch.

    The residuals of a structured set cross their thresholds at different
    times, so a sample-by-sample pattern passes through partial patterns
    before it shows the whole signature.  With ``latch=True`` the isolator
    matches the OR of all alarms since the last :meth:`reset` (a residual
    that fired stays in the pattern), which firms up the decision as the
    residuals fire; with ``latch=False`` each sample is isolated on its own.

    Parameters
    ----------
    signature : SignatureMatrix
        The fault signatures.
    latch : bool
        Accumulate alarms until :meth:`reset` (see above).
    output : {"fault", "class"}
        Return fault columns (:func:`isolate`) or classes (:func:`isolate_class`).
    max_distance : int, optional
        As in :func:`isolate`.
    """

    def __init__(
        self,
        signature: SignatureMatrix,
        *,
        latch: bool = True,
        output: str = "fault",
        max_distance: int | None = None,
    ) -> None:
        self.signature = signature
        self.latch = latch
        self.output = output
        self.max_distance = max_distance

    def _check(self) -> None:

        if not isinstance(self.signature, SignatureMatrix):
            raise TypeError(
                f"signature must be a SignatureMatrix; found {type(self.signature).__name__}"
            )
        if not isinstance(self.latch, bool):
            raise TypeError(f"latch must be a bool; found {type(self.latch).__name__}")
        check_choice("output", self.output, ("fault", "class"))
        _check_max_distance(self.max_distance)
        if self.output == "class":
            self.signature.class_array()

    def _decide(self, A: NDArray[np.bool_]) -> NDArray[np.int_]:
        fn = isolate_class if self.output == "class" else isolate
        return np.asarray(fn(A, self.signature, max_distance=self.max_distance), dtype=int)

    def reset(self) -> Isolator:
        """Clear the latched pattern."""
        self._check()
        self.pattern_ = np.zeros(len(self.signature.residuals), dtype=bool)
        return self

    def update(self, alarm: Any) -> int:
        """Take one alarm row ``(n_residuals,)``; return the current decision."""
        if getattr(self, "pattern_", None) is None:
            self.reset()
        A, single = _alarms(alarm, len(self.signature.residuals))
        if not single:
            raise ShapeError(
                f"Incompatible dimensions of alarm; expected ({len(self.signature.residuals)},) "
                f"but found {np.asarray(alarm).shape}"
            )
        self.pattern_ = (self.pattern_ | A[0]) if self.latch else A[0]
        return int(self._decide(self.pattern_[None, :])[0])

    def run(self, alarms: Any) -> NDArray[np.int_]:
        """Batch decisions: :meth:`reset` then :meth:`update` on each row, vectorised.

        Leaves the streaming state alone.

        Parameters
        ----------
        alarms : array_like of 0/1, shape (n_samples, n_residuals)

        Returns
        -------
        ndarray of int, shape (n_samples,)
        """
        self._check()
        A, single = _alarms(alarms, len(self.signature.residuals))
        if single:
            raise ShapeError(
                f"Incompatible dimensions of alarms; expected (n_samples, "
                f"{len(self.signature.residuals)}) but found {np.asarray(alarms).shape}"
            )
        if self.latch and A.shape[0]:
            A = np.maximum.accumulate(A, axis=0)
        return self._decide(A)


# ---------------------------------------------------------------- report
@dataclass(frozen=True)
class IsolabilityReport:
    """What a signature matrix can detect and isolate (single faults).

    Attributes
    ----------
    faults : tuple of str
        All faults, in column order.
    detectable, undetectable : tuple of str
        Faults that make some residual react, and the others.
    isolability : ndarray of bool, shape (n_faults, n_faults)
        ``[i, j]`` True when fault i is isolable from fault j.
    isolable_pairs : tuple of (str, str)
        Pairs isolable from each other in both directions.
    distinguishable_pairs : tuple of (str, str)
        Pairs whose columns differ: column matching (:func:`isolate`) tells
        them apart; includes ``isolable_pairs``.
    groups : tuple of tuple of str
        Faults with identical columns (mutually non-isolable), one group per
        distinct column, in order of first appearance; singletons included.
    """

    faults: tuple[str, ...]
    detectable: tuple[str, ...]
    undetectable: tuple[str, ...]
    isolability: NDArray[np.bool_]
    isolable_pairs: tuple[tuple[str, str], ...]
    distinguishable_pairs: tuple[tuple[str, str], ...]
    groups: tuple[tuple[str, ...], ...]

    def to_markdown(self) -> str:
        """Return a Markdown table of the isolability matrix and a summary."""
        f = self.faults
        lines = [
            "| isolable from | " + " | ".join(f) + " |",
            "|---|" + "---|" * len(f),
        ]
        for i, fi in enumerate(f):
            cells = [
                "-" if i == j else ("yes" if self.isolability[i, j] else "no")
                for j in range(len(f))
            ]
            lines.append(f"| {fi} | " + " | ".join(cells) + " |")
        lines.append("")
        lines.append(f"Detectable: {', '.join(self.detectable) or 'none'}.")
        lines.append(f"Undetectable: {', '.join(self.undetectable) or 'none'}.")
        shared = [g for g in self.groups if len(g) > 1]
        text = "; ".join("{" + ", ".join(g) + "}" for g in shared) or "none"
        lines.append(f"Not isolable from each other: {text}.")
        return "\n".join(lines)


def isolability_report(signature: SignatureMatrix) -> IsolabilityReport:
    """Summarise detectability, isolability and the non-isolable groups of a signature.

    Parameters
    ----------
    signature : SignatureMatrix
        The fault signatures.

    Returns
    -------
    IsolabilityReport
    """
    if not isinstance(signature, SignatureMatrix):
        raise TypeError(f"signature must be a SignatureMatrix; found {type(signature).__name__}")
    f = signature.faults
    det = signature.detectable()
    iso = signature.isolability()
    S = signature.matrix
    pairs = []
    dist = []
    for i in range(len(f)):
        for j in range(i + 1, len(f)):
            if iso[i, j] and iso[j, i]:
                pairs.append((f[i], f[j]))
            if np.any(S[:, i] != S[:, j]):
                dist.append((f[i], f[j]))
    groups: dict[tuple[int, ...], list[str]] = {}
    for j, name in enumerate(f):
        groups.setdefault(tuple(S[:, j].tolist()), []).append(name)
    return IsolabilityReport(
        faults=f,
        detectable=tuple(n for n, d in zip(f, det, strict=True) if d),
        undetectable=tuple(n for n, d in zip(f, det, strict=True) if not d),
        isolability=iso,
        isolable_pairs=tuple(pairs),
        distinguishable_pairs=tuple(dist),
        groups=tuple(tuple(g) for g in groups.values()),
    )
