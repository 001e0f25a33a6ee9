"""Identification of a real axis from its test-bench records.

- :mod:`~smismo.identify.records`: read and check a record (CSV with units in the
  headers, or ``.mat`` in SI);
- :mod:`~smismo.identify.replay`: replay its commands and load through the compiled plant,
  in shooting segments;
- :mod:`~smismo.identify.fit`: the output-error fit of configuration keys, with standard
  errors, correlations and a verdict per parameter;
- :mod:`~smismo.identify.experiment`: an excitation to run on the rig.

>>> from smismo.identify import fit_record, read_record  # doctest: +SKIP
>>> result = fit_record(SystemParameters(), read_record("bench.csv"))  # doctest: +SKIP
"""

from __future__ import annotations

from smismo.identify.experiment import Experiment, design_experiment
from smismo.identify.fit import DEFAULT_KEYS, FitResult, fit_percent, fit_record
from smismo.identify.records import Record, RecordError, read_record, record_from_columns
from smismo.identify.replay import Replay

__all__ = [
    "DEFAULT_KEYS",
    "Experiment",
    "FitResult",
    "Record",
    "RecordError",
    "Replay",
    "design_experiment",
    "fit_percent",
    "fit_record",
    "read_record",
    "record_from_columns",
]
