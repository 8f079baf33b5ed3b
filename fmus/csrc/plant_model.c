/* The riser-vessel plant (paper eqs. (1)-(7)) as a native FMU model (model.h).
 *
 * This is plant/riser.py's RiserModel with the compiled kernel (kernel = 1) and
 * fmus/plant_slave.py in C: the same parameter checks and messages
 * (RiserParameters.validate, RiserModel._check_internal_step), the same set-up (masses,
 * stability limits, current-load profile, Gamma gains, output stations, the IMEX
 * factorisations) computed with the same operations in the same order, and the step of
 * _NativePlant (plant_step, then the rescale-and-refactorise path when the internal step
 * changes). The kernel (plant/kernel.c) is included, unchanged, so the two editions run
 * the same arithmetic; what numpy and LAPACK compute in the Python edition (the set-up,
 * dpbtrf and dpttrf) is written out here in their order of operations.
 *
 * Every buffer the kernel's context points at lives in the core; nothing is global.
 */
/* M_PI (kernel.c's current period) in a strict C99 build for Windows (mingw-w64); glibc
 * has it with _DEFAULT_SOURCE */
#define _USE_MATH_DEFINES
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "kernel.c"
#include "model_table.h"

/* plant/parameters.py */
#define MAX_SEGMENTS 10000
#define MIN_INTERNAL_STEP 1e-7
#define SMALLEST_NORMAL 2.2250738585072014e-308
/* RiserModel._factors holds at most this many factorisations (one per internal step) */
#define N_FACTORS 8
#define N_OUTPUTS 49

/* Python's ``x ** y`` calls the C library's pow(); a compiler turns pow(x, 2.0) into
 * x * x, which may differ from pow() in the last bit, so the exponent is hidden from it. */
static double py_pow(double x, double y)
{
    volatile double exponent = y;
    return pow(x, exponent);
}

/* Python's min(a, b) and max(a, b) of two floats: the first unless the second is
 * strictly less (greater). */
static double py_min(double a, double b) { return b < a ? b : a; }
static double py_max(double a, double b) { return b > a ? b : a; }

/* One factorisation of A = M + dt^2/4 K for the internal step dt (RiserModel._factorisation). */
typedef struct {
    double dt;
    double *de;   /* 3 m: upper band (kd = 2), rows super-2, super-1, diagonal */
    double *d;    /* m */
    double *e;    /* m - 1 */
} factorisation;

struct native_core {
    plant_ctx c;
    int started;
    long n;
    int imex;
    /* the parameters (RiserParameters), read in model_start */
    double L, rho, T, EA, EI, mass_vessel, offset, disturbance, uncertainty, load;
    double water_density, drag_coefficient, diameter, speed_surface, speed_seabed;
    double oscillation, period, heading, relative, safety, implicit_step;
    long n_segments, integrator, kernel;
    double dz, t, half_dt;
    double gamma_gain[3];
    /* per node 0..N (m = N + 1) */
    double *z, *mass, *inv_mass, *drag_acc;
    /* the Workspace buffers of plant_ctx, the dt scales and the linear stiffness bands */
    double *block;          /* every buffer below, one allocation */
    double *acc_scale, *drag_half, *stiff_t, *stiff_a, *stencils;
    long st_index[N_STATIONS];
    double st_weight[N_STATIONS];
    double out[N_OUTPUTS];
    factorisation factors[N_FACTORS];
    int n_factors;
};

/* The slots of the 49 outputs, in the order of plant.OUTPUT_NAMES (plant_outputs). */
static const int OUTPUT_SLOTS[N_OUTPUTS] = {
    V_tip_d, V_tip_e, V_tip_f, V_tip_vel_d, V_tip_vel_e, V_tip_vel_f,
    V_tip_slope_d, V_tip_slope_e, V_tip_slope_f,
    V_tip_slope_rate_d, V_tip_slope_rate_e, V_tip_slope_rate_f,
    V_max_offset_d, V_max_offset_e, V_max_offset_f, V_energy,
    V_station_d_0, V_station_d_1, V_station_d_2, V_station_d_3, V_station_d_4,
    V_station_d_5, V_station_d_6, V_station_d_7, V_station_d_8, V_station_d_9,
    V_station_d_10,
    V_station_e_0, V_station_e_1, V_station_e_2, V_station_e_3, V_station_e_4,
    V_station_e_5, V_station_e_6, V_station_e_7, V_station_e_8, V_station_e_9,
    V_station_e_10,
    V_station_f_0, V_station_f_1, V_station_f_2, V_station_f_3, V_station_f_4,
    V_station_f_5, V_station_f_6, V_station_f_7, V_station_f_8, V_station_f_9,
    V_station_f_10,
};

