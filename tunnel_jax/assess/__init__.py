"""Seismic assessment (layer 3): fragility fitting and limit-state risk."""

from ._fragility import (
    Fragility,
    FragilityCI,
    HazardCurve,
    bootstrap_fragility,
    fit_fragility,
    mean_annual_frequency,
    probability_of_exceedance,
    read_hazard_curve,
)


__all__ = [
    "Fragility",
    "FragilityCI",
    "HazardCurve",
    "bootstrap_fragility",
    "fit_fragility",
    "mean_annual_frequency",
    "probability_of_exceedance",
    "read_hazard_curve",
]
