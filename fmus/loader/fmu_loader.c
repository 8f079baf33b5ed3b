/*
 * fmu_loader.c: the binary of our FMUs, which finds Python and then loads
 * pythonfmu's real binary.
 *
 * pythonfmu's binary calls the Python C API but does not link libpython, so on
 * its own it loads only into a process that has Python already (fmpy,
 * libcosimpy).  This library is binaries/<platform>/<id>.so of the FMU; the real
 * binary lies beside it as <id>.pythonfmu.so.  On the first instantiation:
 *
 *   1. a process with the Python C API already global (a Python host, or a host
 *      started with LD_PRELOAD=libpython, as `riser-cosim host-env` does) keeps
 *      its interpreter: nothing is loaded and, if that interpreter is not running
 *      yet, pythonfmu starts it as before, from the environment;
 *   2. otherwise the libpython recorded at build time (resources/
 *      python_runtime.txt) is loaded with RTLD_GLOBAL and started with the
 *      recorded home and module search path (PyConfig); the GIL is then released
 *      and pythonfmu finds the interpreter running;
 *   3. the real binary is loaded and every FMI function of this library jumps
 *      to the real one (the instance pointer is the real binary's).
 *
 * When the recorded Python is missing, instantiation logs one message naming
 * each missing file or folder and returns NULL; the host is never aborted.
 *
 * Compiled by fmus/loader/__init__.py with FMI_MAJOR=2 or 3, against the
 * headers of the Python that builds the FMU (for the PyConfig layout only:
 * every Python function is looked up with dlsym, so this library itself has
 * no undefined Python symbol and loads anywhere).
 */
#define _GNU_SOURCE
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <dlfcn.h>
#include <limits.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#if !defined(__x86_64__) || !defined(__linux__)
#error "fmu_loader.c: the jump stubs are written for x86_64 Linux"
#endif
#ifndef FMI_MAJOR
#define FMI_MAJOR 2
#endif

#define RUNTIME_FILE "python_runtime.txt"
#define REAL_SUFFIX ".pythonfmu.so"
#define MAX_PATHS 64
#define MESSAGE_SIZE 8192

/* ---- every FMI function that is forwarded unchanged -------------------------- */

#if FMI_MAJOR == 2
#define FORWARDED(X) \
    X(fmi2SetDebugLogging) X(fmi2FreeInstance) X(fmi2SetupExperiment) \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) \
    X(fmi2Reset) X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString) \
    X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString) \
    X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) \
    X(fmi2SerializedFMUstateSize) X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) \
    X(fmi2GetDirectionalDerivative) X(fmi2SetRealInputDerivatives) \
    X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) X(fmi2CancelStep) X(fmi2GetStatus) \
    X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) X(fmi2GetBooleanStatus) \
    X(fmi2GetStringStatus)
#else
#define FORWARDED(X) \
    X(fmi3SetDebugLogging) X(fmi3FreeInstance) X(fmi3EnterInitializationMode) \
    X(fmi3ExitInitializationMode) X(fmi3EnterEventMode) X(fmi3Terminate) X(fmi3Reset) \
    X(fmi3GetFloat32) X(fmi3GetFloat64) X(fmi3GetInt8) X(fmi3GetUInt8) X(fmi3GetInt16) \
    X(fmi3GetUInt16) X(fmi3GetInt32) X(fmi3GetUInt32) X(fmi3GetInt64) X(fmi3GetUInt64) \
    X(fmi3GetBoolean) X(fmi3GetString) X(fmi3GetBinary) X(fmi3GetClock) \
    X(fmi3SetFloat32) X(fmi3SetFloat64) X(fmi3SetInt8) X(fmi3SetUInt8) X(fmi3SetInt16) \
    X(fmi3SetUInt16) X(fmi3SetInt32) X(fmi3SetUInt32) X(fmi3SetInt64) X(fmi3SetUInt64) \
    X(fmi3SetBoolean) X(fmi3SetString) X(fmi3SetBinary) X(fmi3SetClock) \
    X(fmi3GetNumberOfVariableDependencies) X(fmi3GetVariableDependencies) \
    X(fmi3GetFMUState) X(fmi3SetFMUState) X(fmi3FreeFMUState) \
    X(fmi3SerializedFMUStateSize) X(fmi3SerializeFMUState) X(fmi3DeserializeFMUState) \
    X(fmi3GetDirectionalDerivative) X(fmi3GetAdjointDerivative) \
    X(fmi3EnterConfigurationMode) X(fmi3ExitConfigurationMode) \
    X(fmi3GetIntervalDecimal) X(fmi3GetIntervalFraction) X(fmi3GetShiftDecimal) \
    X(fmi3GetShiftFraction) X(fmi3SetIntervalDecimal) X(fmi3SetIntervalFraction) \
    X(fmi3SetShiftDecimal) X(fmi3SetShiftFraction) X(fmi3EvaluateDiscreteStates) \
    X(fmi3UpdateDiscreteStates) X(fmi3EnterContinuousTimeMode) \
    X(fmi3CompletedIntegratorStep) X(fmi3SetTime) X(fmi3SetContinuousStates) \
    X(fmi3GetContinuousStateDerivatives) X(fmi3GetEventIndicators) \
    X(fmi3GetContinuousStates) X(fmi3GetNominalsOfContinuousStates) \
    X(fmi3GetNumberOfEventIndicators) X(fmi3GetNumberOfContinuousStates) \
    X(fmi3EnterStepMode) X(fmi3GetOutputDerivatives) X(fmi3DoStep) \
    X(fmi3ActivateModelPartition)
