/* Minimal C peer of smismo's compiled closed-loop kernel, for benchmarks/bench_closed_loop.py.
 *
 * The same loop as smismo.simulation.kernel.run_closed_loop for the nonlinear plant: at each
 * sample the controller realisation (z, A, B, C, D, E), clipping at the valve limits, then
 * RK4 steps (as many as the plant's local rate asks for) of the plant equations of
 * smismo.plant (regularised orifice law,
 * smoothed Coulomb friction, cavitation taper, end stops; no spool dynamics). The constants
 * arrive in the field order of smismo.plant.PlantConstants. Written for measurement only:
 * smismo's physics lives in smismo/plant.py; the benchmark checks that both give the same
 * trajectory before it compares their speed.
 */
#include <math.h>

enum {
    PISTON_AREA, ROD_AREA, STROKE, DEAD_VOLUME_PISTON, DEAD_VOLUME_ROD, MASS, VISCOUS,
    COULOMB, WEIGHT, SUPPLY, TANK, PISTON_GAIN, ROD_GAIN, BULK, AIR, POLYTROPIC, ATMOSPHERIC,
    LAMINAR, FRICTION_VELOCITY, CAVITATION, STOP_STIFFNESS, STOP_DAMPING
};

static double signed_sqrt(double dp, double width) {
    double magnitude = fabs(dp);
    if (magnitude >= width) return copysign(sqrt(magnitude), dp);
    double z = dp / width;
    return sqrt(width) * z * (1.25 - 0.25 * z * z);
}

static double smooth_sign(double v, double width) {
    if (v >= width) return 1.0;
    if (v <= -width) return -1.0;
    double z = v / width;
    return z * (1.5 - 0.5 * z * z);
}

static double bulk_modulus(double p, const double *c) {
    double absolute = p + c[ATMOSPHERIC];
    if (absolute <= 0.0) return 0.0;
    double beta = c[BULK];
    if (c[AIR] > 0.0) {
        double index = c[POLYTROPIC];
        double ratio = (1.0 - c[AIR]) / c[AIR];
        double air = 1.0 / (ratio * pow(absolute / c[ATMOSPHERIC], 1.0 / index) + 1.0);
        beta = 1.0 / (1.0 / c[BULK] + air / (index * absolute));
    }
    double y = absolute / c[CAVITATION];
    if (y < 1.0) beta *= y * (2.0 - y);
    return beta;
}

static double signed_sqrt_slope(double dp, double width) {
    double magnitude = fabs(dp);
    if (magnitude >= width) return 0.5 / sqrt(magnitude);
    double z = dp / width;
    return (1.25 - 0.75 * z * z) / sqrt(width);
}

static double smooth_sign_slope(double v, double width) {
    if (fabs(v) >= width) return 0.0;
    double z = v / width;
    return 1.5 * (1.0 - z * z) / width;
}

static double clip(double value, double limit) {
    return value > limit ? limit : (value < -limit ? -limit : value);
}

static void derivatives(const double *x, const double *u, double force, const double *c, double *out) {
    double x_p = x[0], v = x[1], p_p = x[2], p_r = x[3];
    double x_vp = clip(u[0], 1.0), x_vr = clip(u[1], 1.0);
    double width = c[LAMINAR];
    double q_p = x_vp >= 0.0 ? c[PISTON_GAIN] * x_vp * signed_sqrt(c[SUPPLY] - p_p, width)
                             : c[PISTON_GAIN] * x_vp * signed_sqrt(p_p - c[TANK], width);
    double q_r = x_vr >= 0.0 ? c[ROD_GAIN] * x_vr * signed_sqrt(p_r - c[TANK], width)
                             : c[ROD_GAIN] * x_vr * signed_sqrt(c[SUPPLY] - p_r, width);
    double position = fmin(fmax(x_p, 0.0), c[STROKE]);
    double v_p = c[DEAD_VOLUME_PISTON] + c[PISTON_AREA] * position;
    double v_r = c[DEAD_VOLUME_ROD] + c[ROD_AREA] * (c[STROKE] - position);
    double stop = 0.0;
    if (x_p < 0.0) {
        double push = c[STOP_STIFFNESS] * (-x_p) - c[STOP_DAMPING] * v;
        stop = push > 0.0 ? push : 0.0;
    } else if (x_p > c[STROKE]) {
        double push = c[STOP_STIFFNESS] * (x_p - c[STROKE]) + c[STOP_DAMPING] * v;
        stop = push > 0.0 ? -push : 0.0;
    }
    double friction = c[VISCOUS] * v + c[COULOMB] * smooth_sign(v, c[FRICTION_VELOCITY]);
    double net = c[PISTON_AREA] * p_p - c[ROD_AREA] * p_r - friction - force - c[WEIGHT] + stop;
    out[0] = v;
    out[1] = net / c[MASS];
    out[2] = bulk_modulus(p_p, c) / v_p * (q_p - c[PISTON_AREA] * v);
    out[3] = bulk_modulus(p_r, c) / v_r * (c[ROD_AREA] * v - q_r);
}

