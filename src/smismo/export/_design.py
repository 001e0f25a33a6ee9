"""A controller's design in its description: where each law came from, as JSON.

The operating point, the system (as its configuration text), the gains, the loop and the
poles of a :class:`~smismo.control.synthesis.ControllerDesign`, written and read back
strictly (every key and shape checked), so that a description's reader gets the design.
"""

from __future__ import annotations

from typing import Any

import smismo._numerics  # noqa: F401  (first: see its docstring)

import numpy as np

from smismo.config import Configuration, dumps_config, loads_config
from smismo.control.model import design_model
from smismo.control.synthesis import ControllerDesign
from smismo.errors import ParameterError
from smismo.export._document import Reader, complex_list, decode, encode, matrix
from smismo.trim import OperatingPoint

__all__ = ["design_document", "read_design"]


def design_document(design: ControllerDesign) -> dict[str, Any]:
    op = design.model.operating_point
    feedback = design.feedback
    return {
        "method": design.name,
        "domain": design.domain,
        "sample_time": design.sample_time,
        "operating_point": {
            "position": op.position,
            "velocity": op.velocity,
            "piston_pressure": op.piston_pressure,
            "rod_pressure": op.rod_pressure,
            "piston_opening": op.piston_opening,
            "rod_opening": op.rod_opening,
            "piston_flow": op.piston_flow,
            "rod_flow": op.rod_flow,
            "external_force": op.external_force,
        },
        "system": dumps_config(Configuration(system=op.system)),
        "state_gain": _optional(design.state_gain),
        "integral_gain": _optional(design.integral_gain),
        "prefilter": _optional(design.prefilter),
        "observer_gain": _optional(design.observer_gain),
        "feedback": None
        if feedback is None
        else {
            "a": matrix(feedback.A),
            "b": matrix(feedback.B),
            "c": matrix(feedback.C),
            "d": matrix(feedback.D),
            "dt": None if feedback.dt == 0 else float(feedback.dt),
        },
        "measured": list(design.measured),
        "closed_loop_poles": complex_list(design.closed_loop_poles),
        "observer_poles": None
        if design.observer_poles is None
        else complex_list(design.observer_poles),
        "tuning": encode(design.tuning),
    }


def _optional(values: np.ndarray | None) -> list[Any] | None:
    return None if values is None else matrix(values)


def read_design(reader: Reader, sample_time: float) -> ControllerDesign:
    import control as ct

    point = reader.child("operating_point")
    try:
        system = loads_config(
            reader.text("system"), source=f"{reader.source}: {reader.path}.system"
        ).system
    except ParameterError as error:
        raise reader.error(str(error)) from None
    op = OperatingPoint(
        system=system,
        **{
            key: point.number(key)
            for key in (
                "position", "velocity", "piston_pressure", "rod_pressure", "piston_opening",
                "rod_opening", "piston_flow", "rod_flow", "external_force",
            )
        },
    )  # fmt: skip
    feedback = None
    if reader.has("feedback"):
        loop = reader.child("feedback")
        a = loop.raw("a")
        order = len(a) if isinstance(a, list) else 0
        dt = loop.data.get("dt")
        feedback = ct.ss(
            loop.array("a", (order, order)),
            loop.array("b", (order, 2)),
            loop.array("c", (2, order)),
            loop.array("d", (2, 2)),
            0 if dt is None else loop.number("dt", low=1e-12),
        )
    measured = reader.raw("measured")
    if not (isinstance(measured, list) and all(m in ("v", "p_p", "p_r") for m in measured)):
        raise reader.error(f"{reader.path}.measured must list some of v, p_p, p_r")
    design_time = reader.number("sample_time", low=1e-9, high=10.0)
    if design_time != sample_time:
        raise reader.error(f"{reader.path}.sample_time differs from the controller's")
    return ControllerDesign(
        name=reader.text("method"),
        model=design_model(op),
        domain=reader.text("domain", ("continuous", "discrete")),  # type: ignore[arg-type]
        sample_time=design_time,
        state_gain=_read_optional(reader, "state_gain", (2, 3)),
        integral_gain=_read_optional(reader, "integral_gain", (2, 2)),
        prefilter=_read_optional(reader, "prefilter", (2, 2)),
        observer_gain=_read_optional(reader, "observer_gain", None),
        feedback=feedback,
        measured=tuple(measured),
        closed_loop_poles=reader.complex_vector("closed_loop_poles"),
        observer_poles=reader.complex_vector("observer_poles")
        if reader.has("observer_poles")
        else None,
        tuning=decode(reader.data.get("tuning") or {}),
    )


def _read_optional(reader: Reader, key: str, shape: tuple[int, int] | None) -> np.ndarray | None:
    if not reader.has(key):
        return None
    if shape is None:
        value = reader.raw(key)
        columns = (
            len(value[0]) if isinstance(value, list) and value and isinstance(value[0], list) else 0
        )
        shape = (3, columns)
    return reader.array(key, shape)
