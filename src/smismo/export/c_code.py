"""C99 from a controller description: one header, one source, no heap, no global state.

The interface is fixed (``SMISMO_NY`` measurements ``v, p_p, p_r`` and ``x_p`` when
scheduled, ``SMISMO_NR`` references, ``SMISMO_NU`` commands)::

    void smismo_controller_init(smismo_controller *c, const double y[SMISMO_NY],
                                const double r[SMISMO_NR], const double u[SMISMO_NU]);
    void smismo_controller_step(smismo_controller *c, const double y[SMISMO_NY],
                                const double r[SMISMO_NR], double u[SMISMO_NU]);

(``float`` in single precision). The step is the realisation's closed-loop sample
(:mod:`smismo.control.controller`) with its operations in the order of the compiled
kernel (:mod:`smismo.simulation.loop`; a predictive controller's, of its compiled loop,
:mod:`smismo.simulation.predictive`), so that in double precision the C computes the
kernel's numbers. The initialisation solves the bumpless-start equations as
:mod:`smismo.control.bumpless` does (the same pivots, Gram-Schmidt without normalisation
for the least-squares part, which needs no square roots): the code calls no library
function but ``sqrt``, in a predictive controller's solver. Compile it without
``-ffast-math`` (the plausibility check relies on NaN comparing false) and, to compute
the simulator's numbers to the last bit, with ``-ffp-contract=off``.

The source is the package's template ``templates/smismo_controller.c`` as it is, with the
text of its data header (:func:`controller_data`: the controller's type, sizes, offsets,
ranges and laws) in place of the line that includes it; the header is generated.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from smismo._atomic import write_text_atomic
from smismo.control.box_qp import TOLERANCE as BOX_TOLERANCE
from smismo.errors import ParameterError
from smismo.export._literals import (
    Precision,
    c_array,
    c_comment,
    c_literal,
    c_type,
    law_shapes,
    padded,
    template,
)
from smismo.export.description import ControllerDescription
from smismo.export.provenance import design_lines, interface_lines

__all__ = [
    "DATA",
    "HEADER",
    "SOLVER",
    "SOURCE",
    "CCode",
    "Precision",
    "controller_data",
    "description_digest",
    "generate_c",
    "write_c",
]

HEADER = "smismo_controller.h"
SOURCE = "smismo_controller.c"
"""The source: the package's template ``export/templates/smismo_controller.c``."""
DATA = "smismo_controller_data.h"
"""The template's data header, generated per controller (inlined into the source)."""
SOLVER = "smismo_predictive.c"
"""The predictive controllers' sample and solver: a template the source includes."""
_INCLUDE_DATA = f'#include "{DATA}"'
_INCLUDE_SOLVER = f'#if PREDICTIVE\n#include "{SOLVER}"\n#endif\n'
RANK_TOLERANCE = 1e-24
"""A column of the bumpless-start system whose squared norm falls below this share of its
original one in the Gram-Schmidt sweep is taken as dependent: the start cannot be solved
(the code then reports a fault)."""


class CCode(NamedTuple):
    """Generated C: the header's and the source's text."""

    header: str
    source: str


def generate_c(description: ControllerDescription, precision: Precision = "double") -> CCode:
    """The C header and source of ``description``.

    Parameters
    ----------
    description : ControllerDescription
    precision : {"double", "single"}
        The floating-point type of every quantity (``double`` or ``float``).
    """
    if description.controller.order == 1:
        raise ParameterError(
            "a controller with one state cannot be exported: its bumpless start (two command "
            "equations, one unknown) has no exact solution; orders 0 and 2 or more can"
        )
    if description.predictive is not None and precision != "double":
        raise ParameterError(
            f"{description.controller.name} is exported in double precision only: its "
            "programme's solver works to the tolerances of doubles"
        )
    real = c_type(precision)
    return CCode(_header(description, real, precision), _source(description, precision))


def description_digest(description: ControllerDescription) -> str:
    """SHA-256 (hex) of the description's JSON text, as ``controller.json`` holds it."""
    return hashlib.sha256(description.dumps().encode("utf-8")).hexdigest()


def write_c(code: CCode, folder: str | os.PathLike[str]) -> list[Path]:
    """Write the header and the source into ``folder`` (each atomically)."""
    target = Path(folder)
    return [
        write_text_atomic(target / HEADER, code.header),
        write_text_atomic(target / SOURCE, code.source),
    ]


# --- the header -----------------------------------------------------------------------


