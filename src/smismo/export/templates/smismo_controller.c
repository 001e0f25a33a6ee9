/*
 * The step and the bumpless start of a controller smismo exported (C99).
 *
 * A template: smismo writes it as it is, with the text of smismo_controller_data.h (the
 * controller's own numbers: its type, sizes, offsets, ranges and laws, generated from its
 * description) in place of the line that includes it. No heap, no global state, no
 * library function (but sqrt in a predictive controller's solver). Compile it without -ffast-math (the plausibility check relies on NaN
 * comparing false) and, to compute the simulator's numbers to the last bit, with
 * -ffp-contract=off.
 */
#include "smismo_controller.h"
#include "smismo_controller_data.h"
#if PREDICTIVE
#include <math.h> /* sqrt and INFINITY */
#endif

#if SCHEDULED
/* The law at piston position x [m]: (1 - t) M[j] + t M[j + 1] between the grid
 * points around x, the end points' beyond the grid. */
static const law *law_at(real x, law *out)
{
    int j = 0, p, q;
    real t;
    if (x < GRID[0]) x = GRID[0];
    if (x > GRID[NG - 1]) x = GRID[NG - 1];
    while (j < NG - 2 && x >= GRID[j + 1]) ++j;
    t = (x - GRID[j]) / (GRID[j + 1] - GRID[j]);
    for (p = 0; p < NZ; ++p) {
        for (q = 0; q < NZ; ++q)
            out->a[p][q] = (ONE - t) * LAWS[j].a[p][q] + t * LAWS[j + 1].a[p][q];
        for (q = 0; q < NW; ++q)
            out->b[p][q] = (ONE - t) * LAWS[j].b[p][q] + t * LAWS[j + 1].b[p][q];
        for (q = 0; q < 2; ++q)
            out->e[p][q] = (ONE - t) * LAWS[j].e[p][q] + t * LAWS[j + 1].e[p][q];
    }
    for (p = 0; p < 2; ++p) {
        for (q = 0; q < NZ; ++q)
            out->c[p][q] = (ONE - t) * LAWS[j].c[p][q] + t * LAWS[j + 1].c[p][q];
        for (q = 0; q < NW; ++q)
            out->d[p][q] = (ONE - t) * LAWS[j].d[p][q] + t * LAWS[j + 1].d[p][q];
    }
    return out;
}
#define POSITION(y) ((y)[3])
#else
/* The law in use (a fixed controller has one). */
static const law *law_at(real x, law *scratch)
{
    (void)x;
    (void)scratch;
    return &LAWS[0];
}
#define POSITION(y) ZERO
#endif

#if PREDICTIVE
/* ---- The predictive controller (smismo.control.mpc): its sample around the programme
 * min du' H du / 2 + g' du within the bounds of the valve limits, solved exactly by the
 * dual active-set method of smismo.control.box_qp on the working set the struct keeps
 * from one sample to the next. The statements are those of smismo's compiled ones
 * (smismo.simulation.predictive), in their order; the only library function is sqrt
 * (IEEE 754: correctly rounded). */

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
#endif

/* 1 if every input is a number within its plausible range (NaN compares false). */
static int plausible(const real y[SMISMO_NY], const real r[SMISMO_NR])
{
    int i;
    for (i = 0; i < SMISMO_NY; ++i)
        if (!(y[i] >= LOW[i] && y[i] <= HIGH[i])) return 0;
    for (i = 0; i < SMISMO_NR; ++i)
        if (!(r[i] >= LOW[SMISMO_NY + i] && r[i] <= HIGH[SMISMO_NY + i])) return 0;
    return 1;
}

/* w = [y - y_0; r - r_0]. */
static void deviations(const real y[SMISMO_NY], const real r[SMISMO_NR], real w[NW])
{
    w[0] = y[0] - Y0[0];
    w[1] = y[1] - Y0[1];
    w[2] = y[2] - Y0[2];
    w[3] = r[0] - R0[0];
    w[4] = r[1] - R0[1];
}

static void hold_safe(smismo_controller *c, real u[SMISMO_NU])
{
    c->fault = 1;
    u[0] = SAFE[0];
    u[1] = SAFE[1];
    c->u_raw[0] = SAFE[0];
    c->u_raw[1] = SAFE[1];
}

