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
"""

from ._config import configure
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
    as_system,
)


__version__ = "0.1.0"
