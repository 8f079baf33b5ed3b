/*
 * fmi2_host: a small FMI 2.0 co-simulation host in C.
 *
 * It loads binaries/linux64/<modelIdentifier>.so (built for Windows with
 * mingw-w64: binaries/win64/<modelIdentifier>.dll) from an unpacked FMU,
 * drives N instances of it through the FMI 2.0 C API with a fixed
 * communication step, and writes the Real outputs as CSV (%.17g).
 *
 *   fmi2_host [options] UNPACKED_FMU_DIR
 *
 *   -t STOP        stop time (default 10)
 *   -s START       start time (default 0)
 *   -h STEP        communication step size (default 0.01)
 *   -n N           number of instances in this process (default 1)
 *   -p [K:]VAR=X   set VAR (a name or a value reference; Real, Integer or
 *                  Boolean) to X after instantiation, before initialisation;
 *                  K (1..N) limits it to instance K, else it applies to all
 *   -u [K:]VAR=X   hold the input VAR at X: set before initialisation and
 *                  before every doStep
 *   -U FILE        input table: CSV whose header is "time,VAR,VAR,...";
 *                  before the step from t, the last row with time <= t
 *                  is applied (sample and hold), to every instance
 *   -o VAR         record Real VAR (repeatable; default: every Real output)
 *   -c FILE        write the CSV there (default: standard output)
 *   -l             print every log message (default: Warning and worse)
 *   -q             instantiate with loggingOn=fmi2False (pythonfmu then
 *                  forwards no message at all, not even errors)
 *   -k             keep the library loaded at exit (skip dlclose)
 *   -F             after freeing the instances, call the FMU's exported
 *                  finalizePythonInterpreter() if it has one (pythonfmu):
 *                  a workaround for pythonfmu FMUs that do not arm the
 *                  exit fix of fmus/pythonfmu_compat.py themselves
 *
 * The CSV has a row for the start time (after initialisation) and one
 * after each step; step k starts at START + k*STEP (never accumulated).
 * With N > 1 the columns are named "<instance>.<variable>".
 *
 * Shutdown: fmi2Terminate for every initialised instance, fmi2FreeInstance
 * (skipped, as FMI 2.0 requires, once any call returned fmi2Fatal), dlclose,
 * then return from main.  Nothing but the FMI 2.0 API is used
 * unless -F is given.  fmus/host/README.md explains why pythonfmu FMUs can
 * abort at process exit and how our FMUs avoid it.
 *
 * Exit status: 0 on success, 1 on any FMI error or bad input, 2 on usage.
 *
 * One source for both platforms: under _WIN32 the library is loaded with
 * LoadLibrary/GetProcAddress and the resource URI is file:///C:/...; the
 * rest is C11 and the C library (no getline, strdup or strtok_r, which
 * the Windows C runtime lacks).
 */
#define _GNU_SOURCE
#ifdef _WIN32
#include <windows.h>
#define FMI2_PLATFORM "win64"
#define FMI2_SUFFIX ".dll"
#else
#include <dlfcn.h>
#define FMI2_PLATFORM "linux64"
#define FMI2_SUFFIX ".so"
#endif
#include <errno.h>
#include <limits.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- FMI 2.0 types (fmi2TypesPlatform.h, fmi2FunctionTypes.h) ---- */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char *fmi2String;
#define fmi2True 1
#define fmi2False 0

typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);

typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*fmi2InstantiateTYPE)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                            const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef void (*fmi2FreeInstanceTYPE)(fmi2Component);
typedef fmi2Status (*fmi2SetupExperimentTYPE)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real,
                                             fmi2Boolean, fmi2Real);
typedef fmi2Status (*fmi2ComponentTYPE)(fmi2Component);
typedef fmi2Status (*fmi2SetRealTYPE)(fmi2Component, const fmi2ValueReference[], size_t,
                                     const fmi2Real[]);
typedef fmi2Status (*fmi2SetIntegerTYPE)(fmi2Component, const fmi2ValueReference[], size_t,
                                        const fmi2Integer[]);
