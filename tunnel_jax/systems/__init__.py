"""The systems (layer 2): `AbstractSystem` and its final classes, the alias table,
`Model` (a configuration) and `Dynamics` (its vector field)."""

from ._base import AbstractSystem
from ._frame import HMDIFrame, IsolatedFrame
from ._model import (
    DOFS,
    SYSTEMS,
    Dynamics,
    Model,
    SystemLike,
    SystemName,
    as_system,
)
from ._tunnel import NonIsolatedTunnel


__all__ = [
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
]