void smismo_controller_init(smismo_controller *c, const real y[SMISMO_NY],
                            const real r[SMISMO_NR], const real u[SMISMO_NU])
{
    /* The bumpless start (smismo.control.bumpless): C z = u - u_0 - D w exactly, the fixed
     * point W (I - A) z = W B w in the least-squares sense, by direct elimination:
     * complete pivoting on the two command rows picks the states j1, j2 they fix; the
     * other states solve the reduced least-squares problem by modified Gram-Schmidt
     * without normalisation (q_k orthogonal, m = q_k . q_k, R unit upper triangular). */
    law scratch;
    const law *now;
    real w[NW], fixed[NZ][NZ], target[NZ], g[2], scale[NZ], reduced[NZ], q[NZ][NZ];
    real rhs[NZ], slope1[NZ], slope2[NZ], coefficient[NZ], upper[NZ][NZ], norm[NZ];
    real free_z[NZ], a1, a2, factor, best, value, m, s;
    int free_index[NZ], i, j, k, nf = 0, i1 = 0, j1 = 0, j2 = 0, other;
    c->fault = 0;
    c->u_raw[0] = u[0];
    c->u_raw[1] = u[1];
    for (k = 0; k < NZ; ++k) c->z[k] = ZERO;
#if PREDICTIVE
    box_clear(c); /* no bound held: the first sample starts from the free plan */
    c->steps = -1;
    c->fallbacks = 0;
#endif
    if (!plausible(y, r) || !(u[0] >= -LIMIT && u[0] <= LIMIT)
        || !(u[1] >= -LIMIT && u[1] <= LIMIT)) {
        c->fault = 1; /* an implausible input, or a command outside the valves' range */
        return;
    }
    if (SMISMO_NZ == 0) return;
    deviations(y, r, w);
    now = law_at(POSITION(y), &scratch);
    for (i = 0; i < NZ; ++i) {
        for (k = 0; k < NZ; ++k)
            fixed[i][k] = WEIGHT[i] * ((i == k ? ONE : ZERO) - now->a[i][k]);
        s = ZERO;
        for (k = 0; k < NW; ++k) s += now->b[i][k] * w[k];
        target[i] = WEIGHT[i] * s;
    }
    for (i = 0; i < 2; ++i) {
        s = ZERO;
        for (k = 0; k < NW; ++k) s += now->d[i][k] * w[k];
        g[i] = (u[i] - U0[i]) - s;
    }
    /* Each column measured against its largest entry; complete pivoting, first of ties. */
    for (k = 0; k < NZ; ++k) {
        best = ZERO;
        for (i = 0; i < NZ; ++i) {
            value = fixed[i][k] < ZERO ? -fixed[i][k] : fixed[i][k];
            if (value > best) best = value;
        }
        for (i = 0; i < 2; ++i) {
            value = now->c[i][k] < ZERO ? -now->c[i][k] : now->c[i][k];
            if (value > best) best = value;
        }
        scale[k] = best > ZERO ? best : ONE;
    }
    best = -ONE;
    for (i = 0; i < 2; ++i)
        for (k = 0; k < NZ; ++k) {
            value = (now->c[i][k] < ZERO ? -now->c[i][k] : now->c[i][k]) / scale[k];
            if (value > best) {
                best = value;
                i1 = i;
                j1 = k;
            }
        }
    if (!(best > ZERO)) { /* the command rows are zero: no start holds the command */
        c->fault = 1;
        return;
    }
    other = 1 - i1;
    factor = now->c[other][j1] / now->c[i1][j1];
    for (k = 0; k < NZ; ++k) reduced[k] = now->c[other][k] - factor * now->c[i1][k];
    best = -ONE;
    for (k = 0; k < NZ; ++k) {
        if (k == j1) continue;
        value = (reduced[k] < ZERO ? -reduced[k] : reduced[k]) / scale[k];
        if (value > best) {
            best = value;
            j2 = k;
        }
    }
    if (!(best > ZERO)) { /* dependent command rows */
        c->fault = 1;
        return;
    }
    for (k = 0; k < NZ; ++k)
        if (k != j1 && k != j2) free_index[nf++] = k;
    /* z_j2 = a2 + slope2 . z_free, z_j1 = a1 + slope1 . z_free */
    a2 = (g[other] - factor * g[i1]) / reduced[j2];
    a1 = (g[i1] - now->c[i1][j2] * a2) / now->c[i1][j1];
    for (k = 0; k < nf; ++k) {
        slope2[k] = -reduced[free_index[k]] / reduced[j2];
        slope1[k] = (-now->c[i1][free_index[k]] - now->c[i1][j2] * slope2[k]) / now->c[i1][j1];
    }
    for (i = 0; i < NZ; ++i) {
        for (k = 0; k < nf; ++k)
            q[i][k] = fixed[i][free_index[k]] + fixed[i][j1] * slope1[k] + fixed[i][j2] * slope2[k];
        rhs[i] = target[i] - fixed[i][j1] * a1 - fixed[i][j2] * a2;
    }
    for (k = 0; k < nf; ++k) {
        norm[k] = ZERO;
        for (i = 0; i < NZ; ++i) norm[k] += q[i][k] * q[i][k];
        for (j = 0; j < nf; ++j) upper[k][j] = ZERO;
    }
    for (k = 0; k < nf; ++k) {
        m = ZERO;
        for (i = 0; i < NZ; ++i) m += q[i][k] * q[i][k];
        if (!(m > TOLERANCE * norm[k])) { /* dependent columns: no unique start */
            c->fault = 1;
            return;
        }
        for (j = k + 1; j < nf; ++j) {
            s = ZERO;
            for (i = 0; i < NZ; ++i) s += q[i][k] * q[i][j];
            upper[k][j] = s / m;
            for (i = 0; i < NZ; ++i) q[i][j] -= upper[k][j] * q[i][k];
        }
        s = ZERO;
        for (i = 0; i < NZ; ++i) s += q[i][k] * rhs[i];
        coefficient[k] = s / m;
        for (i = 0; i < NZ; ++i) rhs[i] -= coefficient[k] * q[i][k];
    }
    for (k = nf - 1; k >= 0; --k) {
        s = coefficient[k];
        for (j = k + 1; j < nf; ++j) s -= upper[k][j] * free_z[j];
        free_z[k] = s;
    }
    s = ZERO;
    for (k = 0; k < nf; ++k) s += slope1[k] * free_z[k];
    c->z[j1] = a1 + s;
    s = ZERO;
    for (k = 0; k < nf; ++k) s += slope2[k] * free_z[k];
    c->z[j2] = a2 + s;
    for (k = 0; k < nf; ++k) c->z[free_index[k]] = free_z[k];
}

