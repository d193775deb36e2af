"""tunnel-jax: seismic protection of utility-tunnel contents, in JAX.

The layers, each importing only from those below it:

- `model`: parameter pytrees, calibration, device laws;
- `ground`: records, readers, suites, spectra;
- `assess`: fragility fitting, limit states, risk;
- `systems`: `AbstractSystem` and the three systems, `Model`, `Dynamics`;
- `solve`: the one fixed-step kernel (forcings, accumulators), peaks, the adaptive
  solve;
- `runner`: the one batch runner (plan, chunk, shard, store, resume, label);
- `studies`: maps, suites, IDA, frequency response, sensitivities, tuning, Pareto;
- `stochastic`: ground spectra, the Lyapunov (equivalent-linear) response,
  stochastic maps;
- `plot`, `figures`, `cli`, `validate`.

Importing changes no process-wide state; `configure()` applies the speed and
precision settings (float64, one host device per core, the compilation cache).

Importing is also cheap: every name below (and every subpackage) is loaded on
first use (PEP 562), so `import tunnel_jax` and the command line's `--help` do not
import JAX; `from tunnel_jax import peaks` or `tunnel_jax.peaks` loads `solve`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from ._config import configure


if TYPE_CHECKING:  # the same names, for type checkers, editors and griffe
    from .assess import (
        Fragility,
        FragilityCI,
        HazardCurve,
        bootstrap_capacities,
        bootstrap_fragility,
        fit_capacities,
        fit_fragility,
        fragilities,
        ida_capacities,
        mean_annual_frequency,
        power_law_hazard,
        probability_of_exceedance,
        read_hazard_curve,
    )
    from .ground import (
        G_RECORD,
        AbstractGroundMotion,
        ASCE7Spectrum,
        EC8Spectrum,
        Harmonic,
        Record,
        RecordFormatError,
        Spectrum,
        fema_p695_far_field,
        load_suite,
        read_at2,
        read_csv,
        read_one_column,
        read_record,
        read_v2a,
        response_spectra,
        response_spectrum,
        scale_records,
        sdof_response,
        synthetic_record,
        target_spectrum,
    )
    from .model import (
        Coefficients,
        Design,
        ParameterError,
        Structure,
        bouc_wen_force,
        bouc_wen_rate,
        calibrate,
        hysteresis_loop,
        inertance_two_flywheels,
        kelvin_voigt,
    )
    from .solve import (
        RK4,
        AbstractAccumulator,
        AbstractForcing,
        FsalRK4,
        HarmonicForcing,
        Integration,
        Peaks,
        PeakTime,
        RunningMax,
        SampledForcing,
        SmoothMax,
        SolverError,
        TimeHistory,
        Windowed,
        integrate,
        peaks,
        simulate,
        steady_state,
    )
    from .stochastic import (
        AbstractGroundSpectrum,
        CloughPenzien,
        KanaiTajimi,
        StochasticResponse,
        WhiteNoise,
        pga_to_S0,
        stochastic_map,
        stochastic_response,
    )
    from .studies import (
        EnergyBalance,
        FrequencyBand,
        ParetoFront,
        TuneResult,
        energy_balance,
        frequency_response,
        ida,
        pareto_front,
        peak_function,
        performance_map,
        performance_map_suite,
        plot_pareto,
        scaled_map,
        sensitivities,
        sensitivity_map,
        transfer,
        tune,
    )
    from .systems import (
        DOFS,
        SYSTEMS,
        AbstractSystem,
        Dynamics,
        HMDIFrame,
        IsolatedFrame,
        Model,
        NonIsolatedTunnel,
        SystemLike,
        SystemName,
        as_system,
    )


# Every exported name, by the subpackage that defines it (the block above, which
# tests/test_cli.py keeps equal to this table).
_EXPORTS: dict[str, tuple[str, ...]] = {
    "assess": (
        "Fragility",
        "FragilityCI",
        "HazardCurve",
        "bootstrap_capacities",
        "bootstrap_fragility",
        "fit_capacities",
        "fit_fragility",
        "fragilities",
        "ida_capacities",
        "mean_annual_frequency",
        "power_law_hazard",
        "probability_of_exceedance",
        "read_hazard_curve",
    ),
    "ground": (
        "G_RECORD",
        "AbstractGroundMotion",
        "ASCE7Spectrum",
        "EC8Spectrum",
        "Harmonic",
        "Record",
        "RecordFormatError",
        "Spectrum",
        "fema_p695_far_field",
        "load_suite",
        "read_at2",
        "read_csv",
        "read_one_column",
        "read_record",
        "read_v2a",
        "response_spectra",
        "response_spectrum",
        "scale_records",
        "sdof_response",
        "synthetic_record",
        "target_spectrum",
    ),
    "model": (
        "Coefficients",
        "Design",
        "ParameterError",
        "Structure",
        "bouc_wen_force",
        "bouc_wen_rate",
        "calibrate",
        "hysteresis_loop",
        "inertance_two_flywheels",
        "kelvin_voigt",
    ),
    "solve": (
        "RK4",
        "AbstractAccumulator",
        "AbstractForcing",
        "FsalRK4",
        "HarmonicForcing",
        "Integration",
        "Peaks",
        "PeakTime",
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
    ),
    "stochastic": (
        "AbstractGroundSpectrum",
        "CloughPenzien",
        "KanaiTajimi",
        "StochasticResponse",
        "WhiteNoise",
        "pga_to_S0",
        "stochastic_map",
        "stochastic_response",
    ),
    "studies": (
        "EnergyBalance",
        "FrequencyBand",
        "ParetoFront",
        "TuneResult",
        "energy_balance",
        "frequency_response",
        "ida",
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
    ),
    "systems": (
        "DOFS",
        "SYSTEMS",
        "AbstractSystem",
        "Dynamics",
        "HMDIFrame",
        "IsolatedFrame",
        "Model",
        "NonIsolatedTunnel",
        "SystemLike",
        "SystemName",
        "as_system",
    ),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}
_SUBPACKAGES = frozenset(
    {
        "assess",
        "cli",
        "figures",
        "ground",
        "model",
        "plot",
        "reproduction",
        "runner",
        "solve",
        "stochastic",
        "studies",
        "systems",
        "validate",
    }
)

__all__ = ["configure", *_WHERE]


def __getattr__(name: str):
    """Load an exported name, a subpackage or `__version__` on first use (PEP 562).

    **Arguments:**

    - `name`: the attribute asked for.

    **Returns:**

    The object, kept in the module's namespace so that the next access is direct.
    """
    if name in _WHERE:
        value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    elif name in _SUBPACKAGES:
        value = importlib.import_module(f".{name}", __name__)
    elif name == "__version__":
        value = _version()
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__) | _SUBPACKAGES | {"__version__"})


def _version() -> str:
    """The installed distribution's version: pyproject.toml is its one source."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("tunnel-jax")
    except PackageNotFoundError:  # a source tree on sys.path, not installed
        return "0+unknown"