typedef fmi2Status (*fmi2SetBooleanTYPE)(fmi2Component, const fmi2ValueReference[], size_t,
                                        const fmi2Boolean[]);
typedef fmi2Status (*fmi2GetRealTYPE)(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);
typedef fmi2Status (*fmi2DoStepTYPE)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);

typedef struct {
    void *lib;
    fmi2InstantiateTYPE instantiate;
    fmi2FreeInstanceTYPE freeInstance;
    fmi2SetupExperimentTYPE setupExperiment;
    fmi2ComponentTYPE enterInitializationMode;
    fmi2ComponentTYPE exitInitializationMode;
    fmi2ComponentTYPE terminate;
    fmi2SetRealTYPE setReal;
    fmi2SetIntegerTYPE setInteger;
    fmi2SetBooleanTYPE setBoolean;
    fmi2GetRealTYPE getReal;
    fmi2DoStepTYPE doStep;
} Fmi2Api;

/* ---- small utilities ---- */

static int g_verbose = 1; /* 0: loggingOn off, 1: Warning and worse, 2: everything */

static void fail(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("fmi2_host: error: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
}

static void *xcalloc(size_t n, size_t size)
{
    void *p = calloc(n ? n : 1, size ? size : 1);
    if (!p) {
        fail("out of memory");
        exit(1);
    }
    return p;
}

static char *xstrdup(const char *s)
{
    size_t n = strlen(s) + 1;
    char *p = xcalloc(n, 1);
    memcpy(p, s, n);
    return p;
}

/* One line of `f` into *line (grown as needed), without its end of line;
   -1 at end of file.  (getline is POSIX only.) */
static long read_line(char **line, size_t *cap, FILE *f)
{
    size_t n = 0;
    int ch;
    while ((ch = fgetc(f)) != EOF) {
        if (n + 2 > *cap) {
            size_t grown_cap = *cap ? 2 * *cap : 256;
            char *grown = realloc(*line, grown_cap);
            if (!grown) {
                fail("out of memory");
                exit(1);
            }
            *line = grown;
            *cap = grown_cap;
        }
        if (ch == '\n') break;
        (*line)[n++] = (char)ch;
    }
    if (ch == EOF && n == 0) return -1;
    if (n > 0 && (*line)[n - 1] == '\r') n--;
    (*line)[n] = '\0';
    return (long)n;
}

/* The next field of a comma-separated line, strtok_r-like on ',' only:
   *save points after the previous one; NULL when none is left. */
static char *next_field(char *start, char **save)
{
    char *p = start ? start : *save;
    if (!p) return NULL;
    while (*p == ',') p++;
    if (*p == '\0') {
        *save = NULL;
        return NULL;
    }
    char *comma = strchr(p, ',');
    if (comma) {
        *comma = '\0';
        *save = comma + 1;
    } else {
        *save = NULL;
    }
    return p;
}

static const char *status_name(fmi2Status s)
{
    static const char *names[] = {"OK", "Warning", "Discard", "Error", "Fatal", "Pending"};
    return (s >= fmi2OK && s <= fmi2Pending) ? names[s] : "?";
}

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    if (status == fmi2OK && g_verbose < 2) return;
    /* pythonfmu passes the message through as the format: print it as is
       unless it carries format arguments the FMU asked us to expand. */
    fprintf(stderr, "[%s] %s %s: ", status_name(status), instance ? instance : "?",
            category ? category : "");
    if (message) {
        va_list ap;
        va_start(ap, message);
        vfprintf(stderr, message, ap);
        va_end(ap);
    }
    fputc('\n', stderr);
}

static char *read_file(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    if (fseek(f, 0, SEEK_END) != 0) {
        fclose(f);
        return NULL;
    }
    long n = ftell(f);
    rewind(f);
    char *buf = xcalloc((size_t)n + 1, 1);
    if (fread(buf, 1, (size_t)n, f) != (size_t)n) {
        free(buf);
        buf = NULL;
    }
    fclose(f);
    return buf;
}

/* Value of attribute `name` in the tag that starts at `tag` and ends at the
   next '>'; NULL when absent.  Enough for the flat XML FMUs carry. */
