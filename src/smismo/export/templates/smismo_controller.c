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
#include "smismo_predictive.c"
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
