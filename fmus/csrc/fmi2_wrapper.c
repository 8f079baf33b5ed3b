/* FMI 2.0 co-simulation interface of a native FMU: the life cycle, the value access and
 * the checks of the Python slaves (fmus/slavetable.py, TableCore) around one model
 * (model.h) and its generated table (model_table.h).
 *
 * An instance owns the values of every variable (one double per slot, Integer variables
 * included) and its model's core; nothing is global, so instances are independent. Every
 * refused call returns fmi2Error and logs one line naming the instance, the call and the
 * cause; after an error the instance takes only fmi2Reset, fmi2Terminate, the getters
 * and fmi2FreeInstance (a call of a capability the FMU does not have, fmi2GetFMUstate
 * say, fails alone: the instance stays usable). Messages of the model's errors are
 * prefixed as the Python slaves prefix theirs: "<instance>: <call> at t = <time> s:
 * <message>".
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "fmi2Functions.h"
#include "model_table.h"
#include "slots.h"

typedef enum {
    INSTANTIATED,   /* before fmi2EnterInitializationMode */
    INITIALISING,   /* between fmi2EnterInitializationMode and Exit */
    STEPPING,       /* after fmi2ExitInitializationMode */
    TERMINATED,
    FAILED          /* after an error: reset, terminate, free or get only */
} phase;

typedef struct {
    char *name;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment environment;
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

/* The logger's message is a printf format (FMI 2.0, 2.1.5): a '%' of the text (a
 * resource URI's %20, an instance name) is doubled, or a host that formats it would read
 * arguments that were never passed. */
static void log_line(const instance *c, fmi2Status status, const char *category,
                     const char *format, ...)
{
    char text[NATIVE_MESSAGE_SIZE + 256], escaped[2 * sizeof text];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    size_t n = 0;
    for (const char *p = text; *p != '\0'; p++) {
        if (*p == '%')
            escaped[n++] = '%';
        escaped[n++] = *p;
    }
    escaped[n] = '\0';
    if (c->logger != NULL)
        c->logger(c->environment, c->name, status, category, escaped);
}

/* Put the instance in FAILED after an error; a terminated one stays terminated (it takes
 * only fmi2Reset and fmi2FreeInstance either way). */
static void fail_instance(instance *c)
{
    if (c->phase != TERMINATED)
        c->phase = FAILED;
}

/* Log an error of ``call`` and fail the instance. */
static fmi2Status refuse(instance *c, const char *call, const char *format, ...)
{
    char text[NATIVE_MESSAGE_SIZE + 128];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    log_line(c, fmi2Error, "logStatusError", "%s: %s: %s", c->name, call, text);
    fail_instance(c);
    return fmi2Error;
}

/* Log a model's error as the Python slaves do and put the instance in FAILED. */
static fmi2Status model_error(instance *c, const char *call, double t, const char *message)
{
    log_line(c, fmi2Error, "logStatusError", "%s: %s at t = %.6g s: %s", c->name, call, t,
             message);
    fail_instance(c);
    return fmi2Error;
}

/* The result of a model call: 0 fine, < 0 a warning (logged), > 0 an error. */
static fmi2Status model_result(instance *c, int result, const char *call, double t,
                               const char *message)
{
    if (result > 0)
        return model_error(c, call, t, message);
    if (result < 0)
        log_line(c, fmi2Warning, "logStatusWarning", "%s: %s at t = %.6g s: %s", c->name,
                 call, t, message);
    return fmi2OK;
}

/* The call may be made in the phases of ``allowed`` (a bit per phase). */
static int in_phase(instance *c, const char *call, unsigned allowed)
{
    if (allowed & (1u << c->phase))
        return 1;
    refuse(c, call, "not allowed when the instance is %s", PHASE_NAMES[c->phase]);
    return 0;
}

#define ANY_PHASE 0x1Fu
#define BIT(p) (1u << (p))

static instance *as_instance(fmi2Component component)
{
    return (instance *)component;
}

/* -- values ----------------------------------------------------------------------- */

static void set_starts(instance *c)
{
    slots_at_start(c->values);
}

/* The row of value reference ``vr``, or NULL (logged) when there is none or it has
 * another type than ``type``. */
static const native_variable *variable(instance *c, const char *call, fmi2ValueReference vr,
                                       char type)
{
    if (vr > c->max_vr || c->vr_rows[vr] < 0) {
        refuse(c, call, "no variable has value reference %u", vr);
        return NULL;
    }
    const native_variable *v = &NATIVE_VARIABLES[c->vr_rows[vr]];
    if (v->type != type) {
        refuse(c, call, "variable '%s' (value reference %u) is %s", v->name, vr,
               v->type == 'R' ? "Real" : "Integer");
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
        refuse(c, call, "input '%s' cannot be set after fmi2Terminate", v->name);
        return 0;
    }
    return 1;
}

static int arguments(instance *c, const char *call, const void *vr, size_t nvr,
                     const void *value)
{
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        refuse(c, call, "NULL %s with %zu value references", vr == NULL ? "value references"
               : "values", nvr);
        return 0;
    }
    return 1;
}

