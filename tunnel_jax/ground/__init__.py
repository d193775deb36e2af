"""Ground motions (layer 1): records and their readers, harmonic input, the
synthetic record, record suites, response spectra, code target spectra and
record selection / scaling.
"""

from . import records, suites
from ._motion import (
    G_RECORD,
    AbstractGroundMotion,
    Harmonic,
    Record,
    RecordLabel,
    synthetic_record,
)
from ._paper_records import RecordNotFound, find_record, records_dir
from ._scaling import (
    ScaledRecord,
    ScaledSuite,
    code_period_range,
    load_scaled_suite,
    scale_records,
)
from ._spectrum import Spectrum, response_spectra, response_spectrum, sdof_response
from ._target import (
    EC8_GROUND_TYPES,
    AbstractTargetSpectrum,
    ASCE7Spectrum,
    EC8Spectrum,
    TabulatedSpectrum,
    target_spectrum,
)
from .records import (
    RecordFormatError,
    read_at2,
    read_csv,
    read_one_column,
    read_record,
    read_v2a,
)
from .suites import fema_p695_far_field, load_suite


__all__ = [
    "RecordNotFound",
    "find_record",
    "records_dir",
    "ScaledRecord",
    "ScaledSuite",
    "code_period_range",
    "load_scaled_suite",
    "scale_records",
    "ASCE7Spectrum",
    "AbstractTargetSpectrum",
    "EC8Spectrum",
    "EC8_GROUND_TYPES",
    "TabulatedSpectrum",
    "target_spectrum",
    "G_RECORD",
    "AbstractGroundMotion",
    "Harmonic",
    "Record",
    "RecordLabel",
    "RecordFormatError",
    "Spectrum",
    "fema_p695_far_field",
    "load_suite",
    "read_at2",
    "read_csv",
    "read_one_column",
    "read_record",
    "read_v2a",
    "records",
    "response_spectra",
    "response_spectrum",
    "sdof_response",
    "suites",
    "synthetic_record",
]
