(* smismo: header *)
(*
 * The function block of a controller smismo exported, in IEC 61131-3 Structured Text.
 *
 * A template: smismo writes it as it is, with the controller's own lines in place of
 * the comments that name them: the header above, the inputs, the constants (sizes,
 * offsets, plausible ranges and laws) and the statements that gather the inputs; for a
 * predictive controller also its outputs, variables, start and sample, from the
 * template smismo_predictive.st (for a linear one those comments go). The statements
 * are those of the exported C, in the same order.
 *)
FUNCTION_BLOCK SmismoController
VAR_INPUT
    (* smismo: inputs *)
    init : BOOL; (* TRUE: compute the bumpless start *)
    hold_x_vp : LREAL; (* [-] the piston-side opening to hold at the start *)
    hold_x_vr : LREAL; (* [-] the rod-side opening to hold at the start *)
END_VAR
VAR_OUTPUT
    x_vp : LREAL; (* [-] the piston-side valve command, clipped to [-1, 1] *)
    x_vr : LREAL; (* [-] the rod-side valve command, clipped to [-1, 1] *)
    x_vp_raw : LREAL; (* [-] the piston-side command before clipping *)
    x_vr_raw : LREAL; (* [-] the rod-side command before clipping *)
    fault : BOOL; (* TRUE after an implausible input, until the next init *)
    (* smismo: outputs *)
END_VAR
VAR CONSTANT
    (* smismo: constants *)
    LIMIT : LREAL := 1.0; (* valve limit [-] *)
END_VAR
VAR
    z : ARRAY[0..TOP] OF LREAL; (* controller state *)
    y : ARRAY[0..NY_TOP] OF LREAL; (* the inputs: measurements, then references *)
    w : ARRAY[0..4] OF LREAL; (* [v, p_p, p_r, v_ref, p_r_ref] - operating point *)
    next_z : ARRAY[0..TOP] OF LREAL;
    now_a : ARRAY[0..TOP, 0..TOP] OF LREAL; (* the law in use *)
    now_b : ARRAY[0..TOP, 0..4] OF LREAL;
    now_c : ARRAY[0..1, 0..TOP] OF LREAL;
    now_d : ARRAY[0..1, 0..4] OF LREAL;
    now_e : ARRAY[0..TOP, 0..1] OF LREAL;
    raw : ARRAY[0..1] OF LREAL;
    u : ARRAY[0..1] OF LREAL;
    fixed : ARRAY[0..TOP, 0..TOP] OF LREAL; (* bumpless start *)
    target : ARRAY[0..TOP] OF LREAL;
    g : ARRAY[0..1] OF LREAL;
    scale : ARRAY[0..TOP] OF LREAL;
    reduced : ARRAY[0..TOP] OF LREAL;
    q : ARRAY[0..TOP, 0..TOP] OF LREAL;
    rhs : ARRAY[0..TOP] OF LREAL;
    slope1 : ARRAY[0..TOP] OF LREAL;
    slope2 : ARRAY[0..TOP] OF LREAL;
    coefficient : ARRAY[0..TOP] OF LREAL;
    upper : ARRAY[0..TOP, 0..TOP] OF LREAL;
    norm : ARRAY[0..TOP] OF LREAL;
    free_z : ARRAY[0..TOP] OF LREAL;
    free_index : ARRAY[0..TOP] OF INT;
    a1, a2, factor, best, value, m, s, t, x : LREAL;
    i, j, k, p, nf, i1, j1, j2, other, lower : INT;
    plausible, solved : BOOL;
    (* smismo: variables *)