/* The first non-finite input or parameter, as the Python slaves name it; 0 if none. */
static int check_finite(instance *c, char causality, char *message)
{
    return first_non_finite(c->values, causality, message);
}

/* -- FMI 2.0: inquiry, creation, destruction --------------------------------------- */

const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

fmi2Status fmi2SetDebugLogging(fmi2Component component, fmi2Boolean loggingOn,
                               size_t nCategories, const fmi2String categories[])
{
    instance *c = as_instance(component);
    if (c == NULL)
        return fmi2Error;
    if (nCategories > 0 && categories == NULL)
        return refuse(c, "fmi2SetDebugLogging", "NULL categories with %zu categories",
                      nCategories);
    c->logging_on = loggingOn != fmi2False;
    return fmi2OK;
}

/* The folder of a file: URI (file:///path, file:/path, file://host/path), decoded; 1 if
 * it exists. Any other scheme is taken as given (a host may serve another). */
static int resource_folder_exists(const char *uri)
{
    char path[4096];
    const char *p = uri;
    size_t n = 0;
    if (strncmp(p, "file:", 5) != 0)
        return 1;
    p += 5;
    if (strncmp(p, "///", 3) == 0)
        p += 2;
    else if (strncmp(p, "//", 2) == 0) {
        p = strchr(p + 2, '/');
        if (p == NULL)
            return 0;
    }
#ifdef _WIN32
    if (p[0] == '/' && p[1] != '\0' && p[2] == ':')
        p++;                                        /* /C:/... -> C:/... */
#endif
    for (; *p != '\0' && n + 1 < sizeof path; p++) {
        if (p[0] == '%' && p[1] != '\0' && p[2] != '\0') {
            char hex[3] = {p[1], p[2], '\0'};
            path[n++] = (char)strtol(hex, NULL, 16);
            p += 2;
        } else {
            path[n++] = *p;
        }
    }
    while (n > 1 && (path[n - 1] == '/' || path[n - 1] == '\\'))
        n--;
    path[n] = '\0';
    struct stat info;
    return stat(path, &info) == 0 && (info.st_mode & S_IFMT) == S_IFDIR;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    (void)visible;
    if (functions == NULL || functions->logger == NULL)
        return NULL;                                /* nobody to tell why */
    instance scratch = {0};
    scratch.name = (char *)(instanceName != NULL && instanceName[0] ? instanceName
                            : NATIVE_MODEL_IDENTIFIER);
    scratch.logger = functions->logger;
    scratch.environment = functions->componentEnvironment;
    if (instanceName == NULL || instanceName[0] == '\0') {
        refuse(&scratch, "fmi2Instantiate", "the instance name is NULL or empty");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        refuse(&scratch, "fmi2Instantiate", "%s supports co-simulation only (fmuType = %d)",
               NATIVE_MODEL_IDENTIFIER, (int)fmuType);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, NATIVE_GUID) != 0) {
        refuse(&scratch, "fmi2Instantiate", "GUID %s%s%s is not this FMU's, %s",
               fmuGUID ? "'" : "", fmuGUID ? fmuGUID : "NULL", fmuGUID ? "'" : "",
               NATIVE_GUID);
        return NULL;
    }
    if (fmuResourceLocation == NULL || fmuResourceLocation[0] == '\0') {
        refuse(&scratch, "fmi2Instantiate", "no resource location (NULL or empty)");
        return NULL;
    }
    if (!resource_folder_exists(fmuResourceLocation)) {
        refuse(&scratch, "fmi2Instantiate", "the resource folder %s does not exist",
               fmuResourceLocation);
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
        refuse(&scratch, "fmi2Instantiate", "out of memory");
        return NULL;
    }
    strcpy(name, instanceName);
    for (unsigned int vr = 0; vr <= max_vr; vr++)
        rows[vr] = -1;
    for (size_t i = 0; i < NATIVE_N_VARIABLES; i++)
        rows[NATIVE_VARIABLES[i].vr] = (int)i;
    *c = scratch;
    c->name = name;
    c->logging_on = loggingOn != fmi2False;
    c->phase = INSTANTIATED;
    c->core = core;
    c->max_vr = max_vr;
    c->vr_rows = rows;
    set_starts(c);
    return c;
}