/* ------------------------------------------------------------------ parameters */

/* The fields of RiserParameters in their order, with the rules validate() applies:
 * kind 'R' a real number, 'P' a positive real, 'N' n_segments, 'G' integrator,
 * 'K' kernel; a range (low, high, unit) where RANGES has one (low 0: "positive"). */
typedef struct {
    const char *name;
    int slot;
    char kind;
    int ranged;
    double low, high;
    const char *unit;
} field;

static const field FIELDS[] = {
    {"L", V_L, 'P', 1, 1.0, 1e5, "m"},
    {"rho", V_rho, 'P', 1, 1e-3, 1e6, "kg/m"},
    {"T", V_T, 'P', 1, 0.0, 1e12, "N"},
    {"EA", V_EA, 'P', 1, 0.0, 1e13, "N"},
    {"EI", V_EI, 'P', 1, 0.0, 1e13, "N.m2"},
    {"m", V_m, 'P', 1, 1.0, 1e12, "kg"},
    {"n_segments", V_n_segments, 'N', 0, 0, 0, ""},
    {"initial_tip_offset", V_initial_tip_offset, 'R', 0, 0, 0, ""},
    {"vessel_disturbance", V_vessel_disturbance, 'R', 0, 0, 0, ""},
    {"model_uncertainty", V_model_uncertainty, 'R', 0, 0, 0, ""},
    {"current_load", V_current_load, 'R', 0, 0, 0, ""},
    {"water_density", V_water_density, 'P', 1, 1e-3, 1e5, "kg/m3"},
    {"drag_coefficient", V_drag_coefficient, 'R', 0, 0, 0, ""},
    {"outer_diameter", V_outer_diameter, 'P', 1, 1e-3, 1e3, "m"},
    {"current_speed_surface", V_current_speed_surface, 'R', 0, 0, 0, ""},
    {"current_speed_seabed", V_current_speed_seabed, 'R', 0, 0, 0, ""},
    {"current_oscillation", V_current_oscillation, 'R', 0, 0, 0, ""},
    {"current_period", V_current_period, 'P', 0, 0, 0, ""},
    {"current_heading", V_current_heading, 'R', 0, 0, 0, ""},
    {"drag_relative_velocity", V_drag_relative_velocity, 'R', 0, 0, 0, ""},
    {"stability_safety", V_stability_safety, 'R', 0, 0, 0, ""},
    {"integrator", V_integrator, 'G', 0, 0, 0, ""},
    {"implicit_step", V_implicit_step, 'P', 0, 0, 0, ""},
    {"kernel", V_kernel, 'K', 0, 0, 0, ""},
};
#define N_FIELDS (sizeof FIELDS / sizeof FIELDS[0])

/* "parameter 'name' = value: reason" as ParameterError says it; an integer parameter's
 * value prints as an integer, as Python prints an int. Returns 1 (an error). */
static int parameter_error(char *message, const char *name, double value, int integer,
                           const char *reason)
{
    char text[32];
    if (integer && isfinite(value))
        snprintf(text, sizeof text, "%.0f", value);
    else
        native_repr(value, text);
    snprintf(message, NATIVE_MESSAGE_SIZE, "parameter '%s' = %s: %s", name, text, reason);
    return 1;
}

/* RiserParameters.validate(): 0, or 1 with the first bad field named. The integer
 * parameters are truncated first, as fmus/plant_slave.py does with int(). */
