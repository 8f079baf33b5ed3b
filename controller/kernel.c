/* Compiled kernel of the AFFTC step (controller/afftc.py, AfftcController.step): the
 * sensors, the fuzzy basis (eqs. (55)-(56)), the law (eqs. (24)-(27)), the backlash
 * inverse (eqs. (10)-(12)) and one forward-Euler step of the adaptive laws
 * (eqs. (28)-(40)), in one call per communication step.
 *
 * The numpy code is the readable reference; each line here is one of its array
 * operations per direction, in the same order. exp, tanh and hypot are the C library's,
 * which may round differently from numpy's vectorised ones in the last bit;
 * tests/test_controller_kernel.py holds the two to 1e-12 relative.
 */
#include <math.h>

enum { SMOOTH = 0, NONSMOOTH = 1, NO_INVERSE = 2 };

static const double CENTRES[5] = {-1.0, 0.0, 1.0, 2.0, 3.0};

typedef struct {
    long inverse, differentiate, have_t_prev, have_pi_prev;
    double c_pi_length, mass_c_pi_length, r_decay;
    double two_k[3], z[3], epsilon[3], delta[3], gamma[3], gamma_sigma[3], four_iota[3];
    double p[3], limit[3];
    double theta_min[9], theta_max[9];          /* (direction, component), row-major */
    /* state */
    double lambda_hat[3], theta_hat[9], sigma_hat[3], q_hat[3];
    double t_prev, pos_prev[3], slope_prev[3];
    double pi_t_prev, pi_prev[3], gr_prev[3];
    /* input: the 12 measurements; output: command (3) then the 27 monitors */
    double meas[12];
    double out[30];
} afftc_ctx;

static double clamp(double x, double lo, double hi)
{
    return fmin(fmax(x, lo), hi);   /* the finite values of np.minimum(np.maximum()) */
}

/* eps_l of the input sum S (fuzzy_basis_of_sum): a softmax of 2 c_l S - 5 c_l^2. */
static void basis(double total, double eps[5])
{
    double logits[5], weights[5], top, sum = 0.0;
    const double s = clamp(total, -1e300, 1e300);
    for (int l = 0; l < 5; l++)
        logits[l] = (2.0 * CENTRES[l]) * s - 5.0 * (CENTRES[l] * CENTRES[l]);
    top = logits[0];
    for (int l = 1; l < 5; l++)
        if (logits[l] > top) top = logits[l];
    for (int l = 0; l < 5; l++) {
        weights[l] = exp(fmax(logits[l] - top, -700.0));
        sum += weights[l];
    }
    for (int l = 0; l < 5; l++)
        eps[l] = weights[l] / sum;                        /* eq. (56) */
}

/* eps^T eps, summed in order. */
static double basis_square(double total)
{
    double eps[5], sq = 0.0;
    basis(total, eps);
    for (int l = 0; l < 5; l++)
        sq += eps[l] * eps[l];
    return sq;
}