#endif

/* Before the real binary is loaded a forwarded function can only have been
 * called with an instance no instantiation returned: report an error (fmi2Error
 * and fmi3Error are both 3). */
static int not_loaded(void) { return 3; }

/* One slot per forwarded function and one stub that jumps through it: the stub
 * passes the host's arguments and return address on untouched, whatever the
 * signature (variadic loggers included). */
#define SLOT(name) __attribute__((visibility("hidden"))) void *slot_##name = (void *)not_loaded;
FORWARDED(SLOT)
#define STUB(name) \
    __asm__(".text\n.globl " #name "\n.type " #name ", @function\n" #name ":\n" \
            "\tjmp *slot_" #name "(%rip)\n.size " #name ", .-" #name "\n");
FORWARDED(STUB)

/* ---- the recorded Python ----------------------------------------------------- */

typedef struct {
    char libpython[PATH_MAX];
    char home[PATH_MAX];
    char executable[PATH_MAX];
    char version[32];            /* "3.11": the headers this library was built with */
    char paths[MAX_PATHS][PATH_MAX];
    int n_paths;
} Runtime;

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static void *real_binary;        /* set once the real binary is loaded */
static int python_started_here;  /* the interpreter was started by this library */

static void append(char *message, const char *format, ...) {
    size_t used = strlen(message);
    if (used + 1 >= MESSAGE_SIZE) return;
    va_list args;
    va_start(args, format);
    vsnprintf(message + used, MESSAGE_SIZE - used, format, args);
    va_end(args);
}

static int exists(const char *path, int folder) {
    struct stat st;
    return stat(path, &st) == 0 && (folder ? S_ISDIR(st.st_mode) : S_ISREG(st.st_mode));
}

/* The folder of this library and the FMU's root (two levels up). */
static int locate(char *folder, char *root, char *own_name) {
    Dl_info info;
    if (!dladdr((void *)locate, &info) || !info.dli_fname) return -1;
    char path[PATH_MAX];
    if (!realpath(info.dli_fname, path)) snprintf(path, sizeof path, "%s", info.dli_fname);
    char *slash = strrchr(path, '/');
    if (!slash) return -1;
    snprintf(own_name, PATH_MAX, "%s", slash + 1);
    *slash = '\0';
    snprintf(folder, PATH_MAX, "%s", path);
    for (int up = 0; up < 2; up++) {  /* binaries/<platform> -> the FMU's root */
        slash = strrchr(path, '/');
        if (!slash) return -1;
        *slash = '\0';
    }
    snprintf(root, PATH_MAX, "%s", path);
    return 0;
}

static int read_runtime(const char *file, Runtime *rt, char *message) {
    FILE *f = fopen(file, "r");
    if (!f) {
        append(message, "cannot read %s, which names the Python to run", file);
        return -1;
    }
    memset(rt, 0, sizeof *rt);
    char line[PATH_MAX + 32];
    while (fgets(line, sizeof line, f)) {
        line[strcspn(line, "\r\n")] = '\0';
        if (line[0] == '#' || line[0] == '\0') continue;
        char *eq = strchr(line, '=');
        if (!eq) continue;
        *eq = '\0';
        const char *key = line, *value = eq + 1;
        if (!strcmp(key, "libpython")) snprintf(rt->libpython, PATH_MAX, "%s", value);
        else if (!strcmp(key, "home")) snprintf(rt->home, PATH_MAX, "%s", value);
        else if (!strcmp(key, "executable")) snprintf(rt->executable, PATH_MAX, "%s", value);
        else if (!strcmp(key, "version")) snprintf(rt->version, sizeof rt->version, "%s", value);
        else if (!strcmp(key, "path") && rt->n_paths < MAX_PATHS)
            snprintf(rt->paths[rt->n_paths++], PATH_MAX, "%s", value);
    }
    fclose(f);
    if (!rt->libpython[0] || !rt->home[0]) {
        append(message, "%s names no libpython or home", file);
        return -1;
    }
    return 0;
}

/* Every recorded file and folder that is missing, in one message. */
static int check_runtime(const Runtime *rt, const char *file, char *message) {
    char missing[MESSAGE_SIZE] = "";
    int n = 0;
    if (!exists(rt->libpython, 0)) {
        append(missing, "%slibpython %s", n++ ? ", " : "", rt->libpython);
    }
    if (!exists(rt->home, 1)) {
        append(missing, "%sPython home %s", n++ ? ", " : "", rt->home);
    }
    for (int i = 0; i < rt->n_paths; i++) {
        if (!exists(rt->paths[i], 1) && !exists(rt->paths[i], 0)) {
            append(missing, "%smodule folder %s", n++ ? ", " : "", rt->paths[i]);
        }
    }
    if (n == 0) return 0;
    append(message, "the Python this FMU was built with (%s, recorded in %s) is missing here: "
           "no %s. Install that Python with numpy and scipy, edit the paths in that file, "
           "or start the host in the environment of `riser-cosim host-env`",
           rt->executable[0] ? rt->executable : rt->home, file, missing);
    return -1;
}

typedef __typeof__(Py_IsInitialized) *IsInitializedFn;

static void *python_symbol(void *handle, const char *name, char *message) {
    void *symbol = dlsym(handle, name);
    if (!symbol) append(message, "libpython has no %s", name);
    return symbol;
}

#define PYFN(name) __typeof__(name) *p_##name = python_symbol(lib, #name, message); \
    if (!p_##name) return -1;

static int start_python(void *lib, const Runtime *rt, char *message) {
    PYFN(Py_GetVersion) PYFN(PyConfig_InitPythonConfig) PYFN(PyConfig_SetBytesString)
    PYFN(PyConfig_Clear) PYFN(PyWideStringList_Append) PYFN(Py_DecodeLocale)
    PYFN(PyMem_RawFree) PYFN(Py_InitializeFromConfig) PYFN(PyStatus_Exception)
    PYFN(PyEval_SaveThread)

    const char *version = p_Py_GetVersion();
    size_t n = strlen(rt->version);
    if (n == 0 || strncmp(version, rt->version, n) != 0 ||
        (version[n] != '.' && version[n] != ' ' && version[n] != '+')) {
        append(message, "libpython %s is Python %.20s, this FMU's loader was built for "
               "Python %s", rt->libpython, version, rt->version);
        return -1;
    }
    PyConfig config;
    p_PyConfig_InitPythonConfig(&config);
    config.install_signal_handlers = 0;  /* the host owns the signals */
    config.parse_argv = 0;
    PyStatus status = p_PyConfig_SetBytesString(&config, &config.home, rt->home);
    if (!p_PyStatus_Exception(status) && rt->executable[0]) {
        status = p_PyConfig_SetBytesString(&config, &config.program_name, rt->executable);
        if (!p_PyStatus_Exception(status))
            status = p_PyConfig_SetBytesString(&config, &config.executable, rt->executable);
    }
    if (!p_PyStatus_Exception(status) && rt->n_paths > 0) {
        config.module_search_paths_set = 1;
        for (int i = 0; i < rt->n_paths && !p_PyStatus_Exception(status); i++) {
            wchar_t *wide = p_Py_DecodeLocale(rt->paths[i], NULL);
            if (!wide) {
                append(message, "cannot decode the path %s", rt->paths[i]);
                p_PyConfig_Clear(&config);
                return -1;
            }
            status = p_PyWideStringList_Append(&config.module_search_paths, wide);
            p_PyMem_RawFree(wide);
        }
    }
    if (!p_PyStatus_Exception(status)) status = p_Py_InitializeFromConfig(&config);
    p_PyConfig_Clear(&config);
    if (p_PyStatus_Exception(status)) {
        append(message, "starting Python from %s failed: %s", rt->home,
               status.err_msg ? status.err_msg : "(no message)");
        return -1;
    }
    p_PyEval_SaveThread();  /* release the GIL: pythonfmu takes it for every call */
    python_started_here = 1;
    return 0;
}

/* Make Python available, then load the real binary and fill the slots. */
static int load(char *message) {
    if (real_binary) return 0;
    char folder[PATH_MAX], root[PATH_MAX], own_name[PATH_MAX];
    if (locate(folder, root, own_name) != 0) {
        append(message, "cannot find the folder of the FMU's binary");
        return -1;
    }
    IsInitializedFn is_initialized = (IsInitializedFn)dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    if (!is_initialized || python_started_here) {
        /* no Python in the process yet: the recorded one */
        char file[PATH_MAX + 32];
        snprintf(file, sizeof file, "%s/resources/%s", root, RUNTIME_FILE);
        char resolved[PATH_MAX];
        if (realpath(file, resolved)) snprintf(file, sizeof file, "%s", resolved);
        if (!python_started_here) {
            static Runtime rt;
            if (read_runtime(file, &rt, message) != 0) return -1;
            if (check_runtime(&rt, file, message) != 0) return -1;
            void *lib = dlopen(rt.libpython, RTLD_NOW | RTLD_GLOBAL);
            if (!lib) {
                append(message, "cannot load libpython %s: %s", rt.libpython, dlerror());
                return -1;
            }
            IsInitializedFn started = (IsInitializedFn)dlsym(lib, "Py_IsInitialized");
            if (!started) {
                append(message, "%s has no Py_IsInitialized", rt.libpython);
                return -1;
            }
            if (!started() && start_python(lib, &rt, message) != 0) return -1;
        }
    }
    /* else: a Python host, or libpython preloaded: its interpreter, as it is */
    char real[PATH_MAX + 64];
    size_t stem = strlen(own_name);
    if (stem > 3 && !strcmp(own_name + stem - 3, ".so")) own_name[stem - 3] = '\0';
    snprintf(real, sizeof real, "%s/%s%s", folder, own_name, REAL_SUFFIX);
    void *handle = dlopen(real, RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
        append(message, "cannot load %s: %s", real, dlerror());
        return -1;
    }
#define FILL(name) { void *f = dlsym(handle, #name); if (f) slot_##name = f; }
    FORWARDED(FILL)
    real_binary = handle;
    return 0;
}

static void *real_function(const char *name) {
    return real_binary ? dlsym(real_binary, name) : NULL;
}

/* ---- the functions with something to do here -------------------------------- */

#if FMI_MAJOR == 2

typedef void *fmi2Component;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef struct {
    void (*logger)(void *, fmi2String, int, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, int);
    void *componentEnvironment;
} fmi2CallbackFunctions;
typedef fmi2Component (*fmi2InstantiateFn)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                           const fmi2CallbackFunctions *, fmi2Boolean,
                                           fmi2Boolean);

__attribute__((visibility("default"))) const char *fmi2GetTypesPlatform(void) {
    return "default";
}

__attribute__((visibility("default"))) const char *fmi2GetVersion(void) { return "2.0"; }

__attribute__((visibility("default"))) fmi2Component fmi2Instantiate(
    fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
    fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
    fmi2Boolean visible, fmi2Boolean loggingOn) {
    char message[MESSAGE_SIZE] = "";
    pthread_mutex_lock(&lock);
    int failed = load(message);
    pthread_mutex_unlock(&lock);
    if (failed) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, 3,
                              "logStatusError", "%s", message);
        else
            fprintf(stderr, "%s: %s\n", instanceName ? instanceName : "FMU", message);
        return NULL;
    }
    fmi2InstantiateFn real = (fmi2InstantiateFn)real_function("fmi2Instantiate");
    if (!real) return NULL;
    return real(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible,
                loggingOn);
}