/* smismo.plant.local_rate without spool dynamics */
static double local_rate(const double *x, const double *u, const double *c) {
    double x_p = x[0], v = x[1], p_p = x[2], p_r = x[3];
    double x_vp = clip(u[0], 1.0), x_vr = clip(u[1], 1.0);
    double width = c[LAMINAR];
    double position = fmin(fmax(x_p, 0.0), c[STROKE]);
    double v_p = c[DEAD_VOLUME_PISTON] + c[PISTON_AREA] * position;
    double v_r = c[DEAD_VOLUME_ROD] + c[ROD_AREA] * (c[STROKE] - position);
    double beta_p = c[BULK], beta_r = c[BULK]; /* beta_e <= beta_0 */
    double dq_p = x_vp >= 0.0 ? -c[PISTON_GAIN] * x_vp * signed_sqrt_slope(c[SUPPLY] - p_p, width)
                              : c[PISTON_GAIN] * x_vp * signed_sqrt_slope(p_p - c[TANK], width);
    double dq_r = x_vr >= 0.0 ? c[ROD_GAIN] * x_vr * signed_sqrt_slope(p_r - c[TANK], width)
                              : -c[ROD_GAIN] * x_vr * signed_sqrt_slope(c[SUPPLY] - p_r, width);
    double rate = fmax(beta_p / v_p * fabs(dq_p), beta_r / v_r * fabs(dq_r));
    double stiffness = beta_p * c[PISTON_AREA] * c[PISTON_AREA] / v_p
                     + beta_r * c[ROD_AREA] * c[ROD_AREA] / v_r;
    rate = fmax(rate, sqrt(stiffness / c[MASS]));
    double friction = c[VISCOUS] + c[COULOMB] * smooth_sign_slope(v, c[FRICTION_VELOCITY]);
    rate = fmax(rate, friction / c[MASS]);
    if (x_p < 0.0 || x_p > c[STROKE])
        rate = fmax(rate, sqrt(c[STOP_STIFFNESS] / c[MASS]) + c[STOP_DAMPING] / c[MASS]);
    return rate;
}

int run_closed_loop(const double *initial_state, const double *c, int order,
                    const double *a, const double *b, const double *cc, const double *d,
                    const double *e, const double *initial_controller,
                    const double *y0, const double *r0, const double *u0, double limit,
                    int samples, const double *references, const double *forces,
                    const double *noise, double sample_time, double step_limit,
                    int max_substeps, double *states_out, double *commands_out) {
    double x[4], z[8], z_next[8], w[5], u[2], raw[2];
    double k1[4], k2[4], k3[4], k4[4], trial[4];
    for (int i = 0; i < 4; i++) x[i] = initial_state[i];
    for (int i = 0; i < order; i++) z[i] = initial_controller[i];
    for (int k = 0; k < samples; k++) {
        for (int i = 0; i < 4; i++) {
            if (!isfinite(x[i])) return k;
            states_out[4 * k + i] = x[i];
        }
        for (int i = 0; i < 3; i++) w[i] = x[i + 1] + noise[3 * k + i] - y0[i];
        w[3] = references[2 * k] - r0[0];
        w[4] = references[2 * k + 1] - r0[1];
        for (int j = 0; j < 2; j++) {
            double value = u0[j];
            for (int i = 0; i < order; i++) value += cc[j * order + i] * z[i];
            for (int i = 0; i < 5; i++) value += d[j * 5 + i] * w[i];
            raw[j] = value;
            u[j] = clip(value, limit);
        }
        for (int i = 0; i < order; i++) {
            double value = 0.0;
            for (int m = 0; m < order; m++) value += a[i * order + m] * z[m];
            for (int m = 0; m < 5; m++) value += b[i * 5 + m] * w[m];
            for (int j = 0; j < 2; j++) value += e[i * 2 + j] * (u[j] - raw[j]);
            z_next[i] = value;
        }
        for (int i = 0; i < order; i++) z[i] = z_next[i];
        commands_out[2 * k] = u[0];
        commands_out[2 * k + 1] = u[1];
        int substeps = (int)ceil(sample_time * local_rate(x, u, c) / step_limit);
        substeps = substeps < 1 ? 1 : (substeps > max_substeps ? max_substeps : substeps);
        double h = sample_time / substeps;
        for (int s = 0; s < substeps; s++) {
            derivatives(x, u, forces[k], c, k1);
            for (int i = 0; i < 4; i++) trial[i] = x[i] + 0.5 * h * k1[i];
            derivatives(trial, u, forces[k], c, k2);
            for (int i = 0; i < 4; i++) trial[i] = x[i] + 0.5 * h * k2[i];
            derivatives(trial, u, forces[k], c, k3);
            for (int i = 0; i < 4; i++) trial[i] = x[i] + h * k3[i];
            derivatives(trial, u, forces[k], c, k4);
            for (int i = 0; i < 4; i++) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    return samples;
}
