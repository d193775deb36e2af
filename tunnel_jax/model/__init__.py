"""The model's parameters and device laws (layer 1).

- `Structure`, `Design`: the parameter pytrees (SI units, the paper's symbols);
- `calibrate`: the derived coefficients (Eqs. 10, 17-21);
- the device laws: Kelvin-Voigt, Bouc-Wen (Eqs. 2-4), the two-flywheel inerter
  (Eq. 8).
"""

from ._devices import (
    bouc_wen_force,
    bouc_wen_rate,
    hysteresis_loop,
    inertance_two_flywheels,
    kelvin_voigt,
)
from ._params import (
    Coefficients,
    Design,
    ParameterError,
    Structure,
    calibrate,
    in_range,
)


__all__ = [
    "Coefficients",
    "Design",
    "ParameterError",
    "Structure",
    "bouc_wen_force",
    "bouc_wen_rate",
    "calibrate",
    "in_range",
    "hysteresis_loop",
    "inertance_two_flywheels",
    "kelvin_voigt",
]
