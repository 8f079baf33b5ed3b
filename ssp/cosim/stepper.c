/* The step loop of the built-in algorithms (ssp/cosim/algorithms.py: GaussSeidel.step,
 * Jacobi.step) for FMI 2.0 co-simulation units on the Real path (ssp/cosim/units.py:
 * RealUnit), a segment of communication steps per call.
 *
 * Per step it makes exactly the calls of the Python algorithm, in the same order and
 * with the same arguments: fmi2SetReal of the connected inputs gathered from the signal
 * vector y (skipped for a unit without inputs), fmi2DoStep(t_k, t_{k+1} - t_k,
 * noSetFMUStatePriorToCurrentPoint = 1), fmi2GetReal of the connected outputs (and of
 * the recorded ones at a recorded point) straight into the unit's columns of y, and the
 * finiteness check of the unit's outputs. After each recorded step it copies the whole
 * of y into the next row of ``rows``.
 *
 * It stops at the first call that needs Python: a status other than fmi2OK, or a
 * non-finite output. ``stop`` then says which call (step, position of the call in the
 * step, unit, what, status); the caller handles it as the Python algorithm would and
 * resumes the loop with the call after it (``pos``). Everything lives in the caller's
 * buffers: no global state, so concurrent runs in threads are independent.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#ifdef _WIN32
#include <windows.h>
#else
#include <time.h>
#endif

typedef int (*set_real_fn)(void *, const unsigned int *, size_t, const double *);
typedef int (*do_step_fn)(void *, double, double, int);
typedef int (*get_real_fn)(void *, const unsigned int *, size_t, double *);

/* one unit, as ssp/cosim/stepper.py fills it (the ctypes Structure _Unit) */
typedef struct {
    void *component;
    set_real_fn set_real;
    do_step_fn do_step;
    get_real_fn get_real;
    const unsigned int *in_vr;
    const intptr_t *in_src;   /* place in y of each input's source */
    double *u;                /* the gathered inputs */
    size_t n_in;
    const unsigned int *out_vr;
    double *out;              /* the unit's columns of y */
    size_t n_link;            /* outputs read after every step */
    size_t n_record;          /* outputs read after a step to a recorded point */
    size_t n_out;             /* outputs checked for finiteness */
} cosim_unit;

/* where and why the loop stopped before k_end */
typedef struct {
    int k;         /* the step */
    int pos;       /* the call's position in the step (resume at pos + 1) */
    int unit;      /* index of the unit in stepping order */
    int what;      /* WHAT_SET, WHAT_STEP, WHAT_GET, WHAT_NONFINITE */
    int status;    /* the FMI status (0 for a non-finite output) */
    int rows;      /* rows written by this call */
    int done;      /* 1: every step before k_end is complete */
} cosim_stop;

enum { WHAT_SET = 0, WHAT_STEP = 1, WHAT_GET = 2, WHAT_NONFINITE = 3, CALLS = 4 };

/* True when every x[i] is finite: x[i] * 0 is 0 for a finite x[i], NaN otherwise, so
 * the sum is 0 exactly then (compiled without fast-math, see ckernel) */
static int all_finite(const double *x, size_t n)
{
    double sum = 0.0;
    for (size_t i = 0; i < n; i++)
        sum += x[i] * 0.0;
    return sum == 0.0;
}

/* Seconds of a monotonic clock (wall time: an FMU that sleeps or waits counts). */
static double now(void)
{
#ifdef _WIN32
    return (double)GetTickCount64() * 1e-3;
#else
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
#endif
}

/* One call: the position's what of unit i in step k; 0 when it went through. */
static int call(const cosim_unit *u, int what, const double *y, double t, double h,
                int recorded, int *status)
{
    int s = 0;
    switch (what) {
    case WHAT_SET:
        if (u->n_in == 0)
            return 0;
        for (size_t j = 0; j < u->n_in; j++)
            u->u[j] = y[u->in_src[j]];
        s = u->set_real(u->component, u->in_vr, u->n_in, u->u);
        break;
    case WHAT_STEP:
        s = u->do_step(u->component, t, h, 1);
        break;
    case WHAT_GET:
        s = u->get_real(u->component, u->out_vr, recorded ? u->n_record : u->n_link,
                        u->out);
        break;
    default:
        if (!all_finite(u->out, u->n_out)) {
            *status = 0;
            return 1;
        }
        return 0;
    }
    *status = s;
    return s != 0;
}

/* Steps k .. k_end - 1, the first from the call at ``pos`` (0: the step's first call).
 * Gauss-Seidel (jacobi 0): unit by unit, each set, step, get, check; Jacobi: every set,
 * then every step, every get, every check. After a step that ends more than ``budget``
 * seconds after the start (budget > 0) it returns early, done, with stop->k the next
 * step: slow FMUs still hand their rows over and see a signal acted on promptly.
 * Returns the rows written. */
int cosim_segment(const cosim_unit *units, int n_units, int jacobi, double *y, int n_y,
                  const double *times, const double *steps, const unsigned char *record_at,
                  int k, int pos, int k_end, double budget, double *rows, cosim_stop *stop)
{
    int n_rows = 0;
    int calls = CALLS * n_units;
    double deadline = budget > 0.0 ? now() + budget : 0.0;
    stop->done = 0;
    for (; k < k_end; k++, pos = 0) {
        double t = times[k], h = steps[k];
        int recorded = record_at[k + 1] != 0;
        for (; pos < calls; pos++) {
            int i = jacobi ? pos % n_units : pos / CALLS;
            int what = jacobi ? pos / n_units : pos % CALLS;
            int status = 0;
            if (call(&units[i], what, y, t, h, recorded, &status)) {
                stop->k = k;
                stop->pos = pos;
                stop->unit = i;
                stop->what = what;
                stop->status = status;
                stop->rows = n_rows;
                return n_rows;
            }
        }
        if (recorded) {
            memcpy(rows + (size_t)n_rows * (size_t)n_y, y, (size_t)n_y * sizeof(double));
            n_rows++;
        }
        if (budget > 0.0 && k + 1 < k_end && now() > deadline) {
            k++;
            break;
        }
    }
    stop->k = k;
    stop->pos = 0;
    stop->rows = n_rows;
    stop->done = 1;
    return n_rows;
}
