"""Identification of a real axis from its test-bench records.

:mod:`~smismo.identify.records` reads and checks a record (CSV or ``.mat``, units in
the headers).
"""

from __future__ import annotations

from smismo.identify.records import Record, RecordError, read_record, record_from_columns

__all__ = ["Record", "RecordError", "read_record", "record_from_columns"]
