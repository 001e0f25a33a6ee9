/* Structure-of-arrays C peer of smismo's batch kernel, for benchmarks/bench_batch.py.
 *
 * The same work per scenario as smismo.simulation.batch_kernel without axis effects and
 * spool dynamics: groups of LANES scenarios, every quantity an array over the lanes and
 * every loop over the lanes innermost (vectorised by the compiler), the plant in the
 * forms of smismo.plant (eq. 4.9 with air through a polynomial power function, one
 * shared division for both chambers' pressure rates, reciprocals of the constants), RK4
 * with each lane's own step count, the controller realisation (z, A, B, C, D, E), the
 * noise drawn in the loop (SplitMix64 and Box-Muller, as smismo._noise), and all of the
 * kernel's sums (squared errors, saturated samples, extreme pressures, the trapezoids of
 * the twelve power flows, the last velocity). Written for measurement only: smismo's
 * physics lives in smismo/plant; the benchmark checks that both give the same sums before
 * it compares their speed.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#define LANES 32
#define FIELDS 37
#define FLOWS 12
#define MAX_ORDER 16

enum { /* smismo.plant.PlantConstants, in field order */
    PISTON_AREA, ROD_AREA, STROKE, DEAD_VOLUME_PISTON, DEAD_VOLUME_ROD, MASS, VISCOUS,
    COULOMB, WEIGHT, SUPPLY, TANK, PISTON_GAIN, ROD_GAIN, BULK, AIR, POLYTROPIC, ATMOSPHERIC,
    LAMINAR, FRICTION_VELOCITY, CAVITATION, STOP_STIFFNESS, STOP_DAMPING, SPOOL,
    PISTON_SPOOL_FREQUENCY, PISTON_SPOOL_DAMPING, ROD_SPOOL_FREQUENCY, ROD_SPOOL_DAMPING,
    DEAD_BAND, FLOW_ASYMMETRY, INVERSE_MASS, INVERSE_LAMINAR, ROOT_LAMINAR,
    INVERSE_FRICTION_VELOCITY, AIR_RATIO, INVERSE_ATMOSPHERIC, INVERSE_INDEX,
    INVERSE_CAVITATION
};

enum { SUM_VELOCITY, SUM_ROD, SUM_SATURATED, SUM_FLOW0, SUM_KINETIC = SUM_FLOW0 + FLOWS,
       SUM_LOW, SUM_HIGH, SUM_COMPLETED, SUM_COUNT };

typedef double Rows[LANES];

static const double LN2_HI = 6.93147180369123816490e-01, LN2_LO = 1.90821492927058770002e-10;

static inline __attribute__((always_inline)) int64_t bits_of(double x) { int64_t b; memcpy(&b, &x, 8); return b; }
static inline __attribute__((always_inline)) double float_of(int64_t b) { double x; memcpy(&x, &b, 8); return x; }

static inline __attribute__((always_inline)) double log_series(double s2) {
    static const double c[11] = {2.0 / 3, 2.0 / 5, 2.0 / 7, 2.0 / 9, 2.0 / 11, 2.0 / 13,
                                 2.0 / 15, 2.0 / 17, 2.0 / 19, 2.0 / 21, 2.0 / 23};
    double s4 = s2 * s2, s8 = s4 * s4;
    double a0 = fma(c[1], s2, c[0]), a1 = fma(c[3], s2, c[2]), a2 = fma(c[5], s2, c[4]);
    double a3 = fma(c[7], s2, c[6]), a4 = fma(c[9], s2, c[8]), a5 = c[10];
    double b0 = fma(a1, s4, a0), b1 = fma(a3, s4, a2), b2 = fma(a5, s4, a4);
    return fma(fma(b2, s8, b1), s8, b0);
}

/* x = m 2^e with m in [sqrt(1/2), sqrt(2)), from the representation of a normal x > 0 */
static inline __attribute__((always_inline)) void reduced(int64_t bits, double *e, double *m) {
    double exponent = float_of((int64_t)((uint64_t)bits >> 52) | 0x4330000000000000LL)
                      - (4503599627370496.0 + 1023.0);
    double mantissa = float_of((bits & 0x000FFFFFFFFFFFFFLL) | 0x3FF0000000000000LL);
    int big = mantissa > 1.4142135623730951;
    *m = big ? 0.5 * mantissa : mantissa;
    *e = big ? exponent + 1.0 : exponent;
}

