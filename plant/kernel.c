/* Compiled kernel of the riser plant's fast path (plant/riser.py), one call per
 * communication step doing all its internal steps.
 *
 * The numpy code of RiserModel is the readable reference: every loop here is one of its
 * ufunc calls on the same Workspace buffers, in the same order, so the two agree to the
 * last bits except where numpy's BLAS forms a product differently (EA eps = coef_f . dl,
 * the output map, the energy sums) and where the IMEX solves replace LAPACK's dpbtrs and
 * dpttrs with the same substitutions written out; tests/test_plant_kernel.py holds them
 * to 1e-12 relative. Built with -ffp-contract=off (no fused multiply-add), so the result
 * does not depend on the compiler's choice.
 *
 * Grid: nodes 0..N, m = N + 1; rows d, e, f of length m laid end to end (see Workspace);
 * segment k sits in column k - 1, column N of a segment row is padding.
 */
#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define N_STATIONS 11

typedef struct {
    /* sizes and switches */
    long n, m, imex, gamma_on, drag_static, drag_kick;
    /* constants */
    double T, EA, EI, dz, inv_dz, coef_f2, coef_f3, coef_nl, mu;
    double relative, cur_osc, cur_period, heading0, heading1;
    double half_dt, acc_scale_tip, flow_scale;
    double gamma_gain[3], gamma_v[3], gamma_implicit[3];
    double u[3];
    /* Workspace buffers (numpy owns them) */
    double *x;          /* 6 m: q rows d, e, f, then v rows */
    double *dl;         /* 4 m: delta_d, delta_e, delta_f, delta_d^2 + delta_e^2 */
    double *sq;         /* 2 m */
    double *tau;        /* m: EA eps (the f row of seg for the explicit scheme) */
    double *ten;        /* m */
    double *seg;        /* 3 m */
    double *kap;        /* 2 m */
    double *kap_mask;   /* 2 m */
    double *shear;      /* 2 m */
    double *acc;        /* 3 m */
    double *acc_scale;  /* 3 m */
    double *current_mean; /* 2 m */
    double *drag_half;  /* m */
    double *w;          /* 2 m */
    double *wrel;       /* 2 m */
    double *v_pred;     /* 2 m */
    double *speed;      /* m */
    double *mass3;      /* 3 m */
    double *mid;        /* 3 m */
    double *fac_de;     /* 3 m: LAPACK upper band (kd = 2) of the d, e factor, row-major */
    double *fac_d;      /* m */
    double *fac_e;      /* m - 1 */
    long *st_index;     /* N_STATIONS: node i0 of station k */
    double *st_weight;  /* N_STATIONS: weight of node i0 + 1 */
    double *out;        /* 49 outputs, order of OUTPUT_NAMES */
    /* plant_step: the step limits (RiserModel._internal_step) and its results */
    double dt_internal, safety, rho;
    long n_sub_last;
    double dt_last;
} plant_ctx;

/* EA eps_k = EA/dz delta_f + EA/(2 dz^2) (delta_d^2 + delta_e^2) and its ingredients. */
static void strains(plant_ctx *c, double *ea_eps)
{
    const long m = c->m, n = c->n;
    const double *q = c->x;
    double *dl = c->dl, *sq = c->sq;
    for (long i = 0; i < 3 * m - 1; i++)            /* q_k - q_{k-1} */
        dl[i] = q[i + 1] - q[i];
    for (long i = 0; i < 2 * m; i++)
        sq[i] = dl[i] * dl[i];
    for (long i = 0; i < n; i++)
        dl[3 * m + i] = sq[i] + sq[m + i];
    for (long i = 0; i < m; i++)
        ea_eps[i] = c->coef_f2 * dl[2 * m + i] + c->coef_f3 * dl[3 * m + i];
}

/* EI kappa_i at the nodes of d and e (0 at both ends, eq. (7)). */
static void curvature(plant_ctx *c)
{
    const long m = c->m;
    double *kap = c->kap;
    const double *dl = c->dl;
    for (long i = 0; i < 2 * m - 1; i++)
        kap[i + 1] = dl[i + 1] - dl[i];
    for (long i = 0; i < 2 * m; i++)
        kap[i] *= c->kap_mask[i];
}

static void nodal(plant_ctx *c)
{
    const long m = c->m;
    for (long i = 0; i < 3 * m - 1; i++)
        c->acc[i + 1] = c->seg[i + 1] - c->seg[i];
}

