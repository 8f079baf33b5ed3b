/* FMI 3.0 co-simulation interface of a native FMU: the same model (model.h) and the same
 * checks as fmi2_wrapper.c, over the FMI 3.0 variables of the generated table
 * (model_table.h): Float64 and Int32 scalars and arrays (the stations, 11 values each,
 * on 11 consecutive slots of the FMI 2.0 edition).
 *
 * An instance owns the values of every slot and its model's core; nothing is global, so
 * instances are independent. The FMU has no event mode, no clocks, no FMU state, no
 * derivatives and no intermediate update: every call of those returns fmi3Error and logs
 * one line naming the instance, the call and the cause. After an error the instance
 * takes only fmi3Reset, fmi3Terminate, the getters and fmi3FreeInstance. Messages of the
 * model's errors are prefixed as the Python slaves and fmi2_wrapper.c prefix theirs:
 * "<instance>: <call> at t = <time> s: <message>".
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "fmi3Functions.h"
#include "model_table.h"
#include "slots.h"

typedef enum {
    INSTANTIATED,   /* before fmi3EnterInitializationMode */
    INITIALISING,   /* between fmi3EnterInitializationMode and Exit */
    STEPPING,       /* after fmi3ExitInitializationMode (no event mode: step mode) */
    TERMINATED,
    FAILED          /* after an error: reset, terminate, free or get only */
} phase;

typedef struct {
    char *name;
    fmi3LogMessageCallback logger;
    fmi3InstanceEnvironment environment;
    int logging_on;
    phase phase;
    double start_time, time;
    int parameters_changed;
    double values[NATIVE_N_SLOTS];
    native_core *core;
    /* value reference -> row of NATIVE_VARIABLES, -1 where none */
    unsigned int max_vr;
    int *vr_rows;
} instance;

static const char *const PHASE_NAMES[] = {
    "instantiated", "in initialisation mode", "in step mode", "terminated", "failed"};

static void log_line(const instance *c, fmi3Status status, const char *category,
                     const char *format, ...)
{
    char text[NATIVE_MESSAGE_SIZE + 256];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    if (c->logger != NULL)                  /* FMI 3.0 allows a host without a logger */
        c->logger(c->environment, status, category, text);
}

/* Log an error of ``call``; FMI 3.0's logger has no instance argument, so the line
 * starts with the instance's name. */
static fmi3Status refuse(instance *c, const char *call, const char *format, ...)
{
    char text[NATIVE_MESSAGE_SIZE + 128];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    log_line(c, fmi3Error, "logStatusError", "%s: %s: %s", c->name, call, text);
    return fmi3Error;
}

/* Log a model's error as the Python slaves do and put the instance in FAILED. */
static fmi3Status model_error(instance *c, const char *call, double t, const char *message)
{
    log_line(c, fmi3Error, "logStatusError", "%s: %s at t = %.6g s: %s", c->name, call, t,
             message);
    c->phase = FAILED;
    return fmi3Error;
}

/* The result of a model call: 0 fine, < 0 a warning (logged), > 0 an error. */
static fmi3Status model_result(instance *c, int result, const char *call, double t,
                               const char *message)
{
    if (result > 0)
        return model_error(c, call, t, message);
    if (result < 0)
        log_line(c, fmi3Warning, "logStatusWarning", "%s: %s at t = %.6g s: %s", c->name,
                 call, t, message);
    return fmi3OK;
}

/* The call may be made in the phases of ``allowed`` (a bit per phase). */
static int in_phase(instance *c, const char *call, unsigned allowed)
{
    if (allowed & (1u << c->phase))
        return 1;
    refuse(c, call, "not allowed when the instance is %s", PHASE_NAMES[c->phase]);
    if (c->phase != FAILED && c->phase != TERMINATED)
        c->phase = FAILED;
    return 0;
}

#define BIT(p) (1u << (p))

static instance *as_instance(fmi3Instance handle)
{
    return (instance *)handle;
}

/* -- values ----------------------------------------------------------------------- */

static void set_starts(instance *c)
{
    slots_at_start(c->values);
}

static int is_time(fmi3ValueReference vr)
{
#ifdef NATIVE_TIME_VR
    return vr == NATIVE_TIME_VR;
#else
    (void)vr;
    return 0;
#endif
}

/* The row of value reference ``vr``, or NULL (logged) when there is none or it has
 * another type than ``type``. */
