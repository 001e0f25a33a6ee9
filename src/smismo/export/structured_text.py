"""IEC 61131-3 Structured Text from a controller description: one function block.

Plain IEC 61131-3 (no vendor extensions): ``VAR_INPUT`` the measurements, the references,
an ``init`` flag and the command to hold at the start; ``VAR_OUTPUT`` the commands, the
commands before clipping and a ``fault`` flag; the law as ``VAR CONSTANT`` arrays;
``LREAL`` arithmetic. Called once per sample: with ``init`` TRUE it computes the bumpless
start (and outputs the held command), else one sample. The statements are those of the
generated C (:mod:`smismo.export.c_code`) in the same order, so on an IEEE-754 PLC the block
computes the C's numbers.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from smismo._atomic import write_text_atomic
from smismo.errors import ParameterError
from smismo.export._literals import padded, st_array, st_comment, st_literal
from smismo.export.c_code import RANK_TOLERANCE
from smismo.export.description import ControllerDescription
from smismo.export.provenance import design_lines, interface_lines

__all__ = ["BLOCK", "FILE", "generate_structured_text", "st_literal", "write_structured_text"]

BLOCK = "SmismoController"
"""The function block's name."""
FILE = "smismo_controller.st"


def generate_structured_text(description: ControllerDescription) -> str:
    """The function block's source text."""
    controller = description.controller
    order = controller.order
    if order == 1:
        raise ParameterError(
            "a controller with one state cannot be exported: its bumpless start has no "
            "exact solution"
        )
    nz = max(order, 1)
    laws = description.laws
    ng = len(laws)
    top = nz - 1
    ny = len(description.measurements)
    scheduled = description.scheduled
    low = [bounds[0] for bounds in description.ranges.values()]
    high = [bounds[1] for bounds in description.ranges.values()]

    def stacked(name: str, shape: tuple[int, int]) -> str:
        return st_array(np.stack([padded(getattr(law, name), shape) for law in laws]))

    signals = (*description.inputs, *description.commands)
    units = {s.name: ("-" if s.unit == "1" else s.unit) for s in signals}
    inputs = "\n".join(
        f"    {s.name} : LREAL; (* [{units[s.name]}] {s.description} *)" for s in description.inputs
    )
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
            "",
            *interface_lines(description),
        ]
    )
    position = "x_p" if scheduled else "0.0"
    blend = _blend(ng, nz) if scheduled else _copy(nz)
    return f"""{header}
FUNCTION_BLOCK {BLOCK}
VAR_INPUT
{inputs}
    init : BOOL; (* TRUE: compute the bumpless start *)
    hold_x_vp : LREAL; (* [-] the piston-side opening to hold at the start *)
    hold_x_vr : LREAL; (* [-] the rod-side opening to hold at the start *)
END_VAR
VAR_OUTPUT
    x_vp : LREAL; (* [-] {description.commands[0].description}, clipped to [-1, 1] *)
    x_vr : LREAL; (* [-] {description.commands[1].description}, clipped to [-1, 1] *)
    x_vp_raw : LREAL; (* [-] the piston-side command before clipping *)
    x_vr_raw : LREAL; (* [-] the rod-side command before clipping *)
    fault : BOOL; (* TRUE after an implausible input, until the next init *)
END_VAR
VAR
    z : ARRAY[0..{top}] OF LREAL; (* controller state *)
    y : ARRAY[0..{ny + 1}] OF LREAL; (* the inputs: measurements, then references *)
    w : ARRAY[0..4] OF LREAL; (* [v, p_p, p_r, v_ref, p_r_ref] - operating point *)
    next_z : ARRAY[0..{top}] OF LREAL;
    now_a : ARRAY[0..{top}, 0..{top}] OF LREAL; (* the law in use *)
    now_b : ARRAY[0..{top}, 0..4] OF LREAL;
    now_c : ARRAY[0..1, 0..{top}] OF LREAL;
    now_d : ARRAY[0..1, 0..4] OF LREAL;
    now_e : ARRAY[0..{top}, 0..1] OF LREAL;
    raw : ARRAY[0..1] OF LREAL;
    u : ARRAY[0..1] OF LREAL;
    fixed : ARRAY[0..{top}, 0..{top}] OF LREAL; (* bumpless start *)
    target : ARRAY[0..{top}] OF LREAL;
    g : ARRAY[0..1] OF LREAL;
    scale : ARRAY[0..{top}] OF LREAL;
    reduced : ARRAY[0..{top}] OF LREAL;
    q : ARRAY[0..{top}, 0..{top}] OF LREAL;
    rhs : ARRAY[0..{top}] OF LREAL;
    slope1 : ARRAY[0..{top}] OF LREAL;
    slope2 : ARRAY[0..{top}] OF LREAL;
    coefficient : ARRAY[0..{top}] OF LREAL;
    upper : ARRAY[0..{top}, 0..{top}] OF LREAL;
    norm : ARRAY[0..{top}] OF LREAL;
    free_z : ARRAY[0..{top}] OF LREAL;
    free_index : ARRAY[0..{top}] OF INT;
    a1, a2, factor, best, value, m, s, t, x : LREAL;
    i, j, k, p, nf, i1, j1, j2, other, lower : INT;
    plausible, solved : BOOL;
END_VAR
VAR CONSTANT
    GRID : ARRAY[0..{ng - 1}] OF LREAL := {st_array(description.grid)};
    Y0 : ARRAY[0..2] OF LREAL := {st_array(controller.measurement_offset)};
    R0 : ARRAY[0..1] OF LREAL := {st_array(controller.reference_offset)};
    U0 : ARRAY[0..1] OF LREAL := {st_array(controller.command_offset)};
    SAFE : ARRAY[0..1] OF LREAL := {st_array(np.array(description.safe_command))};
    LOW : ARRAY[0..{ny + 1}] OF LREAL := {st_array(np.array(low))};
    HIGH : ARRAY[0..{ny + 1}] OF LREAL := {st_array(np.array(high))};
    WEIGHT : ARRAY[0..{top}] OF LREAL := {st_array(padded(controller.start_weights(), (nz,)))};
    LAW_A : ARRAY[0..{ng - 1}, 0..{top}, 0..{top}] OF LREAL := {stacked("a", (nz, nz))};
    LAW_B : ARRAY[0..{ng - 1}, 0..{top}, 0..4] OF LREAL := {stacked("b", (nz, 5))};
    LAW_C : ARRAY[0..{ng - 1}, 0..1, 0..{top}] OF LREAL := {stacked("c", (2, nz))};
    LAW_D : ARRAY[0..{ng - 1}, 0..1, 0..4] OF LREAL := {stacked("d", (2, 5))};
    LAW_E : ARRAY[0..{ng - 1}, 0..{top}, 0..1] OF LREAL := {stacked("e", (nz, 2))};
    LIMIT : LREAL := 1.0; (* valve limit [-] *)
    TOLERANCE : LREAL := {st_literal(RANK_TOLERANCE)};
END_VAR
{_body(description, order, top, ny, position, blend)}
END_FUNCTION_BLOCK
"""


