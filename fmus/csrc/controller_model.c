/* Every controller variant of the native FMUs (model.h): what fmus/controller_slave.py
 * and controller/ do with kernel = 1, in C. One file serves the five variants; the
 * table's NATIVE_VARIANT picks one when the core is made.
 *
 * - afftc, afftc_nonsmooth, afftc_no_inverse: the AFFTC law, eqs. (24)-(40), with the
 *   smooth backlash inverse of eqs. (10)-(12), the nonsmooth one or none. A step is
 *   controller/kernel.c's afftc_step on the context the Python edition fills. With
 *   adaptive_integration = 1 the Python runs its numpy code (the kernel has forward
 *   Euler only); here exact_step below writes that code out, operation for operation.
 * - pd: command_j = -(Kp_j tip_j + Kd_j tip_vel_j) (controller/pd.py).
 * - none: command 0.
 * The parameter checks are controller/parameters.py's resolve (same order, same words);
 * no parameter is tunable (the model description says fixed), so model_retune has
 * nothing to apply.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model_table.h"

/* controller/kernel.c in this translation unit: its context (afftc_ctx) and step, the
 * same definitions the Python edition mirrors in ctypes (nativebuild ships the kernel
 * under sources/ as an included file) */
#include "kernel.c"

/* the kernel's inverse codes (SMOOTH, NONSMOOTH, NO_INVERSE), then the two baselines */
enum { PD = 3, NONE = 4, UNKNOWN = -1 };

static const struct { const char *name; int code; } VARIANTS[] = {
    {"afftc", SMOOTH}, {"afftc_nonsmooth", NONSMOOTH}, {"afftc_no_inverse", NO_INVERSE},
    {"pd", PD}, {"none", NONE},
};
#define N_VARIANTS (sizeof VARIANTS / sizeof VARIANTS[0])

/* The measurements are the table's twelve inputs and the outputs its thirty, in
 * controller/interface.py's order (the model description's order): checked here. */
#define SAME(a, b) ((a) == (b))
typedef char inputs_in_order[
    SAME(V_tip_e, V_tip_d + 1) && SAME(V_tip_f, V_tip_d + 2) && SAME(V_tip_vel_d, V_tip_d + 3)
    && SAME(V_tip_vel_f, V_tip_d + 5) && SAME(V_tip_slope_d, V_tip_d + 6)
    && SAME(V_tip_slope_f, V_tip_d + 8) && SAME(V_tip_slope_rate_d, V_tip_d + 9)
    && SAME(V_tip_slope_rate_f, V_tip_d + 11) ? 1 : -1];
typedef char outputs_in_order[
    SAME(V_command_f, V_command_d + 2) && SAME(V_pi_d, V_command_d + 3)
    && SAME(V_pi_rate_d, V_command_d + 6) && SAME(V_s_d, V_command_d + 9)
    && SAME(V_Lambda_hat_d, V_command_d + 12) && SAME(V_rho_hat_d, V_command_d + 15)
    && SAME(V_gap_right_hat_d, V_command_d + 18) && SAME(V_gap_left_hat_d, V_command_d + 21)
    && SAME(V_sigma_hat_d, V_command_d + 24) && SAME(V_q_hat_f, V_command_d + 29) ? 1 : -1];

/* The rules of controller/parameters.py. */
enum { POSITIVE, FINITE, NONNEGATIVE, FLAG };

typedef struct {
    const char *name;
    int slot;
    int rule;
} parameter;