static const native_variable *variable(instance *c, const char *call, fmi3ValueReference vr,
                                       char type)
{
    if (vr > c->max_vr || c->vr_rows[vr] < 0) {
        refuse(c, call, "no variable has value reference %u", (unsigned)vr);
        return NULL;
    }
    const native_variable *v = &NATIVE_VARIABLES[c->vr_rows[vr]];
    if (v->type != type) {
        refuse(c, call, "variable '%s' (value reference %u) is %s", v->name, (unsigned)vr,
               v->type == 'R' ? "Float64" : "Int32");
        return NULL;
    }
    return v;
}

static int writable(instance *c, const char *call, const native_variable *v)
{
    if (v->causality == 'o') {
        refuse(c, call, "variable '%s' is an output: it cannot be set", v->name);
        return 0;
    }
    if (v->causality == 'p' && v->variability == 'f' &&
        (c->phase == STEPPING || c->phase == TERMINATED)) {
        refuse(c, call, "parameter '%s' is fixed: it can only be set before "
               "initialisation ends", v->name);
        return 0;
    }
    if (v->causality == 'i' && c->phase == TERMINATED) {
        refuse(c, call, "input '%s' cannot be set after fmi3Terminate", v->name);
        return 0;
    }
    return 1;
}

static int arguments(instance *c, const char *call, const void *vr, size_t nvr,
                     const void *value, size_t nValues)
{
    if (nvr > 0 && vr == NULL) {
        refuse(c, call, "NULL value references with %zu value references", nvr);
        return 0;
    }
    if (nValues > 0 && value == NULL) {
        refuse(c, call, "NULL values with nValues = %zu", nValues);
        return 0;
    }
    return 1;
}

/* The values ``vr`` hold (an array variable counts its elements) must be ``nValues``. */
static int values_match(instance *c, const char *call, size_t nvr, size_t held,
                        size_t nValues)
{
    if (held == nValues)
        return 1;
    refuse(c, call, "nValues = %zu, but the %zu value references hold %zu values", nValues,
           nvr, held);
    return 0;
}

/* The first non-finite input or parameter, as the Python slaves name it; 0 if none. */
static int check_finite(instance *c, char causality, char *message)
{
    return first_non_finite(c->values, causality, message);
}

/* -- inquiry, creation, destruction ------------------------------------------------ */

const char *fmi3GetVersion(void)
{
    return fmi3Version;
}

fmi3Status fmi3SetDebugLogging(fmi3Instance handle, fmi3Boolean loggingOn,
                               size_t nCategories, const fmi3String categories[])
{
    instance *c = as_instance(handle);
    if (c == NULL)
        return fmi3Error;
    if (nCategories > 0 && categories == NULL)
        return refuse(c, "fmi3SetDebugLogging", "NULL categories with %zu categories",
                      nCategories);
    c->logging_on = loggingOn;
    return fmi3OK;
}

/* FMI 3.0 gives the resource folder as a plain path (with a trailing separator); 1 if it
 * is an existing folder. */
