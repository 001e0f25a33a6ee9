"""IEC 61131-3 Structured Text from a controller description: one function block.

Plain IEC 61131-3 (no vendor extensions): ``VAR_INPUT`` the measurements, the references,
an ``init`` flag and the command to hold at the start; ``VAR_OUTPUT`` the commands, the
commands before clipping and a ``fault`` flag; the law as ``VAR CONSTANT`` arrays;
``LREAL`` arithmetic. Called once per sample: with ``init`` TRUE it computes the bumpless
start (and outputs the held command), else one sample. The statements are those of the
generated C (:mod:`smismo.export.c_code`) in the same order, so on an IEEE-754 PLC the block
computes the C's numbers.

The block is the package's template ``templates/smismo_controller.st`` as it is, with the
controller's own lines in place of its marked comments: the header, the inputs, the
constants (sizes, offsets, ranges, laws) and the statements that gather the inputs; a
predictive controller's block also takes the marked parts of ``smismo_predictive.st`` (its
outputs ``solver_steps`` and ``fallback``, its working set, start and sample).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from smismo._atomic import write_text_atomic
from smismo.control.box_qp import TOLERANCE as BOX_TOLERANCE
from smismo.errors import ParameterError
from smismo.export._literals import law_shapes, padded, st_array, st_comment, st_literal, template
from smismo.export.c_code import RANK_TOLERANCE
from smismo.export.description import ControllerDescription
from smismo.export.provenance import design_lines, interface_lines

__all__ = [
    "BLOCK",
    "FILE",
    "generate_structured_text",
    "st_literal",
    "write_structured_text",
]

BLOCK = "SmismoController"
"""The function block's name."""
FILE = "smismo_controller.st"
PREDICTIVE_FILE = "smismo_predictive.st"
"""The template of what a predictive controller's block adds."""


def generate_structured_text(description: ControllerDescription) -> str:
    """The function block's source text: the template with the controller's own lines.

    A predictive controller's block adds the parts of the template
    ``smismo_predictive.st`` (its outputs, variables, start and sample, which replaces the
    linear sample).
    """
    controller = description.controller
    if controller.order == 1:
        raise ParameterError(
            "a controller with one state cannot be exported: its bumpless start has no "
            "exact solution"
        )
    text = template(FILE)
    parts = _predictive_parts() if description.predictive is not None else {}
    head, inner, tail = _marked(text, "sample", FILE)
    if parts:  # the predictive sample in place of the linear one
        inner = f"\n{parts.pop('sample')}\n    "
    text = _drop_lines(head + inner + tail, (_marker("begin sample"), _marker("end sample")))
    regions = {**_regions(description), **{name: "" for name in _OPTIONAL}, **parts}
    for marker, lines in regions.items():
        line = _marker(marker)
        if text.count(line) != 1:
            raise AssertionError(f"the template {FILE} does not hold {line} once")
        start = text.rfind("\n", 0, text.index(line)) + 1
        stop = text.index("\n", start) + 1
        text = text[:start] + (lines + "\n" if lines else "") + text[stop:]
    return text


_OPTIONAL = ("outputs", "variables", "start")
"""The marked places of the template that only a predictive controller fills."""


def _marker(name: str) -> str:
    return f"(* smismo: {name} *)"


def _drop_lines(text: str, markers: tuple[str, ...]) -> str:
    """``text`` without the lines that hold ``markers``."""
    return "".join(line for line in text.splitlines(keepends=True) if line.strip() not in markers)


def _marked(text: str, name: str, file: str) -> tuple[str, str, str]:
    """``text`` split at the markers of part ``name``: head, inside, tail.

    The head ends with the ``begin`` marker, the tail starts with the ``end`` marker.

    Raises
    ------
    AssertionError
        If the template ``file`` does not mark the part once.
    """
    begin, end = _marker(f"begin {name}"), _marker(f"end {name}")
    if text.count(begin) != 1 or text.count(end) != 1:
        raise AssertionError(f"the template {file} does not mark {name} once")
    head, rest = text.split(begin, 1)
    inner, tail = rest.split(end, 1)
    return head + begin, inner, end + tail


def _predictive_parts() -> dict[str, str]:
    """The marked parts of ``smismo_predictive.st``: outputs, variables, start, sample."""
    text = template(PREDICTIVE_FILE)
    parts = {}
    for name in (*_OPTIONAL, "sample"):
        inner = _marked(text, name, PREDICTIVE_FILE)[1]
        lines = inner.splitlines()[1:-1]  # the marker lines' own ends and indents
        parts[name] = "\n".join(lines)
    return parts