static char *xml_attr(const char *tag, const char *name)
{
    const char *end = strchr(tag, '>');
    size_t len = strlen(name);
    for (const char *p = tag; p && end && p < end; p++) {
        p = strstr(p, name);
        if (!p || p >= end) return NULL;
        if ((p == tag || p[-1] == ' ' || p[-1] == '\t' || p[-1] == '\n' || p[-1] == '\r') &&
            p[len] == '=' && p[len + 1] == '"') {
            const char *v = p + len + 2;
            const char *q = strchr(v, '"');
            if (!q) return NULL;
            char *out = xcalloc((size_t)(q - v) + 1, 1);
            memcpy(out, v, (size_t)(q - v));
            return out;
        }
    }
    return NULL;
}

/* ---- model description: the Real, Integer and Boolean variables ---- */

typedef enum { VAR_REAL, VAR_INTEGER, VAR_BOOLEAN } VarType;

typedef struct {
    char *name;
    fmi2ValueReference vr;
    VarType type;
    int is_output;
} ScalarVar;

typedef struct {
    char *model_identifier;
    char *guid;
    ScalarVar *vars;
    size_t nvars;
} ModelInfo;

static int parse_model_description(const char *fmu_dir, ModelInfo *mi)
{
    char path[PATH_MAX];
    if (snprintf(path, sizeof path, "%s/modelDescription.xml", fmu_dir) >= (int)sizeof path) {
        fail("path too long: %s", fmu_dir);
        return -1;
    }
    char *xml = read_file(path);
    if (!xml) {
        fail("cannot read %s: %s", path, strerror(errno));
        return -1;
    }
    const char *root = strstr(xml, "<fmiModelDescription");
    const char *cs = strstr(xml, "<CoSimulation");
    if (!root || !cs) {
        fail("%s: no fmiModelDescription/CoSimulation element", path);
        free(xml);
        return -1;
    }
    mi->guid = xml_attr(root, "guid");
    mi->model_identifier = xml_attr(cs, "modelIdentifier");
    char *version = xml_attr(root, "fmiVersion");
    if (!mi->guid || !mi->model_identifier || !version || strcmp(version, "2.0") != 0) {
        fail("%s: need fmiVersion=\"2.0\", a guid and a CoSimulation modelIdentifier", path);
        free(version);
        free(xml);
        return -1;
    }
    free(version);

    size_t cap = 16;
    mi->vars = xcalloc(cap, sizeof *mi->vars);
    for (const char *p = strstr(xml, "<ScalarVariable"); p; p = strstr(p + 1, "<ScalarVariable")) {
        const char *close = strstr(p, "</ScalarVariable>");
        const char *next = strstr(p + 1, "<ScalarVariable");
        const char *limit = close && (!next || close < next) ? close : next;
        VarType type;
        const char *real = strstr(p, "<Real");
        const char *integer = strstr(p, "<Integer");
        const char *boolean = strstr(p, "<Boolean");
        if (real && (!limit || real < limit))
            type = VAR_REAL;
        else if (integer && (!limit || integer < limit))
            type = VAR_INTEGER;
        else if (boolean && (!limit || boolean < limit))
            type = VAR_BOOLEAN;
        else
            continue;
        char *name = xml_attr(p, "name");
        char *vr = xml_attr(p, "valueReference");
        char *causality = xml_attr(p, "causality");
        if (!name || !vr) {
            free(name);
            free(vr);
            free(causality);
            continue;
        }
        if (mi->nvars == cap) {
            cap *= 2;
            ScalarVar *grown = realloc(mi->vars, cap * sizeof *mi->vars);
            if (!grown) {
                fail("out of memory");
                exit(1);
            }
            mi->vars = grown;
        }
        ScalarVar *v = &mi->vars[mi->nvars++];
        v->name = name;
        v->vr = (fmi2ValueReference)strtoul(vr, NULL, 10);
        v->type = type;
        v->is_output = causality && strcmp(causality, "output") == 0;
        free(vr);
        free(causality);
    }
    free(xml);
    return 0;
}