static int resource_folder_exists(const char *path)
{
    char folder[4096];
    size_t n = strlen(path);
    if (n >= sizeof folder)
        return 0;
    memcpy(folder, path, n + 1);
    while (n > 1 && (folder[n - 1] == '/' || folder[n - 1] == '\\'))
        folder[--n] = '\0';
    struct stat info;
    return stat(folder, &info) == 0 && (info.st_mode & S_IFMT) == S_IFDIR;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    static const char call[] = "fmi3InstantiateCoSimulation";
    /* never returns early, never calls back: the early-return permission, the
     * intermediate variables and the callback change nothing */
    (void)visible;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    instance scratch = {0};
    scratch.name = (char *)(instanceName != NULL && instanceName[0] ? instanceName
                            : NATIVE_MODEL_IDENTIFIER);
    scratch.logger = logMessage;
    scratch.environment = instanceEnvironment;
    if (instanceName == NULL || instanceName[0] == '\0') {
        refuse(&scratch, call, "the instance name is NULL or empty");
        return NULL;
    }
    if (instantiationToken == NULL || strcmp(instantiationToken, NATIVE_GUID) != 0) {
        refuse(&scratch, call, "instantiation token %s%s%s is not this FMU's, %s",
               instantiationToken ? "'" : "", instantiationToken ? instantiationToken : "NULL",
               instantiationToken ? "'" : "", NATIVE_GUID);
        return NULL;
    }
    if (eventModeUsed) {
        refuse(&scratch, call, "%s has no event mode (hasEventMode = false): eventModeUsed "
               "must be false", NATIVE_MODEL_IDENTIFIER);
        return NULL;
    }
    if (resourcePath == NULL || resourcePath[0] == '\0') {
        refuse(&scratch, call, "no resource path (NULL or empty)");
        return NULL;
    }
    if (!resource_folder_exists(resourcePath)) {
        refuse(&scratch, call, "the resource folder %s does not exist", resourcePath);
        return NULL;
    }
    instance *c = calloc(1, sizeof *c);
    char *name = malloc(strlen(instanceName) + 1);
    unsigned int max_vr = 0;
    for (size_t i = 0; i < NATIVE_N_VARIABLES; i++)
        if (NATIVE_VARIABLES[i].vr > max_vr)
            max_vr = NATIVE_VARIABLES[i].vr;
    int *rows = malloc((max_vr + 1) * sizeof *rows);
    native_core *core = model_new();
    if (c == NULL || name == NULL || rows == NULL || core == NULL) {
        free(c);
        free(name);
        free(rows);
        model_free(core);
        refuse(&scratch, call, "out of memory");
        return NULL;
    }
    strcpy(name, instanceName);
    for (unsigned int vr = 0; vr <= max_vr; vr++)
        rows[vr] = -1;
    for (size_t i = 0; i < NATIVE_N_VARIABLES; i++)
        rows[NATIVE_VARIABLES[i].vr] = (int)i;
    *c = scratch;
    c->name = name;
    c->logging_on = loggingOn;
    c->phase = INSTANTIATED;
    c->core = core;
    c->max_vr = max_vr;
    c->vr_rows = rows;
    set_starts(c);
    return c;
}

/* Model exchange and scheduled execution: no instance, so the reason goes to the
 * host's logger with the name it gave. */
static fmi3Instance refuse_interface(fmi3String instanceName, fmi3InstanceEnvironment env,
                                     fmi3LogMessageCallback logMessage, const char *call,
                                     const char *interface)
{
    instance scratch = {0};
    scratch.name = (char *)(instanceName != NULL && instanceName[0] ? instanceName
                            : NATIVE_MODEL_IDENTIFIER);
    scratch.logger = logMessage;
    scratch.environment = env;
    refuse(&scratch, call, "%s supports co-simulation only, not %s", NATIVE_MODEL_IDENTIFIER,
           interface);
    return NULL;
}

fmi3Instance fmi3InstantiateModelExchange(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    return refuse_interface(instanceName, instanceEnvironment, logMessage,
                            "fmi3InstantiateModelExchange", "model exchange");
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    return refuse_interface(instanceName, instanceEnvironment, logMessage,
                            "fmi3InstantiateScheduledExecution", "scheduled execution");
}

void fmi3FreeInstance(fmi3Instance handle)
{
    instance *c = as_instance(handle);
    if (c == NULL)
        return;
    model_free(c->core);
    free(c->vr_rows);
    free(c->name);
    free(c);
}

/* -- initialisation, termination, reset ------------------------------------------ */

fmi3Status fmi3EnterInitializationMode(fmi3Instance handle, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    static const char call[] = "fmi3EnterInitializationMode";
    instance *c = as_instance(handle);
    (void)toleranceDefined;
    (void)tolerance;
    if (c == NULL || !in_phase(c, call, BIT(INSTANTIATED)))
        return fmi3Error;
    if (!isfinite(startTime))
        return refuse(c, call, "start time %g is not finite", startTime);
    if (stopTimeDefined && !(stopTime >= startTime))
        return refuse(c, call, "stop time %g is before the start time %g", stopTime,
                      startTime);
    c->start_time = c->time = startTime;
    c->phase = INITIALISING;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance handle)
{
    instance *c = as_instance(handle);
    char message[NATIVE_MESSAGE_SIZE] = "";
    static const char call[] = "exitInitializationMode";
    if (c == NULL || !in_phase(c, "fmi3ExitInitializationMode", BIT(INITIALISING)))
        return fmi3Error;
    if (check_finite(c, 'p', message))
        return model_error(c, call, c->start_time, message);
    const int result = model_start(c->core, c->values, c->start_time, message);
    if (model_result(c, result, call, c->start_time, message) != fmi3OK)
        return fmi3Error;
    if (check_finite(c, 'o', message))
        return model_error(c, call, c->start_time, message);
    c->parameters_changed = 0;
    c->phase = STEPPING;        /* eventModeUsed is false: step mode at once */
    return fmi3OK;
}