def _header(description: ControllerDescription, real: str, precision: Precision) -> str:
    order = description.controller.order
    ny = len(description.measurements)
    names = ", ".join(f"{s.name} [{s.unit}]" for s in description.measurements)
    unused = " (none: one unused entry)" if order == 0 else ""
    lines = [
        *design_lines(description),
        f"Arithmetic: {real} ({precision} precision).",
        "",
        "Call smismo_controller_init once with the measurements, the references and the valve",
        "command to hold (a bumpless start: the controller state that holds it at a steady",
        "state), then smismo_controller_step once per sample, every "
        f"{1e3 * description.controller.sample_time:g} ms.",
        "No heap, no global state: each controller lives in its own struct.",
        "",
        *interface_lines(description),
    ]
    solver = _solver_fields(description, real)
    return f"""{c_comment(lines)}
#ifndef SMISMO_CONTROLLER_H
#define SMISMO_CONTROLLER_H

#define SMISMO_NY {ny} /* measurements: {names} */
#define SMISMO_NR 2 /* references: v_ref [m/s], p_r_ref [Pa] */
#define SMISMO_NU 2 /* valve commands x_vp, x_vr [-], clipped to [-1, 1] */
#define SMISMO_NZ {order} /* controller states */{_moves(description)}
#define SMISMO_SAMPLE_TIME {c_literal(description.controller.sample_time, "double")} /* [s] */
/* SHA-256 of the controller.json this code was generated from */
#define SMISMO_DESCRIPTION_SHA256 "{description_digest(description)}"

/* One controller: its state, the last commands before clipping, the fault flag (and a
 * predictive controller's solver). */
typedef struct smismo_controller {{
    {real} z[{max(order, 1)}]; /* controller state{unused} */
    {real} u_raw[SMISMO_NU]; /* the last commands before clipping [-] */
    int fault; /* 1 after an input out of its plausible range, until init */{solver}
}} smismo_controller;

#ifdef __cplusplus
extern "C" {{
#endif

/* The bumpless start: the state that holds the command u at the steady state y, r. */
void smismo_controller_init(smismo_controller *c, const {real} y[SMISMO_NY],
                            const {real} r[SMISMO_NR], const {real} u[SMISMO_NU]);

/* One sample: the commands u for the measurements y and references r; the state advances. */
void smismo_controller_step(smismo_controller *c, const {real} y[SMISMO_NY],
                            const {real} r[SMISMO_NR], {real} u[SMISMO_NU]);

#ifdef __cplusplus
}}
#endif

#endif /* SMISMO_CONTROLLER_H */
"""


def _moves(description: ControllerDescription) -> str:
    if description.predictive is None:
        return ""
    return (
        f"\n#define SMISMO_NV {description.predictive.moves} /* the programme's variables: "
        "the two openings' moves at each sample of the horizon */"
    )


def _solver_fields(description: ControllerDescription, real: str) -> str:
    """The predictive controller's solver state in the struct (none for a linear one)."""
    if description.predictive is None:
        return ""
    return f"""
    /* the predictive controller's solver (its working set is kept from sample to sample) */
    int steps; /* the last sample's solver steps (-1: no programme, the free plan held) */
    unsigned long fallbacks; /* samples since init whose solver gave up (its step cap, or a
                                number not finite): the clipped unconstrained law */
    int held; /* the bounds held, the first of active[] */
    int active[SMISMO_NV]; /* the held bounds' variables, in the order of the factor */
    int side[SMISMO_NV]; /* per variable: +1 at its lower bound, -1 at its upper, 0 free */
    {real} multipliers[SMISMO_NV]; /* the held bounds' multipliers */
    {real} factor[SMISMO_NV][SMISMO_NV]; /* Cholesky factor of the held bounds' C' H^-1 C */
    {real} solution[SMISMO_NV]; /* the last programme's moves [-] */"""


# --- the source -----------------------------------------------------------------------


def controller_data(description: ControllerDescription, precision: Precision = "double") -> str:
    """The template's data header (``smismo_controller_data.h``): the controller's numbers."""
    real = c_type(precision)
    lines = [*design_lines(description), "", "Generated code: edit the description, not this file."]
    return f"""{c_comment(lines)}
#ifndef SMISMO_CONTROLLER_DATA_H
#define SMISMO_CONTROLLER_DATA_H

typedef {real} real; /* the arithmetic ({precision} precision) */
#define SCHEDULED {int(description.scheduled)} /* 1: the law is scheduled on x_p = y[3] */
#define PREDICTIVE {int(description.predictive is not None)} /* 1: a programme at each sample */
#define ZERO {c_literal(0.0, precision)}
#define ONE {c_literal(1.0, precision)}
#define TOLERANCE {c_literal(RANK_TOLERANCE, precision)} /* RANK_TOLERANCE of smismo's export */

{_constants(description, real, precision)}{_programme(description, precision)}

#endif /* SMISMO_CONTROLLER_DATA_H */"""


def _source(description: ControllerDescription, precision: Precision) -> str:
    """The template, its includes of the data header and the solver replaced by them.

    A linear controller's source leaves the solver out (with the lines around its include).
    """
    text = template(SOURCE)
    for line in (_INCLUDE_DATA, _INCLUDE_SOLVER):
        if text.count(line) != 1:
            raise AssertionError(f"the template {SOURCE} does not hold {line!r} once")
    solver = "" if description.predictive is None else template(SOLVER) + "\n"
    text = text.replace(_INCLUDE_SOLVER, solver)
    return text.replace(_INCLUDE_DATA, controller_data(description, precision))


