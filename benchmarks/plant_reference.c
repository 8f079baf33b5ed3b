/* A plain C implementation of the riser plant's explicit scheme, the yardstick of
 * benchmarks/plant_reference.py ("the plant core within 3x of plain C").
 *
 * The same model and scheme as plant/riser.py with integrator = 0, written the direct way
 * (plant/README.md, "Discretisation" and "Explicit"): lumped masses, the exact gradient of
 * the discrete energy V (eq. (42)), the tip loads u + Gamma + Theta (eqs. (4)-(6),
 * Assumption 2), the current-only Morison drag Phi, velocity Verlet with the velocity part
 * of Gamma explicit in the first half kick and implicit in the second, n_sub =
 * ceil(h / dt_max) internal steps per communication step, and the 49 outputs (tip, tip
 * velocity, slope, slope rate, max offset, energy, 11 stations per direction) after
 * every communication step, as the FMU reads them. No control force (u = 0): the paper
 * scenario that benchmarks/plant_core.py runs.
 *
 *     cc -O3 -o plant_reference plant_reference.c -lm
 *     ./plant_reference N_SEGMENTS STOP STEP REPEAT
 *
 * prints, per repeat, one line "wall_s cpu_s internal_steps" of the stepping alone, then
 * one line "final" with the 49 outputs at the stop time (%.17g).
 */
#define _DEFAULT_SOURCE
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define N_STATIONS 11
#define N_OUTPUTS (16 + 3 * N_STATIONS)

/* paper section IV and the defaults of plant/parameters.py */
static const double L = 1000.0, RHO = 108.0, TENSION = 2.75e8, EA = 3.92e8, EI = 1.22e5;
static const double M_VESSEL = 9.6e6, OFFSET = 4.0, MU = 0.1, SAFETY = 0.8;
static const double GAMMA[3] = {1e4, 1e4, 1e3};
static const double RHO_W = 1025.0, C_D = 1.2, DIAMETER = 0.5, U_SURFACE = 1.0,
                    U_SEABED = 0.2, U_OSC = 0.3, T_OSC = 30.0, HEADING = 0.7853981633974483;

typedef struct {
    int n;
    double dz;
    double *q[3], *v[3], *a[3];   /* nodes 0..n; a = acceleration of (q, t) */
    double *mass, *u_mean, *drag; /* drag: 0.5 rho_w C_D D tributary / mass */
    double t;
} riser;

static double *column(int n) { return calloc((size_t)n + 1, sizeof(double)); }

static void init(riser *r, int n)
{
    r->n = n;
    r->dz = L / n;
    for (int j = 0; j < 3; j++) {
        r->q[j] = column(n);
        r->v[j] = column(n);
        r->a[j] = column(n);
    }
    r->mass = column(n);
    r->u_mean = column(n);
    r->drag = column(n);
    for (int i = 0; i <= n; i++) {
        const double z = i * r->dz;
        r->mass[i] = i < n ? RHO * r->dz : 0.5 * RHO * r->dz + M_VESSEL;
        r->u_mean[i] = U_SEABED + (U_SURFACE - U_SEABED) * z / L;
        r->drag[i] = 0.5 * RHO_W * C_D * DIAMETER * (i < n ? r->dz : 0.5 * r->dz) / r->mass[i];
        for (int j = 0; j < 3; j++)
            r->q[j][i] = OFFSET * z / L;
    }
    r->t = 0.0;
}

/* Accelerations of the position/time forces at (q, t): -dV/dq, the tip loads without
 * Gamma's velocity part, and the current drag. */