#else /* FMI 3.0 */

typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef int fmi3Status;
typedef const char *fmi3String;
typedef _Bool fmi3Boolean;
typedef unsigned int fmi3ValueReference;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String,
                                       fmi3String);
typedef void (*fmi3IntermediateUpdateCallback)(void);
typedef fmi3Instance (*fmi3InstantiateCoSimulationFn)(
    fmi3String, fmi3String, fmi3String, fmi3Boolean, fmi3Boolean, fmi3Boolean, fmi3Boolean,
    const fmi3ValueReference[], size_t, fmi3InstanceEnvironment, fmi3LogMessageCallback,
    fmi3IntermediateUpdateCallback);

__attribute__((visibility("default"))) const char *fmi3GetVersion(void) { return "3.0"; }

__attribute__((visibility("default"))) fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    char message[MESSAGE_SIZE] = "";
    pthread_mutex_lock(&lock);
    int failed = load(message);
    pthread_mutex_unlock(&lock);
    if (failed) {
        if (logMessage)
            logMessage(instanceEnvironment, 3, "logStatusError", message);
        else
            fprintf(stderr, "%s: %s\n", instanceName ? instanceName : "FMU", message);
        return NULL;
    }
    fmi3InstantiateCoSimulationFn real =
        (fmi3InstantiateCoSimulationFn)real_function("fmi3InstantiateCoSimulation");
    if (!real) return NULL;
    return real(instanceName, instantiationToken, resourcePath, visible, loggingOn,
                eventModeUsed, earlyReturnAllowed, requiredIntermediateVariables,
                nRequiredIntermediateVariables, instanceEnvironment, logMessage,
                intermediateUpdate);
}

/* Our FMI 3.0 FMUs are co-simulation only. */
__attribute__((visibility("default"))) fmi3Instance fmi3InstantiateModelExchange(void) {
    return NULL;
}

__attribute__((visibility("default"))) fmi3Instance fmi3InstantiateScheduledExecution(void) {
    return NULL;
}

#endif
