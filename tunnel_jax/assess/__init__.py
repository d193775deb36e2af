"""Seismic assessment (layer 3): fragility fitting, limit states on IDA peaks and
limit-state risk."""

from ._fragility import (
    Fragility,
    FragilityCI,
    bootstrap_capacities,
    bootstrap_fragility,
    fit_capacities,
    fit_fragility,
    ida_capacities,
)
from ._hazard import (
    HazardCurve,
    mean_annual_frequency,
    power_law_hazard,
    probability_of_exceedance,
    read_hazard_curve,
)
from ._limit_states import (
    QUANTITIES,
    LimitState,
    LimitStateFragility,
    exceedances,
    fragilities,
    parse_limit,
)


__all__ = [
    "QUANTITIES",
    "LimitState",
    "LimitStateFragility",
    "exceedances",
    "fragilities",
    "parse_limit",
    "Fragility",
    "FragilityCI",
    "HazardCurve",
    "bootstrap_capacities",
    "bootstrap_fragility",
    "fit_capacities",
    "ida_capacities",
    "fit_fragility",
    "mean_annual_frequency",
    "power_law_hazard",
    "probability_of_exceedance",
    "read_hazard_curve",
]