/* A variable given by name, or by value reference as a decimal number
   (a Real one if the number is ambiguous). */
static const ScalarVar *find_var(const ModelInfo *mi, const char *key)
{
    for (size_t i = 0; i < mi->nvars; i++)
        if (strcmp(mi->vars[i].name, key) == 0) return &mi->vars[i];
    char *end;
    unsigned long n = strtoul(key, &end, 10);
    const ScalarVar *found = NULL;
    if (*key && *end == '\0') {
        for (size_t i = 0; i < mi->nvars; i++) {
            if (mi->vars[i].vr != n) continue;
            if (!found || mi->vars[i].type == VAR_REAL) found = &mi->vars[i];
        }
    }
    if (!found) fail("no Real, Integer or Boolean variable '%s' in the model description", key);
    return found;
}

static int lookup_real(const ModelInfo *mi, const char *key, fmi2ValueReference *vr,
                       const char **name)
{
    const ScalarVar *v = find_var(mi, key);
    if (!v) return -1;
    if (v->type != VAR_REAL) {
        fail("'%s' is not a Real variable", key);
        return -1;
    }
    *vr = v->vr;
    *name = v->name;
    return 0;
}

/* ---- settings from the command line ---- */

typedef struct {
    int instance; /* 0: all instances, else 1..N */
    VarType type;
    fmi2ValueReference vr;
    fmi2Real value; /* converted for Integer and Boolean variables */
} Assignment;

typedef struct {
    size_t ncols;
    fmi2ValueReference *vrs;
    size_t nrows;
    fmi2Real *times;
    fmi2Real *values; /* nrows x ncols */
} InputTable;

static int parse_double(const char *s, double *out)
{
    char *end;
    errno = 0;
    *out = strtod(s, &end);
    if (end == s || *end != '\0' || errno == ERANGE) {
        fail("not a number: '%s'", s);
        return -1;
    }
    return 0;
}

static int parse_assignment(const ModelInfo *mi, const char *arg, int n_instances, Assignment *a)
{
    char *copy = xstrdup(arg);
    char *spec = copy;
    a->instance = 0;
    char *colon = strchr(spec, ':');
    char *eq = strchr(spec, '=');
    if (colon && eq && colon < eq) {
        *colon = '\0';
        char *end;
        long k = strtol(spec, &end, 10);
        if (*end != '\0' || k < 1 || k > n_instances) {
            fail("instance '%s' out of range 1..%d in '%s'", spec, n_instances, arg);
            free(copy);
            return -1;
        }
        a->instance = (int)k;
        spec = colon + 1;
    }
    if (!eq) {
        fail("expected [K:]VAR=VALUE, got '%s'", arg);
        free(copy);
        return -1;
    }
    *eq = '\0';
    const ScalarVar *v = find_var(mi, spec);
    int rc = -1;
    if (v && parse_double(eq + 1, &a->value) == 0) {
        a->vr = v->vr;
        a->type = v->type;
        rc = 0;
        if (v->type != VAR_REAL && (a->value != (double)(fmi2Integer)a->value)) {
            fail("'%s' needs an integer value, got '%s'", spec, eq + 1);
            rc = -1;
        }
    }
    free(copy);
    return rc;
}