static int validate(const double *values, char *message)
{
    char reason[160];
    for (size_t k = 0; k < N_FIELDS; k++) {
        const field *f = &FIELDS[k];
        double value = values[f->slot];
        if (f->kind == 'N' || f->kind == 'G' || f->kind == 'K') {
            if (!isfinite(value))
                return parameter_error(message, f->name, value, 0, "must be finite");
            value = trunc(value);
            if (f->kind == 'N' && !(value >= 2 && value <= MAX_SEGMENTS)) {
                snprintf(reason, sizeof reason, "must be an integer from 2 to %d",
                         MAX_SEGMENTS);
                return parameter_error(message, f->name, value, 1, reason);
            }
            if (f->kind == 'G' && value != 0 && value != 1)
                return parameter_error(message, f->name, value, 1,
                                       "must be 0 (explicit) or 1 (IMEX)");
            if (f->kind == 'K' && value != 0 && value != 1)
                return parameter_error(message, f->name, value, 1,
                                       "must be 0 (numpy) or 1 (compiled)");
            continue;
        }
        if (!isfinite(value))
            return parameter_error(message, f->name, value, 0, "must be finite");
        if (f->kind == 'P' && !(value > 0))
            return parameter_error(message, f->name, value, 0, "must be positive");
        if (value != 0 && fabs(value) < SMALLEST_NORMAL)
            return parameter_error(message, f->name, value, 0,
                                   "is a subnormal number (nonzero, below 2.2e-308 in "
                                   "magnitude), no physical value");
        if (f->ranged && !(f->low <= value && value <= f->high)) {
            if (f->low == 0)
                snprintf(reason, sizeof reason, "must be positive and at most %g %s",
                         f->high, f->unit);
            else
                snprintf(reason, sizeof reason, "must be from %g to %g %s", f->low,
                         f->high, f->unit);
            return parameter_error(message, f->name, value, 0, reason);
        }
    }
    const double cd = values[V_drag_coefficient], a = values[V_drag_relative_velocity];
    const double safety = values[V_stability_safety];
    if (!(cd >= 0))
        return parameter_error(message, "drag_coefficient", cd, 0, "must be >= 0");
    if (!(0 <= a && a <= 1))
        return parameter_error(message, "drag_relative_velocity", a, 0, "must be in [0, 1]");
    if (!(0 < safety && safety <= 1))
        return parameter_error(message, "stability_safety", safety, 0, "must be in (0, 1]");
    return 0;
}

static void read_parameters(native_core *core, const double *values)
{
    core->L = values[V_L];
    core->rho = values[V_rho];
    core->T = values[V_T];
    core->EA = values[V_EA];
    core->EI = values[V_EI];
    core->mass_vessel = values[V_m];
    core->n_segments = (long)trunc(values[V_n_segments]);
    core->offset = values[V_initial_tip_offset];
    core->disturbance = values[V_vessel_disturbance];
    core->uncertainty = values[V_model_uncertainty];
    core->load = values[V_current_load];
    core->water_density = values[V_water_density];
    core->drag_coefficient = values[V_drag_coefficient];
    core->diameter = values[V_outer_diameter];
    core->speed_surface = values[V_current_speed_surface];
    core->speed_seabed = values[V_current_speed_seabed];
    core->oscillation = values[V_current_oscillation];
    core->period = values[V_current_period];
    core->heading = values[V_current_heading];
    core->relative = values[V_drag_relative_velocity];
    core->safety = values[V_stability_safety];
    core->integrator = (long)trunc(values[V_integrator]);
    core->implicit_step = values[V_implicit_step];
    core->kernel = (long)trunc(values[V_kernel]);
}

/* ------------------------------------------------------------------ step limits */

/* 2 / (damping rate) of the explicit relative-velocity drag (RiserModel._drag_limit). */
static double drag_limit(const native_core *core)
{
    const double u_peak = py_max(fabs(core->speed_surface), fabs(core->speed_seabed))
        + fabs(core->oscillation);
    const double rate = fabs(core->load * core->relative) * core->water_density
        * core->drag_coefficient * core->diameter * 2.0 * u_peak / core->rho;
    return rate > 0.0 ? 2.0 / rate : INFINITY;
}

/* 2 / omega_max of the linearised stiffness, Gershgorin (RiserModel._stability_limit). */
static double stability_limit(const native_core *core)
{
    const double dz = core->dz, rho = core->rho;
    const double axial = 4.0 * core->EA / (rho * py_pow(dz, 2));
    const double transverse = 4.0 * core->T / (rho * py_pow(dz, 2))
        + 16.0 * core->EI / (rho * py_pow(dz, 4));
    return py_min(2.0 / sqrt(py_max(axial, transverse)), drag_limit(core));
}