static void accelerations(riser *r)
{
    const int n = r->n;
    const double dz = r->dz;
    double **q = r->q, **a = r->a;
    for (int j = 0; j < 3; j++)
        memset(a[j], 0, sizeof(double) * (size_t)(n + 1));
    /* segments k = 1..n: S_k = (EA eps + T) d'_k (d, e), EA eps_k (f), pulling node k back
     * and node k-1 forward */
    for (int k = 1; k <= n; k++) {
        const double sd = (q[0][k] - q[0][k - 1]) / dz, se = (q[1][k] - q[1][k - 1]) / dz;
        const double sf = (q[2][k] - q[2][k - 1]) / dz;
        const double ea_eps = EA * (sf + 0.5 * (sd * sd + se * se));
        const double s[3] = {(ea_eps + TENSION) * sd, (ea_eps + TENSION) * se, ea_eps};
        for (int j = 0; j < 3; j++) {
            a[j][k] -= s[j];
            a[j][k - 1] += s[j];
        }
    }
    /* bending: V_b = sum_i dz EI/2 kappa_i^2 over the inner nodes */
    for (int j = 0; j < 2; j++)
        for (int i = 1; i < n; i++) {
            const double m_i = EI * (q[j][i + 1] - 2.0 * q[j][i] + q[j][i - 1]) / (dz * dz);
            a[j][i - 1] -= m_i / dz;
            a[j][i] += 2.0 * m_i / dz;
            a[j][i + 1] -= m_i / dz;
        }
    /* tip: Gamma's position and time part, Theta */
    const double sd = (q[0][n] - q[0][n - 1]) / dz, se = (q[1][n] - q[1][n - 1]) / dz;
    const double sf = (q[2][n] - q[2][n - 1]) / dz;
    const double kd = (q[0][n] - 2.0 * q[0][n - 1] + q[0][n - 2]) / (dz * dz);
    const double ke = (q[1][n] - 2.0 * q[1][n - 1] + q[1][n - 2]) / (dz * dz);
    /* EI d_zzz at the tip = EI (kappa_N - kappa_{N-1}) / dz, kappa_N = 0 */
    const double ei3d = -EI * kd / dz, ei3e = -EI * ke / dz;
    const double s = sin(0.5 * r->t);
    double tip[3];
    for (int j = 0; j < 3; j++)
        tip[j] = GAMMA[j] * (q[j][n] + s);
    tip[0] += MU * (TENSION * sd + EA * sd * sf + EA * sd * se * se - ei3d);
    tip[1] += MU * (TENSION * se + EA * se * sf + EA * se * sd * sd - ei3e);
    tip[2] += MU * EA * (sf + sd * sd + se * se);
    for (int j = 0; j < 3; j++)
        a[j][n] += tip[j];
    for (int j = 0; j < 3; j++) {
        a[j][0] = 0.0;                                   /* pinned */
        for (int i = 1; i <= n; i++)
            a[j][i] /= r->mass[i];
    }
    /* current: 0.5 rho_w C_D D |U| U per metre, U = (U_mean(z) + U_osc sin) heading */
    const double osc = U_OSC * sin(2.0 * M_PI * r->t / T_OSC);
    const double c0 = cos(HEADING), c1 = sin(HEADING);
    for (int i = 1; i <= n; i++) {
        const double ud = (r->u_mean[i] + osc) * c0, ue = (r->u_mean[i] + osc) * c1;
        const double speed = sqrt(ud * ud + ue * ue);
        a[0][i] += r->drag[i] * speed * ud;
        a[1][i] += r->drag[i] * speed * ue;
    }
}

static double dt_max(const riser *r)
{
    const double dz = r->dz;
    const double w_axial = 4.0 * EA / (RHO * dz * dz);
    const double w_trans = 4.0 * TENSION / (RHO * dz * dz) + 16.0 * EI / (RHO * dz * dz * dz * dz);
    return SAFETY * 2.0 / sqrt(w_axial > w_trans ? w_axial : w_trans);
}

/* One communication step h: n_sub velocity Verlet steps, Gamma's velocity term
 * g v_tip / M_tip explicit in the first half kick, implicit in the second. */
static void step(riser *r, int n_sub, double dt, double t0)
{
    const int n = r->n;
    const double half = 0.5 * dt;
    double g[3];
    for (int j = 0; j < 3; j++)
        g[j] = GAMMA[j] / r->mass[n];
    for (int k = 0; k < n_sub; k++) {
        for (int j = 0; j < 3; j++) {
            const double vt = r->v[j][n];
            for (int i = 1; i <= n; i++)
                r->v[j][i] += half * r->a[j][i];
            r->v[j][n] += half * g[j] * vt;
            for (int i = 1; i <= n; i++)
                r->q[j][i] += dt * r->v[j][i];
        }
        r->t = t0 + (k + 1) * dt;
        accelerations(r);
        for (int j = 0; j < 3; j++) {
            for (int i = 1; i <= n; i++)
                r->v[j][i] += half * r->a[j][i];
            r->v[j][n] /= 1.0 - half * g[j];
        }
    }
}

