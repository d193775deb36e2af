"""tunnel-jax: seismic protection of utility-tunnel contents, in JAX."""

import jax as _jax


# float64 is the default for accuracy (see README, "Precision").
_jax.config.update("jax_enable_x64", True)

from ._ground import (  # noqa: E402
    G_RECORD,
    AbstractGroundMotion,
    Harmonic,
    Record,
    synthetic_record,
)
from ._energy import EnergyBalance, energy_balance  # noqa: E402
from ._devices import (  # noqa: E402
    bouc_wen_force,
    bouc_wen_rate,
    hysteresis_loop,
    inertance_two_flywheels,
    kelvin_voigt,
)
from ._params import Coefficients, Design, ParameterError, Structure, calibrate  # noqa: E402
from ._solve import (  # noqa: E402
    RK4,
    Peaks,
    SolverError,
    TimeHistory,
    peaks,
    simulate,
    steady_state,
)
from ._systems import DOFS, SYSTEMS, Dynamics, Model  # noqa: E402


__version__ = "0.1.0"
from .records import (  # noqa: E402
    RecordFormatError,
    read_at2,
    read_csv,
    read_one_column,
    read_record,
    read_v2a,
)
