"""The solvers (layer 3): the one fixed-step kernel with its forcings and
accumulators, the peak responses built on it, and the adaptive solve for time
histories."""

from ._accumulators import (
    AbstractAccumulator,
    PeakTime,
    RunningMax,
    Samples,
    SmoothMax,
    Windowed,
)
from ._adaptive import TimeHistory, simulate
from ._forcing import AbstractForcing, HarmonicForcing, SampledForcing
from ._kernel import Integration, integrate
from ._peaks import Peaks, SolverError, peaks, steady_state
from ._solvers import RK4, FsalRK4
from ._step import (
    ACCURATE_RATIO,
    RK4_RADIUS,
    STABLE_RATIO,
    spectral_bound,
    stable_substeps,
    step_ratio,
)


__all__ = [
    "ACCURATE_RATIO",
    "RK4",
    "RK4_RADIUS",
    "STABLE_RATIO",
    "AbstractAccumulator",
    "AbstractForcing",
    "FsalRK4",
    "HarmonicForcing",
    "Integration",
    "PeakTime",
    "Peaks",
    "RunningMax",
    "SampledForcing",
    "Samples",
    "SmoothMax",
    "SolverError",
    "TimeHistory",
    "Windowed",
    "integrate",
    "peaks",
    "simulate",
    "spectral_bound",
    "stable_substeps",
    "steady_state",
    "step_ratio",
]
