"""Random-vibration design: stationary ground spectra as white-noise filters, the
response covariance from a Lyapunov equation (the Bouc-Wen link by its statistically
equivalent linear element), stochastic maps on the runner and a Monte Carlo check."""

from ._load import StationaryLoad
from ._lyapunov import lyapunov, lyapunov_kron
from ._map import STOCHASTIC_VARIABLES, stochastic_map
from ._montecarlo import MeanSquare, monte_carlo, stationary_record
from ._peak import AbstractPeakFactor, Davenport, Vanmarcke, vanmarcke_cdf
from ._response import (
    PEAK_FACTORS,
    StochasticResponse,
    spectral_lambda1,
    stochastic_response,
)
from ._spectra import (
    AbstractGroundSpectrum,
    CloughPenzien,
    KanaiTajimi,
    WhiteNoise,
    davenport_peak_factor,
    pga_to_S0,
)
from ._tune import StochasticTuneResult, stochastic_tune


__all__ = [
    "PEAK_FACTORS",
    "STOCHASTIC_VARIABLES",
    "AbstractGroundSpectrum",
    "AbstractPeakFactor",
    "CloughPenzien",
    "Davenport",
    "KanaiTajimi",
    "MeanSquare",
    "StationaryLoad",
    "StochasticResponse",
    "StochasticTuneResult",
    "Vanmarcke",
    "WhiteNoise",
    "davenport_peak_factor",
    "lyapunov",
    "lyapunov_kron",
    "monte_carlo",
    "pga_to_S0",
    "spectral_lambda1",
    "stationary_record",
    "stochastic_map",
    "stochastic_response",
    "stochastic_tune",
    "vanmarcke_cdf",
]
