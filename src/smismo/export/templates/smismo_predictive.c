/*
 * The sample of a predictive controller smismo exported (smismo.control.mpc) around its
 * programme, min du' H du / 2 + g' du within the bounds of the valve limits, solved
 * exactly by the dual active-set method of smismo.control.box_qp on the working set the
 * struct keeps from one sample to the next. The statements are those of smismo's
 * compiled ones (smismo.simulation.predictive), in their order; the only library
 * function is sqrt (IEEE 754: correctly rounded).
 *
 * A template: smismo_controller.c includes it where PREDICTIVE is 1, and smismo writes it
 * as it is in place of that include (a linear controller's source leaves it out).
 */
#include <math.h> /* sqrt and INFINITY */

static void box_clear(smismo_controller *c)
{
    int i;
    for (i = 0; i < NV; ++i) c->side[i] = 0;
    c->held = 0;
}

/* vector = L^-1 vector over its first held entries (L the working set's factor) */
static void box_forward(const smismo_controller *c, int held, real vector[NV])
{
    int r, k;
    real value;
    for (r = 0; r < held; ++r) {
        value = vector[r];
        for (k = 0; k < r; ++k) value -= c->factor[r][k] * vector[k];
        vector[r] = value / c->factor[r][r];
    }
}

/* out = L'^-1 vector over the first held entries */
static void box_backward(const smismo_controller *c, int held, const real vector[NV],
                         real out[NV])
{
    int r, k;
    real value;
    for (r = held - 1; r >= 0; --r) {
        value = vector[r];
        for (k = r + 1; k < held; ++k) value -= c->factor[k][r] * out[k];
        out[r] = value / c->factor[r][r];
    }
}

/* the right-hand side b of the bound side * u_i >= b */
static real box_bound(const real low[NV], const real high[NV], int i, int side)
{
    return side > 0 ? low[i] : -high[i];
}

/* the multipliers and the solution of the first held bounds held as equalities */
static void box_settle(smismo_controller *c, const real free_plan[NV], const real low[NV],
                       const real high[NV], int held)
{
    real rhs[NV], value;
    int i, j, k;
    for (k = 0; k < held; ++k) {
        i = c->active[k];
        rhs[k] = box_bound(low, high, i, c->side[i]) - c->side[i] * free_plan[i];
    }
    box_forward(c, held, rhs);
    box_backward(c, held, rhs, c->multipliers);
    for (i = 0; i < NV; ++i) {
        value = free_plan[i];
        for (k = 0; k < held; ++k) {
            j = c->active[k];
            value += c->multipliers[k] * c->side[j] * INVERSE[i][j];
        }
        c->solution[i] = value;
    }
}

/* drop the working set's k-th bound; Givens rotations restore the factor */
static void box_remove(smismo_controller *c, int held, int k)
{
    int r, q, j;
    real a, b, radius, cosine, sine, first, second;
    c->side[c->active[k]] = 0;
    for (r = k; r < held - 1; ++r) {
        c->active[r] = c->active[r + 1];
        c->multipliers[r] = c->multipliers[r + 1];
        for (q = 0; q < r + 2; ++q) c->factor[r][q] = c->factor[r + 1][q];
    }
    for (j = k; j < held - 1; ++j) {
        a = c->factor[j][j];
        b = c->factor[j][j + 1];
        radius = sqrt(a * a + b * b);
        cosine = a / radius;
        sine = b / radius;
        for (r = j; r < held - 1; ++r) {
            first = c->factor[r][j];
            second = c->factor[r][j + 1];
            c->factor[r][j] = cosine * first + sine * second;
            c->factor[r][j + 1] = cosine * second - sine * first;
        }
        c->factor[j][j + 1] = ZERO;
    }
}