/* One step at time t over h. Returns 0, or 1 + the index of a non-finite measurement. */
long afftc_step(afftc_ctx *c, double t, double h)
{
    double vel[3], slope[3], rate[3], s[3], y[3], pi[3], pi_rate[3], w[3], gr[3], gl[3];
    for (int i = 0; i < 12; i++)
        if (!isfinite(c->meas[i]))
            return 1 + i;
    const double *pos = c->meas, *slope_in = c->meas + 6;
    for (int j = 0; j < 3; j++) {
        slope[j] = slope_in[j];
        vel[j] = c->meas[3 + j];
        rate[j] = c->meas[9 + j];
    }
    if (c->differentiate) {                               /* Remark 5 */
        const double dt = t - c->t_prev;
        const int use = c->have_t_prev && dt > 0.0;
        for (int j = 0; j < 3; j++) {
            vel[j] = use ? (pos[j] - c->pos_prev[j]) / dt : 0.0;
            rate[j] = use ? (slope[j] - c->slope_prev[j]) / dt : 0.0;
            c->pos_prev[j] = pos[j];
            c->slope_prev[j] = slope[j];
        }
    }
    c->t_prev = t;
    c->have_t_prev = 1;
    const double slope_sum = slope[0] + slope[1] + slope[2];
    const double r = exp(fmax(-c->r_decay * t, -700.0));
    for (int j = 0; j < 3; j++) {
        s[j] = vel[j] + c->c_pi_length * slope[j];
        const double fies = c->four_iota[j] * basis_square(slope_sum + vel[j] + rate[j]);
        const double sig = c->sigma_hat[j];
        const double robust = s[j] * (sig * sig) / hypot(s[j] * sig, r);   /* eqs. (25)-(27) */
        const double fuzzy = c->lambda_hat[j] * s[j] / fies;
        y[j] = robust + fuzzy + c->mass_c_pi_length * rate[j] + c->two_k[j] * vel[j];
        pi[j] = -c->q_hat[j] * y[j];                                    /* eq. (24) */
        const int use = c->have_pi_prev && t > c->pi_t_prev;
        pi_rate[j] = use ? (pi[j] - c->pi_prev[j]) / (t - c->pi_t_prev) : 0.0;
        const double *th = c->theta_hat + 3 * j;
        if (c->inverse == NONSMOOTH) {
            if (pi_rate[j] > 0.0) c->gr_prev[j] = 1.0;
            else if (pi_rate[j] < 0.0) c->gr_prev[j] = 0.0;
            gr[j] = c->gr_prev[j];
            gl[j] = 1.0 - gr[j];
        } else {
            const double tp = tanh(c->p[j] * clamp(pi_rate[j], -c->limit[j], c->limit[j]));
            gr[j] = 0.5 * (1.0 + tp);                                  /* eq. (10) */
            gl[j] = 0.5 * (1.0 - tp);                                  /* eq. (11) */
        }
        w[j] = c->inverse == NO_INVERSE ? pi[j]
            : (pi[j] + th[1] * gr[j] + th[2] * gl[j]) / th[0];         /* eq. (12) */
        /* adaptive laws, eqs. (28)-(39), then forward Euler */
        const double d_lambda = c->z[j] * (s[j] * s[j]) / fies - c->epsilon[j] * c->lambda_hat[j];
        const double nu[3] = {w[j], -gr[j], -gl[j]};
        double *theta = c->theta_hat + 3 * j;
        for (int k = 0; k < 3; k++) {
            double d_theta = (c->delta[j] * s[j]) * nu[k] - theta[k];   /* eqs. (31)-(33) */
            const double lo = c->theta_min[3 * j + k], hi = c->theta_max[3 * j + k];
            if ((theta[k] >= hi && d_theta > 0.0) || (theta[k] <= lo && d_theta < 0.0))
                d_theta = 0.0;                                          /* eq. (40) */
            theta[k] = clamp(theta[k] + h * d_theta, lo, hi);
        }
        const double d_sigma = c->gamma_sigma[j] * s[j] - c->gamma_sigma[j] * sig;
        const double d_q = c->gamma[j] * s[j] * y[j] - c->q_hat[j];
        c->lambda_hat[j] = c->lambda_hat[j] + h * d_lambda;
        c->sigma_hat[j] = sig + h * d_sigma;
        c->q_hat[j] = c->q_hat[j] + h * d_q;
    }
    c->pi_t_prev = t;
    c->have_pi_prev = 1;
    for (int j = 0; j < 3; j++) {
        c->pi_prev[j] = pi[j];
        double *o = c->out;
        o[j] = w[j];
        o[3 + j] = pi[j];
        o[6 + j] = pi_rate[j];
        o[9 + j] = s[j];
        o[12 + j] = c->lambda_hat[j];
        o[15 + j] = c->theta_hat[3 * j];
        o[18 + j] = c->theta_hat[3 * j + 1];
        o[21 + j] = c->theta_hat[3 * j + 2];
        o[24 + j] = c->sigma_hat[j];
        o[27 + j] = c->q_hat[j];
    }
    return 0;
}