/* x^y for x > 0 normal: log as hi + lo, exp by its Taylor polynomial (smismo._vecmath) */
static inline __attribute__((always_inline)) double power(double x, double y) {
    double e, m;
    reduced(bits_of(x), &e, &m);
    double f = m - 1.0, d_hi = m + 1.0;
    double bb = d_hi - m, d_lo = (m - (d_hi - bb)) + (1.0 - bb);
    double q = 1.0 / d_hi, s = f * q;
    double s_lo = (-fma(s, d_hi, -f) - s * d_lo) * q;
    double s2 = s * s, tail = s * s2 * log_series(s2);
    double a = e * LN2_HI, t = 2.0 * s, hi = a + t, tb = hi - a;
    double err = (a - (hi - tb)) + (t - tb);
    double lo = err + 2.0 * s_lo + tail + e * LN2_LO;
    double t_hi = y * hi, t_lo = fma(y, hi, -t_hi) + y * lo;
    double shifted = t_hi * 1.44269504088896338700 + 6755399441055744.0;
    double k = shifted - 6755399441055744.0;
    double r = (t_hi - k * LN2_HI) + (t_lo - k * LN2_LO);
    static const double E[14] = {1.0, 1.0, 1.0 / 2, 1.0 / 6, 1.0 / 24, 1.0 / 120, 1.0 / 720,
                                 1.0 / 5040, 1.0 / 40320, 1.0 / 362880, 1.0 / 3628800,
                                 1.0 / 39916800, 1.0 / 479001600, 1.0 / 6227020800};
    double r2 = r * r, r4 = r2 * r2, r8 = r4 * r4;
    double a0 = fma(E[2], r, E[1]), a1 = fma(E[4], r, E[3]), a2 = fma(E[6], r, E[5]);
    double a3 = fma(E[8], r, E[7]), a4 = fma(E[10], r, E[9]), a5 = fma(E[12], r, E[11]);
    double b0 = fma(a1, r2, a0), b1 = fma(a3, r2, a2), b2 = fma(a5, r2, a4);
    double c0 = fma(b1, r4, b0), c1 = fma(E[13], r4, b2);
    double poly = fma(r, fma(c1, r8, c0), 1.0);
    return poly * float_of((bits_of(shifted) - bits_of(6755399441055744.0) + 1023) << 52);
}

static inline __attribute__((always_inline)) double log_short(double x) {
    double e, m;
    reduced(bits_of(x), &e, &m);
    double s = (m - 1.0) / (m + 1.0), s2 = s * s;
    return e * LN2_HI + (2.0 * s + (s * s2 * log_series(s2) + e * LN2_LO));
}