/* Conservative force -dV/dq (d, e rows times dz): eqs. (1)-(7), RiserModel._conservative. */
static void conservative(plant_ctx *c)
{
    const long m = c->m, n = c->n;
    double *seg = c->seg, *ten = c->ten, *dl = c->dl;
    strains(c, seg + 2 * m);                       /* EA eps_k in the f row */
    for (long i = 0; i < n; i++)
        ten[i] = seg[2 * m + i] + c->T;
    for (long r = 0; r < 2; r++)
        for (long i = 0; i < m; i++)
            seg[r * m + i] = dl[r * m + i] * ten[i];   /* dz (EA eps + T) d' */
    curvature(c);
    for (long i = 0; i < 2 * m - 1; i++)
        c->shear[i] = c->kap[i + 1] - c->kap[i];   /* dz Q_k */
    for (long i = 0; i < 2 * m; i++)
        seg[i] -= c->shear[i];
    nodal(c);
}

/* Nonlinear remainder of the IMEX split, RiserModel._remainder. */
static void nonlinear_remainder(plant_ctx *c)
{
    const long m = c->m;
    double *seg = c->seg, *dl = c->dl, *tau = c->tau;
    strains(c, tau);
    for (long r = 0; r < 2; r++)
        for (long i = 0; i < m; i++)
            seg[r * m + i] = dl[r * m + i] * tau[i];   /* dz EA eps d' */
    for (long i = 0; i < m; i++)
        seg[2 * m + i] = dl[3 * m + i] * c->coef_nl;  /* EA g / 2 */
    curvature(c);
    nodal(c);
}

/* dt/2 times the current load per node mass into c->w (rows d, e), RiserModel._drag. */
static void drag(plant_ctx *c, double t, const double *v_de)
{
    const long m = c->m;
    double *w = c->w;
    const double osc = c->cur_osc * sin(2.0 * M_PI * t / c->cur_period);
    const double w0 = osc * c->heading0, w1 = osc * c->heading1;
    for (long i = 0; i < m; i++) {
        w[i] = c->current_mean[i] + w0;
        w[m + i] = c->current_mean[m + i] + w1;
    }
    if (v_de != NULL) {
        if (c->relative != 1.0) {
            for (long i = 0; i < 2 * m; i++)
                c->wrel[i] = v_de[i] * c->relative;
            v_de = c->wrel;
        }
        for (long i = 0; i < 2 * m; i++)
            w[i] = w[i] - v_de[i];
    }
    /* restrict locals: the stores cannot then alias the context, so the loop keeps its
     * pointers in registers and vectorises */
    double *restrict wd = c->w, *restrict we = c->w + m, *restrict speed = c->speed;
    const double *restrict half = c->drag_half;
    for (long i = 0; i < m; i++) {
        /* |w| as sqrt(w_d^2 + w_e^2): a few times faster than hypot(), equal to it within
         * an ulp, and no overflow is possible for speeds below 1e150 m/s */
        const double s = sqrt(wd[i] * wd[i] + we[i] * we[i]) * half[i];
        speed[i] = s;
        wd[i] *= s;
        we[i] *= s;
    }
}

/* u + Gamma (without its velocity part) + Theta at the tip, RiserModel._tip_force. */
static void tip_force(plant_ctx *c, double t, double force[3])
{
    const long m = c->m, n = c->n;
    for (int j = 0; j < 3; j++)
        force[j] = c->u[j];
    if (c->gamma_on) {
        const double s = sin(0.5 * t);
        for (int j = 0; j < 3; j++)
            force[j] += c->gamma_gain[j] * (c->x[j * m + n] + s);
    }
    if (c->mu != 0.0) {
        double slope[3], ei_d3[2];
        for (int j = 0; j < 3; j++)
            slope[j] = c->dl[j * m + n - 1] * c->inv_dz;
        for (int j = 0; j < 2; j++)
            ei_d3[j] = -c->kap[j * m + n - 1] * c->inv_dz;
        const double sd = slope[0], se = slope[1], sf = slope[2];
        const double stretch = c->T + c->EA * sf;
        force[0] += c->mu * (sd * (stretch + c->EA * se * se) - ei_d3[0]);
        force[1] += c->mu * (se * (stretch + c->EA * sd * sd) - ei_d3[1]);
        force[2] += c->mu * c->EA * (sf + sd * sd + se * se);
    }
}