/* The explicit tip and drag forces' limit of IMEX (RiserModel._imex_static_limit). */
static double imex_static_limit(const native_core *core)
{
    const double dz = core->dz;
    const double k_tip = fabs(core->uncertainty)
        * ((core->T + 2.0 * core->EA) / dz + core->EI / py_pow(dz, 3))
        + fabs(core->disturbance) * 1e4;
    double limit = INFINITY;
    if (k_tip > 0.0)
        limit = 2.0 / sqrt(k_tip / core->mass[core->n]);
    return py_min(limit, drag_limit(core));
}

/* RiserModel._check_internal_step: the parameter that sets an internal step below
 * MIN_INTERNAL_STEP is named. */
static int check_internal_step(const native_core *core, char *message)
{
    const double dt = core->c.dt_internal, dz = core->dz;
    if (dt >= MIN_INTERNAL_STEP)
        return 0;
    const char *name;
    double value;
    if (core->imex && core->implicit_step <= dt) {
        name = "implicit_step";
        value = core->implicit_step;
    } else if (drag_limit(core) * core->safety <= dt) {
        name = "drag_relative_velocity";
        value = core->relative;
    } else {  /* the largest term of the stiffness per mass, the first of equals */
        const double ea = core->EA / py_pow(dz, 2), t = core->T / py_pow(dz, 2);
        const double ei = 4.0 * core->EI / py_pow(dz, 4);
        name = "EA";
        value = core->EA;
        double largest = ea;
        if (t > largest) { name = "T"; value = core->T; largest = t; }
        if (ei > largest) { name = "EI"; value = core->EI; }
    }
    char reason[256];
    snprintf(reason, sizeof reason, "gives an internal step of %.3g s (with rho = %g kg/m "
             "and dz = L/n_segments = %g m), below the plant's least, %g s", dt, core->rho,
             dz, MIN_INTERNAL_STEP);
    return parameter_error(message, name, value, 0, reason);
}

/* ------------------------------------------------------------------ IMEX factors */

/* Bands of the linear stiffness K of one direction block (RiserModel.linear_stiffness):
 * stiff_t rows 0-2 the diagonal and two super-diagonals of the transverse block,
 * (T/dz) lap + (EI/dz^3) bend, stiff_a rows 0-1 of the axial one, (EA/dz) lap; lap and
 * bend are the integer stencils D^T D and C^T C with node 0's row and column zero. */
static void linear_stiffness(native_core *core)
{
    const long n = core->n, m = n + 1;
    const double dz = core->dz, kt = core->T / dz, kb = core->EI / py_pow(dz, 3);
    const double ka = core->EA / dz;
    double *lap = core->stencils, *bend = lap + 2 * m;   /* zeros from calloc */
    static const double stencil[3] = {1.0, -2.0, 1.0};
    for (long k = 0; k < n; k++) {        /* segment k + 1: nodes k, k + 1 */
        lap[k] += 1.0;
        lap[k + 1] += 1.0;
        lap[m + k] -= 1.0;
    }
    for (long r = 0; r + 2 <= n; r++)     /* curvature at node r + 1 */
        for (int a = 0; a < 3; a++)
            for (int b = a; b < 3; b++)
                bend[(b - a) * m + r + a] += stencil[a] * stencil[b];
    for (int k = 0; k < 3; k++)           /* node 0 pinned: its row (and column) zero */
        bend[k * m] = 0.0;
    for (int k = 0; k < 2; k++)
        lap[k * m] = 0.0;
    for (long i = 0; i < m; i++) {
        for (int k = 0; k < 3; k++) {
            const double l = k < 2 && i + k < m ? lap[k * m + i] : 0.0;
            core->stiff_t[k * m + i] = i + k < m ? kt * l + kb * bend[k * m + i] : 0.0;
        }
        for (int k = 0; k < 2; k++)
            core->stiff_a[k * m + i] = i + k < m ? ka * lap[k * m + i] : 0.0;
    }
}

/* The Cholesky factor U^T U of a banded (kd = 2) matrix in place, rows super-2, super-1,
 * diagonal: LAPACK's dpbtf2 ('U'), which dpbtrf runs for kd = 2: per column j,
 * u_jj = sqrt(a_jj), the row scaled by 1/u_jj (dscal), the trailing block less the outer
 * product of the row (dsyr). Returns LAPACK's info: 0, or j + 1 at a pivot <= 0. */
