/* Compiled kernel of the actuator step (actuator/hydraulic.py, Actuator.step), per
 * direction d, e, f: backlash (eq. (8)), faults (eq. (16)), motor lag, saturation and
 * the stuck fault, in one call per communication step.
 *
 * The numpy code is the readable reference (actuator/reference.py writes the same chain
 * per direction); sin and exp are the C library's, which may round differently from
 * numpy's vectorised ones in the last bit. tests/test_actuator_kernel.py holds the two to
 * 1e-12 relative.
 */
#include <math.h>

typedef struct {
    /* parameters, per direction */
    double slope[3], gap_right[3], gap_left[3], effectiveness[3], effectiveness_start[3];
    double fault_amplitude[3], fault_frequency[3], fault_start[3], lag_time_constant[3];
    double force_limit[3], stuck[3], stuck_start[3];
    /* exp(-h / T_lag) for the step decay_h */
    double decay_h, decay[3];
    /* state at the last communication point t */
    double t, b[3], x[3], frozen[3], latched[3], force[3];
    double command[3];
} actuator_ctx;

/* One step over [t_start, t_start + h] with the command held. Returns 0; 1 + j when the
 * force of direction j came out non-finite, 11 + j when command j is not finite (the
 * state is then left unchanged). */
long actuator_step(actuator_ctx *c, double t_start, double h)
{
    double b[3], x[3], frozen[3], latched[3], force[3];
    const double t = t_start + h;
    for (int j = 0; j < 3; j++)
        if (!isfinite(c->command[j]))
            return 11 + j;
    if (h != c->decay_h) {
        for (int j = 0; j < 3; j++)
            c->decay[j] = c->lag_time_constant[j] > 0.0 ? exp(-h / c->lag_time_constant[j]) : 0.0;
        c->decay_h = h;
    }
    for (int j = 0; j < 3; j++) {
        const double w = c->command[j];
        b[j] = fmin(fmax(c->b[j], c->slope[j] * (w - c->gap_right[j])),
                    c->slope[j] * (w - c->gap_left[j]));                /* eq. (8) */
        const double eta = t >= c->effectiveness_start[j] ? c->effectiveness[j] : 1.0;
        const double fault = t >= c->fault_start[j]
            ? c->fault_amplitude[j] * sin(c->fault_frequency[j] * t) : 0.0;
        const double target = eta * b[j] + fault;                       /* eq. (16) */
        x[j] = c->lag_time_constant[j] > 0.0
            ? target + (c->x[j] - target) * c->decay[j] : target;       /* exact lag */
        const double limit = c->force_limit[j];
        const double y = limit > 0.0 ? fmin(fmax(x[j], -limit), limit) : x[j];
        const int active = c->stuck[j] == 1.0 && t >= c->stuck_start[j];
        frozen[j] = active && !c->latched[j] ? y : c->frozen[j];
        latched[j] = active;
        force[j] = active ? frozen[j] : y;
        if (!isfinite(force[j]))
            return 1 + j;
    }
    c->t = t;
    for (int j = 0; j < 3; j++) {
        c->b[j] = b[j];
        c->x[j] = x[j];
        c->frozen[j] = frozen[j];
        c->latched[j] = latched[j];
        c->force[j] = force[j];
    }
    return 0;
}