def _copy(nz: int) -> str:
    """The one law of a fixed controller into the law in use."""
    top = nz - 1
    return f"""    FOR p := 0 TO {top} DO
        FOR k := 0 TO {top} DO
            now_a[p, k] := LAW_A[0, p, k];
        END_FOR;
        FOR k := 0 TO 4 DO
            now_b[p, k] := LAW_B[0, p, k];
        END_FOR;
        FOR k := 0 TO 1 DO
            now_e[p, k] := LAW_E[0, p, k];
        END_FOR;
    END_FOR;
    FOR p := 0 TO 1 DO
        FOR k := 0 TO {top} DO
            now_c[p, k] := LAW_C[0, p, k];
        END_FOR;
        FOR k := 0 TO 4 DO
            now_d[p, k] := LAW_D[0, p, k];
        END_FOR;
    END_FOR;"""


def _blend(ng: int, nz: int) -> str:
    """The law at the position ``x``: linear between the grid points, held at the ends."""
    top = nz - 1
    terms = {
        name: f"now_{name}[p, k] := (1.0 - t) * LAW_{name.upper()}[lower, p, k] "
        f"+ t * LAW_{name.upper()}[lower + 1, p, k];"
        for name in "abcde"
    }
    return f"""    IF x < GRID[0] THEN
        x := GRID[0];
    END_IF;
    IF x > GRID[{ng - 1}] THEN
        x := GRID[{ng - 1}];
    END_IF;
    lower := 0;
    FOR k := 1 TO {ng - 2} DO
        IF lower = k - 1 AND x >= GRID[k] THEN
            lower := k;
        END_IF;
    END_FOR;
    t := (x - GRID[lower]) / (GRID[lower + 1] - GRID[lower]);
    FOR p := 0 TO {top} DO
        FOR k := 0 TO {top} DO
            {terms["a"]}
        END_FOR;
        FOR k := 0 TO 4 DO
            {terms["b"]}
        END_FOR;
        FOR k := 0 TO 1 DO
            {terms["e"]}
        END_FOR;
    END_FOR;
    FOR p := 0 TO 1 DO
        FOR k := 0 TO {top} DO
            {terms["c"]}
        END_FOR;
        FOR k := 0 TO 4 DO
            {terms["d"]}
        END_FOR;
    END_FOR;"""