/* dt/2 times the (q, t) accelerations into c->acc, RiserModel._position_acc. */
void plant_position_acc(plant_ctx *c, double t)
{
    const long m = c->m, n = c->n;
    double force[3];
    if (c->imex)
        nonlinear_remainder(c);
    else
        conservative(c);
    for (long i = 0; i < 3 * m; i++)
        c->acc[i] *= c->acc_scale[i];
    tip_force(c, t, force);
    for (int j = 0; j < 3; j++)
        c->acc[j * m + n] += c->acc_scale_tip * force[j];
    if (c->drag_static) {
        drag(c, t, NULL);
        for (long i = 0; i < 2 * m; i++)
            c->acc[i] += c->w[i];
    }
}

static void kick(plant_ctx *c, double t)
{
    const long m = c->m, n = c->n;
    double *v = c->x + 3 * m, vtip3[3] = {0.0, 0.0, 0.0};
    if (c->gamma_on)
        for (int j = 0; j < 3; j++)
            vtip3[j] = v[j * m + n] * c->gamma_v[j];
    if (c->drag_kick) {
        drag(c, t, v);
        for (long i = 0; i < 2 * m; i++)
            v[i] += c->w[i];
    }
    for (long i = 0; i < 3 * m; i++)
        v[i] += c->acc[i];
    if (c->gamma_on)
        for (int j = 0; j < 3; j++)
            v[j * m + n] += vtip3[j];
}

static void kick_implicit(plant_ctx *c, double t)
{
    const long m = c->m, n = c->n;
    double *v = c->x + 3 * m;
    if (c->drag_kick) {
        drag(c, t, v);                                  /* drag at v_{n+1/2} */
        for (long i = 0; i < 3 * m; i++)
            v[i] += c->acc[i];
        for (long i = 0; i < 2 * m; i++)
            c->v_pred[i] = v[i] + c->w[i];              /* predicted v_{n+1} */
        drag(c, t, c->v_pred);
        for (long i = 0; i < 2 * m; i++)
            v[i] += c->w[i];
    } else {
        for (long i = 0; i < 3 * m; i++)
            v[i] += c->acc[i];
    }
    if (c->gamma_on)
        for (int j = 0; j < 3; j++)
            v[j * m + n] *= c->gamma_implicit[j];
}

/* Solve U^T U x = b in place, U upper banded (kd = 2) in LAPACK band storage ab[r][j] =
 * U[j - 2 + r][j]: dpbtrs, i.e. dtbsv('U', 'T') then dtbsv('U', 'N') as the reference
 * BLAS orders them. */
static void band_solve(const double *ab, long m, double *b)
{
    const double *r0 = ab, *r1 = ab + m, *r2 = ab + 2 * m;
    for (long j = 0; j < m; j++) {                      /* U^T y = b */
        double temp = b[j];
        if (j >= 2) temp -= r0[j] * b[j - 2];
        if (j >= 1) temp -= r1[j] * b[j - 1];
        b[j] = temp / r2[j];
    }
    for (long j = m - 1; j >= 0; j--) {                 /* U x = y */
        if (b[j] != 0.0) {
            b[j] = b[j] / r2[j];
            const double temp = b[j];
            if (j >= 1) b[j - 1] -= temp * r1[j];
            if (j >= 2) b[j - 2] -= temp * r0[j];
        }
    }
}

/* Solve L D L^T x = b in place (dpttrs / dptts2). */
static void tridiag_solve(const double *d, const double *e, long m, double *b)
{
    for (long i = 1; i < m; i++)
        b[i] = b[i] - b[i - 1] * e[i - 1];
    b[m - 1] = b[m - 1] / d[m - 1];
    for (long i = m - 2; i >= 0; i--)
        b[i] = b[i] / d[i] - b[i + 1] * e[i];
}

/* Implicit midpoint rule for M q'' = -K q, RiserModel._linear_flow. */
static void linear_flow(plant_ctx *c)
{
    const long m = c->m;
    double *q = c->x, *v = c->x + 3 * m, *mid = c->mid;
    for (long i = 0; i < 3 * m; i++)
        mid[i] = (v[i] * c->half_dt + q[i]) * c->mass3[i];
    band_solve(c->fac_de, m, mid);
    band_solve(c->fac_de, m, mid + m);
    tridiag_solve(c->fac_d, c->fac_e, m, mid + 2 * m);
    for (long i = 0; i < 3 * m; i++) {
        const double dq = mid[i] - q[i];               /* q_mid - q */
        v[i] = dq * c->flow_scale - v[i];
        q[i] += dq * 2.0;
    }
}

