"""The interface every plant offers to :func:`fdi.simulate.simulate`.

A plant simulates its *true* behaviour: states and the noiseless physical
quantities that its sensors look at.  The measurement chain (sensor faults,
white noise at a target SNR, software faults of the sensor unit) is the same
for every plant and lives in :mod:`fdi.simulate`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, ClassVar, Protocol

import numpy as np
from numpy.typing import NDArray

from fdi.faults import Fault

__all__ = ["Controller", "Plant", "PlantRun"]


class Controller(Protocol):
    """What a closed-loop controller offers: explicit reset, one update per sample."""

    def reset(self, u0: float | None = None) -> Any:
        """Clear the internal state; ``u0`` is the output to start from (bumpless)."""
        ...

    def update(self, r: float, y: float) -> float:
        """Return the command for reference ``r`` and measurement ``y`` (may be NaN)."""
        ...


#: Maps (sample index, true value of the fed-back quantity) to its measurement.
Feedback = Callable[[int, float], float]


@dataclass
class PlantRun:
    """What a plant's :meth:`Plant.run` returns.

    Attributes
    ----------
    y_true : ndarray of shape (n, p)
        Noiseless physical quantities at the sensors, before any sensor fault.
    x : ndarray of shape (n, s)
        True states.
    u : ndarray of shape (n, m)
        Inputs in ``state_space`` order as commanded (in closed loop the
        controller's output, before any actuator fault).
    meta : dict
        Plant-specific facts worth keeping in the record (JSON-serialisable).
    """

    y_true: NDArray[np.float64]
    x: NDArray[np.float64]
    u: NDArray[np.float64]
    meta: dict[str, Any] = field(default_factory=dict)


class Plant(ABC):
    """Abstract plant.

    Subclasses set the class attributes and implement :meth:`run`,
    :meth:`default_inputs` and :meth:`signature_frequencies`.
    """

    #: Short name stored in ``Record.meta["plant"]``.
    name: str = "plant"
    #: Measured channels, in column order of ``Record.y``.
    channels: tuple[str, ...] = ()
    #: Inputs, in column order of ``Record.u`` and of ``state_space``.
    inputs: tuple[str, ...] = ()
    #: True states, in column order of ``Record.x``.
    states: tuple[str, ...] = ()
    #: Fault targets this plant supports, per fault kind, for the kinds that
    #: do not target a channel (``actuator``, ``mechanical``, ``electrical``).
    fault_targets: ClassVar[Mapping[str, tuple[str, ...]]] = MappingProxyType({})
    #: The measured channel a closed-loop controller feeds back (None: no loop).
    feedback_channel: str | None = None

    @property
    @abstractmethod
    def rated(self) -> Mapping[str, float]:
        """Rated (nominal) value of each measured channel, for relative magnitudes."""

    @abstractmethod
    def default_inputs(
        self, t: NDArray[np.float64], rng: np.random.Generator
    ) -> NDArray[np.float64]:
        """Return a persistently exciting open-loop input profile ``(n, m)`` drawn from ``rng``."""

    @abstractmethod
    def run(
        self,
        *,
        t: NDArray[np.float64],
        fs: float,
        u: NDArray[np.float64],
        faults: Sequence[Fault],
        rng: np.random.Generator,
        oversample: int,
        controller: Controller | None = None,
        reference: NDArray[np.float64] | None = None,
        feedback: Feedback | None = None,
    ) -> PlantRun:
        """Simulate the true plant.

        Parameters
        ----------
        t : ndarray of shape (n,)
            Sample times ``k / fs``.
        fs : float
            Sampling rate in Hz; inputs are held constant over each sample.
        u : ndarray of shape (n, m)
            Inputs.  In closed loop the column driven by the controller is
            ignored and replaced by the controller's output.
        faults : sequence of Fault
            Faults of kinds ``actuator``, ``mechanical`` and ``electrical``
            (the measurement-chain kinds are applied by the caller).
        rng : numpy.random.Generator
            Stream for the plant's own randomness (e.g. broadband vibration),
            independent of faults so that paired runs share it.
        oversample : int
            Internal steps per sample for the nonlinear parts.
        controller, reference, feedback
            Closed-loop operation: the controller's output at sample k is
            ``controller.update(reference[k], feedback(k, true_value))``.
        """

    @abstractmethod
    def signature_frequencies(self, faults: Sequence[Fault], run: PlantRun) -> dict[str, float]:
        r"""Highest frequency (Hz) of each deterministic signature in the measured channels.

        Used for the Nyquist check of eq. (11), :math:`f_s \ge 2 f_{max}`.
        """

    def memory_per_sample(self, oversample: int) -> int:
        """Bytes per sample that one :meth:`run` holds at its peak (result and work arrays).

        :func:`fdi.simulate.simulate` multiplies this by the number of samples
        to check a request against its memory budget before allocating
        anything.  The default assumes float64 arrays of every state, input
        and channel on the internal grid of ``oversample`` steps per sample
        plus two copies at the sample rate; plants with other working sets
        override it.

        Parameters
        ----------
        oversample : int
            Internal steps per sample.

        Returns
        -------
        int
        """
        width = len(self.states) + len(self.inputs) + len(self.channels)
        return 8 * width * (int(oversample) + 2)

    def to_meta(self) -> dict[str, Any]:
        """JSON-serialisable description of the plant (name and parameters)."""
        return {"plant": self.name}
