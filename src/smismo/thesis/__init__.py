"""The thesis study, an application of smismo: ``smismo reproduce``.

It reruns "Comparison of Controllers for a Separate Meter-In Separate Meter-Out System"
(Aalborg University, 2020) with smismo's public library, beside the thesis' printed
numbers, and goes beyond it. The library never imports this package.

- :mod:`~smismo.thesis.numbers`: the thesis' printed numbers (:data:`THESIS`);
- :mod:`~smismo.thesis.outline`, :mod:`~smismo.thesis.sections`,
  :mod:`~smismo.thesis.monte_carlo` and :mod:`~smismo.thesis.study`: the study, section by
  section, as numbers (:func:`run_thesis_study`);
- :mod:`~smismo.thesis.report`: its report, our numbers beside the thesis'
  (:func:`write_report`);
- :mod:`~smismo.thesis.cli`: the ``reproduce`` command.
"""

from __future__ import annotations

from smismo.thesis.numbers import THESIS
from smismo.thesis.report import write_report
from smismo.thesis.study import ThesisStudy, run_thesis_study

__all__ = ["THESIS", "ThesisStudy", "run_thesis_study", "write_report"]