/* Step mode is entered from event mode, which this FMU does not have: the instance is in
 * step mode from fmi3ExitInitializationMode on, so the call is always out of order. */
fmi3Status fmi3EnterStepMode(fmi3Instance handle)
{
    instance *c = as_instance(handle);
    if (c == NULL || !in_phase(c, "fmi3EnterStepMode", 0u))
        return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance handle)
{
    instance *c = as_instance(handle);
    if (c == NULL || !in_phase(c, "fmi3Terminate", BIT(STEPPING) | BIT(FAILED)))
        return fmi3Error;
    c->phase = TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance handle)
{
    instance *c = as_instance(handle);
    if (c == NULL)
        return fmi3Error;
    native_core *core = model_new();
    if (core == NULL)
        return refuse(c, "fmi3Reset", "out of memory");
    model_free(c->core);
    c->core = core;
    c->phase = INSTANTIATED;
    c->start_time = c->time = 0.0;
    c->parameters_changed = 0;
    set_starts(c);
    return fmi3OK;
}

/* -- getting and setting Float64 and Int32 ----------------------------------------- */

/* The rows of ``vr`` (NULL in ``rows`` for the independent variable, time), checked
 * against ``type`` and, when setting, against what may be set now; the number of values
 * they hold. 0 (logged) when one is refused. */
static int look_up(instance *c, const char *call, const fmi3ValueReference vr[], size_t nvr,
                   char type, int setting, size_t *held)
{
    *held = 0;
    for (size_t i = 0; i < nvr; i++) {
        if (is_time(vr[i])) {
            if (type != 'R') {
                refuse(c, call, "variable 'time' (value reference %u) is Float64",
                       (unsigned)vr[i]);
                return 0;
            }
            if (setting) {
                refuse(c, call, "variable 'time' is the independent variable: it cannot "
                       "be set");
                return 0;
            }
            *held += 1;
            continue;
        }
        const native_variable *v = variable(c, call, vr[i], type);
        if (v == NULL || (setting && !writable(c, call, v)))
            return 0;
        *held += v->count;
    }
    return 1;
}

static fmi3Status get_values(instance *c, const char *call, const fmi3ValueReference vr[],
                             size_t nvr, char type, fmi3Float64 *reals, fmi3Int32 *integers,
                             size_t nValues)
{
    size_t held;
    if (!arguments(c, call, vr, nvr, type == 'R' ? (void *)reals : (void *)integers, nValues)
        || !look_up(c, call, vr, nvr, type, 0, &held)
        || !values_match(c, call, nvr, held, nValues))
        return fmi3Error;
    size_t n = 0;
    for (size_t i = 0; i < nvr; i++) {
        if (is_time(vr[i])) {
            reals[n++] = c->time;
            continue;
        }
        const native_variable *v = &NATIVE_VARIABLES[c->vr_rows[vr[i]]];
        for (size_t k = 0; k < v->count; k++, n++) {
            if (type == 'R')
                reals[n] = c->values[v->slot + k];
            else
                integers[n] = (fmi3Int32)c->values[v->slot + k];
        }
    }
    return fmi3OK;
}