void fmi2FreeInstance(fmi2Component component)
{
    instance *c = as_instance(component);
    if (c == NULL)
        return;
    model_free(c->core);
    free(c->vr_rows);
    free(c->name);
    free(c);
}

/* -- initialisation, termination, reset ------------------------------------------ */

fmi2Status fmi2SetupExperiment(fmi2Component component, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    instance *c = as_instance(component);
    (void)toleranceDefined;
    (void)tolerance;
    if (c == NULL)
        return fmi2Error;
    if (!in_phase(c, "fmi2SetupExperiment", BIT(INSTANTIATED)))
        return fmi2Error;
    if (!isfinite(startTime))
        return refuse(c, "fmi2SetupExperiment", "start time %g is not finite", startTime);
    if (stopTimeDefined && !(stopTime >= startTime))
        return refuse(c, "fmi2SetupExperiment", "stop time %g is before the start time %g",
                      stopTime, startTime);
    c->start_time = c->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component component)
{
    instance *c = as_instance(component);
    if (c == NULL || !in_phase(c, "fmi2EnterInitializationMode", BIT(INSTANTIATED)))
        return fmi2Error;
    c->phase = INITIALISING;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component component)
{
    instance *c = as_instance(component);
    char message[NATIVE_MESSAGE_SIZE] = "";
    static const char call[] = "exitInitializationMode";
    if (c == NULL || !in_phase(c, "fmi2ExitInitializationMode", BIT(INITIALISING)))
        return fmi2Error;
    if (check_finite(c, 'p', message))
        return model_error(c, call, c->start_time, message);
    const int result = model_start(c->core, c->values, c->start_time, message);
    if (model_result(c, result, call, c->start_time, message) != fmi2OK)
        return fmi2Error;
    if (check_finite(c, 'o', message))
        return model_error(c, call, c->start_time, message);
    c->parameters_changed = 0;
    c->phase = STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component component)
{
    instance *c = as_instance(component);
    if (c == NULL || !in_phase(c, "fmi2Terminate", BIT(STEPPING) | BIT(FAILED)))
        return fmi2Error;
    c->phase = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component component)
{
    instance *c = as_instance(component);
    if (c == NULL)
        return fmi2Error;
    native_core *core = model_new();
    if (core == NULL)
        return refuse(c, "fmi2Reset", "out of memory");
    model_free(c->core);
    c->core = core;
    c->phase = INSTANTIATED;
    c->start_time = c->time = 0.0;
    c->parameters_changed = 0;
    set_starts(c);
    return fmi2OK;
}

/* -- getting and setting values ---------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    instance *c = as_instance(component);
    if (c == NULL || !arguments(c, "fmi2GetReal", vr, nvr, value))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const native_variable *v = variable(c, "fmi2GetReal", vr[i], 'R');
        if (v == NULL)
            return fmi2Error;
        value[i] = c->values[v->slot];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    instance *c = as_instance(component);
    if (c == NULL || !arguments(c, "fmi2GetInteger", vr, nvr, value))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const native_variable *v = variable(c, "fmi2GetInteger", vr[i], 'I');
        if (v == NULL)
            return fmi2Error;
        value[i] = (fmi2Integer)c->values[v->slot];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    instance *c = as_instance(component);
    if (c == NULL || !arguments(c, "fmi2GetBoolean", vr, nvr, value))
        return fmi2Error;
    if (nvr > 0)
        return refuse(c, "fmi2GetBoolean", "no Boolean variable has value reference %u",
                      vr[0]);
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    instance *c = as_instance(component);
    if (c == NULL || !arguments(c, "fmi2GetString", vr, nvr, value))
        return fmi2Error;
    if (nvr > 0)
        return refuse(c, "fmi2GetString", "no String variable has value reference %u",
                      vr[0]);
    return fmi2OK;
}

/* Set ``nvr`` values of ``type`` (all or none: a refused reference changes nothing). */
static fmi2Status set_values(instance *c, const char *call, const fmi2ValueReference vr[],
                             size_t nvr, char type, const fmi2Real *reals,
                             const fmi2Integer *integers)
{
    if (!in_phase(c, call, BIT(INSTANTIATED) | BIT(INITIALISING) | BIT(STEPPING)))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const native_variable *v = variable(c, call, vr[i], type);
        if (v == NULL || !writable(c, call, v))
            return fmi2Error;
    }
    for (size_t i = 0; i < nvr; i++) {
        const native_variable *v = &NATIVE_VARIABLES[c->vr_rows[vr[i]]];
        const double x = type == 'R' ? reals[i] : (double)integers[i];
        if (v->causality == 'p' && c->phase == STEPPING && c->values[v->slot] != x)
            c->parameters_changed = 1;
        c->values[v->slot] = x;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    instance *c = as_instance(component);
    if (c == NULL || !arguments(c, "fmi2SetReal", vr, nvr, value))
        return fmi2Error;
    return set_values(c, "fmi2SetReal", vr, nvr, 'R', value, NULL);
}