/* solve the box programme into c->solution: 1 if solved within STEP_CAP steps */
static int box_solve(smismo_controller *c, const real free_plan[NV], const real low[NV],
                     const real high[NV])
{
    real row[NV], dual[NV], primal[NV], worst, added, curvature, gap, full, partial, step;
    real kept, square, pivot;
    int held, steps = 0, i, j, k, chosen, chosen_side, dropped, where;
    for (i = 0; i < NV; ++i)
        if (!(free_plan[i] - free_plan[i] == ZERO)) { /* not a finite number */
            box_clear(c);
            c->steps = 0;
            return 0;
        }
    /* the warm start: the last working set, less the bounds with negative multipliers */
    held = c->held;
    for (;;) {
        box_settle(c, free_plan, low, high, held);
        worst = ZERO;
        where = -1;
        for (k = 0; k < held; ++k)
            if (c->multipliers[k] < worst) {
                worst = c->multipliers[k];
                where = k;
            }
        if (where < 0) break;
        box_remove(c, held, where);
        held -= 1;
        steps += 1;
    }
    for (;;) {
        /* the free variable whose bound is violated most */
        worst = BOX_TOLERANCE;
        chosen = -1;
        chosen_side = 0;
        for (i = 0; i < NV; ++i)
            if (c->side[i] == 0) {
                if (low[i] - c->solution[i] > worst) {
                    worst = low[i] - c->solution[i];
                    chosen = i;
                    chosen_side = 1;
                } else if (c->solution[i] - high[i] > worst) {
                    worst = c->solution[i] - high[i];
                    chosen = i;
                    chosen_side = -1;
                }
            }
        if (chosen < 0) break;
        added = ZERO;
        for (;;) {
            if (steps >= STEP_CAP) {
                box_clear(c);
                c->steps = steps;
                return 0;
            }
            steps += 1;
            for (k = 0; k < held; ++k) {
                j = c->active[k];
                row[k] = c->side[j] * chosen_side * INVERSE[j][chosen];
            }
            box_forward(c, held, row);
            box_backward(c, held, row, dual);
            for (i = 0; i < NV; ++i) {
                primal[i] = chosen_side * INVERSE[i][chosen];
                for (k = 0; k < held; ++k) {
                    j = c->active[k];
                    primal[i] -= c->side[j] * dual[k] * INVERSE[i][j];
                }
            }
            curvature = chosen_side * primal[chosen];
            gap = box_bound(low, high, chosen, chosen_side) - chosen_side * c->solution[chosen];
            full = curvature > ZERO ? gap / curvature : INFINITY;
            partial = INFINITY;
            dropped = -1;
            for (k = 0; k < held; ++k) {
                kept = ZERO > c->multipliers[k] ? ZERO : c->multipliers[k];
                if (dual[k] > ZERO && kept / dual[k] < partial) {
                    partial = kept / dual[k];
                    dropped = k;
                }
            }
            step = partial < full ? partial : full;
            if (!(step - step == ZERO)) { /* not a finite step */
                box_clear(c);
                c->steps = steps;
                return 0;
            }
            for (i = 0; i < NV; ++i) c->solution[i] += step * primal[i];
            for (k = 0; k < held; ++k) c->multipliers[k] -= step * dual[k];
            added += step;
            if (full <= partial) { /* the chosen bound is met: held from now on */
                square = ZERO;
                for (k = 0; k < held; ++k) {
                    c->factor[held][k] = row[k];
                    square += row[k] * row[k];
                }
                pivot = INVERSE[chosen][chosen] - square;
                c->factor[held][held] = sqrt(pivot > ZERO ? pivot : curvature);
                c->active[held] = chosen;
                c->multipliers[held] = added;
                c->side[chosen] = chosen_side;
                held += 1;
                break;
            }
            box_remove(c, held, dropped); /* its multiplier reached zero first */
            held -= 1;
        }
    }
    c->held = held;
    c->steps = steps;
    box_settle(c, free_plan, low, high, held);
    for (k = 0; k < held; ++k) {
        i = c->active[k];
        c->solution[i] = c->side[i] > 0 ? low[i] : high[i];
    }
    for (i = 0; i < NV; ++i) {
        c->solution[i] = low[i] > c->solution[i] ? low[i] : c->solution[i];
        c->solution[i] = high[i] < c->solution[i] ? high[i] : c->solution[i];
    }
    return 1;
}

/* The sample's commands: c->u_raw the plan's (within the limits), base the unconstrained
 * LQI's, from which the state's back-calculation counts (smismo.control.predictive_sample). */
static void predictive_command(smismo_controller *c, const real w[NW], real base[2])
{
    real xi[5], deviation[5], steady[2], plan[NV], low[NV], high[NV], value, feedback;
    int i, j, r, feasible = 1;
    for (i = 0; i < 3; ++i) {
        value = ZERO;
        for (j = 0; j < SMISMO_NZ; ++j) value += ESTIMATE[i][j] * c->z[j];
        for (j = 0; j < NW; ++j) value += ESTIMATE[i][SMISMO_NZ + j] * w[j];
        xi[i] = value;
    }
    xi[3] = c->z[SMISMO_NZ - 2];
    xi[4] = c->z[SMISMO_NZ - 1];
    for (j = 0; j < 2; ++j) steady[j] = STEADY_COMMAND[j][0] * w[3] + STEADY_COMMAND[j][1] * w[4];
    for (i = 0; i < 5; ++i)
        deviation[i] = xi[i] - (STEADY_STATE[i][0] * w[3] + STEADY_STATE[i][1] * w[4]);
    for (j = 0; j < 2; ++j) {
        feedback = ZERO;
        for (i = 0; i < 5; ++i) feedback += LQI_GAIN[j][i] * deviation[i];
        base[j] = U0[j] + steady[j] - feedback;
    }
    for (r = 0; r < NV; ++r) {
        value = ZERO;
        for (i = 0; i < 5; ++i) value += FREE_PLAN[r][i] * deviation[i];
        plan[r] = value;
        low[r] = -LIMIT - U0[r % 2] - steady[r % 2];
        high[r] = LIMIT - U0[r % 2] - steady[r % 2];
        if (!(low[r] <= value && value <= high[r])) feasible = 0;
    }
    if (feasible) { /* the free plan is the programme's solution: no bound held */
        box_clear(c);
        c->steps = -1;
        for (j = 0; j < 2; ++j) c->u_raw[j] = U0[j] + steady[j] + plan[j];
    } else if (box_solve(c, plan, low, high)) {
        for (j = 0; j < 2; ++j) c->u_raw[j] = U0[j] + steady[j] + c->solution[j];
    } else { /* the cap reached, or a number not finite: the unconstrained LQI, clipped */
        c->fallbacks += 1;
        for (j = 0; j < 2; ++j) c->u_raw[j] = base[j];
    }
}
