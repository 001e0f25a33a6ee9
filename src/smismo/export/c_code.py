"""C99 from a controller description: one header, one source, no heap, no global state.

The interface is fixed (``SMISMO_NY`` measurements ``v, p_p, p_r`` and ``x_p`` when
scheduled, ``SMISMO_NR`` references, ``SMISMO_NU`` commands)::

    void smismo_controller_init(smismo_controller *c, const double y[SMISMO_NY],
                                const double r[SMISMO_NR], const double u[SMISMO_NU]);
    void smismo_controller_step(smismo_controller *c, const double y[SMISMO_NY],
                                const double r[SMISMO_NR], double u[SMISMO_NU]);

(``float`` in single precision). The step is the realisation's closed-loop sample
(:mod:`smismo.control.controller`) with its operations in the order of the compiled
kernel (:mod:`smismo.simulation.loop`), so that in double precision the C computes the
kernel's numbers. The initialisation solves the bumpless-start equations as
:mod:`smismo.control.bumpless` does (the same pivots, Gram-Schmidt without normalisation
for the least-squares part, which needs no square roots): the code calls no library
function at all. Compile it without ``-ffast-math`` (the plausibility check relies on NaN
comparing false) and, to compute the simulator's numbers to the last bit, with
``-ffp-contract=off``.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from smismo._atomic import write_text_atomic
from smismo.errors import ParameterError
from smismo.export._literals import Precision, c_array, c_comment, c_literal, padded
from smismo.export.description import ControllerDescription
from smismo.export.provenance import design_lines, interface_lines

__all__ = ["HEADER", "SOURCE", "CCode", "Precision", "description_digest", "generate_c", "write_c"]

HEADER = "smismo_controller.h"
SOURCE = "smismo_controller.c"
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
    real = "double" if precision == "double" else "float"
    return CCode(_header(description, real, precision), _source(description, real, precision))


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
    return f"""{c_comment(lines)}
#ifndef SMISMO_CONTROLLER_H
#define SMISMO_CONTROLLER_H

#define SMISMO_NY {ny} /* measurements: {names} */
#define SMISMO_NR 2 /* references: v_ref [m/s], p_r_ref [Pa] */
#define SMISMO_NU 2 /* valve commands x_vp, x_vr [-], clipped to [-1, 1] */
#define SMISMO_NZ {order} /* controller states */
#define SMISMO_SAMPLE_TIME {c_literal(description.controller.sample_time, "double")} /* [s] */
/* SHA-256 of the controller.json this code was generated from */
#define SMISMO_DESCRIPTION_SHA256 "{description_digest(description)}"