fmi2Status fmi2SetInteger(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    instance *c = as_instance(component);
    if (c == NULL || !arguments(c, "fmi2SetInteger", vr, nvr, value))
        return fmi2Error;
    return set_values(c, "fmi2SetInteger", vr, nvr, 'I', NULL, value);
}

fmi2Status fmi2SetBoolean(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    instance *c = as_instance(component);
    if (c == NULL || !arguments(c, "fmi2SetBoolean", vr, nvr, value))
        return fmi2Error;
    if (nvr > 0)
        return refuse(c, "fmi2SetBoolean", "no Boolean variable has value reference %u",
                      vr[0]);
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component component, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    instance *c = as_instance(component);
    if (c == NULL || !arguments(c, "fmi2SetString", vr, nvr, value))
        return fmi2Error;
    if (nvr > 0)
        return refuse(c, "fmi2SetString", "no String variable has value reference %u",
                      vr[0]);
    return fmi2OK;
}

/* -- FMU state and derivatives: not supported ------------------------------------- */

static fmi2Status unsupported(fmi2Component component, const char *call)
{
    instance *c = as_instance(component);
    if (c == NULL)
        return fmi2Error;
    /* an optional capability, not a fault: the instance stays usable */
    log_line(c, fmi2Error, "logStatusError", "%s: %s: not supported by this FMU (see its "
             "model description)", c->name, call);
    return fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    (void)state;
    return unsupported(c, "fmi2GetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    (void)state;
    return unsupported(c, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    (void)state;
    return unsupported(c, "fmi2FreeFMUstate");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    (void)state;
    (void)size;
    return unsupported(c, "fmi2SerializedFMUstateSize");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size)
{
    (void)state;
    (void)bytes;
    (void)size;
    return unsupported(c, "fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state)
{
    (void)bytes;
    (void)size;
    (void)state;
    return unsupported(c, "fmi2DeSerializeFMUstate");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference unknown[],
                                        size_t n_unknown, const fmi2ValueReference known[],
                                        size_t n_known, const fmi2Real dv_known[],
                                        fmi2Real dv_unknown[])
{
    (void)unknown;
    (void)n_unknown;
    (void)known;
    (void)n_known;
    (void)dv_known;
    (void)dv_unknown;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    (void)vr;
    (void)order;
    (void)value;
    if (nvr == 0)
        return c == NULL ? fmi2Error : fmi2OK;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[])
{
    (void)vr;
    (void)order;
    (void)value;
    if (nvr == 0)
        return c == NULL ? fmi2Error : fmi2OK;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

/* -- stepping ----------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component component, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    instance *c = as_instance(component);
    char message[NATIVE_MESSAGE_SIZE] = "";
    static const char call[] = "doStep";
    const double t = currentCommunicationPoint, h = communicationStepSize;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (c == NULL || !in_phase(c, "fmi2DoStep", BIT(STEPPING)))
        return fmi2Error;
    if (!isfinite(t))
        return refuse(c, "fmi2DoStep", "communication point %g is not finite", t);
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
            != fmi2OK)
            return fmi2Error;
        c->parameters_changed = 0;
    }
    if (model_result(c, model_step(c->core, c->values, t, h, message), call, t, message)
        != fmi2OK)
        return fmi2Error;
    if (check_finite(c, 'i', message) || check_finite(c, 'o', message))
        return model_error(c, call, t, message);
    c->time = t + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component component)
{
    return unsupported(component, "fmi2CancelStep");
}

fmi2Status fmi2GetStatus(fmi2Component component, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return unsupported(component, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component component, const fmi2StatusKind s,
                             fmi2Real *value)
{
    instance *c = as_instance(component);
    if (c == NULL)
        return fmi2Error;
    if (value == NULL)
        return refuse(c, "fmi2GetRealStatus", "NULL value");
    if (s != fmi2LastSuccessfulTime)
        return unsupported(component, "fmi2GetRealStatus");
    *value = c->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component component, const fmi2StatusKind s,
                                fmi2Integer *value)
{
    (void)s;
    (void)value;
    return unsupported(component, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component component, const fmi2StatusKind s,
                                fmi2Boolean *value)
{
    (void)s;
    (void)value;
    return unsupported(component, "fmi2GetBooleanStatus");
}

fmi2Status fmi2GetStringStatus(fmi2Component component, const fmi2StatusKind s,
                               fmi2String *value)
{
    (void)s;
    (void)value;
    return unsupported(component, "fmi2GetStringStatus");
}