static long band_cholesky(double *ab, long m)
{
    double *r0 = ab, *r1 = ab + m, *r2 = ab + 2 * m;
    for (long j = 0; j < m; j++) {
        double ajj = r2[j];
        if (ajj <= 0.0)
            return j + 1;
        ajj = sqrt(ajj);
        r2[j] = ajj;
        const long kn = m - 1 - j < 2 ? m - 1 - j : 2;
        if (kn <= 0)
            continue;
        const double scale = 1.0 / ajj;
        const double x0 = r1[j + 1] *= scale;
        const double x1 = kn > 1 ? (r0[j + 2] *= scale) : 0.0;
        if (x0 != 0.0) {
            const double temp = -1.0 * x0;
            r2[j + 1] = r2[j + 1] + x0 * temp;
        }
        if (kn > 1 && x1 != 0.0) {
            const double temp = -1.0 * x1;
            r1[j + 2] = r1[j + 2] + x0 * temp;
            r2[j + 2] = r2[j + 2] + x1 * temp;
        }
    }
    return 0;
}

/* L D L^T of a symmetric tridiagonal matrix in place (LAPACK's dpttrf): d the diagonal,
 * e the off-diagonal. Returns LAPACK's info: 0, or i + 1 at a pivot d_i <= 0. */
static long tridiag_factor(double *d, double *e, long m)
{
    for (long i = 0; i < m - 1; i++) {
        if (d[i] <= 0.0)
            return i + 1;
        const double ei = e[i];
        e[i] = ei / d[i];
        d[i + 1] = d[i + 1] - e[i] * ei;
    }
    return d[m - 1] <= 0.0 ? m : 0;
}

/* The factors of A = M + dt^2/4 K for dt (RiserModel._factorisation): d and e share the
 * banded one, f the tridiagonal one; node 0 an identity row. Cached per dt, at most
 * N_FACTORS, the cache emptied when full. NULL with the message on failure. */
static factorisation *factors_for(native_core *core, double dt, char *message)
{
    const long n = core->n, m = n + 1;
    for (int k = 0; k < core->n_factors; k++)
        if (core->factors[k].dt == dt)
            return &core->factors[k];
    if (core->n_factors >= N_FACTORS)
        core->n_factors = 0;
    factorisation *f = &core->factors[core->n_factors];
    if (f->de == NULL) {
        f->de = calloc((size_t)(5 * m), sizeof *f->de);
        if (f->de == NULL) {
            snprintf(message, NATIVE_MESSAGE_SIZE, "out of memory (IMEX factorisation)");
            return NULL;
        }
        f->d = f->de + 3 * m;
        f->e = f->d + m;
    }
    const double c = 0.25 * dt * dt;
    const double *kt = core->stiff_t, *ka = core->stiff_a;
    memset(f->de, 0, (size_t)(5 * m) * sizeof *f->de);
    for (long i = 0; i < m; i++) {
        const double mass = i == 0 ? 1.0 : core->mass[i];
        f->de[2 * m + i] = mass + c * kt[i];
        f->d[i] = mass + c * ka[i];
    }
    for (long i = 1; i < m; i++)
        f->de[m + i] = c * kt[m + i - 1];
    for (long i = 2; i < m; i++)
        f->de[i] = c * kt[2 * m + i - 2];
    for (long i = 0; i < n; i++)
        f->e[i] = c * ka[m + i];
    long info = band_cholesky(f->de, m);
    if (info != 0) {
        snprintf(message, NATIVE_MESSAGE_SIZE, "IMEX factorisation failed (dpbtrf info %ld)",
                 info);
        return NULL;
    }
    info = tridiag_factor(f->d, f->e, m);
    if (info != 0) {
        snprintf(message, NATIVE_MESSAGE_SIZE, "IMEX factorisation failed (dpttrf info %ld)",
                 info);
        return NULL;
    }
    f->dt = dt;
    core->n_factors++;
    return f;
}

/* RiserModel._set_half_dt with _NativePlant.set_half_dt: dt/2 and 1/M (and 1/dz for the
 * d, e rows) folded into the acceleration scales, and the factors for dt (IMEX). Nothing
 * changes when the factorisation fails. */