/* Swap the force held in the cached accelerations for u (RiserModel._hold, same dt). */
void plant_hold(plant_ctx *c, double u0, double u1, double u2)
{
    const double u[3] = {u0, u1, u2};
    const long m = c->m, n = c->n;
    if (u0 == c->u[0] && u1 == c->u[1] && u2 == c->u[2])
        return;
    for (int j = 0; j < 3; j++) {
        c->acc[j * m + n] += c->acc_scale_tip * (u[j] - c->u[j]);
        c->u[j] = u[j];
    }
}

/* 1 when every x[i] is finite. On the bits, so that the compiler vectorises the loop
 * (a comparison per double does not): the exponent field is all ones exactly for inf and
 * NaN, and adding one to it then carries into the sign bit, which it leaves clear. */
static int all_finite(const double *x, long n)
{
    const uint64_t exponent = 0x7ff0000000000000u, one = 0x0010000000000000u;
    uint64_t carry = 0;
    for (long i = 0; i < n; i++) {
        uint64_t bits;
        memcpy(&bits, x + i, sizeof bits);
        carry |= (bits & exponent) + one;
    }
    return !(carry >> 63);
}

static uint64_t exponent_carry(double x)
{
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    return (bits & 0x7ff0000000000000u) + 0x0010000000000000u;
}

/* The second half kick of one internal step (kick_implicit), the finiteness check of the
 * state after it, and the first half kick and the drift of the next step (kick, drift) in
 * one pass over the state, with the same operations in the same order as the four
 * separate loops: the explicit scheme without velocity-dependent drag. Returns 1 when the
 * state after the second half kick was finite. */
static int kicks_and_drift(plant_ctx *c, double dt)
{
    const long m = c->m, n = c->n;
    uint64_t carry = 0;
    for (long r = 0; r < 3; r++) {
        double *restrict q = c->x + r * m, *restrict v = c->x + (3 + r) * m;
        const double *restrict a = c->acc + r * m;
        for (long i = 0; i < n; i++) {
            const double v1 = v[i] + a[i];                  /* kick_implicit */
            carry |= exponent_carry(q[i]) | exponent_carry(v1);
            const double v2 = v1 + a[i];                    /* kick */
            v[i] = v2;
            q[i] = q[i] + v2 * dt;                          /* drift */
        }
        double v1 = v[n] + a[n];                            /* the tip: Gamma's v term */
        if (c->gamma_on)
            v1 *= c->gamma_implicit[r];
        carry |= exponent_carry(q[n]) | exponent_carry(v1);
        double v2 = v1 + a[n];
        if (c->gamma_on)
            v2 += v1 * c->gamma_v[r];
        v[n] = v2;
        q[n] = q[n] + v2 * dt;
    }
    return !(carry >> 63);
}

/* n_sub internal steps of dt from t0 (RiserModel._advance). Returns 0, or k + 1 when the
 * state became non-finite in internal step k (0-based). */
long plant_advance(plant_ctx *c, long n_sub, double dt, double t0)
{
    const long m = c->m;
    double *q = c->x, *v = c->x + 3 * m;
    if (!c->imex && !c->drag_kick && n_sub > 0) {
        /* the same steps, the kicks and drifts between two force evaluations fused */
        kick(c, t0);
        for (long i = 0; i < 3 * m; i++)
            q[i] += v[i] * dt;
        for (long k = 0; k < n_sub; k++) {
            const double t = t0 + (k + 1) * dt;
            plant_position_acc(c, t);
            if (k + 1 < n_sub) {
                if (!kicks_and_drift(c, dt))
                    return k + 1;
            } else {
                kick_implicit(c, t);
                if (!all_finite(c->x, 6 * m))
                    return k + 1;
            }
        }
        return 0;
    }
    for (long k = 0; k < n_sub; k++) {
        kick(c, t0 + k * dt);
        if (c->imex) {
            linear_flow(c);
        } else {
            for (long i = 0; i < 3 * m; i++)            /* drift */
                q[i] += v[i] * dt;
        }
        const double t = t0 + (k + 1) * dt;
        plant_position_acc(c, t);
        kick_implicit(c, t);
        if (!all_finite(c->x, 6 * m))                 /* a non-finite q or v */
            return k + 1;
    }
    return 0;
}