static inline __attribute__((always_inline)) uint64_t mix(uint64_t key, uint64_t counter) {
    uint64_t z = key + (counter + 1) * 0x9E3779B97F4A7C15ULL;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

static inline __attribute__((always_inline)) double cos_turns(double u) {
    double b = fabs(u - 0.5);
    int near = b <= 0.25;
    double t = 6.283185307179586 * (near ? b : 0.5 - b), t2 = t * t;
    static const double c[12] = {1.0, -1.0 / 2, 1.0 / 24, -1.0 / 720, 1.0 / 40320,
                                 -1.0 / 3628800, 1.0 / 479001600, -1.0 / 87178291200.0,
                                 1.0 / 20922789888000.0, -1.0 / 6402373705728000.0,
                                 1.0 / 2432902008176640000.0, -1.0 / 1.1240007277776077e21};
    double p = ((c[11] * t2 + c[10]) * t2 + c[9]) * t2 + c[8];
    p = (((p * t2 + c[7]) * t2 + c[6]) * t2 + c[5]) * t2 + c[4];
    p = (((p * t2 + c[3]) * t2 + c[2]) * t2 + c[1]) * t2 + c[0];
    return near ? -p : p;
}

/* two normals from 64 random bits: Box-Muller on their 32-bit halves (smismo._noise) */
static inline __attribute__((always_inline)) void box_muller(uint64_t bits, double *z0, double *z1) {
    double top = float_of((int64_t)((bits >> 32) | 0x4330000000000000ULL)) - 4503599627370496.0;
    double bottom = float_of((int64_t)((bits & 0xFFFFFFFFULL) | 0x4330000000000000ULL)) - 4503599627370496.0;
    double u1 = 1.0 - top * 0x1p-32, u2 = bottom * 0x1p-32;
    double radius = sqrt(-2.0 * log_short(u1));
    double quarter = u2 - 0.25;
    quarter = quarter < 0.0 ? quarter + 1.0 : quarter;
    *z0 = radius * cos_turns(u2);
    *z1 = radius * cos_turns(quarter);
}

static inline __attribute__((always_inline)) double larger(double a, double b) { return b > a ? b : a; }
static inline __attribute__((always_inline)) double smaller(double a, double b) { return b < a ? b : a; }

static inline __attribute__((always_inline)) double clip1(double v) { return v > 1.0 ? 1.0 : (v < -1.0 ? -1.0 : v); }

static inline __attribute__((always_inline)) double root(double dp, const Rows *t, int l) {
    double z = dp * t[INVERSE_LAMINAR][l];
    double laminar = t[ROOT_LAMINAR][l] * z * (1.25 - 0.25 * z * z);
    return fabs(dp) >= t[LAMINAR][l] ? copysign(sqrt(fabs(dp)), dp) : laminar;
}

/* numerator and denominator of the effective bulk modulus (smismo.plant.fluid) */
static inline __attribute__((always_inline)) void bulk(double p, const Rows *t, int l, double *numerator, double *denominator) {
    double absolute = p + t[ATMOSPHERIC][l];
    double positive = absolute > 0.0 ? absolute : 1.0;
    int aerated = t[AIR][l] > 0.0;
    double expansion = power(positive * t[INVERSE_ATMOSPHERIC][l], t[INVERSE_INDEX][l]);
    double compliance = (t[AIR_RATIO][l] * expansion + 1.0) * (t[POLYTROPIC][l] * positive);
    double n = aerated ? t[BULK][l] * compliance : t[BULK][l];
    *denominator = aerated ? compliance + t[BULK][l] : 1.0;
    double y = absolute * t[INVERSE_CAVITATION][l];
    n = y < 1.0 ? n * (y * (2.0 - y)) : n;
    *numerator = absolute > 0.0 ? n : 0.0;
}


static inline __attribute__((always_inline)) void rates(double x_p, double v, double p_p, double p_r, double u_p, double u_r,
                         double force, const Rows *t, int l, double *o0, double *o1, double *o2,
                         double *o3) {
    double x_vp = clip1(u_p), x_vr = clip1(u_r);
    double k_p = t[PISTON_GAIN][l], k_r = t[ROD_GAIN][l];
    double q_p = k_p * x_vp * root(x_vp >= 0.0 ? t[SUPPLY][l] - p_p : p_p - t[TANK][l], t, l);
    double q_r = k_r * x_vr * root(x_vr >= 0.0 ? p_r - t[TANK][l] : t[SUPPLY][l] - p_r, t, l);
    double position = smaller(larger(x_p, 0.0), t[STROKE][l]);
    double v_p = t[DEAD_VOLUME_PISTON][l] + t[PISTON_AREA][l] * position;
    double v_r = t[DEAD_VOLUME_ROD][l] + t[ROD_AREA][l] * (t[STROKE][l] - position);
    double push_low = larger(t[STOP_STIFFNESS][l] * (-x_p) - t[STOP_DAMPING][l] * v, 0.0);
    double push_high = larger(t[STOP_STIFFNESS][l] * (x_p - t[STROKE][l]) + t[STOP_DAMPING][l] * v, 0.0);
    double stop = x_p < 0.0 ? push_low : (x_p > t[STROKE][l] ? -push_high : 0.0);
    double z = v * t[INVERSE_FRICTION_VELOCITY][l];
    double inside = z * (1.5 - 0.5 * z * z);
    double sign = fabs(v) < t[FRICTION_VELOCITY][l] ? inside : (v >= t[FRICTION_VELOCITY][l] ? 1.0 : -1.0);
    double friction = t[VISCOUS][l] * v + t[COULOMB][l] * sign;
    double net = t[PISTON_AREA][l] * p_p - t[ROD_AREA][l] * p_r - friction - force - t[WEIGHT][l] + stop;
    double n_p, d_p, n_r, d_r;
    bulk(p_p, t, l, &n_p, &d_p);
    bulk(p_r, t, l, &n_r, &d_r);
    double compliance_p = d_p * v_p, compliance_r = d_r * v_r;
    double shared = 1.0 / (compliance_p * compliance_r);
    *o0 = v;
    *o1 = net * t[INVERSE_MASS][l];
    *o2 = n_p * (q_p - t[PISTON_AREA][l] * v) * (compliance_r * shared);
    *o3 = n_r * (t[ROD_AREA][l] * v - q_r) * (compliance_p * shared);
}

static inline __attribute__((always_inline)) double rate_bound(double x_p, double v, double p_p, double p_r, double u_p,
                                double u_r, const Rows *t, int l) {
    double x_vp = clip1(u_p), x_vr = clip1(u_r), width = t[LAMINAR][l];
    double position = smaller(larger(x_p, 0.0), t[STROKE][l]);
    double v_p = t[DEAD_VOLUME_PISTON][l] + t[PISTON_AREA][l] * position;
    double v_r = t[DEAD_VOLUME_ROD][l] + t[ROD_AREA][l] * (t[STROKE][l] - position);
    double drop_p = x_vp >= 0.0 ? t[SUPPLY][l] - p_p : p_p - t[TANK][l];
    double drop_r = x_vr >= 0.0 ? p_r - t[TANK][l] : t[SUPPLY][l] - p_r;
    double zp = drop_p / width, zr = drop_r / width;
    double slope_p = fabs(drop_p) >= width ? 0.5 / sqrt(fabs(drop_p)) : (1.25 - 0.75 * zp * zp) / sqrt(width);
    double slope_r = fabs(drop_r) >= width ? 0.5 / sqrt(fabs(drop_r)) : (1.25 - 0.75 * zr * zr) / sqrt(width);
    double dq_p = (x_vp >= 0.0 ? -t[PISTON_GAIN][l] : t[PISTON_GAIN][l]) * x_vp * slope_p;
    double dq_r = (x_vr >= 0.0 ? t[ROD_GAIN][l] : -t[ROD_GAIN][l]) * x_vr * slope_r;
    double rate = larger(t[BULK][l] / v_p * fabs(dq_p), t[BULK][l] / v_r * fabs(dq_r));
    double stiffness = t[BULK][l] * t[PISTON_AREA][l] * t[PISTON_AREA][l] / v_p
                     + t[BULK][l] * t[ROD_AREA][l] * t[ROD_AREA][l] / v_r;
    rate = larger(rate, sqrt(stiffness * t[INVERSE_MASS][l]));
    double zf = v / t[FRICTION_VELOCITY][l];
    double sign_slope = fabs(v) >= t[FRICTION_VELOCITY][l] ? 0.0 : 1.5 * (1.0 - zf * zf) / t[FRICTION_VELOCITY][l];
    rate = larger(rate, (t[VISCOUS][l] + t[COULOMB][l] * sign_slope) * t[INVERSE_MASS][l]);
    double contact = sqrt(t[STOP_STIFFNESS][l] / t[MASS][l]) + t[STOP_DAMPING][l] / t[MASS][l];
    return (x_p < 0.0 || x_p > t[STROKE][l]) ? larger(rate, contact) : rate;
}

static inline __attribute__((always_inline)) void flows_of(double x_p, double v, double p_p, double p_r, double u_p,
                            double u_r, double force, const Rows *t, int l, double *f) {
    double x_vp = clip1(u_p), x_vr = clip1(u_r);
    double q_p = t[PISTON_GAIN][l] * x_vp * root(x_vp >= 0.0 ? t[SUPPLY][l] - p_p : p_p - t[TANK][l], t, l);
    double q_r = t[ROD_GAIN][l] * x_vr * root(x_vr >= 0.0 ? p_r - t[TANK][l] : t[SUPPLY][l] - p_r, t, l);
    int from_supply = x_vp >= 0.0, to_tank = x_vr >= 0.0;
    double supply = (from_supply ? q_p : 0.0) + (to_tank ? 0.0 : -q_r);
    double tank = (from_supply ? 0.0 : -q_p) + (to_tank ? q_r : 0.0);
    double drop_p = from_supply ? t[SUPPLY][l] - p_p : p_p - t[TANK][l];
    double drop_r = to_tank ? p_r - t[TANK][l] : t[SUPPLY][l] - p_r;
    double z = v * t[INVERSE_FRICTION_VELOCITY][l];
    double inside = z * (1.5 - 0.5 * z * z);
    double sign = fabs(v) < t[FRICTION_VELOCITY][l] ? inside : (v >= t[FRICTION_VELOCITY][l] ? 1.0 : -1.0);
    double push_low = larger(t[STOP_STIFFNESS][l] * (-x_p) - t[STOP_DAMPING][l] * v, 0.0);
    double push_high = larger(t[STOP_STIFFNESS][l] * (x_p - t[STROKE][l]) + t[STOP_DAMPING][l] * v, 0.0);
    double stop = x_p < 0.0 ? push_low : (x_p > t[STROKE][l] ? -push_high : 0.0);
    f[0] = t[SUPPLY][l] * larger(supply, 0.0);
    f[1] = t[TANK][l] * larger(tank, 0.0);
    f[2] = fabs(q_p * drop_p);
    f[3] = fabs(q_r * drop_r);
    f[4] = force * v;
    f[5] = (t[VISCOUS][l] * v + t[COULOMB][l] * sign) * v;
    f[6] = t[WEIGHT][l] * v;
    f[7] = t[SUPPLY][l] * larger(-supply, 0.0);
    f[8] = t[TANK][l] * larger(-tank, 0.0);
    f[9] = p_p * (q_p - t[PISTON_AREA][l] * v);
    f[10] = p_r * (t[ROD_AREA][l] * v - q_r);
    f[11] = -stop * v;
}

/* One group of up to LANES scenarios (lanes past `count` pad the group) */
static void run_group(int count, const double *states, const double *constants, int order,
                      const double *a, const double *b, const double *cc, const double *d,
                      const double *e, const double *z0, const double *y0, const double *r0,
                      const double *u0, double limit, int samples, const double *references,
                      const double *base_forces, const double *levels, const uint64_t *keys,
                      const double *factors, double sample_time, double step_limit,
                      int max_substeps, double *sums) {
    Rows table[FIELDS];
    double x[4][LANES], k1[4][LANES], k2[4][LANES],
        k3[4][LANES], k4[4][LANES], trial[4][LANES], z[MAX_ORDER][LANES],
        z_next[MAX_ORDER][LANES], w[5][LANES], u[2][LANES], raw[2][LANES], noise[3][LANES],
        force[LANES], h[LANES], sixth[LANES], rate[LANES], level[LANES], factor[3][LANES],
        tally[3][LANES], low[LANES], high[LANES], last_v[LANES], energy[FLOWS][LANES],
        previous[FLOWS][LANES], alive[LANES];
    int steps[LANES], completed[LANES];
    uint64_t key[LANES];
    for (int l = 0; l < LANES; l++) {
        int s = l < count ? l : 0;
        for (int f = 0; f < FIELDS; f++) table[f][l] = constants[s * FIELDS + f];
        for (int i = 0; i < 4; i++) x[i][l] = states[s * 4 + i];
        for (int i = 0; i < order; i++) z[i][l] = z0[s * order + i];
        level[l] = levels[s];
        key[l] = keys[s];
        for (int j = 0; j < 3; j++) factor[j][l] = factors[s * 3 + j];
        for (int j = 0; j < 3; j++) tally[j][l] = 0.0;
        for (int j = 0; j < FLOWS; j++) energy[j][l] = previous[j][l] = 0.0;
        low[l] = INFINITY; high[l] = -INFINITY; last_v[l] = 0.0;
        alive[l] = l < count ? 1.0 : 0.0;
        completed[l] = samples;
    }
    for (int k = 0; k < samples; k++) {
        int running = 0;
        for (int l = 0; l < count; l++) {
            if (alive[l] != 0.0) {
                for (int i = 0; i < 4; i++) if (!isfinite(x[i][l])) alive[l] = 0.0;
                if (alive[l] != 0.0) running = 1; else completed[l] = k;
            }
        }
        if (!running) break;
#pragma omp simd
        for (int l = 0; l < LANES; l++) {
            double n0, n1, n2, unused;
            box_muller(mix(key[l], (uint64_t)(2 * k)), &n0, &n1);
            box_muller(mix(key[l], (uint64_t)(2 * k + 1)), &n2, &unused);
            noise[0][l] = factor[0][l] * n0;
            noise[1][l] = factor[1][l] * n1;
            noise[2][l] = factor[2][l] * n2;
        }
        for (int l = 0; l < LANES; l++) {
            force[l] = base_forces[k] * level[l];
            for (int i = 0; i < 3; i++) w[i][l] = x[i + 1][l] + noise[i][l] - y0[i];
            w[3][l] = references[2 * k] - r0[0];
            w[4][l] = references[2 * k + 1] - r0[1];
        }
        for (int j = 0; j < 2; j++) {
            for (int l = 0; l < LANES; l++) raw[j][l] = u0[j];
            for (int i = 0; i < order; i++)
                for (int l = 0; l < LANES; l++) raw[j][l] += cc[j * order + i] * z[i][l];
            for (int i = 0; i < 5; i++)
                for (int l = 0; l < LANES; l++) raw[j][l] += d[j * 5 + i] * w[i][l];
            for (int l = 0; l < LANES; l++)
                u[j][l] = raw[j][l] > limit ? limit : (raw[j][l] < -limit ? -limit : raw[j][l]);
        }
        for (int i = 0; i < order; i++) {
            for (int l = 0; l < LANES; l++) z_next[i][l] = 0.0;
            for (int m = 0; m < order; m++)
                for (int l = 0; l < LANES; l++) z_next[i][l] += a[i * order + m] * z[m][l];
            for (int m = 0; m < 5; m++)
                for (int l = 0; l < LANES; l++) z_next[i][l] += b[i * 5 + m] * w[m][l];
            for (int j = 0; j < 2; j++)
                for (int l = 0; l < LANES; l++)
                    z_next[i][l] += e[i * 2 + j] * (u[j][l] - raw[j][l]);
        }
        for (int i = 0; i < order; i++)
            for (int l = 0; l < LANES; l++) z[i][l] = z_next[i][l];
#pragma omp simd
        for (int l = 0; l < LANES; l++) { /* the sums of this sample */
            double f[FLOWS];
            int live = alive[l] != 0.0;
            double ev = x[1][l] - references[2 * k], ep = x[3][l] - references[2 * k + 1];
            tally[0][l] = live ? tally[0][l] + ev * ev : tally[0][l];
            tally[1][l] = live ? tally[1][l] + ep * ep : tally[1][l];
            int saturated = fabs(raw[0][l]) >= 1.0 || fabs(raw[1][l]) >= 1.0;
            tally[2][l] = live && saturated ? tally[2][l] + 1.0 : tally[2][l];
            double lo = smaller(x[2][l], x[3][l]), hi = larger(x[2][l], x[3][l]);
            low[l] = live ? smaller(low[l], lo) : low[l];
            high[l] = live ? larger(high[l], hi) : high[l];
            last_v[l] = live ? x[1][l] : last_v[l];
            flows_of(x[0][l], x[1][l], x[2][l], x[3][l], u[0][l], u[1][l], force[l], table, l, f);
            int on = live && k > 0;
#pragma GCC unroll 12
            for (int j = 0; j < FLOWS; j++) {
                double trapezoid = 0.5 * (previous[j][l] + f[j]) * sample_time;
                energy[j][l] = on ? energy[j][l] + trapezoid : energy[j][l];
                previous[j][l] = f[j];
            }
        }
#pragma omp simd
        for (int l = 0; l < LANES; l++) {
            rate[l] = rate_bound(x[0][l], x[1][l], x[2][l], x[3][l], u[0][l], u[1][l], table, l);
        }
        int most = 1;
        for (int l = 0; l < LANES; l++) {
            int n = (int)ceil(sample_time * rate[l] / step_limit);
            n = isfinite(rate[l]) ? n : 1;
            n = n < 1 ? 1 : (n > max_substeps ? max_substeps : n);
            steps[l] = l < count ? n : 0;
            h[l] = l < count ? sample_time / n : 0.0;
            sixth[l] = h[l] / 6.0;
            most = steps[l] > most ? steps[l] : most;
        }
        for (int s = 0; s < most; s++) {
#pragma omp simd
            for (int l = 0; l < LANES; l++)
                rates(x[0][l], x[1][l], x[2][l], x[3][l], u[0][l], u[1][l], force[l], table, l,
                      &k1[0][l], &k1[1][l], &k1[2][l], &k1[3][l]);
            for (int i = 0; i < 4; i++)
                for (int l = 0; l < LANES; l++) trial[i][l] = x[i][l] + 0.5 * h[l] * k1[i][l];
#pragma omp simd
            for (int l = 0; l < LANES; l++)
                rates(trial[0][l], trial[1][l], trial[2][l], trial[3][l], u[0][l], u[1][l],
                      force[l], table, l, &k2[0][l], &k2[1][l], &k2[2][l], &k2[3][l]);
            for (int i = 0; i < 4; i++)
                for (int l = 0; l < LANES; l++) trial[i][l] = x[i][l] + 0.5 * h[l] * k2[i][l];
#pragma omp simd
            for (int l = 0; l < LANES; l++)
                rates(trial[0][l], trial[1][l], trial[2][l], trial[3][l], u[0][l], u[1][l],
                      force[l], table, l, &k3[0][l], &k3[1][l], &k3[2][l], &k3[3][l]);
            for (int i = 0; i < 4; i++)
                for (int l = 0; l < LANES; l++) trial[i][l] = x[i][l] + h[l] * k3[i][l];
#pragma omp simd
            for (int l = 0; l < LANES; l++)
                rates(trial[0][l], trial[1][l], trial[2][l], trial[3][l], u[0][l], u[1][l],
                      force[l], table, l, &k4[0][l], &k4[1][l], &k4[2][l], &k4[3][l]);
            for (int i = 0; i < 4; i++)
                for (int l = 0; l < LANES; l++) {
                    double advanced = x[i][l] + sixth[l] * (k1[i][l] + 2.0 * k2[i][l] + 2.0 * k3[i][l] + k4[i][l]);
                    x[i][l] = s < steps[l] ? advanced : x[i][l];
                }
        }
    }
    for (int l = 0; l < count; l++) {
        double *out = sums + l * SUM_COUNT;
        for (int j = 0; j < 3; j++) out[j] = tally[j][l];
        for (int j = 0; j < FLOWS; j++) out[SUM_FLOW0 + j] = energy[j][l];
        double start = states[l * 4 + 1];
        out[SUM_KINETIC] = alive[l] != 0.0 ? 0.5 * table[MASS][l] * (last_v[l] * last_v[l] - start * start) : 0.0;
        out[SUM_LOW] = low[l];
        out[SUM_HIGH] = high[l];
        out[SUM_COMPLETED] = completed[l];
    }
}

/* Scenarios `first` to `last - 1` of a batch, group after group (one thread) */
int run_batch(int first, int last, const double *states, const double *constants, int order,
              const double *a, const double *b, const double *cc, const double *d,
              const double *e, const double *z0, const double *y0, const double *r0,
              const double *u0, double limit, int samples, const double *references,
              const double *base_forces, const double *levels, const uint64_t *keys,
              const double *factors, double sample_time, double step_limit, int max_substeps,
              double *sums) {
    if (order > MAX_ORDER) return -1;
    for (int g = first; g < last; g += LANES) {
        int count = last - g < LANES ? last - g : LANES;
        run_group(count, states + 4 * g, constants + FIELDS * g, order, a, b, cc, d, e,
                  z0 + order * g, y0, r0, u0, limit, samples, references, base_forces,
                  levels + g, keys + g, factors + 3 * g, sample_time, step_limit, max_substeps,
                  sums + SUM_COUNT * g);
    }
    return 0;
}
