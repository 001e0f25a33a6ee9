"""Designs remembered by what they depend on, so that a study designs each one once.

A study builds the same controller at the same point many times (every comparison, every
Monte Carlo worker's batch). :func:`remembered` wraps a design method so that a second
call with an equal design model, domain and sample time returns a copy of the first
call's design (its arrays and model copied, so that no caller changes what the next one
receives). The methods are deterministic, so a remembered design is the design the method
would compute again, to the last bit.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any

import numpy as np

from smismo.control.model import DesignModel
from smismo.control.synthesis import DEFAULT_SAMPLE_TIME, ControllerDesign, Domain

__all__ = ["DESIGNS_REMEMBERED", "remembered"]

DESIGNS_REMEMBERED = 256
"""At most this many designs are kept per design method and process (the least recently
used go first)."""

Method = Callable[..., ControllerDesign]


def _key(model: DesignModel) -> Hashable:
    """The model's operating point (hashable) and its matrices' bytes."""
    return (
        model.operating_point,
        *(
            (matrix.shape, matrix.dtype.str, np.ascontiguousarray(matrix).tobytes())
            for matrix in (model.a, model.b, model.tracked)
        ),
    )


def _copied(design: ControllerDesign) -> ControllerDesign:
    """``design`` with every mutable part copied (arrays, model matrices, tuning)."""
    model = design.model
    changes: dict[str, Any] = {
        f.name: value.copy(order="K")
        for f in dataclasses.fields(design)
        if isinstance(value := getattr(design, f.name), np.ndarray)
    }
    changes["model"] = dataclasses.replace(
        model, a=model.a.copy(order="K"), b=model.b.copy(order="K"),
        tracked=model.tracked.copy(order="K"),
    )  # fmt: skip
    changes["tuning"] = copy.deepcopy(design.tuning)
    if design.feedback is not None:
        changes["feedback"] = copy.deepcopy(design.feedback)
    return dataclasses.replace(design, **changes)


def remembered(method: Method) -> Method:
    """``method(model, *, domain, sample_time)`` remembering its designs (module notes)."""
    designs: OrderedDict[Hashable, ControllerDesign] = OrderedDict()
    lock = threading.Lock()

    @functools.wraps(method)
    def design(
        model: DesignModel,
        *,
        domain: Domain = "discrete",
        sample_time: float = DEFAULT_SAMPLE_TIME,
    ) -> ControllerDesign:
        sample_time = float(sample_time)
        key = (_key(model), domain, sample_time)
        with lock:
            found = designs.get(key)
            if found is not None:
                designs.move_to_end(key)
        if found is None:
            designed = method(model, domain=domain, sample_time=sample_time)
            with lock:
                designs[key] = _copied(designed)
                if len(designs) > DESIGNS_REMEMBERED:
                    designs.popitem(last=False)
            return designed
        return _copied(found)

    return design
