/* The hydraulic actuator of the native FMU (model.h): what fmus/actuator_slave.py and
 * actuator/hydraulic.py do with kernel = 1, in C.
 *
 * Per direction d, e, f: backlash (eq. (8)), faults (eq. (16)), motor lag, saturation
 * and the stuck fault. A step is actuator/kernel.c's actuator_step, on the same context
 * the Python edition fills; this file does what the Python does around it: the
 * parameter checks of ActuatorParameters.validate (same order, same words), the start
 * of Actuator.reset (the backlash at rest on the held command, the lag at its target)
 * and the retune of Actuator.set_parameters (backlash, lag and time kept, the stuck
 * latch re-evaluated on the output at that time, exp(-h/T) recomputed on the next step).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model_table.h"

/* actuator/kernel.c in this translation unit: its context (actuator_ctx) and step, the
 * same definitions the Python edition mirrors in ctypes (nativebuild ships the kernel
 * under sources/ as an included file) */
#include "kernel.c"

static const char DIRECTIONS[3] = {'d', 'e', 'f'};

/* The rules of actuator/parameters.py's _SPECS. */
enum { ANY, POSITIVE, NONNEGATIVE, NONPOSITIVE, EFFECTIVENESS, SWITCH };

#define DIR3(name) {V_##name##_d, V_##name##_e, V_##name##_f}

/* One per-direction parameter: its field name, slots, rule, what the rule says, and
 * its array in the context. In _SPECS order: validation names the first bad one. */
typedef struct {
    const char *field;
    int slot[3];
    int rule;
    const char *reason;
    size_t offset;
} spec;