/* Set the values of ``vr`` (all or none: a refused reference changes nothing). */
static fmi3Status set_values(instance *c, const char *call, const fmi3ValueReference vr[],
                             size_t nvr, char type, const fmi3Float64 *reals,
                             const fmi3Int32 *integers, size_t nValues)
{
    size_t held;
    if (!arguments(c, call, vr, nvr, type == 'R' ? (const void *)reals
                   : (const void *)integers, nValues)
        || !in_phase(c, call, BIT(INSTANTIATED) | BIT(INITIALISING) | BIT(STEPPING))
        || !look_up(c, call, vr, nvr, type, 1, &held)
        || !values_match(c, call, nvr, held, nValues))
        return fmi3Error;
    size_t n = 0;
    for (size_t i = 0; i < nvr; i++) {
        const native_variable *v = &NATIVE_VARIABLES[c->vr_rows[vr[i]]];
        for (size_t k = 0; k < v->count; k++, n++) {
            const double x = type == 'R' ? reals[n] : (double)integers[n];
            double *slot = &c->values[v->slot + k];
            if (v->causality == 'p' && c->phase == STEPPING && *slot != x)
                c->parameters_changed = 1;
            *slot = x;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance handle, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    instance *c = as_instance(handle);
    if (c == NULL)
        return fmi3Error;
    return get_values(c, "fmi3GetFloat64", valueReferences, nValueReferences, 'R', values,
                      NULL, nValues);
}

fmi3Status fmi3GetInt32(fmi3Instance handle, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues)
{
    instance *c = as_instance(handle);
    if (c == NULL)
        return fmi3Error;
    return get_values(c, "fmi3GetInt32", valueReferences, nValueReferences, 'I', NULL, values,
                      nValues);
}

fmi3Status fmi3SetFloat64(fmi3Instance handle, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[],
                          size_t nValues)
{
    instance *c = as_instance(handle);
    if (c == NULL)
        return fmi3Error;
    return set_values(c, "fmi3SetFloat64", valueReferences, nValueReferences, 'R', values,
                      NULL, nValues);
}

fmi3Status fmi3SetInt32(fmi3Instance handle, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues)
{
    instance *c = as_instance(handle);
    if (c == NULL)
        return fmi3Error;
    return set_values(c, "fmi3SetInt32", valueReferences, nValueReferences, 'I', NULL, values,
                      nValues);
}

/* -- the other types: no variable has them ---------------------------------------- */

/* A getter or setter of a type no variable has: nothing to do for no value references,
 * else the first one is named. */
static fmi3Status no_such_type(fmi3Instance handle, const char *call, const char *type,
                               const fmi3ValueReference vr[], size_t nvr)
{
    instance *c = as_instance(handle);
    if (c == NULL)
        return fmi3Error;
    if (nvr == 0)
        return fmi3OK;
    if (vr == NULL)
        return refuse(c, call, "NULL value references with %zu value references", nvr);
    return refuse(c, call, "no %s variable has value reference %u", type, (unsigned)vr[0]);
}

#define NO_SUCH_TYPE(T)                                                                  \
    fmi3Status fmi3Get##T(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr, \
                          fmi3##T values[], size_t nValues)                               \
    {                                                                                     \
        (void)values;                                                                     \
        (void)nValues;                                                                    \
        return no_such_type(handle, "fmi3Get" #T, #T, vr, nvr);                           \
    }                                                                                     \
    fmi3Status fmi3Set##T(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr, \
                          const fmi3##T values[], size_t nValues)                         \
    {                                                                                     \
        (void)values;                                                                     \
        (void)nValues;                                                                    \
        return no_such_type(handle, "fmi3Set" #T, #T, vr, nvr);                           \
    }

NO_SUCH_TYPE(Float32)
NO_SUCH_TYPE(Int8)
NO_SUCH_TYPE(UInt8)
NO_SUCH_TYPE(Int16)
NO_SUCH_TYPE(UInt16)
NO_SUCH_TYPE(UInt32)
NO_SUCH_TYPE(Int64)
NO_SUCH_TYPE(UInt64)
NO_SUCH_TYPE(Boolean)
NO_SUCH_TYPE(String)

fmi3Status fmi3GetBinary(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_such_type(handle, "fmi3GetBinary", "Binary", vr, nvr);
}

fmi3Status fmi3SetBinary(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_such_type(handle, "fmi3SetBinary", "Binary", vr, nvr);
}

fmi3Status fmi3GetClock(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[])
{
    (void)values;
    return no_such_type(handle, "fmi3GetClock", "Clock", vr, nvr);
}

fmi3Status fmi3SetClock(fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[])
{
    (void)values;
    return no_such_type(handle, "fmi3SetClock", "Clock", vr, nvr);
}

/* -- what this FMU does not provide ------------------------------------------------ */

static fmi3Status unsupported(fmi3Instance handle, const char *call)
{
    instance *c = as_instance(handle);
    if (c == NULL)
        return fmi3Error;
    return refuse(c, call, "not supported by this FMU (see its model description)");
}

#define UNSUPPORTED(name, parameters, ...)                                                \
    fmi3Status name parameters                                                            \
    {                                                                                     \
        __VA_ARGS__                                                                       \
        return unsupported(handle, #name);                                              \
    }

/* dependencies: the model description's ModelStructure says what the host needs */
UNSUPPORTED(fmi3GetNumberOfVariableDependencies,
            (fmi3Instance handle, fmi3ValueReference vr, size_t *n),
            (void)vr; (void)n;)
UNSUPPORTED(fmi3GetVariableDependencies,
            (fmi3Instance handle, fmi3ValueReference dependent, size_t a[],
             fmi3ValueReference b[], size_t d[], fmi3DependencyKind e[], size_t n),
            (void)dependent; (void)a; (void)b; (void)d; (void)e; (void)n;)

/* FMU state: canGetAndSetFMUState and canSerializeFMUState are false */
UNSUPPORTED(fmi3GetFMUState, (fmi3Instance handle, fmi3FMUState *state), (void)state;)
UNSUPPORTED(fmi3SetFMUState, (fmi3Instance handle, fmi3FMUState state), (void)state;)
UNSUPPORTED(fmi3FreeFMUState, (fmi3Instance handle, fmi3FMUState *state), (void)state;)
UNSUPPORTED(fmi3SerializedFMUStateSize,
            (fmi3Instance handle, fmi3FMUState state, size_t *size),
            (void)state; (void)size;)
UNSUPPORTED(fmi3SerializeFMUState,
            (fmi3Instance handle, fmi3FMUState state, fmi3Byte bytes[], size_t size),
            (void)state; (void)bytes; (void)size;)
UNSUPPORTED(fmi3DeserializeFMUState,
            (fmi3Instance handle, const fmi3Byte bytes[], size_t size,
             fmi3FMUState *state),
            (void)bytes; (void)size; (void)state;)

/* derivatives: providesDirectionalDerivatives and providesAdjointDerivatives are false,
 * maxOutputDerivativeOrder is 0 */
UNSUPPORTED(fmi3GetDirectionalDerivative,
            (fmi3Instance handle, const fmi3ValueReference unknowns[], size_t nu,
             const fmi3ValueReference knowns[], size_t nk, const fmi3Float64 seed[],
             size_t ns, fmi3Float64 sensitivity[], size_t nsens),
            (void)unknowns; (void)nu; (void)knowns; (void)nk; (void)seed; (void)ns;
            (void)sensitivity; (void)nsens;)
UNSUPPORTED(fmi3GetAdjointDerivative,
            (fmi3Instance handle, const fmi3ValueReference unknowns[], size_t nu,
             const fmi3ValueReference knowns[], size_t nk, const fmi3Float64 seed[],
             size_t ns, fmi3Float64 sensitivity[], size_t nsens),
            (void)unknowns; (void)nu; (void)knowns; (void)nk; (void)seed; (void)ns;
            (void)sensitivity; (void)nsens;)
UNSUPPORTED(fmi3GetOutputDerivatives,
            (fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
             const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues),
            (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;)

/* configuration mode: no structural parameters */
UNSUPPORTED(fmi3EnterConfigurationMode, (fmi3Instance handle), )
UNSUPPORTED(fmi3ExitConfigurationMode, (fmi3Instance handle), )

/* clocks and events: no clock, no event mode (hasEventMode = false) */
UNSUPPORTED(fmi3GetIntervalDecimal,
            (fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
             fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]),
            (void)vr; (void)nvr; (void)intervals; (void)qualifiers;)
UNSUPPORTED(fmi3GetIntervalFraction,
            (fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
             fmi3UInt64 counters[], fmi3UInt64 resolutions[],
             fmi3IntervalQualifier qualifiers[]),
            (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;)
UNSUPPORTED(fmi3GetShiftDecimal,
            (fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
             fmi3Float64 shifts[]),
            (void)vr; (void)nvr; (void)shifts;)
UNSUPPORTED(fmi3GetShiftFraction,
            (fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
             fmi3UInt64 counters[], fmi3UInt64 resolutions[]),
            (void)vr; (void)nvr; (void)counters; (void)resolutions;)
UNSUPPORTED(fmi3SetIntervalDecimal,
            (fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
             const fmi3Float64 intervals[]),
            (void)vr; (void)nvr; (void)intervals;)
UNSUPPORTED(fmi3SetIntervalFraction,
            (fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
             const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]),
            (void)vr; (void)nvr; (void)counters; (void)resolutions;)
UNSUPPORTED(fmi3SetShiftDecimal,
            (fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
             const fmi3Float64 shifts[]),
            (void)vr; (void)nvr; (void)shifts;)
UNSUPPORTED(fmi3SetShiftFraction,
            (fmi3Instance handle, const fmi3ValueReference vr[], size_t nvr,
             const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]),
            (void)vr; (void)nvr; (void)counters; (void)resolutions;)
UNSUPPORTED(fmi3EnterEventMode, (fmi3Instance handle), )
UNSUPPORTED(fmi3EvaluateDiscreteStates, (fmi3Instance handle), )
UNSUPPORTED(fmi3UpdateDiscreteStates,
            (fmi3Instance handle, fmi3Boolean *discreteStatesNeedUpdate,
             fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsChanged,
             fmi3Boolean *valuesChanged, fmi3Boolean *nextEventTimeDefined,
             fmi3Float64 *nextEventTime),
            (void)discreteStatesNeedUpdate; (void)terminateSimulation;
            (void)nominalsChanged; (void)valuesChanged; (void)nextEventTimeDefined;
            (void)nextEventTime;)

/* model exchange: never instantiated as such */
UNSUPPORTED(fmi3EnterContinuousTimeMode, (fmi3Instance handle), )
UNSUPPORTED(fmi3CompletedIntegratorStep,
            (fmi3Instance handle, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
             fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation),
            (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode;
            (void)terminateSimulation;)
UNSUPPORTED(fmi3SetTime, (fmi3Instance handle, fmi3Float64 time), (void)time;)
UNSUPPORTED(fmi3SetContinuousStates,
            (fmi3Instance handle, const fmi3Float64 states[], size_t n),
            (void)states; (void)n;)
UNSUPPORTED(fmi3GetContinuousStateDerivatives,
            (fmi3Instance handle, fmi3Float64 derivatives[], size_t n),
            (void)derivatives; (void)n;)
UNSUPPORTED(fmi3GetEventIndicators,
            (fmi3Instance handle, fmi3Float64 indicators[], size_t n),
            (void)indicators; (void)n;)
UNSUPPORTED(fmi3GetContinuousStates,
            (fmi3Instance handle, fmi3Float64 states[], size_t n),
            (void)states; (void)n;)
UNSUPPORTED(fmi3GetNominalsOfContinuousStates,
            (fmi3Instance handle, fmi3Float64 nominals[], size_t n),
            (void)nominals; (void)n;)
UNSUPPORTED(fmi3GetNumberOfEventIndicators, (fmi3Instance handle, size_t *n), (void)n;)
UNSUPPORTED(fmi3GetNumberOfContinuousStates, (fmi3Instance handle, size_t *n), (void)n;)

/* scheduled execution: never instantiated as such */
UNSUPPORTED(fmi3ActivateModelPartition,
            (fmi3Instance handle, fmi3ValueReference clock, fmi3Float64 activationTime),
            (void)clock; (void)activationTime;)

/* -- stepping ----------------------------------------------------------------------- */

fmi3Status fmi3DoStep(fmi3Instance handle, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    instance *c = as_instance(handle);
    char message[NATIVE_MESSAGE_SIZE] = "";
    static const char call[] = "doStep";
    const double t = currentCommunicationPoint, h = communicationStepSize;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (c == NULL || !in_phase(c, "fmi3DoStep", BIT(STEPPING)))
        return fmi3Error;
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL
        || lastSuccessfulTime == NULL)
        return refuse(c, "fmi3DoStep", "NULL %s", eventHandlingNeeded == NULL
                      ? "eventHandlingNeeded" : terminateSimulation == NULL
                      ? "terminateSimulation" : earlyReturn == NULL ? "earlyReturn"
                      : "lastSuccessfulTime");
    /* no events, never an early return, never a request to stop */
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = c->time;
    if (!isfinite(t))
        return refuse(c, "fmi3DoStep", "communication point %g is not finite", t);
    if (!(h > 0.0)) {
        char text[32];
        native_repr(h, text);
        snprintf(message, sizeof message, "communication step = %s: must be positive", text);
        return model_error(c, call, t, message);
    }
    if (c->parameters_changed) {
        if (check_finite(c, 'i', message) || check_finite(c, 'p', message))
            return model_error(c, call, t, message);
        if (model_result(c, model_retune(c->core, c->values, message), call, t, message)
            != fmi3OK)
            return fmi3Error;
        c->parameters_changed = 0;
    }
    if (model_result(c, model_step(c->core, c->values, t, h, message), call, t, message)
        != fmi3OK)
        return fmi3Error;
    if (check_finite(c, 'i', message) || check_finite(c, 'o', message))
        return model_error(c, call, t, message);
    c->time = t + h;
    *lastSuccessfulTime = c->time;
    return fmi3OK;
}
