/* A stand-in component model for testing the native FMI machinery (wrapper, hosts,
 * platforms) without a real component's model: it implements model.h over any
 * generated table, so the same file serves the plant, the actuator and the controllers.
 *
 * Each output follows y' = -y / (1 + j) + sin(t) + 1e-6 * (sum of the inputs), one
 * explicit Euler step per communication step, through libm (sin, exp) so that a
 * platform's libm shows in the results. A Real parameter below zero whose start is not
 * is refused, as the Python cores refuse a negative length, so the model's error path can
 * be driven.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "model_table.h"

struct native_core {
    int started;
    double gain;
};

native_core *model_new(void)
{
    return calloc(1, sizeof(native_core));
}

static int check(const double *values, char *message)
{
    for (size_t i = 0; i < NATIVE_N_VARIABLES; i++) {
        const native_variable *v = &NATIVE_VARIABLES[i];
        if (v->causality == 'p' && v->type == 'R' && values[v->slot] < 0.0 && v->start >= 0.0) {
            char text[32];
            native_repr(values[v->slot], text);
            snprintf(message, NATIVE_MESSAGE_SIZE, "parameter '%s' = %s: must be >= 0",
                     v->name, text);
            return 1;
        }
    }
    return 0;
}

int model_start(native_core *core, double *values, double start_time, char *message)
{
    if (check(values, message))
        return 1;
    core->started = 1;
    core->gain = exp(-start_time);
    for (size_t i = 0, j = 0; i < NATIVE_N_VARIABLES; i++)
        if (NATIVE_VARIABLES[i].causality == 'o' && NATIVE_VARIABLES[i].type == 'R')
            values[NATIVE_VARIABLES[i].slot] = core->gain * (double)(j++);
    return 0;
}

int model_retune(native_core *core, double *values, char *message)
{
    (void)core;
    return check(values, message);
}

int model_step(native_core *core, double *values, double t, double h, char *message)
{
    (void)message;
    double drive = 0.0;
    for (size_t i = 0; i < NATIVE_N_VARIABLES; i++)
        if (NATIVE_VARIABLES[i].causality == 'i')
            drive += values[NATIVE_VARIABLES[i].slot];
    for (size_t i = 0, j = 0; i < NATIVE_N_VARIABLES; i++) {
        const native_variable *v = &NATIVE_VARIABLES[i];
        if (v->causality != 'o' || v->type != 'R')
            continue;
        double *y = &values[v->slot];
        *y += h * (-*y / (1.0 + (double)j++) + core->gain * sin(t) + 1e-6 * drive);
    }
    return 0;
}

void model_free(native_core *core)
{
    free(core);
}