#define SPEC(name, rule, reason) \
    {#name, DIR3(name), rule, reason, offsetof(actuator_ctx, name)}

static const spec SPECS[] = {
    SPEC(slope, POSITIVE, "must be positive"),
    SPEC(gap_right, NONNEGATIVE, "must be >= 0"),
    SPEC(gap_left, NONPOSITIVE, "must be <= 0"),
    SPEC(effectiveness, EFFECTIVENESS, "must be in (0, 1]"),
    SPEC(effectiveness_start, ANY, ""),
    SPEC(fault_amplitude, ANY, ""),
    SPEC(fault_frequency, ANY, ""),
    SPEC(fault_start, ANY, ""),
    SPEC(lag_time_constant, NONNEGATIVE, "must be >= 0 (0 = ideal)"),
    SPEC(force_limit, NONNEGATIVE, "must be >= 0 (0 = no limit)"),
    SPEC(stuck, SWITCH, "must be 0 (off) or 1 (on)"),
    SPEC(stuck_start, ANY, ""),
};
#define N_SPECS (sizeof SPECS / sizeof SPECS[0])

static const int COMMAND[3] = DIR3(command);
static const int FORCE[3] = DIR3(force);
static const int BACKLASH[3] = DIR3(backlash);

struct native_core {
    actuator_ctx ctx;
    int started;
};

static int rule_holds(int rule, double v)
{
    switch (rule) {
    case POSITIVE: return v > 0.0;
    case NONNEGATIVE: return v >= 0.0;
    case NONPOSITIVE: return v <= 0.0;
    case EFFECTIVENESS: return v > 0.0 && v <= 1.0;
    case SWITCH: return v == 0.0 || v == 1.0;
    default: return 1;
    }
}

/* ActuatorParameters.validate on the parameters in ``values``: 0, or 1 with
 * "parameter 'slope_e' = -1.0: must be positive" for the first bad one. */
static int check_parameters(const double *values, char *message)
{
    char text[32];
    for (size_t s = 0; s < N_SPECS; s++)
        for (int j = 0; j < 3; j++) {
            const double v = values[SPECS[s].slot[j]];
            const char *reason = !isfinite(v) ? "must be finite"
                : rule_holds(SPECS[s].rule, v) ? NULL : SPECS[s].reason;
            if (reason != NULL) {
                native_repr(v, text);
                snprintf(message, NATIVE_MESSAGE_SIZE, "parameter '%s_%c' = %s: %s",
                         SPECS[s].field, DIRECTIONS[j], text, reason);
                return 1;
            }
        }
    return 0;
}

/* The checked parameters into the context's arrays. */
static void load_parameters(actuator_ctx *c, const double *values)
{
    for (size_t s = 0; s < N_SPECS; s++) {
        double *field = (double *)((char *)c + SPECS[s].offset);
        for (int j = 0; j < 3; j++)
            field[j] = values[SPECS[s].slot[j]];
    }
    c->decay_h = NAN;   /* exp(-h / T) is formed afresh on the next step */
}

static int any_stuck(const actuator_ctx *c)
{
    return c->stuck[0] == 1.0 || c->stuck[1] == 1.0 || c->stuck[2] == 1.0;
}

static void write_outputs(const actuator_ctx *c, double *values)
{
    for (int j = 0; j < 3; j++) {
        values[FORCE[j]] = c->force[j];
        values[BACKLASH[j]] = c->b[j];
    }
}

native_core *model_new(void)
{
    native_core *core = calloc(1, sizeof *core);
    return core;
}

/* One numpy operation of Actuator.reset over the three directions, as the slave runs it
 * (exitInitializationMode: floating-point overflow and invalid operations raise): from
 * finite operands, a non-finite result is what numpy reports, "overflow encountered in
 * multiply". 0 when all three are finite. */
static int numpy_check(const double r[3], const char *what, const char *ufunc, char *message)
{
    for (int j = 0; j < 3; j++)
        if (!isfinite(r[j])) {
            snprintf(message, NATIVE_MESSAGE_SIZE, "%s encountered in %s",
                     isnan(r[j]) ? "invalid value" : what, ufunc);
            return 1;
        }
    return 0;
}

/* Actuator.reset(t0, w) on the context's parameters, operation by operation in numpy's
 * order: b = play(0, w) (eq. (8)), the lag at rest at its target eta b + u_fault
 * (eq. (16)), the stuck fault active at t0 holding the healthy value of t0. */
static int reset(actuator_ctx *c, const double w[3], double t0, char *message)
{
    double d[3], rising[3], falling[3], b[3], wt[3], fault[3], eb[3], x[3], force[3];
    for (int j = 0; j < 3; j++) d[j] = w[j] - c->gap_right[j];
    if (numpy_check(d, "overflow", "subtract", message)) return 1;
    for (int j = 0; j < 3; j++) rising[j] = c->slope[j] * d[j];
    if (numpy_check(rising, "overflow", "multiply", message)) return 1;
    for (int j = 0; j < 3; j++) d[j] = w[j] - c->gap_left[j];
    if (numpy_check(d, "overflow", "subtract", message)) return 1;
    for (int j = 0; j < 3; j++) falling[j] = c->slope[j] * d[j];
    if (numpy_check(falling, "overflow", "multiply", message)) return 1;
    for (int j = 0; j < 3; j++) b[j] = fmin(fmax(0.0, rising[j]), falling[j]);   /* eq. (8) */
    /* _target: np.where forms the fault of every direction, started or not */
    for (int j = 0; j < 3; j++) wt[j] = c->fault_frequency[j] * t0;
    if (numpy_check(wt, "overflow", "multiply", message)) return 1;
    for (int j = 0; j < 3; j++) fault[j] = c->fault_amplitude[j] * sin(wt[j]);
    for (int j = 0; j < 3; j++) {
        const double eta = t0 >= c->effectiveness_start[j] ? c->effectiveness[j] : 1.0;
        eb[j] = eta * b[j];
        if (!(t0 >= c->fault_start[j])) fault[j] = 0.0;
    }
    for (int j = 0; j < 3; j++) x[j] = eb[j] + fault[j];                      /* eq. (16) */
    if (numpy_check(x, "overflow", "add", message)) return 1;
    const int stuck_on = any_stuck(c);
    for (int j = 0; j < 3; j++) {
        const double limit = c->force_limit[j];
        const double y = limit > 0.0 ? fmin(fmax(x[j], -limit), limit) : x[j];
        const int active = stuck_on && c->stuck[j] == 1.0 && t0 >= c->stuck_start[j];
        c->frozen[j] = active ? y : 0.0;
        c->latched[j] = active;
        force[j] = active ? c->frozen[j] : y;
    }
    c->t = t0;
    for (int j = 0; j < 3; j++) {
        c->b[j] = b[j];
        c->x[j] = x[j];
        c->force[j] = force[j];
        c->command[j] = w[j];
    }
    return 0;
}

int model_start(native_core *core, double *values, double start_time, char *message)
{
    static const double AT_REST[3] = {0.0, 0.0, 0.0};
    char text[32];
    double w[3];
    actuator_ctx c;
    if (check_parameters(values, message))
        return 1;
    memset(&c, 0, sizeof c);
    load_parameters(&c, values);
    /* the slave builds the core (Actuator.__init__ resets at t = 0 at rest), then resets
     * it at the start time on the inputs */
    if (reset(&c, AT_REST, 0.0, message))
        return 1;
    if (!isfinite(start_time)) {
        native_repr(start_time, text);
        snprintf(message, NATIVE_MESSAGE_SIZE, "reset: t0 = %s: must be finite", text);
        return 1;
    }
    for (int j = 0; j < 3; j++) {
        w[j] = values[COMMAND[j]];
        if (!isfinite(w[j])) {
            native_repr(w[j], text);
            snprintf(message, NATIVE_MESSAGE_SIZE, "command_%c = %s: must be finite",
                     DIRECTIONS[j], text);
            return 1;
        }
    }
    if (reset(&c, w, start_time, message))
        return 1;
    core->ctx = c;
    core->started = 1;
    write_outputs(&core->ctx, values);
    if (values[V_kernel] != 1.0) {
        snprintf(message, NATIVE_MESSAGE_SIZE, "kernel = %d: the native FMU has the "
                 "compiled C path only; running it", (int)values[V_kernel]);
        return -1;
    }
    return 0;
}

int model_retune(native_core *core, double *values, char *message)
{
    actuator_ctx *c = &core->ctx;
    if (!core->started) {
        snprintf(message, NATIVE_MESSAGE_SIZE, "retune before the actuator started");
        return 1;
    }
    if (check_parameters(values, message))
        return 1;
    /* Actuator.set_parameters: t, b, x and the outputs kept; the latch re-evaluated at t
     * on the output at t (so a stuck fault switched on now holds that output) */
    load_parameters(c, values);
    const int stuck_on = any_stuck(c);
    for (int j = 0; j < 3; j++) {
        if (!stuck_on) {
            c->latched[j] = 0.0;        /* frozen values kept, none held */
            continue;
        }
        const int active = c->stuck[j] == 1.0 && c->t >= c->stuck_start[j];
        if (active && c->latched[j] == 0.0)
            c->frozen[j] = c->force[j];
        c->latched[j] = active;
    }
    return 0;
}

int model_step(native_core *core, double *values, double t, double h, char *message)
{
    char text[32];
    if (!core->started) {
        snprintf(message, NATIVE_MESSAGE_SIZE, "step before the actuator started");
        return 1;
    }
    if (!(isfinite(h) && h > 0.0)) {
        native_repr(h, text);
        snprintf(message, NATIVE_MESSAGE_SIZE,
                 "step: communication step h = %s: must be positive and finite", text);
        return 1;
    }
    if (!isfinite(t)) {
        native_repr(t, text);
        snprintf(message, NATIVE_MESSAGE_SIZE, "step: t_start = %s: must be finite", text);
        return 1;
    }
    for (int j = 0; j < 3; j++)
        core->ctx.command[j] = values[COMMAND[j]];
    const long bad = actuator_step(&core->ctx, t, h);
    if (bad > 10) {
        const int j = (int)(bad - 11);
        native_repr(core->ctx.command[j], text);
        snprintf(message, NATIVE_MESSAGE_SIZE, "command_%c = %s: must be finite",
                 DIRECTIONS[j], text);
        return 1;
    }
    if (bad) {
        snprintf(message, NATIVE_MESSAGE_SIZE,
                 "force_%c: not finite (command too large for the parameters?)",
                 DIRECTIONS[bad - 1]);
        return 1;
    }
    write_outputs(&core->ctx, values);
    return 0;
}

void model_free(native_core *core)
{
    free(core);
}