def _body(
    description: ControllerDescription, order: int, top: int, ny: int, position: str, blend: str
) -> str:
    names = [s.name for s in description.inputs]
    load = "\n".join(f"    y[{i}] := {name};" for i, name in enumerate(names))
    last = order - 1
    return f"""(* The inputs in one array; are they plausible (NaN compares FALSE)? *)
{load}
    plausible := TRUE;
    FOR i := 0 TO {ny + 1} DO
        IF NOT (y[i] >= LOW[i] AND y[i] <= HIGH[i]) THEN
            plausible := FALSE;
        END_IF;
    END_FOR;
    w[0] := y[0] - Y0[0];
    w[1] := y[1] - Y0[1];
    w[2] := y[2] - Y0[2];
    w[3] := y[{ny}] - R0[0];
    w[4] := y[{ny + 1}] - R0[1];
    x := {position};
{blend}
    IF init THEN
        (* The bumpless start (smismo.control.bumpless): C z = u - u_0 - D w exactly, the
         * fixed point W (I - A) z = W B w in the least-squares sense, by direct
         * elimination and modified Gram-Schmidt without normalisation. *)
        FOR k := 0 TO {top} DO
            z[k] := 0.0;
        END_FOR;
        IF NOT plausible OR NOT (hold_x_vp >= -LIMIT AND hold_x_vp <= LIMIT
                AND hold_x_vr >= -LIMIT AND hold_x_vr <= LIMIT) THEN
            (* an implausible input, or a command outside the valves' range *)
{_safe_output(12)}
        END_IF;
        fault := FALSE;
        x_vp_raw := hold_x_vp;
        x_vr_raw := hold_x_vr;
        x_vp := hold_x_vp;
        x_vr := hold_x_vr;
        IF {order} = 0 THEN
            RETURN;
        END_IF;
        u[0] := hold_x_vp;
        u[1] := hold_x_vr;
        FOR i := 0 TO {last} DO
            FOR k := 0 TO {last} DO
                IF i = k THEN
                    fixed[i, k] := WEIGHT[i] * (1.0 - now_a[i, k]);
                ELSE
                    fixed[i, k] := WEIGHT[i] * (0.0 - now_a[i, k]);
                END_IF;
            END_FOR;
            s := 0.0;
            FOR k := 0 TO 4 DO
                s := s + now_b[i, k] * w[k];
            END_FOR;
            target[i] := WEIGHT[i] * s;
        END_FOR;
        FOR i := 0 TO 1 DO
            s := 0.0;
            FOR k := 0 TO 4 DO
                s := s + now_d[i, k] * w[k];
            END_FOR;
            g[i] := (u[i] - U0[i]) - s;
        END_FOR;
        FOR k := 0 TO {last} DO
            best := 0.0;
            FOR i := 0 TO {last} DO
                value := fixed[i, k];
                IF value < 0.0 THEN
                    value := -value;
                END_IF;
                IF value > best THEN
                    best := value;
                END_IF;
            END_FOR;
            FOR i := 0 TO 1 DO
                value := now_c[i, k];
                IF value < 0.0 THEN
                    value := -value;
                END_IF;
                IF value > best THEN
                    best := value;
                END_IF;
            END_FOR;
            IF best > 0.0 THEN
                scale[k] := best;
            ELSE
                scale[k] := 1.0;
            END_IF;
        END_FOR;
        best := -1.0;
        i1 := 0;
        j1 := 0;
        FOR i := 0 TO 1 DO
            FOR k := 0 TO {last} DO
                value := now_c[i, k];
                IF value < 0.0 THEN
                    value := -value;
                END_IF;
                value := value / scale[k];
                IF value > best THEN
                    best := value;
                    i1 := i;
                    j1 := k;
                END_IF;
            END_FOR;
        END_FOR;
        IF NOT (best > 0.0) THEN
{_safe_output(12)}
        END_IF;
        other := 1 - i1;
        factor := now_c[other, j1] / now_c[i1, j1];
        FOR k := 0 TO {last} DO
            reduced[k] := now_c[other, k] - factor * now_c[i1, k];
        END_FOR;
        best := -1.0;
        j2 := 0;
        FOR k := 0 TO {last} DO
            IF k <> j1 THEN
                value := reduced[k];
                IF value < 0.0 THEN
                    value := -value;
                END_IF;
                value := value / scale[k];
                IF value > best THEN
                    best := value;
                    j2 := k;
                END_IF;
            END_IF;
        END_FOR;
        IF NOT (best > 0.0) THEN
{_safe_output(12)}
        END_IF;
        nf := 0;
        FOR k := 0 TO {last} DO
            IF k <> j1 AND k <> j2 THEN
                free_index[nf] := k;
                nf := nf + 1;
            END_IF;
        END_FOR;
        a2 := (g[other] - factor * g[i1]) / reduced[j2];
        a1 := (g[i1] - now_c[i1, j2] * a2) / now_c[i1, j1];
        FOR k := 0 TO nf - 1 DO
            slope2[k] := -reduced[free_index[k]] / reduced[j2];
            slope1[k] := (-now_c[i1, free_index[k]] - now_c[i1, j2] * slope2[k]) / now_c[i1, j1];
        END_FOR;
        FOR i := 0 TO {last} DO
            FOR k := 0 TO nf - 1 DO
                q[i, k] := fixed[i, free_index[k]] + fixed[i, j1] * slope1[k]
                    + fixed[i, j2] * slope2[k];
            END_FOR;
            rhs[i] := target[i] - fixed[i, j1] * a1 - fixed[i, j2] * a2;
        END_FOR;
        FOR k := 0 TO nf - 1 DO
            norm[k] := 0.0;
            FOR i := 0 TO {last} DO
                norm[k] := norm[k] + q[i, k] * q[i, k];
            END_FOR;
            FOR j := 0 TO nf - 1 DO
                upper[k, j] := 0.0;
            END_FOR;
        END_FOR;
        solved := TRUE;
        FOR k := 0 TO nf - 1 DO
            m := 0.0;
            FOR i := 0 TO {last} DO
                m := m + q[i, k] * q[i, k];
            END_FOR;
            IF NOT (m > TOLERANCE * norm[k]) THEN
                solved := FALSE;
            END_IF;
            IF solved THEN
                FOR j := k + 1 TO nf - 1 DO
                    s := 0.0;
                    FOR i := 0 TO {last} DO
                        s := s + q[i, k] * q[i, j];
                    END_FOR;
                    upper[k, j] := s / m;
                    FOR i := 0 TO {last} DO
                        q[i, j] := q[i, j] - upper[k, j] * q[i, k];
                    END_FOR;
                END_FOR;
                s := 0.0;
                FOR i := 0 TO {last} DO
                    s := s + q[i, k] * rhs[i];
                END_FOR;
                coefficient[k] := s / m;
                FOR i := 0 TO {last} DO
                    rhs[i] := rhs[i] - coefficient[k] * q[i, k];
                END_FOR;
            END_IF;
        END_FOR;
        IF NOT solved THEN
            FOR k := 0 TO {top} DO
                z[k] := 0.0;
            END_FOR;
{_safe_output(12)}
        END_IF;
        FOR k := nf - 1 TO 0 BY -1 DO
            s := coefficient[k];
            FOR j := k + 1 TO nf - 1 DO
                s := s - upper[k, j] * free_z[j];
            END_FOR;
            free_z[k] := s;
        END_FOR;
        s := 0.0;
        FOR k := 0 TO nf - 1 DO
            s := s + slope1[k] * free_z[k];
        END_FOR;
        z[j1] := a1 + s;
        s := 0.0;
        FOR k := 0 TO nf - 1 DO
            s := s + slope2[k] * free_z[k];
        END_FOR;
        z[j2] := a2 + s;
        FOR k := 0 TO nf - 1 DO
            z[free_index[k]] := free_z[k];
        END_FOR;
        RETURN;
    END_IF;
    (* One sample: u_raw = u_0 + C z + D w, u = clip(u_raw), z <- A z + B w + E (u - u_raw). *)
    IF fault OR NOT plausible THEN
{_safe_output(8)}
    END_IF;
    FOR j := 0 TO 1 DO
        raw[j] := U0[j];
        FOR i := 0 TO {last} DO
            raw[j] := raw[j] + now_c[j, i] * z[i];
        END_FOR;
        FOR i := 0 TO 4 DO
            raw[j] := raw[j] + now_d[j, i] * w[i];
        END_FOR;
        IF raw[j] < -LIMIT THEN
            u[j] := -LIMIT;
        ELSE
            u[j] := raw[j];
        END_IF;
        IF u[j] > LIMIT THEN
            u[j] := LIMIT;
        END_IF;
    END_FOR;
    IF NOT (raw[0] - raw[0] = 0.0 AND raw[1] - raw[1] = 0.0) THEN
        (* the state overflowed: a command that is no number *)
{_safe_output(8)}
    END_IF;
    FOR i := 0 TO {last} DO
        next_z[i] := 0.0;
        FOR p := 0 TO {last} DO
            next_z[i] := next_z[i] + now_a[i, p] * z[p];
        END_FOR;
        FOR p := 0 TO 4 DO
            next_z[i] := next_z[i] + now_b[i, p] * w[p];
        END_FOR;
        FOR j := 0 TO 1 DO
            next_z[i] := next_z[i] + now_e[i, j] * (u[j] - raw[j]);
        END_FOR;
    END_FOR;
    FOR i := 0 TO {last} DO
        z[i] := next_z[i];
    END_FOR;
    x_vp := u[0];
    x_vr := u[1];
    x_vp_raw := raw[0];
    x_vr_raw := raw[1];"""


def _safe_output(indent: int) -> str:
    """The statements that latch the fault and command the safe output, then return."""
    pad = " " * indent
    lines = ["fault := TRUE;", "x_vp := SAFE[0];", "x_vr := SAFE[1];", "x_vp_raw := SAFE[0];",
             "x_vr_raw := SAFE[1];", "RETURN;"]  # fmt: skip
    return "\n".join(pad + line for line in lines)


def write_structured_text(text: str, folder: str | os.PathLike[str]) -> Path:
    """Write the function block into ``folder`` (atomically)."""
    return write_text_atomic(Path(folder) / FILE, text)