def _regions(description: ControllerDescription) -> dict[str, str]:
    """The controller's own lines, by the template comment they replace."""
    controller = description.controller
    nz = max(controller.order, 1)
    laws = description.laws
    ng = len(laws)
    ny = len(description.measurements)
    low = [bounds[0] for bounds in description.ranges.values()]
    high = [bounds[1] for bounds in description.ranges.values()]

    def stacked(name: str, shape: tuple[int, int]) -> str:
        return st_array(np.stack([padded(getattr(law, name), shape) for law in laws]))

    units = {s.name: ("-" if s.unit == "1" else s.unit) for s in description.inputs}
    inputs = [f"    {s.name} : LREAL; (* [{units[s.name]}] {s.description} *)"
              for s in description.inputs]  # fmt: skip
    header = st_comment(
        [
            *design_lines(description),
            "",
            "Call once per sample, every "
            f"{1e3 * controller.sample_time:g} ms. With init TRUE (the first call) it computes "
            "the bumpless start, the controller state that holds hold_x_vp, hold_x_vr at the "
            "steady state of its inputs, and outputs that command, without a sample; from the "
            "next call on, with init FALSE, each call is one sample (as the C's "
            "smismo_controller_init at one sample and smismo_controller_step from the next). "
            "A command to hold outside [-1, 1] is a fault, as an implausible input is.",
            *_solver_lines(description),
            "",
            *interface_lines(description),
        ]
    )
    constants = [
        f"    TOP : INT := {nz - 1}; (* the last index of the state (arrays of at least one) *)",
        f"    ORDER : INT := {controller.order}; (* the number of controller states *)",
        f"    NY_TOP : INT := {ny + 1}; (* the last index of the inputs y *)",
        f"    NG_TOP : INT := {ng - 1}; (* the last grid point of the schedule *)",
        f"    SCHEDULED : BOOL := {'TRUE' if description.scheduled else 'FALSE'};",
        f"    GRID : ARRAY[0..{ng - 1}] OF LREAL := {st_array(description.grid)};",
        f"    Y0 : ARRAY[0..2] OF LREAL := {st_array(controller.measurement_offset)};",
        f"    R0 : ARRAY[0..1] OF LREAL := {st_array(controller.reference_offset)};",
        f"    U0 : ARRAY[0..1] OF LREAL := {st_array(controller.command_offset)};",
        f"    SAFE : ARRAY[0..1] OF LREAL := {st_array(np.array(description.safe_command))};",
        f"    LOW : ARRAY[0..{ny + 1}] OF LREAL := {st_array(np.array(low))};",
        f"    HIGH : ARRAY[0..{ny + 1}] OF LREAL := {st_array(np.array(high))};",
        f"    WEIGHT : ARRAY[0..{nz - 1}] OF LREAL := "
        f"{st_array(padded(controller.start_weights(), (nz,)))};",
        *(
            f"    LAW_{name.upper()} : ARRAY[0..{ng - 1}, 0..{shape[0] - 1}, 0..{shape[1] - 1}] "
            f"OF LREAL := {stacked(name, shape)};"
            for name, shape in law_shapes(nz).items()
        ),
        f"    TOLERANCE : LREAL := {st_literal(RANK_TOLERANCE)};",
    ]
    load = [f"    y[{i}] := {s.name};" for i, s in enumerate(description.inputs)]
    load.append(f"    x := {'x_p' if description.scheduled else '0.0'};")
    return {
        "header": header,
        "inputs": "\n".join(inputs),
        "constants": "\n".join([*constants, *_programme(description)]),
        "load": "\n".join(load),
    }


def write_structured_text(text: str, folder: str | os.PathLike[str]) -> Path:
    """Write the function block into ``folder`` (atomically)."""
    return write_text_atomic(Path(folder) / FILE, text)


def _programme(description: ControllerDescription) -> list[str]:
    """A predictive controller's constants: its programme's (none for a linear one)."""
    law = description.predictive
    if law is None:
        return []
    order, top = description.controller.order, law.moves - 1
    arrays = {
        f"ESTIMATE : ARRAY[0..2, 0..{order + 4}]": description.controller.estimate,
        "STEADY_COMMAND : ARRAY[0..1, 0..1]": law.steady_command,
        "STEADY_STATE : ARRAY[0..4, 0..1]": law.steady_state,
        "LQI_GAIN : ARRAY[0..1, 0..4]": law.lqi_gain,
        f"FREE_PLAN : ARRAY[0..{top}, 0..4]": law.free_plan,
        f"INVERSE : ARRAY[0..{top}, 0..{top}]": law.inverse_hessian,
    }
    return [
        f"    NV_TOP : INT := {top}; (* the programme's last variable: 2 openings x N samples *)",
        f"    STEP_CAP : INT := {law.step_cap}; (* the solver's most steps per sample *)",
        f"    BOX_TOLERANCE : LREAL := {st_literal(BOX_TOLERANCE)}; (* a violated bound [-] *)",
        *(f"    {name} OF LREAL := {st_array(values)};" for name, values in arrays.items()),
    ]


def _solver_lines(description: ControllerDescription) -> list[str]:
    """What a predictive controller's block says of its solver's outputs (none if linear)."""
    if description.predictive is None:
        return []
    return [
        "",
        "Beside the commands, solver_steps is the programme's solver steps at the last "
        "sample (-1: the free plan kept the valve limits, no programme), and fallback is "
        f"TRUE where the solver gave up (its cap of {description.predictive.step_cap} steps, "
        "or a number not finite) and the sample commanded the clipped unconstrained LQI.",
    ]