static int load_input_table(const ModelInfo *mi, const char *path, InputTable *tab)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        fail("cannot open input table %s: %s", path, strerror(errno));
        return -1;
    }
    char *line = NULL;
    size_t cap = 0;
    long len;
    int rc = -1;
    if ((len = read_line(&line, &cap, f)) <= 0) {
        fail("%s: empty input table", path);
        goto done;
    }
    /* header: time,VAR,... */
    char *save = NULL;
    char *tok = next_field(line, &save);
    if (!tok || strcmp(tok, "time") != 0) {
        fail("%s: the first column must be 'time'", path);
        goto done;
    }
    size_t colcap = 8;
    tab->vrs = xcalloc(colcap, sizeof *tab->vrs);
    while ((tok = next_field(NULL, &save))) {
        const char *name;
        if (tab->ncols == colcap) {
            colcap *= 2;
            fmi2ValueReference *g = realloc(tab->vrs, colcap * sizeof *g);
            if (!g) goto done;
            tab->vrs = g;
        }
        if (lookup_real(mi, tok, &tab->vrs[tab->ncols], &name)) goto done;
        tab->ncols++;
    }
    size_t rowcap = 64;
    tab->times = xcalloc(rowcap, sizeof *tab->times);
    tab->values = xcalloc(rowcap * (tab->ncols ? tab->ncols : 1), sizeof *tab->values);
    while ((len = read_line(&line, &cap, f)) >= 0) {
        if (line[0] == '\0') continue;
        if (tab->nrows == rowcap) {
            rowcap *= 2;
            fmi2Real *t = realloc(tab->times, rowcap * sizeof *t);
            if (!t) goto done;
            tab->times = t;
            fmi2Real *v = realloc(tab->values, rowcap * (tab->ncols ? tab->ncols : 1) * sizeof *v);
            if (!v) goto done;
            tab->values = v;
        }
        size_t col = 0;
        save = NULL;
        for (tok = next_field(line, &save); tok; tok = next_field(NULL, &save), col++) {
            double x;
            if (col > tab->ncols || parse_double(tok, &x)) {
                fail("%s: bad row %zu", path, tab->nrows + 2);
                goto done;
            }
            if (col == 0)
                tab->times[tab->nrows] = x;
            else
                tab->values[tab->nrows * tab->ncols + col - 1] = x;
        }
        if (col != tab->ncols + 1) {
            fail("%s: row %zu has %zu fields, expected %zu", path, tab->nrows + 2, col,
                 tab->ncols + 1);
            goto done;
        }
        if (tab->nrows && tab->times[tab->nrows] < tab->times[tab->nrows - 1]) {
            fail("%s: times must not decrease (row %zu)", path, tab->nrows + 2);
            goto done;
        }
        tab->nrows++;
    }
    rc = 0;
done:
    free(line);
    fclose(f);
    return rc;
}

/* ---- the FMU ---- */

/* The platform's shared-library calls, named as on POSIX. */
#ifdef _WIN32
static void *lib_open(const char *path)
{
    return (void *)LoadLibraryA(path);
}

static void *lib_symbol(void *lib, const char *name)
{
    FARPROC p = GetProcAddress((HMODULE)lib, name);
    void *sym;
    memcpy(&sym, &p, sizeof sym); /* function to object pointer, as dlsym returns */
    return sym;
}

static int lib_close(void *lib)
{
    return FreeLibrary((HMODULE)lib) ? 0 : -1;
}

static const char *lib_error(void)
{
    static char text[64];
    snprintf(text, sizeof text, "Windows error %lu", (unsigned long)GetLastError());
    return text;
}

static char *absolute_path(const char *path, char *out)
{
    return _fullpath(out, path, PATH_MAX);
}
#else
static void *lib_open(const char *path)
{
    return dlopen(path, RTLD_NOW | RTLD_LOCAL);
}

static void *lib_symbol(void *lib, const char *name)
{
    return dlsym(lib, name);
}

static int lib_close(void *lib)
{
    return dlclose(lib);
}

static const char *lib_error(void)
{
    return dlerror();
}

static char *absolute_path(const char *path, char *out)
{
    return realpath(path, out);
}
#endif

static void *load_symbol(void *lib, const char *name, const char *path)
{
    void *sym = lib_symbol(lib, name);
    if (!sym) fail("%s: missing %s", path, name);
    return sym;
}