static int set_half_dt(native_core *core, double half_dt, char *message)
{
    plant_ctx *c = &core->c;
    const long n = core->n, m = n + 1;
    if (core->imex) {
        const factorisation *f = factors_for(core, 2.0 * half_dt, message);
        if (f == NULL)
            return 1;
        c->fac_de = f->de;
        c->fac_d = f->d;
        c->fac_e = f->e;
    }
    core->half_dt = half_dt;
    for (int r = 0; r < 3; r++)
        for (long i = 0; i < m; i++) {
            double s = half_dt * core->inv_mass[i];
            if (r < 2)
                s /= core->dz;
            core->acc_scale[r * m + i] = s;
        }
    c->half_dt = half_dt;
    c->acc_scale_tip = half_dt * core->inv_mass[n];
    c->flow_scale = 2.0 / half_dt;
    for (int j = 0; j < 3; j++) {
        c->gamma_v[j] = c->acc_scale_tip * core->gamma_gain[j];
        c->gamma_implicit[j] = 1.0 / (1.0 - c->gamma_v[j]);
    }
    for (long i = 0; i < m; i++)
        core->drag_half[i] = half_dt * core->drag_acc[i];
    return 0;
}

/* ------------------------------------------------------------------ life cycle */

static void release(native_core *core)
{
    free(core->block);
    for (int k = 0; k < N_FACTORS; k++)
        free(core->factors[k].de);
    memset(core, 0, sizeof *core);
}

native_core *model_new(void)
{
    return calloc(1, sizeof(native_core));
}

void model_free(native_core *core)
{
    if (core == NULL)
        return;
    release(core);
    free(core);
}

