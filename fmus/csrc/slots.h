/* What both FMI wrappers do with the slots of the generated table (model_table.h), in
 * one place: the start values, and the finiteness checks of the Python slaves
 * (fmus/slavetable.py, TableCore), with their messages. Included by fmi2_wrapper.c and
 * fmi3_wrapper.c after model_table.h; static, so each FMU binary has its own copy.
 */
#ifndef RISER_NATIVE_SLOTS_H
#define RISER_NATIVE_SLOTS_H

#include <math.h>
#include <stdio.h>

/* Every slot of every variable at its start value. */
static void slots_at_start(double *values)
{
    for (size_t i = 0; i < NATIVE_N_VARIABLES; i++) {
        const native_variable *v = &NATIVE_VARIABLES[i];
        for (size_t k = 0; k < v->count; k++)
            values[v->slot + k] = v->start;
    }
}

/* The first non-finite slot of the variables of ``causality`` ('p', 'i' or 'o'), named
 * in ``message`` as the Python slaves name it: 1, or 0 when every one is finite. */
static int first_non_finite(const double *values, char causality, char *message)
{
    for (size_t i = 0; i < NATIVE_N_VARIABLES; i++) {
        const native_variable *v = &NATIVE_VARIABLES[i];
        if (v->causality != causality)
            continue;
        for (size_t k = 0; k < v->count; k++) {
            const double x = values[v->slot + k];
            if (isfinite(x))
                continue;
            char text[32];
            native_repr(x, text);
            if (causality == 'i')
                snprintf(message, NATIVE_MESSAGE_SIZE, "input '%s' = %s is not finite",
                         v->name, text);
            else if (causality == 'p')
                snprintf(message, NATIVE_MESSAGE_SIZE, "parameter '%s' = %s: must be finite",
                         v->name, text);
            else
                snprintf(message, NATIVE_MESSAGE_SIZE, "output '%s' became non-finite",
                         v->name);
            return 1;
        }
    }
    return 0;
}

#endif