static int load_api(const char *fmu_dir, const char *model_identifier, Fmi2Api *api)
{
    char path[PATH_MAX];
    if (snprintf(path, sizeof path, "%s/binaries/" FMI2_PLATFORM "/%s" FMI2_SUFFIX, fmu_dir,
                 model_identifier) >= (int)sizeof path) {
        fail("path too long: %s", fmu_dir);
        return -1;
    }
    api->lib = lib_open(path);
    if (!api->lib) {
        fail("cannot load %s: %s", path, lib_error());
        return -1;
    }
#define LOAD(field, sym)                                              \
    if (!(*(void **)&api->field = load_symbol(api->lib, sym, path))) \
        return -1;
    LOAD(instantiate, "fmi2Instantiate");
    LOAD(freeInstance, "fmi2FreeInstance");
    LOAD(setupExperiment, "fmi2SetupExperiment");
    LOAD(enterInitializationMode, "fmi2EnterInitializationMode");
    LOAD(exitInitializationMode, "fmi2ExitInitializationMode");
    LOAD(terminate, "fmi2Terminate");
    LOAD(setReal, "fmi2SetReal");
    LOAD(setInteger, "fmi2SetInteger");
    LOAD(setBoolean, "fmi2SetBoolean");
    LOAD(getReal, "fmi2GetReal");
    LOAD(doStep, "fmi2DoStep");
#undef LOAD
    return 0;
}

/* Instance states that decide which calls the shutdown may still make. */
enum { INSTANTIATED, INITIALISED, FAILED };
static int *g_state;        /* per instance, indexed 1..N */
static int g_fatal = 0;     /* after fmi2Fatal no FMI function may be called */

/* Checks an FMI status: warnings pass, anything worse is an error and marks
   the instance failed (fmi2Error) or every instance unusable (fmi2Fatal). */
static int check(fmi2Status s, const char *call, int instance)
{
    if (s == fmi2OK || s == fmi2Warning) return 0;
    fail("%s returned fmi2%s (instance %d)", call, status_name(s), instance);
    if (s == fmi2Fatal) g_fatal = 1;
    if (g_state) g_state[instance] = FAILED;
    return -1;
}

static int apply(const Fmi2Api *api, fmi2Component c, int k, const Assignment *as, size_t n,
                 const char *what)
{
    for (size_t i = 0; i < n; i++) {
        if (as[i].instance != 0 && as[i].instance != k) continue;
        fmi2Status s;
        if (as[i].type == VAR_INTEGER) {
            fmi2Integer v = (fmi2Integer)as[i].value;
            s = api->setInteger(c, &as[i].vr, 1, &v);
        } else if (as[i].type == VAR_BOOLEAN) {
            fmi2Boolean v = as[i].value != 0.0 ? fmi2True : fmi2False;
            s = api->setBoolean(c, &as[i].vr, 1, &v);
        } else {
            s = api->setReal(c, &as[i].vr, 1, &as[i].value);
        }
        if (check(s, what, k)) return -1;
    }
    return 0;
}

static int apply_table(const Fmi2Api *api, fmi2Component c, int k, const InputTable *tab,
                       double t, double eps)
{
    if (!tab->nrows || !tab->ncols) return 0;
    size_t row = 0;
    int found = 0;
    for (size_t r = 0; r < tab->nrows; r++) {
        if (tab->times[r] <= t + eps) {
            row = r;
            found = 1;
        }
    }
    if (!found) return 0;
    return check(api->setReal(c, tab->vrs, tab->ncols, &tab->values[row * tab->ncols]),
                 "fmi2SetReal (input table)", k);
}

static void usage(void)
{
    fputs("usage: fmi2_host [-t STOP] [-s START] [-h STEP] [-n N] [-p [K:]VAR=X]... "
          "[-u [K:]VAR=X]... [-U FILE] [-o VAR]... [-c FILE] [-l|-q] [-k] [-F] UNPACKED_FMU_DIR\n",
          stderr);
}