END_VAR
    (* The inputs in one array, x the schedule's position; are they plausible (NaN
     * compares FALSE)? *)
    (* smismo: load *)
    plausible := TRUE;
    FOR i := 0 TO NY_TOP DO
        IF NOT (y[i] >= LOW[i] AND y[i] <= HIGH[i]) THEN
            plausible := FALSE;
        END_IF;
    END_FOR;
    w[0] := y[0] - Y0[0];
    w[1] := y[1] - Y0[1];
    w[2] := y[2] - Y0[2];
    w[3] := y[NY_TOP - 1] - R0[0];
    w[4] := y[NY_TOP] - R0[1];
    (* the law in use: at x_p if scheduled, the only one if not *)
    IF SCHEDULED THEN
        IF x < GRID[0] THEN
            x := GRID[0];
        END_IF;
        IF x > GRID[NG_TOP] THEN
            x := GRID[NG_TOP];
        END_IF;
        lower := 0;
        FOR k := 1 TO NG_TOP - 1 DO
            IF lower = k - 1 AND x >= GRID[k] THEN
                lower := k;
            END_IF;
        END_FOR;
        t := (x - GRID[lower]) / (GRID[lower + 1] - GRID[lower]);
        FOR p := 0 TO TOP DO
            FOR k := 0 TO TOP DO
                now_a[p, k] := (1.0 - t) * LAW_A[lower, p, k] + t * LAW_A[lower + 1, p, k];
            END_FOR;
            FOR k := 0 TO 4 DO
                now_b[p, k] := (1.0 - t) * LAW_B[lower, p, k] + t * LAW_B[lower + 1, p, k];
            END_FOR;
            FOR k := 0 TO 1 DO
                now_e[p, k] := (1.0 - t) * LAW_E[lower, p, k] + t * LAW_E[lower + 1, p, k];
            END_FOR;
        END_FOR;
        FOR p := 0 TO 1 DO
            FOR k := 0 TO TOP DO
                now_c[p, k] := (1.0 - t) * LAW_C[lower, p, k] + t * LAW_C[lower + 1, p, k];
            END_FOR;
            FOR k := 0 TO 4 DO
                now_d[p, k] := (1.0 - t) * LAW_D[lower, p, k] + t * LAW_D[lower + 1, p, k];
            END_FOR;
        END_FOR;
    ELSE
        FOR p := 0 TO TOP DO
            FOR k := 0 TO TOP DO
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
            FOR k := 0 TO TOP DO
                now_c[p, k] := LAW_C[0, p, k];
            END_FOR;
            FOR k := 0 TO 4 DO
                now_d[p, k] := LAW_D[0, p, k];
            END_FOR;
        END_FOR;
    END_IF;
    IF init THEN
        (* smismo: start *)
        (* The bumpless start (smismo.control.bumpless): C z = u - u_0 - D w exactly, the
         * fixed point W (I - A) z = W B w in the least-squares sense, by direct
         * elimination and modified Gram-Schmidt without normalisation. *)
        FOR k := 0 TO TOP DO
            z[k] := 0.0;
        END_FOR;
        IF NOT plausible OR NOT (hold_x_vp >= -LIMIT AND hold_x_vp <= LIMIT
                AND hold_x_vr >= -LIMIT AND hold_x_vr <= LIMIT) THEN
            (* an implausible input, or a command outside the valves' range *)
            fault := TRUE;
            x_vp := SAFE[0];
            x_vr := SAFE[1];
            x_vp_raw := SAFE[0];
            x_vr_raw := SAFE[1];
            RETURN;
        END_IF;
        fault := FALSE;
        x_vp_raw := hold_x_vp;
        x_vr_raw := hold_x_vr;
        x_vp := hold_x_vp;
        x_vr := hold_x_vr;
        IF ORDER = 0 THEN
            RETURN;
        END_IF;
        u[0] := hold_x_vp;
        u[1] := hold_x_vr;
        FOR i := 0 TO ORDER - 1 DO
            FOR k := 0 TO ORDER - 1 DO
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
        FOR k := 0 TO ORDER - 1 DO
            best := 0.0;
            FOR i := 0 TO ORDER - 1 DO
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
            FOR k := 0 TO ORDER - 1 DO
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
            fault := TRUE;
            x_vp := SAFE[0];
            x_vr := SAFE[1];
            x_vp_raw := SAFE[0];
            x_vr_raw := SAFE[1];
            RETURN;
        END_IF;
        other := 1 - i1;
        factor := now_c[other, j1] / now_c[i1, j1];
        FOR k := 0 TO ORDER - 1 DO
            reduced[k] := now_c[other, k] - factor * now_c[i1, k];
        END_FOR;
        best := -1.0;
        j2 := 0;
        FOR k := 0 TO ORDER - 1 DO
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
            fault := TRUE;
            x_vp := SAFE[0];
            x_vr := SAFE[1];
            x_vp_raw := SAFE[0];
            x_vr_raw := SAFE[1];
            RETURN;
        END_IF;
        nf := 0;
        FOR k := 0 TO ORDER - 1 DO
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
        FOR i := 0 TO ORDER - 1 DO
            FOR k := 0 TO nf - 1 DO
                q[i, k] := fixed[i, free_index[k]] + fixed[i, j1] * slope1[k]
                    + fixed[i, j2] * slope2[k];
            END_FOR;
            rhs[i] := target[i] - fixed[i, j1] * a1 - fixed[i, j2] * a2;
        END_FOR;
        FOR k := 0 TO nf - 1 DO
            norm[k] := 0.0;
            FOR i := 0 TO ORDER - 1 DO
                norm[k] := norm[k] + q[i, k] * q[i, k];
            END_FOR;
            FOR j := 0 TO nf - 1 DO
                upper[k, j] := 0.0;
            END_FOR;
        END_FOR;
        solved := TRUE;
        FOR k := 0 TO nf - 1 DO
            m := 0.0;
            FOR i := 0 TO ORDER - 1 DO
                m := m + q[i, k] * q[i, k];
            END_FOR;
            IF NOT (m > TOLERANCE * norm[k]) THEN
                solved := FALSE;
            END_IF;
            IF solved THEN
                FOR j := k + 1 TO nf - 1 DO
                    s := 0.0;
                    FOR i := 0 TO ORDER - 1 DO
                        s := s + q[i, k] * q[i, j];
                    END_FOR;
                    upper[k, j] := s / m;
                    FOR i := 0 TO ORDER - 1 DO
                        q[i, j] := q[i, j] - upper[k, j] * q[i, k];
                    END_FOR;
                END_FOR;
                s := 0.0;
                FOR i := 0 TO ORDER - 1 DO
                    s := s + q[i, k] * rhs[i];
                END_FOR;
                coefficient[k] := s / m;
                FOR i := 0 TO ORDER - 1 DO
                    rhs[i] := rhs[i] - coefficient[k] * q[i, k];
                END_FOR;
            END_IF;
        END_FOR;
        IF NOT solved THEN
            FOR k := 0 TO TOP DO
                z[k] := 0.0;
            END_FOR;
            fault := TRUE;
            x_vp := SAFE[0];
            x_vr := SAFE[1];
            x_vp_raw := SAFE[0];
            x_vr_raw := SAFE[1];
            RETURN;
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
    (* smismo: begin sample *)
    (* One sample: u_raw = u_0 + C z + D w, u = clip(u_raw), z <- A z + B w + E (u - u_raw). *)
    IF fault OR NOT plausible THEN
        fault := TRUE;
        x_vp := SAFE[0];
        x_vr := SAFE[1];
        x_vp_raw := SAFE[0];
        x_vr_raw := SAFE[1];
        RETURN;
    END_IF;
    FOR j := 0 TO 1 DO
        raw[j] := U0[j];
        FOR i := 0 TO ORDER - 1 DO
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
        fault := TRUE;
        x_vp := SAFE[0];
        x_vr := SAFE[1];
        x_vp_raw := SAFE[0];
        x_vr_raw := SAFE[1];
        RETURN;
    END_IF;
    FOR i := 0 TO ORDER - 1 DO
        next_z[i] := 0.0;
        FOR p := 0 TO ORDER - 1 DO
            next_z[i] := next_z[i] + now_a[i, p] * z[p];
        END_FOR;
        FOR p := 0 TO 4 DO
            next_z[i] := next_z[i] + now_b[i, p] * w[p];
        END_FOR;
        FOR j := 0 TO 1 DO
            next_z[i] := next_z[i] + now_e[i, j] * (u[j] - raw[j]);
        END_FOR;
    END_FOR;
    FOR i := 0 TO ORDER - 1 DO
        z[i] := next_z[i];
    END_FOR;
    x_vp := u[0];
    x_vr := u[1];
    x_vp_raw := raw[0];
    x_vr_raw := raw[1];
    (* smismo: end sample *)
END_FUNCTION_BLOCK
