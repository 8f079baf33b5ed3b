/* What the FMI wrappers (fmi2_wrapper.c, fmi3_wrapper.c) need of a component's model.
 *
 * A native FMU is one wrapper, one model (plant_model.c, actuator_model.c or
 * controller_model.c, with the core's kernel.c) and its generated variable table,
 * model_table.h. The table is written at build time from the Python slave's table (the
 * one the pythonfmu edition is built from): every variable has one slot per scalar in a
 * flat array of doubles, in table order, named by an enum V_<name> (station_d[3] is
 * V_station_d_3). The wrapper owns that array; the host's setters write parameters and
 * inputs into it, a model reads them and writes the outputs.
 *
 * Each function that can fail returns 0; or writes one line into ``message`` (at most
 * NATIVE_MESSAGE_SIZE bytes with its NUL) and returns a positive value (an error: the
 * call fails) or a negative one (a warning: the call succeeds and the line is logged
 * with status warning). The line of an error is what the
 * Python slave's error says (``parameter 'L' = -1.0: must be positive``); the wrapper
 * prefixes "<instance>: <call> at t = <time> s: " and logs it with status error. A model
 * has no global state: everything lives in its core.
 */
#ifndef RISER_NATIVE_MODEL_H
#define RISER_NATIVE_MODEL_H

#include <stddef.h>

#define NATIVE_MESSAGE_SIZE 640

/* One scalar or array variable of the table. */
typedef struct {
    const char *name;         /* FMI name */
    unsigned int vr;          /* value reference */
    char type;                /* 'R' Real (Float64), 'I' Integer (Int32) */
    char causality;           /* 'p' parameter, 'i' input, 'o' output */
    char variability;         /* 'f' fixed, 't' tunable, 'c' continuous */
    size_t slot;              /* first slot in the values array */
    size_t count;             /* 1, or the length of an array variable (FMI 3.0) */
    double start;             /* start value of every slot */
} native_variable;

typedef struct native_core native_core;   /* each model defines it */

/* A new core, before any parameter is known; NULL when memory runs out. */
native_core *model_new(void);

/* Initialisation ends: check every parameter in ``values`` (the first bad one is named,
 * as the Python core names it), build the core at ``start_time`` and write the outputs
 * of that time into ``values``. Parameters are finite here (the wrapper checked). */
int model_start(native_core *core, double *values, double start_time, char *message);

/* Tunable parameters changed between two steps: apply them (called before the step). */
int model_retune(native_core *core, double *values, char *message);

/* One communication step from ``t`` over ``h`` > 0 with the inputs in ``values``; write
 * the outputs at t + h. A failed step leaves the core as it was before it where it can. */
int model_step(native_core *core, double *values, double t, double h, char *message);

/* Free the core (NULL is allowed). */
void model_free(native_core *core);

/* Python's repr() of a float ("0.1", "1e-05", "100000.0", "nan", "-inf"): the shortest
 * text that reads back as x, so messages say what the Python slaves say. */
void native_repr(double x, char out[32]);

#endif