int main(int argc, char **argv)
{
    double start = 0.0, stop = 10.0, step = 0.01;
    int n_instances = 1, keep_loaded = 0, finalize_python = 0;
    const char *csv_path = NULL, *table_path = NULL;
    const char **param_args = xcalloc((size_t)argc, sizeof *param_args);
    const char **input_args = xcalloc((size_t)argc, sizeof *input_args);
    const char **output_args = xcalloc((size_t)argc, sizeof *output_args);
    size_t np = 0, nu = 0, no = 0;
    const char *fmu_dir = NULL;

    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int has_value = a[0] == '-' && strchr("tshnpuUoc", a[1]) && a[1] && a[2] == '\0';
        if (has_value && i + 1 >= argc) {
            usage();
            return 2;
        }
        if (!strcmp(a, "-t")) {
            if (parse_double(argv[++i], &stop)) return 2;
        } else if (!strcmp(a, "-s")) {
            if (parse_double(argv[++i], &start)) return 2;
        } else if (!strcmp(a, "-h")) {
            if (parse_double(argv[++i], &step)) return 2;
        } else if (!strcmp(a, "-n")) {
            n_instances = atoi(argv[++i]);
        } else if (!strcmp(a, "-p")) {
            param_args[np++] = argv[++i];
        } else if (!strcmp(a, "-u")) {
            input_args[nu++] = argv[++i];
        } else if (!strcmp(a, "-U")) {
            table_path = argv[++i];
        } else if (!strcmp(a, "-o")) {
            output_args[no++] = argv[++i];
        } else if (!strcmp(a, "-c")) {
            csv_path = argv[++i];
        } else if (!strcmp(a, "-l")) {
            g_verbose = 2;
        } else if (!strcmp(a, "-q")) {
            g_verbose = 0;
        } else if (!strcmp(a, "-k")) {
            keep_loaded = 1;
        } else if (!strcmp(a, "-F")) {
            finalize_python = 1;
        } else if (a[0] == '-' && a[1] != '\0') {
            usage();
            return 2;
        } else if (!fmu_dir) {
            fmu_dir = a;
        } else {
            usage();
            return 2;
        }
    }
    if (!fmu_dir || n_instances < 1 || !(step > 0.0) || !(stop >= start)) {
        usage();
        return 2;
    }

    char fmu_abs[PATH_MAX];
    if (!absolute_path(fmu_dir, fmu_abs)) {
        fail("%s: %s", fmu_dir, strerror(errno));
        return 1;
    }

    ModelInfo mi = {0};
    if (parse_model_description(fmu_abs, &mi)) return 1;

    Assignment *params = xcalloc(np, sizeof *params);
    Assignment *inputs = xcalloc(nu, sizeof *inputs);
    for (size_t i = 0; i < np; i++)
        if (parse_assignment(&mi, param_args[i], n_instances, &params[i])) return 1;
    for (size_t i = 0; i < nu; i++)
        if (parse_assignment(&mi, input_args[i], n_instances, &inputs[i])) return 1;
    InputTable table = {0};
    if (table_path && load_input_table(&mi, table_path, &table)) return 1;

    /* recorded variables */
    fmi2ValueReference *out_vrs = xcalloc(mi.nvars + no, sizeof *out_vrs);
    const char **out_names = xcalloc(mi.nvars + no, sizeof *out_names);
    size_t nout = 0;
    if (no) {
        for (size_t i = 0; i < no; i++, nout++)
            if (lookup_real(&mi, output_args[i], &out_vrs[nout], &out_names[nout])) return 1;
    } else {
        for (size_t i = 0; i < mi.nvars; i++) {
            if (!mi.vars[i].is_output || mi.vars[i].type != VAR_REAL) continue;
            out_vrs[nout] = mi.vars[i].vr;
            out_names[nout++] = mi.vars[i].name;
        }
    }

    FILE *csv = csv_path ? fopen(csv_path, "wb") : stdout; /* "\n" on Windows too */
    if (!csv) {
        fail("cannot write %s: %s", csv_path, strerror(errno));
        return 1;
    }

    Fmi2Api api = {0};
    if (load_api(fmu_abs, mi.model_identifier, &api)) return 1;

    /* pythonfmu decodes only %20 in the resource URI, so encode only spaces;
       on Windows C:\\x becomes file:///C:/x (RFC 8089). */
    char resources[3 * PATH_MAX + 32];
    {
        char *w = resources;
        w += sprintf(w, fmu_abs[0] == '/' ? "file://" : "file:///");
        for (const char *r = fmu_abs; *r; r++) {
            if (*r == ' ')
                w += sprintf(w, "%%20");
            else
                *w++ = *r == '\\' ? '/' : *r;
        }
        sprintf(w, "/resources");
    }

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component *comps = xcalloc((size_t)n_instances, sizeof *comps);
    fmi2Real *values = xcalloc(nout ? nout : 1, sizeof *values);
    int rc = 1;
    char name[64];
    g_state = xcalloc((size_t)n_instances + 1, sizeof *g_state);

    for (int k = 1; k <= n_instances; k++) {
        snprintf(name, sizeof name, "instance%d", k);
        comps[k - 1] = api.instantiate(name, fmi2CoSimulation, mi.guid, resources, &callbacks,
                                       fmi2False, g_verbose >= 1 ? fmi2True : fmi2False);
        if (!comps[k - 1]) {
            fail("fmi2Instantiate returned NULL (instance %d)", k);
            goto cleanup;
        }
    }
    for (int k = 1; k <= n_instances; k++) {
        fmi2Component c = comps[k - 1];
        if (check(api.setupExperiment(c, fmi2False, 0.0, start, fmi2True, stop),
                  "fmi2SetupExperiment", k) ||
            apply(&api, c, k, params, np, "setting a parameter") ||
            apply(&api, c, k, inputs, nu, "setting an input") ||
            apply_table(&api, c, k, &table, start, 1e-9 * step) ||
            check(api.enterInitializationMode(c), "fmi2EnterInitializationMode", k) ||
            check(api.exitInitializationMode(c), "fmi2ExitInitializationMode", k))
            goto cleanup;
        g_state[k] = INITIALISED;
    }

    fputs("time", csv);
    for (int k = 1; k <= n_instances; k++) {
        for (size_t j = 0; j < nout; j++) {
            if (n_instances > 1)
                fprintf(csv, ",instance%d.%s", k, out_names[j]);
            else
                fprintf(csv, ",%s", out_names[j]);
        }
    }
    fputc('\n', csv);

    long n_steps = (long)((stop - start) / step + 0.5);
    for (long i = 0; i <= n_steps; i++) {
        double t = start + (double)i * step;
        fprintf(csv, "%.17g", t);
        for (int k = 1; k <= n_instances; k++) {
            if (nout && check(api.getReal(comps[k - 1], out_vrs, nout, values), "fmi2GetReal", k))
                goto cleanup;
            for (size_t j = 0; j < nout; j++) fprintf(csv, ",%.17g", values[j]);
        }
        fputc('\n', csv);
        if (i == n_steps) break;
        for (int k = 1; k <= n_instances; k++) {
            fmi2Component c = comps[k - 1];
            if (apply(&api, c, k, inputs, nu, "setting an input") ||
                apply_table(&api, c, k, &table, t, 1e-9 * step) ||
                check(api.doStep(c, t, step, fmi2True), "fmi2DoStep", k))
                goto cleanup;
        }
    }
    rc = 0;