/* The 49 outputs into c->out, in the order of OUTPUT_NAMES (RiserModel.outputs). */
void plant_outputs(plant_ctx *c)
{
    const long m = c->m, n = c->n;
    const double *q = c->x, *v = c->x + 3 * m;
    double *out = c->out;
    for (int j = 0; j < 3; j++) {
        const double *qj = q + j * m, *vj = v + j * m;
        out[j] = qj[n];
        out[3 + j] = vj[n];
        out[6 + j] = qj[n] * c->inv_dz + qj[n - 1] * -c->inv_dz;
        out[9 + j] = vj[n] * c->inv_dz + vj[n - 1] * -c->inv_dz;
        double peak = 0.0;
        for (long i = 0; i < m; i++) {
            const double a = fabs(qj[i]);
            if (a > peak) peak = a;
        }
        out[12 + j] = peak;
        for (int k = 0; k < N_STATIONS; k++) {
            const long i0 = c->st_index[k];
            const double wk = c->st_weight[k];
            out[16 + j * N_STATIONS + k] = qj[i0] * (1.0 - wk) + qj[i0 + 1] * wk;
        }
    }
    /* energy: V (paper eq. (42)) from the workspace, which matches the state, plus the
     * kinetic energy of the riser and the vessel */
    double tt = 0.0, g = 0.0, kk = 0.0, kin = 0.0;
    for (long i = 0; i < m; i++) {
        tt += c->tau[i] * c->tau[i];
        g += c->dl[3 * m + i];
    }
    for (long i = 0; i < 2 * m; i++)
        kk += c->kap[i] * c->kap[i];
    for (long i = 0; i < 3 * m; i++)
        kin += c->mass3[i] * (v[i] * v[i]);
    out[15] = (0.5 * c->dz / c->EA) * tt + (0.5 * c->T / c->dz) * g
        + (0.5 * c->dz / c->EI) * kk + 0.5 * kin;
}

/* 2 / omega_max of the explicit nonlinear remainder at the current state
 * (RiserModel._remainder_limit, the same operations); +inf when there is none. */
double plant_remainder_limit(const plant_ctx *c)
{
    const long m = c->m;
    double g = -INFINITY, tmax = -INFINITY, tmin = INFINITY;
    for (long i = 0; i < m; i++) {
        const double x = c->dl[3 * m + i], t = c->tau[i];
        if (x > g) g = x;
        if (t > tmax) tmax = t;
        if (t < tmin) tmin = t;
    }
    g = g / (c->dz * c->dz);
    const double h = (tmax > -tmin ? tmax : -tmin) + c->EA * (1.5 * g + sqrt(2.0 * g));
    return h > 0.0 ? c->dz * sqrt(c->rho / h) : INFINITY;
}

/* One communication step h from t0 with the tip force (u0, u1, u2), all in one call:
 * the internal step (RiserModel._internal_step), then, when it equals the one the cached
 * accelerations were scaled for, plant_hold, plant_advance and plant_outputs.
 * Returns 0 when done; k + 1 when the state became non-finite in internal step k;
 * -1 when the internal step changed (n_sub_last and dt_last hold the new one, nothing
 * else is done: the caller rescales and refactorises, then advances); -2 for a step or a
 * force that is not finite (or a step that is not positive): nothing is done. */
long plant_step(plant_ctx *c, double h, double t0, double u0, double u1, double u2)
{
    if (!(h > 0.0 && h <= DBL_MAX) || !(fabs(u0) <= DBL_MAX) || !(fabs(u1) <= DBL_MAX)
        || !(fabs(u2) <= DBL_MAX))
        return -2;
    double dt_max = c->dt_internal;
    if (c->imex) {
        const double limit = c->safety * plant_remainder_limit(c);
        if (limit < dt_max) dt_max = limit;
    }
    double n_sub = ceil(h / dt_max * (1.0 - 1e-9));
    if (n_sub < 1.0) n_sub = 1.0;
    double dt = h / n_sub;
    if (fabs(0.5 * dt - c->half_dt) <= 1e-12 * c->half_dt)
        dt = 2.0 * c->half_dt;
    c->n_sub_last = (long)n_sub;
    c->dt_last = dt;
    if (0.5 * dt != c->half_dt)
        return -1;
    plant_hold(c, u0, u1, u2);
    const long failed = plant_advance(c, (long)n_sub, dt, t0);
    if (failed)
        return failed;
    plant_outputs(c);
    return 0;
}