#define PER_DIRECTION(base, rule) \
    {#base "_d", V_##base##_d, rule}, {#base "_e", V_##base##_e, rule}, \
    {#base "_f", V_##base##_f, rule}

/* In PARAMETER_TABLE order: resolve checks them in this order. */
static const parameter PARAMETERS[] = {
    PER_DIRECTION(k, POSITIVE), PER_DIRECTION(z, POSITIVE), PER_DIRECTION(epsilon, POSITIVE),
    PER_DIRECTION(Delta, POSITIVE), PER_DIRECTION(gamma, POSITIVE),
    PER_DIRECTION(gamma_sigma, POSITIVE), PER_DIRECTION(iota, POSITIVE),
    PER_DIRECTION(P, POSITIVE), PER_DIRECTION(slope_min, POSITIVE),
    PER_DIRECTION(slope_max, POSITIVE), PER_DIRECTION(gap_right_min, FINITE),
    PER_DIRECTION(gap_right_max, FINITE), PER_DIRECTION(gap_left_min, FINITE),
    PER_DIRECTION(gap_left_max, FINITE), PER_DIRECTION(slope_init, POSITIVE),
    PER_DIRECTION(gap_right_init, FINITE), PER_DIRECTION(gap_left_init, FINITE),
    PER_DIRECTION(q_hat_init, FINITE), PER_DIRECTION(Kp, POSITIVE),
    PER_DIRECTION(Kd, POSITIVE),
    {"c_pi", V_c_pi, POSITIVE}, {"r_decay", V_r_decay, NONNEGATIVE},
    {"riser_length", V_riser_length, POSITIVE}, {"vessel_mass", V_vessel_mass, POSITIVE},
    {"differentiate", V_differentiate, FLAG}, {"kernel", V_kernel, FLAG},
    {"adaptive_integration", V_adaptive_integration, FLAG},
};
#define N_PARAMETERS (sizeof PARAMETERS / sizeof PARAMETERS[0])

#define DIR3(name) {V_##name##_d, V_##name##_e, V_##name##_f}

/* The projection box of eq. (40), (lower, upper, initial) per component. */
static const struct { const char *lo, *hi, *init; int lo_slot[3], hi_slot[3], init_slot[3]; }
BOX[3] = {
    {"slope_min", "slope_max", "slope_init", DIR3(slope_min), DIR3(slope_max),
     DIR3(slope_init)},
    {"gap_right_min", "gap_right_max", "gap_right_init", DIR3(gap_right_min),
     DIR3(gap_right_max), DIR3(gap_right_init)},
    {"gap_left_min", "gap_left_max", "gap_left_init", DIR3(gap_left_min),
     DIR3(gap_left_max), DIR3(gap_left_init)},
};

static const char DIRECTIONS[3] = {'d', 'e', 'f'};

struct native_core {
    int variant;            /* SMOOTH ... NONE, UNKNOWN */
    int exact;              /* adaptive_integration = 1 (AFFTC variants) */
    int started;
    afftc_ctx ctx;          /* gains and estimates (AFFTC); sensors and pi history (all) */
    double kp[3], kd[3], c_pi, length;    /* the baselines */
};

/* resolve(): 0, or 1 with the message of the first bad parameter. */
static int check_parameters(const double *values, char *message)
{
    char a[32], b[32], c[32];
    for (size_t i = 0; i < N_PARAMETERS; i++) {
        const double v = values[PARAMETERS[i].slot];
        const int rule = PARAMETERS[i].rule;
        const char *reason = !isfinite(v) ? "must be finite"
            : rule == POSITIVE && !(v > 0.0) ? "must be positive"
            : rule == NONNEGATIVE && !(v >= 0.0) ? "must be non-negative"
            : rule == FLAG && v != 0.0 && v != 1.0 ? "must be 0 or 1" : NULL;
        if (reason != NULL) {
            native_repr(v, a);
            snprintf(message, NATIVE_MESSAGE_SIZE, "parameter '%s' = %s: %s",
                     PARAMETERS[i].name, a, reason);
            return 1;
        }
    }
    for (int j = 0; j < 3; j++)
        for (int k = 0; k < 3; k++) {
            const double lo = values[BOX[k].lo_slot[j]], hi = values[BOX[k].hi_slot[j]];
            const double init = values[BOX[k].init_slot[j]];
            native_repr(lo, a);
            native_repr(hi, b);
            native_repr(init, c);
            if (!(lo < hi)) {
                snprintf(message, NATIVE_MESSAGE_SIZE,
                         "parameter '%s_%c' = %s: must be below %s_%c = %s",
                         BOX[k].lo, DIRECTIONS[j], a, BOX[k].hi, DIRECTIONS[j], b);
                return 1;
            }
            if (!(lo <= init && init <= hi)) {
                snprintf(message, NATIVE_MESSAGE_SIZE,
                         "parameter '%s_%c' = %s: must lie in [%s_%c, %s_%c] = [%s, %s]",
                         BOX[k].init, DIRECTIONS[j], c, BOX[k].lo, DIRECTIONS[j],
                         BOX[k].hi, DIRECTIONS[j], a, b);
                return 1;
            }
        }
    return 0;
}

static double per(const double *values, const int slot[3], int j) { return values[slot[j]]; }

/* AfftcGains.from_values and _NativeAfftc's context: the gains and the products the law
 * forms once (4 iota, 2 k, c_pi L, m c_pi L, 40 / P). */
static void load_gains(afftc_ctx *c, int inverse, const double *values)
{
    static const int K[3] = DIR3(k), Z[3] = DIR3(z), EPSILON[3] = DIR3(epsilon);
    static const int DELTA[3] = DIR3(Delta), GAMMA[3] = DIR3(gamma);
    static const int GAMMA_SIGMA[3] = DIR3(gamma_sigma), IOTA[3] = DIR3(iota), P[3] = DIR3(P);
    const double c_pi = values[V_c_pi], length = values[V_riser_length];
    c->inverse = inverse;
    c->differentiate = values[V_differentiate] == 1.0;
    c->c_pi_length = c_pi * length;
    c->mass_c_pi_length = values[V_vessel_mass] * c_pi * length;
    c->r_decay = values[V_r_decay];
    for (int j = 0; j < 3; j++) {
        c->two_k[j] = 2.0 * per(values, K, j);
        c->z[j] = per(values, Z, j);
        c->epsilon[j] = per(values, EPSILON, j);
        c->delta[j] = per(values, DELTA, j);
        c->gamma[j] = per(values, GAMMA, j);
        c->gamma_sigma[j] = per(values, GAMMA_SIGMA, j);
        c->four_iota[j] = 4.0 * per(values, IOTA, j);
        c->p[j] = per(values, P, j);
        c->limit[j] = 40.0 / c->p[j];
        for (int k = 0; k < 3; k++) {
            c->theta_min[3 * j + k] = values[BOX[k].lo_slot[j]];
            c->theta_max[3 * j + k] = values[BOX[k].hi_slot[j]];
        }
    }
}

/* The estimates' outputs (lambda_hat, the theta_hat rows, sigma_hat, q_hat), after the
 * command and the monitors: at the start and after every step. */
static void put_estimates(afftc_ctx *c)
{
    for (int j = 0; j < 3; j++) {
        c->out[12 + j] = c->lambda_hat[j];
        c->out[15 + j] = c->theta_hat[3 * j];
        c->out[18 + j] = c->theta_hat[3 * j + 1];
        c->out[21 + j] = c->theta_hat[3 * j + 2];
        c->out[24 + j] = c->sigma_hat[j];
        c->out[27 + j] = c->q_hat[j];
    }
}

/* AfftcController.reset (and the baselines' reset): initial estimates, first step next. */
static void reset(native_core *core, const double *values)
{
    static const int Q_INIT[3] = DIR3(q_hat_init);
    afftc_ctx *c = &core->ctx;
    c->have_t_prev = c->have_pi_prev = 0;
    c->t_prev = c->pi_t_prev = 0.0;
    for (int j = 0; j < 3; j++) {
        c->lambda_hat[j] = 0.0;
        c->sigma_hat[j] = 0.0;
        c->q_hat[j] = core->variant <= NO_INVERSE ? per(values, Q_INIT, j) : 0.0;
        for (int k = 0; k < 3; k++)
            c->theta_hat[3 * j + k] = core->variant <= NO_INVERSE
                ? values[BOX[k].init_slot[j]] : 0.0;
        c->gr_prev[j] = 0.5;
        c->pos_prev[j] = c->slope_prev[j] = c->pi_prev[j] = 0.0;
    }
    /* the outputs at the start: command, pi, pi_rate and s zero, the initial estimates */
    for (int i = 0; i < 12; i++)
        c->out[i] = 0.0;
    put_estimates(c);
}

static void write_outputs(const afftc_ctx *c, double *values)
{
    for (int i = 0; i < 30; i++)
        values[V_command_d + i] = c->out[i];
}

/* "non-finite measurement at t = 0.06: tip_d, tip_vel_e" (controller/interface.py); the
 * kernel names the first only (as afftc.py's compiled path does), numpy every one. */
static int check_measurements(const double *meas, double t, int all, char *message)
{
    char text[32];
    size_t n;
    int bad = 0;
    native_repr(t, text);
    n = (size_t)snprintf(message, NATIVE_MESSAGE_SIZE, "non-finite measurement at t = %s: ",
                         text);
    for (int i = 0; i < 12 && n < NATIVE_MESSAGE_SIZE; i++) {
        if (isfinite(meas[i]))
            continue;
        const char *name = "?";
        for (size_t v = 0; v < NATIVE_N_VARIABLES; v++)
            if (NATIVE_VARIABLES[v].slot == (size_t)(V_tip_d + i))
                name = NATIVE_VARIABLES[v].name;
        n += (size_t)snprintf(message + n, NATIVE_MESSAGE_SIZE - n, "%s%s",
                              bad ? ", " : "", name);
        bad = 1;
        if (!all)
            break;
    }
    return bad;
}

/* Measurements.update with differentiate on (Remark 5): the rates by backward differences
 * of the measured position and slope, zero on the first step. */
static void sensors(afftc_ctx *c, double t, const double *meas, double *pos, double *vel,
                    double *slope, double *rate)
{
    const int use = c->have_t_prev && t - c->t_prev > 0.0;
    const double dt = t - c->t_prev;
    for (int j = 0; j < 3; j++) {
        pos[j] = meas[j];
        vel[j] = meas[3 + j];
        slope[j] = meas[6 + j];
        rate[j] = meas[9 + j];
        if (c->differentiate) {
            vel[j] = use ? (pos[j] - c->pos_prev[j]) / dt : 0.0;
            rate[j] = use ? (slope[j] - c->slope_prev[j]) / dt : 0.0;
            c->pos_prev[j] = pos[j];
            c->slope_prev[j] = slope[j];
        }
    }
    c->t_prev = t;
    c->have_t_prev = 1;
}

/* BackwardDifference of pi (or of the command, for the baselines). */
static void pi_rate_of(afftc_ctx *c, double t, const double *pi, double *rate)
{
    const int use = c->have_pi_prev && t > c->pi_t_prev;
    for (int j = 0; j < 3; j++) {
        rate[j] = use ? (pi[j] - c->pi_prev[j]) / (t - c->pi_t_prev) : 0.0;
        c->pi_prev[j] = pi[j];
    }
    c->pi_t_prev = t;
    c->have_pi_prev = 1;
}

/* eps^T eps of fuzzy_basis_of_sum(S), eqs. (55)-(56): a softmax of 2 c_l S - 5 c_l^2,
 * summed as afftc.py's numpy sums it: the weights in order, the squares as np.einsum's
 * two-lane loop does ((eps_1^2 + eps_3^2 + eps_5^2) + (eps_2^2 + eps_4^2)). */
static double basis_square_einsum(double total)
{
    double eps[5], sq[5];
    basis(total, eps);                                       /* controller/kernel.c */
    for (int l = 0; l < 5; l++)
        sq[l] = eps[l] * eps[l];
    return ((sq[0] + sq[2]) + sq[4]) + (sq[1] + sq[3]);
}

/* AfftcController.step with adaptive_integration = 1 (afftc.py's numpy path): the law as
 * the kernel forms it, then each adaptive law dx/dt = a - lam x advanced exactly with its
 * inputs held, x + rate (1 - e^{-lam h}) / lam (eqs. (28)-(39)), theta kept in the box
 * of eq. (40). */
static void exact_step(afftc_ctx *c, double t, double h)
{
    double pos[3], vel[3], slope[3], rate[3], s[3], y[3], pi[3], pi_rate[3], fies[3];
    sensors(c, t, c->meas, pos, vel, slope, rate);
    const double slope_sum = slope[0] + slope[1] + slope[2];
    const double r = exp(fmax(-c->r_decay * t, -700.0));
    for (int j = 0; j < 3; j++) {
        s[j] = vel[j] + c->c_pi_length * slope[j];
        fies[j] = c->four_iota[j] * basis_square_einsum(slope_sum + vel[j] + rate[j]);
        const double sig = c->sigma_hat[j];
        const double robust = s[j] * (sig * sig) / hypot(s[j] * sig, r);   /* eqs. (25)-(27) */
        const double fuzzy = c->lambda_hat[j] * s[j] / fies[j];
        y[j] = robust + fuzzy + c->mass_c_pi_length * rate[j] + c->two_k[j] * vel[j];
        pi[j] = -c->q_hat[j] * y[j];                                    /* eq. (24) */
    }
    pi_rate_of(c, t, pi, pi_rate);
    for (int j = 0; j < 3; j++) {
        double gr, gl, w;
        double *theta = c->theta_hat + 3 * j;
        if (c->inverse == NONSMOOTH) {
            if (pi_rate[j] > 0.0) c->gr_prev[j] = 1.0;
            else if (pi_rate[j] < 0.0) c->gr_prev[j] = 0.0;
            gr = c->gr_prev[j];
            gl = 1.0 - gr;
        } else {
            const double tp = tanh(c->p[j] * fmin(fmax(pi_rate[j], -c->limit[j]), c->limit[j]));
            gr = 0.5 * (1.0 + tp);                                     /* eq. (10) */
            gl = 0.5 * (1.0 - tp);                                     /* eq. (11) */
        }
        w = c->inverse == NO_INVERSE ? pi[j]
            : (pi[j] + theta[1] * gr + theta[2] * gl) / theta[0];      /* eq. (12) */
        const double d_lambda = c->z[j] * (s[j] * s[j]) / fies[j]
            - c->epsilon[j] * c->lambda_hat[j];                         /* eqs. (28)-(30) */
        const double nu[3] = {w, -gr, -gl};
        const double unit = -expm1(-1.0 * h) / 1.0;       /* theta and q: lam = 1 */
        for (int k = 0; k < 3; k++) {
            double d_theta = (c->delta[j] * s[j]) * nu[k] - theta[k];   /* eqs. (31)-(33) */
            const double lo = c->theta_min[3 * j + k], hi = c->theta_max[3 * j + k];
            if ((theta[k] >= hi && d_theta > 0.0) || (theta[k] <= lo && d_theta < 0.0))
                d_theta = 0.0;                                          /* eq. (40) */
            theta[k] = fmin(fmax(theta[k] + d_theta * unit, lo), hi);
        }
        const double d_sigma = c->gamma_sigma[j] * s[j] - c->gamma_sigma[j] * c->sigma_hat[j];
        const double d_q = c->gamma[j] * s[j] * y[j] - c->q_hat[j];     /* eqs. (37)-(39) */
        c->lambda_hat[j] += d_lambda * (-expm1(-c->epsilon[j] * h) / c->epsilon[j]);
        c->sigma_hat[j] += d_sigma * (-expm1(-c->gamma_sigma[j] * h) / c->gamma_sigma[j]);
        c->q_hat[j] += d_q * unit;
        double *o = c->out;
        o[j] = w;
        o[3 + j] = pi[j];
        o[6 + j] = pi_rate[j];
        o[9 + j] = s[j];
    }
    put_estimates(c);
}

/* _Baseline.step (controller/pd.py): the command is the desired output pi; monitors
 * pi, pi_rate and s, zero estimates. */
static void baseline_step(native_core *core, double t)
{
    afftc_ctx *c = &core->ctx;
    double pos[3], vel[3], slope[3], rate[3], command[3], pi_rate[3];
    sensors(c, t, c->meas, pos, vel, slope, rate);
    for (int j = 0; j < 3; j++)
        command[j] = core->variant == PD ? -(core->kp[j] * pos[j] + core->kd[j] * vel[j])
                                         : 0.0;
    pi_rate_of(c, t, command, pi_rate);
    for (int j = 0; j < 3; j++) {
        c->out[j] = c->out[3 + j] = command[j];
        c->out[6 + j] = pi_rate[j];
        c->out[9 + j] = vel[j] + core->c_pi * core->length * slope[j];
    }
}

/* The slave builds the AFFTC under the errstate of exitInitializationMode, where an
 * overflow in numpy raises: 4 iota and 2 k (AfftcGains, numpy arrays; c_pi L and
 * m c_pi L are Python floats, which do not raise), then 40 / P where the compiled step
 * (kernel = 1, forward Euler) or the smooth inverse forms it. */
static int numpy_overflow(const native_core *core, const double *values, char *message)
{
    const afftc_ctx *c = &core->ctx;
    const int compiled = values[V_kernel] == 1.0 && values[V_adaptive_integration] == 0.0;
    const char *what = NULL;
    for (int j = 0; j < 3 && !what; j++)
        if (!isfinite(c->four_iota[j])) what = "multiply";
    for (int j = 0; j < 3 && !what; j++)
        if (!isfinite(c->two_k[j])) what = "multiply";
    for (int j = 0; j < 3 && !what; j++)
        if ((compiled || core->variant == SMOOTH) && !isfinite(c->limit[j])) what = "divide";
    if (what == NULL)
        return 0;
    snprintf(message, NATIVE_MESSAGE_SIZE, "overflow encountered in %s", what);
    return 1;
}

native_core *model_new(void)
{
    native_core *core = calloc(1, sizeof *core);
    if (core == NULL)
        return NULL;
    core->variant = UNKNOWN;
    for (size_t i = 0; i < N_VARIANTS; i++)
        if (strcmp(NATIVE_VARIANT, VARIANTS[i].name) == 0)
            core->variant = VARIANTS[i].code;
    return core;
}

int model_start(native_core *core, double *values, double start_time, char *message)
{
    static const int KP[3] = DIR3(Kp), KD[3] = DIR3(Kd);
    (void)start_time;        /* r(t) takes the host's time; nothing else starts at t0 */
    if (core->variant == UNKNOWN) {
        size_t n = (size_t)snprintf(message, NATIVE_MESSAGE_SIZE,
                                    "parameter 'variant' = '%s': must be one of ",
                                    NATIVE_VARIANT);
        for (size_t i = 0; i < N_VARIANTS && n < NATIVE_MESSAGE_SIZE; i++)
            n += (size_t)snprintf(message + n, NATIVE_MESSAGE_SIZE - n, "%s%s",
                                  i ? ", " : "", VARIANTS[i].name);
        return 1;
    }
    if (check_parameters(values, message))
        return 1;
    memset(&core->ctx, 0, sizeof core->ctx);
    const int afftc = core->variant <= NO_INVERSE;
    if (afftc) {
        load_gains(&core->ctx, core->variant, values);
        if (numpy_overflow(core, values, message))
            return 1;
    }
    core->ctx.differentiate = values[V_differentiate] == 1.0;
    core->exact = afftc && values[V_adaptive_integration] == 1.0;
    core->c_pi = values[V_c_pi];
    core->length = values[V_riser_length];
    for (int j = 0; j < 3; j++) {
        core->kp[j] = per(values, KP, j);
        core->kd[j] = per(values, KD, j);
    }
    reset(core, values);
    core->started = 1;
    write_outputs(&core->ctx, values);
    if (afftc && values[V_kernel] != 1.0) {
        snprintf(message, NATIVE_MESSAGE_SIZE, "kernel = 0: the native FMU has the "
                 "compiled C path only; running it");
        return -1;
    }
    return 0;
}

int model_retune(native_core *core, double *values, char *message)
{
    (void)values;
    if (!core->started) {
        snprintf(message, NATIVE_MESSAGE_SIZE, "retune before the controller started");
        return 1;
    }
    return 0;                /* no controller parameter is tunable */
}

int model_step(native_core *core, double *values, double t, double h, char *message)
{
    afftc_ctx *c = &core->ctx;
    if (!core->started) {
        snprintf(message, NATIVE_MESSAGE_SIZE, "step before the controller started");
        return 1;
    }
    const int kernel = core->variant <= NO_INVERSE && !core->exact;
    if (check_measurements(values + V_tip_d, t, !kernel, message))
        return 1;                               /* before any state changes */
    for (int i = 0; i < 12; i++)
        c->meas[i] = values[V_tip_d + i];
    if (kernel)
        afftc_step(c, t, h);                    /* the measurements are finite */
    else if (core->exact)
        exact_step(c, t, h);
    else
        baseline_step(core, t);
    write_outputs(c, values);
    return 0;
}

void model_free(native_core *core)
{
    free(core);
}