cleanup:
    /* FMI 2.0: fmi2Terminate only for initialised instances, fmi2FreeInstance
       also after fmi2Error, and nothing at all after fmi2Fatal. */
    for (int k = 1; k <= n_instances && !g_fatal; k++) {
        if (!comps[k - 1]) continue;
        if (g_state[k] == INITIALISED && check(api.terminate(comps[k - 1]), "fmi2Terminate", k))
            rc = 1;
        if (!g_fatal) api.freeInstance(comps[k - 1]);
        comps[k - 1] = NULL;
    }
    if (csv != stdout) {
        if (fclose(csv) != 0) {
            fail("cannot write %s", csv_path);
            rc = 1;
        }
    } else if (fflush(stdout) != 0) {
        rc = 1;
    }
    if (finalize_python && api.lib && !g_fatal) {
        void (*finalize)(void);
        *(void **)&finalize = lib_symbol(api.lib, "finalizePythonInterpreter");
        if (finalize) finalize();
    }
    /* A pythonfmu library is never really unloaded (it has GNU unique
       symbols, so glibc marks it NODELETE); dlclose is still correct FMI. */
    if (!keep_loaded && api.lib && lib_close(api.lib) != 0) {
        fail("dlclose: %s", lib_error());
        rc = 1;
    }
    return rc;
}