/* The grid, masses, current profile and every buffer (RiserModel.__init__, Workspace). */
static int build(native_core *core, char *message)
{
    const long n = core->n_segments, m = n + 1;
    plant_ctx *c = &core->c;
    core->n = n;
    core->imex = core->integrator == 1;
    core->dz = core->L / (double)n;
    const double dz = core->dz;
    /* doubles: z, mass, inv_mass, drag_acc (4 m); x 6 m, dl 4 m, sq 2 m, tau m, ten m,
     * seg 3 m, kap 2 m, kap_mask 2 m, shear 2 m, acc 3 m, current_mean 2 m, w 2 m,
     * wrel 2 m, v_pred 2 m, speed m, mass3 3 m, mid 3 m, acc_scale 3 m, drag_half m,
     * stiff_t 3 m, stiff_a 2 m, stencils (lap 2 m, bend 3 m) 5 m */
    const size_t total = (size_t)m * 59;
    double *p = core->block = calloc(total, sizeof *p);
    if (p == NULL) {
        snprintf(message, NATIVE_MESSAGE_SIZE, "out of memory (n_segments = %ld)", n);
        return 1;
    }
#define TAKE(count) (p += (count), p - (count))
    core->z = TAKE(m);
    core->mass = TAKE(m);
    core->inv_mass = TAKE(m);
    core->drag_acc = TAKE(m);
    c->x = TAKE(6 * m);
    c->dl = TAKE(4 * m);
    c->sq = TAKE(2 * m);
    double *tau = TAKE(m);
    c->ten = TAKE(m);
    c->seg = TAKE(3 * m);
    c->kap = TAKE(2 * m);
    c->kap_mask = TAKE(2 * m);
    c->shear = TAKE(2 * m);
    c->acc = TAKE(3 * m);
    c->current_mean = TAKE(2 * m);
    c->w = TAKE(2 * m);
    c->wrel = TAKE(2 * m);
    c->v_pred = TAKE(2 * m);
    c->speed = TAKE(m);
    c->mass3 = TAKE(3 * m);
    c->mid = TAKE(3 * m);
    core->acc_scale = TAKE(3 * m);
    core->drag_half = TAKE(m);
    core->stiff_t = TAKE(3 * m);
    core->stiff_a = TAKE(2 * m);
    core->stencils = TAKE(5 * m);
#undef TAKE
    /* the explicit scheme keeps EA eps in the f row of seg, IMEX apart (Workspace.tau) */
    c->tau = core->imex ? tau : c->seg + 2 * m;
    c->acc_scale = core->acc_scale;
    c->drag_half = core->drag_half;

    /* z = linspace(0, L, N + 1): i dz, the last exactly L */
    for (long i = 0; i < n; i++)
        core->z[i] = (double)i * dz + 0.0;
    core->z[n] = core->L;
    /* lumped masses: rho dz inside, rho dz / 2 + m at the vessel; node 0 is pinned */
    for (long i = 0; i < m; i++)
        core->mass[i] = core->rho * dz;
    core->mass[n] = 0.5 * core->rho * dz + core->mass_vessel;
    for (int r = 0; r < 3; r++)
        memcpy(c->mass3 + r * m, core->mass, (size_t)m * sizeof *core->mass);
    for (long i = 1; i < m; i++)
        core->inv_mass[i] = 1.0 / core->mass[i];

    /* the internal step: explicit from the stability limit, IMEX from accuracy and the
     * static tip limit (the remainder's limit is applied per step, plant_step) */
    c->dt_internal = core->imex
        ? py_min(core->implicit_step, core->safety * imex_static_limit(core))
        : core->safety * stability_limit(core);
    if (check_internal_step(core, message))
        return 1;
    c->dt_last = c->dt_internal;

    /* ocean current (RiserModel._init_current_load): mean profile times heading, the drag
     * lumped at the nodes with their tributary lengths (dz inside, dz / 2 at the tip) */
    const int drag_on = core->load != 0.0 && core->drag_coefficient != 0.0;
    c->drag_kick = drag_on && core->relative != 0.0;
    c->drag_static = drag_on && !c->drag_kick;
    c->relative = core->relative;
    /* cos and sin as math.cos and math.sin: read twice, so that the compiler does not
     * merge them into sincos() */
    volatile double heading = core->heading;
    c->heading0 = cos(heading);
    c->heading1 = sin(heading);
    const double drag = 0.5 * core->load * core->water_density * core->drag_coefficient
        * core->diameter;
    for (long i = 0; i < m; i++) {
        const double mean = core->speed_seabed
            + (core->speed_surface - core->speed_seabed) * core->z[i] / core->L;
        c->current_mean[i] = c->heading0 * mean;
        c->current_mean[m + i] = c->heading1 * mean;
        core->drag_acc[i] = drag * (i == n ? 0.5 * dz : dz) * core->inv_mass[i];
    }
    /* tip disturbance Gamma (Assumption 2): gains 1e4, 1e4, 1e3 times the scale */
    static const double gamma_gain[3] = {1e4, 1e4, 1e3};
    for (int j = 0; j < 3; j++)
        c->gamma_gain[j] = core->gamma_gain[j] = core->disturbance * gamma_gain[j];
    c->gamma_on = core->disturbance != 0.0;

    /* output stations z_k = k L / 10, linearly interpolated (RiserModel._output_map) */
    for (int k = 0; k < N_STATIONS; k++) {
        const double z_st = k == N_STATIONS - 1 ? core->L
            : (double)k * (core->L / (N_STATIONS - 1)) + 0.0;
        long i0 = (long)(z_st / dz);
        if (i0 > n - 1)
            i0 = n - 1;
        core->st_index[k] = i0;
        core->st_weight[k] = (z_st - core->z[i0]) / dz;
    }
    c->st_index = core->st_index;
    c->st_weight = core->st_weight;
    c->out = core->out;

    /* the kernel's constants (_NativePlant.__init__) */
    c->n = n;
    c->m = m;
    c->imex = core->imex;
    c->T = core->T;
    c->EA = core->EA;
    c->EI = core->EI;
    c->dz = dz;
    c->inv_dz = 1.0 / dz;
    c->coef_f2 = core->EA / dz;
    c->coef_f3 = 0.5 * core->EA / py_pow(dz, 2);
    c->coef_nl = 0.5 * core->EA / py_pow(dz, 2);
    c->mu = core->uncertainty;
    c->cur_osc = core->oscillation;
    c->cur_period = core->period;
    c->safety = core->safety;
    c->rho = core->rho;
    const double ei_kappa = core->EI / py_pow(dz, 2);
    for (int r = 0; r < 2; r++)
        for (long i = 0; i < m; i++)
            c->kap_mask[r * m + i] = i == 0 || i == n ? 0.0 : ei_kappa;
    if (core->imex)
        linear_stiffness(core);
    return set_half_dt(core, 0.5 * c->dt_internal, message);
}