def _constants(description: ControllerDescription, real: str, precision: Precision) -> str:
    controller = description.controller
    nz = max(controller.order, 1)
    grid_points = len(description.laws)
    low = np.array([bounds[0] for bounds in description.ranges.values()])
    high = np.array([bounds[1] for bounds in description.ranges.values()])
    blocks = [
        f"#define NG {grid_points} /* grid points of the schedule */",
        f"#define NZ {nz} /* array size of the state (at least 1) */",
        "#define NW 5 /* controller input w = [v, p_p, p_r, v_ref, p_r_ref] - offsets */",
        "",
        *(
            [
                "/* Grid of the schedule: piston positions [m]. */",
                f"static const {real} GRID[NG] = {c_array(description.grid, precision)};",
                "",
            ]
            if description.scheduled
            else []
        ),
        "/* Operating-point offsets: y_0 = [v, p_p, p_r] [m/s, Pa, Pa], r_0 = [v, p_r],",
        " * u_0 = [x_vp, x_vr] [-]. */",
        f"static const {real} Y0[3] = {c_array(controller.measurement_offset, precision)};",
        f"static const {real} R0[2] = {c_array(controller.reference_offset, precision)};",
        f"static const {real} U0[2] = {c_array(controller.command_offset, precision)};",
        f"static const {real} LIMIT = {c_literal(1.0, precision)}; /* valve limit [-] */",
        f"static const {real} SAFE[2] = {c_array(np.array(description.safe_command), precision)};",
        "",
        "/* Row weights of the fixed-point equations of the bumpless start (powers of two). */",
        f"static const {real} WEIGHT[NZ] = "
        f"{c_array(padded(controller.start_weights(), (nz,)), precision)};",
        "",
        "/* Plausible ranges of the inputs, in the order y then r (SI units). */",
        f"static const {real} LOW[SMISMO_NY + SMISMO_NR] = {c_array(low, precision)};",
        f"static const {real} HIGH[SMISMO_NY + SMISMO_NR] = {c_array(high, precision)};",
        "",
        "/* The matrices of the law at one position:",
        " * u_raw = u_0 + C z + D w, z <- A z + B w + E (u - u_raw). */",
        "typedef struct law {",
        f"    {real} a[NZ][NZ];",
        f"    {real} b[NZ][NW];",
        f"    {real} c[2][NZ];",
        f"    {real} d[2][NW];",
        f"    {real} e[NZ][2];",
        "} law;",
        "",
        "/* The law at each grid point. */",
        f"static const law LAWS[NG] = {_laws(description, nz, precision)};",
    ]
    return "\n".join(blocks)


def _laws(description: ControllerDescription, nz: int, precision: Precision) -> str:
    """The initialiser of ``LAWS``: each grid point's five matrices, commented."""
    shapes = law_shapes(nz)
    items = []
    for law, position in zip(description.laws, description.grid, strict=True):
        where = f"x_p = {position:.6g} m" if description.scheduled else "the only one"
        matrices = ",\n".join(
            f"        /* {name.upper()} */ "
            + c_array(padded(getattr(law, name), shape), precision, "        ")
            for name, shape in shapes.items()
        )
        items.append(f"    {{ /* {where} */\n{matrices}\n    }}")
    return "{\n" + ",\n".join(items) + "\n}"


def _programme(description: ControllerDescription, precision: Precision) -> str:
    """A predictive controller's sample and programme (none for a linear one)."""
    law = description.predictive
    if law is None:
        return ""
    controller = description.controller
    arrays = {
        "ESTIMATE[3][NZ + NW]": controller.estimate,
        "STEADY_COMMAND[2][2]": law.steady_command,
        "STEADY_STATE[5][2]": law.steady_state,
        "LQI_GAIN[2][5]": law.lqi_gain,
        "FREE_PLAN[NV][5]": law.free_plan,
        "INVERSE[NV][NV]": law.inverse_hessian,
    }
    blocks = [
        "",
        "",
        "/* The predictive controller (smismo.control.mpc): its horizon's moves, the solver's",
        " * step cap and its tolerance for a violated bound [-], the state estimate on [z, w],",
        " * xi_s and u_s per unit of r - r_0, the LQI gain, the free plan -H^-1 F and H^-1. */",
        "#define NV SMISMO_NV",
        f"#define STEP_CAP {law.step_cap}",
        f"#define BOX_TOLERANCE {c_literal(BOX_TOLERANCE, precision)}",
        *(
            f"static const real {name} = {c_array(np.asarray(values), precision)};"
            for name, values in arrays.items()
        ),
    ]
    return "\n".join(blocks)
