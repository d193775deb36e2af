"""The solvers (layer 3): the one fixed-step kernel with its forcings and
accumulators, the peak responses built on it, and the adaptive solve for time
histories."""

from ._accumulators import (
    AbstractAccumulator,
    PeakTime,
    RunningMax,
    SmoothMax,
    Windowed,
)
from ._adaptive import TimeHistory, simulate
from ._forcing import AbstractForcing, HarmonicForcing, SampledForcing
from ._kernel import Integration, integrate
from ._peaks import Peaks, SolverError, peaks, steady_state
from ._solvers import RK4, FsalRK4


__all__ = [
    "RK4",
    "AbstractAccumulator",
    "AbstractForcing",
    "FsalRK4",
    "HarmonicForcing",
    "Integration",
    "PeakTime",
    "Peaks",
    "RunningMax",
    "SampledForcing",
    "SmoothMax",
    "SolverError",
    "TimeHistory",
    "Windowed",
    "integrate",
    "peaks",
    "simulate",
    "steady_state",
]