static double energy(const riser *r)
{
    const int n = r->n;
    const double dz = r->dz;
    double e = 0.0;
    for (int k = 1; k <= n; k++) {
        const double sd = (r->q[0][k] - r->q[0][k - 1]) / dz;
        const double se = (r->q[1][k] - r->q[1][k - 1]) / dz;
        const double eps = (r->q[2][k] - r->q[2][k - 1]) / dz + 0.5 * (sd * sd + se * se);
        e += dz * (0.5 * EA * eps * eps + 0.5 * TENSION * (sd * sd + se * se));
    }
    for (int j = 0; j < 2; j++)
        for (int i = 1; i < n; i++) {
            const double kap = (r->q[j][i + 1] - 2.0 * r->q[j][i] + r->q[j][i - 1]) / (dz * dz);
            e += dz * 0.5 * EI * kap * kap;
        }
    for (int j = 0; j < 3; j++)
        for (int i = 1; i <= n; i++)
            e += 0.5 * r->mass[i] * r->v[j][i] * r->v[j][i];
    return e;
}

static void outputs(const riser *r, double *out)
{
    const int n = r->n;
    for (int j = 0; j < 3; j++) {
        const double *q = r->q[j], *v = r->v[j];
        out[j] = q[n];
        out[3 + j] = v[n];
        out[6 + j] = (q[n] - q[n - 1]) / r->dz;
        out[9 + j] = (v[n] - v[n - 1]) / r->dz;
        double peak = 0.0;
        for (int i = 0; i <= n; i++)
            if (fabs(q[i]) > peak)
                peak = fabs(q[i]);
        out[12 + j] = peak;
        for (int k = 0; k < N_STATIONS; k++) {
            const double z = k * L / (N_STATIONS - 1);
            int i0 = (int)(z / r->dz);
            if (i0 > n - 1)
                i0 = n - 1;
            const double w = (z - i0 * r->dz) / r->dz;
            out[16 + j * N_STATIONS + k] = (1.0 - w) * q[i0] + w * q[i0 + 1];
        }
    }
    out[15] = energy(r);
}

static double seconds(clockid_t clock)
{
    struct timespec ts;
    clock_gettime(clock, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv)
{
    if (argc != 5) {
        fprintf(stderr, "usage: %s N_SEGMENTS STOP STEP REPEAT\n", argv[0]);
        return 2;
    }
    const int n = atoi(argv[1]), repeat = atoi(argv[4]);
    const double stop = atof(argv[2]), h = atof(argv[3]);
    if (n < 3 || !(stop > 0.0) || !(h > 0.0) || repeat < 1) {
        fprintf(stderr, "plant_reference: bad arguments\n");
        return 2;
    }
    const long n_steps = lround(stop / h);
    double out[N_OUTPUTS], sink = 0.0;
    riser r;
    for (int rep = 0; rep < repeat; rep++) {
        init(&r, n);
        const int n_sub = (int)ceil(h / dt_max(&r) * (1.0 - 1e-9));
        const double dt = h / n_sub;
        const double wall0 = seconds(CLOCK_MONOTONIC), cpu0 = seconds(CLOCK_PROCESS_CPUTIME_ID);
        accelerations(&r);
        for (long s = 0; s < n_steps; s++) {
            const double t0 = r.t;
            step(&r, n_sub, dt, t0);
            r.t = t0 + h;                 /* as the core: t = t0 + h after each step */
            outputs(&r, out);
            sink += out[0];
        }
        const double wall = seconds(CLOCK_MONOTONIC) - wall0;
        const double cpu = seconds(CLOCK_PROCESS_CPUTIME_ID) - cpu0;
        printf("%.9f %.9f %ld\n", wall, cpu, n_steps * n_sub);
        for (int j = 0; j < 3; j++) {
            free(r.q[j]);
            free(r.v[j]);
            free(r.a[j]);
        }
        free(r.mass);
        free(r.u_mean);
        free(r.drag);
    }
    printf("final");
    for (int k = 0; k < N_OUTPUTS; k++)
        printf(" %.17g", out[k]);
    printf("\n");
    return sink == sink ? 0 : 1;
}
