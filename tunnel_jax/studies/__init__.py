"""The studies (layer 5): recipes on the kernel and the runner.

Performance maps and suites, incremental dynamic analysis, frequency-response curves, exact transfer functions,
energy balance, peak functions and sensitivities, sensitivity maps, tuning and
Pareto fronts.
"""

from ._band import FrequencyBand
from ._checks import OUTPUTS
from ._energy import EnergyBalance, energy_balance
from ._frequency import frequency_response
from ._ida import IM_KINDS, ida, intensity_measures
from ._linear import isolated_resonance, transfer
from ._maps import MAP_VARIABLES, performance_map
from ._objective import peak_function
from ._pareto import ParetoFront, pareto_front, plot_pareto
from ._reduction import AbstractReduction, Mean, Single, Worst
from ._scaled import scaled_map
from ._sensitivity import sensitivities, sensitivity_map
from ._suite import performance_map_suite
from ._tune import DEFAULT_BOUNDS, TuneResult, parse_bounds, tune


__all__ = [
    "DEFAULT_BOUNDS",
    "AbstractReduction",
    "Mean",
    "Single",
    "Worst",
    "IM_KINDS",
    "MAP_VARIABLES",
    "OUTPUTS",
    "EnergyBalance",
    "FrequencyBand",
    "ParetoFront",
    "TuneResult",
    "energy_balance",
    "frequency_response",
    "ida",
    "intensity_measures",
    "isolated_resonance",
    "parse_bounds",
    "pareto_front",
    "peak_function",
    "performance_map",
    "performance_map_suite",
    "plot_pareto",
    "scaled_map",
    "sensitivities",
    "sensitivity_map",
    "transfer",
    "tune",
]
