(*
 * The parts of smismo's Structured Text block that a predictive controller adds
 * (smismo.control.mpc): its outputs, its variables, its start and its sample, the
 * programme solved by the dual active-set method of smismo.control.box_qp in fixed
 * loops, its working set kept in the block from one call to the next.
 *
 * A template: smismo writes each marked part of it, as it is, in place of the comment of
 * the same name in smismo_controller.st. The statements are those of the exported C
 * (smismo_predictive.c), in the same order; SQRT is the only function called.
 *)
FUNCTION_BLOCK SmismoPredictiveParts
VAR_OUTPUT
    (* smismo: begin outputs *)
    solver_steps : INT; (* the solver's steps at the last sample (-1: no programme) *)
    fallback : BOOL; (* TRUE: the solver gave up at the last sample (clipped LQI) *)
    (* smismo: end outputs *)
END_VAR
VAR
    (* smismo: begin variables *)
    box_side : ARRAY[0..NV_TOP] OF LREAL; (* +1 at its lower bound, -1 upper, 0 free *)
    box_active : ARRAY[0..NV_TOP] OF INT; (* the held bounds, in the factor's order *)
    box_multipliers : ARRAY[0..NV_TOP] OF LREAL;
    box_factor : ARRAY[0..NV_TOP, 0..NV_TOP] OF LREAL; (* Cholesky factor *)
    box_solution : ARRAY[0..NV_TOP] OF LREAL; (* the programme's moves [-] *)
    box_held : INT; (* the bounds held *)
    xi : ARRAY[0..4] OF LREAL;
    deviation : ARRAY[0..4] OF LREAL;
    steady : ARRAY[0..1] OF LREAL;
    base : ARRAY[0..1] OF LREAL;
    plan : ARRAY[0..NV_TOP] OF LREAL;
    move_low : ARRAY[0..NV_TOP] OF LREAL; (* the moves' bounds [-] *)
    move_high : ARRAY[0..NV_TOP] OF LREAL;
    rhs_b : ARRAY[0..NV_TOP] OF LREAL;
    row : ARRAY[0..NV_TOP] OF LREAL;
    dual : ARRAY[0..NV_TOP] OF LREAL;
    primal : ARRAY[0..NV_TOP] OF LREAL;
    feedback, bound, worst, added, curvature, gap, full, partial, ratio, step_length : LREAL;
    kept, square, pivot, ga, gb, radius, cosine, sine, first, second, chosen_side : LREAL;
    from_state, from_inputs, from_clipping : LREAL;
    r, column, held, steps_count, chosen, dropped, where, to_remove, phase, iteration : INT;
    feasible, full_ok, partial_ok : BOOL;
    (* smismo: end variables *)
END_VAR
    (* smismo: begin start *)
        FOR i := 0 TO NV_TOP DO
            box_side[i] := 0.0;
        END_FOR;
        box_held := 0;
        solver_steps := -1;
        fallback := FALSE;
    (* smismo: end start *)
    (* smismo: begin sample *)
    (* One sample: the plan of the LQI's cost over the horizon within the valve limits,
     * u = clip(u_raw), z <- A z + B w + E (u - u_lqi), u_lqi the unconstrained command. *)
    IF fault OR NOT plausible THEN
        fault := TRUE;
        x_vp := SAFE[0];
        x_vr := SAFE[1];
        x_vp_raw := SAFE[0];
        x_vr_raw := SAFE[1];
        RETURN;
    END_IF;
    FOR i := 0 TO 2 DO
        value := 0.0;
        FOR j := 0 TO ORDER - 1 DO
            value := value + ESTIMATE[i, j] * z[j];
        END_FOR;
        FOR j := 0 TO 4 DO
            value := value + ESTIMATE[i, ORDER + j] * w[j];
        END_FOR;
        xi[i] := value;
    END_FOR;
    xi[3] := z[ORDER - 2];
    xi[4] := z[ORDER - 1];
    FOR j := 0 TO 1 DO
        steady[j] := STEADY_COMMAND[j, 0] * w[3] + STEADY_COMMAND[j, 1] * w[4];
    END_FOR;
    FOR i := 0 TO 4 DO
        deviation[i] := xi[i] - (STEADY_STATE[i, 0] * w[3] + STEADY_STATE[i, 1] * w[4]);
    END_FOR;
    FOR j := 0 TO 1 DO
        feedback := 0.0;
        FOR i := 0 TO 4 DO
            feedback := feedback + LQI_GAIN[j, i] * deviation[i];
        END_FOR;
        base[j] := U0[j] + steady[j] - feedback;
    END_FOR;
    feasible := TRUE;
    FOR r := 0 TO NV_TOP DO
        value := 0.0;
        FOR i := 0 TO 4 DO
            value := value + FREE_PLAN[r, i] * deviation[i];
        END_FOR;
        plan[r] := value;
        j := r - 2 * (r / 2);
        move_low[r] := -LIMIT - U0[j] - steady[j];
        move_high[r] := LIMIT - U0[j] - steady[j];
        IF NOT (move_low[r] <= value AND value <= move_high[r]) THEN
            feasible := FALSE;
        END_IF;
    END_FOR;
    fallback := FALSE;
    IF feasible THEN (* the free plan is the programme's solution: no bound held *)
        FOR i := 0 TO NV_TOP DO
            box_side[i] := 0.0;
        END_FOR;
        box_held := 0;
        solver_steps := -1;
        FOR j := 0 TO 1 DO
            raw[j] := U0[j] + steady[j] + plan[j];
        END_FOR;
    ELSE
        (* The solve in one fixed loop of phases: 0 the warm start (the last working set,
         * less the bounds with negative multipliers), 1 the steps (the most violated bound
         * added, or a bound dropped on the way), 2 the final moves; 3 solved, 4 given up
         * (the step cap, or a number that is not finite). *)
        held := box_held;
        steps_count := 0;
        chosen := -1;
        to_remove := -1;
        phase := 0;
        FOR i := 0 TO NV_TOP DO
            IF NOT (plan[i] - plan[i] = 0.0) THEN
                phase := 4;
            END_IF;
        END_FOR;
        FOR iteration := 0 TO NV_TOP + STEP_CAP + 3 DO
            IF phase = 0 THEN
                (* settle: the multipliers and the moves of the bounds held as equalities *)
                FOR k := 0 TO held - 1 DO
                    i := box_active[k];
                    IF box_side[i] > 0.0 THEN
                        bound := move_low[i];
                    ELSE
                        bound := -move_high[i];
                    END_IF;
                    rhs_b[k] := bound - box_side[i] * plan[i];
                END_FOR;
                FOR r := 0 TO held - 1 DO
                    value := rhs_b[r];
                    FOR k := 0 TO r - 1 DO
                        value := value - box_factor[r, k] * rhs_b[k];
                    END_FOR;
                    rhs_b[r] := value / box_factor[r, r];
                END_FOR;
                FOR r := held - 1 TO 0 BY -1 DO
                    value := rhs_b[r];
                    FOR k := r + 1 TO held - 1 DO
                        value := value - box_factor[k, r] * box_multipliers[k];
                    END_FOR;
                    box_multipliers[r] := value / box_factor[r, r];
                END_FOR;
                FOR i := 0 TO NV_TOP DO
                    value := plan[i];
                    FOR k := 0 TO held - 1 DO
                        j := box_active[k];
                        value := value + box_multipliers[k] * box_side[j] * INVERSE[i, j];
                    END_FOR;
                    box_solution[i] := value;
                END_FOR;
                worst := 0.0;
                where := -1;
                FOR k := 0 TO held - 1 DO
                    IF box_multipliers[k] < worst THEN
                        worst := box_multipliers[k];
                        where := k;
                    END_IF;
                END_FOR;
                IF where < 0 THEN
                    phase := 1;
                ELSE
                    to_remove := where;
                    steps_count := steps_count + 1;
                END_IF;
            END_IF;
            IF phase = 1 AND chosen < 0 THEN (* the free move whose bound is violated most *)
                worst := BOX_TOLERANCE;
                chosen_side := 0.0;
                FOR i := 0 TO NV_TOP DO
                    IF box_side[i] = 0.0 THEN
                        IF move_low[i] - box_solution[i] > worst THEN
                            worst := move_low[i] - box_solution[i];
                            chosen := i;
                            chosen_side := 1.0;
                        ELSIF box_solution[i] - move_high[i] > worst THEN
                            worst := box_solution[i] - move_high[i];
                            chosen := i;
                            chosen_side := -1.0;
                        END_IF;
                    END_IF;
                END_FOR;
                IF chosen < 0 THEN
                    phase := 2;
                ELSE
                    added := 0.0;
                END_IF;
            END_IF;
            IF phase = 1 AND steps_count >= STEP_CAP THEN
                phase := 4;
            END_IF;
            IF phase = 1 THEN
                steps_count := steps_count + 1;
                FOR k := 0 TO held - 1 DO
                    j := box_active[k];
                    row[k] := box_side[j] * chosen_side * INVERSE[j, chosen];
                END_FOR;
                FOR r := 0 TO held - 1 DO
                    value := row[r];
                    FOR k := 0 TO r - 1 DO
                        value := value - box_factor[r, k] * row[k];
                    END_FOR;
                    row[r] := value / box_factor[r, r];
                END_FOR;
                FOR r := held - 1 TO 0 BY -1 DO
                    value := row[r];
                    FOR k := r + 1 TO held - 1 DO
                        value := value - box_factor[k, r] * dual[k];
                    END_FOR;
                    dual[r] := value / box_factor[r, r];
                END_FOR;
                FOR i := 0 TO NV_TOP DO
                    value := chosen_side * INVERSE[i, chosen];
                    FOR k := 0 TO held - 1 DO
                        j := box_active[k];
                        value := value - box_side[j] * dual[k] * INVERSE[i, j];
                    END_FOR;
                    primal[i] := value;
                END_FOR;
                curvature := chosen_side * primal[chosen];
                IF chosen_side > 0.0 THEN
                    bound := move_low[chosen];
                ELSE
                    bound := -move_high[chosen];
                END_IF;
                gap := bound - chosen_side * box_solution[chosen];
                full_ok := curvature > 0.0;
                IF full_ok THEN
                    full := gap / curvature;
                END_IF;
                partial_ok := FALSE;
                dropped := -1;
                FOR k := 0 TO held - 1 DO
                    IF box_multipliers[k] < 0.0 THEN
                        kept := 0.0; (* a multiplier round-off left below zero is zero *)
                    ELSE
                        kept := box_multipliers[k];
                    END_IF;
                    IF dual[k] > 0.0 THEN
                        ratio := kept / dual[k];
                        IF partial_ok THEN
                            IF ratio < partial THEN
                                partial := ratio;
                                dropped := k;
                            END_IF;
                        ELSIF ratio - ratio = 0.0 THEN (* finite *)
                            partial := ratio;
                            dropped := k;
                            partial_ok := TRUE;
                        END_IF;
                    END_IF;
                END_FOR;
                IF full_ok AND partial_ok THEN
                    IF partial < full THEN
                        step_length := partial;
                    ELSE
                        step_length := full;
                    END_IF;
                ELSIF full_ok THEN
                    step_length := full;
                ELSIF partial_ok THEN
                    step_length := partial;
                END_IF;
                IF NOT (full_ok OR partial_ok) THEN
                    phase := 4;
                ELSIF NOT (step_length - step_length = 0.0) THEN (* a step that is not finite *)
                    phase := 4;
                ELSE
                    FOR i := 0 TO NV_TOP DO
                        box_solution[i] := box_solution[i] + step_length * primal[i];
                    END_FOR;
                    FOR k := 0 TO held - 1 DO
                        box_multipliers[k] := box_multipliers[k] - step_length * dual[k];
                    END_FOR;
                    added := added + step_length;
                    IF full_ok AND (NOT partial_ok OR full <= partial) THEN
                        (* the chosen bound is met: held from now on *)
                        square := 0.0;
                        FOR k := 0 TO held - 1 DO
                            box_factor[held, k] := row[k];
                            square := square + row[k] * row[k];
                        END_FOR;
                        pivot := INVERSE[chosen, chosen] - square;
                        IF pivot > 0.0 THEN
                            box_factor[held, held] := SQRT(pivot);
                        ELSE
                            box_factor[held, held] := SQRT(curvature);
                        END_IF;
                        box_active[held] := chosen;
                        box_multipliers[held] := added;
                        box_side[chosen] := chosen_side;
                        held := held + 1;
                        chosen := -1;
                    ELSE
                        to_remove := dropped; (* its multiplier reached zero first *)
                    END_IF;
                END_IF;
            END_IF;
            IF phase = 2 THEN
                (* settle: the multipliers and the moves of the bounds held as equalities *)
                FOR k := 0 TO held - 1 DO
                    i := box_active[k];
                    IF box_side[i] > 0.0 THEN
                        bound := move_low[i];
                    ELSE
                        bound := -move_high[i];
                    END_IF;
                    rhs_b[k] := bound - box_side[i] * plan[i];
                END_FOR;
                FOR r := 0 TO held - 1 DO
                    value := rhs_b[r];
                    FOR k := 0 TO r - 1 DO
                        value := value - box_factor[r, k] * rhs_b[k];
                    END_FOR;
                    rhs_b[r] := value / box_factor[r, r];
                END_FOR;
                FOR r := held - 1 TO 0 BY -1 DO
                    value := rhs_b[r];
                    FOR k := r + 1 TO held - 1 DO
                        value := value - box_factor[k, r] * box_multipliers[k];
                    END_FOR;
                    box_multipliers[r] := value / box_factor[r, r];
                END_FOR;
                FOR i := 0 TO NV_TOP DO
                    value := plan[i];
                    FOR k := 0 TO held - 1 DO
                        j := box_active[k];
                        value := value + box_multipliers[k] * box_side[j] * INVERSE[i, j];
                    END_FOR;
                    box_solution[i] := value;
                END_FOR;
                FOR k := 0 TO held - 1 DO
                    i := box_active[k];
                    IF box_side[i] > 0.0 THEN
                        box_solution[i] := move_low[i];
                    ELSE
                        box_solution[i] := move_high[i];
                    END_IF;
                END_FOR;
                FOR i := 0 TO NV_TOP DO
                    IF move_low[i] > box_solution[i] THEN
                        box_solution[i] := move_low[i];
                    END_IF;
                    IF move_high[i] < box_solution[i] THEN
                        box_solution[i] := move_high[i];
                    END_IF;
                END_FOR;
                phase := 3;
            END_IF;
            IF to_remove >= 0 THEN (* drop a bound; Givens rotations restore the factor *)
                k := to_remove;
                box_side[box_active[k]] := 0.0;
                FOR r := k TO held - 2 DO
                    box_active[r] := box_active[r + 1];
                    box_multipliers[r] := box_multipliers[r + 1];
                    FOR column := 0 TO r + 1 DO
                        box_factor[r, column] := box_factor[r + 1, column];
                    END_FOR;
                END_FOR;
                FOR j := k TO held - 2 DO
                    ga := box_factor[j, j];
                    gb := box_factor[j, j + 1];
                    radius := SQRT(ga * ga + gb * gb);
                    cosine := ga / radius;
                    sine := gb / radius;
                    FOR r := j TO held - 2 DO
                        first := box_factor[r, j];
                        second := box_factor[r, j + 1];
                        box_factor[r, j] := cosine * first + sine * second;
                        box_factor[r, j + 1] := cosine * second - sine * first;
                    END_FOR;
                    box_factor[j, j + 1] := 0.0;
                END_FOR;
                held := held - 1;
                to_remove := -1;
            END_IF;
        END_FOR;
        solver_steps := steps_count;
        IF phase = 3 THEN
            box_held := held;
            FOR j := 0 TO 1 DO
                raw[j] := U0[j] + steady[j] + box_solution[j];
            END_FOR;
        ELSE (* given up: the unconstrained LQI, which the sample clips *)
            FOR i := 0 TO NV_TOP DO
                box_side[i] := 0.0;
            END_FOR;
            box_held := 0;
            fallback := TRUE;
            FOR j := 0 TO 1 DO
                raw[j] := base[j];
            END_FOR;
        END_IF;
    END_IF;
    FOR j := 0 TO 1 DO
        IF raw[j] > LIMIT THEN
            u[j] := LIMIT;
        ELSE
            u[j] := raw[j];
        END_IF;
        IF u[j] < -LIMIT THEN
            u[j] := -LIMIT;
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
        from_state := 0.0;
        FOR p := 0 TO ORDER - 1 DO
            from_state := from_state + now_a[i, p] * z[p];
        END_FOR;
        from_inputs := 0.0;
        FOR p := 0 TO 4 DO
            from_inputs := from_inputs + now_b[i, p] * w[p];
        END_FOR;
        from_clipping := 0.0;
        FOR j := 0 TO 1 DO
            from_clipping := from_clipping + now_e[i, j] * (u[j] - base[j]);
        END_FOR;
        next_z[i] := from_state + from_inputs + from_clipping;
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
