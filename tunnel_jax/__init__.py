"""tunnel-jax: seismic protection of utility-tunnel contents, in JAX."""

from . import _config


# The fast XLA:CPU flags, before jax can start a backend (README, "Performance
# defaults"); TUNNEL_JAX_XLA_DEFAULTS=0 switches them off.
_config.apply_xla_defaults()

import jax as _jax  # noqa: E402


# float64 is the default for accuracy (README, "Precision").
_jax.config.update("jax_enable_x64", True)
# Compiled programs persist across processes (TUNNEL_JAX_CACHE_DIR=off: not).
_config.enable_compilation_cache()

from ._energy import EnergyBalance, energy_balance
from ._maps import frequency_response, performance_map, performance_map_suite
from ._solve import (
    RK4,
    Peaks,
    SolverError,
    TimeHistory,
    peaks,
    simulate,
    steady_state,
)
from ._systems import DOFS, SYSTEMS, Dynamics, Model
from ._tune import (
    FrequencyBand,
    ParetoFront,
    TuneResult,
    pareto_front,
    peak_function,
    plot_pareto,
    sensitivities,
    sensitivity_map,
    tune,
)
from .ground._motion import (
    G_RECORD,
    AbstractGroundMotion,
    Harmonic,
    Record,
    synthetic_record,
)
from .ground._spectrum import Spectrum, response_spectrum, sdof_response
from .ground.records import (
    RecordFormatError,
    read_at2,
    read_csv,
    read_one_column,
    read_record,
    read_v2a,
)
from .model._devices import (
    bouc_wen_force,
    bouc_wen_rate,
    hysteresis_loop,
    inertance_two_flywheels,
    kelvin_voigt,
)
from .model._params import Coefficients, Design, ParameterError, Structure, calibrate


__version__ = "0.1.0"