/* RiserModel.reset(t0): d = e = f = offset z / L, velocities 0, no force held. */
static void reset(native_core *core, double t0)
{
    plant_ctx *c = &core->c;
    const long m = core->n + 1;
    for (int r = 0; r < 3; r++)
        for (long i = 0; i < m; i++)
            c->x[r * m + i] = core->offset * core->z[i] / core->L;
    memset(c->x + 3 * m, 0, (size_t)(3 * m) * sizeof *c->x);
    for (int j = 0; j < 3; j++)
        c->u[j] = 0.0;
    core->t = t0;
    plant_position_acc(c, t0);
}

static void write_outputs(native_core *core, double *values)
{
    for (int k = 0; k < N_OUTPUTS; k++)
        values[OUTPUT_SLOTS[k]] = core->out[k];
}

int model_start(native_core *core, double *values, double start_time, char *message)
{
    if (core == NULL) {
        snprintf(message, NATIVE_MESSAGE_SIZE, "no plant core");
        return 1;
    }
    release(core);                       /* a second start builds afresh */
    if (validate(values, message))
        return 1;
    read_parameters(core, values);
    if (build(core, message))
        return 1;
    if (!isfinite(start_time)) {
        char text[32];
        native_repr(start_time, text);
        snprintf(message, NATIVE_MESSAGE_SIZE, "reset time t0 = %s: must be finite", text);
        return 1;
    }
    reset(core, start_time);
    plant_outputs(&core->c);
    write_outputs(core, values);
    core->started = 1;
    if (core->kernel == 0) {
        snprintf(message, NATIVE_MESSAGE_SIZE, "kernel = 0 (numpy reference) is not in this "
                 "native edition; the compiled C kernel runs");
        return -1;
    }
    return 0;
}

int model_retune(native_core *core, double *values, char *message)
{
    (void)core;                          /* every plant parameter is fixed */
    (void)values;
    (void)message;
    return 0;
}

/* "riser state became non-finite at t = ... s" (DivergenceError) */
static int divergence(char *message, double t)
{
    snprintf(message, NATIVE_MESSAGE_SIZE, "riser state became non-finite at t = %.6g s", t);
    return 1;
}

int model_step(native_core *core, double *values, double t, double h, char *message)
{
    static const char *const inputs[3] = {"force_d", "force_e", "force_f"};
    const int slots[3] = {V_force_d, V_force_e, V_force_f};
    char text[32];
    (void)t;              /* the core keeps its own time, t0 + sum of h, as RiserModel */
    if (core == NULL || !core->started) {
        snprintf(message, NATIVE_MESSAGE_SIZE, "the plant was not started");
        return 1;
    }
    /* RiserModel._check_step and _force_list, before anything changes */
    if (!(isfinite(h) && h > 0.0)) {
        native_repr(h, text);
        snprintf(message, NATIVE_MESSAGE_SIZE,
                 "step size 'step' = %s: must be finite and positive", text);
        return 1;
    }
    double u[3];
    for (int j = 0; j < 3; j++) {
        u[j] = values[slots[j]];
        if (!isfinite(u[j])) {
            native_repr(u[j], text);
            snprintf(message, NATIVE_MESSAGE_SIZE, "input '%s' = %s: must be finite",
                     inputs[j], text);
            return 1;
        }
    }
    plant_ctx *c = &core->c;
    /* RiserModel.step, the compiled path */
    const long status = plant_step(c, h, core->t, u[0], u[1], u[2]);
    if (status == 0) {
        core->t += h;
    } else if (status > 0) {
        core->t += (double)status * c->dt_last;
        return divergence(message, core->t);
    } else {
        /* the internal step changed (RiserModel._step_new_dt): rescale and (IMEX)
         * refactorise for it, then advance */
        const long n_sub = c->n_sub_last;
        const double dt = c->dt_last, t0 = core->t;
        if (set_half_dt(core, 0.5 * dt, message))
            return 1;
        for (int j = 0; j < 3; j++)
            c->u[j] = u[j];
        plant_position_acc(c, t0);
        const long failed = plant_advance(c, n_sub, dt, t0);
        if (failed) {
            core->t = t0 + (double)failed * dt;
            return divergence(message, core->t);
        }
        core->t = t0 + h;
        plant_outputs(c);
    }
    write_outputs(core, values);
    return 0;
}