void smismo_controller_step(smismo_controller *c, const real y[SMISMO_NY],
                            const real r[SMISMO_NR], real u[SMISMO_NU])
{
    law scratch;
    const law *now;
    real w[NW], next[NZ];
#if PREDICTIVE
    real base[2], state, inputs, clipping;
#endif
    int i, j, m;
    if (c->fault || !plausible(y, r)) {
        hold_safe(c, u);
        return;
    }
    deviations(y, r, w);
    now = law_at(POSITION(y), &scratch);
#if PREDICTIVE
    predictive_command(c, w, base);
    for (j = 0; j < 2; ++j) {
        u[j] = c->u_raw[j] > LIMIT ? LIMIT : c->u_raw[j];
        u[j] = u[j] < -LIMIT ? -LIMIT : u[j];
    }
    if (!(c->u_raw[0] - c->u_raw[0] == ZERO && c->u_raw[1] - c->u_raw[1] == ZERO)) {
        hold_safe(c, u); /* the state overflowed: a command that is no number */
        return;
    }
    for (i = 0; i < SMISMO_NZ; ++i) {
        state = ZERO;
        for (m = 0; m < SMISMO_NZ; ++m) state += now->a[i][m] * c->z[m];
        inputs = ZERO;
        for (m = 0; m < NW; ++m) inputs += now->b[i][m] * w[m];
        clipping = ZERO;
        for (j = 0; j < 2; ++j) clipping += now->e[i][j] * (u[j] - base[j]);
        next[i] = state + inputs + clipping;
    }
#else
    for (j = 0; j < 2; ++j) {
        c->u_raw[j] = U0[j];
        for (i = 0; i < SMISMO_NZ; ++i) c->u_raw[j] += now->c[j][i] * c->z[i];
        for (i = 0; i < NW; ++i) c->u_raw[j] += now->d[j][i] * w[i];
        u[j] = c->u_raw[j] < -LIMIT ? -LIMIT : c->u_raw[j];
        u[j] = u[j] > LIMIT ? LIMIT : u[j];
    }
    if (!(c->u_raw[0] - c->u_raw[0] == ZERO && c->u_raw[1] - c->u_raw[1] == ZERO)) {
        hold_safe(c, u); /* the state overflowed: a command that is no number */
        return;
    }
    for (i = 0; i < SMISMO_NZ; ++i) {
        next[i] = ZERO;
        for (m = 0; m < SMISMO_NZ; ++m) next[i] += now->a[i][m] * c->z[m];
        for (m = 0; m < NW; ++m) next[i] += now->b[i][m] * w[m];
        for (j = 0; j < 2; ++j) next[i] += now->e[i][j] * (u[j] - c->u_raw[j]);
    }
#endif
    for (i = 0; i < SMISMO_NZ; ++i) c->z[i] = next[i];
}