/* One controller: its state, the last commands before clipping and the fault flag. */
typedef struct smismo_controller {{
    {real} z[{max(order, 1)}]; /* controller state{unused} */
    {real} u_raw[SMISMO_NU]; /* the last commands before clipping [-] */
    int fault; /* 1 after an input out of its plausible range, until init */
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


# --- the source -----------------------------------------------------------------------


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
    shapes = {"a": (nz, nz), "b": (nz, 5), "c": (2, nz), "d": (2, 5), "e": (nz, 2)}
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


def _law_at(description: ControllerDescription, real: str, precision: Precision) -> str:
    """``law_at``: the law at a position (the one law of a fixed controller)."""
    if not description.scheduled:
        return f"""/* The law in use (a fixed controller has one). */
static const law *law_at({real} x, law *scratch)
{{
    (void)x;
    (void)scratch;
    return &LAWS[0];
}}"""
    one = c_literal(1.0, precision)
    return f"""/* The law at piston position x [m]: (1 - t) M[j] + t M[j + 1] between the grid
 * points around x, the end points' beyond the grid. */
static const law *law_at({real} x, law *out)
{{
    int j = 0, p, q;
    {real} t;
    if (x < GRID[0]) x = GRID[0];
    if (x > GRID[NG - 1]) x = GRID[NG - 1];
    while (j < NG - 2 && x >= GRID[j + 1]) ++j;
    t = (x - GRID[j]) / (GRID[j + 1] - GRID[j]);
    for (p = 0; p < NZ; ++p) {{
        for (q = 0; q < NZ; ++q)
            out->a[p][q] = ({one} - t) * LAWS[j].a[p][q] + t * LAWS[j + 1].a[p][q];
        for (q = 0; q < NW; ++q)
            out->b[p][q] = ({one} - t) * LAWS[j].b[p][q] + t * LAWS[j + 1].b[p][q];
        for (q = 0; q < 2; ++q)
            out->e[p][q] = ({one} - t) * LAWS[j].e[p][q] + t * LAWS[j + 1].e[p][q];
    }}
    for (p = 0; p < 2; ++p) {{
        for (q = 0; q < NZ; ++q)
            out->c[p][q] = ({one} - t) * LAWS[j].c[p][q] + t * LAWS[j + 1].c[p][q];
        for (q = 0; q < NW; ++q)
            out->d[p][q] = ({one} - t) * LAWS[j].d[p][q] + t * LAWS[j + 1].d[p][q];
    }}
    return out;
}}"""


def _source(description: ControllerDescription, real: str, precision: Precision) -> str:
    scheduled = description.scheduled
    zero, one = c_literal(0.0, precision), c_literal(1.0, precision)
    tolerance = c_literal(RANK_TOLERANCE, precision)
    lines = [*design_lines(description), "", "Generated code: edit the description, not this file."]
    position = "y[3]" if scheduled else zero
    return f"""{c_comment(lines)}
#include "{HEADER}"

{_constants(description, real, precision)}

{_law_at(description, real, precision)}

/* 1 if every input is a number within its plausible range (NaN compares false). */
static int plausible(const {real} y[SMISMO_NY], const {real} r[SMISMO_NR])
{{
    int i;
    for (i = 0; i < SMISMO_NY; ++i)
        if (!(y[i] >= LOW[i] && y[i] <= HIGH[i])) return 0;
    for (i = 0; i < SMISMO_NR; ++i)
        if (!(r[i] >= LOW[SMISMO_NY + i] && r[i] <= HIGH[SMISMO_NY + i])) return 0;
    return 1;
}}

/* w = [y - y_0; r - r_0]. */
static void deviations(const {real} y[SMISMO_NY], const {real} r[SMISMO_NR], {real} w[NW])
{{
    w[0] = y[0] - Y0[0];
    w[1] = y[1] - Y0[1];
    w[2] = y[2] - Y0[2];
    w[3] = r[0] - R0[0];
    w[4] = r[1] - R0[1];
}}

static void hold_safe(smismo_controller *c, {real} u[SMISMO_NU])
{{
    c->fault = 1;
    u[0] = SAFE[0];
    u[1] = SAFE[1];
    c->u_raw[0] = SAFE[0];
    c->u_raw[1] = SAFE[1];
}}

void smismo_controller_init(smismo_controller *c, const {real} y[SMISMO_NY],
                            const {real} r[SMISMO_NR], const {real} u[SMISMO_NU])
{{
    /* The bumpless start (smismo.control.bumpless): C z = u - u_0 - D w exactly, the fixed
     * point W (I - A) z = W B w in the least-squares sense, by direct elimination:
     * complete pivoting on the two command rows picks the states j1, j2 they fix; the
     * other states solve the reduced least-squares problem by modified Gram-Schmidt
     * without normalisation (q_k orthogonal, m = q_k . q_k, R unit upper triangular). */
    law scratch;
    const law *now;
    {real} w[NW], fixed[NZ][NZ], target[NZ], g[2], scale[NZ], reduced[NZ], q[NZ][NZ];
    {real} rhs[NZ], slope1[NZ], slope2[NZ], coefficient[NZ], upper[NZ][NZ], norm[NZ];
    {real} free_z[NZ], a1, a2, factor, best, value, m, s;
    int free_index[NZ], i, j, k, nf = 0, i1 = 0, j1 = 0, j2 = 0, other;
    c->fault = 0;
    c->u_raw[0] = u[0];
    c->u_raw[1] = u[1];
    for (k = 0; k < NZ; ++k) c->z[k] = {zero};
    if (!plausible(y, r) || !(u[0] >= -LIMIT && u[0] <= LIMIT)
        || !(u[1] >= -LIMIT && u[1] <= LIMIT)) {{
        c->fault = 1; /* an implausible input, or a command outside the valves' range */
        return;
    }}
    if (SMISMO_NZ == 0) return;
    deviations(y, r, w);
    now = law_at({position}, &scratch);
    for (i = 0; i < NZ; ++i) {{
        for (k = 0; k < NZ; ++k)
            fixed[i][k] = WEIGHT[i] * ((i == k ? {one} : {zero}) - now->a[i][k]);
        s = {zero};
        for (k = 0; k < NW; ++k) s += now->b[i][k] * w[k];
        target[i] = WEIGHT[i] * s;
    }}
    for (i = 0; i < 2; ++i) {{
        s = {zero};
        for (k = 0; k < NW; ++k) s += now->d[i][k] * w[k];
        g[i] = (u[i] - U0[i]) - s;
    }}
    /* Each column measured against its largest entry; complete pivoting, first of ties. */
    for (k = 0; k < NZ; ++k) {{
        best = {zero};
        for (i = 0; i < NZ; ++i) {{
            value = fixed[i][k] < {zero} ? -fixed[i][k] : fixed[i][k];
            if (value > best) best = value;
        }}
        for (i = 0; i < 2; ++i) {{
            value = now->c[i][k] < {zero} ? -now->c[i][k] : now->c[i][k];
            if (value > best) best = value;
        }}
        scale[k] = best > {zero} ? best : {one};
    }}
    best = -{one};
    for (i = 0; i < 2; ++i)
        for (k = 0; k < NZ; ++k) {{
            value = (now->c[i][k] < {zero} ? -now->c[i][k] : now->c[i][k]) / scale[k];
            if (value > best) {{
                best = value;
                i1 = i;
                j1 = k;
            }}
        }}
    if (!(best > {zero})) {{ /* the command rows are zero: no start holds the command */
        c->fault = 1;
        return;
    }}
    other = 1 - i1;
    factor = now->c[other][j1] / now->c[i1][j1];
    for (k = 0; k < NZ; ++k) reduced[k] = now->c[other][k] - factor * now->c[i1][k];
    best = -{one};
    for (k = 0; k < NZ; ++k) {{
        if (k == j1) continue;
        value = (reduced[k] < {zero} ? -reduced[k] : reduced[k]) / scale[k];
        if (value > best) {{
            best = value;
            j2 = k;
        }}
    }}
    if (!(best > {zero})) {{ /* dependent command rows */
        c->fault = 1;
        return;
    }}
    for (k = 0; k < NZ; ++k)
        if (k != j1 && k != j2) free_index[nf++] = k;
    /* z_j2 = a2 + slope2 . z_free, z_j1 = a1 + slope1 . z_free */
    a2 = (g[other] - factor * g[i1]) / reduced[j2];
    a1 = (g[i1] - now->c[i1][j2] * a2) / now->c[i1][j1];
    for (k = 0; k < nf; ++k) {{
        slope2[k] = -reduced[free_index[k]] / reduced[j2];
        slope1[k] = (-now->c[i1][free_index[k]] - now->c[i1][j2] * slope2[k]) / now->c[i1][j1];
    }}
    for (i = 0; i < NZ; ++i) {{
        for (k = 0; k < nf; ++k)
            q[i][k] = fixed[i][free_index[k]] + fixed[i][j1] * slope1[k] + fixed[i][j2] * slope2[k];
        rhs[i] = target[i] - fixed[i][j1] * a1 - fixed[i][j2] * a2;
    }}
    for (k = 0; k < nf; ++k) {{
        norm[k] = {zero};
        for (i = 0; i < NZ; ++i) norm[k] += q[i][k] * q[i][k];
        for (j = 0; j < nf; ++j) upper[k][j] = {zero};
    }}
    for (k = 0; k < nf; ++k) {{
        m = {zero};
        for (i = 0; i < NZ; ++i) m += q[i][k] * q[i][k];
        if (!(m > {tolerance} * norm[k])) {{ /* dependent columns: no unique start */
            c->fault = 1;
            return;
        }}
        for (j = k + 1; j < nf; ++j) {{
            s = {zero};
            for (i = 0; i < NZ; ++i) s += q[i][k] * q[i][j];
            upper[k][j] = s / m;
            for (i = 0; i < NZ; ++i) q[i][j] -= upper[k][j] * q[i][k];
        }}
        s = {zero};
        for (i = 0; i < NZ; ++i) s += q[i][k] * rhs[i];
        coefficient[k] = s / m;
        for (i = 0; i < NZ; ++i) rhs[i] -= coefficient[k] * q[i][k];
    }}
    for (k = nf - 1; k >= 0; --k) {{
        s = coefficient[k];
        for (j = k + 1; j < nf; ++j) s -= upper[k][j] * free_z[j];
        free_z[k] = s;
    }}
    s = {zero};
    for (k = 0; k < nf; ++k) s += slope1[k] * free_z[k];
    c->z[j1] = a1 + s;
    s = {zero};
    for (k = 0; k < nf; ++k) s += slope2[k] * free_z[k];
    c->z[j2] = a2 + s;
    for (k = 0; k < nf; ++k) c->z[free_index[k]] = free_z[k];
}}

void smismo_controller_step(smismo_controller *c, const {real} y[SMISMO_NY],
                            const {real} r[SMISMO_NR], {real} u[SMISMO_NU])
{{
    law scratch;
    const law *now;
    {real} w[NW], next[NZ];
    int i, j, m;
    if (c->fault || !plausible(y, r)) {{
        hold_safe(c, u);
        return;
    }}
    deviations(y, r, w);
    now = law_at({position}, &scratch);
    for (j = 0; j < 2; ++j) {{
        c->u_raw[j] = U0[j];
        for (i = 0; i < SMISMO_NZ; ++i) c->u_raw[j] += now->c[j][i] * c->z[i];
        for (i = 0; i < NW; ++i) c->u_raw[j] += now->d[j][i] * w[i];
        u[j] = c->u_raw[j] < -LIMIT ? -LIMIT : c->u_raw[j];
        u[j] = u[j] > LIMIT ? LIMIT : u[j];
    }}
    if (!(c->u_raw[0] - c->u_raw[0] == {zero} && c->u_raw[1] - c->u_raw[1] == {zero})) {{
        hold_safe(c, u); /* the state overflowed: a command that is no number */
        return;
    }}
    for (i = 0; i < SMISMO_NZ; ++i) {{
        next[i] = {zero};
        for (m = 0; m < SMISMO_NZ; ++m) next[i] += now->a[i][m] * c->z[m];
        for (m = 0; m < NW; ++m) next[i] += now->b[i][m] * w[m];
        for (j = 0; j < 2; ++j) next[i] += now->e[i][j] * (u[j] - c->u_raw[j]);
    }}
    for (i = 0; i < SMISMO_NZ; ++i) c->z[i] = next[i];
}}
"""
